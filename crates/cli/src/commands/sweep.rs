//! `sweep run|status|summary|task`: any `train …`, `eval …` or `collect …` command over a grid of its flags ×
//! seeds, launched here (one point after another) or on Slurm (one job array), followed and
//! summarised across seeds. The engine's data (spec, state files, Slurm calls, statistics) is in
//! `wiresort-sweep`; this module runs points through the CLI's own dispatch.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use wiresort_sweep::slurm::{self, SlurmOptions};
use wiresort_sweep::spec::{CommandKind, run_dir, shard_file};
use wiresort_sweep::state::point_result;
use wiresort_sweep::{Axis, FinalEval, Point, PointState, PointStatus, SweepSpec};

/// Where the points run.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Launcher {
    /// Here, one point after another (two trainings at once would fight for the same cores).
    Local,
    /// A Slurm job array through `sbatch`, one array task per point not done yet.
    Slurm,
}

/// Seeds, final evaluation and launcher of a sweep (shared by `sweep run` and `sweep residual`).
#[derive(Args, Debug, Clone)]
pub struct LaunchArgs {
    /// Seeds: every grid point runs once per seed (the training seed; a training point with seed
    /// s is evaluated on --eval-seed + s, so the held-out episodes vary too).
    #[arg(long, value_delimiter = ',', default_value = "0")]
    pub seeds: Vec<u64>,
    /// Episodes of each training point's final evaluation.
    #[arg(long, default_value_t = 100)]
    pub final_episodes: usize,
    /// Evaluation seed of training seed 0 (held-out resets).
    #[arg(long, default_value_t = 1000)]
    pub eval_seed: u64,
    /// Where the points run.
    #[arg(long, value_enum, default_value_t = Launcher::Local)]
    pub launcher: Launcher,
    /// Slurm: partition (`sbatch --partition`).
    #[arg(long, help_heading = "Slurm")]
    pub partition: Option<String>,
    /// Slurm: time limit of each array task (`sbatch --time`, e.g. `04:00:00`).
    #[arg(long, help_heading = "Slurm")]
    pub time: Option<String>,
    /// Slurm: CPUs of each array task (`--cpus-per-task`; the task uses as many threads)
    /// [default: the threads of a point].
    #[arg(long, help_heading = "Slurm")]
    pub cpus_per_task: Option<usize>,
    /// Slurm: memory of each array task (`sbatch --mem`, e.g. `8G`).
    #[arg(long, help_heading = "Slurm")]
    pub mem: Option<String>,
    /// Slurm: a further sbatch argument, as given (repeatable), e.g. `--sbatch-arg=--qos=long`.
    #[arg(long = "sbatch-arg", value_name = "ARG", allow_hyphen_values = true, help_heading = "Slurm")]
    pub sbatch_args: Vec<String>,
}

impl LaunchArgs {
    fn slurm(&self, threads: usize) -> Result<Option<SlurmOptions>> {
        let opts = SlurmOptions {
            partition: self.partition.clone(),
            time: self.time.clone(),
            cpus_per_task: self.cpus_per_task.unwrap_or(threads),
            mem: self.mem.clone(),
            extra: self.sbatch_args.clone(),
        };
        match self.launcher {
            Launcher::Slurm => Ok(Some(opts)),
            Launcher::Local => {
                let given = opts.partition.is_some()
                    || opts.time.is_some()
                    || self.cpus_per_task.is_some()
                    || opts.mem.is_some()
                    || !opts.extra.is_empty();
                if given {
                    bail!("--partition/--time/--cpus-per-task/--mem/--sbatch-arg apply to --launcher slurm");
                }
                Ok(None)
            }
        }
    }

    /// The final evaluation of a command's points (`None` for `eval …`).
    pub fn final_eval(&self, command: &[String]) -> Option<FinalEval> {
        (command.first().map(String::as_str) == Some("train"))
            .then_some(FinalEval { episodes: self.final_episodes, seed: self.eval_seed })
    }
}

