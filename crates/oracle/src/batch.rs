//! Running many expert episodes in parallel, in a deterministic order.

use rayon::prelude::*;
use wiresort_env::{EnvConfig, WireSortEnv};

use crate::config::OracleConfig;
use crate::episode::{ActionNoise, Driver, Episode, run_driven};
use crate::error::OracleError;
use crate::order::PlannedEpisode;

/// Makes one worker's [`Driver`] (each worker thread gets its own).
pub type DriverFactory<'a> = dyn Fn() -> Result<Box<dyn Driver>, OracleError> + Sync + 'a;

/// Runs every planned episode on `workers` threads (0: one per core), the expert executing its
/// own actions with `oracle_cfg.action_noise`. Results are in plan order and do not depend on
/// `workers`; `on_done` is called (from worker threads) after each episode.
pub fn run_many(
    env_cfg: &EnvConfig,
    oracle_cfg: &OracleConfig,
    plans: &[PlannedEpisode],
    workers: usize,
    on_done: &(dyn Fn(&Episode) + Sync),
) -> Result<Vec<Episode>, OracleError> {
    let noise = oracle_cfg.action_noise;
    run_many_driven(
        env_cfg,
        oracle_cfg,
        plans,
        workers,
        &move || Ok(Box::new(ActionNoise::new(noise))),
        on_done,
    )
}

/// [`run_many`] with the actions executed by the drivers `make_driver` builds (one per worker),
/// the expert labelling every step. The results do not depend on `workers` as long as a
/// driver's actions depend only on its episode (its `reset` seed and observations).
pub fn run_many_driven(
    env_cfg: &EnvConfig,
    oracle_cfg: &OracleConfig,
    plans: &[PlannedEpisode],
    workers: usize,
    make_driver: &DriverFactory<'_>,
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
                || -> Result<_, OracleError> {
                    let env = WireSortEnv::with_model(env_cfg.clone(), model.clone())
                        .map_err(|e| OracleError::EnvSetup(e.to_string()))?;
                    Ok((env, make_driver()?))
                },
                |worker, plan| {
                    let (env, driver) = worker.as_mut().map_err(|e| OracleError::EnvSetup(e.to_string()))?;
                    let ep = run_driven(env, plan, oracle_cfg, driver.as_mut())?;
                    on_done(&ep);
                    Ok(ep)
                },
            )
            .collect()
    })
}
