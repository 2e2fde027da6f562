//! Errors of the env crate.

use wiresort_sim::SimError;

/// A configuration that cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The JSON did not parse or had an unknown key (serde names it).
    #[error("config: {0}")]
    Parse(String),
    /// A value is impossible.
    #[error("config field `{field}`: {reason}")]
    Invalid {
        /// Dotted path of the field, e.g. `goal_regions[1].x`.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
}

/// Errors of the environment.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EnvError {
    /// Invalid configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The physics layer failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// An action with the wrong number of values.
    #[error("action has {got} values, expected 7 (dx, dy, dz, droll, dpitch, dyaw, grip)")]
    ActionLength {
        /// Values given.
        got: usize,
    },
    /// An action containing NaN or infinity.
    #[error("action value {index} ({name}) is {value}: actions must be finite")]
    ActionNotFinite {
        /// Index in the action.
        index: usize,
        /// Component name.
        name: &'static str,
        /// The offending value.
        value: f32,
    },
    /// `step` after the episode ended, or before the first `reset`.
    #[error("step called on an episode that has ended (or was never reset): call reset first")]
    EpisodeOver,
    /// Rejection sampling of a reset found no valid placement.
    #[error(
        "reset seed {seed}: no non-overlapping placement of the sticks after {tries} tries; the regions are too small for min_stick_gap / min_goal_distance"
    )]
    Placement {
        /// The reset seed.
        seed: u64,
        /// Attempts made.
        tries: usize,
    },
    /// VecEnv got a different number of actions than it has environments.
    #[error("VecEnv has {envs} environments but got {actions} actions")]
    BatchSize {
        /// Number of environments.
        envs: usize,
        /// Number of actions.
        actions: usize,
    },
    /// The worker thread pool could not be created.
    #[error("cannot start {threads} worker threads: {message}")]
    ThreadPool {
        /// Requested threads.
        threads: usize,
        /// The reason.
        message: String,
    },
}
