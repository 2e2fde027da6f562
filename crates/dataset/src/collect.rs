//! `collect`: run the expert over the planned episodes, keep the successes, write the dataset;
//! [`collect_driven`]: the same with a learned policy executing the actions and the expert
//! labelling every step (DAgger), every episode kept, optionally after the demos of an earlier
//! file (the aggregate of the rounds).
//!
//! Episodes run in parallel in batches but are accepted and written strictly in plan order, so
//! the file does not depend on the number of workers.

use std::path::PathBuf;
use std::time::Instant;

use wiresort_env::EnvConfig;
use wiresort_oracle::batch::{DriverFactory, run_many, run_many_driven};
use wiresort_oracle::{Episode, ORACLE_VERSION, OracleConfig, OrderMode, permutations, plan};

use crate::demo::Demo;
use crate::error::DatasetError;
use crate::reader::DemoFile;
use crate::schema::{CollectRound, DatasetMeta};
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
    /// A dataset of the same task whose demos start the new file, in their order (the new
    /// episodes follow; their reset seeds must differ from its).
    pub include: Option<PathBuf>,
}

/// A policy executing the actions of a collection ([`collect_driven`]).
pub struct Driven<'a> {
    /// One driver per worker.
    pub make_driver: &'a DriverFactory<'a>,
    /// The checkpoint it runs (recorded in the file's `rounds`).
    pub policy: String,
    /// Probability that a step executes the expert's label instead (recorded).
    pub beta: f64,
    /// Idle steps after which the expert takes over (recorded; `None`: never).
    pub takeover_idle: Option<usize>,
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
        rounds: Vec::new(),
    }
}

/// Runs the collection; `on_episode` sees every finished episode (for progress display).
pub fn collect(
    opts: &CollectOptions,
    on_episode: &(dyn Fn(&Episode) + Sync),
) -> Result<CollectReport, DatasetError> {
    collect_driven(opts, None, on_episode)
}

/// The demos of `opts.include`, checked to be of the same task, expert and order mode as the
/// collection `meta` describes, with the rounds they came from.
fn included(
    path: &std::path::Path,
    meta: &DatasetMeta,
) -> Result<(Vec<Demo>, Vec<CollectRound>), DatasetError> {
    let f = DemoFile::open(path)?;
    let m = f.meta();
    let mismatch = |object: &str, theirs: &str, ours: &str| DatasetError::Invalid {
        path: path.to_path_buf(),
        object: object.into(),
        reason: format!(
            "is {theirs}, this collection's is {ours}: the demos to include must be of the same task and expert"
        ),
    };
    if m.env_config_hash != meta.env_config_hash {
        return Err(mismatch("/data.env_config_hash", &m.env_config_hash, &meta.env_config_hash));
    }
    if m.oracle_version != meta.oracle_version {
        return Err(mismatch("/data.oracle_version", &m.oracle_version, &meta.oracle_version));
    }
    if m.order_mode != meta.order_mode {
        return Err(mismatch("/data.order_mode", &m.order_mode, &meta.order_mode));
    }
    let demos = (0..f.len()).map(|i| f.demo(i)).collect::<Result<Vec<_>, _>>()?;
    let rounds =
        if m.rounds.is_empty() { vec![CollectRound::of_plain(m, demos.len())] } else { m.rounds.clone() };
    Ok((demos, rounds))
}

