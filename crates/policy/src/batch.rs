//! K episodes of one policy acting together: the parallel environments of the residual RL loop.
//!
//! A [`PolicyBatch`] keeps every episode's state (phase tracker, noise stream, queued chunk)
//! apart, as K separate [`Policy`] objects would, and lets a policy share the network call
//! between the episodes that need one in a step: the DPFM-BC policy samples the chunks of all
//! re-planning episodes in one batched Euler integration, (B, H, 7) instead of B times (1, H, 7).
//! The actions equal those of K separate policies up to float rounding (batched matmuls may round
//! differently from single-row ones); for the same inputs they are deterministic.

use crate::error::PolicyError;
use crate::gripper::GripperLevels;
use crate::normalizer::Normalizer;
use crate::policy::Policy;

/// K episodes of one policy.
pub trait PolicyBatch: Send + std::fmt::Debug {
    /// Number of episodes K.
    fn len(&self) -> usize;
    /// Whether K is 0 (never, for a loaded batch).
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Starts episode `i` with noise seed `seed` (as [`Policy::reset`]).
    fn reset(&mut self, i: usize, seed: u64);
    /// One control step of the episodes with `obs[i] = Some(observation)` (the others do not
    /// advance): their actions, `None` for the idle ones. `obs.len()` must be K.
    fn act(&mut self, obs: &[Option<&[f32]>]) -> Result<Vec<Option<[f32; 7]>>, PolicyError>;
    /// The normaliser of the network's action space.
    fn action_norm(&self) -> &Normalizer;
    /// The gripper levels the policy executes.
    fn gripper_levels(&self) -> Option<&GripperLevels>;
}

/// The batch of any policy type: K separate policies, stepped in turn.
#[derive(Debug)]
pub struct Separate(pub Vec<Box<dyn Policy>>);

impl PolicyBatch for Separate {
    fn len(&self) -> usize {
        self.0.len()
    }

    fn reset(&mut self, i: usize, seed: u64) {
        self.0[i].reset(seed);
    }

    fn act(&mut self, obs: &[Option<&[f32]>]) -> Result<Vec<Option<[f32; 7]>>, PolicyError> {
        check_len(obs.len(), self.0.len())?;
        self.0.iter_mut().zip(obs).map(|(p, o)| o.map(|o| p.act(o)).transpose()).collect()
    }

    fn action_norm(&self) -> &Normalizer {
        self.0[0].action_norm()
    }

    fn gripper_levels(&self) -> Option<&GripperLevels> {
        self.0[0].gripper_levels()
    }
}

/// Errors unless a step gives one entry per episode.
pub(crate) fn check_len(got: usize, k: usize) -> Result<(), PolicyError> {
    if got == k {
        Ok(())
    } else {
        Err(PolicyError::Invalid(format!("a batched step needs one entry per episode: {got} for {k}")))
    }
}
