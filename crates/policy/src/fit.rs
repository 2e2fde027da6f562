//! The epoch loop every behaviour-cloning trainer shares: shuffled minibatches, AdamW with a
//! cosine schedule, validation after each epoch, the best-validation (or last) checkpoint kept, a NaN stop,
//! `metrics.jsonl`, and an exact `--resume`.
//!
//! Run directory contract:
//! - `config.json`: the trainer's resolved config (a resumed run must be given the same one);
//! - `metrics.jsonl`: one [`EpochMetrics`] object per finished epoch;
//! - `model.safetensors` + `checkpoint.json`: the best epoch so far, or the last one with
//!   [`Keep::Last`] (the policy);
//! - `train_state.safetensors`: weights, optimiser moments, extra trainer state (EMA), epoch,
//!   step, best loss and the shuffle generator after the last finished epoch, in one file written
//!   atomically, so a run killed at any point resumes from its last finished epoch and ends with
//!   the same weights as an uninterrupted run.

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor, nn::VarStore};
use wiresort_env::Rng;

use crate::error::PolicyError;
use crate::optim::{AdamW, AdamWConfig, cosine_lr};

/// Training-state file name.
pub const TRAIN_STATE: &str = "train_state.safetensors";

/// Folder (in the run directory) of the periodic snapshots ([`TrainConfig::snapshot_every`]).
pub const SNAPSHOTS: &str = "snapshots";

/// The snapshot folder of `epoch` in `run_dir`: `snapshots/epoch_NNNN`, a checkpoint that
/// `wiresort eval` loads like the run's own.
pub fn snapshot_dir(run_dir: &Path, epoch: usize) -> PathBuf {
    run_dir.join(SNAPSHOTS).join(format!("epoch_{epoch:04}"))
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

/// Optimisation settings shared by the BC trainers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Passes over the training split.
    pub epochs: usize,
    /// Minibatch size.
    pub batch_size: usize,
    /// Peak learning rate (cosine decay to 0 over all steps).
    pub lr: f64,
    /// AdamW weight decay.
    pub weight_decay: f64,
    /// Run seed (substreams `init`, `batch`, `noise`).
    pub seed: u64,
    /// libtorch intra-op threads.
    pub threads: usize,
    /// Also save the model every this many epochs as [`snapshot_dir`] (0: never), for choosing a
    /// checkpoint by closed-loop success rather than validation loss. Omitted from the JSON when
    /// 0, so configs of runs without snapshots read and compare as before.
    #[serde(skip_serializing_if = "is_zero")]
    pub snapshot_every: usize,
    /// Which epoch's weights the run keeps as its checkpoint. Omitted from the JSON for the
    /// default (best validation), so older configs read and compare as before.
    #[serde(skip_serializing_if = "Keep::is_best_valid")]
    pub keep: Keep,
}

/// The epoch a run keeps as its checkpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Keep {
    /// The epoch of lowest validation loss.
    #[default]
    BestValid,
    /// The last epoch: at 200 demos the validation loss bottoms out early while closed-loop
    /// success keeps rising (N = 1 MLP-BC, three seeds: 38 % best-validation, 64 % last, 61 %
    /// closed-loop-selected; docs/studies/mlp_chunks_mixture_ensembles.md).
    Last,
}

impl Keep {
    fn is_best_valid(&self) -> bool {
        *self == Keep::BestValid
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            epochs: 100,
            batch_size: 256,
            lr: 1e-3,
            weight_decay: 1e-4,
            seed: 0,
            threads: 2,
            snapshot_every: 0,
            keep: Keep::BestValid,
        }
    }
}

impl TrainConfig {
    /// Errors on values no run can use.
    pub fn validate(&self) -> Result<(), PolicyError> {
        if self.epochs == 0 || self.batch_size == 0 {
            return Err(PolicyError::Invalid("epochs and batch_size must be at least 1".into()));
        }
        if !(self.lr.is_finite()
            && self.lr > 0.0
            && self.weight_decay.is_finite()
            && self.weight_decay >= 0.0)
        {
            return Err(PolicyError::Invalid(format!(
                "lr must be a positive number and weight_decay a non-negative one (got lr {}, weight_decay {})",
                self.lr, self.weight_decay
            )));
        }
        Ok(())
    }

    /// Runs `build` (which creates the networks) with libtorch's global generator seeded from
    /// the `init` substream, under a process-wide lock so concurrent runs cannot interleave their
    /// draws; sets the intra-op thread count.
    pub fn seeded_init<T>(&self, build: impl FnOnce() -> T) -> T {
        seeded_init(self.seed, self.threads, build)
    }
}

