//! `wiresort`: simulate the wire-sorting task, benchmark it, and (in later stages) collect
//! demonstrations, train policies and evaluate them. Thin: parses arguments, loads configs and
//! calls the library crates.

mod commands;
mod progress;
mod table;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use wiresort_env::EnvConfig;

/// Train robot arms to sort wire-like objects: MuJoCo Panda + sticks, scripted expert,
/// behaviour cloning and residual RL.
#[derive(Parser, Debug)]
#[command(name = "wiresort", version, about, long_about = None, propagate_version = true)]
struct Cli {
    /// No progress bars or progress lines (results and errors are still printed).
    #[arg(long, global = true)]
    quiet: bool,
    /// No TensorBoard event files beside the training commands' metrics.jsonl (written by
    /// default: `tensorboard --logdir runs/` shows a run while it trains).
    #[arg(long, global = true)]
    no_tensorboard: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Inspect the environment or run an action sequence through it.
    #[command(subcommand)]
    Env(EnvCommand),
    /// Measure throughput.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Record expert demonstrations into an HDF5 dataset (robomimic layout).
    Collect(commands::dataset::CollectArgs),
    /// Inspect or replay a dataset.
    #[command(subcommand)]
    Dataset(DatasetCommand),
    /// Train a policy from demonstrations.
    #[command(subcommand)]
    Train(TrainCommand),
    /// Run a grid of trainings (or evaluations, or dataset shards) over seeds, here or on Slurm,
    /// and summarise each point.
    #[command(subcommand)]
    Sweep(SweepCommand),
    /// The whole pipeline (collect → BC → residual RL → eval → report), resumable; `--config
    /// quick` is a real N = 1 run of about 8 minutes, `n1`/`n2` the study's tasks (hours).
    Pipeline(commands::pipeline::PipelineArgs),
    /// Render rollouts of a policy (or the expert) to GIFs with MuJoCo's offscreen renderer.
    Render(commands::render::RenderArgs),
    /// Write report.md and PNG plots for a run or pipeline directory.
    Report(commands::report::ReportArgs),
    /// Evaluate a trained policy (or the expert) on held-out seeds.
    Eval(commands::learn::EvalArgs),
    /// Compare two policies evaluated on the same resets (e.g. a refined policy and its base):
    /// success with 95 % Wilson intervals, the resets B fixes and breaks, the exact McNemar p,
    /// and the failures by phase of each.
    Compare(commands::report::CompareArgs),
    /// Make one checkpoint of several BC checkpoints of one dataset (e.g. training seeds) that
    /// executes their mean action: at 200 demos three N = 1 MLP-BC networks reach 77.5–83 %
    /// where each alone reaches 57–69 %.
    Ensemble(commands::learn::EnsembleArgs),
    /// Run the scripted 8-phase expert and report its success, lengths, phase durations and
    /// the phase tracker's agreement with its labels.
    #[command(subcommand)]
    Oracle(OracleCommand),
    /// The quick-start job: reset the env, run a scripted pick of stick 0, print what happened
    /// and an environment benchmark.
    Demo(commands::demo::DemoArgs),
}

#[derive(Subcommand, Debug)]
enum EnvCommand {
    /// Print observation/action dimensions and the observation index map.
    Info(commands::env::InfoArgs),
    /// Apply an action sequence (CSV or NPY, one 7-D action per row) from one reset and write
    /// the observations (CSV or NPY; row 0 after reset, row k after action k−1).
    Rollout(commands::env::RolloutArgs),
}

#[derive(Subcommand, Debug)]
enum DatasetCommand {
    /// Demos, transitions, obs dim, success rate, order balance, phase histogram, metadata.
    Info(commands::dataset::InfoArgs),
    /// Replay a demo's stored states and actions and report the largest deviation.
    Replay(commands::dataset::ReplayArgs),
    /// How often action chunks (horizon H, re-planning every E steps) cross a phase boundary.
    Chunks(commands::dataset::ChunksArgs),
    /// Per-step agreement of the phase tracker and of learned phase detectors with the
    /// dataset's expert (phase, active object) labels.
    PhaseAccuracy(commands::phase::PhaseAccuracyArgs),
    /// Write a dataset in another ecosystem's format: a LeRobotDataset v3.0 directory (Parquet
    /// tables, MP4 videos rendered from the stored simulator states) that LeRobot loads with
    /// `LeRobotDataset(repo_id, root=DIR)`.
    Export(commands::dataset::ExportArgs),
}

