//! The wire task's state, errors and success, as functions of the simulated wires.

use wiresort_sim::rotation::{heading_of_x_axis, wrap_pi};
use wiresort_sim::{Physics, Pose};

use crate::cable_config::CableTaskConfig;
use crate::cable_layout::{GRASP_FROM_TIP, grasp_point};
use crate::task::PlacementError;
use crate::wire_geometry::{Point, arc_lengths, crossings, resample};

/// One wire as the expert and the observation see it.
#[derive(Debug, Clone, PartialEq)]
pub struct WireState {
    /// Centre line from the clamp to the tip (`segments + 1` points, m).
    pub polyline: Vec<Point>,
    /// The free end (m).
    pub tip: Point,
    /// Unit direction the free end points (its last segment).
    pub tip_dir: Point,
    /// The point `GRASP_FROM_TIP` before the tip (m).
    pub grasp: Point,
    /// Heading of the wire at the grasp point, towards the tip (rad).
    pub grasp_heading: f64,
    /// The slot: where the end must lie, and the way it must point (`quat` a yaw).
    pub slot: Pose,
    /// Largest joint angular speed (rad/s).
    pub speed: f64,
}

impl WireState {
    /// Reads wire `i` from `physics`.
    pub fn read(physics: &Physics, i: usize, config: &CableTaskConfig) -> Self {
        let polyline = physics.cable_polyline(i);
        let n = polyline.len();
        let tip = polyline[n - 1];
        let prev = polyline[n - 2];
        let d = [tip[0] - prev[0], tip[1] - prev[1], tip[2] - prev[2]];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt().max(1e-12);
        let tip_dir = [d[0] / len, d[1] / len, d[2] / len];
        let grasp = grasp_point(&polyline, config.length);
        // The heading at the grasp point: the segment it lies on.
        let l = config.length / (n - 1) as f64;
        let j = (((n - 1) as f64 - GRASP_FROM_TIP / l).floor().max(0.0) as usize).min(n - 2);
        let (a, b) = (polyline[j], polyline[j + 1]);
        let grasp_heading = (b[1] - a[1]).atan2(b[0] - a[0]);
        Self {
            polyline,
            tip,
            tip_dir,
            grasp,
            grasp_heading,
            slot: physics.goal_pose(i),
            speed: physics.cable_joint_speed(i),
        }
    }

    /// Heading of the free end in the table plane (rad).
    pub fn tip_heading(&self) -> f64 {
        self.tip_dir[1].atan2(self.tip_dir[0])
    }

    /// Distance of the end from its slot and its direction error (rad, in [0, π]).
    pub fn error(&self) -> PlacementError {
        let s = &self.slot.pos;
        let pos =
            ((self.tip[0] - s[0]).powi(2) + (self.tip[1] - s[1]).powi(2) + (self.tip[2] - s[2]).powi(2))
                .sqrt();
        let yaw = wrap_pi(self.tip_heading() - heading_of_x_axis(&self.slot.quat)).abs();
        PlacementError { pos, yaw }
    }

    /// Straight-line distance from where the wire leaves the clamp to its end (m).
    pub fn chord(&self) -> f64 {
        let a = self.polyline[0];
        ((self.tip[0] - a[0]).powi(2) + (self.tip[1] - a[1]).powi(2) + (self.tip[2] - a[2]).powi(2)).sqrt()
    }

    /// `k` keypoints evenly spaced by arc length after the clamp, the tip last.
    pub fn keypoints(&self, k: usize) -> Vec<Point> {
        // resample(k + 1) includes the clamp end, which never moves: drop it.
        resample(&self.polyline, k + 1).into_iter().skip(1).collect()
    }

    /// Slot direction as a unit vector.
    pub fn slot_dir(&self) -> Point {
        let h = heading_of_x_axis(&self.slot.quat);
        [h.cos(), h.sin(), 0.0]
    }
}

/// Whether no two wires cross within `length` (m) of either tip (the ends are separated).
pub fn separated(wires: &[WireState], length: f64) -> bool {
    let totals: Vec<f64> =
        wires.iter().map(|w| arc_lengths(&w.polyline).last().copied().unwrap_or(0.0)).collect();
    (0..wires.len()).all(|a| {
        (a + 1..wires.len()).all(|b| {
            crossings(&wires[a].polyline, &wires[b].polyline)
                .iter()
                .all(|c| c.s_a < totals[a] - length && c.s_b < totals[b] - length)
        })
    })
}

/// Angular margin (rad) within which a slot counts as on a carry's path (a seated end and the
/// carried body are both a few millimetres wide; adjacent slots of the default comb are ~8° apart
/// as seen from the clamp).
const SWEEP_MARGIN: f64 = 0.02;

