//! n-step transitions, online (per-env accumulator) and offline (from a recorded demo).
//!
//! A transition stores the start state s_t, the base action there, the executed action a_t, the
//! discounted reward sum R = Σ_{j<k} γ^j r_{t+j} over a window of k ≤ n steps, the state after
//! the window s_{t+k} with the base action there, and the bootstrap factor: γ^k, or 0 when the
//! episode *terminated* inside the window (success). A *truncated* episode (time limit) still
//! bootstraps from its last state: the time limit is not part of the MDP.

use std::collections::VecDeque;

/// One n-step transition (actions in the base policy's normalised space).
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    /// s_t (D).
    pub obs: Vec<f32>,
    /// Base action at s_t (7).
    pub base: [f32; 7],
    /// Executed action a_t (7).
    pub action: [f32; 7],
    /// Σ_{j<k} γ^j r_{t+j}.
    pub reward: f32,
    /// s_{t+k} (D).
    pub next_obs: Vec<f32>,
    /// Base action at s_{t+k} (7).
    pub next_base: [f32; 7],
    /// γ^k, or 0 if the episode terminated within the window.
    pub discount: f32,
}

/// One recorded step before its window is complete.
#[derive(Debug, Clone)]
pub struct StepRecord {
    /// s_t.
    pub obs: Vec<f32>,
    /// Base action at s_t.
    pub base: [f32; 7],
    /// Executed action.
    pub action: [f32; 7],
    /// r_t.
    pub reward: f64,
}

/// Σ_j γ^j r_j.
pub fn discounted_sum(rewards: impl IntoIterator<Item = f64>, gamma: f64) -> f64 {
    rewards.into_iter().enumerate().map(|(j, r)| gamma.powi(j as i32) * r).sum()
}

/// Per-environment accumulator turning a stream of steps into n-step transitions.
#[derive(Debug, Clone)]
pub struct NStep {
    n: usize,
    gamma: f64,
    pending: VecDeque<StepRecord>,
}

impl NStep {
    /// An empty accumulator for n-step returns with discount `gamma`.
    pub fn new(n: usize, gamma: f64) -> Self {
        Self { n, gamma, pending: VecDeque::with_capacity(n + 1) }
    }

    fn emit(&self, k: usize, next_obs: &[f32], next_base: [f32; 7], terminal: bool) -> Transition {
        let first = &self.pending[0];
        Transition {
            obs: first.obs.clone(),
            base: first.base,
            action: first.action,
            reward: discounted_sum(self.pending.iter().take(k).map(|s| s.reward), self.gamma) as f32,
            next_obs: next_obs.to_vec(),
            next_base,
            discount: if terminal { 0.0 } else { self.gamma.powi(k as i32) as f32 },
        }
    }

    /// Called with the state the agent is about to act in and the base action there: returns the
    /// transition whose n-step window ends here, if one does.
    pub fn ready(&mut self, obs: &[f32], base: [f32; 7]) -> Option<Transition> {
        if self.pending.len() < self.n {
            return None;
        }
        let t = self.emit(self.n, obs, base, false);
        self.pending.pop_front();
        Some(t)
    }

    /// Records the step just taken.
    pub fn record(&mut self, step: StepRecord) {
        self.pending.push_back(step);
    }

    /// Ends the episode: every pending step becomes a (shorter-window) transition ending at the
    /// final state `last_obs` (with the base action there, unused when `terminal`).
    pub fn finish(&mut self, terminal: bool, last_obs: &[f32], last_base: [f32; 7]) -> Vec<Transition> {
        let mut out = Vec::with_capacity(self.pending.len());
        while !self.pending.is_empty() {
            out.push(self.emit(self.pending.len(), last_obs, last_base, terminal));
            self.pending.pop_front();
        }
        out
    }

    /// Drops the pending steps.
    pub fn clear(&mut self) {
        self.pending.clear();
    }
}

/// One recorded episode of T steps (all slices of length T).
#[derive(Debug, Clone, Copy)]
pub struct Recorded<'a> {
    /// Row t is s_t.
    pub obs: &'a [Vec<f32>],
    /// Row t is s_{t+1}.
    pub next_obs: &'a [Vec<f32>],
    /// Base action at each s_t (for demos: the demonstrator's label, which the frozen base was
    /// cloned from).
    pub base: &'a [[f32; 7]],
    /// Executed actions.
    pub action: &'a [[f32; 7]],
    /// Rewards.
    pub rewards: &'a [f64],
    /// The episode ended by termination (success), not by the time limit.
    pub terminal: bool,
}

