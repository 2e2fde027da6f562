//! `wiresort train bc` and `wiresort eval`.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, Result, bail};
use clap::Args;
use wiresort_eval::{Actor, EvalError, evaluate_audited};
use wiresort_policy::head::ActionHead;
use wiresort_policy::{
    BcConfig, ChunkConfig, Condition, ContextTraining, DpfmConfig, DpfmModel, DpfmPolicy, EpochMetrics,
    MlpConfig, NoiseMode, NormKind, TrainConfig, TrainReport, UnetConfig, train_bc_on, train_dpfm,
};

use super::oracle::{Order, episode_bar};
use super::run_dir::{DeviceArg, RunDir, prepare_run_dir};
use crate::TaskArgs;

/// Input conditioning on the command line.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CondArg {
    /// The observation only.
    Obs,
    /// Observation + phase and active-stick one-hots (oracle labels in training, the phase
    /// tracker at inference).
    #[value(name = "obs+phase")]
    ObsPhase,
}

/// Arguments every behaviour-cloning trainer takes.
#[derive(Args, Debug, Clone)]
pub struct CommonTrainArgs {
    /// Demonstration dataset (HDF5 from `wiresort collect`); for `train bc` also a `sweep run
    /// -- collect` directory, whose shards it trains on together.
    #[arg(long, value_name = "FILE")]
    pub dataset: PathBuf,
    /// Run directory (config.json, metrics.jsonl, model.safetensors, checkpoint.json,
    /// train_state.safetensors).
    #[arg(long, value_name = "RUN_DIR")]
    pub out: PathBuf,
    /// Policy input.
    #[arg(long, value_enum, default_value_t = CondArg::Obs)]
    pub condition: CondArg,
    /// Use min/max normalisation of the inputs instead of z-score.
    #[arg(long)]
    pub minmax: bool,
    /// obs+phase: feed the phase/active one-hots as 0/1 instead of normalising them with the
    /// observation (measured worse for DPFM at N = 2: 11 % vs 21 %).
    #[arg(long)]
    pub raw_context: bool,
    /// obs+phase: probability of zeroing a training sample's one-hots, so the network also
    /// learns to act from the observation alone [default: 0.75 for dpfm (N = 2: 0 → 21 %,
    /// 0.5 → 82 %, 0.75 → 94 %), 0 for bc (N = 2: 0.75 takes MLP-BC from 89 % to 11 %)]
    #[arg(long)]
    pub context_dropout: Option<f64>,
    /// Passes over the training split.
    #[arg(long, default_value_t = 100)]
    pub epochs: usize,
    /// Minibatch size.
    #[arg(long, default_value_t = 256)]
    pub batch_size: usize,
    /// Peak learning rate (cosine schedule to 0).
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// AdamW weight decay.
    #[arg(long, default_value_t = 1e-4)]
    pub weight_decay: f64,
    /// Run seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// libtorch threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Also save the model every K epochs into RUN_DIR/snapshots/epoch_NNNN (each a checkpoint
    /// `wiresort eval` takes), to pick a checkpoint by closed-loop success: at 200 demos the
    /// validation loss does not track it (docs/studies/bc_200_demos.md).
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub snapshot_every: usize,
    /// Which epoch becomes the run's checkpoint (model.safetensors) [default: last for bc (200
    /// demos, N = 1, three seeds: 38 % best-valid → 64 % last; at 1,000 demos the best epoch is
    /// the last), best-valid for dpfm (its validation loss tracks success)].
    #[arg(long, value_enum)]
    pub keep: Option<KeepArg>,
    /// Continue the interrupted run in --out (same options; it ends with the same weights as an
    /// uninterrupted run).
    #[arg(long)]
    pub resume: bool,
    /// Start over in a non-empty --out (a finished or interrupted run, or other files): the
    /// previous run's files (weights, snapshots, state, config, metrics, evaluations, traces) are removed
    /// first, other files are left alone. Without it such a directory is refused.
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// Where to train.
    #[arg(long, value_enum, default_value_t = DeviceArg::Auto)]
    pub device: DeviceArg,
    /// Train M networks, with the training seeds seed, seed + 1, …, seed + M − 1, into
    /// RUN_DIR/members/m0 … and make RUN_DIR their ensemble checkpoint (`wiresort ensemble`):
    /// it executes their mean action. N = 1 MLP-BC at 200 demos: one network 57–69 %, three
    /// 77.5–83 % (docs/studies/mlp_chunks_mixture_ensembles.md). M times the training time.
    #[arg(long, value_name = "M", default_value_t = 1)]
    pub members: usize,
}