/// Arguments of `sweep run`.
#[derive(Args, Debug)]
pub struct SweepRunArgs {
    /// Sweep directory: sweep.json, one run dir per point, points/ (state and evaluation of each
    /// point), slurm/ (scripts, logs, submissions). Running the same sweep again continues it:
    /// points that are done are skipped, interrupted ones resume from their checkpoint.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// A grid axis: a flag of the command and its values (repeatable; the grid is their product),
    /// e.g. `--grid epochs=20,40 --grid lr=1e-3,3e-4`.
    #[arg(long = "grid", value_name = "FLAG=V1,V2")]
    pub grid: Vec<String>,
    #[command(flatten)]
    pub launch: LaunchArgs,
    /// Threads of each point (libtorch threads of a training, workers of an evaluation; on Slurm
    /// the array tasks' CPUs unless --cpus-per-task says otherwise).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// The wiresort command of every point, after `--`, without --out and --seed (the sweep
    /// sets them), e.g. `-- train bc --dataset demos.h5 --epochs 40` or `-- collect --task
    /// cables --wires 3 --episodes 250` (one shard per seed: `train bc --dataset DIR` takes them).
    #[arg(last = true, required = true, value_name = "COMMAND")]
    pub command: Vec<String>,
}

/// Arguments of `sweep status` and `sweep summary`.
#[derive(Args, Debug)]
pub struct SweepDirArgs {
    /// Sweep directory (with sweep.json).
    pub dir: PathBuf,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `sweep task`.
#[derive(Args, Debug)]
pub struct SweepTaskArgs {
    /// Sweep directory (with sweep.json).
    pub dir: PathBuf,
    /// Index of the point (`$SLURM_ARRAY_TASK_ID`).
    #[arg(long)]
    pub index: usize,
}

/// `sweep run`.
pub fn run(a: &SweepRunArgs) -> Result<()> {
    let axes = a.grid.iter().map(|g| Axis::parse(g)).collect::<Result<Vec<_>, _>>()?;
    let final_eval = a.launch.final_eval(&a.command);
    let spec =
        SweepSpec::new(a.command.clone(), axes, a.launch.seeds.clone(), a.threads, final_eval, cwd()?)?;
    launch(&spec, &a.out, &a.launch, &[])
}

fn cwd() -> Result<PathBuf> {
    std::env::current_dir().context("reading the working directory")
}

/// Writes (or checks against) the sweep's spec in `dir`, writes `files` (name, bytes) the points
/// read, and runs or submits every point that is not done. Every point runs with the spec's
/// threads (on Slurm: --cpus-per-task, default those threads).
pub fn launch(spec: &SweepSpec, dir: &Path, launch: &LaunchArgs, files: &[(&str, &[u8])]) -> Result<()> {
    let slurm_opts = launch.slurm(spec.threads)?;
    let dir = absolute(dir)?;
    claim_dir(spec, &dir)?;
    for (name, bytes) in files {
        wiresort_io::atomic_write(&dir.join(name), bytes)?;
    }
    let todo: Vec<&Point> = spec.points.iter().filter(|p| !is_done(spec, &dir, p)).collect();
    println!(
        "sweep {}: {} points ({} grid points × {} seeds), {} to run",
        dir.display(),
        spec.points.len(),
        spec.points.len() / spec.seeds.len(),
        spec.seeds.len(),
        todo.len()
    );
    match slurm_opts {
        None => {
            let mut failed = Vec::new();
            for p in todo {
                println!("== point {} ({}/{})", p.name, p.index + 1, spec.points.len());
                if let Err(e) = run_point(spec, &dir, p) {
                    eprintln!("point {} failed: {e:#}", p.name);
                    failed.push(p.name.clone());
                }
            }
            print_summary(spec, &dir)?;
            if !failed.is_empty() {
                bail!(
                    "{} point(s) failed: {}; run the sweep again to retry them",
                    failed.len(),
                    failed.join(", ")
                );
            }
        }
        Some(opts) => {
            let active = active_tasks(&dir)?;
            let submit: Vec<usize> = todo.iter().map(|p| p.index).filter(|i| !active.contains(i)).collect();
            if submit.is_empty() {
                println!(
                    "nothing to submit: every point is done, queued or running (`wiresort sweep status {}`)",
                    dir.display()
                );
                return Ok(());
            }
            let exe = std::env::current_exe().context("locating the wiresort binary")?;
            let sub = slurm::submit(&dir, &spec.cwd, &exe, &submit, &opts)?;
            println!(
                "submitted array job {} ({} tasks: {}); follow it with `wiresort sweep status {}`",
                sub.job,
                submit.len(),
                slurm::array_ranges(&submit),
                dir.display()
            );
        }
    }
    Ok(())
}

fn absolute(dir: &Path) -> Result<PathBuf> {
    Ok(if dir.is_absolute() { dir.to_path_buf() } else { cwd()?.join(dir) })
}

/// The sweep dir must be new, empty, or hold this very sweep.
fn claim_dir(spec: &SweepSpec, dir: &Path) -> Result<()> {
    let spec_path = dir.join(wiresort_sweep::spec::SPEC_JSON);
    if spec_path.is_file() {
        let stored = SweepSpec::load(dir)?;
        if &stored != spec {
            let what = if stored.command != spec.command {
                format!("command {:?} vs {:?}", stored.command, spec.command)
            } else if stored.cwd != spec.cwd {
                format!("working directory {} vs {}", stored.cwd.display(), spec.cwd.display())
            } else {
                "grid, seeds or final evaluation".into()
            };
            bail!(
                "{} describes another sweep ({what}); give the same command and options to continue it, or choose another --out",
                spec_path.display()
            );
        }
        return Ok(());
    }
    if dir.is_dir() && std::fs::read_dir(dir)?.next().is_some() {
        bail!("{} exists, is not empty and holds no sweep.json; choose another --out", dir.display());
    }
    spec.save(dir)?;
    Ok(())
}

fn is_done(spec: &SweepSpec, dir: &Path, p: &Point) -> bool {
    matches!(PointState::load(dir, p), Ok(Some(s)) if s.status == PointStatus::Done)
        && match spec.kind {
            CommandKind::Collect => shard_file(dir, p).is_file(),
            _ => matches!(point_result(dir, p), Ok(Some(_))),
        }
}

/// Point indices whose latest Slurm task is queued or running.
fn active_tasks(dir: &Path) -> Result<Vec<usize>> {
    let subs = slurm::submissions(dir)?;
    if subs.is_empty() {
        return Ok(vec![]);
    }
    let jobs: Vec<String> = subs.iter().map(|s| s.job.clone()).collect();
    let states = slurm::task_states(&jobs)?;
    Ok(slurm::latest_tasks(&subs)
        .into_iter()
        .filter(|(_, task)| states.get(task).is_some_and(|s| slurm::is_active(s)))
        .map(|(i, _)| i)
        .collect())
}

/// `sweep task`: runs one point (what each array task does).
pub fn task(a: &SweepTaskArgs) -> Result<()> {
    let dir = absolute(&a.dir)?;
    let spec = SweepSpec::load(&dir)?;
    let p = spec.point(a.index)?.clone();
    std::env::set_current_dir(&spec.cwd)
        .with_context(|| format!("entering the sweep's working directory {}", spec.cwd.display()))?;
    run_point(&spec, &dir, &p)
}

/// The shard files of the `collect` sweep in `dir`, when `dir` is one (`None` for a dataset
/// file); an error when a shard is missing, naming the sweep to continue.
pub fn collect_shards(dir: &Path) -> Result<Option<Vec<PathBuf>>> {
    if !dir.join(wiresort_sweep::spec::SPEC_JSON).is_file() {
        return Ok(None);
    }
    let spec = SweepSpec::load(dir)?;
    if spec.kind != CommandKind::Collect {
        bail!(
            "{} is a sweep of `{}`, not of `collect`: give a dataset file or a collect sweep",
            dir.display(),
            spec.command.join(" ")
        );
    }
    let files = wiresort_sweep::spec::shard_files(&spec, dir);
    if let Some(missing) = files.iter().find(|f| !f.is_file()) {
        bail!(
            "{}: shard {} is not collected yet; finish the sweep first (run the same `wiresort sweep run` again, or `wiresort sweep status {}`)",
            dir.display(),
            missing.display(),
            dir.display()
        );
    }
    Ok(Some(files))
}

/// The shards of a `collect` sweep: demos and transitions of each one written, and how to train
/// on them together.
fn print_shards(spec: &SweepSpec, dir: &Path) -> Result<()> {
    let (mut demos, mut transitions, mut done) = (0usize, 0u64, 0usize);
    for p in &spec.points {
        let path = shard_file(dir, p);
        if !path.is_file() {
            println!("{:<24} not collected yet", p.name);
            continue;
        }
        // The file's own counts: nothing of its demos is read.
        let f = wiresort_dataset::DemoFile::open(&path)?;
        println!("{:<24} {:>6} demos {:>9} transitions  {}", p.name, f.len(), f.total(), path.display());
        (demos, transitions, done) = (demos + f.len(), transitions + f.total(), done + 1);
    }
    println!(
        "{done} of {} shards: {demos} demos, {transitions} transitions; train on them together with `wiresort train bc --dataset {}`",
        spec.points.len(),
        dir.display()
    );
    Ok(())
}

/// Runs a point's command and, for a training, its final evaluation, recording its state. A
/// point whose run dir holds its trainer's resumable state resumes from it; one that only left
/// other files starts over (`--force`); a finished training is not run again; a done point, or
/// one that another process is running (its lock is held), is left alone.
fn run_point(spec: &SweepSpec, dir: &Path, p: &Point) -> Result<()> {
    let Some(_lock) = wiresort_sweep::state::lock_point(dir, p)? else {
        println!("point {} is being run by another process (its lock is held); left alone", p.name);
        return Ok(());
    };
    if is_done(spec, dir, p) {
        println!("point {} is done", p.name);
        return Ok(());
    }
    let prev = PointState::load(dir, p)?;
    let attempts = prev.as_ref().map_or(0, |s| s.attempts) + 1;
    let mut trained = prev.as_ref().is_some_and(|s| s.trained || s.status == PointStatus::Trained);
    PointState::now(PointStatus::Running, attempts, trained).save(dir, p)?;
    let threads = spec.threads.to_string();
    let result = (|| -> Result<()> {
        let mut args = spec.point_args(dir, p);
        match spec.kind {
            CommandKind::Train => {
                if !trained {
                    let run = run_dir(dir, p);
                    if run.join(resume_marker(&spec.command)?).is_file() {
                        println!(
                            "point {}: resuming {} from its checkpoint (attempt {attempts})",
                            p.name,
                            run.display()
                        );
                        args.push("--resume".into());
                    } else if run.is_dir() && std::fs::read_dir(&run)?.next().is_some() {
                        args.push("--force".into());
                    }
                    args.extend(["--threads".into(), threads.clone()]);
                    crate::dispatch(&args)?;
                    trained = true;
                    PointState::now(PointStatus::Trained, attempts, trained).save(dir, p)?;
                }
                let eval = spec.final_eval_args(dir, p).expect("a training sweep has its final evaluation");
                crate::dispatch(&eval)?;
            }
            CommandKind::Eval => {
                args.extend(["--force".into(), "--workers".into(), threads.clone()]);
                crate::dispatch(&args)?;
            }
            CommandKind::Collect => {
                // A shard is written atomically: one that exists is complete (an interrupted
                // collection left none and runs again from its first episode).
                if !shard_file(dir, p).is_file() {
                    args.extend(["--workers".into(), threads.clone()]);
                    crate::dispatch(&args)?;
                }
            }
        }
        Ok(())
    })();
    match result {
        Ok(()) => PointState::now(PointStatus::Done, attempts, trained).save(dir, p)?,
        Err(e) => {
            let mut s = PointState::now(PointStatus::Failed, attempts, trained);
            s.error = Some(format!("{e:#}"));
            s.save(dir, p)?;
            return Err(e).with_context(|| format!("point {}", p.name));
        }
    }
    Ok(())
}

/// The file whose presence in a run dir means the trainer can `--resume` it (written last, after
/// every other part of the state).
fn resume_marker(command: &[String]) -> Result<&'static str> {
    Ok(match command.get(1).map(String::as_str) {
        Some("bc" | "dpfm") => wiresort_policy::fit::TRAIN_STATE,
        Some("residual" | "sac") => wiresort_rl::train::STATE_JSON,
        other => bail!("sweep: no resumable trainer `train {}`", other.unwrap_or("")),
    })
}

