//! MLP behaviour cloning: MSE between the network's (normalised) action and the demonstrator's,
//! AdamW with a cosine learning-rate schedule, minibatches from `/mask/train`, validation on
//! `/mask/valid` after every epoch, and the best-validation weights kept as the checkpoint.
//!
//! Run directory: `config.json` (resolved [`BcConfig`]), `metrics.jsonl` (one object per epoch),
//! `model.safetensors` + `checkpoint.json` (best epoch so far).

use std::io::Write;
use std::path::{Path, PathBuf};

use ndarray::{Array2, Axis, concatenate};
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor, nn, nn::Module, nn::OptimizerConfig};
use wiresort_dataset::DemoFile;
use wiresort_env::Rng;
use wiresort_oracle::{OrderMode, context_one_hot};

use crate::checkpoint::{self, CheckpointMeta, PolicyKind};
use crate::condition::Condition;
use crate::error::PolicyError;
use crate::mlp::{Mlp, MlpConfig};
use crate::normalizer::{NormKind, Normalizer};

/// MLP-BC hyper-parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BcConfig {
    /// Input conditioning.
    pub condition: Condition,
    /// Network shape.
    pub mlp: MlpConfig,
    /// Normalisation of the inputs (actions are always min/max-mapped onto the tanh range).
    pub norm: NormKind,
    /// Passes over the training split.
    pub epochs: usize,
    /// Minibatch size.
    pub batch_size: usize,
    /// Peak learning rate (cosine decay to 0 over all steps).
    pub lr: f64,
    /// AdamW weight decay.
    pub weight_decay: f64,
    /// Run seed (substreams `init`, `batch`).
    pub seed: u64,
    /// libtorch intra-op threads.
    pub threads: usize,
}

impl Default for BcConfig {
    fn default() -> Self {
        Self {
            condition: Condition::Obs,
            mlp: MlpConfig::default(),
            norm: NormKind::Zscore,
            epochs: 100,
            batch_size: 256,
            lr: 1e-3,
            weight_decay: 1e-4,
            seed: 0,
            threads: 2,
        }
    }
}

/// One epoch's metrics (a line of `metrics.jsonl`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpochMetrics {
    /// Epoch, from 1.
    pub epoch: usize,
    /// Mean training loss.
    pub train_loss: f64,
    /// Validation loss.
    pub valid_loss: f64,
    /// Learning rate at the end of the epoch.
    pub lr: f64,
    /// Whether this epoch is the best so far (and was saved).
    pub best: bool,
}

/// Inputs (N, D') and targets (N, 7) of a set of demos, before normalisation.
fn load_split(
    f: &DemoFile,
    names: &[String],
    cond: Condition,
) -> Result<(Array2<f32>, Array2<f32>), PolicyError> {
    let sticks = f.meta().env_config.sticks;
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for name in names {
        let i = f.names().iter().position(|n| n == name).ok_or_else(|| {
            PolicyError::Invalid(format!("{}: mask names {name}, which is not in /data", f.path().display()))
        })?;
        let d = f.demo(i)?;
        let x = match cond {
            Condition::Obs => d.obs.clone(),
            Condition::ObsPhase => {
                let ctx: Vec<f32> = d
                    .phase
                    .iter()
                    .zip(&d.active)
                    .flat_map(|(&p, &a)| {
                        context_one_hot(
                            wiresort_oracle::Phase::from_index(p).expect("validated"),
                            a as usize,
                            sticks,
                        )
                    })
                    .collect();
                let ctx = Array2::from_shape_vec((d.len(), ctx.len() / d.len().max(1)), ctx)
                    .map_err(|e| PolicyError::Invalid(e.to_string()))?;
                concatenate(Axis(1), &[d.obs.view(), ctx.view()])
                    .map_err(|e| PolicyError::Invalid(e.to_string()))?
            }
        };
        xs.push(x);
        ys.push(d.actions.clone());
    }
    if xs.is_empty() {
        return Err(PolicyError::Invalid(format!("{}: the split is empty", f.path().display())));
    }
    let cat = |v: &[Array2<f32>]| {
        let views: Vec<_> = v.iter().map(|a| a.view()).collect();
        concatenate(Axis(0), &views).map_err(|e| PolicyError::Invalid(e.to_string()))
    };
    Ok((cat(&xs)?, cat(&ys)?))
}

fn to_tensor(a: &Array2<f32>, norm: &Normalizer) -> Tensor {
    let mut v = a.clone();
    for mut row in v.rows_mut() {
        norm.normalize(row.as_slice_mut().expect("contiguous"));
    }
    Tensor::from_slice(v.as_slice().expect("contiguous")).reshape([a.nrows() as i64, a.ncols() as i64])
}

/// What a finished training run reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainReport {
    /// The run directory.
    pub run_dir: PathBuf,
    /// Best epoch.
    pub best_epoch: usize,
    /// Its validation loss.
    pub best_valid_loss: f64,
    /// Optimisation steps taken.
    pub steps: usize,
    /// Wall-clock seconds.
    pub wall_seconds: f64,
}

