//! Errors of the oracle crate.

/// What can go wrong driving the oracle or the tracker.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OracleError {
    /// The observation does not have the layout's dimension.
    #[error("observation has {got} values, the index map expects {expected}")]
    ObsDim {
        /// Dimension of the layout.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// The index map lacks a field the tracker reads.
    #[error("the observation index map has no field `{0}`")]
    MissingField(String),
    /// An explicit stick order that is not a permutation of 0..N.
    #[error("stick order {order:?} is not a permutation of 0..{sticks}")]
    BadOrder {
        /// The order given.
        order: Vec<usize>,
        /// Number of sticks.
        sticks: usize,
    },
    /// A worker could not build its environment.
    #[error("cannot create a worker's environment: {0}")]
    EnvSetup(String),
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] wiresort_env::EnvError),
    /// The driver of a driven episode (a learned policy) failed.
    #[error("the policy driving the episode failed: {0}")]
    Driver(String),
}
