//! `wiresort train phase` (the learned phase detector) and `wiresort dataset phase-accuracy`
//! (how well the tracker and detectors reproduce a dataset's expert labels).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use serde::Serialize;
use wiresort_dataset::DemoFile;
use wiresort_oracle::{OracleConfig, OrderMode, Phase, PhaseTracker};
use wiresort_policy::phase_detector::PhaseAccuracy;
use wiresort_policy::{
    PhaseArch, PhaseNetConfig, PhaseSource, PhaseSourceKind, PhaseSourceSpec, PhaseTrainConfig, TrainConfig,
    train_phase,
};

use super::run_dir::{DeviceArg, RunDir};

/// Detector architecture on the command line.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ArchArg {
    /// A GRU over the whole history.
    Gru,
    /// A causal dilated temporal convolution over a fixed window.
    Tcn,
}

/// Arguments of `train phase`.
#[derive(Args, Debug)]
pub struct TrainPhaseArgs {
    /// Demonstration dataset (its `/phase` and `/active` labels are the targets).
    #[arg(long, value_name = "FILE")]
    dataset: PathBuf,
    /// Run directory (detector.json, model.safetensors, config.json, metrics.jsonl,
    /// train_state.safetensors).
    #[arg(long, value_name = "RUN_DIR")]
    out: PathBuf,
    /// Sequence model.
    #[arg(long, value_enum, default_value_t = ArchArg::Gru)]
    arch: ArchArg,
    /// Hidden width (GRU state or TCN channels).
    #[arg(long, default_value_t = 128)]
    hidden: usize,
    /// Layers [default: 1 for gru, 6 for tcn (kernel 3: a 127-step window, 6.35 s)].
    #[arg(long)]
    layers: Option<usize>,
    /// TCN kernel size.
    #[arg(long, default_value_t = 3)]
    kernel: usize,
    /// Std of Gaussian noise on the normalised training observations.
    #[arg(long, default_value_t = 0.0)]
    obs_noise: f64,
    /// Passes over the training demos.
    #[arg(long, default_value_t = 30)]
    epochs: usize,
    /// Demos per minibatch (each a whole episode).
    #[arg(long, default_value_t = 16)]
    batch_size: usize,
    /// Peak learning rate (cosine schedule to 0).
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    /// AdamW weight decay.
    #[arg(long, default_value_t = 1e-4)]
    weight_decay: f64,
    /// Run seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// libtorch threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Continue the interrupted run in --out.
    #[arg(long)]
    resume: bool,
    /// Start over in a non-empty --out.
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Where to train.
    #[arg(long, value_enum, default_value_t = DeviceArg::Auto)]
    device: DeviceArg,
}

/// Trains a phase detector.
pub fn train(args: &TrainPhaseArgs) -> Result<()> {
    let arch = match args.arch {
        ArchArg::Gru => PhaseArch::Gru,
        ArchArg::Tcn => PhaseArch::Tcn,
    };
    let layers = args.layers.unwrap_or(if arch == PhaseArch::Tcn { 6 } else { 1 });
    let cfg = PhaseTrainConfig {
        model: PhaseNetConfig { arch, hidden: args.hidden, layers, kernel: args.kernel },
        train: TrainConfig {
            epochs: args.epochs,
            batch_size: args.batch_size,
            lr: args.lr,
            weight_decay: args.weight_decay,
            seed: args.seed,
            threads: args.threads,
            snapshot_every: 0,
            keep: wiresort_policy::Keep::BestValid,
        },
        obs_noise: args.obs_noise,
    };
    let run = RunDir { dataset: &args.dataset, out: &args.out, resume: args.resume, force: args.force };
    run.train(args.device, args.epochs, |device, on_epoch| {
        train_phase(&args.dataset, &args.out, &cfg, device, args.resume, on_epoch)
    })?;
    let meta: wiresort_policy::DetectorMeta = wiresort_policy::checkpoint::load_json(
        &args.out.join(wiresort_policy::phase_detector::DETECTOR_META),
    )?;
    println!(
        "validation accuracy (phase and active object, per step) {:.2} % at epoch {}",
        100.0 * meta.valid_accuracy,
        meta.epoch
    );
    Ok(())
}