/// The n-step transitions of a recorded episode.
pub fn episode_transitions(ep: &Recorded<'_>, n: usize, gamma: f64) -> Vec<Transition> {
    let Recorded { obs, next_obs, base, action, rewards, terminal } = *ep;
    let t_len = obs.len();
    let mut acc = NStep::new(n, gamma);
    let mut out = Vec::with_capacity(t_len);
    for t in 0..t_len {
        out.extend(acc.ready(&obs[t], base[t]));
        acc.record(StepRecord { obs: obs[t].clone(), base: base[t], action: action[t], reward: rewards[t] });
    }
    if t_len > 0 {
        out.extend(acc.finish(terminal, &next_obs[t_len - 1], base[t_len - 1]));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(rewards: &[f64], terminal: bool) -> Vec<Transition> {
        let t = rewards.len();
        let obs: Vec<Vec<f32>> = (0..t).map(|i| vec![i as f32]).collect();
        let next: Vec<Vec<f32>> = (0..t).map(|i| vec![i as f32 + 1.0]).collect();
        let base: Vec<[f32; 7]> = (0..t).map(|i| [i as f32 * 10.0; 7]).collect();
        let act: Vec<[f32; 7]> = (0..t).map(|i| [i as f32; 7]).collect();
        let ep = Recorded { obs: &obs, next_obs: &next, base: &base, action: &act, rewards, terminal };
        episode_transitions(&ep, 3, 0.5)
    }

    #[test]
    fn three_step_returns_by_hand_with_a_terminal_and_a_truncation() {
        // Rewards 1, 2, 4, 8, 16 with γ = 0.5, n = 3.
        let r = [1.0, 2.0, 4.0, 8.0, 16.0];
        let term = run(&r, true);
        assert_eq!(term.len(), 5);
        // t = 0: 1 + 0.5·2 + 0.25·4 = 3, bootstrap from s_3 with γ³ = 0.125 and base at s_3.
        assert_eq!(
            (term[0].reward, term[0].discount, term[0].next_obs[0], term[0].next_base[0]),
            (3.0, 0.125, 3.0, 30.0)
        );
        // t = 2: 4 + 4 + 4 = 12 ending at s_5 = the terminal state: no bootstrap.
        assert_eq!((term[2].reward, term[2].discount, term[2].next_obs[0]), (12.0, 0.0, 5.0));
        // t = 3: window of 2 cut by the terminal: 8 + 8 = 16, no bootstrap.
        assert_eq!((term[3].reward, term[3].discount), (16.0, 0.0));
        assert_eq!((term[4].reward, term[4].discount, term[4].action[0]), (16.0, 0.0, 4.0));
        // Truncation: the same sums, but bootstrapping with γ^k from the last state.
        let trunc = run(&r, false);
        assert_eq!((trunc[2].reward, trunc[2].discount), (12.0, 0.125));
        assert_eq!((trunc[3].reward, trunc[3].discount, trunc[3].next_obs[0]), (16.0, 0.25, 5.0));
        assert_eq!((trunc[4].reward, trunc[4].discount), (16.0, 0.5));
        // Windows never cross into the next episode: transitions start at every step once.
        let starts: Vec<f32> = trunc.iter().map(|t| t.obs[0]).collect();
        assert_eq!(starts, vec![0.0, 1.0, 2.0, 3.0, 4.0]);
    }

    #[test]
    fn one_step_returns_are_plain_transitions() {
        let r = [1.0, 2.0];
        let obs = vec![vec![0.0], vec![1.0]];
        let next = vec![vec![1.0], vec![2.0]];
        let z = [[0.0; 7]; 2];
        let ep = Recorded { obs: &obs, next_obs: &next, base: &z, action: &z, rewards: &r, terminal: true };
        let t = episode_transitions(&ep, 1, 0.9);
        assert_eq!((t[0].reward, t[0].discount, t[0].next_obs[0]), (1.0, 0.9, 1.0));
        assert_eq!((t[1].reward, t[1].discount, t[1].next_obs[0]), (2.0, 0.0, 2.0));
    }
}