/// CLI mirror of [`wiresort_policy::Keep`].
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum KeepArg {
    /// The epoch of lowest validation loss.
    BestValid,
    /// The last epoch (at 200 demos MLP-BC's validation loss bottoms out early while its success
    /// keeps rising: docs/studies/mlp_chunks_mixture_ensembles.md).
    Last,
}

/// One training of a `train` command: where it writes, its seed, whether it continues.
pub struct Member<'a> {
    /// Its run directory.
    pub out: &'a Path,
    /// Its training seed.
    pub seed: u64,
    /// Continue the run in `out`.
    pub resume: bool,
}

impl CommonTrainArgs {
    /// The condition.
    pub fn condition(&self) -> Condition {
        match self.condition {
            CondArg::Obs => Condition::Obs,
            CondArg::ObsPhase => Condition::ObsPhase,
        }
    }

    /// The input normalisation.
    pub fn norm(&self) -> NormKind {
        if self.minmax { NormKind::Minmax } else { NormKind::Zscore }
    }

    /// The context options of obs+phase over the trainer's `defaults`.
    pub fn context(&self, defaults: ContextTraining) -> ContextTraining {
        ContextTraining {
            raw: self.raw_context || defaults.raw,
            dropout: self.context_dropout.unwrap_or(defaults.dropout),
        }
    }

    /// The optimisation settings; `keep`: the trainer's default for `--keep`.
    pub fn train_config(&self, keep: KeepArg) -> TrainConfig {
        TrainConfig {
            epochs: self.epochs,
            batch_size: self.batch_size,
            lr: self.lr,
            weight_decay: self.weight_decay,
            seed: self.seed,
            threads: self.threads,
            snapshot_every: self.snapshot_every,
            keep: match self.keep.unwrap_or(keep) {
                KeepArg::BestValid => wiresort_policy::Keep::BestValid,
                KeepArg::Last => wiresort_policy::Keep::Last,
            },
        }
    }

    /// Runs `train` with an epoch progress bar and prints its report; with `--members M` once per
    /// member (each resumable on its own), then writes the ensemble checkpoint.
    pub fn run(
        &self,
        train: impl Fn(
            &Member,
            tch::Device,
            &mut dyn FnMut(&EpochMetrics) -> ControlFlow<()>,
        ) -> Result<TrainReport, wiresort_policy::PolicyError>,
    ) -> Result<()> {
        if self.members <= 1 {
            if self.members == 0 {
                bail!("--members 0: an ensemble needs at least one member (1: a single network)");
            }
            let run =
                RunDir { dataset: &self.dataset, out: &self.out, resume: self.resume, force: self.force };
            let member = Member { out: &self.out, seed: self.seed, resume: self.resume };
            return run.train(self.device, self.epochs, |d, e| train(&member, d, e)).map(drop);
        }
        let members_dir = self.out.join(wiresort_policy::ensemble_checkpoint::MEMBERS);
        // --force clears a previous run of either kind (single-run files and members).
        prepare_run_dir(
            &self.out,
            &self.dataset,
            self.resume,
            self.force,
            wiresort_policy::checkpoint::META,
        )?;
        if self.force && !self.resume && members_dir.is_dir() {
            std::fs::remove_dir_all(&members_dir)
                .with_context(|| format!("removing {}", members_dir.display()))?;
        }
        let dirs: Vec<PathBuf> = (0..self.members).map(|k| members_dir.join(format!("m{k}"))).collect();
        for (k, dir) in dirs.iter().enumerate() {
            println!("member {} of {} (seed {})", k + 1, self.members, self.seed + k as u64);
            let resume = self.resume && dir.is_dir();
            let run = RunDir { dataset: &self.dataset, out: dir, resume, force: false };
            let member = Member { out: dir, seed: self.seed + k as u64, resume };
            run.train(self.device, self.epochs, |d, e| train(&member, d, e))?;
        }
        wiresort_policy::ensemble_checkpoint::save(&self.out, &dirs, true)?;
        println!("wrote the ensemble of {} members to {}", self.members, self.out.display());
        Ok(())
    }
}

