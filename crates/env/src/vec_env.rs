//! `VecEnv`: K environments stepped in parallel (the caller's thread plus a rayon pool), with
//! automatic reset.
//!
//! Environment `i`'s `k`-th episode is reset with [`episode_seed`]`(run_seed, i, k)`, so a
//! `VecEnv` produces exactly what K separate `WireSortEnv`s reset with those seeds produce,
//! whatever the number of threads.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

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

/// How long the calling thread spins for the other chunks before it sleeps.
const SPIN_LIMIT: Duration = Duration::from_millis(5);

/// One environment and its episode counter.
struct Slot {
    env: WireSortEnv,
    episode: u64,
}

/// K environments with a shared compiled model, stepped in parallel.
///
/// The environments are split into one contiguous chunk per thread; the calling thread steps the
/// first chunk itself while `threads − 1` pool workers step the others, so a batched step costs
/// one hand-off per extra thread and nothing at all with one thread.
pub struct VecEnv {
    slots: Vec<Slot>,
    run_seed: u64,
    threads: usize,
    /// `threads − 1` workers; `None` for one thread.
    pool: Option<rayon::ThreadPool>,
}

impl VecEnv {
    /// `num_envs` environments over `config` on `threads` threads including the caller's
    /// (0: one per core; never more than `num_envs`). The run seed is `config.seed`.
    pub fn new(config: EnvConfig, num_envs: usize, threads: usize) -> Result<Self, EnvError> {
        config.validate()?;
        let model = config.compile_model()?;
        let slots = (0..num_envs.max(1))
            .map(|_| Ok(Slot { env: WireSortEnv::with_model(config.clone(), model.clone())?, episode: 0 }))
            .collect::<Result<Vec<_>, EnvError>>()?;
        let threads =
            if threads == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { threads };
        let threads = threads.min(slots.len());
        let pool = if threads > 1 {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads - 1)
                .thread_name(|i| format!("wiresort-env-{}", i + 1))
                .build()
                .map_err(|e| EnvError::ThreadPool { threads, message: e.to_string() })?;
            Some(pool)
        } else {
            None
        };
        Ok(Self { slots, run_seed: config.seed, threads, pool })
    }

    /// Number of environments.
    pub fn num_envs(&self) -> usize {
        self.slots.len()
    }

    /// Threads stepping the environments (the caller's included).
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Environment `i` (read-only), e.g. for privileged state.
    pub fn env(&self, i: usize) -> &WireSortEnv {
        &self.slots[i].env
    }

    /// Environment `i`, mutable (benchmarks read its physics' stage timers).
    pub fn env_mut(&mut self, i: usize) -> &mut WireSortEnv {
        &mut self.slots[i].env
    }

    /// Episode counter of each environment.
    pub fn episodes(&self) -> Vec<u64> {
        self.slots.iter().map(|s| s.episode).collect()
    }

    /// Makes `run_seed` the run seed (episode seeds derive from it) and resets every environment
    /// to its episode 0: the same as a new `VecEnv` with `config.seed = run_seed`.
    pub fn reset_with_seed(&mut self, run_seed: u64) -> Result<Vec<Vec<f32>>, EnvError> {
        self.run_seed = run_seed;
        self.reset()
    }

    /// Resets every environment to its episode 0 and returns the observations.
    pub fn reset(&mut self) -> Result<Vec<Vec<f32>>, EnvError> {
        let seed = self.run_seed;
        self.run(|i, slot| {
            slot.episode = 0;
            slot.env.reset(episode_seed(seed, i, 0))
        })
    }

    /// Steps every environment with its action; environments whose episode ended are reset to
    /// their next episode.
    pub fn step(&mut self, actions: &[Action]) -> Result<Vec<VecStep>, EnvError> {
        if actions.len() != self.slots.len() {
            return Err(EnvError::BatchSize { envs: self.slots.len(), actions: actions.len() });
        }
        let seed = self.run_seed;
        self.run(|i, slot| {
            let step = slot.env.step(&actions[i])?;
            let reset_obs = if step.done() {
                slot.episode += 1;
                Some(slot.env.reset(episode_seed(seed, i, slot.episode))?)
            } else {
                None
            };
            Ok(VecStep { step, reset_obs })
        })
    }

    /// Applies `f(index, slot)` to every environment, one chunk per thread, results in order.
    fn run<T, F>(&mut self, f: F) -> Result<Vec<T>, EnvError>
    where
        T: Send,
        F: Fn(usize, &mut Slot) -> Result<T, EnvError> + Sync,
    {
        let n = self.slots.len();
        let mut out: Vec<Option<Result<T, EnvError>>> = (0..n).map(|_| None).collect();
        let chunk = n.div_ceil(self.threads);
        let f = &f;
        let run_chunk = move |first: usize, slots: &mut [Slot], outs: &mut [Option<Result<T, EnvError>>]| {
            for (k, (slot, o)) in slots.iter_mut().zip(outs).enumerate() {
                *o = Some(f(first + k, slot));
            }
        };
        match &self.pool {
            None => run_chunk(0, &mut self.slots, &mut out),
            Some(pool) => {
                let finished = AtomicUsize::new(0);
                let finished = &finished;
                pool.in_place_scope(|scope| {
                    let mut chunks = self.slots.chunks_mut(chunk).zip(out.chunks_mut(chunk)).enumerate();
                    let head = chunks.next();
                    let mut spawned = 0;
                    for (c, (slots, outs)) in chunks {
                        spawned += 1;
                        scope.spawn(move |_| {
                            run_chunk(c * chunk, slots, outs);
                            finished.fetch_add(1, Ordering::Release);
                        });
                    }
                    if let Some((_, (slots, outs))) = head {
                        run_chunk(0, slots, outs);
                    }
                    // Wait by spinning (bounded) rather than sleeping on the scope's latch: a
                    // futex wake-up costs more than a whole physics substep on a virtual machine.
                    let deadline = Instant::now() + SPIN_LIMIT;
                    while finished.load(Ordering::Acquire) < spawned && Instant::now() < deadline {
                        std::hint::spin_loop();
                    }
                });
            }
        }
        out.into_iter().map(|o| o.expect("every environment ran")).collect()
    }
}
