//! Checkpoints: `model.safetensors` (weights) beside `checkpoint.json` (everything needed to
//! rebuild and run the policy: network config, normalisers, condition, obs layout, dataset).
//! Both are written to temporary files and renamed, weights first.

use std::path::{Path, PathBuf};

use tch::nn;

use ndarray::ArrayView2;
use serde::{Deserialize, Serialize};
use wiresort_dataset::DemoFile;
use wiresort_env::ObsLayout;
use wiresort_oracle::OrderMode;

use crate::chunks::ChunkConfig;
use crate::condition::Condition;
use crate::error::PolicyError;
use crate::gripper::GripperLevels;
use crate::mlp::MlpConfig;
use crate::normalizer::Normalizer;
use crate::unet::UnetConfig;

/// Weights file name.
pub const WEIGHTS: &str = "model.safetensors";
/// Metadata file name.
pub const META: &str = "checkpoint.json";
/// Metadata file name of a phase detector ([`crate::phase_detector`]).
pub const DETECTOR_META: &str = "detector.json";
/// Sub-directory of a policy checkpoint holding a detector attached to it
/// ([`crate::phase_detector::attach`]): the policy then takes its phase context from that
/// detector when loaded.
pub const ATTACHED: &str = "phase_detector";

/// The network part of a DPFM checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DpfmModel {
    /// U-Net shape.
    pub unet: UnetConfig,
    /// Chunking and sampling.
    pub chunk: ChunkConfig,
}

/// Policy family of a checkpoint and its network shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelConfig {
    /// Single-step MLP behaviour cloning.
    MlpBc(MlpConfig),
    /// Flow-matching action chunks with the 1-D U-Net.
    Dpfm(DpfmModel),
}

/// Everything but the weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointMeta {
    /// Policy family and network shape.
    pub model: ModelConfig,
    /// Input conditioning.
    pub condition: Condition,
    /// Normaliser of the policy input (observation [+ context]).
    pub input_norm: Normalizer,
    /// Normaliser of the actions.
    pub action_norm: Normalizer,
    /// Observation index map the policy was trained on.
    pub obs_layout: ObsLayout,
    /// The task the policy was trained on (the dataset's resolved env config); absent in
    /// checkpoints written before it was stored (see [`CheckpointMeta::task`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub env: Option<wiresort_env::EnvConfig>,
    /// Goal yaw of the task (the phase tracker needs it).
    pub goal_yaw: f64,
    /// The gripper labels of the training actions: the policy executes the one nearest its
    /// output ([`GripperLevels`]). Absent in checkpoints written before (raw output).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gripper_levels: Option<GripperLevels>,
    /// Stick order the phase tracker assumes (`Some` for fixed-order data, `None` to infer).
    pub tracker_order: Option<Vec<usize>>,
    /// Dataset the policy was trained on.
    pub dataset: String,
    /// FNV-1a 64 fingerprint of the dataset file's bytes.
    pub dataset_fingerprint: String,
    /// Further datasets trained on together with `dataset` (an object-set policy over several
    /// object counts): path and fingerprint of each.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub also_datasets: Vec<(String, String)>,
    /// An ensemble checkpoint ([`crate::Ensemble`]): its members' checkpoint directories,
    /// relative to this one. This file is then the first member's metadata with this list, and
    /// the directory holds no weights of its own.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub members: Vec<String>,
    /// Epoch the weights are from.
    pub epoch: usize,
    /// Validation loss at that epoch.
    pub valid_loss: f64,
    /// Version of wiresort that wrote it.
    pub wiresort_version: String,
}

impl CheckpointMeta {
    /// Metadata of a policy trained on `f` with training actions `actions` (T, 7) (epoch 0, no
    /// validation loss yet).
    pub fn new(
        model: ModelConfig,
        condition: Condition,
        input_norm: Normalizer,
        action_norm: Normalizer,
        f: &DemoFile,
        actions: ArrayView2<f32>,
    ) -> Result<Self, PolicyError> {
        let m = f.meta();
        Ok(Self {
            model,
            condition,
            input_norm,
            action_norm,
            obs_layout: m.obs_layout.clone(),
            env: Some(m.env_config.clone()),
            goal_yaw: m.env_config.goal_yaw,
            gripper_levels: GripperLevels::of_labels(actions.column(6).iter().copied()),
            tracker_order: OrderMode::from_name(&m.order_mode)
                .and_then(|mode| mode.tracker_order(&m.env_config)),
            dataset: f.path().display().to_string(),
            dataset_fingerprint: fingerprint(f.path())?,
            also_datasets: Vec::new(),
            members: Vec::new(),
            epoch: 0,
            valid_loss: f64::INFINITY,
            wiresort_version: env!("CARGO_PKG_VERSION").to_string(),
        })
    }
}

impl CheckpointMeta {
    /// Whether the policy is an object-set MLP (one network for any number of objects).
    pub fn object_set(&self) -> bool {
        matches!(&self.model, ModelConfig::MlpBc(m) if m.object_set)
    }

