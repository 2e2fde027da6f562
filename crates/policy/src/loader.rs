//! Loading a policy from a checkpoint directory: the family named by its `checkpoint.json`
//! (MLP-BC, DPFM-BC, or an ensemble of them), checked against the observation layout it acts on.

use std::path::{Path, PathBuf};

use tch::Device;

use crate::batch::{PolicyBatch, Separate};
use crate::checkpoint::{ModelConfig, load_meta};
use crate::dpfm_policy::DpfmPolicy;
use crate::ensemble::Ensemble;
use crate::error::PolicyError;
use crate::mlp_policy::MlpPolicy;
use crate::policy::{InputPipeline, Policy};

/// Loads the policy in `dir` (MLP-BC, DPFM or an ensemble of them, from its `checkpoint.json`)
/// onto `device`, checking it was trained on observations of `layout`.
pub fn load_policy(
    dir: &Path,
    device: Device,
    layout: &wiresort_env::ObsLayout,
) -> Result<Box<dyn Policy>, PolicyError> {
    let meta = load_meta(dir)?;
    InputPipeline::new(meta.clone(), dir).check_layout(layout)?;
    if !meta.members.is_empty() {
        let members: Vec<PathBuf> = meta.members.iter().map(|m| dir.join(m)).collect();
        return Ok(Box::new(Ensemble::load(&members, device, layout)?));
    }
    Ok(match meta.model {
        ModelConfig::MlpBc(_) => Box::new(MlpPolicy::load(dir, device)?),
        ModelConfig::Dpfm(_) => Box::new(DpfmPolicy::load(dir, device)?),
    })
}

/// Loads `k ≥ 1` episodes of the checkpoint in `dir` (checked against `layout`): one network for
/// all of them where the policy batches (DPFM-BC), K separate policies otherwise (MLP-BC,
/// ensembles).
pub fn load_policy_batch(
    dir: &Path,
    device: Device,
    layout: &wiresort_env::ObsLayout,
    k: usize,
) -> Result<Box<dyn PolicyBatch>, PolicyError> {
    if k == 0 {
        return Err(PolicyError::Invalid("a policy batch needs at least one episode".into()));
    }
    let meta = load_meta(dir)?;
    InputPipeline::new(meta.clone(), dir).check_layout(layout)?;
    Ok(match meta.model {
        ModelConfig::Dpfm(_) if meta.members.is_empty() => Box::new(DpfmPolicy::load_batch(dir, device, k)?),
        _ => Box::new(Separate((0..k).map(|_| load_policy(dir, device, layout)).collect::<Result<_, _>>()?)),
    })
}

impl Ensemble {
    /// Loads the checkpoints `dirs` (MLP-BC or DPFM, any mix) onto `device`, each checked against
    /// `layout`.
    pub fn load(
        dirs: &[PathBuf],
        device: tch::Device,
        layout: &wiresort_env::ObsLayout,
    ) -> Result<Self, PolicyError> {
        let members = dirs.iter().map(|d| load_policy(d, device, layout)).collect::<Result<_, _>>()?;
        Self::new(members, dirs)
    }
}