/// Arguments of `train bc`.
#[derive(Args, Debug, Clone)]
pub struct TrainBcArgs {
    #[command(flatten)]
    common: CommonTrainArgs,
    /// Hidden widths of the MLP trunk, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "256,256,256")]
    hidden: Vec<usize>,
    /// Widths of a shared per-object encoder, comma separated (e.g. `64,64`): the same small MLP
    /// maps each stick's or wire's block of the observation before the trunk (`none`: flat input).
    /// Default: 64,64 on wire datasets (N = 2: 46 % flat → 73 %, docs/studies/learning_on_wires.md), none on sticks.
    #[arg(long, value_delimiter = ',', value_parser = parse_width)]
    object_encoder: Option<Vec<Option<usize>>>,
    /// Pool the object encodings (attention and max over the objects) instead of concatenating
    /// them: one network for any number of objects (`eval --objects N` at another N). Needs
    /// `--object-encoder` (default 64,64 with this flag) and `obs` conditioning.
    #[arg(long)]
    object_set: bool,
    /// A further dataset trained on together with --dataset (repeatable): more demos of the same
    /// task (another collection seed: N = 3 random went from 81 to 90 % with twice the demos), or,
    /// with `--object-set`, the same task at another object count (each minibatch's samples of
    /// one dataset go through the network together).
    #[arg(long, value_name = "FILE")]
    also_dataset: Vec<PathBuf>,
    /// Observation-noise augmentation: std of Gaussian noise added to every training batch's
    /// normalised observation (units of each value's std; not to the obs+phase one-hots).
    #[arg(long, default_value_t = 0.0)]
    obs_noise: f64,
    /// Keep an exponential moving average of the weights with this decay (e.g. 0.999, as
    /// DPFM-BC does) and validate, save and act with it; 0: the live weights.
    #[arg(long, default_value_t = 0.0)]
    ema_decay: f64,
    /// Action chunk `hH_eE`: the network predicts the next H actions from each observation
    /// (masked MSE past a demo's end) and the policy executes the first E before predicting
    /// again. N = 1 at 200 demos, six seeds: 63 % one action per step → 83 % with h4_e3
    /// (docs/studies/mlp_chunks_mixture_ensembles.md). Default: one action per step.
    #[arg(long, value_name = "hH_eE")]
    chunk: Option<wiresort_policy::chunks::ActionChunk>,
    /// Output head: a mixture of K diagonal Gaussians over the action (chunk), trained by its
    /// negative log-likelihood (robomimic's BC-GMM); the policy acts with the heaviest
    /// component's mean, so two answers in the demos for one state give one of them, not their
    /// average. N = 1 at 200 demos with `--chunk h4_e3`: one network 79.5 → 94.75 % with K = 2
    /// (two seeds / four seeds, test seed 1000), an ensemble of three 97 % (docs/studies/mlp_chunks_mixture_ensembles.md).
    /// Default: one tanh action trained by MSE.
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u64).range(1..))]
    gmm_modes: Option<u64>,
}

