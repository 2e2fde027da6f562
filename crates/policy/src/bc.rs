//! MLP behaviour cloning: MSE between the network's (normalised) action and the demonstrator's
//! (or a Gaussian mixture's negative log-likelihood of it, [`crate::head`]),
//! trained by the shared epoch loop ([`crate::fit`]) on the `/mask/train` demos and validated on
//! `/mask/valid`.

use std::ops::ControlFlow;
use std::path::Path;

use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor, nn};
use wiresort_dataset::DemoFile;
use wiresort_env::{EnvConfig, Rng};

use crate::checkpoint::{self, CheckpointMeta, ModelConfig};
use crate::chunks::{chunk_tensor, mask_tensor, split_chunk_targets};
use crate::condition::{Condition, ContextDropout, ContextTraining};
use crate::data::{Split, normalized_tensor};
use crate::ema::Ema;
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
    /// Decay of an exponential moving average of the weights, which is then what the run
    /// validates, saves and acts with (as DPFM-BC does; [`crate::ema`]): 0 for none (left out of
    /// the JSON then, so configs from before it are unchanged).
    #[serde(skip_serializing_if = "is_zero")]
    pub ema_decay: f64,
}

/// The samples of one dataset: inputs (S, D') and targets (S, H·7) of training and validation,
/// normalised, on the device (H = 1 without an action chunk). An object-set policy trains on
/// datasets of several object counts, one group each (D' differs between groups).
struct Group {
    x: Tensor,
    y: Tensor,
    xv: Tensor,
    yv: Tensor,
    /// With an action chunk: which target values count, (S, H·7) for training and validation
    /// (0 past a demo's end, where the last action is repeated).
    masks: Option<(Tensor, Tensor)>,
    /// Observation-noise augmentation: the observation columns.
    obs_cols: usize,
}

impl Group {
    /// The groups' samples as one group, in order (they share D'; `groups` is not empty).
    fn concat(mut groups: Vec<Group>) -> Group {
        if groups.len() == 1 {
            return groups.remove(0);
        }
        let cat = |f: &dyn Fn(&Group) -> &Tensor| Tensor::cat(&groups.iter().map(f).collect::<Vec<_>>(), 0);
        let masks = groups.iter().all(|g| g.masks.is_some()).then(|| {
            (
                cat(&|g| &g.masks.as_ref().expect("all masked").0),
                cat(&|g| &g.masks.as_ref().expect("all masked").1),
            )
        });
        Group {
            x: cat(&|g| &g.x),
            y: cat(&|g| &g.y),
            xv: cat(&|g| &g.xv),
            yv: cat(&|g| &g.yv),
            masks,
            obs_cols: groups[0].obs_cols,
        }
    }
}

/// MLP-BC as an [`Objective`] over the groups' training samples, indexed group after group.
struct BcObjective {
    vs: nn::VarStore,
    net: Mlp,
    groups: Vec<Group>,
    /// Dropout of the `obs+phase` one-hots.
    context: ContextDropout,
    /// Observation-noise std (normalised units).
    obs_noise: f64,
    /// The weight average that is validated and saved, if any (else the live weights are).
    ema: Option<Ema<Mlp>>,
    meta: CheckpointMeta,
}

impl BcObjective {
    /// The network that is validated and saved: the average with `ema_decay` > 0.
    fn kept(&self) -> (&Mlp, &nn::VarStore) {
        match &self.ema {
            Some(e) => (e.net(), e.vars()),
            None => (&self.net, &self.vs),
        }
    }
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
        self.groups.iter().map(|g| g.x.size()[0] as usize).sum()
    }

    /// The mean squared error over the batch `idx`; with several groups, each group's samples go
    /// through the network together and the errors are weighted by their share of the batch.
    fn loss(&mut self, idx: &Tensor, noise: &mut Rng) -> Tensor {
        if let [g] = &self.groups[..] {
            let x = self.context.apply(&g.x.index_select(0, idx), noise);
            let x = add_obs_noise(&x, (self.obs_noise, g.obs_cols), noise);
            let m = g.masks.as_ref().map(|(m, _)| m.index_select(0, idx));
            return self.net.loss(&x, &g.y.index_select(0, idx), m.as_ref());
        }
        let total = idx.size()[0] as f64;
        let mut loss: Option<Tensor> = None;
        let mut start = 0i64;
        for g in &self.groups {
            let n = g.x.size()[0];
            let mine = idx.masked_select(&idx.ge(start).logical_and(&idx.lt(start + n))) - start;
            start += n;
            let k = mine.size()[0];
            if k == 0 {
                continue;
            }
            let x = add_obs_noise(&g.x.index_select(0, &mine), (self.obs_noise, g.obs_cols), noise);
            let m = g.masks.as_ref().map(|(m, _)| m.index_select(0, &mine));
            let part = self.net.loss(&x, &g.y.index_select(0, &mine), m.as_ref()) * (k as f64 / total);
            loss = Some(match loss {
                Some(l) => l + part,
                None => part,
            });
        }
        loss.expect("a non-empty batch")
    }

    fn after_update(&mut self) {
        if let Some(e) = &mut self.ema {
            e.update();
        }
    }

    fn valid_loss(&mut self) -> f64 {
        let total: i64 = self.groups.iter().map(|g| g.xv.size()[0]).sum();
        let net = self.kept().0;
        tch::no_grad(|| {
            self.groups
                .iter()
                .map(|g| {
                    let l = net.loss(&g.xv, &g.yv, g.masks.as_ref().map(|(_, m)| m));
                    l.to_kind(Kind::Double).double_value(&[]) * g.xv.size()[0] as f64 / total as f64
                })
                .sum()
        })
    }

    fn save_checkpoint(&self, dir: &Path, epoch: usize, valid_loss: f64) -> Result<(), PolicyError> {
        checkpoint::save(dir, self.kept().1, &CheckpointMeta { epoch, valid_loss, ..self.meta.clone() })
    }

    fn extra_state(&self) -> Vec<(String, Tensor)> {
        self.ema.as_ref().map(Ema::state).unwrap_or_default()
    }

    fn load_extra_state(
        &mut self,
        named: &std::collections::BTreeMap<String, Tensor>,
        source: &Path,
    ) -> Result<(), PolicyError> {
        self.ema.as_mut().map_or(Ok(()), |e| e.load_state(named, source))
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
    train_bc_on(&[dataset], run_dir, cfg, device, resume, on_epoch)
}

