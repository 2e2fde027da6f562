//! `collect`: run the expert over the planned episodes, keep the successes, write the dataset.
//!
//! Episodes run in parallel in batches but are accepted and written strictly in plan order, so
//! the file does not depend on the number of workers.

use std::path::PathBuf;
use std::time::Instant;

use wiresort_env::EnvConfig;
use wiresort_oracle::batch::run_many;
use wiresort_oracle::{Episode, ORACLE_VERSION, OracleConfig, OrderMode, permutations, plan};

use crate::demo::Demo;
use crate::error::DatasetError;
use crate::schema::DatasetMeta;
use crate::writer::DemoWriter;

/// What to collect.
#[derive(Debug, Clone)]
pub struct CollectOptions {
    /// Task configuration.
    pub env: EnvConfig,
    /// Expert configuration.
    pub oracle: OracleConfig,
    /// Stick order mode.
    pub order: OrderMode,
    /// Successful demos to keep (a multiple of N! for `paired`).
    pub demos: usize,
    /// Run seed.
    pub seed: u64,
    /// Worker threads (0: one per core).
    pub workers: usize,
    /// Output file.
    pub out: PathBuf,
    /// Where to write the failed episodes, if anywhere.
    pub failures_out: Option<PathBuf>,
    /// Replace `out` (and `failures_out`) when they exist; otherwise an existing file is refused
    /// before anything runs.
    pub overwrite: bool,
}

/// What a collection did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CollectReport {
    /// Demos written.
    pub demos: usize,
    /// Episodes run.
    pub attempts: usize,
    /// Failed episodes among them.
    pub failures: usize,
    /// Transitions written.
    pub transitions: u64,
    /// Wall-clock seconds.
    pub wall_seconds: f64,
    /// The dataset file.
    pub out: PathBuf,
}

/// Metadata of a collection run.
pub fn meta_for(env: &EnvConfig, order: OrderMode, seed: u64, action_noise: f64) -> DatasetMeta {
    DatasetMeta {
        seed,
        env_config: env.resolved(),
        env_config_hash: env.hash_hex(),
        sim_version: wiresort_sim::mujoco_version(),
        oracle_version: ORACLE_VERSION.to_string(),
        order_mode: order.name().to_string(),
        obs_layout: wiresort_env::ObsLayout::for_config(env),
        wiresort_version: env!("CARGO_PKG_VERSION").to_string(),
        action_noise,
    }
}

/// Runs the collection; `on_episode` sees every finished episode (for progress display).
pub fn collect(
    opts: &CollectOptions,
    on_episode: &(dyn Fn(&Episode) + Sync),
) -> Result<CollectReport, DatasetError> {
    let start = Instant::now();
    opts.env.validate().map_err(wiresort_env::EnvError::from)?;
    let n = opts.env.sticks;
    let perms = permutations(n);
    let k = perms.len();
    if opts.order == OrderMode::Paired && !opts.demos.is_multiple_of(k) {
        return Err(DatasetError::Invalid {
            path: opts.out.clone(),
            object: "--episodes".into(),
            reason: format!("paired order records every reset once per order: use a multiple of {k}"),
        });
    }
    if opts.demos == 0 {
        return Err(DatasetError::Invalid {
            path: opts.out.clone(),
            object: "--episodes".into(),
            reason: "0 demos: a dataset needs at least one (nothing written)".into(),
        });
    }
    let same = |a: &std::path::Path, b: &std::path::Path| {
        std::path::absolute(a).ok().zip(std::path::absolute(b).ok()).is_some_and(|(a, b)| a == b)
    };
    if opts.failures_out.as_deref().is_some_and(|f| same(f, &opts.out)) {
        return Err(DatasetError::Invalid {
            path: opts.out.clone(),
            object: "--save-failures".into(),
            reason: "is the same file as --out; give the failures a file of their own".into(),
        });
    }
    let noise = opts.oracle.action_noise;
    if !(noise.is_finite() && noise >= 0.0) {
        return Err(DatasetError::Invalid {
            path: opts.out.clone(),
            object: "--action-noise".into(),
            reason: format!("{noise} must be a non-negative number"),
        });
    }
    for p in std::iter::once(&opts.out).chain(&opts.failures_out) {
        wiresort_io::check_new_file(p, opts.overwrite)?;
    }
    let meta = meta_for(&opts.env, opts.order, opts.seed, noise);
    let mut writer = DemoWriter::create(&opts.out, &meta)?;
    let mut failed = match &opts.failures_out {
        Some(p) => Some(DemoWriter::create(p, &meta)?),
        None => None,
    };
    // Random order keeps exact balance: a quota of demos per permutation.
    let quota: Vec<usize> = (0..k).map(|i| opts.demos / k + usize::from(i < opts.demos % k)).collect();
    let mut taken = vec![0usize; k];
    let max_attempts = 3 * opts.demos + 50;
    let workers = if opts.workers == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        opts.workers
    };
    let batch = (8 * workers).div_ceil(k) * k;
    let (mut attempts, mut failures, mut transitions) = (0usize, 0usize, 0u64);
    while writer.len() < opts.demos {
        if attempts >= max_attempts {
            return Err(DatasetError::Invalid {
                path: opts.out.clone(),
                object: "collection".into(),
                reason: format!(
                    "only {} of {} demos succeeded in {attempts} episodes",
                    writer.len(),
                    opts.demos
                ),
            });
        }
        let plans = plan(opts.order, n, opts.seed, attempts + batch).split_off(attempts);
        let episodes = run_many(&opts.env, &opts.oracle, &plans, opts.workers, on_episode)?;
        attempts += plans.len();
        for group in episodes.chunks(if opts.order == OrderMode::Paired { k } else { 1 }) {
            for ep in group.iter().filter(|e| !e.success) {
                failures += 1;
                if let Some(w) = failed.as_mut() {
                    w.write(&Demo::from_episode(ep))?;
                }
            }
            if writer.len() >= opts.demos || !group.iter().all(|e| e.success) {
                continue;
            }
            if opts.order == OrderMode::Random {
                let p = perms.iter().position(|p| *p == group[0].order).unwrap_or(0);
                if taken[p] >= quota[p] {
                    continue;
                }
                taken[p] += 1;
            }
            for ep in group {
                transitions += ep.len() as u64;
                writer.write(&Demo::from_episode(ep))?;
            }
        }
    }
    let existing = wiresort_io::Existing::from_force(opts.overwrite);
    let out = writer.finish(existing)?;
    if let Some(w) = failed {
        w.finish(existing)?;
    }
    Ok(CollectReport {
        demos: opts.demos,
        attempts,
        failures,
        transitions,
        wall_seconds: start.elapsed().as_secs_f64(),
        out,
    })
}
