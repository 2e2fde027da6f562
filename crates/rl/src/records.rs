//! What the online training loop writes to `metrics.jsonl` (and TensorBoard): a [`TrainRecord`]
//! per logging window, an [`EvalRecord`] per periodic evaluation, and the window's running sums.

use serde::{Deserialize, Serialize};

use crate::agent::{ActorStats, CriticStats};

/// Bins of the residual histogram over [−1, 1] (residual units, before α).
pub const HIST_BINS: usize = 20;

/// A `metrics.jsonl` line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Record {
    /// Training statistics over the last window.
    Train(TrainRecord),
    /// A periodic evaluation.
    Eval(EvalRecord),
}

impl Record {
    /// Env steps when the record was written (its TensorBoard step).
    pub fn env_steps(&self) -> u64 {
        match self {
            Record::Train(t) => t.env_steps,
            Record::Eval(e) => e.env_steps,
        }
    }
}

/// Training statistics over the window since the previous record.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainRecord {
    /// Env steps so far.
    pub env_steps: u64,
    /// Episodes finished so far.
    pub episodes: u64,
    /// Success rate of the episodes finished in the window (NaN-free: 0 with none).
    pub success: f64,
    /// Mean return of those episodes.
    pub episode_return: f64,
    /// Mean length of those episodes.
    pub episode_length: f64,
    /// Episodes finished in the window.
    pub window_episodes: u64,
    /// Mean critic loss (Σ over heads of MSE).
    pub critic_loss: f64,
    /// Mean Q.
    pub q: f64,
    /// Mean Bellman target.
    pub target_q: f64,
    /// Mean |TD error|.
    pub td_error: f64,
    /// Mean actor loss (0 before the warm-up ends).
    pub actor_loss: f64,
    /// Mean critic advantage Q(a_final) − Q(a_base) on actor batches.
    pub advantage: f64,
    /// Mean |α·residual| of the executed actions.
    pub residual_l1: f64,
    /// Histogram of executed residual values (before α) over [−1, 1], [`HIST_BINS`] bins.
    pub residual_hist: Vec<u64>,
    /// SAC temperature (0 for TD3).
    pub temperature: f64,
    /// Critic updates in the window.
    pub critic_updates: u64,
    /// Actor updates in the window.
    pub actor_updates: u64,
    /// Env steps per second of wall time over the window.
    pub steps_per_s: f64,
    /// Wall-clock seconds of training so far (over every start of a resumed run).
    pub wall_s: f64,
}

/// A periodic evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalRecord {
    /// Env steps of training.
    pub env_steps: u64,
    /// Success rate.
    pub success: f64,
    /// Mean return.
    pub episode_return: f64,
    /// Mean length.
    pub episode_length: f64,
    /// Episodes evaluated.
    pub episodes: usize,
}

/// Sums over the open logging window.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct Window {
    episodes: u64,
    successes: u64,
    ret: f64,
    len: u64,
    steps: u64,
    residual_abs: f64,
    hist: Vec<u64>,
    critic: [f64; 4],
    critic_n: u64,
    actor: [f64; 4],
    actor_n: u64,
}

impl Window {
    pub(crate) fn add_critic(&mut self, s: CriticStats) {
        for (a, v) in self.critic.iter_mut().zip([s.loss, s.q, s.target_q, s.td_error]) {
            *a += v;
        }
        self.critic_n += 1;
    }

    pub(crate) fn add_actor(&mut self, s: ActorStats) {
        for (a, v) in self.actor.iter_mut().zip([s.loss, s.advantage, s.residual_l1, s.temperature]) {
            *a += v;
        }
        self.actor_n += 1;
    }

    pub(crate) fn add_episode(&mut self, success: bool, ret: f64, len: u64) {
        (self.episodes, self.successes) = (self.episodes + 1, self.successes + success as u64);
        (self.ret, self.len) = (self.ret + ret, self.len + len);
    }

    pub(crate) fn add_residual(&mut self, r: &[f32; 7], alpha: f64) {
        if self.hist.is_empty() {
            self.hist = vec![0; HIST_BINS];
        }
        for &v in r {
            self.residual_abs += alpha * v.abs() as f64 / 7.0;
            let b = (((v as f64 + 1.0) / 2.0 * HIST_BINS as f64) as usize).min(HIST_BINS - 1);
            self.hist[b] += 1;
        }
        self.steps += 1;
    }

    pub(crate) fn record(&self, env_steps: u64, episodes: u64, wall: f64, total_wall: f64) -> TrainRecord {
        let mean = |s: f64, n: u64| if n == 0 { 0.0 } else { s / n as f64 };
        TrainRecord {
            env_steps,
            episodes,
            success: mean(self.successes as f64, self.episodes),
            episode_return: mean(self.ret, self.episodes),
            episode_length: mean(self.len as f64, self.episodes),
            window_episodes: self.episodes,
            critic_loss: mean(self.critic[0], self.critic_n),
            q: mean(self.critic[1], self.critic_n),
            target_q: mean(self.critic[2], self.critic_n),
            td_error: mean(self.critic[3], self.critic_n),
            actor_loss: mean(self.actor[0], self.actor_n),
            advantage: mean(self.actor[1], self.actor_n),
            residual_l1: mean(self.residual_abs, self.steps),
            residual_hist: if self.hist.is_empty() { vec![0; HIST_BINS] } else { self.hist.clone() },
            temperature: mean(self.actor[3], self.actor_n),
            critic_updates: self.critic_n,
            actor_updates: self.actor_n,
            steps_per_s: if wall > 0.0 { self.steps as f64 / wall } else { 0.0 },
            wall_s: total_wall,
        }
    }
}
