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
    meta: CheckpointMeta,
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
        meta,
    };
    let config = serde_json::to_value(cfg).map_err(|e| PolicyError::Invalid(e.to_string()))?;
    fit(run_dir, &cfg.train, &config, &mut obj, resume, on_epoch)
}
