//! Training the learned phase detector on a dataset's expert labels (`/phase`, `/active`), by the
//! shared epoch loop ([`crate::fit`]) on whole episodes: a batch is B training demos, padded to the
//! longest, inputs (B, T, D) → logits (B, T, 8 + N), loss = mean cross-entropy of the phase plus
//! mean cross-entropy of the active object over the real (unpadded) steps.

use std::cell::Cell;
use std::ops::ControlFlow;
use std::path::Path;

use ndarray::{Array2, Axis, concatenate};
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Reduction, Tensor, nn};
use wiresort_dataset::DemoFile;
use wiresort_env::Rng;
use wiresort_oracle::Phase;

use crate::checkpoint::{fingerprint, save_as};
use crate::error::PolicyError;
use crate::fit::{EpochMetrics, Objective, TrainConfig, TrainReport, fit};
use crate::normalizer::{NormKind, Normalizer};
use crate::phase_detector::{DETECTOR_META, DetectorMeta};
use crate::phase_net::{PhaseNet, PhaseNetConfig, decode};

/// Target value of padded steps (ignored by the loss and the accuracy).
const PAD: i64 = -100;

/// Phase-detector training settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhaseTrainConfig {
    /// Network shape.
    pub model: PhaseNetConfig,
    /// Optimisation (`batch_size` counts episodes).
    pub train: TrainConfig,
    /// Std of Gaussian noise added to every training batch's normalised observations (units of
    /// each value's std), so the detector does not rely on noise-free values.
    pub obs_noise: f64,
}

impl Default for PhaseTrainConfig {
    fn default() -> Self {
        Self {
            model: PhaseNetConfig::default(),
            train: TrainConfig { epochs: 30, batch_size: 16, ..TrainConfig::default() },
            obs_noise: 0.0,
        }
    }
}

/// Demos as padded tensors on the device.
pub struct EpisodeBatch {
    /// Normalised observations (E, T_max, D), zero past each demo's end.
    pub x: Tensor,
    /// Phase labels (E, T_max), −100 past the end.
    pub phase: Tensor,
    /// Active-object labels (E, T_max), −100 past the end.
    pub active: Tensor,
    /// Length of each demo.
    pub lengths: Vec<usize>,
}

impl EpisodeBatch {
    /// The demos `names` of `f`, normalised by `norm` (fitted on them when `None`), on `device`.
    pub fn load(
        f: &DemoFile,
        names: &[String],
        norm: Option<&Normalizer>,
        device: Device,
    ) -> Result<(Self, Normalizer), PolicyError> {
        let mut demos = Vec::with_capacity(names.len());
        for name in names {
            demos.push(crate::data::masked_demo(f, name)?);
        }
        if demos.is_empty() {
            return Err(PolicyError::Invalid(format!("{}: the split is empty", f.path().display())));
        }
        let norm = match norm {
            Some(n) => n.clone(),
            None => {
                let views: Vec<_> = demos.iter().map(|d| d.obs.view()).collect();
                let all = concatenate(Axis(0), &views).map_err(|e| PolicyError::Invalid(e.to_string()))?;
                Normalizer::fit(NormKind::Zscore, all.view())
            }
        };
        let (e, d) = (demos.len(), f.meta().obs_layout.dim());
        let t_max = demos.iter().map(|d| d.len()).max().unwrap_or(0);
        let mut x = vec![0f32; e * t_max * d];
        let (mut phase, mut active) = (vec![PAD; e * t_max], vec![PAD; e * t_max]);
        for (k, demo) in demos.iter().enumerate() {
            let obs: Array2<f32> = demo.obs.as_standard_layout().into_owned();
            for (t, row) in obs.rows().into_iter().enumerate() {
                let dst = &mut x[(k * t_max + t) * d..(k * t_max + t + 1) * d];
                dst.copy_from_slice(row.as_slice().expect("standard layout"));
                norm.normalize(dst);
                phase[k * t_max + t] = demo.phase[t] as i64;
                active[k * t_max + t] = demo.active[t] as i64;
            }
        }
        let shape = [e as i64, t_max as i64];
        Ok((
            Self {
                x: Tensor::from_slice(&x).view([e as i64, t_max as i64, d as i64]).to_device(device),
                phase: Tensor::from_slice(&phase).view(shape).to_device(device),
                active: Tensor::from_slice(&active).view(shape).to_device(device),
                lengths: demos.iter().map(|d| d.len()).collect(),
            },
            norm,
        ))
    }

    /// Demos `idx` (indices into this batch), cut to the longest of them: (x, phase, active).
    fn select(&self, idx: &[i64]) -> (Tensor, Tensor, Tensor) {
        let t = idx.iter().map(|&i| self.lengths[i as usize]).max().unwrap_or(0) as i64;
        let i = Tensor::from_slice(idx).to_device(self.x.device());
        let cut = |v: &Tensor| v.index_select(0, &i).narrow(1, 0, t);
        (cut(&self.x), cut(&self.phase), cut(&self.active))
    }
}

/// Mean cross-entropy of phase plus of active object over the real steps, for logits (B, T, 8+N).
fn loss_of(logits: &Tensor, phase: &Tensor, active: &Tensor) -> Tensor {
    let n = logits.size()[2] - Phase::COUNT as i64;
    let ce = |l: Tensor, y: &Tensor, c: i64| {
        l.reshape([-1, c]).cross_entropy_loss::<Tensor>(&y.reshape([-1]), None, Reduction::Mean, PAD, 0.0)
    };
    ce(logits.narrow(2, 0, Phase::COUNT as i64), phase, Phase::COUNT as i64)
        + ce(logits.narrow(2, Phase::COUNT as i64, n), active, n)
}