#[derive(Subcommand, Debug)]
enum TrainCommand {
    /// MLP behaviour cloning (3×256 ReLU, tanh head, MSE, AdamW, cosine schedule).
    Bc(commands::learn::TrainBcArgs),
    /// DPFM-BC: flow-matching action chunks with a conditional 1-D temporal U-Net (EMA weights,
    /// Euler sampling; configs `hH_eE_iI`).
    Dpfm(commands::learn::TrainDpfmArgs),
    /// Residual TD3 on a frozen BC policy: a = clip(a_base + α·π(s, a_base)), critic ensemble,
    /// n-step returns, demos mixed into every batch.
    Residual(commands::rl::TrainResidualArgs),
    /// SAC learning the whole action, replay seeded with the same demonstrations.
    Sac(commands::rl::TrainSacArgs),
    /// A learned phase detector (GRU or causal TCN over the observation history) from the
    /// dataset's expert labels; a drop-in for the phase tracker (`--phase-model`).
    Phase(commands::phase::TrainPhaseArgs),
}

#[derive(Subcommand, Debug)]
enum SweepCommand {
    /// Run a `train …`, `eval …` or `collect …` command over seeds and a grid of its flags, one
    /// run dir (or dataset shard) per point, here or as a Slurm job array; again to continue
    /// (done points are skipped, interrupted ones resume).
    Run(Box<commands::sweep::SweepRunArgs>),
    /// Residual TD3 over residual scales × offline fractions × seeds (`sweep run` of
    /// `train residual`).
    Residual(Box<commands::rl::SweepResidualArgs>),
    /// Pending / running / done / failed per point (state files, squeue, scontrol, sacct).
    Status(commands::sweep::SweepDirArgs),
    /// Mean, standard deviation and 95 % interval across seeds per grid point (summary.json and
    /// a table; `wiresort report DIR` plots it).
    Summary(commands::sweep::SweepDirArgs),
    /// Run one point of a sweep: what each Slurm array task runs.
    Task(commands::sweep::SweepTaskArgs),
}

#[derive(Subcommand, Debug)]
enum OracleCommand {
    /// Success rate, episode lengths, phase durations and tracker agreement over many episodes.
    Stats(commands::oracle::StatsArgs),
}

#[derive(Subcommand, Debug)]
enum BenchCommand {
    /// Control steps per second with random actions (per wall second and per CPU second).
    Env(commands::bench::BenchEnvArgs),
    /// Behaviour-cloning training steps per second (MLP or DPFM U-Net), as compared with PyTorch
    /// by `bench/train_vs_pytorch.sh`.
    Train(commands::bench::BenchTrainArgs),
    /// RL update throughput (study vs CPU preset, f32 vs bf16) against the matmul peak.
    Rl(commands::bench::BenchRlArgs),
    /// The whole residual TD3 loop (env stepping, base inference, actor, updates): env steps per
    /// second per preset and environment count.
    Residual(commands::bench::BenchResidualArgs),
}

/// The task to simulate.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskArg {
    /// Rigid sticks to goal poses (the reference study's task).
    Sticks,
    /// Deformable wires from a clamped bundle into the slots of a comb.
    Cables,
}

impl From<TaskArg> for wiresort_env::TaskKind {
    fn from(t: TaskArg) -> Self {
        match t {
            TaskArg::Sticks => wiresort_env::TaskKind::Sticks,
            TaskArg::Cables => wiresort_env::TaskKind::Cables,
        }
    }
}

/// Options that select the task configuration (shared by the commands that build an env).
#[derive(Args, Debug, Clone)]
pub struct TaskArgs {
    /// The task: `sticks` (default) or `cables` (wires; its defaults: docs/environment.md). With
    /// --config, the file's `task` must agree.
    #[arg(long, value_enum)]
    pub task: Option<TaskArg>,
    /// Number of objects (sticks, or wires with --task cables; 1..=8). Overrides the config
    /// file's count; every setting the file leaves out follows it (horizon, comb, regions).
    #[arg(long, visible_alias = "wires", alias = "sticks")]
    pub objects: Option<usize>,
    /// Task configuration as JSON (fields of `EnvConfig`; unknown keys are errors).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

impl TaskArgs {
    /// The resolved, validated configuration: the file's fields (if any) with the count of
    /// `--objects`, every other field at the task's default for that count
    /// ([`EnvConfig::resolve`]).
    pub fn load(&self) -> Result<EnvConfig> {
        let mut fields = match &self.config {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("cannot read config {}", path.display()))?;
                match serde_json::from_str::<serde_json::Value>(&text) {
                    Ok(serde_json::Value::Object(m)) => m,
                    Ok(_) => anyhow::bail!(
                        "invalid config {}: expected a JSON object of EnvConfig fields",
                        path.display()
                    ),
                    Err(e) => anyhow::bail!("invalid config {}: config: {e}", path.display()),
                }
            }
            None => serde_json::Map::new(),
        };
        if let Some(n) = self.objects {
            wiresort_env::resolve::set_count(&mut fields, n);
        }
        let task = self.task.map(wiresort_env::TaskKind::from);
        let cfg =
            EnvConfig::resolve(task.unwrap_or_default(), &fields).with_context(|| match &self.config {
                Some(path) => format!("invalid config {}", path.display()),
                None => "invalid task options".to_string(),
            })?;
        if let Some(t) = task
            && t != cfg.task
        {
            anyhow::bail!(
                "--task {} contradicts the config file's task `{}`; leave --task out or edit the file",
                t.name(),
                cfg.task.name()
            );
        }
        Ok(cfg)
    }
}

