//! Layout constants and file-level metadata (attributes of `/data`).

use serde::{Deserialize, Serialize};
use wiresort_env::{EnvConfig, ObsLayout};

/// Value of the `/data.schema` attribute.
pub const SCHEMA: &str = "wiresort-demo";
/// Schema version this build writes. Version 2 stores `obs` and `next_obs` as groups of one
/// (T, width) array per observation field (robomimic's `obs/<key>` layout); version 1 stored
/// each as one flat (T, D) array and is still read.
pub const SCHEMA_VERSION: u32 = 2;
/// Oldest schema version this build reads.
pub const OLDEST_READABLE_VERSION: u32 = 1;

/// File-level metadata, stored as attributes of `/data` (strings are JSON where structured).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetMeta {
    /// Run seed of the collection.
    pub seed: u64,
    /// Resolved task configuration (`env_args.env_kwargs`).
    pub env_config: EnvConfig,
    /// `EnvConfig::hash_hex` of it.
    pub env_config_hash: String,
    /// MuJoCo version the demos were simulated with.
    pub sim_version: String,
    /// `wiresort_oracle::ORACLE_VERSION`.
    pub oracle_version: String,
    /// Order mode: `fixed`, `random` or `paired`.
    pub order_mode: String,
    /// Observation index map.
    pub obs_layout: ObsLayout,
    /// Version of wiresort that wrote the file.
    pub wiresort_version: String,
    /// Std of the noise on executed arm actions during collection (0: none).
    pub action_noise: f64,
    /// The collections a file was built from, in file order, when it was built from more than
    /// one or its episodes were driven by a policy (DAgger rounds); empty for one expert
    /// collection (attribute `rounds`, JSON, written only when non-empty).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rounds: Vec<CollectRound>,
}

/// One collection behind a file of several ([`DatasetMeta::rounds`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollectRound {
    /// Demos it added.
    pub demos: usize,
    /// Its run seed.
    pub seed: u64,
    /// Std of its action noise (expert-driven collections).
    pub action_noise: f64,
    /// The checkpoint whose policy executed the actions while the expert labelled every step
    /// (DAgger); `None`: the expert executed its own.
    pub policy: Option<String>,
    /// Probability that a step executed the expert's label instead of the policy's action.
    pub beta: f64,
    /// Idle steps after which the expert took over the rest of a driven episode (absent: never).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub takeover_idle: Option<usize>,
}

impl CollectRound {
    /// The single expert collection a file without `rounds` holds.
    pub fn of_plain(meta: &DatasetMeta, demos: usize) -> Self {
        Self {
            demos,
            seed: meta.seed,
            action_noise: meta.action_noise,
            policy: None,
            beta: 1.0,
            takeover_idle: None,
        }
    }
}

impl DatasetMeta {
    /// robomimic's `env_args` attribute: `{"env_name", "type", "env_kwargs"}`.
    pub fn env_args_json(&self) -> String {
        serde_json::json!({
            "env_name": "WireSort",
            "type": "wiresort",
            "env_kwargs": self.env_config.resolved(),
        })
        .to_string()
    }
}
