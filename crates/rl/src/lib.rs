//! Online reinforcement learning for wiresort: residual TD3 on a frozen behaviour-cloning policy
//! (the study's section 5.1) and a demo-seeded SAC baseline, sharing one training loop.
//!
//! Read in data-flow order: [`config`] (hyper-parameters, presets), [`nets`] (batched ensembles, with [`fused`]
//! LayerNorm + ReLU and a hand-written backward),
//! [`nstep`] (n-step transitions with terminal vs truncation), [`replay`] (buffers, mixed
//! batches), [`offline`] (demos as transitions), [`agent`] (the updates), [`policy`] (the learned
//! policy behind the common `Policy` trait), [`records`] (metrics records), [`run_state`] (the
//! resumable state), [`train`](mod@train) (the loop: collect, learn, log and evaluate, checkpoint).

pub mod agent;
pub mod bench;
pub mod config;
pub mod error;
pub mod evaluate;
pub mod fused;
pub mod nets;
pub mod nstep;
pub mod offline;
pub mod policy;
pub mod records;
pub mod replay;
pub mod run_state;
pub mod trace;
pub mod train;
mod workers;

pub use config::{Algo, Precision, RlConfig, Schedule};
pub use error::RlError;
pub use evaluate::evaluate_dir;
pub use policy::{RlPolicy, is_rl_run};
pub use train::{Record, RunSpec, RunSummary, train};