/// Arguments of `dataset phase-accuracy`.
#[derive(Args, Debug)]
pub struct PhaseAccuracyArgs {
    /// Dataset file (held-out demos: not the detector's training file).
    dataset: PathBuf,
    /// Learned detectors to score beside the heuristic tracker (run directories of `train
    /// phase`; repeatable).
    #[arg(long, value_name = "RUN_DIR")]
    phase_model: Vec<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// One labeller's agreement with the dataset's labels.
#[derive(Debug, Serialize)]
struct Scored {
    source: String,
    accuracy: f64,
    phase_accuracy: f64,
    active_accuracy: f64,
    by_phase: Vec<(String, f64, usize)>,
}

/// Per-step agreement of the tracker (and of each detector) with a dataset's expert labels,
/// each labeller fed the demos' observations one step at a time as at inference.
pub fn accuracy(args: &PhaseAccuracyArgs) -> Result<()> {
    let f = DemoFile::open(&args.dataset)?;
    let m = f.meta();
    let env = m.env_config.clone();
    let order = OrderMode::from_name(&m.order_mode).and_then(|mode| mode.tracker_order(&env));
    let oracle = OracleConfig::for_env(&env);
    let tracker = || PhaseTracker::for_env(oracle.clone(), &env, order.clone());
    let mut sources = vec![("tracker".to_string(), PhaseSource::Tracker(Box::new(tracker())))];
    for dir in &args.phase_model {
        for (spec, name) in [
            (PhaseSourceSpec::Learned(dir.clone()), dir.display().to_string()),
            (
                PhaseSourceSpec::Hybrid(dir.clone()),
                format!("hybrid (tracker phase, {} active object)", dir.display()),
            ),
        ] {
            let s = PhaseSource::new(&spec, tracker())?;
            s.detector().map(|d| d.check_layout(&m.obs_layout)).transpose()?;
            sources.push((name, s));
        }
    }
    tch::set_num_threads(1);
    let mut scores = vec![PhaseAccuracy::default(); sources.len()];
    let bar = super::oracle::episode_bar(f.len());
    for i in 0..f.len() {
        let demo = f.demo(i)?;
        for ((_, source), acc) in sources.iter_mut().zip(&mut scores) {
            source.restart(tracker());
            for (t, obs) in demo.obs.rows().into_iter().enumerate() {
                let obs = obs.to_vec();
                let truth = (
                    Phase::from_index(demo.phase[t]).context("phase label out of range")?,
                    demo.active[t] as usize,
                );
                acc.add(source.update(&obs)?, truth);
            }
        }
        bar.inc_with(|_| String::new());
    }
    bar.finish();
    let scored: Vec<Scored> = sources
        .iter()
        .zip(&scores)
        .map(|((name, _), a)| Scored {
            source: name.clone(),
            accuracy: a.rate(),
            phase_accuracy: a.phase as f64 / a.steps.max(1) as f64,
            active_accuracy: a.active as f64 / a.steps.max(1) as f64,
            by_phase: Phase::ALL
                .iter()
                .zip(&a.by_phase)
                .map(|(p, &(ok, n))| {
                    (p.name().to_string(), if n == 0 { 1.0 } else { ok as f64 / n as f64 }, n)
                })
                .collect(),
        })
        .collect();
    if args.json {
        println!("{}", serde_json::to_string_pretty(&scored)?);
        return Ok(());
    }
    println!("{}: {} demos, {} steps", args.dataset.display(), f.len(), scores[0].steps);
    for s in &scored {
        println!(
            "  {}: {:.2} % per step (phase {:.2} %, active object {:.2} %)",
            s.source,
            100.0 * s.accuracy,
            100.0 * s.phase_accuracy,
            100.0 * s.active_accuracy
        );
        let worst: Vec<String> = s
            .by_phase
            .iter()
            .filter(|(_, r, n)| *n > 0 && *r < 0.995)
            .map(|(p, r, _)| format!("{p} {:.1} %", 100.0 * r))
            .collect();
        if !worst.is_empty() {
            println!("    below 99.5 %: {}", worst.join(", "));
        }
    }
    Ok(())
}

/// Where an `obs+phase` policy's phase context comes from on the command line.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PhaseSourceArg {
    /// The heuristic tracker (the expert's phase machine on observations).
    Tracker,
    /// A learned detector (`--phase-model`).
    Learned,
    /// The tracker's phase with the learned detector's active object (`--phase-model`).
    Hybrid,
}

/// The phase-source options of commands that run an `obs+phase` policy.
#[derive(Args, Debug, Clone)]
pub struct PhaseSourceArgs {
    /// obs+phase policies: where the (phase, active object) context comes from at inference
    /// (an RL run whose base carries a detector uses it unless told `tracker`).
    #[arg(long, value_enum)]
    pub phase_source: Option<PhaseSourceArg>,
    /// The detector of `--phase-source learned|hybrid` (given alone it implies learned): a `wiresort
    /// train phase` run dir. With `--phase-source tracker` it is only scored (`eval --phase-audit`).
    #[arg(long, value_name = "RUN_DIR", required_if_eq_any([("phase_source", "learned"), ("phase_source", "hybrid")]))]
    pub phase_model: Option<PathBuf>,
}

impl PhaseSourceArgs {
    /// The source asked for (`None`: the policy's own, i.e. the tracker or an attached detector).
    pub fn spec(&self) -> Result<Option<PhaseSourceSpec>> {
        let kind = self.phase_source.map(|k| match k {
            PhaseSourceArg::Tracker => PhaseSourceKind::Tracker,
            PhaseSourceArg::Learned => PhaseSourceKind::Learned,
            PhaseSourceArg::Hybrid => PhaseSourceKind::Hybrid,
        });
        PhaseSourceSpec::resolve(kind, self.phase_model.as_deref())
            .map_err(|e| anyhow::anyhow!("--phase-model: {e}"))
    }
}
