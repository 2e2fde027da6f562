//! Per-point state files (`DIR/points/<point>.json`) and the point's final result.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::SweepError;
use crate::error::file_err;
use crate::spec::{Point, eval_report};

/// Where a point stands, as recorded by the process that ran it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PointStatus {
    /// Its command is running (or its process died without a word: the launcher tells which).
    Running,
    /// Training finished; the final evaluation is next.
    Trained,
    /// Finished, with its evaluation report.
    Done,
    /// Its command returned an error.
    Failed,
}

/// The state file of one point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointState {
    /// Status.
    pub status: PointStatus,
    /// Host that ran it.
    pub host: String,
    /// Slurm job of the array task that ran it (`<array job>_<index>`), if any.
    pub slurm_job: Option<String>,
    /// Unix time of this record.
    pub updated: u64,
    /// The error of a failed point.
    pub error: Option<String>,
    /// How many times the point was started (a resumed point counts again).
    pub attempts: u32,
    /// Its training finished (kept across retries of the final evaluation, so a finished
    /// training is never run again).
    pub trained: bool,
    /// Process id of the runner on `host`.
    pub pid: u32,
}

/// Takes the point's lock (`points/<point>.lock`, an advisory file lock held while the point
/// runs, released when the returned file is dropped or the process dies): `None` when another
/// process holds it, so one point never runs twice at once.
pub fn lock_point(dir: &Path, p: &Point) -> Result<Option<std::fs::File>, SweepError> {
    let path = dir.join("points").join(format!("{}.lock", p.name));
    let parent = path.parent().expect("points/ is a parent");
    std::fs::create_dir_all(parent).map_err(file_err(parent))?;
    let f = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(file_err(&path))?;
    match f.try_lock() {
        Ok(()) => Ok(Some(f)),
        Err(std::fs::TryLockError::WouldBlock) => Ok(None),
        Err(std::fs::TryLockError::Error(e)) => Err(file_err(&path)(e)),
    }
}

/// The evaluation summary of a finished point (from its `wiresort eval --out` report).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PointResult {
    /// Success rate in [0, 1].
    pub success: f64,
    /// Episodes evaluated.
    pub episodes: usize,
    /// Mean return.
    pub return_mean: f64,
    /// Mean episode length.
    pub length_mean: f64,
    /// Evaluation seed.
    pub eval_seed: u64,
}

/// The state file of `p`.
pub fn state_path(dir: &Path, p: &Point) -> PathBuf {
    dir.join("points").join(format!("{}.json", p.name))
}

impl PointState {
    /// A new record of `status` by this process.
    pub fn now(status: PointStatus, attempts: u32, trained: bool) -> Self {
        let updated = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .map(|h| h.trim().to_string())
            .unwrap_or_else(|_| "?".into());
        let slurm_job = match (std::env::var("SLURM_ARRAY_JOB_ID"), std::env::var("SLURM_ARRAY_TASK_ID")) {
            (Ok(j), Ok(t)) => Some(format!("{j}_{t}")),
            _ => std::env::var("SLURM_JOB_ID").ok(),
        };
        Self { status, host, slurm_job, updated, error: None, attempts, trained, pid: std::process::id() }
    }

    /// Whether the process that wrote this record still runs (checked on its host only: `None`
    /// elsewhere).
    pub fn process_alive(&self) -> Option<bool> {
        let here = std::fs::read_to_string("/proc/sys/kernel/hostname").map(|h| h.trim().to_string()).ok()?;
        (here == self.host).then(|| Path::new(&format!("/proc/{}", self.pid)).exists())
    }

    /// Reads the state of `p` (`None`: never started).
    pub fn load(dir: &Path, p: &Point) -> Result<Option<Self>, SweepError> {
        let path = state_path(dir, p);
        if !path.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path).map_err(file_err(&path))?;
        serde_json::from_str(&text).map(Some).map_err(file_err(&path))
    }

    /// Writes the state of `p` atomically.
    pub fn save(&self, dir: &Path, p: &Point) -> Result<(), SweepError> {
        let path = state_path(dir, p);
        let parent = path.parent().expect("points/ is a parent");
        std::fs::create_dir_all(parent).map_err(file_err(parent))?;
        let text = serde_json::to_string_pretty(self).expect("a state serialises");
        wiresort_io::atomic_write(&path, text.as_bytes())?;
        Ok(())
    }
}

/// The result of a done point, read from its evaluation report (`None` while it has none).
pub fn point_result(dir: &Path, p: &Point) -> Result<Option<PointResult>, SweepError> {
    let path = eval_report(dir, p);
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path).map_err(file_err(&path))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(file_err(&path))?;
    let num = |k: &str| {
        v[k].as_f64().ok_or_else(|| SweepError::File {
            path: path.clone(),
            message: format!("field `{k}`: missing or not a number (not a `wiresort eval --out` report?)"),
        })
    };
    Ok(Some(PointResult {
        success: num("success_rate")?,
        episodes: num("episodes")? as usize,
        return_mean: num("return_mean")?,
        length_mean: num("length_mean")?,
        eval_seed: num("seed")? as u64,
    }))
}