/// [`collect`] with `driven`'s policy executing the actions (every episode is kept, success or
/// not: the expert's labels of the states it reaches are the point) or, without `driven`, the
/// expert; after the demos of `opts.include` when given.
pub fn collect_driven(
    opts: &CollectOptions,
    driven: Option<&Driven<'_>>,
    on_episode: &(dyn Fn(&Episode) + Sync),
) -> Result<CollectReport, DatasetError> {
    let start = Instant::now();
    opts.env.validate().map_err(wiresort_env::EnvError::from)?;
    let n = opts.env.objects;
    let perms = permutations(n);
    let k = perms.len();
    if opts.order == OrderMode::Paired && !opts.demos.is_multiple_of(k) {
        return Err(DatasetError::Invalid {
            path: opts.out.clone(),
            object: "episodes".into(),
            reason: format!(
                "paired order records every reset once per order: use a multiple of {k} episodes"
            ),
        });
    }
    if opts.demos == 0 {
        return Err(DatasetError::Invalid {
            path: opts.out.clone(),
            object: "episodes".into(),
            reason: "0 demos: a dataset needs at least one (nothing written)".into(),
        });
    }
    let same = |a: &std::path::Path, b: &std::path::Path| {
        std::path::absolute(a).ok().zip(std::path::absolute(b).ok()).is_some_and(|(a, b)| a == b)
    };
    if opts.failures_out.as_deref().is_some_and(|f| same(f, &opts.out)) {
        return Err(DatasetError::Invalid {
            path: opts.out.clone(),
            object: "failures file".into(),
            reason: "is the same file as the dataset; give the failures a file of their own".into(),
        });
    }
    let noise = opts.oracle.action_noise;
    if !(noise.is_finite() && noise >= 0.0) {
        return Err(DatasetError::Invalid {
            path: opts.out.clone(),
            object: "action noise".into(),
            reason: format!("{noise} must be a non-negative number"),
        });
    }
    for p in std::iter::once(&opts.out).chain(&opts.failures_out) {
        wiresort_io::check_new_file(p, opts.overwrite)?;
    }
    let mut meta = meta_for(&opts.env, opts.order, opts.seed, noise);
    let (base, mut rounds) = match &opts.include {
        Some(p) => included(p, &meta)?,
        None => (Vec::new(), Vec::new()),
    };
    if driven.is_some() || opts.include.is_some() {
        rounds.push(CollectRound {
            demos: opts.demos,
            seed: opts.seed,
            action_noise: noise,
            policy: driven.map(|d| d.policy.clone()),
            beta: driven.map_or(1.0, |d| d.beta),
            takeover_idle: driven.and_then(|d| d.takeover_idle),
        });
        meta.rounds = rounds;
    }
    let mut writer = DemoWriter::create(&opts.out, &meta)?;
    for demo in &base {
        writer.write(demo)?;
    }
    let target = base.len() + opts.demos;
    let base_seeds: std::collections::HashSet<u64> = base.iter().map(|d| d.seed).collect();
    let mut failed = match &opts.failures_out {
        Some(p) => Some(DemoWriter::create(p, &meta)?),
        None => None,
    };
    // Random order keeps exact balance: a quota of demos per permutation.
    let quota: Vec<usize> = (0..k).map(|i| opts.demos / k + usize::from(i < opts.demos % k)).collect();
    let mut taken = vec![0usize; k];
    let max_attempts = if driven.is_some() { opts.demos } else { 3 * opts.demos + 50 };
    let workers = if opts.workers == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        opts.workers
    };
    let batch = (8 * workers).div_ceil(k) * k;
    let (mut attempts, mut failures, mut transitions) = (0usize, 0usize, 0u64);
    while writer.len() < target {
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
        let end = if driven.is_some() { max_attempts.min(attempts + batch) } else { attempts + batch };
        let plans = plan(opts.order, n, opts.seed, end).split_off(attempts);
        if let Some(p) = plans.iter().find(|p| base_seeds.contains(&p.seed)) {
            return Err(DatasetError::Invalid {
                path: opts.out.clone(),
                object: "seed".into(),
                reason: format!(
                    "episode {} would reset like an included demo (reset seed {}): collect with another seed",
                    p.index, p.seed
                ),
            });
        }
        let episodes = match driven {
            Some(d) => {
                // The expert labels the policy's states: its phase follows the state.
                let labeller = OracleConfig {
                    resync: true,
                    infer_order: opts.order != OrderMode::Fixed,
                    ..opts.oracle.clone()
                };
                run_many_driven(&opts.env, &labeller, &plans, opts.workers, d.make_driver, on_episode)?
            }
            None => run_many(&opts.env, &opts.oracle, &plans, opts.workers, on_episode)?,
        };
        attempts += plans.len();
        if driven.is_some() {
            for ep in &episodes {
                failures += usize::from(!ep.success);
                transitions += ep.len() as u64;
                writer.write(&Demo::from_episode(ep))?;
            }
            continue;
        }
        for group in episodes.chunks(if opts.order == OrderMode::Paired { k } else { 1 }) {
            for ep in group.iter().filter(|e| !e.success) {
                failures += 1;
                if let Some(w) = failed.as_mut() {
                    w.write(&Demo::from_episode(ep))?;
                }
            }
            if writer.len() >= target || !group.iter().all(|e| e.success) {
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
