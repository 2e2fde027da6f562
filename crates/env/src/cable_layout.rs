//! Seeded random wire layouts: a pure function of (config, seed).
//!
//! Every wire leaves the clamp along +x and curls sideways: its heading turns smoothly from 0 at
//! the clamp to a total turn `T` at the tip (`θ(u) = T·u^p`, `u` the arc-length fraction,
//! `|T|` in `cables.turn`, `p` in [1, 2]), sampled at the middle of every segment (the
//! segment count discretises one curve). Wires are stacked in a random order: where two cross,
//! the one drawn higher bridges the other (the crossing segment raised by a wire diameter, the
//! rest of it on the table) and rests on it once the layout settles. For N ≥ 2 a drawn share
//! (`cables.crossing_fraction`) of the resets must have a crossing and the rest none
//! (rejection sampling). Layouts keep every wire on the table, every tip at least 6 cm from its
//! slot and every grasp point (2 cm from a tip) clear of the other wires, so the fingers can
//! close on one wire alone, and every wire clear of solid comb teeth (`cables.comb`).

use wiresort_sim::rotation::yaw_quat;
use wiresort_sim::{HOME_QPOS, Pose};

use crate::config::EnvConfig;
use crate::error::EnvError;
use crate::reset::MAX_TRIES;
use crate::rng::Rng;
use crate::wire_geometry::{Point, crossings};

/// Distance between a grasp point and any other wire at reset (m): the open fingers are about
/// 2 cm wide.
pub const GRASP_CLEARANCE: f64 = 0.025;
/// Arc length from the tip to where the expert grasps (m).
pub const GRASP_FROM_TIP: f64 = 0.02;
/// Distance between a grasp point and any other wire once the layout has settled (m): the wires
/// relax on the table (their rest shape is straight), typically by 3 cm at the tip.
pub const SETTLED_GRASP_CLEARANCE: f64 = 0.015;
/// Layouts a reset settles at most before it gives up (each try costs `cables.settle_steps`).
pub const SETTLE_ATTEMPTS: usize = 20;
/// Smallest distance of a tip from its slot at reset (m).
pub const MIN_SLOT_DISTANCE: f64 = 0.06;

/// Gap a reset layout keeps between every wire and a solid comb tooth (m), beyond the tooth's
/// half-length and the wire's radius.
const TOOTH_MARGIN: f64 = 0.005;

/// Everything a wire reset sets before the layout settles.
#[derive(Debug, Clone, PartialEq)]
pub struct CableLayout {
    /// Arm joint angles (rad).
    pub arm_q: [f64; 7],
    /// Per wire, the ball-joint rotations `[w, x, y, z]` from the clamp outwards.
    pub joints: Vec<Vec<[f64; 4]>>,
    /// The planned centre lines (before settling), clamp to tip.
    pub polylines: Vec<Vec<Point>>,
    /// Slot poses: where each free end must lie and the way it must point.
    pub slots: Vec<Pose>,
}

fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

fn conj(q: [f64; 4]) -> [f64; 4] {
    [q[0], -q[1], -q[2], -q[3]]
}

/// World rotation of a segment heading `yaw` and pitched up by `pitch` (rad): +x to its axis.
fn segment_quat(yaw: f64, pitch: f64) -> [f64; 4] {
    quat_mul(yaw_quat(yaw), [(pitch / 2.0).cos(), 0.0, -(pitch / 2.0).sin(), 0.0])
}

/// Ball-joint rotations (`segments − 1` of them) and the centre line of a chain starting at
/// `exit` along +x whose segment `j` heads `yaw[j]` pitched up by `pitch[j]`.
pub fn chain(exit: Point, length: f64, yaw: &[f64], pitch: &[f64]) -> (Vec<[f64; 4]>, Vec<Point>) {
    let k = yaw.len();
    let l = length / k as f64;
    let mut joints = Vec::with_capacity(k.saturating_sub(1));
    let mut points = vec![exit];
    let mut prev = segment_quat(yaw[0], pitch[0]);
    for j in 0..k {
        let q = segment_quat(yaw[j], pitch[j]);
        if j > 0 {
            joints.push(quat_mul(conj(prev), q));
        }
        prev = q;
        let p = points[j];
        let (c, s) = (pitch[j].cos(), pitch[j].sin());
        points.push([p[0] + l * c * yaw[j].cos(), p[1] + l * c * yaw[j].sin(), p[2] + l * s]);
    }
    (joints, points)
}