/// What a point is doing, from its state file and (for Slurm) the scheduler.
#[derive(Debug, serde::Serialize)]
struct PointView {
    point: String,
    status: String,
    slurm_task: Option<String>,
    slurm_state: Option<String>,
    attempts: u32,
    success: Option<f64>,
    error: Option<String>,
}

fn views(spec: &SweepSpec, dir: &Path) -> Result<Vec<PointView>> {
    let subs = slurm::submissions(dir)?;
    let tasks = slurm::latest_tasks(&subs);
    let states = if subs.is_empty() {
        Default::default()
    } else {
        // Status still reads the state files when Slurm cannot be asked (a resubmission, which
        // must know what runs, refuses instead).
        slurm::task_states(&subs.iter().map(|s| s.job.clone()).collect::<Vec<_>>()).unwrap_or_else(|e| {
            eprintln!("warning: {e}; the states below come from the state files alone");
            Default::default()
        })
    };
    let mut out = Vec::new();
    for p in &spec.points {
        let st = PointState::load(dir, p)?;
        let task = tasks.get(&p.index).cloned();
        let q = task.as_ref().and_then(|t| states.get(t)).cloned();
        let result = point_result(dir, p)?;
        let status = match (&st, q.as_deref()) {
            (Some(s), _) if s.status == PointStatus::Done && result.is_some() => "done".to_string(),
            (_, Some("PENDING" | "CONFIGURING" | "REQUEUED" | "REQUEUE_HOLD")) => "pending".into(),
            (_, Some(q)) if slurm::is_active(q) => "running".into(),
            (Some(s), _) if s.status == PointStatus::Failed => "failed".into(),
            (Some(_), Some(q)) => format!("failed ({})", q.to_lowercase()),
            (Some(s), None) if task.is_none() && local_alive(s) => "running".into(),
            (Some(_), None) => "failed (interrupted)".into(),
            (None, Some(q)) => format!("failed ({}, before it started)", q.to_lowercase()),
            (None, None) if task.is_some() => "failed (never started)".into(),
            (None, None) => "not started".into(),
        };
        out.push(PointView {
            point: p.name.clone(),
            status,
            slurm_task: task,
            slurm_state: q,
            attempts: st.as_ref().map_or(0, |s| s.attempts),
            success: result.map(|r| r.success),
            error: st.and_then(|s| s.error),
        });
    }
    Ok(out)
}

