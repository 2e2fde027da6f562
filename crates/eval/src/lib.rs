//! Evaluation on held-out seeds.
//!
//! Episode `i` of an evaluation with seed `s` resets with `derive_seed(s, "eval_reset", [i])`.
//! Training data comes from the `collect_reset` substream: the two substreams hash different
//! names, so an evaluation reset coincides with a training reset only by a 64-bit hash collision.
//! Episodes run in parallel, one environment and one policy per worker, and the report does not
//! depend on the number of workers.

pub mod dagger;
pub mod event_phases;
pub mod phase_audit;

use std::collections::BTreeMap;
use std::path::PathBuf;

use rayon::prelude::*;
use serde::Serialize;
use wiresort_env::rng::derive_seed;
use wiresort_env::{EnvConfig, EnvError, WireSortEnv};
use wiresort_oracle::{Expert, ObjectGeometry, OracleConfig, PhaseTracker, TaskView};
use wiresort_policy::{PhaseDetector, Policy, PolicyError};

pub use dagger::{PolicyDriver, Takeover};
pub use phase_audit::PhaseAudit;
use phase_audit::RolloutLabels;

/// Errors of evaluation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The policy failed.
    #[error(transparent)]
    Policy(#[from] PolicyError),
    /// The phase tracker failed.
    #[error(transparent)]
    Oracle(#[from] wiresort_oracle::OracleError),
    /// A worker could not build its environment or policy.
    #[error("cannot set up an evaluation worker: {0}")]
    Setup(String),
    /// The worker pool could not start.
    #[error("cannot start {0} evaluation workers")]
    Pool(usize),
}

/// Who acts.
pub enum Actor {
    /// A learned policy (from its factory, one per worker).
    Learned(Box<dyn Policy>),
    /// The scripted expert with privileged state; episode `i` uses stick order
    /// `orders[i % orders.len()]` (so the result does not depend on which worker runs it).
    Oracle(Vec<Vec<usize>>),
}

/// Reset seed of evaluation episode `i`.
pub fn eval_seed(seed: u64, i: usize) -> u64 {
    derive_seed(seed, "eval_reset", &[i as u64])
}

/// The seed a learned policy's `reset` gets for the episode with reset seed `episode_seed` (its
/// own noise, e.g. action-chunk sampling, follows the episode).
pub fn policy_seed(episode_seed: u64) -> u64 {
    derive_seed(episode_seed, "policy_noise", &[])
}

/// One evaluated episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeResult {
    /// Reset seed.
    pub seed: u64,
    /// Success.
    pub success: bool,
    /// Sum of rewards.
    pub ret: f64,
    /// Steps.
    pub length: usize,
    /// Phase (per the observation-driven tracker) when a failed episode ended.
    pub final_phase: Option<String>,
    /// Agreement of the phase sources with the rollout's ground-truth labels (audited runs).
    #[serde(skip)]
    pub phase_audit: Option<PhaseAudit>,
}

/// Evaluation summary (JSON keys are a contract: `success_rate`, `return_mean`, `return_std`,
/// `length_mean`, `episodes`, `seed`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalReport {
    /// Fraction of successful episodes (0–1).
    pub success_rate: f64,
    /// Mean return.
    pub return_mean: f64,
    /// Standard deviation of the return.
    pub return_std: f64,
    /// Mean episode length.
    pub length_mean: f64,
    /// Episodes.
    pub episodes: usize,
    /// Evaluation seed.
    pub seed: u64,
    /// Failed episodes by the phase they ended in.
    pub failures_by_phase: BTreeMap<String, usize>,
    /// Every episode.
    pub per_episode: Vec<EpisodeResult>,
    /// Phase labels of the rollouts against their ground truth (only with [`Audit`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phase_audit: Option<PhaseAudit>,
}

/// Audit of the phase labels on every rollout ([`phase_audit`]): the tracker's, and those of
/// the learned detector in `detector` (each worker loads its own copy).
#[derive(Debug, Clone, Default)]
pub struct Audit {
    /// A `wiresort train phase` run directory to score beside the tracker.
    pub detector: Option<PathBuf>,
}

/// What a worker holds: its environment, its actor and, in audited runs, the labels' recorder
/// with its own detector.
struct Worker {
    env: WireSortEnv,
    actor: Actor,
    audit: Option<Option<PhaseDetector>>,
}

