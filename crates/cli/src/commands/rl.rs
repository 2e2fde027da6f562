//! `train residual`, `train sac`, `sweep residual`.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use wiresort_env::RewardMode;
use wiresort_rl::{Algo, Precision, Record, RlConfig, RunSpec, train};

use super::run_dir::{DeviceArg, prepare_run_dir};

/// Starting point of the hyper-parameters.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preset {
    /// Sized for 2 CPU cores: 2×256 networks, batch 256, 1 critic update per step, bf16 where the
    /// CPU has native bf16 (AMX / AVX-512 BF16), f32 elsewhere.
    Cpu,
    /// The study's settings: 2×512, batch 512, 4 critic updates per step, actor lr 5e-6,
    /// 15k warm-up, 466k steps, bf16 where the CPU has native bf16, f32 elsewhere.
    Study,
    /// For strong bases: `cpu` with α 0.1 and residual penalty 0.1, which keeps a 94 % two-wire
    /// base at its level where the same loop without the penalty collapses it
    /// (docs/studies/refining_two_wires.md).
    Refine,
}

impl Preset {
    /// The preset's hyper-parameters.
    pub fn config(self) -> RlConfig {
        match self {
            Preset::Cpu => RlConfig::cpu(),
            Preset::Study => RlConfig::study(),
            Preset::Refine => RlConfig::refine(),
        }
    }
}

/// Reward on the command line.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum RewardArg {
    /// −Σ(position error + 0.1·yaw error) + 50 on success.
    Shaped,
    /// 50 on success only.
    Sparse,
}

/// Precision on the command line.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PrecisionArg {
    /// f32 matmuls.
    F32,
    /// bf16 matmuls (f32 master weights).
    Bf16,
}

impl From<PrecisionArg> for Precision {
    fn from(p: PrecisionArg) -> Self {
        match p {
            PrecisionArg::F32 => Precision::F32,
            PrecisionArg::Bf16 => Precision::Bf16,
        }
    }
}

/// Options shared by the RL commands. Values apply in this order: `--preset` (on `--resume`: the
/// run's stored config instead), then `--config` (a JSON object with any of the config's fields),
/// then the individual flags.
#[derive(Args, Debug, Clone)]
pub struct RlArgs {
    /// Demonstrations (offline replay half and observation normaliser).
    #[arg(long, value_name = "FILE")]
    pub dataset: PathBuf,
    /// Run directory (config.json, metrics.jsonl, rl_policy.json, actor.safetensors, base/,
    /// train_state.*); for `sweep`, the directory holding one run dir per grid point.
    #[arg(long, value_name = "RUN_DIR")]
    pub out: PathBuf,
    /// Hyper-parameter preset.
    #[arg(long, value_enum, default_value_t = Preset::Cpu)]
    pub preset: Preset,
    /// JSON file overriding preset fields (unknown fields are an error).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Total env steps.
    #[arg(long)]
    pub steps: Option<u64>,
    /// Residual scale α.
    #[arg(long)]
    pub alpha: Option<f64>,
    /// Fraction of each batch from the demonstrations.
    #[arg(long)]
    pub offline_frac: Option<f64>,
    /// Reward.
    #[arg(long, value_enum)]
    pub reward: Option<RewardArg>,
    /// Parallel environments: each loop iteration steps all of them, with one batched base call
    /// and one actor forward (cpu preset 8, study 1).
    #[arg(long)]
    pub envs: Option<usize>,
    /// Critic updates per env step.
    #[arg(long)]
    pub critic_updates: Option<usize>,
    /// Minibatch size.
    #[arg(long)]
    pub batch_size: Option<usize>,
    /// Hidden widths, e.g. `512,512`.
    #[arg(long, value_delimiter = ',')]
    pub hidden: Option<Vec<usize>>,
    /// Matmul precision.
    #[arg(long, value_enum)]
    pub precision: Option<PrecisionArg>,
    /// Critic-only warm-up (env steps).
    #[arg(long)]
    pub warmup_steps: Option<u64>,
    /// Evaluate every this many env steps (0: never).
    #[arg(long)]
    pub eval_every: Option<u64>,
    /// Episodes per periodic evaluation.
    #[arg(long)]
    pub eval_episodes: Option<usize>,
    /// Save the resumable state after this many env steps (at the next episode boundary).
    #[arg(long)]
    pub checkpoint_every: Option<u64>,
    /// Log a metrics record every this many env steps.
    #[arg(long)]
    pub log_every: Option<u64>,
    /// Run seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// libtorch threads.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Continue the run in --out from its last checkpoint with its stored config (flags left out
    /// keep their stored values); --steps, --threads and the log/evaluation schedule may change
    /// (so a finished run can be extended), other fields must match.
    #[arg(long)]
    pub resume: bool,
    /// Start over in a non-empty --out (train: a finished or interrupted run, whose files are
    /// removed first, or other files, which stay; sweep: replace files that wiresort did not write
    /// there). Without it such outputs are refused.
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// Where to train.
    #[arg(long, value_enum, default_value_t = DeviceArg::Auto)]
    pub device: DeviceArg,
}

