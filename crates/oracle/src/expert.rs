//! The scripted expert: the phase machine on privileged state plus proportional control of
//! OSC_POSE deltas towards each phase's target.

use wiresort_env::{Action, PrivilegedState};
use wiresort_sim::mjcf::TABLE_TOP_Z;

use crate::config::OracleConfig;
use std::f64::consts::PI;

use crate::fsm::{ObjectOrder, PhaseMachine, wrap_pi};
use crate::phase::Phase;
use crate::view::{ObjectGeometry, TaskView};

/// Gripper command: open.
const OPEN: f32 = -1.0;
/// Gripper command: close.
const CLOSE: f32 = 1.0;
/// Fingers narrowed for a crowded grasp may be this much wider than asked (m) before closing.
const NARROW_BAND: f64 = 0.01;

/// One step of the expert.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExpertStep {
    /// The action to execute.
    pub action: Action,
    /// Phase label of this step.
    pub phase: Phase,
    /// Active stick of this step.
    pub active: usize,
}

/// The 8-phase pick-and-place expert for one episode (make a new one per episode).
#[derive(Debug, Clone)]
pub struct Expert {
    fsm: PhaseMachine,
    geometry: ObjectGeometry,
    /// Grip-site xy where the current stick was grasped (the lift goes straight up from it).
    grasp_xy: Option<[f64; 2]>,
    /// Finger heading that puts the held stick at the goal yaw, chosen once per transport.
    carry_heading: Option<f64>,
}

impl Expert {
    /// An expert that handles the objects (sticks or wires, shaped as `geometry`) in `order` (a
    /// permutation of 0..N; with `cfg.resync` and `cfg.infer_order`, in the order the hand
    /// heads to them instead).
    pub fn new(cfg: OracleConfig, order: Vec<usize>, geometry: ObjectGeometry) -> Self {
        let n = order.len();
        let order =
            if cfg.resync && cfg.infer_order { ObjectOrder::Infer } else { ObjectOrder::Given(order) };
        Self { fsm: PhaseMachine::new(cfg, order, n), geometry, grasp_xy: None, carry_heading: None }
    }

    /// The expert of the task `env` configures, with that task's default thresholds.
    pub fn for_env(order: Vec<usize>, env: &wiresort_env::EnvConfig) -> Self {
        Self::new(OracleConfig::for_env(env), order, ObjectGeometry::of(env))
    }

    /// The expert for the episode `env` was just reset to, handling the objects in `planned`
    /// order where the layout allows it ([`crate::physical_order::episode_order`]).
    pub fn for_episode(planned: &[usize], env: &wiresort_env::WireSortEnv) -> Self {
        Self::for_env(crate::physical_order::episode_order(planned, env), env.config())
    }

    /// Whether every stick has been handled.
    pub fn complete(&self) -> bool {
        self.fsm.complete()
    }

    /// The expert's action and labels for the current privileged state.
    pub fn act(&mut self, state: &PrivilegedState) -> ExpertStep {
        let v = TaskView::from_privileged(state, self.geometry);
        let (phase, active) = self.fsm.update(&v);
        let action = self.control(&v, phase, active);
        ExpertStep { action, phase, active }
    }

    /// Hand rotation (rad) that turns the held stick `s` to the goal yaw. Of the π-symmetric
    /// options, the first step of a transport picks the one ending closest to the home heading
    /// (the wrist stays within its range); later steps keep to that choice.
    fn carry_turn(&mut self, v: &TaskView, s: usize) -> f64 {
        let base = v.geometry.wrap(v.goal_yaws[s] - v.objects[s].yaw);
        // The equivalent turns: modulo π for a stick, modulo 2π for a wire's end.
        let period = if v.geometry.half_turn_symmetric { PI } else { 2.0 * PI };
        let current = v.finger_heading();
        // The turn that brings the hand closest to `target` (an absolute heading), comparing the
        // actual rotation rather than headings modulo 2π: the wrist cannot turn all the way round.
        let closest = |target: f64| {
            let rel = wrap_pi(current - target);
            [base, base - period, base + period]
                .into_iter()
                .min_by(|a, b| (rel + a).abs().total_cmp(&(rel + b).abs()))
                .unwrap_or(base)
        };
        let reference = match self.carry_heading {
            Some(r) => r,
            None => {
                let home = self.fsm.home_heading().unwrap_or(current);
                let r = current + closest(home);
                self.carry_heading = Some(r);
                r
            }
        };
        closest(reference)
    }

    fn control(&mut self, v: &TaskView, phase: Phase, s: usize) -> Action {
        let c = self.fsm.config().clone();
        let st = v.objects[s];
        let e = v.eef_pos;
        let goal = v.goals[s];
        if phase != Phase::Lift {
            self.grasp_xy = None;
        }
        if !matches!(phase, Phase::Transport | Phase::Place) {
            self.carry_heading = None;
        }
        // Offset of the grip site from the held stick's centre, kept while carrying.
        let held = [e[0] - st.pos[0], e[1] - st.pos[1]];
        let g = self.fsm.grasp_point(v, s);
        let (target, yaw_err, grip) = match phase {
            Phase::Approach => ([g[0], g[1], g[2] + c.hover_height], self.fsm.grasp_yaw_error(v, s), OPEN),
            Phase::Descend => ([g[0], g[1], g[2] + c.grasp_height], self.fsm.grasp_yaw_error(v, s), OPEN),
            Phase::Grasp => ([g[0], g[1], g[2] + c.grasp_height], 0.0, CLOSE),
            Phase::Lift => {
                let xy = *self.grasp_xy.get_or_insert([e[0], e[1]]);
                ([xy[0], xy[1], TABLE_TOP_Z + c.carry_height], 0.0, CLOSE)
            }
            Phase::Transport => (
                [goal[0] + held[0], goal[1] + held[1], TABLE_TOP_Z + c.carry_height],
                self.carry_turn(v, s),
                CLOSE,
            ),
            Phase::Place => {
                let z = e[2] - (st.pos[2] - (v.geometry.resting_z + c.place_clearance));
                ([goal[0] + held[0], goal[1] + held[1], z], self.carry_turn(v, s), CLOSE)
            }
            Phase::Release => (e, 0.0, OPEN),
            Phase::Retreat => ([e[0], e[1], TABLE_TOP_Z + c.retreat_height + 0.01], 0.0, OPEN),
        };
        // Open only as far as needed: fully open fingers reach 6.6 cm to either side. Where the
        // grasp needs fingers narrower than they are (a crowded stick), close them part way.
        let want = if matches!(phase, Phase::Approach | Phase::Descend) {
            self.fsm.grasp_opening()
        } else {
            c.open_width
        };
        let grip = match grip {
            OPEN if want < c.open_width && v.gripper_width > want + NARROW_BAND => CLOSE,
            OPEN if v.gripper_width >= want => 0.0,
            g => g,
        };
        let tilt = v.tilt_correction();
        let limit =
            if matches!(phase, Phase::Lift | Phase::Transport | Phase::Place) { c.carry_speed } else { 1.0 };
        let clip = |x: f64| x.clamp(-limit, limit) as f32;
        Action([
            clip(c.pos_gain * (target[0] - e[0])),
            clip(c.pos_gain * (target[1] - e[1])),
            clip(c.pos_gain * (target[2] - e[2])),
            clip(c.tilt_gain * tilt[0]),
            clip(c.tilt_gain * tilt[1]),
            clip(c.yaw_gain * yaw_err),
            grip,
        ])
    }
}
