//! The learned policy of an RL run: a frozen base policy plus the residual actor (TD3), or the
//! full SAC actor, behind the same [`Policy`] interface as BC checkpoints.
//!
//! Run-dir files: `rl_policy.json` ([`RlPolicyMeta`]), `actor.safetensors` (the actor's
//! weights), and for residual runs `base/` (a copy of the base checkpoint, so the run dir is
//! self-contained). Shape timeline of [`RlPolicy::act`]: obs (D) → base action (7, env space) →
//! normalised base (7) ; normalised obs (D) → actor [obs, base] (1, D + 7) → residual (7) →
//! clip(base + α·residual) → de-normalised, clipped env action (7).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor, nn};
use wiresort_env::ObsLayout;
use wiresort_policy::{GripperLevels, Normalizer, Policy, PolicyBatch, PolicyError, load_policy};

use crate::config::{Algo, Precision};
use crate::error::{RlError, io};
use crate::nets::EnsembleMlp;

/// Metadata file of an RL policy.
pub const RL_META: &str = "rl_policy.json";
/// Actor weights file.
pub const ACTOR: &str = "actor.safetensors";
/// Critic-ensemble weights file (diagnostics: value and advantage traces).
pub const CRITIC: &str = "critic.safetensors";
/// Sub-directory holding the copied base checkpoint.
pub const BASE_DIR: &str = "base";

/// Everything needed to rebuild the actor and its input/output maps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RlPolicyMeta {
    /// Algorithm (decides the actor head).
    pub algo: Algo,
    /// Residual scale α.
    pub alpha: f64,
    /// Hidden widths (the actor's, and the critics' unless `critic_hidden` is given).
    pub hidden: Vec<usize>,
    /// The critics' hidden widths where they differ from `hidden` (absent: `hidden`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub critic_hidden: Vec<usize>,
    /// Critic ensemble size (`critic.safetensors`).
    pub critics: usize,
    /// Matmul precision.
    pub precision: Precision,
    /// Observation normaliser (z-score, fitted on the demonstrations).
    pub obs_norm: Normalizer,
    /// The action space's normaliser (the base's; identity for SAC).
    pub action_norm: Normalizer,
    /// Observation layout.
    pub obs_layout: ObsLayout,
    /// The task the policy was trained on; absent in runs written before it was stored.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub env: Option<wiresort_env::EnvConfig>,
    /// Whether `base/` holds a base checkpoint.
    pub has_base: bool,
    /// Env steps of training behind these weights.
    pub env_steps: u64,
    /// wiresort version that wrote it.
    pub wiresort_version: String,
}

impl RlPolicyMeta {
    /// The task the policy was trained on (older runs: the default task of its layout).
    pub fn task(&self) -> wiresort_env::EnvConfig {
        self.env.clone().unwrap_or_else(|| wiresort_env::EnvConfig::for_layout(&self.obs_layout))
    }
}

/// Whether `dir` holds an RL policy.
pub fn is_rl_run(dir: &Path) -> bool {
    dir.join(RL_META).is_file()
}

/// Loads the policy of any run dir: an RL run (base + actor) or a BC checkpoint.
pub fn load_any(dir: &Path, device: Device, layout: &ObsLayout) -> Result<Box<dyn Policy>, RlError> {
    if is_rl_run(dir) {
        Ok(Box::new(RlPolicy::load(dir, device, layout)?))
    } else {
        Ok(load_policy(dir, device, layout)?)
    }
}

/// The stick count a run dir's policy was trained for (RL or BC).
pub fn run_sticks(dir: &Path) -> Result<usize, RlError> {
    Ok(run_task(dir)?.objects)
}

/// The task a BC or RL run dir was trained on.
pub fn run_task(dir: &Path) -> Result<wiresort_env::EnvConfig, RlError> {
    if is_rl_run(dir) {
        Ok(load_meta(dir)?.task())
    } else {
        Ok(wiresort_policy::checkpoint::load_meta(dir)?.task())
    }
}

