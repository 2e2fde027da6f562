//! Typed hyper-parameters of residual TD3 and SAC, with the study's settings as a preset.
//!
//! Every value is a config field (JSON, `deny_unknown_fields`); `config.json` in the run dir is the
//! resolved config and `--resume` refuses another one.

use serde::{Deserialize, Serialize};
use wiresort_env::RewardMode;

use crate::error::RlError;

/// Which algorithm learns the action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algo {
    /// Residual TD3: a deterministic residual on a frozen base policy,
    /// a = clip(a_base + α·π(s, a_base)) in the base's normalised action space.
    ResidualTd3,
    /// SAC learning the whole action (no base: a_base = 0 and α = 1), auto-tuned entropy.
    Sac,
}

/// Numeric precision of the network matmuls (master weights and optimiser stay f32).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// f32 throughout.
    #[default]
    F32,
    /// bf16 matmuls and activations (each operand cast once; LayerNorm statistics, gradients
    /// of the parameters, losses and optimiser in f32).
    Bf16,
}

impl Precision {
    /// The faster precision on this machine's CPU: bf16 where the CPU multiplies bf16 natively
    /// (AMX or AVX-512 BF16: measured ~4× the f32 peak with AMX), f32 elsewhere (libtorch emulates
    /// bf16 there: measured 1 against 72 GFLOP/s on an AMD EPYC without either, `wiresort bench rl`).
    /// Read from `/proc/cpuinfo`; f32 where that cannot be read.
    pub fn fastest_on_cpu() -> Self {
        let flags = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        Self::fastest_for_flags(&flags)
    }

    /// [`Precision::fastest_on_cpu`] for a `/proc/cpuinfo` text.
    pub fn fastest_for_flags(cpuinfo: &str) -> Self {
        let native = cpuinfo
            .lines()
            .filter(|l| l.starts_with("flags"))
            .any(|l| l.split_whitespace().any(|f| f == "amx_bf16" || f == "avx512_bf16"));
        if native { Self::Bf16 } else { Self::F32 }
    }
}

/// How a trained quantity (the residual scale α, the exploration std) moves during training.
/// The field it belongs to holds the final value; the schedule says where it starts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case", deny_unknown_fields, tag = "kind")]
pub enum Schedule {
    /// The field's value from the first step (the study's and every earlier run's choice).
    #[default]
    Constant,
    /// `from` until the critic-only warm-up ends, then linearly to the field's value over
    /// `steps` env steps, and the field's value after that (Policy Decorator's progressive
    /// schedule when `from` is below the final value: the residual may grow only as the critic
    /// learns; above it, a decaying exploration).
    Linear {
        /// Start value.
        from: f64,
        /// Env steps of the ramp (after `warmup_steps`).
        steps: u64,
    },
}

impl Schedule {
    /// The value at `env_steps` for the final value `to` and critic-only warm-up `warmup`.
    pub fn at(&self, to: f64, warmup: u64, env_steps: u64) -> f64 {
        match *self {
            Self::Constant => to,
            Self::Linear { from, steps } => {
                let t = env_steps.saturating_sub(warmup) as f64 / steps.max(1) as f64;
                from + (to - from) * t.min(1.0)
            }
        }
    }

    fn is_constant(&self) -> bool {
        *self == Self::Constant
    }
}