/// Smallest horizontal distance from `p` to the segments of `line` (m).
fn distance_to(p: Point, line: &[Point]) -> f64 {
    line.windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let d = [b[0] - a[0], b[1] - a[1]];
            let len2 = d[0] * d[0] + d[1] * d[1];
            let t = if len2 > 0.0 {
                (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            ((p[0] - a[0] - t * d[0]).powi(2) + (p[1] - a[1] - t * d[1]).powi(2)).sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Whether every grasp point (`grasps[i]` on `lines[i]`) lies at least
/// [`SETTLED_GRASP_CLEARANCE`] from every other wire.
pub fn settled_clear(lines: &[Vec<Point>], grasps: &[Point]) -> bool {
    (0..lines.len()).all(|i| {
        (0..lines.len())
            .filter(|&j| j != i)
            .all(|j| distance_to(grasps[i], &lines[j]) >= SETTLED_GRASP_CLEARANCE)
    })
}

/// The point at arc length `GRASP_FROM_TIP` before the tip of `line`.
pub fn grasp_point(line: &[Point], length: f64) -> Point {
    let n = line.len() - 1;
    let l = length / n as f64;
    let back = GRASP_FROM_TIP / l;
    let j = (n as f64 - back).floor().max(0.0) as usize;
    let f = (n as f64 - back) - j as f64;
    let (a, b) = (line[j], line[(j + 1).min(n)]);
    [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2])]
}

/// Heights (m above lying on the table) of every polyline point so that where two wires cross
/// the one in the higher layer bridges the other: the two ends of its crossing segment are raised
/// by `lift` above the lower wire there, and the rest of it lies on the table (a wire dropped
/// from a height uncurls while it falls). Wires are raised from the lowest layer up, so stacks of
/// three add. `None` when a crossing falls on an upper wire's first two segments (the first is
/// fixed in the clamp and cannot rise).
fn bridge_heights(lines: &[Vec<Point>], layers: &[usize], seg: f64, lift: f64) -> Option<Vec<Vec<f64>>> {
    let n = lines.len();
    let mut heights: Vec<Vec<f64>> = lines.iter().map(|l| vec![0.0; l.len()]).collect();
    let mut by_layer: Vec<usize> = (0..n).collect();
    by_layer.sort_by_key(|&i| layers[i]);
    for (rank, &i) in by_layer.iter().enumerate() {
        for &j in &by_layer[..rank] {
            for x in crossings(&lines[i], &lines[j]) {
                let si = (x.s_a / seg) as usize;
                if si < 2 {
                    return None;
                }
                let sj = ((x.s_b / seg) as usize).min(heights[j].len() - 2);
                let f = x.s_b / seg - sj as f64;
                let below = heights[j][sj] + f * (heights[j][sj + 1] - heights[j][sj]);
                for p in [si, si + 1] {
                    heights[i][p] = heights[i][p].max(below + lift);
                }
            }
        }
    }
    Some(heights)
}

/// The layout of reset `seed`, attempt `attempt` (substreams `arm_noise`, `cable_layout`; a
/// reset whose settled layout fails [`settled_clear`] takes the next attempt).
pub fn sample_layout(config: &EnvConfig, seed: u64, attempt: u64) -> Result<CableLayout, EnvError> {
    let c = config.cable_task();
    let n = config.objects;
    let mut noise = Rng::substream(seed, "arm_noise", &[]);
    let mut arm_q = HOME_QPOS;
    if config.init_noise > 0.0 {
        for q in &mut arm_q {
            *q += config.init_noise * noise.normal();
        }
    }
    let scene = c.scene(n);
    let slots: Vec<Pose> = (0..n)
        .map(|i| {
            let [x, y] = c.slot_xy(i, n);
            Pose { pos: [x, y, scene.exit(i).offset[2]], quat: yaw_quat(c.slot_heading(i, n)) }
        })
        .collect();
    let mut rng = if attempt == 0 {
        Rng::substream(seed, "cable_layout", &[])
    } else {
        Rng::substream(seed, "cable_layout", &[attempt])
    };
    let want_crossing = n >= 2 && rng.uniform() < c.crossing_fraction;
    // Stacking order: layers[i] = height rank of wire i (0 lies lowest).
    let mut layers: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        layers.swap(i, rng.below(i as u64 + 1) as usize);
    }
    let k = c.segments;
    let r = c.material.radius;
    let limit = wiresort_sim::mjcf::TABLE_HALF - 0.02;
    let seg = c.segment_length();
    // Where solid comb teeth stand (none for a drawn comb), and how far every wire keeps from them.
    let teeth: Vec<Point> = if c.comb.is_drawn() {
        Vec::new()
    } else {
        (0..n).flat_map(|i| c.teeth_xy(i, n)).map(|[x, y]| [x, y, 0.0]).collect()
    };
    let tooth_keep_out = wiresort_sim::cable_scene::TOOTH_HALF_LENGTH + r + TOOTH_MARGIN;
    for _ in 0..MAX_TRIES {
        let mut yaws = Vec::with_capacity(n);
        let mut lines = Vec::with_capacity(n);
        for i in 0..n {
            let sign = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
            let turn = sign * rng.range(c.turn[0], c.turn[1]);
            let power = rng.range(1.0, 2.0);
            // The heading of the continuous curve at each segment's middle (the first segment
            // leaves the clamp straight), so K and 2K segments lay out the same curve.
            let yaw: Vec<f64> = (0..k)
                .map(|j| if j == 0 { 0.0 } else { turn * ((j as f64 + 0.5) / k as f64).powf(power) })
                .collect();
            lines.push(chain(scene.exit(i).offset, c.length, &yaw, &vec![0.0; k]).1);
            yaws.push(yaw);
        }
        let on_table = lines.iter().flatten().all(|p| p[0].abs() < limit && p[1].abs() < limit);
        let far_from_slots = lines.iter().zip(&slots).all(|(l, s)| {
            let t = l[l.len() - 1];
            ((t[0] - s.pos[0]).powi(2) + (t[1] - s.pos[1]).powi(2)).sqrt() >= MIN_SLOT_DISTANCE
        });
        let clear = (0..n).all(|i| {
            let g = grasp_point(&lines[i], c.length);
            (0..n).filter(|&j| j != i).all(|j| distance_to(g, &lines[j]) >= GRASP_CLEARANCE)
        });
        let off_teeth = teeth.iter().all(|&t| lines.iter().all(|l| distance_to(t, l) >= tooth_keep_out));
        let crossed = (0..n).any(|i| (i + 1..n).any(|j| !crossings(&lines[i], &lines[j]).is_empty()));
        if !(on_table && far_from_slots && off_teeth && clear && crossed == want_crossing) {
            continue;
        }
        let Some(heights) = bridge_heights(&lines, &layers, seg, 2.0 * r + 0.0005) else { continue };
        let mut joints = Vec::with_capacity(n);
        for i in 0..n {
            let pitch: Vec<f64> =
                heights[i].windows(2).map(|h| ((h[1] - h[0]) / seg).clamp(-1.0, 1.0).asin()).collect();
            let (q, line) = chain(scene.exit(i).offset, c.length, &yaws[i], &pitch);
            joints.push(q);
            lines[i] = line;
        }
        return Ok(CableLayout { arm_q, joints, polylines: lines, slots });
    }
    Err(EnvError::Placement { seed, tries: MAX_TRIES })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chain_follows_its_headings() {
        // A quarter turn in 4 segments of 0.1 m: headings 0, π/6, π/3, π/2.
        let yaw: Vec<f64> = (0..4).map(|j| j as f64 * std::f64::consts::FRAC_PI_6).collect();
        let (joints, points) = chain([0.0; 3], 0.4, &yaw, &[0.0; 4]);
        assert_eq!(joints.len(), 3);
        for q in &joints {
            // Each joint turns π/6 about z.
            assert!(
                (q[0] - (std::f64::consts::PI / 12.0).cos()).abs() < 1e-12 && q[1].abs() < 1e-12,
                "{q:?}"
            );
        }
        let tip = points[4];
        let (c, h) = (std::f64::consts::FRAC_PI_6.cos(), 0.5);
        let expect = [0.1 + 0.1 * c + 0.1 * h, 0.1 * h + 0.1 * c + 0.1, 0.0];
        assert!(
            (tip[0] - expect[0]).abs() < 1e-3 && (tip[1] - expect[1]).abs() < 1e-3,
            "{tip:?} vs {expect:?}"
        );
    }

    #[test]
    fn layouts_are_seeded_and_half_of_the_pairs_cross_with_a_bridge() {
        let cfg = EnvConfig::for_cables(2);
        let a = sample_layout(&cfg, 7, 0).unwrap();
        assert_eq!(a, sample_layout(&cfg, 7, 0).unwrap());
        assert_ne!(a, sample_layout(&cfg, 8, 0).unwrap());
        assert_ne!(a, sample_layout(&cfg, 7, 1).unwrap(), "a later attempt is another layout");
        let r = cfg.cable_task().material.radius;
        let z0 = a.polylines[0][0][2];
        let mut crossed = 0;
        for s in 0..40 {
            let l = sample_layout(&cfg, s, 0).unwrap();
            let x = crossings(&l.polylines[0], &l.polylines[1]);
            if x.is_empty() {
                // Nothing to bridge: both wires lie flat on the table.
                assert!(l.polylines.iter().flatten().all(|p| (p[2] - z0).abs() < 1e-9), "seed {s}");
                continue;
            }
            crossed += 1;
            for line in &l.polylines {
                // Only the points around a crossing are raised; the rest lies on the table.
                let flat = line.iter().filter(|p| (p[2] - z0).abs() < 1e-6).count();
                assert!(flat + 4 * x.len() >= line.len(), "seed {s}: {flat} of {} points flat", line.len());
            }
            // At each crossing one wire passes a wire diameter over the other.
            let (s0, s1) = (arc_z(&l.polylines[0], x[0].s_a), arc_z(&l.polylines[1], x[0].s_b));
            assert!((s0 - s1).abs() >= 2.0 * r, "seed {s}: heights {s0} and {s1}");
        }
        assert!((16..=34).contains(&crossed), "{crossed} of 40 resets cross");
    }

    #[test]
    fn layouts_keep_every_wire_off_solid_comb_teeth() {
        let cfg = EnvConfig::for_cables(3);
        let c = cfg.cable_task();
        assert_eq!(c.comb, wiresort_sim::cable_scene::Comb::Solid);
        let keep_out = wiresort_sim::cable_scene::TOOTH_HALF_LENGTH + c.material.radius + TOOTH_MARGIN;
        for s in 0..20 {
            let l = sample_layout(&cfg, s, 0).unwrap();
            for t in (0..3).flat_map(|i| c.teeth_xy(i, 3)) {
                for line in &l.polylines {
                    assert!(
                        distance_to([t[0], t[1], 0.0], line) >= keep_out,
                        "seed {s}: a wire over a tooth"
                    );
                }
            }
        }
        // The teeth stand either side of the slot's axis, behind the end's place.
        let [x, y] = c.slot_xy(0, 3);
        let [a, b] = c.teeth_xy(0, 3);
        let mid = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
        let back = ((mid[0] - x).powi(2) + (mid[1] - y).powi(2)).sqrt();
        assert!((back - wiresort_sim::cable_scene::TOOTH_BACK).abs() < 1e-12, "{back}");
        assert!(mid[0] < x, "behind the end, towards the clamp");
        let gap = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        assert!((gap - 2.0 * wiresort_sim::cable_scene::tooth_offset(c.material.radius)).abs() < 1e-12);
    }

    /// Height of `line` at arc length `s`.
    fn arc_z(line: &[Point], s: f64) -> f64 {
        let arcs = crate::wire_geometry::arc_lengths(line);
        let j = arcs.iter().rposition(|&a| a <= s).unwrap_or(0).min(line.len() - 2);
        let f = (s - arcs[j]) / (arcs[j + 1] - arcs[j]);
        line[j][2] + f * (line[j + 1][2] - line[j][2])
    }
}
