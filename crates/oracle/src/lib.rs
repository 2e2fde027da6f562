//! The scripted expert of wiresort and its observation-driven twin, the phase tracker.
//!
//! - [`Expert`]: eight phases per stick (Approach, Descend, Grasp, Lift, Transport, Place,
//!   Release, Retreat), proportional control on OSC_POSE deltas from privileged state; emits
//!   `(action, phase, active stick)` each step.
//! - [`PhaseTracker`]: the same [`PhaseMachine`] fed observations through the env's index map.
//! - [`OrderMode`] / [`plan`]: fixed, balanced random and paired stick orders.
//! - [`run_expert`]: one recorded episode; [`run_driven`]: one in which a [`Driver`] (e.g. a
//!   learned policy) acts and the expert labels every step.

pub mod batch;
pub mod config;
pub mod convergence;
pub mod episode;
pub mod error;
pub mod expert;
pub mod fsm;
pub mod grasp_point;
pub mod order;
pub mod phase;
pub mod physical_order;
pub mod tracker;
pub mod view;

pub use config::OracleConfig;
pub use episode::{ActionNoise, Driver, Episode, run_driven, run_expert};
pub use error::OracleError;
pub use expert::{Expert, ExpertStep};
pub use fsm::{ObjectOrder, PhaseMachine};
pub use order::{OrderMode, PlannedEpisode, permutations, plan};
pub use phase::Phase;
pub use tracker::{PhaseTracker, context_one_hot};
pub use view::{ObjectGeometry, TaskView};

/// Version of the expert's behaviour, recorded in datasets; bump when actions change.
pub const ORACLE_VERSION: &str = "7";