/// Residual TD3 / SAC hyper-parameters (missing JSON fields take the [`RlConfig::cpu`] values).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RlConfig {
    /// Algorithm.
    pub algo: Algo,
    /// Residual scale α (TD3; SAC uses 1 with a zero base); the final value of `alpha_schedule`.
    pub alpha: f64,
    /// How α moves during training (constant: `alpha` throughout).
    #[serde(skip_serializing_if = "Schedule::is_constant")]
    pub alpha_schedule: Schedule,
    /// Hidden widths of the actor, and of the critics unless `critic_hidden` is given (each layer
    /// Linear → LayerNorm → ReLU).
    pub hidden: Vec<usize>,
    /// Hidden widths of the critics (empty: `hidden`); ResFiT's critics are 1024 wide.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub critic_hidden: Vec<usize>,
    /// Critic ensemble size.
    pub critics: usize,
    /// Bellman targets use the minimum of this many randomly chosen target critics.
    pub target_subset: usize,
    /// n of the n-step returns.
    pub n_step: usize,
    /// Discount γ.
    pub gamma: f64,
    /// Polyak rate of the target networks.
    pub tau: f64,
    /// Critic learning rate.
    pub critic_lr: f64,
    /// Actor learning rate.
    pub actor_lr: f64,
    /// Critic updates per env step (update-to-data ratio).
    pub critic_updates: usize,
    /// One actor update every this many env steps.
    pub actor_every: usize,
    /// Critic-only warm-up (env steps) before the actor learns.
    pub warmup_steps: u64,
    /// Minibatch size.
    pub batch_size: usize,
    /// Fraction of each minibatch drawn from the demonstrations (0 = online only).
    pub offline_frac: f64,
    /// Online replay capacity (transitions).
    pub buffer_capacity: usize,
    /// Online transitions needed before updates start.
    pub learning_starts: u64,
    /// TD3 exploration noise (std, in residual units before α); the final value of
    /// `explore_schedule`.
    pub explore_std: f64,
    /// How the exploration std moves during training (constant: `explore_std` throughout).
    #[serde(skip_serializing_if = "Schedule::is_constant")]
    pub explore_schedule: Schedule,
    /// TD3 target-policy smoothing noise (std, residual units) ...
    pub target_noise: f64,
    /// ... clipped to ± this.
    pub target_noise_clip: f64,
    /// Weight β of a penalty on the residual's size in the TD3 actor loss,
    /// −mean Q + β·mean|Q|·mean(r²) (TD3+BC-style: the base is the behaviour to stay near; the
    /// Q magnitude makes β scale-free). 0 is the study's plain objective.
    pub residual_penalty: f64,
    /// SAC: initial entropy temperature.
    pub sac_init_temperature: f64,
    /// Total env steps.
    pub steps: u64,
    /// Parallel environments (each with its own base policy).
    pub envs: usize,
    /// Reward (shaped or sparse success bonus).
    pub reward: RewardMode,
    /// Log a metrics record every this many env steps.
    pub log_every: u64,
    /// Evaluate every this many env steps (0: never during training).
    pub eval_every: u64,
    /// Episodes per periodic evaluation.
    pub eval_episodes: usize,
    /// Save the resumable state at the first episode boundary after this many env steps.
    pub checkpoint_every: u64,
    /// Matmul precision.
    pub precision: Precision,
    /// libtorch threads.
    pub threads: usize,
    /// Run seed (split into named substreams).
    pub seed: u64,
}

impl Default for RlConfig {
    fn default() -> Self {
        Self::cpu()
    }
}

impl RlConfig {
    /// The study's residual TD3 settings (section 5.1): 2×512, 4 critics, min of 2, 3-step,
    /// γ 0.97, τ 0.005, critic lr 1e-4 × 4 updates/step, actor lr 5e-6 once per step, 15k
    /// critic-only warm-up, batch 512 with 50 % demos, buffer 2e5, α 0.2, ~466k steps; bf16
    /// matmuls where the CPU has native bf16 ([`Precision::fastest_on_cpu`]: the whole loop 1.47×
    /// f32 with AMX, `wiresort bench residual`, docs/studies/residual_loop_throughput.md).
    pub fn study() -> Self {
        Self {
            algo: Algo::ResidualTd3,
            alpha: 0.2,
            alpha_schedule: Schedule::Constant,
            hidden: vec![512, 512],
            critic_hidden: Vec::new(),
            critics: 4,
            target_subset: 2,
            n_step: 3,
            gamma: 0.97,
            tau: 0.005,
            critic_lr: 1e-4,
            actor_lr: 5e-6,
            critic_updates: 4,
            actor_every: 1,
            warmup_steps: 15_000,
            batch_size: 512,
            offline_frac: 0.5,
            buffer_capacity: 200_000,
            learning_starts: 1_000,
            explore_std: 0.1,
            explore_schedule: Schedule::Constant,
            target_noise: 0.2,
            target_noise_clip: 0.5,
            residual_penalty: 0.0,
            sac_init_temperature: 0.1,
            steps: 466_000,
            envs: 1,
            reward: RewardMode::Shaped,
            log_every: 1_000,
            eval_every: 25_000,
            eval_episodes: 50,
            checkpoint_every: 10_000,
            precision: Precision::fastest_on_cpu(),
            threads: 2,
            seed: 0,
        }
    }