impl RlArgs {
    /// The resolved config for `algo`.
    pub fn config(&self, algo: Algo) -> Result<RlConfig> {
        // On --resume the run's stored config takes the preset's place, so a flag left out keeps
        // its stored value (not the preset's); the flags given are then checked by the trainer
        // against the fields that may change.
        let preset = if self.resume && self.out.join(RUN_CONFIG).exists() {
            stored_field(&self.out, "rl")?
        } else {
            match (algo, self.preset) {
                (Algo::Sac, _) => RlConfig::sac(),
                (_, p) => p.config(),
            }
        };
        let mut c = match &self.config {
            None => preset,
            Some(path) => super::overlay_json(preset, path, "RL")?,
        };
        macro_rules! set {
            ($($f:ident),*) => { $(if let Some(v) = self.$f.clone() { c.$f = v; })* };
        }
        set!(
            steps,
            alpha,
            offline_frac,
            envs,
            critic_updates,
            batch_size,
            hidden,
            warmup_steps,
            eval_every,
            eval_episodes,
            checkpoint_every,
            log_every,
            seed,
            threads
        );
        if let Some(r) = self.reward {
            c.reward = match r {
                RewardArg::Shaped => RewardMode::Shaped,
                RewardArg::Sparse => RewardMode::Sparse,
            };
        }
        if let Some(p) = self.precision {
            c.precision = p.into();
        }
        c.validate()?;
        Ok(c)
    }
}

/// A run directory's resolved config file (written by the trainer).
const RUN_CONFIG: &str = "config.json";

/// Field `field` of the resolved config stored in run dir `dir`.
fn stored_field<T: serde::de::DeserializeOwned>(dir: &Path, field: &str) -> Result<T> {
    let path = dir.join(RUN_CONFIG);
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    serde_json::from_value(v[field].clone())
        .with_context(|| format!("{}: field `{field}` is not valid", path.display()))
}

/// Arguments of `train residual`.
#[derive(Args, Debug)]
pub struct TrainResidualArgs {
    /// Frozen base policy (an MLP-BC or DPFM-BC run dir); copied into RUN_DIR/base.
    #[arg(long, value_name = "RUN_DIR")]
    pub base: PathBuf,
    /// An `obs+phase` base's phase context from this learned detector (a `train phase` run dir,
    /// copied into RUN_DIR/base/phase_detector) instead of the heuristic tracker.
    #[arg(long, value_name = "RUN_DIR")]
    pub phase_model: Option<PathBuf>,
    #[command(flatten)]
    pub rl: RlArgs,
}