/// Errors unless the datasets `files` can train one policy of `cfg`: one dataset, or an
/// object-set MLP (`object_set`, `obs` conditioning) over datasets of one task whose
/// observations differ only in their object count.
fn check_datasets(files: &[DemoFile], cfg: &BcConfig) -> Result<(), PolicyError> {
    let Some((first, rest)) = files.split_first() else {
        return Err(PolicyError::Invalid("no dataset to train on".into()));
    };
    if !cfg.mlp.object_set {
        // A flat network: further demos of the very same task (another collection seed or noise
        // level), as if they were one dataset.
        let task = |f: &DemoFile| EnvConfig { seed: 0, ..f.meta().env_config.clone() };
        for f in rest {
            if task(f) != task(first) || f.meta().obs_layout != first.meta().obs_layout {
                return Err(PolicyError::Invalid(format!(
                    "{} and {} hold different tasks (env_config or obs_layout differ, collection seeds \
                     aside): a flat policy trains on several datasets of one task; an object-set policy \
                     (--object-set) on several object counts",
                    first.path().display(),
                    f.path().display()
                )));
            }
        }
        return Ok(());
    }
    let shape = |f: &DemoFile| {
        let m = f.meta();
        let b = m.obs_layout.object_blocks();
        (m.env_config.task, b.start, b.size)
    };
    for f in rest {
        if shape(f) != shape(first) {
            return Err(PolicyError::Invalid(format!(
                "{} and {} hold different tasks or object layouts: an object-set policy trains on one task at any N",
                first.path().display(),
                f.path().display()
            )));
        }
    }
    Ok(())
}

