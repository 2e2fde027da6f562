//! What a policy is conditioned on.

use serde::{Deserialize, Serialize};
use wiresort_oracle::Phase;

/// Policy input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Condition {
    /// The observation only.
    #[default]
    #[serde(rename = "obs")]
    Obs,
    /// The observation followed by the phase one-hot (8) and the active-stick one-hot (N):
    /// oracle labels from the dataset at training time, the phase tracker at inference time.
    #[serde(rename = "obs+phase")]
    ObsPhase,
}

impl Condition {
    /// Input dimension for an observation of `obs_dim` values and `sticks` sticks.
    pub fn input_dim(self, obs_dim: usize, sticks: usize) -> usize {
        match self {
            Condition::Obs => obs_dim,
            Condition::ObsPhase => obs_dim + Phase::COUNT + sticks,
        }
    }

    /// Columns of the phase/active one-hots at the end of an input of `input_dim` values
    /// (empty for `obs`).
    pub fn context_columns(self, input_dim: usize, sticks: usize) -> std::ops::Range<usize> {
        input_dim - self.input_dim(0, sticks)..input_dim
    }

    /// Name as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Condition::Obs => "obs",
            Condition::ObsPhase => "obs+phase",
        }
    }
}
