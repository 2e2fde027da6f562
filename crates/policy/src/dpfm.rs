//! DPFM-BC training: flow matching of action chunks (B, H, 7) with the conditional 1-D U-Net,
//! conditioned on the normalised policy input (observation [+ phase/active one-hots]), an EMA of
//! the weights for validation and the checkpoint, on the shared epoch loop ([`crate::fit`]).

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::Path;

use ndarray::Array2;
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor, nn};
use wiresort_dataset::DemoFile;
use wiresort_env::Rng;

pub use crate::checkpoint::DpfmModel;
use crate::checkpoint::{self, CheckpointMeta, ModelConfig};
use crate::chunks::{ChunkConfig, chunk_split, chunk_tensor, mask_tensor};
use crate::condition::{Condition, ContextDropout, ContextTraining};
use crate::conv::ConvPath;
use crate::data::{Split, normalized_tensor};
use crate::ema::Ema;
use crate::error::PolicyError;
use crate::fit::{EpochMetrics, Objective, TrainConfig, TrainReport, fit};
use crate::flow::{Velocity, flow_loss};
use crate::normalizer::{NormKind, Normalizer};
use crate::unet::{Unet1d, UnetConfig};

/// DPFM-BC hyper-parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DpfmConfig {
    /// Input conditioning.
    pub condition: Condition,
    /// U-Net shape and chunking.
    pub model: DpfmModel,
    /// Normalisation of the inputs (actions are min/max-mapped onto [−1, 1]).
    pub norm: NormKind,
    /// Truncate training chunks at the first phase change (the rest masked out of the loss).
    pub stop_at_boundary: bool,
    /// Training on the `obs+phase` one-hots.
    pub context: ContextTraining,
    /// Final EMA decay (warm-up `(1 + n)/(10 + n)` until it is reached).
    pub ema_decay: f64,
    /// Validation samples (a fixed, evenly spaced subset of the validation split).
    pub valid_samples: usize,
    /// Optimisation (learning rate default 1e-4 as in Chi et al.).
    pub train: TrainConfig,
}

impl Default for DpfmConfig {
    fn default() -> Self {
        Self {
            condition: Condition::Obs,
            model: DpfmModel { unet: UnetConfig::default(), chunk: ChunkConfig::N1 },
            norm: NormKind::Zscore,
            stop_at_boundary: false,
            // Measured at N = 2 (docs/studies/dpfm_bc.md): 0 → 21 %, 0.5 → 82 %, 0.75 → 94 % success.
            context: ContextTraining { raw: false, dropout: 0.75 },
            ema_decay: 0.999,
            valid_samples: 4096,
            train: TrainConfig { lr: 1e-4, weight_decay: 1e-6, epochs: 50, ..TrainConfig::default() },
        }
    }
}

impl Velocity for Unet1d {
    fn velocity(&self, a: &Tensor, tau: &Tensor, cond: &Tensor) -> Tensor {
        self.forward(a, tau, cond)
    }
}

/// The U-Net as a velocity field with its convolutions computed along `.1`.
pub struct UnetVelocity<'a>(pub &'a Unet1d, pub ConvPath);

impl Velocity for UnetVelocity<'_> {
    fn velocity(&self, a: &Tensor, tau: &Tensor, cond: &Tensor) -> Tensor {
        self.0.forward_with(a, tau, cond, self.1)
    }
}

struct DpfmObjective {
    vs: nn::VarStore,
    net: Unet1d,
    /// The averaged weights (validated, saved).
    ema: Ema<Unet1d>,
    /// Dropout of the `obs+phase` one-hots.
    context: ContextDropout,
    /// Training inputs (N, D'), chunks (N, H, 7), masks (N, H).
    x: Tensor,
    y: Tensor,
    m: Tensor,
    /// Validation subset (same shapes) with fixed noise (M, H, 7) and flow times (M), so epochs
    /// compare.
    valid: (Tensor, Tensor, Tensor, Tensor, Tensor),
    meta: CheckpointMeta,
}

impl Objective for DpfmObjective {
    fn vars(&self) -> &nn::VarStore {
        &self.vs
    }

    fn samples(&self) -> usize {
        self.x.size()[0] as usize
    }

    fn loss(&mut self, idx: &Tensor, noise: &mut Rng) -> Tensor {
        let a1 = self.y.index_select(0, idx);
        let (a0, tau) = flow_noise(&a1, noise);
        let x = self.context.apply(&self.x.index_select(0, idx), noise);
        flow_loss(&self.net, &a1, &self.m.index_select(0, idx), &x, &a0, &tau)
    }

    fn after_update(&mut self) {
        self.ema.update();
    }

    fn valid_loss(&mut self) -> f64 {
        let (x, y, m, a0, tau) = &self.valid;
        tch::no_grad(|| flow_loss(self.ema.net(), y, m, x, a0, tau).to_kind(Kind::Double).double_value(&[]))
    }