fn run_episode(worker: &mut Worker, index: usize, seed: u64) -> Result<EpisodeResult, EvalError> {
    let Worker { env, actor, audit } = worker;
    let mut obs = env.reset(seed)?;
    let cfg = env.config().clone();
    let geometry = ObjectGeometry::of(&cfg);
    let mut labels = audit.as_mut().map(|d| {
        if let Some(d) = d.as_mut() {
            d.reset();
        }
        RolloutLabels::default()
    });
    let oracle_cfg = OracleConfig::for_env(&cfg);
    let mut tracker = PhaseTracker::for_env(oracle_cfg.clone(), &cfg, None);
    let mut expert = match actor {
        Actor::Oracle(orders) => {
            let order = orders
                .get(index % orders.len().max(1))
                .cloned()
                .unwrap_or_else(|| (0..cfg.objects).collect());
            Some(Expert::for_episode(&order, env))
        }
        Actor::Learned(p) => {
            // The policy's own noise (action-chunk sampling) follows the episode's reset seed.
            p.reset(policy_seed(seed));
            None
        }
    };
    let mut ret = 0.0;
    loop {
        let (phase, active) = tracker.update(&obs)?;
        let action = match (&mut expert, &mut *actor) {
            (Some(e), _) => e.act(&env.privileged()).action,
            (None, Actor::Learned(p)) => wiresort_env::Action(p.act(&obs)?),
            (None, Actor::Oracle(_)) => unreachable!("an oracle actor always has an expert"),
        };
        if let (Some(rec), Some(det)) = (labels.as_mut(), audit.as_mut()) {
            let learned = det.as_mut().map(|d| d.update(&obs)).transpose()?;
            let view = TaskView::from_privileged(&env.privileged(), geometry);
            rec.push(view, action.0[6], (phase, active), learned);
        }
        let step = env.step(&action)?;
        ret += step.reward;
        let done = step.done();
        obs = step.obs;
        if done {
            return Ok(EpisodeResult {
                seed,
                success: step.success,
                ret,
                length: step.info.step,
                final_phase: (!step.success).then(|| phase.name().to_string()),
                phase_audit: labels.map(|l| l.audit(&oracle_cfg)),
            });
        }
    }
}

/// Evaluates `episodes` episodes with actors from `make_actor` on `workers` threads (0: one per
/// core).
pub fn evaluate(
    env_cfg: &EnvConfig,
    make_actor: &(dyn Fn() -> Result<Actor, EvalError> + Sync),
    episodes: usize,
    seed: u64,
    workers: usize,
    on_done: &(dyn Fn(&EpisodeResult) + Sync),
) -> Result<EvalReport, EvalError> {
    evaluate_audited(env_cfg, make_actor, episodes, seed, workers, None, on_done)
}

/// [`evaluate`], also auditing the phase labels of every rollout when `audit` is given (the
/// success numbers do not change: the audit only watches).
pub fn evaluate_audited(
    env_cfg: &EnvConfig,
    make_actor: &(dyn Fn() -> Result<Actor, EvalError> + Sync),
    episodes: usize,
    seed: u64,
    workers: usize,
    audit: Option<&Audit>,
    on_done: &(dyn Fn(&EpisodeResult) + Sync),
) -> Result<EvalReport, EvalError> {
    env_cfg.validate().map_err(EnvError::from)?;
    let model = env_cfg.compile_model().map_err(EnvError::from)?;
    let pool =
        rayon::ThreadPoolBuilder::new().num_threads(workers).build().map_err(|_| EvalError::Pool(workers))?;
    let results: Vec<EpisodeResult> = pool.install(|| {
        (0..episodes)
            .into_par_iter()
            .map_init(
                || -> Result<Worker, EvalError> {
                    let audit = audit
                        .map(|a| {
                            a.detector
                                .as_deref()
                                .map(|d| PhaseDetector::load(d, tch::Device::Cpu))
                                .transpose()
                        })
                        .transpose()?;
                    if let Some(Some(d)) = &audit {
                        d.check_layout(&wiresort_env::ObsLayout::for_config(env_cfg))?;
                    }
                    let env = WireSortEnv::with_model(env_cfg.clone(), model.clone())?;
                    Ok(Worker { env, actor: make_actor()?, audit })
                },
                |state, i| {
                    let worker = state.as_mut().map_err(|e| match e {
                        EvalError::Setup(m) => EvalError::Setup(m.clone()),
                        e => EvalError::Setup(e.to_string()),
                    })?;
                    let r = run_episode(worker, i, eval_seed(seed, i))?;
                    on_done(&r);
                    Ok(r)
                },
            )
            .collect::<Result<Vec<_>, EvalError>>()
    })?;
    let n = results.len().max(1) as f64;
    let mean = results.iter().map(|r| r.ret).sum::<f64>() / n;
    let mut failures_by_phase = BTreeMap::new();
    for r in &results {
        if let Some(p) = &r.final_phase {
            *failures_by_phase.entry(p.clone()).or_insert(0) += 1;
        }
    }
    Ok(EvalReport {
        success_rate: results.iter().filter(|r| r.success).count() as f64 / n,
        return_mean: mean,
        return_std: (results.iter().map(|r| (r.ret - mean).powi(2)).sum::<f64>() / n).sqrt(),
        length_mean: results.iter().map(|r| r.length as f64).sum::<f64>() / n,
        episodes: results.len(),
        seed,
        failures_by_phase,
        phase_audit: audit.map(|_| {
            let mut a = PhaseAudit::default();
            for r in &results {
                if let Some(x) = &r.phase_audit {
                    a.merge(x);
                }
            }
            a
        }),
        per_episode: results,
    })
}
