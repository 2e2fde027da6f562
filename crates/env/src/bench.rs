//! Environment throughput measurement (`wiresort bench env`).

use std::time::Instant;

use serde::Serialize;
use wiresort_sim::SUBSTEPS;
use wiresort_sim::profile::{StageTimes, enable_stage_timers};

use crate::config::EnvConfig;
use crate::env::Action;
use crate::error::EnvError;
use crate::rng::Rng;
use crate::vec_env::VecEnv;

/// Result of an environment benchmark. Keys are part of the CLI's JSON contract.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// Sticks in the scene.
    pub sticks: usize,
    /// Parallel environments.
    pub envs: usize,
    /// Worker threads.
    pub threads: usize,
    /// Control steps taken in total (all environments).
    pub steps: usize,
    /// Wall-clock seconds.
    pub wall_seconds: f64,
    /// Process CPU seconds (all threads).
    pub cpu_seconds: f64,
    /// Control steps per wall-clock second.
    pub steps_per_second: f64,
    /// Control steps per CPU second (per core).
    pub steps_per_cpu_second: f64,
    /// CPU microseconds per physics substep (controller included).
    pub us_per_substep: f64,
    /// MuJoCo's stage timers, µs per physics substep (`[stage, µs]` in `mjtTimer` order), when
    /// asked for; the steps of the episode a reset cut short are not in them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stages_us_per_substep: Option<Vec<(&'static str, f64)>>,
}

/// Process CPU time (s) over all threads.
pub fn process_cpu_seconds() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes one timespec to a valid pointer.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Steps `envs` environments with uniform random actions in [−1, 1] (seeded from
/// `config.seed`, substream `bench_actions`) for at least `steps` control steps in total, with
/// automatic resets, and reports the throughput; with `stages`, MuJoCo's per-stage timers too.
pub fn bench_env(
    config: &EnvConfig,
    steps: usize,
    envs: usize,
    threads: usize,
    stages: bool,
) -> Result<BenchReport, EnvError> {
    if stages {
        enable_stage_timers();
    }
    let mut venv = VecEnv::new(config.clone(), envs, threads)?;
    let mut rng = Rng::substream(config.seed, "bench_actions", &[]);
    venv.reset()?;
    let n = venv.num_envs();
    let rounds = steps.div_ceil(n).max(1);
    let mut actions = vec![Action::ZERO; n];
    let mut times = StageTimes::default();
    let mut timed_substeps = 0;
    let (wall0, cpu0) = (Instant::now(), process_cpu_seconds());
    for _ in 0..rounds {
        for a in &mut actions {
            a.0 = std::array::from_fn(|_| rng.range(-1.0, 1.0) as f32);
        }
        let out = venv.step(&actions)?;
        if stages {
            for (i, s) in out.iter().enumerate() {
                let t = venv.env_mut(i).physics_mut().take_stage_times();
                // A reset (and its settle) cleared the timers: only whole unreset steps count.
                if s.reset_obs.is_none() {
                    times.add(&t);
                    timed_substeps += SUBSTEPS;
                }
            }
        }
    }
    let wall = wall0.elapsed().as_secs_f64();
    let cpu = process_cpu_seconds() - cpu0;
    let total = rounds * n;
    Ok(BenchReport {
        sticks: config.objects,
        envs: n,
        threads: venv.threads(),
        steps: total,
        wall_seconds: wall,
        cpu_seconds: cpu,
        steps_per_second: total as f64 / wall,
        steps_per_cpu_second: total as f64 / cpu,
        us_per_substep: cpu * 1e6 / (total * SUBSTEPS) as f64,
        stages_us_per_substep: stages.then(|| times.per_step(timed_substeps)),
    })
}
