//! Reproducible HDF5 demonstration datasets in robomimic's layout.
//!
//! ```text
//! /data            attrs: schema, schema_version, total, env_args, env_config_hash, seed,
//!                         sim_version, oracle_version, order_mode, obs_index_map, wiresort_version,
//!                         action_noise, rounds (JSON, only in files built from several collections)
//! /data/demo_<i>   attrs: num_samples, seed, order, success
//!     obs/<field> (T, w) f32 and next_obs/<field> (T, w) f32, one array per field of the index map
//!     (schema 2; schema 1 stored each as one (T, D) array, still read),
//!     actions (T, 7) f32, rewards (T,) f32, dones (T,) u8,
//!     success (T,) u8, phase (T,) u8, active (T,) u8, states (T, S) f64
//! /mask/train, /mask/valid   demo names
//! ```
//! See `docs/dataset.md`.

pub mod collect;
pub mod demo;
pub mod error;
pub mod reader;
pub mod replay;
pub mod schema;
pub mod summary;
pub mod writer;

pub use collect::{CollectOptions, CollectReport, Driven, collect, collect_driven};
pub use demo::Demo;
pub use error::DatasetError;
pub use reader::DemoFile;
pub use replay::{ReplayReport, replay};
pub use schema::{CollectRound, DatasetMeta, OLDEST_READABLE_VERSION, SCHEMA, SCHEMA_VERSION};
pub use summary::{Summary, summarize};
pub use writer::DemoWriter;