/// Arguments of `train sac`.
#[derive(Args, Debug)]
pub struct TrainSacArgs {
    #[command(flatten)]
    pub rl: RlArgs,
}

/// Arguments of `sweep residual`.
#[derive(Args, Debug)]
pub struct SweepResidualArgs {
    /// Frozen base policy run dir.
    #[arg(long, value_name = "RUN_DIR")]
    pub base: PathBuf,
    /// Residual scales to try, e.g. `0.05,0.1,0.2,0.3`.
    #[arg(long = "alphas", value_delimiter = ',', required = true)]
    pub alphas: Vec<f64>,
    /// Offline fractions to try, e.g. `0,0.5`.
    #[arg(long = "offline-fracs", value_delimiter = ',', default_value = "0.5")]
    pub offline_fracs: Vec<f64>,
    #[command(flatten)]
    pub launch: super::sweep::LaunchArgs,
    #[command(flatten)]
    pub rl: RlArgs,
}

/// Runs one training with a progress bar; returns the run's last evaluation.
fn run_one(
    base: Option<&Path>,
    phase_model: Option<&Path>,
    args: &RlArgs,
    cfg: RlConfig,
    out: &Path,
) -> Result<wiresort_rl::RunSummary> {
    let spec = RunSpec {
        dataset: args.dataset.clone(),
        base: base.map(Path::to_path_buf),
        out: out.to_path_buf(),
        config: cfg.clone(),
        device: args.device.device()?,
        resume: args.resume,
        phase_detector: phase_model.map(Path::to_path_buf),
    };
    let bar = crate::progress::Progress::new(cfg.steps, "env steps");
    let summary = train(&spec, &mut |r| {
        match r {
            Record::Train(t) => {
                let msg = format!(
                    "train success {:.0} %  Q {:.2}  adv {:+.3}  |res| {:.3}  {:.1} steps/s",
                    100.0 * t.success,
                    t.q,
                    t.advantage,
                    t.residual_l1,
                    t.steps_per_s
                );
                bar.update(t.env_steps, msg);
            }
            Record::Eval(e) => bar.println(format!(
                "eval at {} steps: success {:.1} % over {} episodes, return {:.1}",
                e.env_steps,
                100.0 * e.success,
                e.episodes,
                e.episode_return
            )),
        }
        ControlFlow::Continue(())
    })
    .with_context(|| format!("training into {}", out.display()))?;
    bar.finish();
    println!(
        "{} env steps, {} episodes; policy saved in {}",
        summary.env_steps,
        summary.episodes,
        out.display()
    );
    Ok(summary)
}

/// `train residual`.
pub fn residual(a: &TrainResidualArgs) -> Result<()> {
    prepare_run_dir(&a.rl.out, &a.rl.dataset, a.rl.resume, a.rl.force, wiresort_rl::train::STATE_JSON)?;
    run_one(Some(&a.base), a.phase_model.as_deref(), &a.rl, a.rl.config(Algo::ResidualTd3)?, &a.rl.out)
        .map(|_| ())
}

/// `train sac`.
pub fn sac(a: &TrainSacArgs) -> Result<()> {
    prepare_run_dir(&a.rl.out, &a.rl.dataset, a.rl.resume, a.rl.force, wiresort_rl::train::STATE_JSON)?;
    run_one(None, None, &a.rl, a.rl.config(Algo::Sac)?, &a.rl.out).map(|_| ())
}