    fn save_checkpoint(&self, dir: &Path, epoch: usize, valid_loss: f64) -> Result<(), PolicyError> {
        checkpoint::save(dir, self.ema.vars(), &CheckpointMeta { epoch, valid_loss, ..self.meta.clone() })
    }

    fn extra_state(&self) -> Vec<(String, Tensor)> {
        self.ema.state()
    }

    fn load_extra_state(
        &mut self,
        named: &BTreeMap<String, Tensor>,
        source: &Path,
    ) -> Result<(), PolicyError> {
        self.ema.load_state(named, source)
    }
}

/// Noise a₀ (same shape as `a1`) and flow times τ (B) drawn from `rng`, on `a1`'s device.
fn flow_noise(a1: &Tensor, rng: &mut Rng) -> (Tensor, Tensor) {
    let n = a1.numel();
    let b = a1.size()[0] as usize;
    let a0: Vec<f32> = (0..n).map(|_| rng.normal() as f32).collect();
    let tau: Vec<f32> = (0..b).map(|_| rng.uniform() as f32).collect();
    (
        Tensor::from_slice(&a0).view(a1.size().as_slice()).to_device(a1.device()),
        Tensor::from_slice(&tau).to_device(a1.device()),
    )
}

/// Evenly spaced rows `0, n/k, 2n/k, …` (at most `k`) of a tensor.
fn subset(t: &Tensor, k: usize) -> Tensor {
    let n = t.size()[0] as usize;
    if n <= k {
        return t.shallow_clone();
    }
    let idx: Vec<i64> = (0..k).map(|i| (i * n / k) as i64).collect();
    t.index_select(0, &Tensor::from_slice(&idx).to_device(t.device()))
}

/// Trains DPFM-BC on `dataset` into `run_dir` on `device` (continuing it with `resume`).
pub fn train_dpfm(
    dataset: &Path,
    run_dir: &Path,
    cfg: &DpfmConfig,
    device: Device,
    resume: bool,
    on_epoch: &mut dyn FnMut(&EpochMetrics) -> ControlFlow<()>,
) -> Result<TrainReport, PolicyError> {
    cfg.train.validate()?;
    cfg.model.unet.validate().map_err(PolicyError::Invalid)?;
    crate::ema::check_decay(cfg.ema_decay)?;
    if cfg.valid_samples == 0 {
        return Err(PolicyError::Invalid("valid_samples must be at least 1, got 0".into()));
    }
    let f = DemoFile::open(dataset)?;
    let (train, valid) = Split::train_valid(&f, cfg.condition)?;
    let h = cfg.model.chunk.horizon;
    let (xt, yt, mt) = chunk_split(&train, h, cfg.stop_at_boundary)?;
    let (xv, yv, mv) = chunk_split(&valid, h, cfg.stop_at_boundary)?;
    let (input_norm, context) =
        cfg.context.fit(cfg.condition, xt.view(), cfg.norm, f.meta().env_config.objects)?;
    let train_actions = train.flat_actions()?;
    let action_norm = Normalizer::fit(NormKind::Minmax, train_actions.view());
    let blocks = Some(f.meta().obs_layout.object_blocks());
    let build = || {
        let vs = nn::VarStore::new(device);
        let net = Unet1d::with_objects(&vs.root(), 7, xt.ncols(), &cfg.model.unet, blocks);
        (vs, net)
    };
    let ((vs, net), (ema_vs, ema_net)) = cfg.train.seeded_init(|| (build(), build()));
    let ema = Ema::new(&vs, ema_vs, ema_net, cfg.ema_decay)?;
    let meta = CheckpointMeta::new(
        ModelConfig::Dpfm(cfg.model.clone()),
        cfg.condition,
        input_norm,
        action_norm,
        &f,
        train_actions.view(),
    )?;
    let mask = |m: &Array2<f32>| mask_tensor(m, device);
    let yv = subset(&chunk_tensor(&yv, &meta.action_norm, device), cfg.valid_samples);
    let (a0, tau) = flow_noise(&yv, &mut Rng::substream(cfg.train.seed, "valid_noise", &[]));
    let valid = (
        subset(&normalized_tensor(&xv, &meta.input_norm, device), cfg.valid_samples),
        yv,
        subset(&mask(&mv), cfg.valid_samples),
        a0,
        tau,
    );
    let mut obj = DpfmObjective {
        x: normalized_tensor(&xt, &meta.input_norm, device),
        y: chunk_tensor(&yt, &meta.action_norm, device),
        m: mask(&mt),
        valid,
        vs,
        net,
        ema,
        context,
        meta,
    };
    let config = serde_json::to_value(cfg).map_err(|e| PolicyError::Invalid(e.to_string()))?;
    fit(run_dir, &cfg.train, &config, &mut obj, resume, on_epoch)
}