/// Per-step accuracy counts of `net` on `data` in chunks of `chunk` demos: (steps where phase
/// and active are both right, steps), and the mean loss.
pub fn score(net: &PhaseNet, data: &EpisodeBatch, chunk: usize) -> (usize, usize, f64) {
    let (mut right, mut steps, mut loss_sum) = (0i64, 0i64, 0.0);
    tch::no_grad(|| {
        let ids: Vec<i64> = (0..data.lengths.len() as i64).collect();
        for c in ids.chunks(chunk.max(1)) {
            let (x, p, a) = data.select(c);
            let logits = net.forward(&x);
            let real = p.ne(PAD);
            let n = real.sum(Kind::Int64).int64_value(&[]);
            loss_sum += loss_of(&logits, &p, &a).double_value(&[]) * n as f64;
            let (pp, pa) = decode(&logits);
            let ok = pp.eq_tensor(&p).logical_and(&pa.eq_tensor(&a)).logical_and(&real);
            right += ok.sum(Kind::Int64).int64_value(&[]);
            steps += n;
        }
    });
    (right as usize, steps as usize, loss_sum / steps.max(1) as f64)
}

struct PhaseObjective {
    vs: nn::VarStore,
    net: PhaseNet,
    train: EpisodeBatch,
    valid: EpisodeBatch,
    obs_noise: f64,
    accuracy: Cell<f64>,
    meta: DetectorMeta,
}

impl Objective for PhaseObjective {
    fn vars(&self) -> &nn::VarStore {
        &self.vs
    }

    fn samples(&self) -> usize {
        self.train.lengths.len()
    }

    fn loss(&mut self, idx: &Tensor, noise: &mut Rng) -> Tensor {
        let ids: Vec<i64> = Vec::try_from(idx.to_device(Device::Cpu)).expect("int64 indices");
        let (mut x, p, a) = self.train.select(&ids);
        if self.obs_noise > 0.0 {
            let draws: Vec<f32> = (0..x.numel()).map(|_| (self.obs_noise * noise.normal()) as f32).collect();
            let noise = Tensor::from_slice(&draws).view(x.size().as_slice()).to_device(x.device());
            x += noise;
        }
        loss_of(&self.net.forward(&x), &p, &a)
    }

    fn valid_loss(&mut self) -> f64 {
        let (right, steps, loss) = score(&self.net, &self.valid, 32);
        self.accuracy.set(right as f64 / steps.max(1) as f64);
        loss
    }

    fn save_checkpoint(&self, dir: &Path, epoch: usize, valid_loss: f64) -> Result<(), PolicyError> {
        let meta =
            DetectorMeta { epoch, valid_loss, valid_accuracy: self.accuracy.get(), ..self.meta.clone() };
        save_as(dir, &self.vs, DETECTOR_META, &meta)
    }
}

/// Trains a phase detector on `dataset` (its `/mask/train` demos; `/mask/valid` selects the best
/// epoch) into `run_dir` on `device` (continuing it with `resume`).
pub fn train_phase(
    dataset: &Path,
    run_dir: &Path,
    cfg: &PhaseTrainConfig,
    device: Device,
    resume: bool,
    on_epoch: &mut dyn FnMut(&EpochMetrics) -> ControlFlow<()>,
) -> Result<TrainReport, PolicyError> {
    cfg.train.validate()?;
    cfg.model.validate().map_err(PolicyError::Invalid)?;
    if !(cfg.obs_noise.is_finite() && cfg.obs_noise >= 0.0) {
        return Err(PolicyError::Invalid(format!(
            "obs_noise {} must be a non-negative number",
            cfg.obs_noise
        )));
    }
    let f = DemoFile::open(dataset)?;
    let m = f.meta();
    let (train, norm) = EpisodeBatch::load(&f, &f.mask("train")?, None, device)?;
    let valid_names = f.mask("valid")?;
    let valid_names = if valid_names.is_empty() { f.mask("train")? } else { valid_names };
    let (valid, _) = EpisodeBatch::load(&f, &valid_names, Some(&norm), device)?;
    let (vs, net) = cfg.train.seeded_init(|| {
        let vs = nn::VarStore::new(device);
        let net = PhaseNet::new(&vs.root(), m.obs_layout.dim(), m.obs_layout.objects(), &cfg.model);
        (vs, net)
    });
    let meta = DetectorMeta {
        model: cfg.model.clone(),
        input_norm: norm,
        obs_layout: m.obs_layout.clone(),
        env: m.env_config.clone(),
        dataset: f.path().display().to_string(),
        dataset_fingerprint: fingerprint(f.path())?,
        epoch: 0,
        valid_loss: f64::NAN,
        valid_accuracy: 0.0,
        wiresort_version: env!("CARGO_PKG_VERSION").to_string(),
    };
    let mut obj =
        PhaseObjective { vs, net, train, valid, obs_noise: cfg.obs_noise, accuracy: Cell::new(0.0), meta };
    let config = serde_json::to_value(cfg).map_err(|e| PolicyError::Invalid(e.to_string()))?;
    fit(run_dir, &cfg.train, &config, &mut obj, resume, on_epoch)
}
