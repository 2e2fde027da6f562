//! Behaviour-cloning policies on tch (libtorch), device-generic (CPU by default).
//!
//! - [`Policy`]: `reset()`, `act(obs) -> action`, normalisation inside;
//! - [`MlpPolicy`]: MLP-BC loaded from a checkpoint directory;
//! - [`train_bc`]: the MLP-BC training loop;
//! - [`Normalizer`]: z-score / min-max statistics stored in the checkpoint.

pub mod checkpoint;
pub mod condition;
pub mod error;
pub mod mlp;
pub mod normalizer;
pub mod policy;
pub mod train;

pub use checkpoint::CheckpointMeta;
pub use condition::Condition;
pub use error::PolicyError;
pub use mlp::{Mlp, MlpConfig};
pub use normalizer::{NormKind, Normalizer};
pub use policy::{MlpPolicy, Policy};
pub use train::{BcConfig, EpochMetrics, TrainReport, train_bc};