/// The object encoder's widths for `train bc`: as given, else the task's default (the task read
/// from the dataset).
fn object_encoder(arg: Option<&[Option<usize>]>, dataset: &std::path::Path) -> Result<Option<Vec<usize>>> {
    let widths: Vec<usize> = match arg {
        Some(w) => w.iter().flatten().copied().collect(),
        None => wiresort_dataset::DemoFile::open(dataset)?.meta().env_config.task.default_object_encoder(),
    };
    Ok(Some(widths).filter(|w| !w.is_empty()))
}

/// Arguments of `train dpfm`.
#[derive(Args, Debug)]
pub struct TrainDpfmArgs {
    #[command(flatten)]
    common: CommonTrainArgs,
    /// Chunking `hH_eE_iI`: predict H actions, execute E, re-plan; I Euler steps
    /// (the study: h8_e4_i20 for N=1, h4_e1_i10 for N=2).
    #[arg(long, default_value = "h8_e4_i20")]
    config: ChunkConfig,
    /// U-Net channels per level, comma separated (Chi et al.: 256,512,1024; measured trade-offs in
    /// docs/studies/dpfm_bc.md).
    #[arg(long, value_delimiter = ',', default_value = "32,64,128")]
    channels: Vec<usize>,
    /// Hidden widths of the Mish MLP encoding the policy input before FiLM, comma separated
    /// (`none`: the raw input feeds FiLM as in Chi et al.).
    #[arg(long, value_delimiter = ',', default_value = "256,256", value_parser = parse_width)]
    cond_mlp: Vec<Option<usize>>,
    /// Widths of a shared per-object encoder in front of --cond-mlp, comma separated (e.g.
    /// `64,64`; as `train bc --object-encoder`; `none` or left out: the flat input).
    #[arg(long, value_delimiter = ',', value_parser = parse_width)]
    object_encoder: Option<Vec<Option<usize>>>,
    /// Truncate training chunks at phase boundaries (masked out of the loss).
    #[arg(long)]
    stop_at_boundary: bool,
    /// Final EMA decay of the evaluated weights.
    #[arg(long, default_value_t = 0.999)]
    ema_decay: f64,
}

/// Arguments of `eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Run directory of a trained policy.
    #[arg(long, value_name = "RUN_DIR", conflicts_with = "policy")]
    checkpoint: Option<PathBuf>,
    /// Evaluate the scripted expert instead (`oracle`).
    #[arg(long, value_parser = ["oracle"])]
    policy: Option<String>,
    /// Stick order of the expert (with --policy oracle) [default: fixed].
    #[arg(long, value_enum, conflicts_with = "checkpoint")]
    order: Option<Order>,
    /// Task (with --policy oracle; a checkpoint evaluates on the task it was trained for, and
    /// --objects or --config that contradict it are refused).
    #[command(flatten)]
    task: TaskArgs,
    /// Episodes.
    #[arg(long, default_value_t = 100)]
    episodes: usize,
    /// Evaluation seed (held-out resets: the `eval_reset` substream).
    #[arg(long, default_value_t = 1000)]
    seed: u64,
    /// Parallel workers (0: one per core).
    #[arg(long, default_value_t = 0)]
    workers: usize,
    /// Action chunks (DPFM, or MLP-BC trained with --chunk): execute this many actions per
    /// chunk instead of the trained E.
    #[arg(long, requires = "checkpoint")]
    exec: Option<usize>,
    /// MLP-BC trained with --chunk: predict at every step and execute the weighted mean of what
    /// the last H chunks say for the step, weight exp(−K·i) for the i-th oldest (ACT's temporal
    /// ensemble; K = 0 weights them equally).
    #[arg(long, value_name = "K", requires = "checkpoint", conflicts_with_all = ["exec", "euler_steps", "noise"])]
    temporal_ensemble: Option<f64>,
    /// DPFM only: Euler steps per chunk instead of the trained I.
    #[arg(long, requires = "checkpoint")]
    euler_steps: Option<usize>,
    /// DPFM only: initial noise of each re-plan: `fresh` (a new draw, as trained), `episode`
    /// (one draw reused for the whole episode), `zero`.
    #[arg(long, value_enum, requires = "checkpoint")]
    noise: Option<Noise>,
    #[command(flatten)]
    phase: super::phase::PhaseSourceArgs,
    /// Also score the phase labels on every rollout against their ground truth from privileged
    /// state (the expert's phase machine told the object order the rollout followed): the
    /// tracker's, and the --phase-model detector's when given (`phase_audit` in the report).
    #[arg(long)]
    phase_audit: bool,
    /// Also write the report to this JSON file (an existing file is refused unless --force).
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Replace --out if it exists.
    #[arg(long, requires = "out")]
    force: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// `wiresort ensemble`.
