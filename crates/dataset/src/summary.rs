//! `dataset info`: what a dataset holds.

use std::collections::BTreeMap;

use serde::Serialize;
use wiresort_oracle::Phase;

use crate::error::DatasetError;
use crate::reader::DemoFile;

/// Summary of a dataset file.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The file.
    pub path: String,
    /// Demos.
    pub demos: usize,
    /// Transitions (`/data.total`).
    pub transitions: u64,
    /// Observation dimension.
    pub obs_dim: usize,
    /// Sticks.
    pub sticks: usize,
    /// Fraction of demos marked successful.
    pub success_rate: f64,
    /// Mean, min and max demo length.
    pub length_mean: f64,
    /// Shortest demo.
    pub length_min: usize,
    /// Longest demo.
    pub length_max: usize,
    /// Demos per stick order (`"[0, 1]"` → count).
    pub order_balance: BTreeMap<String, usize>,
    /// Steps per phase over all demos, in phase order.
    pub phase_histogram: serde_json::Map<String, serde_json::Value>,
    /// Demos in `/mask/train` and `/mask/valid`.
    pub mask_train: usize,
    /// Demos in `/mask/valid`.
    pub mask_valid: usize,
    /// File metadata.
    pub seed: u64,
    /// Order mode.
    pub order_mode: String,
    /// Config hash.
    pub env_config_hash: String,
    /// MuJoCo version.
    pub sim_version: String,
    /// Expert version.
    pub oracle_version: String,
    /// Writer version.
    pub wiresort_version: String,
}

/// Reads every demo and summarises the file.
pub fn summarize(f: &DemoFile) -> Result<Summary, DatasetError> {
    let mut order_balance = BTreeMap::new();
    let mut phase_counts = [0u64; Phase::COUNT];
    let (mut ok, mut lens) = (0usize, Vec::with_capacity(f.len()));
    for i in 0..f.len() {
        let d = f.demo(i)?;
        ok += d.success as usize;
        lens.push(d.len());
        *order_balance.entry(format!("{:?}", d.order)).or_insert(0) += 1;
        for &p in &d.phase {
            phase_counts[p as usize] += 1;
        }
    }
    let m = f.meta();
    let n = f.len().max(1) as f64;
    Ok(Summary {
        path: f.path().display().to_string(),
        demos: f.len(),
        transitions: f.total(),
        obs_dim: m.obs_layout.dim(),
        sticks: m.env_config.objects,
        success_rate: ok as f64 / n,
        length_mean: lens.iter().sum::<usize>() as f64 / n,
        length_min: lens.iter().copied().min().unwrap_or(0),
        length_max: lens.iter().copied().max().unwrap_or(0),
        order_balance,
        phase_histogram: Phase::ALL
            .iter()
            .map(|p| (p.name().to_string(), serde_json::json!(phase_counts[p.index() as usize])))
            .collect(),
        mask_train: f.mask("train")?.len(),
        mask_valid: f.mask("valid")?.len(),
        seed: m.seed,
        order_mode: m.order_mode.clone(),
        env_config_hash: m.env_config_hash.clone(),
        sim_version: m.sim_version.clone(),
        oracle_version: m.oracle_version.clone(),
        wiresort_version: m.wiresort_version.clone(),
    })
}