/// Runs `build` (which creates networks) with libtorch's global generator seeded from the `init`
/// substream of `seed`, under a process-wide lock so concurrent runs cannot interleave their
/// draws; sets the intra-op thread count to `threads`.
pub fn seeded_init<T>(seed: u64, threads: usize, build: impl FnOnce() -> T) -> T {
    init_locked(|| {
        tch::set_num_threads(threads.max(1) as i32);
        tch::manual_seed(Rng::substream(seed, "init", &[]).next_u64() as i64);
        build()
    })
}

/// Runs `build` under the lock of [`seeded_init`] without seeding: every construction of a
/// network draws its initial weights from libtorch's global generator (even one whose weights
/// are then loaded from a checkpoint), so a policy loaded on another thread must not draw while
/// a seeded initialisation is under way.
pub fn init_locked<T>(build: impl FnOnce() -> T) -> T {
    static INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = INIT.lock().unwrap_or_else(|e| e.into_inner());
    build()
}

/// One epoch's metrics (a line of `metrics.jsonl`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochMetrics {
    /// Epoch, from 1.
    pub epoch: usize,
    /// Mean training loss.
    pub train_loss: f64,
    /// Validation loss.
    pub valid_loss: f64,
    /// Learning rate at the end of the epoch.
    pub lr: f64,
    /// Whether this epoch's validation loss is the best so far (then it was saved; with
    /// [`Keep::Last`] every epoch is).
    pub best: bool,
}

/// What a finished (or stopped) training run reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainReport {
    /// The run directory.
    pub run_dir: PathBuf,
    /// Best epoch.
    pub best_epoch: usize,
    /// Its validation loss.
    pub best_valid_loss: f64,
    /// The epoch of the kept checkpoint ([`TrainConfig::keep`]).
    pub kept_epoch: usize,
    /// Optimisation steps taken (over all sessions of a resumed run).
    pub steps: usize,
    /// Epochs finished (over all sessions).
    pub epochs: usize,
    /// Wall-clock seconds since this process started (or resumed) the run.
    pub wall_seconds: f64,
}

