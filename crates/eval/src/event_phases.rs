//! Phase labels of a rollout from physical events (the audit's ground truth for policies).
//!
//! The expert's phase machine leaves `approach` only once the hand has paused, aligned, at the
//! expert's hover point — a learned policy that goes down without pausing never leaves it for
//! those rules (measured: 77 % of a 96 %-successful policy's steps). These labels instead follow
//! what happens to the objects and the fingers, with hindsight over the whole rollout:
//!
//! - **active object**: while nothing is held, the object the hand lifts next (the next step at
//!   which some object rises [`LIFTED`] above its resting height); after the last lift, the
//!   unplaced object nearest the hand; while one is held, that one.
//! - `approach` → `descend`: the hand is within [`NEAR`] (horizontally) of the active object's
//!   axis and less than [`ABOVE`] above it, with the fingers not closing.
//! - `descend` → `grasp`: the fingers are commanded to close near the object (`descend` →
//!   `approach` once the hand is twice those distances away).
//! - `grasp` → `lift`: the object has risen [`RISEN`] above its resting height (`grasp` →
//!   `approach` if the fingers open again first: a missed grasp).
//! - `lift` → `transport`: the object has moved [`MOVED`] horizontally since the lift began.
//! - `transport` → `place`: the object is over its goal (within the success distance,
//!   horizontally) and being lowered ([`LOWERED`] below its highest point since the lift).
//!   `lift` / `transport` → `approach` when the object is back at rest away from its goal
//!   (dropped).
//! - `place` → `release`: the fingers are commanded to open.
//! - `release` → `retreat`: the fingers have opened past the object's diameter + [`NEAR`] / 2.
//! - `retreat` → `approach`: the hand is [`ABOVE`] above the released object or [`NEAR`] away
//!   from it horizontally.
//!
//! Thresholds are physical scales of the task (finger and object sizes), not the expert's
//! trigger tolerances; `docs/learning.md` reports how far the expert's own labels are from them.

use wiresort_oracle::{Phase, TaskView};

/// An object this far above its resting height (m) is lifted (it decides the next object).
pub const LIFTED: f64 = 0.02;
/// Horizontal distance (m) of the hand from an object's axis that counts as at the object.
pub const NEAR: f64 = 0.02;
/// Height (m) of the hand above an object below which it is coming down onto it.
pub const ABOVE: f64 = 0.07;
/// Drop (m) of a carried object below its highest point that makes the carry a placing.
pub const LOWERED: f64 = 0.01;
/// Height (m) above its resting height at which a grasped object has left the table.
pub const RISEN: f64 = 0.005;
/// Horizontal travel (m) of a lifted object that makes the lift a transport.
pub const MOVED: f64 = 0.02;

/// Horizontal distance from `p` to object `s`'s axis (a segment of `half_length` for sticks, a
/// point for a wire's grasp point).
fn to_axis(v: &TaskView, s: usize, p: &[f64; 3]) -> f64 {
    let o = &v.objects[s];
    let (sin, cos) = o.yaw.sin_cos();
    let (dx, dy) = (p[0] - o.pos[0], p[1] - o.pos[1]);
    let along = (dx * cos + dy * sin).clamp(-v.geometry.half_length, v.geometry.half_length);
    ((dx - along * cos).powi(2) + (dy - along * sin).powi(2)).sqrt()
}

fn to_goal(v: &TaskView, s: usize) -> f64 {
    let (o, g) = (v.objects[s].pos, v.goals[s]);
    ((o[0] - g[0]).powi(2) + (o[1] - g[1]).powi(2)).sqrt()
}

/// For every step, the object that is lifted next (at this step or later), if any.
fn next_lifts(views: &[TaskView]) -> Vec<Option<usize>> {
    let mut out = vec![None; views.len()];
    let mut next = None;
    for t in (0..views.len()).rev() {
        let v = &views[t];
        let up = |s: usize, v: &TaskView| v.objects[s].pos[2] > v.geometry.resting_z + LIFTED;
        let started = (0..v.objects.len()).find(|&s| up(s, v) && (t == 0 || !up(s, &views[t - 1])));
        if started.is_some() {
            next = started;
        }
        out[t] = next;
    }
    out
}

/// The labels of a rollout: `views[t]` the privileged view before step `t`, `grips[t]` the
/// gripper command executed at step `t` (> 0 closes). Shapes: `T` each; returns `T` labels.
pub fn event_labels(views: &[TaskView], grips: &[f32]) -> Vec<(Phase, usize)> {
    let next = next_lifts(views);
    let mut phase = Phase::Approach;
    let mut active = 0;
    let mut lift_xy = [0.0; 2];
    let mut top = 0.0_f64;
    let mut out = Vec::with_capacity(views.len());
    for (t, v) in views.iter().enumerate() {
        let e = v.eef_pos;
        let closing = grips.get(t).is_some_and(|&g| g > 0.0);
        let free = |p: Phase| matches!(p, Phase::Approach | Phase::Descend | Phase::Grasp);
        let target = |current: usize| {
            next[t].unwrap_or_else(|| {
                (0..v.objects.len())
                    .filter(|&s| !v.placed(s))
                    .min_by(|&a, &b| to_axis(v, a, &e).total_cmp(&to_axis(v, b, &e)))
                    .unwrap_or(current)
            })
        };
        if free(phase) {
            active = target(active);
        }
        let s = active;
        let o = v.objects[s].pos;
        let height = o[2] - v.geometry.resting_z;
        let near = to_axis(v, s, &e) < NEAR;
        let coming_down = e[2] - o[2] < ABOVE;
        top = if phase == Phase::Grasp { height } else { top.max(height) };
        let dropped = height < RISEN && to_goal(v, s) > v.geometry.pos_tol;
        let next_phase = match phase {
            Phase::Approach => (near && coming_down && !closing).then_some(Phase::Descend),
            Phase::Descend => {
                if closing && near {
                    Some(Phase::Grasp)
                } else {
                    // Back to approach only once clearly away (twice the distances: no flicker).
                    let away = to_axis(v, s, &e) > 2.0 * NEAR || e[2] - o[2] > ABOVE + 2.0 * NEAR;
                    away.then_some(Phase::Approach)
                }
            }
            Phase::Grasp => {
                if height > RISEN {
                    lift_xy = [o[0], o[1]];
                    Some(Phase::Lift)
                } else {
                    (!closing).then_some(Phase::Approach)
                }
            }
            Phase::Lift => {
                let moved = ((o[0] - lift_xy[0]).powi(2) + (o[1] - lift_xy[1]).powi(2)).sqrt() > MOVED;
                if dropped && !closing { Some(Phase::Approach) } else { moved.then_some(Phase::Transport) }
            }
            Phase::Transport => {
                if to_goal(v, s) <= v.geometry.pos_tol && height < top - LOWERED {
                    Some(Phase::Place)
                } else {
                    (dropped && !closing).then_some(Phase::Approach)
                }
            }
            Phase::Place => (!closing).then_some(Phase::Release),
            Phase::Release => (v.gripper_width > v.geometry.diameter + NEAR / 2.0).then_some(Phase::Retreat),
            Phase::Retreat => (!(near && coming_down)).then_some(Phase::Approach),
        };
        if let Some(p) = next_phase {
            phase = p;
            if free(phase) {
                active = target(active);
            }
        }
        out.push((phase, active));
    }
    out
}