/// A point run by the local launcher is running while its runner's process is.
fn local_alive(s: &PointState) -> bool {
    matches!(s.status, PointStatus::Running | PointStatus::Trained) && s.process_alive() == Some(true)
}

/// `sweep status`.
pub fn status(a: &SweepDirArgs) -> Result<()> {
    let spec = SweepSpec::load(&a.dir)?;
    let v = views(&spec, &a.dir)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!("| point | status | slurm task | attempts | success |\n|---|---|---|---|---|");
    for r in &v {
        println!(
            "| {} | {} | {} | {} | {} |",
            r.point,
            r.status,
            r.slurm_task.as_deref().unwrap_or("-"),
            r.attempts,
            r.success.map_or("-".into(), |s| format!("{:.1} %", 100.0 * s))
        );
    }
    let count = |f: &dyn Fn(&str) -> bool| v.iter().filter(|r| f(&r.status)).count();
    println!(
        "\n{} done, {} running, {} pending, {} failed, {} not started",
        count(&|s| s == "done"),
        count(&|s| s == "running"),
        count(&|s| s == "pending"),
        count(&|s| s.starts_with("failed")),
        count(&|s| s == "not started")
    );
    for r in v.iter().filter(|r| r.status.starts_with("failed")) {
        if let Some(e) = &r.error {
            println!("{}: {}", r.point, e.lines().next().unwrap_or(""));
        }
    }
    Ok(())
}

/// `sweep summary`: writes `DIR/summary.json` and prints the table.
pub fn summary(a: &SweepDirArgs) -> Result<()> {
    let spec = SweepSpec::load(&a.dir)?;
    let groups = print_summary(&spec, &a.dir)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&groups)?);
    }
    Ok(())
}

fn print_summary(spec: &SweepSpec, dir: &Path) -> Result<Vec<wiresort_sweep::GroupSummary>> {
    if spec.kind == CommandKind::Collect {
        print_shards(spec, dir)?;
        return Ok(Vec::new());
    }
    let groups = wiresort_sweep::summarise(spec, dir)?;
    let path = dir.join(wiresort_sweep::summary::SUMMARY_JSON);
    wiresort_io::atomic_write(&path, serde_json::to_string_pretty(&groups)?.as_bytes())?;
    println!("\n{}", wiresort_sweep::summary::markdown(&groups));
    println!("summary: {}", path.display());
    Ok(groups)
}