/// A model and its loss, as the epoch loop drives it.
pub trait Objective {
    /// The trainable variables.
    fn vars(&self) -> &VarStore;
    /// Training samples.
    fn samples(&self) -> usize;
    /// Mean training loss over the samples `idx` ((B) int64 on the model's device), a scalar
    /// tensor with a graph; any noise the loss needs comes from `noise` (never from libtorch's
    /// global generator, so runs are reproducible and resumable).
    fn loss(&mut self, idx: &Tensor, noise: &mut Rng) -> Tensor;
    /// Runs after every optimiser update (e.g. an EMA of the weights).
    fn after_update(&mut self) {}
    /// Validation loss of the weights that would be saved.
    fn valid_loss(&mut self) -> f64;
    /// Writes the policy checkpoint (weights and metadata) of `epoch` into `dir`.
    fn save_checkpoint(&self, dir: &Path, epoch: usize, valid_loss: f64) -> Result<(), PolicyError>;
    /// Extra tensors a resumed run needs (e.g. EMA weights), named uniquely.
    fn extra_state(&self) -> Vec<(String, Tensor)> {
        Vec::new()
    }
    /// Restores [`Objective::extra_state`].
    fn load_extra_state(
        &mut self,
        _named: &BTreeMap<String, Tensor>,
        _source: &Path,
    ) -> Result<(), PolicyError> {
        Ok(())
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> PolicyError + '_ {
    move |e| PolicyError::Io { path: path.to_path_buf(), message: e.to_string() }
}

/// Progress of a run, saved after every epoch.
struct Progress {
    epoch: usize,
    step: usize,
    best: f64,
    best_epoch: usize,
    rng: Rng,
}

fn save_state(path: &Path, obj: &dyn Objective, opt: &AdamW, p: &Progress) -> Result<(), PolicyError> {
    let rng: Vec<i64> = p.rng.state().iter().map(|&s| s as i64).collect();
    let mut named: Vec<(String, Tensor)> = vec![
        ("progress.epoch".into(), Tensor::from_slice(&[p.epoch as i64])),
        ("progress.step".into(), Tensor::from_slice(&[p.step as i64])),
        ("progress.best_epoch".into(), Tensor::from_slice(&[p.best_epoch as i64])),
        ("progress.best".into(), Tensor::from_slice(&[p.best])),
        ("progress.rng".into(), Tensor::from_slice(&rng)),
    ];
    named.extend(obj.vars().variables().into_iter().map(|(k, t)| (format!("model.{k}"), t)));
    named.extend(opt.state());
    named.extend(obj.extra_state());
    let cpu: Vec<(String, Tensor)> =
        named.into_iter().map(|(k, t)| (k, t.to_device(tch::Device::Cpu))).collect();
    let tmp = path.with_extension("tmp.safetensors");
    Tensor::write_safetensors(&cpu, &tmp)?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

/// Copies the tensors `named["{prefix}.{variable}"]` into every variable of `vs`, checking that
/// each is present with the variable's shape (the error names the key).
pub fn copy_named_into(vs: &VarStore, named: &BTreeMap<String, Tensor>, prefix: &str) -> Result<(), String> {
    tch::no_grad(|| {
        for (k, mut v) in vs.variables() {
            let key = format!("{prefix}.{k}");
            let src = named.get(&key).ok_or_else(|| format!("`{key}` is missing"))?;
            if src.size() != v.size() {
                return Err(format!("`{key}` has shape {:?}, the network {:?}", src.size(), v.size()));
            }
            v.copy_(src);
        }
        Ok(())
    })
}

fn load_state(path: &Path, obj: &mut dyn Objective, opt: &mut AdamW) -> Result<Progress, PolicyError> {
    let bad = |message: String| PolicyError::Checkpoint { path: path.to_path_buf(), message };
    let named: BTreeMap<String, Tensor> = Tensor::read_safetensors(path)
        .map_err(|e| bad(format!("cannot read the training state: {e}")))?
        .into_iter()
        .collect();
    let get = |k: &str| named.get(k).ok_or_else(|| bad(format!("`{k}` is missing")));
    let int = |k: &str| get(k).map(|t| t.int64_value(&[0]) as usize);
    let mut rng = [0u64; 4];
    let r = get("progress.rng")?;
    for (i, s) in rng.iter_mut().enumerate() {
        *s = r.int64_value(&[i as i64]) as u64;
    }
    let p = Progress {
        epoch: int("progress.epoch")?,
        step: int("progress.step")?,
        best_epoch: int("progress.best_epoch")?,
        best: get("progress.best")?.double_value(&[0]),
        rng: Rng::from_state(rng),
    };
    copy_named_into(obj.vars(), &named, "model").map_err(bad)?;
    opt.load_state(&named, &path.display().to_string())?;
    obj.load_extra_state(&named, path)?;
    Ok(p)
}

/// Writes `config` to `dir/config.json` (atomically), or, when resuming, checks it equals the stored
/// one (the error lists the differing fields). Fields named in `extendable` (dotted paths such as
/// `rl.steps`) may differ on resume: they set how long a run goes on, not what it computes, so a
/// finished or interrupted run can be continued further; the stored config is then rewritten.
pub fn write_or_check_config(
    dir: &Path,
    config: &serde_json::Value,
    resume: bool,
    extendable: &[&str],
) -> Result<(), PolicyError> {
    let path = dir.join("config.json");
    if resume {
        let text = std::fs::read_to_string(&path).map_err(io(&path))?;
        let stored: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| PolicyError::Checkpoint { path: path.clone(), message: format!("invalid: {e}") })?;
        if &stored == config {
            return Ok(());
        }
        let differing = differing_keys(&stored, config, "");
        let fixed: Vec<&String> = differing.iter().filter(|k| !extendable.contains(&k.as_str())).collect();
        if !fixed.is_empty() {
            let list: Vec<&str> = fixed.iter().map(|k| k.as_str()).collect();
            return Err(PolicyError::Invalid(format!(
                "{}: cannot resume with another config; differing fields: {}{}",
                path.display(),
                list.join(", "),
                if extendable.is_empty() {
                    String::new()
                } else {
                    format!(" (only {} may change on resume)", extendable.join(", "))
                }
            )));
        }
    }
    let text = serde_json::to_string_pretty(config).map_err(|e| PolicyError::Invalid(e.to_string()))?;
    Ok(wiresort_io::atomic_write(&path, text.as_bytes())?)
}

fn differing_keys(a: &serde_json::Value, b: &serde_json::Value, prefix: &str) -> Vec<String> {
    match (a, b) {
        (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            keys.into_iter()
                .flat_map(|k| {
                    let name = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                    match (x.get(k), y.get(k)) {
                        (Some(u), Some(v)) => differing_keys(u, v, &name),
                        _ => vec![name],
                    }
                })
                .collect()
        }
        _ if a == b => Vec::new(),
        _ => vec![prefix.to_string()],
    }
}

/// Trains `obj` into `run_dir` with `cfg`. `config` is the trainer's whole resolved config
/// (written to `config.json`). With `resume`, continues from `train_state.safetensors` (the config
/// must be the same); without it, a directory that already holds a run is refused. `on_epoch`
/// sees each epoch's metrics and may stop the run (it can be resumed later).
pub fn fit(
    run_dir: &Path,
    cfg: &TrainConfig,
    config: &serde_json::Value,
    obj: &mut dyn Objective,
    resume: bool,
    on_epoch: &mut dyn FnMut(&EpochMetrics) -> ControlFlow<()>,
) -> Result<TrainReport, PolicyError> {
    let start = std::time::Instant::now();
    cfg.validate()?;
    let state_path = run_dir.join(TRAIN_STATE);
    if !resume && state_path.exists() {
        return Err(PolicyError::Invalid(format!(
            "{} already holds a run ({TRAIN_STATE}); pass {} to continue it or choose another output directory",
            run_dir.display(),
            wiresort_io::options::RESUME
        )));
    }
    if resume && !state_path.exists() {
        return Err(PolicyError::Invalid(format!(
            "{}: nothing to resume ({TRAIN_STATE} is missing)",
            run_dir.display()
        )));
    }
    std::fs::create_dir_all(run_dir).map_err(io(run_dir))?;
    write_or_check_config(run_dir, config, resume, &[])?;

    let mut opt =
        AdamW::new(obj.vars(), AdamWConfig { weight_decay: cfg.weight_decay, ..Default::default() });
    let mut p = if resume {
        load_state(&state_path, obj, &mut opt)?
    } else {
        Progress {
            epoch: 0,
            step: 0,
            best: f64::INFINITY,
            best_epoch: 0,
            rng: Rng::substream(cfg.seed, "batch", &[]),
        }
    };
    // metrics.jsonl keeps exactly the finished epochs (a kill after a line but before the state
    // was saved re-runs that epoch).
    let mut metrics = wiresort_io::MetricsLog::open(
        run_dir,
        if resume { wiresort_io::Kept::Lines(p.epoch) } else { wiresort_io::Kept::Nothing },
    )?;

    let n = obj.samples();
    let device = obj.vars().device();
    let batches = n.div_ceil(cfg.batch_size);
    let total_steps = batches * cfg.epochs;
    while p.epoch < cfg.epochs {
        let epoch = p.epoch + 1;
        // Loss noise restarts per epoch, so a resumed run draws the same numbers.
        let mut noise = Rng::substream(cfg.seed, "noise", &[epoch as u64]);
        let mut perm: Vec<i64> = (0..n as i64).collect();
        for i in (1..n).rev() {
            perm.swap(i, p.rng.below(i as u64 + 1) as usize);
        }
        let perm = Tensor::from_slice(&perm).to_device(device);
        let mut sum = 0.0;
        for b in 0..batches {
            let idx = perm.narrow(
                0,
                (b * cfg.batch_size) as i64,
                (cfg.batch_size.min(n - b * cfg.batch_size)) as i64,
            );
            let loss = obj.loss(&idx, &mut noise);
            let value = loss.to_kind(Kind::Double).double_value(&[]);
            if !value.is_finite() {
                return Err(PolicyError::NonFinite {
                    epoch,
                    step: p.step,
                    loss: value,
                    dir: run_dir.to_path_buf(),
                });
            }
            opt.backward_step(&loss, cosine_lr(cfg.lr, p.step, total_steps));
            obj.after_update();
            sum += value;
            p.step += 1;
        }
        let valid = obj.valid_loss();
        if !valid.is_finite() {
            return Err(PolicyError::NonFinite {
                epoch,
                step: p.step,
                loss: valid,
                dir: run_dir.to_path_buf(),
            });
        }
        let is_best = valid < p.best;
        if is_best {
            p.best = valid;
            p.best_epoch = epoch;
        }
        if is_best || cfg.keep == Keep::Last {
            obj.save_checkpoint(run_dir, epoch, valid)?;
        }
        if cfg.snapshot_every > 0 && epoch.is_multiple_of(cfg.snapshot_every) {
            obj.save_checkpoint(&snapshot_dir(run_dir, epoch), epoch, valid)?;
        }
        let m = EpochMetrics {
            epoch,
            train_loss: sum / batches as f64,
            valid_loss: valid,
            lr: cosine_lr(cfg.lr, p.step, total_steps),
            best: is_best,
        };
        let record = serde_json::to_value(&m).map_err(|e| PolicyError::Invalid(e.to_string()))?;
        metrics.append(&record, epoch as u64)?;
        p.epoch = epoch;
        save_state(&state_path, obj, &opt, &p)?;
        if on_epoch(&m).is_break() {
            break;
        }
    }
    Ok(TrainReport {
        run_dir: run_dir.to_path_buf(),
        best_epoch: p.best_epoch,
        best_valid_loss: p.best,
        kept_epoch: match cfg.keep {
            Keep::BestValid => p.best_epoch,
            Keep::Last => p.epoch,
        },
        steps: p.step,
        epochs: p.epoch,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}
