//! `VecEnv`: K environments stepped in parallel on a rayon pool, with automatic reset.
//!
//! Environment `i`'s `k`-th episode is reset with [`episode_seed`]`(run_seed, i, k)`, so a
//! `VecEnv` produces exactly what K separate `WireSortEnv`s reset with those seeds produce,
//! whatever the number of threads.

use rayon::prelude::*;
use wiresort_sim::compile_scene;

use crate::config::EnvConfig;
use crate::env::{Action, Step, WireSortEnv};
use crate::error::EnvError;
use crate::rng::derive_seed;

/// Reset seed of episode `episode` of environment `env_index` in a run with seed `run_seed`.
pub fn episode_seed(run_seed: u64, env_index: usize, episode: u64) -> u64 {
    derive_seed(run_seed, "vec_reset", &[env_index as u64, episode])
}

/// One environment's result of a batched step.
#[derive(Debug, Clone, PartialEq)]
pub struct VecStep {
    /// The step as the environment returned it (final observation if the episode ended).
    pub step: Step,
    /// When the episode ended: the first observation of the next episode (already reset).
    pub reset_obs: Option<Vec<f32>>,
}

/// K environments with a shared compiled model, stepped in parallel.
pub struct VecEnv {
    envs: Vec<WireSortEnv>,
    episodes: Vec<u64>,
    run_seed: u64,
    pool: rayon::ThreadPool,
}

impl VecEnv {
    /// `num_envs` environments over `config` on `threads` worker threads (0: one per core).
    /// The run seed is `config.seed`.
    pub fn new(config: EnvConfig, num_envs: usize, threads: usize) -> Result<Self, EnvError> {
        config.validate()?;
        let model = compile_scene(config.sticks)?;
        let envs = (0..num_envs.max(1))
            .map(|_| WireSortEnv::with_model(config.clone(), model.clone()))
            .collect::<Result<Vec<_>, _>>()?;
        let threads =
            if threads == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { threads };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("wiresort-env-{i}"))
            .build()
            .map_err(|e| EnvError::ThreadPool { threads, message: e.to_string() })?;
        Ok(Self { episodes: vec![0; envs.len()], envs, run_seed: config.seed, pool })
    }

    /// Number of environments.
    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    /// Worker threads.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// The environments (read-only), e.g. for privileged state.
    pub fn envs(&self) -> &[WireSortEnv] {
        &self.envs
    }

    /// Episode counter of each environment.
    pub fn episodes(&self) -> &[u64] {
        &self.episodes
    }

    /// Resets every environment to its episode 0 and returns the observations.
    pub fn reset(&mut self) -> Result<Vec<Vec<f32>>, EnvError> {
        let seed = self.run_seed;
        self.episodes.iter_mut().for_each(|e| *e = 0);
        let envs = &mut self.envs;
        self.pool.install(|| {
            envs.par_iter_mut().enumerate().map(|(i, env)| env.reset(episode_seed(seed, i, 0))).collect()
        })
    }

    /// Steps every environment with its action; environments whose episode ended are reset to
    /// their next episode.
    pub fn step(&mut self, actions: &[Action]) -> Result<Vec<VecStep>, EnvError> {
        if actions.len() != self.envs.len() {
            return Err(EnvError::BatchSize { envs: self.envs.len(), actions: actions.len() });
        }
        let seed = self.run_seed;
        let envs = &mut self.envs;
        let episodes = &mut self.episodes;
        self.pool.install(|| {
            envs.par_iter_mut()
                .zip(episodes.par_iter_mut())
                .zip(actions.par_iter())
                .enumerate()
                .map(|(i, ((env, episode), action))| {
                    let step = env.step(action)?;
                    let reset_obs = if step.done() {
                        *episode += 1;
                        Some(env.reset(episode_seed(seed, i, *episode))?)
                    } else {
                        None
                    };
                    Ok(VecStep { step, reset_obs })
                })
                .collect()
        })
    }
}
