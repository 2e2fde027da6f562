//! The `Policy` interface used by evaluation and RL, and the MLP-BC policy behind it.
//!
//! Shape timeline of [`MlpPolicy::act`]: observation (D) → [+ phase one-hot (8) + active one-hot
//! (N) from the phase tracker, for `obs+phase`] → normalised input (1, D') → MLP → (1, 7) in
//! (−1, 1) → de-normalised action (7), clipped to [−1, 1].

use std::path::{Path, PathBuf};

use tch::{Device, Kind, Tensor, nn, nn::Module};
use wiresort_oracle::{OracleConfig, PhaseTracker, context_one_hot};

use crate::checkpoint::{CheckpointMeta, load_meta, weights_path};
use crate::condition::Condition;
use crate::error::PolicyError;
use crate::mlp::Mlp;

/// A policy acting on raw observations (normalisation handled inside).
pub trait Policy: Send {
    /// Starts an episode (clears any per-episode state such as the phase tracker).
    fn reset(&mut self);
    /// The action for observation `obs` (one per control step, in order).
    fn act(&mut self, obs: &[f32]) -> Result<[f32; 7], PolicyError>;
}

/// MLP behaviour-cloning policy loaded from a checkpoint directory.
pub struct MlpPolicy {
    _vs: nn::VarStore,
    net: Mlp,
    meta: CheckpointMeta,
    tracker: Option<PhaseTracker>,
    dir: PathBuf,
}

impl std::fmt::Debug for MlpPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MlpPolicy").field("dir", &self.dir).field("condition", &self.meta.condition).finish()
    }
}

impl MlpPolicy {
    /// Loads `dir` (`checkpoint.json` + `model.safetensors`) onto `device`.
    pub fn load(dir: &Path, device: Device) -> Result<Self, PolicyError> {
        let meta = load_meta(dir)?;
        let mut vs = nn::VarStore::new(device);
        let sticks = meta.obs_layout.sticks();
        let input = meta.condition.input_dim(meta.obs_layout.dim(), sticks);
        let net = Mlp::new(&vs.root(), input, 7, &meta.mlp);
        let w = weights_path(dir);
        vs.load(&w).map_err(|e| PolicyError::Checkpoint { path: w.clone(), message: e.to_string() })?;
        let mut p = Self { _vs: vs, net, meta, tracker: None, dir: dir.to_path_buf() };
        p.reset();
        Ok(p)
    }

    /// The checkpoint metadata.
    pub fn meta(&self) -> &CheckpointMeta {
        &self.meta
    }

    /// Errors unless the policy was trained on observations of `layout`.
    pub fn check_layout(&self, layout: &wiresort_env::ObsLayout) -> Result<(), PolicyError> {
        if *layout != self.meta.obs_layout {
            return Err(PolicyError::ObsLayout {
                path: self.dir.clone(),
                expected: self.meta.obs_layout.dim(),
                sticks: self.meta.obs_layout.sticks(),
                got: layout.dim(),
            });
        }
        Ok(())
    }

    /// The network input for `obs` (normalised), updating the phase tracker.
    fn input(&mut self, obs: &[f32]) -> Result<Vec<f32>, PolicyError> {
        let mut x = obs.to_vec();
        if let Some(t) = self.tracker.as_mut() {
            let (phase, active) = t.update(obs)?;
            x.extend(context_one_hot(phase, active, t.sticks()));
        }
        self.meta.input_norm.normalize(&mut x);
        Ok(x)
    }
}

impl Policy for MlpPolicy {
    fn reset(&mut self) {
        self.tracker = (self.meta.condition == Condition::ObsPhase).then(|| {
            PhaseTracker::new(
                OracleConfig::default(),
                self.meta.obs_layout.clone(),
                self.meta.goal_yaw,
                self.meta.tracker_order.clone(),
            )
        });
    }

    fn act(&mut self, obs: &[f32]) -> Result<[f32; 7], PolicyError> {
        if obs.len() != self.meta.obs_layout.dim() {
            return Err(PolicyError::ObsLayout {
                path: self.dir.clone(),
                expected: self.meta.obs_layout.dim(),
                sticks: self.meta.obs_layout.sticks(),
                got: obs.len(),
            });
        }
        let x = self.input(obs)?;
        let out = tch::no_grad(|| {
            let t = Tensor::from_slice(&x).reshape([1, x.len() as i64]);
            self.net.forward(&t).to_kind(Kind::Float)
        });
        let mut a = [0f32; 7];
        out.reshape([7]).f_copy_data(&mut a, 7)?;
        self.meta.action_norm.denormalize(&mut a);
        Ok(a.map(|v| v.clamp(-1.0, 1.0)))
    }
}
