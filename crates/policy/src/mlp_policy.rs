//! The MLP-BC policy loaded from a checkpoint directory.
//!
//! Shape timeline of [`MlpPolicy::act`]: observation (D) → [+ phase one-hot (8) + active one-hot
//! (N) from the phase tracker, for `obs+phase`] → normalised input (1, D') → MLP → (1, 7) in
//! (−1, 1) → de-normalised action (7), clipped to [−1, 1]. With an action chunk `hH_eE` the MLP
//! gives (1, H·7) every E steps; its first E actions are queued and popped one per step (the phase
//! tracker still sees every observation).

use std::collections::VecDeque;
use std::path::Path;

use tch::{Device, Kind, Tensor, nn, nn::Module};

use crate::checkpoint::{CheckpointMeta, ModelConfig, load_meta, load_weights};
use crate::error::PolicyError;
use crate::mlp::Mlp;
use crate::phase_detector::PhaseSourceSpec;
use crate::policy::{InputPipeline, Policy};

/// MLP behaviour-cloning policy loaded from a checkpoint directory.
pub struct MlpPolicy {
    _vs: nn::VarStore,
    net: Mlp,
    io: InputPipeline,
    device: Device,
    /// Actions per prediction, H (1 without a chunk).
    horizon: usize,
    /// How the predicted chunks are executed.
    execution: ChunkExecution,
    /// The rest of the executed part of the last predicted chunk (empty without a chunk).
    queue: VecDeque<[f32; 7]>,
    /// Under [`ChunkExecution::Temporal`]: the network outputs (H·7, normalised) of the last
    /// ≤ H steps, oldest first.
    recent: VecDeque<Vec<f32>>,
}

/// How an action-chunk MLP-BC policy executes its chunks (H actions per prediction).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ChunkExecution {
    /// Execute the first E actions of a chunk, then predict again (the trained `hH_eE`).
    Queue(usize),
    /// Predict at every step and execute the weighted mean of what each of the last H chunks
    /// says for this step, weight exp(−k·i) for the i-th oldest (ACT's temporal ensemble, Zhao
    /// et al. 2023): k > 0 trusts older plans more, k = 0 weights them equally.
    Temporal(f64),
}

impl std::fmt::Debug for MlpPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MlpPolicy").field("io", &self.io).finish()
    }
}

impl MlpPolicy {
    /// Loads `dir` (`checkpoint.json` + `model.safetensors`) onto `device`.
    pub fn load(dir: &Path, device: Device) -> Result<Self, PolicyError> {
        let meta = load_meta(dir)?;
        meta.check_single(dir)?;
        let ModelConfig::MlpBc(mlp) = &meta.model else {
            return Err(PolicyError::Checkpoint {
                path: dir.join(crate::checkpoint::META),
                message: "`model` is not an MLP-BC policy".into(),
            });
        };
        let mut io = InputPipeline::new(meta.clone(), dir);
        io.use_attached_detector()?;
        let mut vs = nn::VarStore::new(device);
        let blocks = Some(meta.obs_layout.object_blocks());
        let out = 7 * mlp.horizon();
        let net = crate::fit::init_locked(|| Mlp::with_objects(&vs.root(), io.input_dim(), out, mlp, blocks));
        load_weights(&mut vs, dir)?;
        let execution = ChunkExecution::Queue(mlp.chunk.map_or(1, |c| c.exec));
        Ok(Self {
            _vs: vs,
            net,
            io,
            device,
            horizon: mlp.horizon(),
            execution,
            queue: VecDeque::new(),
            recent: VecDeque::new(),
        })
    }

    /// The checkpoint metadata.
    pub fn meta(&self) -> &CheckpointMeta {
        &self.io.meta
    }

    /// Errors unless the policy was trained on observations of `layout`.
    pub fn check_layout(&self, layout: &wiresort_env::ObsLayout) -> Result<(), PolicyError> {
        self.io.check_layout(layout)
    }

    /// Executes the chunks as `execution` says from the next episode on (errors for a policy
    /// without an action chunk, E outside 1 … H, or a negative or non-finite k).
    pub fn set_execution(&mut self, execution: ChunkExecution) -> Result<(), PolicyError> {
        let h = self.horizon;
        let ok = match execution {
            ChunkExecution::Queue(e) => (1..=h).contains(&e),
            ChunkExecution::Temporal(k) => h > 1 && k.is_finite() && k >= 0.0,
        };
        if !ok {
            return Err(PolicyError::Invalid(format!(
                "{}: {execution:?} does not apply to a policy of {h} action(s) per prediction \
                 (queue E needs 1 ≤ E ≤ H, a temporal ensemble a chunk and k ≥ 0)",
                self.io.dir.display()
            )));
        }
        self.execution = execution;
        self.queue.clear();
        self.recent.clear();
        Ok(())
    }

