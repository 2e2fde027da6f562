//! A learned policy as the [`Driver`] of a recorded episode: it acts, the expert labels every
//! state it reaches (DAgger's data collection, Ross et al. 2011), and where the policy gets stuck
//! the expert takes over for the rest of the episode (an intervention, as in HG-DAgger, Kelly et
//! al. 2019): the episode then records the expert's recovery from the policy's failure state
//! instead of hundreds of steps of the same stuck state.

use std::collections::VecDeque;
use std::ops::Range;

use wiresort_env::{Action, Rng};
use wiresort_oracle::{Driver, OracleError};
use wiresort_policy::Policy;

use crate::policy_seed;

/// When the expert takes over: the grip site has moved less than `radius` (m) over the last
/// `idle_steps` steps while the expert asked, at every one of them, for an arm motion of at least
/// `push` (largest of its six arm values): a policy that holds still while the expert would move.
/// (Holding still is right while the fingers close or open, and the expert then asks for none.)
#[derive(Debug, Clone)]
pub struct Takeover {
    /// Steps of the window.
    pub idle_steps: usize,
    /// Largest displacement over the window that counts as stuck (m).
    pub radius: f64,
    /// Smallest arm motion the expert asks for that the policy counts as ignoring (action units).
    pub push: f32,
    /// Where the grip-site position (`eef_pos`) lies in the observation.
    pub eef: Range<usize>,
}

/// Executes `policy`'s action at each step, or with probability `beta` the expert's label (the
/// mixture of DAgger's first rounds), and only the labels once the expert has taken over. The
/// policy sees every observation until then, so its per-episode state (queued action chunk,
/// phase tracker) follows the episode; its sampling noise follows the episode's reset seed as in
/// evaluation, so a collection does not depend on the number of workers.
#[derive(Debug)]
pub struct PolicyDriver {
    policy: Box<dyn Policy>,
    beta: f64,
    takeover: Option<Takeover>,
    mix: Rng,
    /// Recent grip-site positions and the expert's arm motion there, newest last (at most
    /// `idle_steps + 1`).
    recent: VecDeque<([f32; 3], f32)>,
    /// Whether the expert acts for the rest of the episode.
    expert_acts: bool,
}

impl PolicyDriver {
    /// Drives with `policy`, mixing in the expert's labels with probability `beta` (0–1), the
    /// expert taking over for good where `takeover` says the policy is stuck.
    pub fn new(policy: Box<dyn Policy>, beta: f64, takeover: Option<Takeover>) -> Self {
        Self {
            policy,
            beta,
            takeover,
            mix: Rng::substream(0, "dagger_mix", &[]),
            recent: VecDeque::new(),
            expert_acts: false,
        }
    }

    /// Whether the grip site in `obs` has stayed within the takeover radius over the window while
    /// the expert's labels (`label` the newest) asked for motion.
    fn stuck(&mut self, obs: &[f32], label: &Action) -> bool {
        let Some(t) = &self.takeover else { return false };
        let Some(p) = obs.get(t.eef.clone()) else { return false };
        let push = label.0[..6].iter().fold(0.0f32, |m, v| m.max(v.abs()));
        self.recent.push_back(([p[0], p[1], p[2]], push));
        if self.recent.len() > t.idle_steps + 1 {
            self.recent.pop_front();
        }
        let (first, last) = (self.recent[0].0, [p[0], p[1], p[2]]);
        let moved = (0..3).map(|i| (last[i] - first[i]) as f64).map(|d| d * d).sum::<f64>().sqrt();
        let asked = self.recent.iter().all(|&(_, push)| push >= t.push);
        t.idle_steps > 0 && self.recent.len() > t.idle_steps && moved < t.radius && asked
    }
}

impl Driver for PolicyDriver {
    fn reset(&mut self, seed: u64) {
        self.policy.reset(policy_seed(seed));
        self.mix = Rng::substream(seed, "dagger_mix", &[]);
        self.recent.clear();
        self.expert_acts = false;
    }

    fn action(&mut self, obs: &[f32], label: &Action) -> Result<Action, OracleError> {
        if !self.expert_acts && self.stuck(obs, label) {
            self.expert_acts = true;
        }
        if self.expert_acts {
            return Ok(*label);
        }
        let own = self.policy.act(obs).map_err(|e| OracleError::Driver(e.to_string()))?;
        let expert = self.beta > 0.0 && self.mix.uniform() < self.beta;
        Ok(if expert { *label } else { Action(own) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wiresort_policy::normalizer::{NormKind, Normalizer};

    /// A policy that always asks for a small step along +x.
    #[derive(Debug)]
    struct Creep(Normalizer);

    impl Policy for Creep {
        fn reset(&mut self, _seed: u64) {}
        fn act(&mut self, _obs: &[f32]) -> Result<[f32; 7], wiresort_policy::PolicyError> {
            Ok([0.1, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])
        }
        fn action_norm(&self) -> &Normalizer {
            &self.0
        }
    }

    fn driver(beta: f64) -> PolicyDriver {
        let norm = Normalizer::fit(NormKind::Zscore, ndarray::Array2::<f32>::zeros((2, 7)).view());
        let takeover = Takeover { idle_steps: 3, radius: 0.01, push: 0.1, eef: 0..3 };
        PolicyDriver::new(Box::new(Creep(norm)), beta, Some(takeover))
    }

    #[test]
    fn the_expert_takes_over_for_good_once_the_hand_stays_put() {
        let label = Action([0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0]);
        let mut d = driver(0.0);
        d.reset(1);
        // Moving 1 cm per step: the policy keeps acting.
        for t in 0..6 {
            assert_eq!(d.action(&[0.01 * t as f32, 0.0, 0.9], &label).unwrap().0[0], 0.1, "step {t}");
        }
        // Still for three steps (window of 3 + 1 positions): the fourth still step is the expert's.
        let here = [0.07, 0.0, 0.9];
        for t in 0..3 {
            assert_eq!(d.action(&here, &label).unwrap().0[0], 0.1, "still step {t}");
        }
        assert_eq!(d.action(&here, &label).unwrap(), label);
        assert_eq!(d.action(&[0.5, 0.0, 0.9], &label).unwrap(), label, "for the rest of the episode");
        // Still while the expert itself would hold still (closing the fingers): no takeover.
        let close = Action([0.0, 0.0, 0.05, 0.0, 0.0, 0.0, 1.0]);
        d.reset(3);
        for t in 0..10 {
            assert_eq!(d.action(&here, &close).unwrap().0[0], 0.1, "closing, step {t}");
        }
        d.reset(2);
        assert_eq!(d.action(&here, &label).unwrap().0[0], 0.1, "a new episode starts with the policy");
    }

    #[test]
    fn beta_mixes_in_the_expert_on_a_seeded_fraction_of_steps() {
        let label = Action([0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0]);
        let run = |seed: u64| {
            let mut d = driver(0.5);
            d.reset(seed);
            (0..200)
                .map(|t| d.action(&[0.02 * t as f32, 0.0, 0.9], &label).unwrap() == label)
                .collect::<Vec<_>>()
        };
        let a = run(3);
        let share = a.iter().filter(|&&e| e).count();
        assert!((70..130).contains(&share), "{share} of 200 steps by the expert");
        assert_eq!(a, run(3), "the mixture follows the episode seed");
        assert_ne!(a, run(4));
    }
}