/// `sweep residual`: `sweep run` of `train residual` over α × offline fraction × seeds. The
/// resolved config (preset, --config and flags) is stored as `DIR/rl_config.json`, which every
/// point trains with.
pub fn sweep(a: &SweepResidualArgs) -> Result<()> {
    if a.rl.resume || a.rl.force {
        anyhow::bail!("sweep residual: the sweep resumes its points itself (no --resume or --force)");
    }
    // `--seed S` (the flag of the trainers, and of sweeps before --seeds) is the one seed S.
    let seeds = match a.rl.seed {
        None => a.launch.seeds.clone(),
        Some(s) if a.launch.seeds == [0] => vec![s],
        Some(_) => anyhow::bail!("sweep residual: give either --seed or --seeds"),
    };
    let cfg = a.rl.config(Algo::ResidualTd3)?;
    for &alpha in &a.alphas {
        for &offline_frac in &a.offline_fracs {
            RlConfig { alpha, offline_frac, ..cfg.clone() }.validate()?;
        }
    }
    let dir = &a.rl.out;
    let cfg_path = dir.join("rl_config.json");
    let text = serde_json::to_string_pretty(&cfg)?;
    if cfg_path.is_file() && std::fs::read_to_string(&cfg_path)? != text {
        anyhow::bail!(
            "{} holds another config than the one these flags give; give the same flags to continue the sweep, or choose another --out",
            cfg_path.display()
        );
    }
    let abs = |p: &Path| -> Result<String> {
        Ok(if p.is_absolute() { p.to_path_buf() } else { std::env::current_dir()?.join(p) }
            .display()
            .to_string())
    };
    let command: Vec<String> = vec![
        "train".into(),
        "residual".into(),
        "--base".into(),
        abs(&a.base)?,
        "--dataset".into(),
        abs(&a.rl.dataset)?,
        "--config".into(),
        abs(&cfg_path)?,
        "--device".into(),
        clap::ValueEnum::to_possible_value(&a.rl.device)
            .expect("every device has a name")
            .get_name()
            .to_string(),
    ];
    let join = |v: &[f64]| v.iter().map(f64::to_string).collect::<Vec<_>>().join(",");
    let axes = vec![
        wiresort_sweep::Axis::parse(&format!("alpha={}", join(&a.alphas)))?,
        wiresort_sweep::Axis::parse(&format!("offline-frac={}", join(&a.offline_fracs)))?,
    ];
    let final_eval = a.launch.final_eval(&command);
    let threads = a.rl.threads.unwrap_or(2);
    let spec =
        wiresort_sweep::SweepSpec::new(command, axes, seeds, threads, final_eval, std::env::current_dir()?)?;
    super::sweep::launch(&spec, dir, &a.launch, &[("rl_config.json", text.as_bytes())])
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cmd {
        #[command(flatten)]
        rl: RlArgs,
    }

    #[test]
    fn resume_keeps_the_stored_values_of_flags_left_out() {
        let dir = std::env::temp_dir().join(format!("wiresort-rl-args-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.to_str().unwrap();
        let stored = RlConfig { eval_episodes: 30, alpha: 0.3, steps: 1000, ..RlConfig::cpu() };
        let json = serde_json::json!({ "rl": stored, "dataset": "d.h5" });
        std::fs::write(dir.join("config.json"), json.to_string()).unwrap();
        let parse = |extra: &[&str]| {
            let args = [&["x", "--dataset", "d.h5", "--out", out][..], extra].concat();
            Cmd::parse_from(args).rl.config(Algo::ResidualTd3).unwrap()
        };
        // Without --resume the preset's values apply; with it, the stored ones, and a flag given
        // still wins.
        assert_eq!(parse(&[]).eval_episodes, RlConfig::cpu().eval_episodes);
        let resumed = parse(&["--resume", "--steps", "5000"]);
        assert_eq!((resumed.eval_episodes, resumed.alpha, resumed.steps), (30, 0.3, 5000));
        std::fs::write(dir.join("config.json"), r#"{"rl": {"alpha": "big"}}"#).unwrap();
        let args = ["x", "--dataset", "d.h5", "--out", out, "--resume"];
        let e = Cmd::parse_from(args).rl.config(Algo::ResidualTd3).unwrap_err();
        assert!(format!("{e:#}").contains("config.json: field `rl`"), "{e:#}");
        std::fs::remove_dir_all(dir).ok();
    }
}