#[derive(Args, Debug)]
pub struct EnsembleArgs {
    /// Checkpoint directory to write (its `checkpoint.json` lists the members; their files are
    /// copied into it under members/).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Replace an ensemble checkpoint already in --out.
    #[arg(long)]
    force: bool,
    /// The members: BC checkpoints (MLP-BC or DPFM) of one dataset, e.g. runs with other
    /// training seeds, or snapshots.
    #[arg(value_name = "RUN_DIR", num_args = 2.., required = true)]
    members: Vec<PathBuf>,
}

/// Writes one checkpoint that acts with the mean action of several.
pub fn ensemble(args: &EnsembleArgs) -> Result<()> {
    wiresort_policy::ensemble_checkpoint::save(&args.out, &args.members, args.force)?;
    println!("wrote the ensemble of {} checkpoints to {}", args.members.len(), args.out.display());
    Ok(())
}

/// CLI mirror of [`NoiseMode`].
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum Noise {
    Fresh,
    Episode,
    Zero,
}

impl From<Noise> for NoiseMode {
    fn from(n: Noise) -> Self {
        match n {
            Noise::Fresh => NoiseMode::Fresh,
            Noise::Episode => NoiseMode::Episode,
            Noise::Zero => NoiseMode::Zero,
        }
    }
}

/// Trains MLP-BC.
pub fn bc(args: &TrainBcArgs) -> Result<()> {
    if let Some(mut shards) = super::sweep::collect_shards(&args.common.dataset)? {
        // A collect sweep: its first shard is the dataset, the others go with it.
        let mut a = args.clone();
        a.common.dataset = shards.remove(0);
        a.also_dataset.splice(0..0, shards);
        return bc(&a);
    }
    let c = &args.common;
    let cfg = BcConfig {
        condition: c.condition(),
        norm: c.norm(),
        context: c.context(BcConfig::default().context),
        train: c.train_config(KeepArg::Last),
        mlp: MlpConfig {
            hidden: args.hidden.clone(),
            object_encoder: match object_encoder(args.object_encoder.as_deref(), &c.dataset)? {
                None if args.object_set && args.object_encoder.is_none() => Some(vec![64, 64]),
                widths => widths,
            },
            object_set: args.object_set,
            chunk: args.chunk,
            head: args.gmm_modes.map_or(ActionHead::Tanh, |k| ActionHead::Gmm { modes: k as usize }),
        },
        obs_noise: args.obs_noise,
        ema_decay: args.ema_decay,
    };
    let datasets: Vec<&Path> =
        std::iter::once(c.dataset.as_path()).chain(args.also_dataset.iter().map(|p| p.as_path())).collect();
    c.run(|m, device, on_epoch| {
        let cfg = BcConfig { train: TrainConfig { seed: m.seed, ..cfg.train.clone() }, ..cfg.clone() };
        train_bc_on(&datasets, m.out, &cfg, device, m.resume, on_epoch)
    })
}

fn parse_width(s: &str) -> Result<Option<usize>, String> {
    if s == "none" {
        return Ok(None);
    }
    s.parse().map(Some).map_err(|_| format!("`{s}` is not a width (or `none`)"))
}