    /// The network output for the normalised input `x`: H·7 normalised values.
    fn predict(&self, x: &[f32]) -> Result<Vec<f32>, PolicyError> {
        let out = tch::no_grad(|| {
            let t = Tensor::from_slice(x).reshape([1, x.len() as i64]).to_device(self.device);
            self.net.forward(&t).to_kind(Kind::Float).to_device(Device::Cpu)
        });
        let n = out.numel();
        let mut v = vec![0f32; n];
        out.reshape([-1]).f_copy_data(&mut v, n)?;
        Ok(v)
    }
}

/// The action for this step from the chunks predicted over the last steps (`recent`, oldest
/// first, the newest predicted now): chunk j, predicted `len − 1 − j` steps ago, says its action
/// of that index; weights exp(−k·j).
fn temporal_mean(recent: &VecDeque<Vec<f32>>, k: f64) -> [f32; 7] {
    let n = recent.len();
    let (mut acc, mut total) = ([0f64; 7], 0f64);
    for (j, c) in recent.iter().enumerate() {
        let w = (-k * j as f64).exp();
        let age = n - 1 - j;
        for (a, v) in acc.iter_mut().zip(&c[7 * age..7 * age + 7]) {
            *a += w * *v as f64;
        }
        total += w;
    }
    acc.map(|a| (a / total) as f32)
}

impl Policy for MlpPolicy {
    fn action_norm(&self) -> &crate::normalizer::Normalizer {
        &self.io.meta.action_norm
    }

    fn gripper_levels(&self) -> Option<&crate::GripperLevels> {
        self.io.meta.gripper_levels.as_ref()
    }

    fn reset(&mut self, _seed: u64) {
        self.io.reset();
        self.queue.clear();
        self.recent.clear();
    }

    fn set_phase_source(&mut self, source: &PhaseSourceSpec) -> Result<(), PolicyError> {
        self.io.set_phase_source(source)
    }

    fn act(&mut self, obs: &[f32]) -> Result<[f32; 7], PolicyError> {
        let x = self.io.input(obs)?;
        if let Some(a) = self.queue.pop_front() {
            return Ok(a);
        }
        let chunk = self.predict(&x)?;
        match self.execution {
            ChunkExecution::Temporal(k) => {
                if self.recent.len() == self.horizon {
                    self.recent.pop_front();
                }
                self.recent.push_back(chunk);
                return Ok(self.io.output(temporal_mean(&self.recent, k)));
            }
            ChunkExecution::Queue(exec) => {
                for step in chunk.chunks_exact(7).take(exec) {
                    let a: [f32; 7] = step.try_into().expect("chunks of 7");
                    self.queue.push_back(self.io.output(a));
                }
            }
        }
        Ok(self.queue.pop_front().expect("E ≥ 1 actions queued"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_temporal_ensemble_weights_each_chunks_action_for_this_step() {
        // Three chunks of H = 3, oldest first; chunk j's action k is 100·j + k in every dimension.
        let chunk = |j: usize| (0..3).flat_map(|k| [(100 * j + k) as f32; 7]).collect::<Vec<f32>>();
        let recent: VecDeque<Vec<f32>> = (0..3).map(chunk).collect();
        // For this step: the oldest says its action 2 (2), the middle its action 1 (101), the
        // newest its action 0 (200).
        let equal = temporal_mean(&recent, 0.0);
        assert!(equal.iter().all(|&v| (v - (2.0 + 101.0 + 200.0) / 3.0).abs() < 1e-4), "{equal:?}");
        let k = 0.5f64;
        let w = [1.0, (-k).exp(), (-2.0 * k).exp()];
        let want = (2.0 * w[0] + 101.0 * w[1] + 200.0 * w[2]) / w.iter().sum::<f64>();
        let got = temporal_mean(&recent, k);
        assert!(got.iter().all(|&v| (v as f64 - want).abs() < 1e-3), "{got:?} vs {want}");
        // One chunk so far: its first action.
        let first: VecDeque<Vec<f32>> = [chunk(4)].into_iter().collect();
        assert_eq!(temporal_mean(&first, 0.5), [400.0; 7]);
    }
}