/// [`train_bc`] on several datasets: demos of one task collected apart (a flat policy), or an
/// object-set policy over several object counts. The checkpoint records the first dataset's task
/// and layout, and the others in `also_datasets`.
pub fn train_bc_on(
    datasets: &[&Path],
    run_dir: &Path,
    cfg: &BcConfig,
    device: Device,
    resume: bool,
    on_epoch: &mut dyn FnMut(&EpochMetrics) -> ControlFlow<()>,
) -> Result<TrainReport, PolicyError> {
    cfg.train.validate()?;
    crate::ema::check_decay(cfg.ema_decay)?;
    if !(cfg.obs_noise.is_finite() && cfg.obs_noise >= 0.0) {
        return Err(PolicyError::Invalid(format!(
            "obs_noise {} must be a non-negative number",
            cfg.obs_noise
        )));
    }
    if cfg.mlp.object_set && (cfg.mlp.object_encoder.is_none() || cfg.condition != Condition::Obs) {
        return Err(PolicyError::Invalid(format!(
            "an object-set MLP needs an object encoder ({}) and `obs` conditioning",
            wiresort_io::options::OBJECT_ENCODER
        )));
    }
    let files = datasets.iter().map(|d| DemoFile::open(d)).collect::<Result<Vec<_>, _>>()?;
    check_datasets(&files, cfg)?;
    let f = &files[0];
    cfg.mlp.chunk.as_ref().map_or(Ok(()), crate::chunks::ActionChunk::validate)?;
    cfg.mlp.head.validate()?;
    let mut splits = Vec::with_capacity(files.len());
    let mut demos = Vec::with_capacity(files.len());
    for file in &files {
        let (train, valid) = Split::train_valid(file, cfg.condition)?;
        splits.push((
            train.flat_inputs()?,
            train.flat_actions()?,
            valid.flat_inputs()?,
            valid.flat_actions()?,
        ));
        demos.push((train, valid));
    }
    let blocks = f.meta().obs_layout.object_blocks();
    let (input_norm, context) = if cfg.mlp.object_set {
        let inputs: Vec<_> = splits.iter().map(|s| s.0.view()).collect();
        let norm = Normalizer::fit_set(cfg.norm, &inputs, blocks.start, blocks.size);
        (norm, cfg.context.fit(cfg.condition, splits[0].0.view(), cfg.norm, blocks.count)?.1)
    } else {
        // One normaliser over every dataset's training inputs (they share the layout).
        let sticks = f.meta().env_config.objects;
        if let [(x, ..)] = &splits[..] {
            cfg.context.fit(cfg.condition, x.view(), cfg.norm, sticks)?
        } else {
            let inputs: Vec<_> = splits.iter().map(|s| s.0.view()).collect();
            let x = ndarray::concatenate(ndarray::Axis(0), &inputs)
                .map_err(|e| PolicyError::Invalid(e.to_string()))?;
            cfg.context.fit(cfg.condition, x.view(), cfg.norm, sticks)?
        }
    };
    let actions: Vec<_> = splits.iter().map(|s| s.1.view()).collect();
    let yt =
        ndarray::concatenate(ndarray::Axis(0), &actions).map_err(|e| PolicyError::Invalid(e.to_string()))?;
    // The tanh head outputs (−1, 1): actions are always mapped onto that range (min/max);
    // `norm` selects the input normalisation.
    let action_norm = Normalizer::fit(NormKind::Minmax, yt.view());
    let build = || {
        let vs = nn::VarStore::new(device);
        let net =
            Mlp::with_objects(&vs.root(), splits[0].0.ncols(), 7 * cfg.mlp.horizon(), &cfg.mlp, Some(blocks));
        (vs, net)
    };
    // The live network is drawn first, so runs without an average start from the same weights.
    let ((vs, net), averaged) = cfg.train.seeded_init(|| (build(), (cfg.ema_decay > 0.0).then(build)));
    let ema = averaged.map(|(evs, enet)| Ema::new(&vs, evs, enet, cfg.ema_decay)).transpose()?;
    let mut meta = CheckpointMeta::new(
        ModelConfig::MlpBc(cfg.mlp.clone()),
        cfg.condition,
        input_norm,
        action_norm,
        f,
        yt.view(),
    )?;
    for other in &files[1..] {
        let path = other.path();
        meta.also_datasets.push((path.display().to_string(), crate::checkpoint::fingerprint(path)?));
    }
    let horizon = cfg.mlp.horizon();
    // Targets (S, H·7) and masks (S, H·7) of one split: the actions themselves without a chunk.
    let targets = |split: &Split,
                   flat: &ndarray::Array2<f32>|
     -> Result<(Tensor, Option<Tensor>), PolicyError> {
        if cfg.mlp.chunk.is_none() {
            return Ok((normalized_tensor(flat, &meta.action_norm, device), None));
        }
        let (y, m) = split_chunk_targets(split, horizon, false)?;
        let s = y.dim().0 as i64;
        let y = chunk_tensor(&y, &meta.action_norm, device).view([s, -1]);
        let m = mask_tensor(&m, device).unsqueeze(2).expand([s, horizon as i64, 7], false).reshape([s, -1]);
        Ok((y, Some(m)))
    };
    let mut groups = Vec::with_capacity(files.len());
    for ((file, (xt, yt, xv, yv)), (train, valid)) in files.iter().zip(&splits).zip(&demos) {
        let n = file.meta().obs_layout.objects();
        let norm = if cfg.mlp.object_set {
            meta.input_norm.for_objects(blocks.start, n)
        } else {
            meta.input_norm.clone()
        };
        let ((y, m), (y_v, m_v)) = (targets(train, yt)?, targets(valid, yv)?);
        groups.push(Group {
            x: normalized_tensor(xt, &norm, device),
            y,
            xv: normalized_tensor(xv, &norm, device),
            yv: y_v,
            masks: m.zip(m_v),
            obs_cols: file.meta().obs_layout.dim(),
        });
    }
    if !cfg.mlp.object_set {
        // Datasets of one task are one set of samples (and take the one-group path below).
        groups = vec![Group::concat(groups)];
    }
    let mut obj = BcObjective { groups, vs, net, context, obs_noise: cfg.obs_noise, ema, meta };
    let mut config = serde_json::to_value(cfg).map_err(|e| PolicyError::Invalid(e.to_string()))?;
    if datasets.len() > 1 {
        // The further datasets are part of the run: resuming with others is refused by `fit`.
        let names: Vec<String> = datasets[1..].iter().map(|d| d.display().to_string()).collect();
        config["also_datasets"] = serde_json::json!(names);
    }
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
