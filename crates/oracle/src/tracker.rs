//! The phase tracker: the expert's phase machine driven only by observations.
//!
//! At inference a phase-conditioned policy needs (phase, active stick) without privileged state.
//! The tracker reads the observation through the env's index map (grip-site pose, finger
//! opening, stick poses, goals) and the task's goal yaw, and runs the same transitions as the
//! expert. Under the expert it reproduces the expert's labels; under another policy it reports
//! the phase the geometry implies, e.g. it stays in `Approach` until the hand is aligned above a
//! stick, and returns to `Approach` when a lifted stick drops.

use wiresort_env::ObsLayout;

use crate::config::OracleConfig;
use crate::error::OracleError;
use crate::fsm::{ObjectOrder, PhaseMachine};
use crate::phase::Phase;
use crate::view::{ObjectGeometry, TaskView};

/// Phase and active-stick labels from observations (make a new one per episode).
#[derive(Debug, Clone)]
pub struct PhaseTracker {
    fsm: PhaseMachine,
    layout: ObsLayout,
    goal_yaw: f64,
    geometry: ObjectGeometry,
}

impl PhaseTracker {
    /// A tracker for observations laid out by `layout`. `order`: `Some` for a known stick order
    /// (fixed-order tasks), `None` to infer the active stick from the motion of the hand.
    /// `geometry`: the objects' shape (see [`ObjectGeometry::of`]).
    pub fn new(
        cfg: OracleConfig,
        layout: ObsLayout,
        goal_yaw: f64,
        geometry: ObjectGeometry,
        order: Option<Vec<usize>>,
    ) -> Self {
        let n = layout.objects();
        let order = order.map_or(ObjectOrder::Infer, ObjectOrder::Given);
        Self { fsm: PhaseMachine::new(cfg, order, n), layout, goal_yaw, geometry }
    }

    /// A tracker for the observations of environments configured by `env` (its layout, goal
    /// heading and objects).
    pub fn for_env(cfg: OracleConfig, env: &wiresort_env::EnvConfig, order: Option<Vec<usize>>) -> Self {
        Self::new(cfg, ObsLayout::for_config(env), env.goal_heading(), ObjectGeometry::of(env), order)
    }

    /// Labels of the step whose observation is `obs` (call once per step, in order).
    pub fn update(&mut self, obs: &[f32]) -> Result<(Phase, usize), OracleError> {
        let v = TaskView::from_obs(obs, &self.layout, self.goal_yaw, self.geometry)?;
        Ok(self.fsm.update(&v))
    }

    /// Number of sticks.
    pub fn objects(&self) -> usize {
        self.layout.objects()
    }
}

/// Phase and active one-hots `[phase (8) | active (N)]` appended to an observation by
/// phase-conditioned policies.
pub fn context_one_hot(phase: Phase, active: usize, sticks: usize) -> Vec<f32> {
    let mut v = vec![0.0; Phase::COUNT + sticks];
    v[phase.index() as usize] = 1.0;
    v[Phase::COUNT + active] = 1.0;
    v
}
