//! A learned policy as the [`Driver`] of a recorded episode: it acts, the expert labels every
//! state it reaches (DAgger's data collection, Ross et al. 2011).

use wiresort_env::{Action, Rng};
use wiresort_oracle::{Driver, OracleError};
use wiresort_policy::Policy;

use crate::policy_seed;

/// Executes `policy`'s action at each step, or with probability `beta` the expert's label (the
/// mixture of DAgger's first rounds). The policy sees every observation either way, so its
/// per-episode state (queued action chunk, phase tracker) follows the episode; its sampling noise
/// follows the episode's reset seed as in evaluation, so a collection does not depend on the
/// number of workers.
#[derive(Debug)]
pub struct PolicyDriver {
    policy: Box<dyn Policy>,
    beta: f64,
    mix: Rng,
}

impl PolicyDriver {
    /// Drives with `policy`, mixing in the expert's labels with probability `beta` (0–1).
    pub fn new(policy: Box<dyn Policy>, beta: f64) -> Self {
        Self { policy, beta, mix: Rng::substream(0, "dagger_mix", &[]) }
    }
}

impl Driver for PolicyDriver {
    fn reset(&mut self, seed: u64) {
        self.policy.reset(policy_seed(seed));
        self.mix = Rng::substream(seed, "dagger_mix", &[]);
    }

    fn action(&mut self, obs: &[f32], label: &Action) -> Result<Action, OracleError> {
        let own = self.policy.act(obs).map_err(|e| OracleError::Driver(e.to_string()))?;
        let expert = self.beta > 0.0 && self.mix.uniform() < self.beta;
        Ok(if expert { *label } else { Action(own) })
    }
}