/// Runs a wiresort command given as arguments (without the program name) in this process: how
/// a sweep runs its points.
pub(crate) fn dispatch(args: &[String]) -> Result<()> {
    let cli = Cli::try_parse_from(std::iter::once("wiresort".to_string()).chain(args.iter().cloned()))
        .map_err(|e| anyhow::anyhow!("wiresort {}: {}", args.join(" "), e.render().to_string().trim()))?;
    let (quiet, tensorboard) = (progress::quiet(), wiresort_io::metrics::tensorboard());
    let result =
        run(Cli { quiet: cli.quiet || quiet, no_tensorboard: cli.no_tensorboard || !tensorboard, ..cli });
    progress::set_quiet(quiet);
    wiresort_io::metrics::set_tensorboard(tensorboard);
    result
}

fn run(cli: Cli) -> Result<()> {
    progress::set_quiet(cli.quiet);
    wiresort_io::metrics::set_tensorboard(!cli.no_tensorboard);
    match cli.command {
        Command::Env(EnvCommand::Info(a)) => commands::env::info(&a),
        Command::Env(EnvCommand::Rollout(a)) => commands::env::rollout(&a),
        Command::Bench(BenchCommand::Env(a)) => commands::bench::env(&a),
        Command::Bench(BenchCommand::Train(a)) => commands::bench::train(&a),
        Command::Bench(BenchCommand::Rl(a)) => commands::bench::rl(&a),
        Command::Bench(BenchCommand::Residual(a)) => commands::bench::residual(&a),
        Command::Collect(a) => commands::dataset::run_collect(&a),
        Command::Dataset(DatasetCommand::Info(a)) => commands::dataset::info(&a),
        Command::Dataset(DatasetCommand::Replay(a)) => commands::dataset::run_replay(&a),
        Command::Dataset(DatasetCommand::Chunks(a)) => commands::dataset::chunks(&a),
        Command::Dataset(DatasetCommand::Export(a)) => commands::dataset::export(&a),
        Command::Dataset(DatasetCommand::PhaseAccuracy(a)) => commands::phase::accuracy(&a),
        Command::Train(TrainCommand::Bc(a)) => commands::learn::bc(&a),
        Command::Train(TrainCommand::Dpfm(a)) => commands::learn::dpfm(&a),
        Command::Train(TrainCommand::Residual(a)) => commands::rl::residual(&a),
        Command::Train(TrainCommand::Sac(a)) => commands::rl::sac(&a),
        Command::Train(TrainCommand::Phase(a)) => commands::phase::train(&a),
        Command::Sweep(SweepCommand::Run(a)) => commands::sweep::run(&a),
        Command::Sweep(SweepCommand::Residual(a)) => commands::rl::sweep(&a),
        Command::Sweep(SweepCommand::Status(a)) => commands::sweep::status(&a),
        Command::Sweep(SweepCommand::Summary(a)) => commands::sweep::summary(&a),
        Command::Sweep(SweepCommand::Task(a)) => commands::sweep::task(&a),
        Command::Eval(a) => commands::learn::eval(&a),
        Command::Compare(a) => commands::report::compare(&a),
        Command::Ensemble(a) => commands::learn::ensemble(&a),
        Command::Pipeline(a) => commands::pipeline::run(&a),
        Command::Report(a) => commands::report::run(&a),
        Command::Render(a) => commands::render::run(&a),
        Command::Oracle(OracleCommand::Stats(a)) => commands::oracle::stats(&a),
        Command::Demo(a) => commands::demo::run(&a),
    }
}

/// Keeps freed tensor memory in the heap for reuse. With glibc's defaults every tensor above the
/// (dynamic) mmap threshold is a fresh `mmap`, and touching its pages again costs page faults on
/// every training step: at the study's RL sizes (4 MB activations) a `wiresort bench rl` run took
/// 480k–670k page faults, with this 55k–58k, and the study's updates per env step went from 230
/// to 208 ms in f32 and from 162 to 128 ms in bf16 (together with a cheaper advantage diagnostic;
/// docs/studies/rl_update_throughput.md). Allocations up to 32 MB (glibc's cap) now come from the heap, which is
/// trimmed only above 1 GiB free.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn tune_allocator() {
    // SAFETY: mallopt only sets allocator parameters; called before any other thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn tune_allocator() {}

fn main() -> ExitCode {
    // Behave like other command-line tools when the reader of stdout goes away (`| head`):
    // end quietly instead of panicking on a broken pipe.
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    tune_allocator();
    // Ctrl-C / SIGTERM remove the temporary files of unfinished outputs before exiting.
    wiresort_io::install_signal_cleanup();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