    /// Errors if the checkpoint in `dir` is an ensemble (for loaders of one network).
    pub fn check_single(&self, dir: &Path) -> Result<(), PolicyError> {
        if self.members.is_empty() {
            return Ok(());
        }
        Err(PolicyError::Checkpoint {
            path: dir.join(META),
            message: format!(
                "is an ensemble of {} checkpoints (load it as a policy; options for one network do not apply)",
                self.members.len()
            ),
        })
    }

    /// The task the policy was trained on (older checkpoints: the default task of its layout).
    pub fn task(&self) -> wiresort_env::EnvConfig {
        self.env.clone().unwrap_or_else(|| wiresort_env::EnvConfig::for_layout(&self.obs_layout))
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> PolicyError + '_ {
    move |e| PolicyError::Io { path: path.to_path_buf(), message: e.to_string() }
}

/// Saves `vs` and `meta` into `dir` (created if needed), atomically per file.
pub fn save(dir: &Path, vs: &tch::nn::VarStore, meta: &CheckpointMeta) -> Result<(), PolicyError> {
    save_as(dir, vs, META, meta)
}

/// Saves `vs` as `dir/model.safetensors` and `meta` as `dir/{meta_name}` (created if needed),
/// atomically per file, weights first.
pub fn save_as(
    dir: &Path,
    vs: &tch::nn::VarStore,
    meta_name: &str,
    meta: &impl Serialize,
) -> Result<(), PolicyError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let weights = dir.join(WEIGHTS);
    let tmp = dir.join(format!(".{WEIGHTS}.tmp.safetensors"));
    vs.save(&tmp)?;
    std::fs::rename(&tmp, &weights).map_err(io(&weights))?;
    let text = serde_json::to_string_pretty(meta).map_err(|e| PolicyError::Invalid(e.to_string()))?;
    wiresort_io::atomic_write(&dir.join(meta_name), text.as_bytes())?;
    Ok(())
}

/// Copies the checkpoint in `src` into `dst` (created if needed): weights, then metadata, and an
/// attached phase detector; an ensemble with each of its members. Atomic per file.
pub fn copy_checkpoint(src: &Path, dst: &Path) -> Result<(), PolicyError> {
    let meta = load_meta(src)?;
    std::fs::create_dir_all(dst).map_err(io(dst))?;
    for m in &meta.members {
        copy_checkpoint(&src.join(m), &dst.join(m))?;
    }
    let files: &[&str] = if meta.members.is_empty() { &[WEIGHTS, META] } else { &[META] };
    for f in files {
        let s = src.join(f);
        wiresort_io::atomic_write(&dst.join(f), &std::fs::read(&s).map_err(io(&s))?)?;
    }
    let detector = src.join(ATTACHED);
    if detector.is_dir() {
        copy_files(&detector, &dst.join(ATTACHED), &[WEIGHTS, DETECTOR_META])?;
    }
    Ok(())
}

/// Reads `dir/checkpoint.json`.
pub fn load_meta(dir: &Path) -> Result<CheckpointMeta, PolicyError> {
    if !dir.join(META).exists() && dir.join(DETECTOR_META).exists() {
        return Err(PolicyError::Checkpoint {
            path: dir.to_path_buf(),
            message: format!(
                "is a phase detector (`wiresort train phase`), not a policy; pass it as {}",
                wiresort_io::options::PHASE_MODEL
            ),
        });
    }
    load_json(&dir.join(META))
}

/// Reads a JSON metadata file (the error names the file and the field).
pub fn load_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, PolicyError> {
    let text = std::fs::read_to_string(path).map_err(|e| PolicyError::Checkpoint {
        path: path.to_path_buf(),
        message: format!("cannot read: {e}"),
    })?;
    serde_json::from_str(&text)
        .map_err(|e| PolicyError::Checkpoint { path: path.to_path_buf(), message: format!("invalid: {e}") })
}

/// Copies the files `names` of `src` into `dst` (created if needed), atomically per file.
pub(crate) fn copy_files(src: &Path, dst: &Path, names: &[&str]) -> Result<(), PolicyError> {
    std::fs::create_dir_all(dst).map_err(io(dst))?;
    for f in names {
        let (s, d) = (src.join(f), dst.join(f));
        wiresort_io::atomic_write(&d, &std::fs::read(&s).map_err(io(&s))?)?;
    }
    Ok(())
}

/// Loads the weights file of `dir` into `vs`.
pub(crate) fn load_weights(vs: &mut nn::VarStore, dir: &Path) -> Result<(), PolicyError> {
    let w = weights_path(dir);
    if !w.is_file() {
        return Err(PolicyError::Checkpoint {
            path: w,
            message: "is missing: this run directory keeps its config and evaluations but not its weights"
                .into(),
        });
    }
    vs.load(&w).map_err(|e| PolicyError::Checkpoint { path: w.clone(), message: e.to_string() })
}

/// Path of the weights file of `dir`.
pub fn weights_path(dir: &Path) -> PathBuf {
    dir.join(WEIGHTS)
}

/// FNV-1a 64 of a file's bytes (hex).
pub fn fingerprint(path: &Path) -> Result<String, PolicyError> {
    Ok(fnv1a_hex(&std::fs::read(path).map_err(io(path))?))
}

/// FNV-1a 64 of `bytes`, as 16 hex digits.
pub fn fnv1a_hex(bytes: &[u8]) -> String {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    format!("{h:016x}")
}