/// Trains DPFM-BC.
pub fn dpfm(args: &TrainDpfmArgs) -> Result<()> {
    let c = &args.common;
    let d = DpfmConfig::default();
    let cfg = DpfmConfig {
        condition: c.condition(),
        norm: c.norm(),
        model: DpfmModel {
            unet: UnetConfig {
                channels: args.channels.clone(),
                cond_mlp: args.cond_mlp.iter().flatten().copied().collect(),
                object_encoder: args
                    .object_encoder
                    .as_ref()
                    .map(|w| w.iter().flatten().copied().collect::<Vec<_>>())
                    .filter(|w| !w.is_empty()),
                ..d.model.unet.clone()
            },
            chunk: args.config,
        },
        stop_at_boundary: args.stop_at_boundary,
        context: c.context(d.context.clone()),
        ema_decay: args.ema_decay,
        train: c.train_config(KeepArg::BestValid),
        ..d
    };
    c.run(|m, device, on_epoch| {
        let cfg = DpfmConfig { train: TrainConfig { seed: m.seed, ..cfg.train.clone() }, ..cfg.clone() };
        train_dpfm(&c.dataset, m.out, &cfg, device, m.resume, on_epoch)
    })
}

/// The task a checkpoint in `dir` (trained for `sticks`) is evaluated on: the default task for
/// its stick count. `--objects` or `--config` that say otherwise are refused, never overridden.
pub fn checkpoint_task(
    task: &TaskArgs,
    dir: &std::path::Path,
    trained: wiresort_env::EnvConfig,
) -> Result<wiresort_env::EnvConfig> {
    checkpoint_task_at(task, dir, trained, false)
}

/// [`checkpoint_task`]; `any_count`: the policy runs at any object count (an object-set MLP),
/// so `--objects N` sets the count instead of contradicting the checkpoint.
pub fn checkpoint_task_at(
    task: &TaskArgs,
    dir: &std::path::Path,
    trained: wiresort_env::EnvConfig,
    any_count: bool,
) -> Result<wiresort_env::EnvConfig> {
    let sticks = trained.objects;
    if any_count
        && task.config.is_none()
        && task.task.is_none_or(|t| wiresort_env::TaskKind::from(t) == trained.task)
        && let Some(n) = task.objects
    {
        return trained.with_objects(n).with_context(|| format!("--objects {n} for {}", dir.display()));
    }
    if let Some(t) = task.task.map(wiresort_env::TaskKind::from).filter(|&t| t != trained.task) {
        bail!(
            "--task {} contradicts {}: it was trained on the {} task; leave --task out",
            t.name(),
            dir.display(),
            trained.task.name()
        );
    }
    if let Some(n) = task.objects.filter(|&n| n != sticks) {
        bail!(
            "--objects {n} contradicts {}: it was trained for {sticks} object(s); leave --objects out",
            dir.display()
        );
    }
    if let Some(c) = &task.config {
        let cfg = task.load()?;
        let (want, got) =
            (wiresort_env::ObsLayout::for_config(&trained), wiresort_env::ObsLayout::for_config(&cfg));
        if cfg.task != trained.task || got != want {
            bail!(
                "--config {} describes the {} task with {} object(s) ({} observation values), but {} was trained on the {} task with {sticks} ({})",
                c.display(),
                cfg.task.name(),
                cfg.objects,
                got.dim(),
                dir.display(),
                trained.task.name(),
                want.dim()
            );
        }
        return Ok(cfg);
    }
    Ok(trained)
}

