//! MLP behaviour cloning: MSE between the network's (normalised) action and the demonstrator's,
//! trained by the shared epoch loop ([`crate::fit`]) on the `/mask/train` demos and validated on
//! `/mask/valid`.

use std::ops::ControlFlow;
use std::path::Path;

use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor, nn, nn::Module};
use wiresort_dataset::DemoFile;
use wiresort_env::Rng;

use crate::checkpoint::{self, CheckpointMeta, ModelConfig};
use crate::condition::{Condition, ContextDropout, ContextTraining};
use crate::data::{Split, normalized_tensor};
use crate::error::PolicyError;
use crate::fit::{EpochMetrics, Objective, TrainConfig, TrainReport, fit};
use crate::mlp::{Mlp, MlpConfig};
use crate::normalizer::{NormKind, Normalizer};

/// MLP-BC hyper-parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct BcConfig {
    /// Input conditioning.
    pub condition: Condition,
    /// Network shape.
    pub mlp: MlpConfig,
    /// Training on the `obs+phase` one-hots.
    pub context: ContextTraining,
    /// Normalisation of the inputs (actions are always min/max-mapped onto the tanh range).
    pub norm: NormKind,
    /// Optimisation.
    pub train: TrainConfig,
    /// Std of Gaussian noise added to the normalised observation columns of every training
    /// batch (not to the `obs+phase` one-hots), in units of each column's std: 0 for none (left
    /// out of the JSON then, so configs and pipeline hashes from before it are unchanged).
    #[serde(skip_serializing_if = "is_zero")]
    pub obs_noise: f64,
}

/// MLP-BC as an [`Objective`]: inputs (N, D') and targets (N, 7), both normalised, on the device.
struct BcObjective {
    vs: nn::VarStore,
    net: Mlp,
    x: Tensor,
    y: Tensor,
    xv: Tensor,
    yv: Tensor,
    /// Dropout of the `obs+phase` one-hots.
    context: ContextDropout,
    /// Observation-noise augmentation: std (normalised units) and the observation columns.
    obs_noise: (f64, usize),
    meta: CheckpointMeta,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// `x` (B, D') with N(0, σ²) noise added to its first `cols` columns (drawn from `rng`; no
/// draws when σ is 0).
fn add_obs_noise(x: &Tensor, (sigma, cols): (f64, usize), rng: &mut Rng) -> Tensor {
    if sigma <= 0.0 || cols == 0 {
        return x.shallow_clone();
    }
    let (b, d) = (x.size()[0], x.size()[1]);
    let mut n = vec![0f32; b as usize * d as usize];
    for row in n.chunks_mut(d as usize) {
        for v in &mut row[..cols] {
            *v = (sigma * rng.normal()) as f32;
        }
    }
    x + Tensor::from_slice(&n).view([b, d]).to_device(x.device()).to_kind(x.kind())
}

impl Objective for BcObjective {
    fn vars(&self) -> &nn::VarStore {
        &self.vs
    }

    fn samples(&self) -> usize {
        self.x.size()[0] as usize
    }

    fn loss(&mut self, idx: &Tensor, noise: &mut Rng) -> Tensor {
        let x = self.context.apply(&self.x.index_select(0, idx), noise);
        let x = add_obs_noise(&x, self.obs_noise, noise);
        let y = self.y.index_select(0, idx);
        self.net.forward(&x).mse_loss(&y, tch::Reduction::Mean)
    }

    fn valid_loss(&mut self) -> f64 {
        tch::no_grad(|| {
            self.net
                .forward(&self.xv)
                .mse_loss(&self.yv, tch::Reduction::Mean)
                .to_kind(Kind::Double)
                .double_value(&[])
        })
    }

    fn save_checkpoint(&self, dir: &Path, epoch: usize, valid_loss: f64) -> Result<(), PolicyError> {
        checkpoint::save(dir, &self.vs, &CheckpointMeta { epoch, valid_loss, ..self.meta.clone() })
    }
}

/// Trains MLP-BC on `dataset` into `run_dir` on `device` (continuing it with `resume`);
/// `on_epoch` sees each epoch's metrics and may stop the run early.
pub fn train_bc(
    dataset: &Path,
    run_dir: &Path,
    cfg: &BcConfig,
    device: Device,
    resume: bool,
    on_epoch: &mut dyn FnMut(&EpochMetrics) -> ControlFlow<()>,
) -> Result<TrainReport, PolicyError> {
    cfg.train.validate()?;
    if !(cfg.obs_noise.is_finite() && cfg.obs_noise >= 0.0) {
        return Err(PolicyError::Invalid(format!(
            "obs_noise {} must be a non-negative number",
            cfg.obs_noise
        )));
    }
    let f = DemoFile::open(dataset)?;
    let (train, valid) = Split::train_valid(&f, cfg.condition)?;
    let (xt, yt) = (train.flat_inputs()?, train.flat_actions()?);
    let (input_norm, context) =
        cfg.context.fit(cfg.condition, xt.view(), cfg.norm, f.meta().env_config.sticks)?;
    // The tanh head outputs (−1, 1): actions are always mapped onto that range (min/max);
    // `norm` selects the input normalisation.
    let action_norm = Normalizer::fit(NormKind::Minmax, yt.view());
    let (vs, net) = cfg.train.seeded_init(|| {
        let vs = nn::VarStore::new(device);
        let blocks = Some(f.meta().obs_layout.object_blocks());
        let net = Mlp::with_objects(&vs.root(), xt.ncols(), 7, &cfg.mlp, blocks);
        (vs, net)
    });
    let meta = CheckpointMeta::new(
        ModelConfig::MlpBc(cfg.mlp.clone()),
        cfg.condition,
        input_norm,
        action_norm,
        &f,
        yt.view(),
    )?;
    let mut obj = BcObjective {
        x: normalized_tensor(&xt, &meta.input_norm, device),
        y: normalized_tensor(&yt, &meta.action_norm, device),
        xv: normalized_tensor(&valid.flat_inputs()?, &meta.input_norm, device),
        yv: normalized_tensor(&valid.flat_actions()?, &meta.action_norm, device),
        vs,
        net,
        context,
        obs_noise: (cfg.obs_noise, f.meta().obs_layout.dim()),
        meta,
    };
    let config = serde_json::to_value(cfg).map_err(|e| PolicyError::Invalid(e.to_string()))?;
    fit(run_dir, &cfg.train, &config, &mut obj, resume, on_epoch)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obs_noise_touches_only_the_observation_columns_with_the_given_std() {
        let x = Tensor::zeros([2000, 5], (Kind::Float, Device::Cpu));
        let y = add_obs_noise(&x, (0.5, 3), &mut Rng::from_seed(1));
        let std = y.narrow(1, 0, 3).std(true).double_value(&[]);
        assert!((std - 0.5).abs() < 0.02, "std {std}");
        assert_eq!(y.narrow(1, 3, 2).abs().max().double_value(&[]), 0.0);
        let z = add_obs_noise(&x, (0.5, 3), &mut Rng::from_seed(1));
        assert!(y.equal(&z), "seeded: the same noise twice");
        assert!(add_obs_noise(&x, (0.0, 3), &mut Rng::from_seed(1)).equal(&x));
    }
}
