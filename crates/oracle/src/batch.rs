//! Running many expert episodes in parallel, in a deterministic order.

use rayon::prelude::*;
use wiresort_env::{EnvConfig, WireSortEnv};

use crate::config::OracleConfig;
use crate::episode::{Episode, run_expert};
use crate::error::OracleError;
use crate::order::PlannedEpisode;

/// Runs every planned episode on `workers` threads (0: one per core). Results are in plan order
/// and do not depend on `workers`; `on_done` is called (from worker threads) after each episode.
pub fn run_many(
    env_cfg: &EnvConfig,
    oracle_cfg: &OracleConfig,
    plans: &[PlannedEpisode],
    workers: usize,
    on_done: &(dyn Fn(&Episode) + Sync),
) -> Result<Vec<Episode>, OracleError> {
    env_cfg.validate().map_err(wiresort_env::EnvError::from)?;
    let model = env_cfg.compile_model().map_err(wiresort_env::EnvError::from)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(workers)
        .build()
        .map_err(|e| wiresort_env::EnvError::ThreadPool { threads: workers, message: e.to_string() })?;
    pool.install(|| {
        plans
            .par_iter()
            .map_init(
                || WireSortEnv::with_model(env_cfg.clone(), model.clone()),
                |env, plan| {
                    let env = env.as_mut().map_err(|e| OracleError::EnvSetup(e.to_string()))?;
                    let ep = run_expert(env, plan, oracle_cfg)?;
                    on_done(&ep);
                    Ok(ep)
                },
            )
            .collect()
    })
}