/// Evaluates a checkpoint or the expert.
pub fn eval(args: &EvalArgs) -> Result<()> {
    if let Some(out) = &args.out {
        wiresort_io::check_new_file(out, args.force)?;
    }
    let (env_cfg, label) = match (&args.checkpoint, &args.policy) {
        (Some(dir), _) if wiresort_rl::is_rl_run(dir) => {
            let meta = wiresort_rl::policy::load_meta(dir)?;
            if args.exec.is_some()
                || args.euler_steps.is_some()
                || args.noise.is_some()
                || args.temporal_ensemble.is_some()
            {
                bail!(
                    "--exec/--euler-steps/--noise/--temporal-ensemble apply to BC checkpoints, not to RL runs"
                );
            }
            let cfg = checkpoint_task(&args.task, dir, meta.task())?;
            (
                cfg,
                format!(
                    "{} ({:?}, α {}, {} env steps)",
                    dir.display(),
                    meta.algo,
                    meta.alpha,
                    meta.env_steps
                ),
            )
        }
        (Some(dir), _) => {
            let meta = wiresort_policy::checkpoint::load_meta(dir)?;
            let cfg = checkpoint_task_at(&args.task, dir, meta.task(), meta.object_set())?;
            let overrides = match (args.exec, args.euler_steps, args.noise) {
                _ if args.temporal_ensemble.is_some() => {
                    format!(", temporal ensemble k {}", args.temporal_ensemble.unwrap_or_default())
                }
                (None, None, None) => String::new(),
                (e, i, n) => format!(
                    ", exec {}, Euler steps {}, noise {}",
                    e.map_or("as trained".into(), |v| v.to_string()),
                    i.map_or("as trained".into(), |v| v.to_string()),
                    n.map_or("fresh".into(), |v| format!("{v:?}").to_lowercase())
                ),
            };
            let members = match meta.members.len() {
                0 => String::new(),
                n => format!(", ensemble of {n}"),
            };
            (cfg, format!("{} ({}{overrides}{members})", dir.display(), meta.condition.name()))
        }
        (None, Some(_)) => (
            args.task.load()?,
            format!("oracle ({:?} order)", args.order.unwrap_or(Order::Fixed)).to_lowercase(),
        ),
        (None, None) => bail!("give --checkpoint RUN_DIR or --policy oracle"),
    };
    let phase = args.phase.spec()?;
    if phase == Some(wiresort_policy::PhaseSourceSpec::Tracker)
        && args.phase.phase_model.is_some()
        && !args.phase_audit
    {
        bail!(
            "--phase-source tracker with --phase-model: the detector would only be scored, which needs --phase-audit"
        );
    }
    if args.phase.phase_source.is_some() && args.checkpoint.is_none() {
        bail!(
            "--phase-source applies to a --checkpoint policy, not to the expert (audit a detector on the expert with --phase-audit --phase-model)"
        );
    }
    let label = match &phase {
        Some(wiresort_policy::PhaseSourceSpec::Learned(d)) => format!("{label}, phase from {}", d.display()),
        Some(wiresort_policy::PhaseSourceSpec::Hybrid(d)) => {
            format!("{label}, tracker phase, active object from {}", d.display())
        }
        _ => label,
    };
    tch::set_num_threads(1);
    let sticks = env_cfg.objects;
    let order_mode: wiresort_oracle::OrderMode = args.order.unwrap_or(Order::Fixed).into();
    // Execution overrides go to the MLP-BC or the DPFM loader by the checkpoint's model (read once).
    let mlp_checkpoint = args.checkpoint.as_deref().is_some_and(|dir| {
        !wiresort_rl::is_rl_run(dir)
            && wiresort_policy::checkpoint::load_meta(dir)
                .is_ok_and(|m| matches!(m.model, wiresort_policy::checkpoint::ModelConfig::MlpBc(_)))
    });
    let make_actor = || -> Result<Actor, EvalError> {
        match &args.checkpoint {
            Some(dir) => {
                let layout = wiresort_env::ObsLayout::for_config(&env_cfg);
                let mut p: Box<dyn wiresort_policy::Policy> = if args.exec.is_none()
                    && args.euler_steps.is_none()
                    && args.noise.is_none()
                    && args.temporal_ensemble.is_none()
                {
                    wiresort_rl::policy::load_any(dir, tch::Device::Cpu, &layout)
                        .map_err(|e| EvalError::Setup(e.to_string()))?
                } else if args.temporal_ensemble.is_some() || mlp_checkpoint {
                    if args.euler_steps.is_some() || args.noise.is_some() {
                        return Err(EvalError::Setup(format!(
                            "{}: --euler-steps/--noise apply to DPFM checkpoints, this is MLP-BC",
                            dir.display()
                        )));
                    }
                    let mut p = wiresort_policy::MlpPolicy::load(dir, tch::Device::Cpu)?;
                    p.check_layout(&layout)?;
                    p.set_execution(match (args.temporal_ensemble, args.exec) {
                        (Some(k), _) => wiresort_policy::ChunkExecution::Temporal(k),
                        // --exec is given on this branch.
                        (None, e) => wiresort_policy::ChunkExecution::Queue(e.unwrap_or(1)),
                    })?;
                    Box::new(p)
                } else {
                    let mut p = DpfmPolicy::load(dir, tch::Device::Cpu)?;
                    p.io().check_layout(&layout)?;
                    p.set_execution(args.exec, args.euler_steps)?;
                    p.set_noise(args.noise.map_or(NoiseMode::Fresh, NoiseMode::from));
                    Box::new(p)
                };
                if let Some(source) = &phase {
                    p.set_phase_source(source)?;
                }
                Ok(Actor::Learned(p))
            }
            // Random/paired order: episodes cycle through the permutations.
            None if order_mode == wiresort_oracle::OrderMode::Fixed => {
                Ok(Actor::Oracle(vec![(0..sticks).collect()]))
            }
            None => Ok(Actor::Oracle(wiresort_oracle::permutations(sticks))),
        }
    };
    let bar = episode_bar(args.episodes);
    let ok = AtomicUsize::new(0);
    let audit = args.phase_audit.then(|| wiresort_eval::Audit { detector: args.phase.phase_model.clone() });
    let report = evaluate_audited(
        &env_cfg,
        &make_actor,
        args.episodes,
        args.seed,
        args.workers,
        audit.as_ref(),
        &|r| {
            let s = ok.fetch_add(r.success as usize, Ordering::Relaxed) + r.success as usize;
            bar.inc_with(|n| format!("success {:.1} %", 100.0 * s as f64 / n as f64));
        },
    )?;
    bar.finish();
    let text = serde_json::to_string_pretty(&report)?;
    if let Some(out) = &args.out {
        wiresort_io::atomic_write_as(out, text.as_bytes(), wiresort_io::Existing::from_force(args.force))?;
    }
    if args.json {
        println!("{text}");
    } else {
        println!(
            "{label}: success {:.1} % over {} episodes (seed {}), return {:.1} ± {:.1}, length {:.1}",
            100.0 * report.success_rate,
            report.episodes,
            report.seed,
            report.return_mean,
            report.return_std,
            report.length_mean
        );
        if !report.failures_by_phase.is_empty() {
            println!("  failures by final phase: {:?}", report.failures_by_phase);
        }
        if let Some(a) = &report.phase_audit {
            for (name, scores) in [("physical events", &a.events), ("the expert's rules", &a.rules)] {
                let learned = match (&scores.learned, &scores.hybrid) {
                    (Some(l), Some(h)) => {
                        format!(
                            ", learned detector {:.2} %, hybrid {:.2} %",
                            100.0 * l.rate(),
                            100.0 * h.rate()
                        )
                    }
                    _ => String::new(),
                };
                println!(
                    "  phase labels vs {name} over {} steps: tracker {:.2} %{learned}",
                    scores.tracker.steps,
                    100.0 * scores.tracker.rate()
                );
            }
            println!("  the expert's rules vs physical events: {:.2} %", 100.0 * a.rules_vs_events.rate());
        }
    }
    Ok(())
}
