//! Behaviour-cloning policies on tch (libtorch), device-generic (CPU by default).
//!
//! - [`Policy`]: `reset(seed)`, `act(obs) -> action`, normalisation inside;
//! - [`PolicyBatch`]: K episodes of one policy acting together (one network call per step);
//! - [`MlpPolicy`]: MLP-BC loaded from a checkpoint directory;
//! - [`train_bc`]: MLP-BC on the shared, resumable epoch loop ([`fit`]);
//! - [`DpfmPolicy`] / [`train_dpfm`]: flow-matching action chunks with a 1-D U-Net;
//! - [`Ensemble`]: several checkpoints of one dataset acting as one (the mean action);
//! - [`Normalizer`]: z-score / min-max statistics stored in the checkpoint;
//! - [`GripperLevels`]: the gripper commands the demonstrations use, which a policy executes.

pub mod batch;
pub mod bc;
pub mod bench;
pub mod checkpoint;
pub mod chunks;
pub mod condition;
pub mod conv;
pub mod data;
pub mod dpfm;
pub mod dpfm_policy;
mod ema;
pub mod ensemble;
pub mod error;
pub mod fit;
pub mod flow;
pub mod gripper;
pub mod head;
pub mod mlp;
pub mod normalizer;
pub mod object_encoder;
pub mod optim;
pub mod parallel;
pub mod phase_detector;
pub mod phase_net;
pub mod phase_train;
pub mod policy;
pub mod unet;

pub use batch::{PolicyBatch, Separate, load_policy_batch};
pub use bc::{BcConfig, train_bc, train_bc_on};
pub use checkpoint::CheckpointMeta;
pub use chunks::ChunkConfig;
pub use condition::{Condition, ContextTraining};
pub use dpfm::{DpfmConfig, DpfmModel, train_dpfm};
pub use dpfm_policy::{DpfmPolicy, NoiseMode};
pub use ensemble::Ensemble;
pub use error::PolicyError;
pub use fit::{EpochMetrics, Keep, TrainConfig, TrainReport};
pub use gripper::GripperLevels;
pub use mlp::{Mlp, MlpConfig};
pub use normalizer::{NormKind, Normalizer};
pub use optim::{AdamW, AdamWConfig};
pub use phase_detector::{DetectorMeta, PhaseDetector, PhaseSource, PhaseSourceKind, PhaseSourceSpec};
pub use phase_net::{PhaseArch, PhaseNetConfig};
pub use phase_train::{PhaseTrainConfig, train_phase};
pub use policy::{ChunkExecution, InputPipeline, MlpPolicy, Policy, load_policy};
pub use unet::{Unet1d, UnetConfig};