    /// Settings sized for 2 CPU cores (the default): the study's algorithm with 2×256 networks,
    /// batch 256, 1 critic update per step at lr 3e-4, actor lr 1e-5, 5k warm-up, the study's
    /// precision (bf16 where the CPU has it natively; the resolved value is stored in the run's
    /// `config.json`, so a resumed run keeps it), and 8 environments per loop iteration
    /// (one batched base call and actor forward for all of them: 1.37× the env steps per second of
    /// one environment, the same success within sampling error; docs/studies/residual_loop_throughput.md).
    pub fn cpu() -> Self {
        Self {
            envs: 8,
            hidden: vec![256, 256],
            critic_lr: 3e-4,
            actor_lr: 1e-5,
            critic_updates: 1,
            warmup_steps: 5_000,
            batch_size: 256,
            steps: 100_000,
            eval_every: 10_000,
            eval_episodes: 20,
            ..Self::study()
        }
    }

    /// The refinement recipe for strong bases: the [`RlConfig::cpu`] preset with α 0.1 and a
    /// residual penalty of 0.1 (the best point of the stick sweeps, N = 2 sticks 80 → 90 %; on a
    /// 94 % two-wire base the one measured recipe that keeps the base's level, where every recipe
    /// without the penalty collapses it within 20k env steps: docs/studies/refining_two_wires.md).
    pub fn refine() -> Self {
        Self { alpha: 0.1, residual_penalty: 0.1, ..Self::cpu() }
    }

    /// The SAC baseline with the same networks.
    pub fn sac() -> Self {
        Self {
            algo: Algo::Sac,
            alpha: 1.0,
            critics: 2,
            target_subset: 2,
            actor_lr: 3e-4,
            warmup_steps: 0,
            ..Self::cpu()
        }
    }

    /// Hidden widths of the critics.
    pub fn critic_widths(&self) -> &[usize] {
        if self.critic_hidden.is_empty() { &self.hidden } else { &self.critic_hidden }
    }

    /// The residual scale α after `env_steps` env steps.
    pub fn alpha_at(&self, env_steps: u64) -> f64 {
        self.alpha_schedule.at(self.alpha, self.warmup_steps, env_steps)
    }

    /// The TD3 exploration std after `env_steps` env steps.
    pub fn explore_std_at(&self, env_steps: u64) -> f64 {
        self.explore_schedule.at(self.explore_std, self.warmup_steps, env_steps)
    }