/// Trains MLP-BC on `dataset` into `run_dir`; `on_epoch` sees each epoch's metrics.
pub fn train_bc(
    dataset: &Path,
    run_dir: &Path,
    cfg: &BcConfig,
    on_epoch: &mut dyn FnMut(&EpochMetrics),
) -> Result<TrainReport, PolicyError> {
    let start = std::time::Instant::now();
    tch::set_num_threads(cfg.threads.max(1) as i32);
    tch::manual_seed(Rng::substream(cfg.seed, "init", &[]).next_u64() as i64);
    if cfg.epochs == 0 || cfg.batch_size == 0 {
        return Err(PolicyError::Invalid("epochs and batch_size must be at least 1".into()));
    }
    if !(cfg.lr.is_finite() && cfg.lr > 0.0 && cfg.weight_decay.is_finite() && cfg.weight_decay >= 0.0) {
        return Err(PolicyError::Invalid(format!(
            "lr must be a positive number and weight_decay a non-negative one (got lr {}, weight_decay {})",
            cfg.lr, cfg.weight_decay
        )));
    }
    let f = DemoFile::open(dataset)?;
    let (xt, yt) = load_split(&f, &f.mask("train")?, cfg.condition)?;
    let valid_names = f.mask("valid")?;
    let (xv, yv) = if valid_names.is_empty() {
        (xt.clone(), yt.clone())
    } else {
        load_split(&f, &valid_names, cfg.condition)?
    };
    let input_norm = Normalizer::fit(cfg.norm, xt.view());
    // The tanh head outputs (−1, 1): actions are always mapped onto that range (min/max);
    // `norm` selects the input normalisation.
    let action_norm = Normalizer::fit(NormKind::Minmax, yt.view());
    let (xt, yt) = (to_tensor(&xt, &input_norm), to_tensor(&yt, &action_norm));
    let (xv, yv) = (to_tensor(&xv, &input_norm), to_tensor(&yv, &action_norm));

    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |e: std::io::Error| PolicyError::Io { path: p, message: e.to_string() }
    };
    std::fs::create_dir_all(run_dir).map_err(io(run_dir))?;
    let cfg_text = serde_json::to_string_pretty(cfg).map_err(|e| PolicyError::Invalid(e.to_string()))?;
    std::fs::write(run_dir.join("config.json"), cfg_text).map_err(io(run_dir))?;
    let metrics_path = run_dir.join("metrics.jsonl");
    let mut metrics = std::fs::File::create(&metrics_path).map_err(io(&metrics_path))?;

    let vs = nn::VarStore::new(Device::Cpu);
    let input_dim = xt.size()[1] as usize;
    let net = Mlp::new(&vs.root(), input_dim, 7, &cfg.mlp);
    let mut opt = nn::AdamW { wd: cfg.weight_decay, ..Default::default() }.build(&vs, cfg.lr)?;

    let n = xt.size()[0] as usize;
    let batches = n.div_ceil(cfg.batch_size);
    let total_steps = batches * cfg.epochs;
    let mut rng = Rng::substream(cfg.seed, "batch", &[]);
    let meta_base = CheckpointMeta {
        kind: PolicyKind::MlpBc,
        mlp: cfg.mlp.clone(),
        condition: cfg.condition,
        input_norm,
        action_norm,
        obs_layout: f.meta().obs_layout.clone(),
        goal_yaw: f.meta().env_config.goal_yaw,
        tracker_order: (f.meta().order_mode == OrderMode::Fixed.name())
            .then(|| (0..f.meta().env_config.sticks).collect()),
        dataset: dataset.display().to_string(),
        dataset_fingerprint: checkpoint::fingerprint(dataset)?,
        epoch: 0,
        valid_loss: f64::INFINITY,
        wiresort_version: env!("CARGO_PKG_VERSION").to_string(),
    };
    let lr_at =
        |step: usize| 0.5 * cfg.lr * (1.0 + (std::f64::consts::PI * step as f64 / total_steps as f64).cos());
    let (mut best, mut best_epoch, mut step) = (f64::INFINITY, 0, 0);
    for epoch in 1..=cfg.epochs {
        let mut perm: Vec<i64> = (0..n as i64).collect();
        for i in (1..n).rev() {
            perm.swap(i, rng.below(i as u64 + 1) as usize);
        }
        let mut sum = 0.0;
        for b in 0..batches {
            let idx = Tensor::from_slice(&perm[b * cfg.batch_size..((b + 1) * cfg.batch_size).min(n)]);
            let (x, y) = (xt.index_select(0, &idx), yt.index_select(0, &idx));
            opt.set_lr(lr_at(step));
            let loss = net.forward(&x).mse_loss(&y, tch::Reduction::Mean);
            let value = loss.double_value(&[]);
            if !value.is_finite() {
                return Err(PolicyError::NonFinite { epoch, step, loss: value, dir: run_dir.to_path_buf() });
            }
            opt.backward_step(&loss);
            sum += value;
            step += 1;
        }
        let valid = tch::no_grad(|| {
            net.forward(&xv).mse_loss(&yv, tch::Reduction::Mean).to_kind(Kind::Double).double_value(&[])
        });
        let is_best = valid < best;
        if is_best {
            best = valid;
            best_epoch = epoch;
            let meta = CheckpointMeta { epoch, valid_loss: valid, ..meta_base.clone() };
            checkpoint::save(run_dir, &vs, &meta)?;
        }
        let m = EpochMetrics {
            epoch,
            train_loss: sum / batches as f64,
            valid_loss: valid,
            lr: lr_at(step),
            best: is_best,
        };
        let line = serde_json::to_string(&m).map_err(|e| PolicyError::Invalid(e.to_string()))?;
        writeln!(metrics, "{line}").map_err(io(&metrics_path))?;
        on_epoch(&m);
    }
    Ok(TrainReport {
        run_dir: run_dir.to_path_buf(),
        best_epoch,
        best_valid_loss: best,
        steps: step,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}
