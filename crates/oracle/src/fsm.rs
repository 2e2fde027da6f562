//! The phase machine shared by the expert and the phase tracker.
//!
//! Each step it reads a [`TaskView`], applies at most one transition of the active stick's
//! pick-and-place, and returns the (phase, active stick) that labels this step. Transitions
//! depend only on the view and on counters the machine keeps itself (steps in the phase), so the
//! same machine fed observations instead of privileged state reproduces the expert's labels.

use std::f64::consts::FRAC_PI_2;

pub use wiresort_sim::rotation::wrap_pi;

use wiresort_sim::mjcf::TABLE_TOP_Z;
use wiresort_sim::rotation::wrap_half_pi;

use crate::config::OracleConfig;
use crate::grasp_point::{GraspChoice, axis, body_point, choose_grasp, grasp_pose};
use crate::phase::Phase;
use crate::view::TaskView;
use wiresort_env::TaskKind;
use wiresort_env::cable_layout::GRASP_FROM_TIP;

/// How the machine picks the next stick.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ObjectOrder {
    /// A known order (the expert's own, or `fixed` = 0, 1, ...).
    Given(Vec<usize>),
    /// Unknown order (a tracker for random/paired-order policies): while approaching, the active
    /// stick is the unfinished one the grip site is heading to (nearest before it moves).
    Infer,
}