    /// Checks ranges; the error names the field.
    pub fn validate(&self) -> Result<(), RlError> {
        let bad = |f: &str, m: &str| Err(RlError::Config(format!("`{f}` {m}")));
        if !(self.alpha > 0.0 && self.alpha.is_finite()) {
            return bad("alpha", "must be > 0");
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return bad("hidden", "needs at least one non-zero width");
        }
        if self.critic_hidden.contains(&0) {
            return bad("critic_hidden", "widths must be non-zero (empty: `hidden`)");
        }
        for (field, s) in
            [("alpha_schedule", &self.alpha_schedule), ("explore_schedule", &self.explore_schedule)]
        {
            if let Schedule::Linear { from, steps } = *s
                && (!(from >= 0.0 && from.is_finite()) || steps == 0)
            {
                return bad(field, "needs `from` ≥ 0 and `steps` ≥ 1");
            }
        }
        if self.critics == 0 || self.target_subset == 0 || self.target_subset > self.critics {
            return bad("target_subset", "must be in 1..=critics (and critics ≥ 1)");
        }
        if self.n_step == 0 {
            return bad("n_step", "must be ≥ 1");
        }
        if !(0.0..1.0).contains(&self.gamma) {
            return bad("gamma", "must be in [0, 1)");
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return bad("tau", "must be in (0, 1]");
        }
        if !(0.0..=1.0).contains(&self.offline_frac) {
            return bad("offline_frac", "must be in [0, 1]");
        }
        if self.batch_size == 0 || self.buffer_capacity == 0 || self.envs == 0 || self.threads == 0 {
            return bad("batch_size/buffer_capacity/envs/threads", "must be ≥ 1");
        }
        if self.actor_every == 0 || self.log_every == 0 || self.checkpoint_every == 0 {
            return bad("actor_every/log_every/checkpoint_every", "must be ≥ 1");
        }
        if !(self.residual_penalty >= 0.0 && self.residual_penalty.is_finite()) {
            return bad("residual_penalty", "must be ≥ 0");
        }
        if self.algo == Algo::Sac && (self.alpha != 1.0 || !self.alpha_schedule.is_constant()) {
            return bad(
                "alpha",
                "is 1 for SAC (it learns the whole action), with a constant `alpha_schedule`",
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_unknown_keys_are_refused() {
        for c in [RlConfig::study(), RlConfig::cpu(), RlConfig::refine(), RlConfig::sac()] {
            c.validate().unwrap();
            let back: RlConfig = serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
            assert_eq!(back, c);
        }
        let mut v = serde_json::to_value(RlConfig::cpu()).unwrap();
        v["alhpa"] = 0.1.into();
        let e = serde_json::from_value::<RlConfig>(v).unwrap_err().to_string();
        assert!(e.contains("alhpa"), "{e}");
        let c = RlConfig { target_subset: 5, ..RlConfig::cpu() };
        assert!(c.validate().unwrap_err().to_string().contains("target_subset"));
    }

    #[test]
    fn schedules_ramp_after_the_warm_up_and_old_configs_keep_their_text() {
        let c = RlConfig {
            alpha: 0.1,
            alpha_schedule: Schedule::Linear { from: 0.0, steps: 1_000 },
            warmup_steps: 500,
            ..RlConfig::cpu()
        };
        c.validate().unwrap();
        assert_eq!(c.alpha_at(0), 0.0);
        assert_eq!(c.alpha_at(500), 0.0);
        assert!((c.alpha_at(1_000) - 0.05).abs() < 1e-12);
        assert_eq!(c.alpha_at(1_500), 0.1);
        assert_eq!(c.alpha_at(9_999), 0.1);
        assert_eq!(c.explore_std_at(0), c.explore_std);
        let json = serde_json::to_string(&c).unwrap();
        assert!(json.contains(r#""alpha_schedule":{"kind":"linear","from":0.0,"steps":1000}"#), "{json}");
        // A constant schedule and the actor's widths are not written: the resolved config of a run
        // made before these options existed reads and compares equal.
        let plain = serde_json::to_value(RlConfig::cpu()).unwrap();
        for key in ["alpha_schedule", "explore_schedule", "critic_hidden"] {
            assert!(plain.get(key).is_none(), "{key} written");
        }
        assert_eq!(RlConfig::cpu().critic_widths(), &[256, 256]);
        let wide = RlConfig { critic_hidden: vec![1024, 1024], ..RlConfig::cpu() };
        assert_eq!(wide.critic_widths(), &[1024, 1024]);
        let bad = RlConfig { explore_schedule: Schedule::Linear { from: 0.3, steps: 0 }, ..RlConfig::cpu() };
        assert!(bad.validate().unwrap_err().to_string().contains("explore_schedule"));
        let typo = r#"{"alpha_schedule": {"kind": "linear", "from": 0.0, "step": 10}}"#;
        let e = serde_json::from_str::<RlConfig>(typo).unwrap_err().to_string();
        assert!(e.contains("step"), "{e}");
        let sac = RlConfig { alpha_schedule: Schedule::Linear { from: 0.0, steps: 10 }, ..RlConfig::sac() };
        assert!(sac.validate().unwrap_err().to_string().contains("alpha"));
    }

    #[test]
    fn bf16_is_chosen_only_where_the_cpu_multiplies_it_natively() {
        let amx = "processor\t: 0\nflags\t\t: fpu sse2 avx512f amx_bf16 amx_tile\n";
        let zen4 = "flags\t\t: fpu avx512f avx512_bf16\n";
        let epyc = "flags\t\t: fpu sse2 avx2 fma\nbugs\t\t: amx_bf16\n";
        assert_eq!(Precision::fastest_for_flags(amx), Precision::Bf16);
        assert_eq!(Precision::fastest_for_flags(zen4), Precision::Bf16);
        assert_eq!(Precision::fastest_for_flags(epyc), Precision::F32);
        assert_eq!(Precision::fastest_for_flags(""), Precision::F32);
    }
}