/// Reads `dir/rl_policy.json`.
pub fn load_meta(dir: &Path) -> Result<RlPolicyMeta, RlError> {
    let path = dir.join(RL_META);
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    serde_json::from_str(&text).map_err(|e| RlError::Checkpoint { path, message: format!("invalid: {e}") })
}

/// The actor network for `meta` under `vs`.
pub fn build_actor(vs: &nn::Path, meta: &RlPolicyMeta) -> EnsembleMlp {
    let out = match meta.algo {
        Algo::ResidualTd3 => 7,
        Algo::Sac => 14,
    };
    EnsembleMlp::new(vs, 1, meta.obs_layout.dim() + 7, &meta.hidden, out, None, meta.precision)
}

/// The critic ensemble for `meta` under `vs`: (E, B, 1) from [obs, action] (B, D + 7).
pub fn build_critic(vs: &nn::Path, meta: &RlPolicyMeta) -> EnsembleMlp {
    let widths = if meta.critic_hidden.is_empty() { &meta.hidden } else { &meta.critic_hidden };
    EnsembleMlp::new(vs, meta.critics, meta.obs_layout.dim() + 7, widths, 1, None, meta.precision)
}

/// Writes `meta`, the actor weights (`actor`) and the critic weights (`critic`) into `dir`
/// (temp files + rename, weights first).
pub fn save_policy(
    dir: &Path,
    meta: &RlPolicyMeta,
    actor: &nn::VarStore,
    critic: &nn::VarStore,
) -> Result<(), RlError> {
    for (vs, name, tmp) in
        [(actor, ACTOR, ".actor.tmp.safetensors"), (critic, CRITIC, ".critic.tmp.safetensors")]
    {
        // tch picks the format from the extension: the temporary name must end in .safetensors.
        let (w, tmp) = (dir.join(name), dir.join(tmp));
        vs.save(&tmp)?;
        std::fs::rename(&tmp, &w).map_err(io(&w))?;
    }
    let text = serde_json::to_string_pretty(meta).map_err(|e| RlError::Config(e.to_string()))?;
    Ok(wiresort_io::atomic_write(&dir.join(RL_META), text.as_bytes())?)
}

/// Copies the base checkpoint (`checkpoint.json`, `model.safetensors`, an attached phase
/// detector; an ensemble with its members) into `dir/base`.
pub fn copy_base(base: &Path, dir: &Path) -> Result<PathBuf, RlError> {
    let dst = dir.join(BASE_DIR);
    wiresort_policy::checkpoint::copy_checkpoint(base, &dst)?;
    Ok(dst)
}

/// A base policy plus the learned actor.
pub struct RlPolicy {
    meta: RlPolicyMeta,
    base: Option<Box<dyn Policy>>,
    _vs: nn::VarStore,
    actor: EnsembleMlp,
    device: Device,
}

impl std::fmt::Debug for RlPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RlPolicy").field("algo", &self.meta.algo).field("base", &self.base).finish()
    }
}

impl RlPolicy {
    /// Loads the RL policy in `dir` (and its base from `dir/base`) for observations of `layout`.
    pub fn load(dir: &Path, device: Device, layout: &ObsLayout) -> Result<Self, RlError> {
        let meta = load_meta(dir)?;
        if meta.obs_layout != *layout {
            return Err(RlError::Checkpoint {
                path: dir.join(RL_META),
                message: format!(
                    "expects observations of {} values ({} sticks), the task gives {}",
                    meta.obs_layout.dim(),
                    meta.obs_layout.objects(),
                    layout.dim()
                ),
            });
        }
        let base = if meta.has_base { Some(load_policy(&dir.join(BASE_DIR), device, layout)?) } else { None };
        let mut vs = nn::VarStore::new(device);
        let actor = wiresort_policy::fit::init_locked(|| build_actor(&vs.root(), &meta));
        let w = dir.join(ACTOR);
        vs.load(&w).map_err(|e| RlError::Checkpoint { path: w.clone(), message: e.to_string() })?;
        Ok(Self { meta, base, _vs: vs, actor, device })
    }

