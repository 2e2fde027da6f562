//! Per-step diagnostics of one rollout of an RL policy: the critic's value of the executed
//! action, its advantage over the base action, and the residual's size (the study's Figure 7).

use std::path::Path;

use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor, nn};
use wiresort_env::rng::derive_seed;
use wiresort_env::{Action, EnvConfig, ObsLayout, WireSortEnv};
use wiresort_policy::Policy;

use crate::error::RlError;
use crate::policy::{CRITIC, RlPolicy, build_critic, executed_action};

/// One step of a traced rollout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceStep {
    /// Control step.
    pub t: usize,
    /// Mean over critic heads of Q(s, a_final).
    pub q_final: f64,
    /// Mean over critic heads of Q(s, a_base).
    pub q_base: f64,
    /// q_final − q_base.
    pub advantage: f64,
    /// Mean |α·residual| over the 7 action dims.
    pub residual_l1: f64,
    /// Reward of the step.
    pub reward: f64,
    /// Sticks placed after the step.
    pub placed: usize,
}

/// Rolls out the RL policy in `dir` once from reset `seed` on `env_cfg` and records every step.
pub fn trace_rollout(dir: &Path, env_cfg: &EnvConfig, seed: u64) -> Result<(Vec<TraceStep>, bool), RlError> {
    let layout = ObsLayout::for_config(env_cfg);
    let mut p = RlPolicy::load(dir, Device::Cpu, &layout)?;
    let meta = p.meta().clone();
    let mut vs = nn::VarStore::new(Device::Cpu);
    let critic = wiresort_policy::fit::init_locked(|| build_critic(&vs.root(), &meta));
    let w = dir.join(CRITIC);
    vs.load(&w).map_err(|e| RlError::Checkpoint { path: w.clone(), message: e.to_string() })?;
    let mut env = WireSortEnv::new(env_cfg.clone())?;
    let mut obs = env.reset(seed)?;
    p.reset(derive_seed(seed, "policy_noise", &[]));
    let q = |obs_n: &[f32], a: &[f32; 7]| -> f64 {
        let x: Vec<f32> = obs_n.iter().chain(a).copied().collect();
        tch::no_grad(|| {
            critic
                .forward(&Tensor::from_slice(&x).view([1, x.len() as i64]))
                .mean(Kind::Float)
                .double_value(&[])
        })
    };
    let mut out = Vec::new();
    loop {
        let base = p.base_action(&obs)?;
        let mut obs_n = obs.clone();
        meta.obs_norm.normalize(&mut obs_n);
        let r = p.residual(&obs_n, &base.norm)?;
        let (a_n, a_env) = executed_action(&base, &r, meta.alpha, &meta.action_norm, p.gripper_levels());
        let step = env.step(&Action(a_env))?;
        let (qf, qb) = (q(&obs_n, &a_n), q(&obs_n, &base.norm));
        out.push(TraceStep {
            t: out.len(),
            q_final: qf,
            q_base: qb,
            advantage: qf - qb,
            residual_l1: r.iter().map(|v| (meta.alpha * v.abs() as f64) / 7.0).sum(),
            reward: step.reward,
            placed: step.info.placed.iter().filter(|&&x| x).count(),
        });
        if step.done() {
            return Ok((out, step.success));
        }
        obs = step.obs;
    }
}