fn dist_xy(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// The phase machine.
#[derive(Debug, Clone)]
pub struct PhaseMachine {
    cfg: OracleConfig,
    order: ObjectOrder,
    phase: Phase,
    active: usize,
    steps_in_phase: usize,
    finished: Vec<bool>,
    attempts: Vec<usize>,
    /// Finger heading at the first step; hand turns are chosen to stay within ±π/2 of it.
    home_heading: Option<f64>,
    /// Grasp heading chosen at the start of the current approach (keeps the choice stable).
    grasp_ref: Option<f64>,
    /// Grasp point and opening for the active stick, chosen with `grasp_ref`.
    grasp: Option<GraspChoice>,
    prev_eef: Option<[f64; 3]>,
    /// Grip-site position when the current approach began.
    approach_origin: Option<[f64; 3]>,
    /// Finger heading when the current approach began.
    approach_heading: Option<f64>,
    /// Set once every stick is finished.
    complete: bool,
}

impl PhaseMachine {
    /// A machine for `sticks` sticks.
    pub fn new(cfg: OracleConfig, order: ObjectOrder, sticks: usize) -> Self {
        let active = match &order {
            ObjectOrder::Given(o) => o.first().copied().unwrap_or(0),
            ObjectOrder::Infer => 0,
        };
        Self {
            cfg,
            order,
            phase: Phase::Approach,
            active,
            steps_in_phase: 0,
            finished: vec![false; sticks],
            attempts: vec![1; sticks],
            home_heading: None,
            grasp_ref: None,
            grasp: None,
            prev_eef: None,
            approach_origin: None,
            approach_heading: None,
            complete: false,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &OracleConfig {
        &self.cfg
    }

    /// Current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Current active stick.
    pub fn active(&self) -> usize {
        self.active
    }

    /// Steps spent in the current phase before this one.
    pub fn steps_in_phase(&self) -> usize {
        self.steps_in_phase
    }

    /// Finger heading at the first step of the episode.
    pub fn home_heading(&self) -> Option<f64> {
        self.home_heading
    }

    /// Whether every stick has been placed (or given up on).
    pub fn complete(&self) -> bool {
        self.complete
    }

    /// Finger heading the hand should turn to for grasping stick `s`: across the stick axis
    /// (turned by the grasp's [`GraspChoice::skew`]), the representative (modulo π) closest to
    /// the heading chosen when this approach began (at first: closest to the home heading, which
    /// keeps the wrist within ±π/2 of home).
    /// A wire's end has a direction, so the hand may have to turn up to π while carrying it: for
    /// wires the first reference is the home heading less that turn, so that the hand ends the
    /// carry near home.
    pub fn grasp_heading(&self, v: &TaskView, s: usize) -> f64 {
        let home = self.home_heading.unwrap_or_else(|| v.finger_heading());
        let first = if v.geometry.half_turn_symmetric {
            home
        } else {
            home - wrap_pi(v.goal_yaws[s] - v.objects[s].yaw)
        };
        let reference = self.grasp_ref.unwrap_or(first);
        let g = self.grasp_choice(v, s);
        let yaw = grasp_pose(v, s, g.offset).1 + g.skew;
        reference + wrap_half_pi(yaw + FRAC_PI_2 - reference)
    }

    /// Remaining yaw error (rad) of the grasp alignment for stick `s`.
    pub fn grasp_yaw_error(&self, v: &TaskView, s: usize) -> f64 {
        wrap_pi(self.grasp_heading(v, s) - v.finger_heading())
    }

    /// Where the fingers close on stick `s` (m, world; the stick centre's height): its centre,
    /// or slid along it clear of the other sticks (`OracleConfig::grasp_slide`; chosen once per
    /// approach for the active stick).
    pub fn grasp_point(&self, v: &TaskView, s: usize) -> [f64; 3] {
        grasp_pose(v, s, self.grasp_choice(v, s).offset).0
    }

    /// Finger opening (m) to approach and descend on the active stick with: `open_width`, or
    /// `crowded_open_width` where only that clears the neighbours.
    pub fn grasp_opening(&self) -> f64 {
        self.grasp.map_or(self.cfg.open_width, |g| g.opening)
    }

    fn grasp_choice(&self, v: &TaskView, s: usize) -> GraspChoice {
        match self.grasp {
            Some(g) if s == self.active => g,
            _ => {
                let c = &self.cfg;
                let narrow = c.crowded_open_width;
                let openings: &[f64] = if narrow > 0.0 && narrow < c.open_width {
                    &[c.open_width, narrow]
                } else {
                    &[c.open_width]
                };
                choose_grasp(v, s, c.grasp_slide, openings)
            }
        }
    }

    /// Chooses the active object's grasp (point and opening) and the heading to grasp it with,
    /// at the start of an approach.
    fn plan_grasp(&mut self, v: &TaskView) {
        let s = self.active;
        self.grasp = Some(self.grasp_choice(v, s));
        self.grasp_ref = Some(self.grasp_heading(v, s));
    }

    fn next_stick(&self, v: &TaskView) -> Option<usize> {
        match &self.order {
            ObjectOrder::Given(o) => o.iter().copied().find(|&s| !self.finished[s]),
            ObjectOrder::Infer => self.infer_stick(v),
        }
    }

    /// The unfinished stick the grip site heads to: the one it is above (within 3 cm); before it
    /// has travelled 1 cm, the one the wrist is turning to grasp (else the nearest); after, the
    /// one whose direction from where the approach began best matches the way it travelled.
    fn infer_stick(&self, v: &TaskView) -> Option<usize> {
        let open: Vec<usize> = (0..v.objects.len()).filter(|&s| !self.finished[s]).collect();
        let e = v.eef_pos;
        let targets: Vec<[f64; 3]> = (0..v.objects.len()).map(|s| self.grasp_point(v, s)).collect();
        let dist = |s: usize| dist_xy(&e, &targets[s]);
        let nearest = open.iter().copied().min_by(|&a, &b| dist(a).total_cmp(&dist(b)))?;
        if dist(nearest) < 0.03 {
            return Some(nearest);
        }
        // Before the hand has travelled 1 cm its path says little (turning the wrist drags the
        // grip site sideways), but the wrist turn itself does: the expert turns the fingers
        // across the stick it chose from the first step. Score each stick by how much its grasp
        // yaw error shrank since the approach began; after 1 cm, by the direction of travel.
        let Some(p) = self.approach_origin else { return Some(nearest) };
        let m = [e[0] - p[0], e[1] - p[1]];
        let travelled = (m[0] * m[0] + m[1] * m[1]).sqrt();
        if travelled < 0.01 {
            let Some(h0) = self.approach_heading else { return Some(nearest) };
            let err = |s: usize, h: f64| wrap_half_pi(v.objects[s].yaw + FRAC_PI_2 - h).abs();
            let gain = |s: usize| err(s, h0) - err(s, v.finger_heading());
            let best = open.iter().copied().max_by(|&a, &b| gain(a).total_cmp(&gain(b)))?;
            return Some(if gain(best) > 0.02 { best } else { nearest });
        }
        let cos = |s: usize| {
            let q = targets[s];
            let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
            (m[0] * dx + m[1] * dy) / (travelled * (dx * dx + dy * dy).sqrt().max(1e-9))
        };
        open.into_iter().max_by(|&a, &b| cos(a).total_cmp(&cos(b)))
    }

    fn enter(&mut self, phase: Phase) {
        self.phase = phase;
        self.steps_in_phase = 0;
        if phase == Phase::Approach {
            self.grasp_ref = None;
            self.grasp = None;
            self.approach_origin = None;
            self.approach_heading = None;
        }
    }

    /// Whether object `s` lies between the fingers, closed on it: the grip site within 1 cm of
    /// its axis (horizontally, within its length) and 1.5 cm of the grasp height, the opening
    /// between half the diameter and the diameter plus the grasp margin and 2 mm.
    ///
    /// Over a solid comb a wire is held anywhere along the last `GRASP_FROM_TIP + grasp_slide`
    /// of its centre line (the expert's grasps behind the end lie on the body, off the end's
    /// line): the grip site within 1 cm of that stretch and 1.5 cm of the grasp height above its
    /// nearest point.
    pub fn holding(&self, v: &TaskView, s: usize) -> bool {
        let (c, st, e, g) = (&self.cfg, v.objects[s], v.eef_pos, v.geometry);
        let w = v.gripper_width;
        let closed_on = w > 0.5 * g.diameter && w < g.diameter + c.grasp_width_margin + 0.002;
        if g.solid_teeth
            && let Some(body) = v.bodies.get(s).filter(|b| b.len() >= 2)
        {
            let stretch = GRASP_FROM_TIP + c.grasp_slide;
            let samples = (stretch / 0.005).ceil() as usize;
            let near = (0..=samples)
                .filter_map(|k| body_point(body, stretch * k as f64 / samples as f64))
                .map(|(p, _)| (dist_xy(&e, &p), p))
                .min_by(|x, y| x.0.total_cmp(&y.0));
            return closed_on
                && near.is_some_and(|(d, p)| d < 0.01 && (e[2] - (p[2] + c.grasp_height)).abs() < 0.015);
        }
        let a = axis(v, s);
        let d = [e[0] - st.pos[0], e[1] - st.pos[1]];
        let along = (d[0] * a[0] + d[1] * a[1]).abs();
        let across = (d[0] * a[1] - d[1] * a[0]).abs();
        // A wire's grasp point has no extent, but its grasp may slide along the end segment.
        let reach = if g.task == TaskKind::Sticks { g.half_length } else { c.grasp_slide };
        along <= reach + 0.01
            && across < 0.01
            && (e[2] - (st.pos[2] + c.grasp_height)).abs() < 0.015
            && closed_on
    }

    /// The phase the state of the active object puts it in, where it contradicts the current
    /// one: a learned policy, not the expert, has been acting (DAgger labelling,
    /// `OracleConfig::resync`), so the events the machine waits for may never come (a policy
    /// descends at a slant, never hovering; it closes and lifts on its own). `None`: the phase
    /// stands.
    fn resynced(&self, v: &TaskView) -> Option<Phase> {
        let (c, s) = (&self.cfg, self.active);
        let (st, e) = (v.objects[s], v.eef_pos);
        let held = self.holding(v, s);
        let xy = dist_xy(&e, &self.grasp_point(v, s));
        let yaw = self.grasp_yaw_error(v, s).abs();
        let above_grasp = e[2] - (st.pos[2] + c.grasp_height);
        let reaching = matches!(self.phase, Phase::Approach | Phase::Descend | Phase::Grasp);
        let carrying = matches!(self.phase, Phase::Lift | Phase::Transport | Phase::Place);
        if reaching && v.placed(s) {
            // Placed by the policy: let go (if holding it) and move on.
            return Some(if held { Phase::Release } else { Phase::Retreat });
        }
        let aligned = xy < c.align_xy_tol && yaw < c.yaw_tol;
        let on_table = st.pos[2] < v.geometry.resting_z + 0.01;
        let near_goal = dist_xy(&st.pos, &v.goals[s]) < 2.0 * c.place_xy_tol
            && v.geometry.wrap(v.goal_yaws[s] - st.yaw).abs() < 3.0 * c.yaw_tol;
        match self.phase {
            Phase::Approach | Phase::Descend if held => Some(Phase::Lift),
            Phase::Approach | Phase::Descend if aligned && above_grasp <= c.descend_z_tol => {
                Some(Phase::Grasp)
            }
            Phase::Approach if aligned && above_grasp < c.hover_height + c.hover_z_tol => {
                Some(Phase::Descend)
            }
            Phase::Descend | Phase::Grasp if !held && (xy > 0.015 || yaw > 3.0 * c.yaw_tol) => {
                Some(Phase::Approach)
            }
            _ if carrying && !held && on_table => Some(Phase::Approach),
            Phase::Transport if held && near_goal && e[2] < TABLE_TOP_Z + c.carry_height - 0.02 => {
                Some(Phase::Place)
            }
            _ => None,
        }
    }

    /// Reads the view of this step, applies at most one transition and returns the label.
    pub fn update(&mut self, v: &TaskView) -> (Phase, usize) {
        if self.home_heading.is_none() {
            self.home_heading = Some(v.finger_heading());
        }
        if self.approach_origin.is_none() {
            self.approach_origin = Some(v.eef_pos);
            self.approach_heading = Some(v.finger_heading());
        }
        if self.complete {
            self.prev_eef = Some(v.eef_pos);
            return (self.phase, self.active);
        }
        if self.phase == Phase::Approach
            && matches!(self.order, ObjectOrder::Infer)
            && let Some(s) = self.infer_stick(v)
            && s != self.active
        {
            self.active = s;
            self.grasp_ref = None;
            self.grasp = None;
        }
        if self.grasp.is_none() || self.grasp_ref.is_none() {
            self.plan_grasp(v);
        }
        if self.cfg.resync
            && let Some(p) = self.resynced(v)
        {
            self.enter(p);
            if p == Phase::Approach {
                self.plan_grasp(v);
            }
        }
        let c = &self.cfg;
        let s = self.active;
        let st = v.objects[s];
        let e = v.eef_pos;
        let table = TABLE_TOP_Z;
        let resting_z = v.geometry.resting_z;
        let next = match self.phase {
            Phase::Approach => {
                let aligned = dist_xy(&e, &self.grasp_point(v, s)) < c.align_xy_tol
                    && (e[2] - (st.pos[2] + c.hover_height)).abs() < c.hover_z_tol
                    && self.grasp_yaw_error(v, s).abs() < c.yaw_tol;
                aligned.then_some(Phase::Descend)
            }
            Phase::Descend => {
                let low = e[2] - (st.pos[2] + c.grasp_height) < c.descend_z_tol;
                (low || self.steps_in_phase >= c.phase_timeout).then_some(Phase::Grasp)
            }
            Phase::Grasp => {
                // Closed on the stick (the opening is about its diameter), or waited long enough.
                let closed = v.gripper_width < v.geometry.diameter + c.grasp_width_margin;
                let ready = self.steps_in_phase >= c.grasp_steps && closed;
                (ready || self.steps_in_phase >= c.phase_timeout).then_some(Phase::Lift)
            }
            Phase::Lift => {
                if e[2] >= table + c.carry_height - 0.01 {
                    if st.pos[2] < resting_z + 0.03 { Some(Phase::Approach) } else { Some(Phase::Transport) }
                } else {
                    None
                }
            }
            Phase::Transport => {
                if st.pos[2] < resting_z + 0.01 {
                    Some(Phase::Approach) // dropped on the way
                } else {
                    let over = dist_xy(&st.pos, &v.goals[s]) < c.place_xy_tol;
                    let turned = v.geometry.wrap(v.goal_yaws[s] - st.yaw).abs() < c.yaw_tol;
                    (over && turned).then_some(Phase::Place)
                }
            }
            Phase::Place => {
                let down = st.pos[2] - resting_z < c.place_clearance + 0.002;
                (down || self.steps_in_phase >= c.phase_timeout).then_some(Phase::Release)
            }
            Phase::Release => (self.steps_in_phase >= c.release_steps).then_some(Phase::Retreat),
            Phase::Retreat => (e[2] >= table + c.retreat_height - 0.01).then_some(Phase::Approach),
        };
        if let Some(p) = next {
            let restart = p == Phase::Approach && self.phase != Phase::Retreat;
            if restart {
                // A failed grasp or a drop: try the same stick again, up to max_attempts.
                self.attempts[s] += 1;
                if self.attempts[s] > self.cfg.max_attempts {
                    self.finished[s] = true;
                }
            } else if p == Phase::Approach {
                // Retreat done: the stick is finished if it is placed, else it is tried again.
                if v.placed(s) {
                    self.finished[s] = true;
                } else {
                    self.attempts[s] += 1;
                    if self.attempts[s] > self.cfg.max_attempts {
                        self.finished[s] = true;
                    }
                }
            }
            if p == Phase::Approach {
                if self.cfg.recheck_placed {
                    // An object placed earlier but knocked out since (a wire dragged by the one
                    // moved after it) is open again while it has attempts left.
                    for o in 0..self.finished.len() {
                        if self.finished[o] && !v.placed(o) && self.attempts[o] < self.cfg.max_attempts {
                            self.finished[o] = false;
                        }
                    }
                }
                match self.next_stick(v) {
                    Some(n) => {
                        self.active = n;
                        self.enter(Phase::Approach);
                    }
                    None => {
                        self.complete = true; // stay in Retreat, holding
                        self.steps_in_phase += 1;
                        self.prev_eef = Some(v.eef_pos);
                        return (self.phase, self.active);
                    }
                }
            } else {
                self.enter(p);
            }
        } else {
            self.steps_in_phase += 1;
        }
        self.prev_eef = Some(v.eef_pos);
        (self.phase, self.active)
    }
}