    /// The metadata.
    pub fn meta(&self) -> &RlPolicyMeta {
        &self.meta
    }

    /// The base action at `obs` in normalised space (zeros without a base), advancing the base.
    pub fn base_action(&mut self, obs: &[f32]) -> Result<BaseAction, PolicyError> {
        base_normalised(self.base.as_deref_mut(), obs)
    }

    /// The normalised residual (7) at normalised obs and base (no exploration).
    pub fn residual(&self, obs_n: &[f32], base_n: &[f32; 7]) -> Result<[f32; 7], PolicyError> {
        let x: Vec<f32> = obs_n.iter().chain(base_n).copied().collect();
        let r = tch::no_grad(|| {
            let t = Tensor::from_slice(&x).view([1, x.len() as i64]).to_device(self.device);
            // The libtorch-op forward (`grad` true, under no_grad), bit-identical to the one that
            // evaluated the committed results.
            crate::agent::actor_mean(&self.actor, self.meta.algo, &t, true)
                .to_kind(Kind::Float)
                .to_device(Device::Cpu)
        });
        let mut out = [0f32; 7];
        r.view([-1]).f_copy_data(&mut out, 7)?;
        Ok(out)
    }
}

/// The base action at `obs` in env space and normalised by the base's action normaliser; zeros
/// without a base.
pub fn base_normalised(base: Option<&mut (dyn Policy + '_)>, obs: &[f32]) -> Result<BaseAction, PolicyError> {
    match base {
        Some(b) => Ok(BaseAction::new(b.act(obs)?, b.action_norm())),
        None => Ok(BaseAction::ZERO),
    }
}

/// [`base_normalised`] for the episodes of a batch with `obs[i] = Some(..)` (`None` for the idle
/// ones): one batched call of the base.
pub fn base_batch_normalised(
    base: Option<&mut (dyn PolicyBatch + '_)>,
    obs: &[Option<&[f32]>],
) -> Result<Vec<Option<BaseAction>>, PolicyError> {
    match base {
        Some(b) => {
            let actions = b.act(obs)?;
            Ok(actions.into_iter().map(|a| a.map(|a| BaseAction::new(a, b.action_norm()))).collect())
        }
        None => Ok(obs.iter().map(|o| o.map(|_| BaseAction::ZERO)).collect()),
    }
}

/// A base action in both spaces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseAction {
    /// As the base policy returned it (env space, in [−1, 1]).
    pub env: [f32; 7],
    /// Normalised by the base's action normaliser.
    pub norm: [f32; 7],
}

impl BaseAction {
    /// No base: zeros in both spaces.
    pub const ZERO: Self = Self { env: [0.0; 7], norm: [0.0; 7] };

    /// The base's action `env` and its image under the base's action normaliser `norm`.
    pub fn new(env: [f32; 7], norm: &Normalizer) -> Self {
        let mut n = env;
        norm.normalize(&mut n);
        Self { env, norm: n }
    }
}

/// The executed action for `base` and `residual` (7, normalised residual units): returns
/// (a_n, a_env) with a_n = clip(base_n + α·residual, −1, 1) (the interval widened to contain
/// base_n, which a base may emit outside the normaliser's fitted range) and a_env its
/// de-normalised image, computed as base_env + scale·(a_n − base_n) and clipped to the env's box,
/// so a zero residual executes the base action bit for bit. Where the base executes gripper
/// levels ([`GripperLevels`]), the corrected gripper command is decoded to them as well.
pub fn executed_action(
    base: &BaseAction,
    residual: &[f32; 7],
    alpha: f64,
    norm: &Normalizer,
    levels: Option<&GripperLevels>,
) -> ([f32; 7], [f32; 7]) {
    let mut a_n = [0f32; 7];
    let mut env = [0f32; 7];
    for i in 0..7 {
        let b = base.norm[i];
        a_n[i] = (b + alpha as f32 * residual[i]).clamp(b.min(-1.0), b.max(1.0));
        env[i] = (base.env[i] + norm.scale[i] * (a_n[i] - base.norm[i])).clamp(-1.0, 1.0);
    }
    if let Some(l) = levels {
        env[6] = l.decode(env[6]);
    }
    (a_n, env)
}

impl Policy for RlPolicy {
    fn reset(&mut self, seed: u64) {
        if let Some(b) = self.base.as_mut() {
            b.reset(seed);
        }
    }

    fn act(&mut self, obs: &[f32]) -> Result<[f32; 7], PolicyError> {
        let base = self.base_action(obs)?;
        let mut obs_n = obs.to_vec();
        self.meta.obs_norm.normalize(&mut obs_n);
        let r = self.residual(&obs_n, &base.norm)?;
        Ok(executed_action(&base, &r, self.meta.alpha, &self.meta.action_norm, self.gripper_levels()).1)
    }

    fn action_norm(&self) -> &Normalizer {
        &self.meta.action_norm
    }

    fn gripper_levels(&self) -> Option<&GripperLevels> {
        self.base.as_ref().and_then(|b| b.gripper_levels())
    }

    /// The base's phase context (the residual actor itself takes none).
    fn set_phase_source(&mut self, source: &wiresort_policy::PhaseSourceSpec) -> Result<(), PolicyError> {
        match self.base.as_mut() {
            Some(b) => b.set_phase_source(source),
            None if source.detector().is_none() => Ok(()),
            None => Err(PolicyError::Invalid(format!(
                "a policy without a base policy takes no phase context ({})",
                wiresort_io::options::PHASE_MODEL
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wiresort_policy::NormKind;

    #[test]
    fn a_zero_residual_executes_the_base_action_bit_for_bit() {
        let norm = Normalizer {
            kind: NormKind::Minmax,
            shift: vec![0.01, -0.02, 0.0, 0.1, 0.0, -0.3, 0.0],
            scale: vec![0.9, 0.7, 1.0, 0.2, 0.05, 0.6, 1.0],
        };
        let mut rng = wiresort_env::Rng::from_seed(4);
        for _ in 0..1000 {
            let env: [f32; 7] = std::array::from_fn(|_| rng.range(-1.0, 1.0) as f32);
            let mut n = env;
            norm.normalize(&mut n);
            let base = BaseAction { env, norm: n };
            let (_, a) = executed_action(&base, &[0.0; 7], 0.2, &norm, None);
            assert_eq!(a.map(f32::to_bits), env.map(f32::to_bits));
        }
        // A residual moves the action by α·scale in env units, and the sum is clipped.
        let base = BaseAction { env: [0.0; 7], norm: [0.0; 7] };
        let (a_n, a) = executed_action(&base, &[1.0, -1.0, 0.5, 0.0, 0.0, 0.0, 0.0], 0.2, &norm, None);
        assert_eq!(a_n[0], 0.2);
        assert!((a[0] - 0.18).abs() < 1e-6 && (a[1] + 0.14).abs() < 1e-6 && (a[2] - 0.1).abs() < 1e-6);
        let near = BaseAction { env: [0.95; 7], norm: [0.95; 7] };
        assert_eq!(executed_action(&near, &[1.0; 7], 0.2, &norm, None).0, [1.0; 7]);
        // A base that holds the gripper (level 0) keeps holding under a small residual; a large
        // one reaches the next level.
        let levels = GripperLevels::of_labels([-1.0, 0.0, 1.0]);
        let hold = BaseAction { env: [0.0; 7], norm: [0.0; 7] };
        let small = executed_action(&hold, &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3], 0.2, &norm, levels.as_ref());
        assert_eq!(small.1[6], 0.0);
        assert!((small.0[6] - 0.06).abs() < 1e-6, "the learner sees its own correction");
        let large = executed_action(&hold, &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 3.0], 0.2, &norm, levels.as_ref());
        assert_eq!(large.1[6], 1.0);
    }
}
