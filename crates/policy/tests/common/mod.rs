//! Fixtures shared by the policy tests: a per-test temporary directory and a tiny expert dataset.

use std::path::{Path, PathBuf};

use wiresort_dataset::{CollectOptions, collect};
use wiresort_env::EnvConfig;
use wiresort_oracle::{OracleConfig, OrderMode};

/// A fresh directory for test `name`.
pub fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wiresort-policy-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `demos` fixed-order expert demos with `sticks` sticks in `d/demos.h5`.
pub fn dataset(d: &Path, sticks: usize, demos: usize) -> PathBuf {
    dataset_seeded(d, sticks, demos, 2)
}

/// `d/demos.h5`: `demos` expert demos of the fixed-order stick task, collected with `seed`.
pub fn dataset_seeded(d: &Path, sticks: usize, demos: usize, seed: u64) -> PathBuf {
    let out = d.join("demos.h5");
    let opts = CollectOptions {
        env: EnvConfig::for_sticks(sticks),
        oracle: OracleConfig::default(),
        order: OrderMode::Fixed,
        demos,
        seed,
        workers: 2,
        out: out.clone(),
        failures_out: None,
        overwrite: false,
        include: None,
    };
    collect(&opts, &|_| {}).unwrap();
    out
}