/// For every ordered pair `(a, b)` where carrying wire `a` from where its grasp point lies to its
/// slot swings its body across `b`'s slot: `a` should be seated before `b`, whose seated end the
/// carried body would otherwise sweep out of its slot. Angles are seen from `a`'s clamp exit
/// (the body pivots about it): `b`'s slot is swept when its bearing lies between the bearings of
/// `a`'s grasp point and of `a`'s slot.
pub fn sweep_pairs(wires: &[WireState]) -> Vec<(usize, usize)> {
    let bearing = |from: Point, to: Point| (to[1] - from[1]).atan2(to[0] - from[0]);
    let mut pairs = Vec::new();
    for (a, wa) in wires.iter().enumerate() {
        let pivot = wa.polyline[0];
        let start = bearing(pivot, wa.grasp);
        let turn = wrap_pi(bearing(pivot, wa.slot.pos) - start);
        for (b, wb) in wires.iter().enumerate() {
            let at = wrap_pi(bearing(pivot, wb.slot.pos) - start);
            let within = if turn >= 0.0 {
                at > SWEEP_MARGIN && at < turn - SWEEP_MARGIN
            } else {
                at < -SWEEP_MARGIN && at > turn + SWEEP_MARGIN
            };
            if b != a && within {
                pairs.push((a, b));
            }
        }
    }
    pairs
}

/// For every ordered pair `(a, b)` where wire `a` lies on top of wire `b` at a crossing: `a`
/// must be moved before `b` (pulling `b` would drag `a`).
pub fn on_top_pairs(wires: &[WireState]) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    for a in 0..wires.len() {
        for b in a + 1..wires.len() {
            for c in crossings(&wires[a].polyline, &wires[b].polyline) {
                let p = if c.a_on_top { (a, b) } else { (b, a) };
                if !pairs.contains(&p) {
                    pairs.push(p);
                }
            }
        }
    }
    pairs
}

/// The crossings as "seat `a` before `b`" pairs over a solid comb: for every pair of crossing
/// wires the lower one first (dragging the unseated upper one along does no harm, and the teeth
/// hold the lower one once seated), except where the lower one's carry, straight from its grasp
/// point to its slot, passes over the upper one's body: then the upper one first. Carried
/// through the air over the upper wire, the lower one would come to lie on it there while still
/// under it at the crossing: the two wrap round each other, and from then on lifting either drags
/// the other out of its slot (N = 4 expert, seed 0: 93 → 98 %; docs/studies/wire_expert.md).
pub fn lower_first_pairs(wires: &[WireState]) -> Vec<(usize, usize)> {
    on_top_pairs(wires)
        .into_iter()
        .map(|(upper, lower)| {
            let carry = [wires[lower].grasp, wires[lower].slot.pos];
            if crossings(&carry, &wires[upper].polyline).is_empty() { (lower, upper) } else { (upper, lower) }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight wire from `exit` to a grasp point at `grasp`, its slot at `slot`.
    fn wire(exit: [f64; 2], grasp: [f64; 2], slot: [f64; 2]) -> WireState {
        let p = |q: [f64; 2]| [q[0], q[1], 0.8];
        WireState {
            polyline: vec![p(exit), p(grasp)],
            tip: p(grasp),
            tip_dir: [1.0, 0.0, 0.0],
            grasp: p(grasp),
            grasp_heading: 0.0,
            slot: Pose { pos: p(slot), quat: [1.0, 0.0, 0.0, 0.0] },
            speed: 0.0,
        }
    }

    #[test]
    fn a_carry_across_another_slot_must_come_before_that_slot_is_filled() {
        // Wire 0 lies far out on +y and goes to the lowest slot: its body swings across the
        // slots of wires 1 and 2 (bearings between its grasp point's and its slot's). Wire 1
        // lies on −y and goes to the middle slot, across wire 0's (−y) slot. Wire 2 lies just
        // beyond its own slot and sweeps none.
        let wires = [
            wire([-0.24, -0.012], [0.05, 0.15], [0.10, -0.05]),
            wire([-0.24, 0.0], [0.05, -0.15], [0.10, 0.0]),
            wire([-0.24, 0.012], [0.09, 0.06], [0.10, 0.05]),
        ];
        let mut pairs = sweep_pairs(&wires);
        pairs.sort_unstable();
        assert_eq!(pairs, vec![(0, 1), (0, 2), (1, 0)]);
        // A slot within the margin of the carry's start or end is not swept.
        let beside =
            [wire([-0.24, 0.0], [0.10, 0.0], [0.10, -0.05]), wire([-0.24, 0.0], [0.0, -0.2], [0.10, 0.0005])];
        assert!(sweep_pairs(&beside).iter().all(|&(a, _)| a != 0), "{:?}", sweep_pairs(&beside));
    }

    #[test]
    fn the_lower_of_two_crossing_wires_goes_first_unless_its_carry_passes_over_the_upper_one() {
        // Wire 1 crosses over wire 0's body at x = −0.1 (raised there) and its end hangs back
        // down to y = −0.1 at x = 0.1.
        let mut upper = wire([-0.1, -0.1], [0.1, -0.1], [0.10, 0.05]);
        upper.polyline = vec![[-0.1, -0.1, 0.8], [-0.1, 0.1, 0.81], [0.1, 0.1, 0.8], [0.1, -0.1, 0.8]];
        // Wire 0's slot beyond wire 1's end: its carry from the origin passes over it.
        let across = [wire([-0.3, 0.0], [0.0, 0.0], [0.2, 0.0]), upper.clone()];
        assert_eq!(on_top_pairs(&across), vec![(1, 0)]);
        assert_eq!(lower_first_pairs(&across), vec![(1, 0)]);
        // Its slot on this side of wire 1: the lower one first.
        let clear = [wire([-0.3, 0.0], [0.0, 0.0], [0.05, -0.2]), upper];
        assert_eq!(lower_first_pairs(&clear), vec![(0, 1)]);
    }
}
