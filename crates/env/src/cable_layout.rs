//! Seeded random wire layouts: a pure function of (config, seed).
//!
//! Every wire leaves the clamp along +x and curls sideways: its heading turns smoothly from 0 at
//! the clamp to a total turn `T` at the tip (`θ(u) = T·u^p`, `u` the arc-length fraction,
//! `|T|` in `cables.turn`, `p` in [1, 2]). Wires are stacked in a random order (the one drawn on
//! top starts higher by a wire diameter per layer and falls onto those below while the layout
//! settles), so where two wires cross one lies on the other. For N ≥ 2 a drawn share
//! (`cables.crossing_fraction`) of the resets must have a crossing and the rest none
//! (rejection sampling). Layouts keep every wire on the table, every tip at least 6 cm from its
//! slot and every grasp point (2 cm from a tip) clear of the other wires, so the fingers can
//! close on one wire alone.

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
/// Smallest distance of a tip from its slot at reset (m).
pub const MIN_SLOT_DISTANCE: f64 = 0.06;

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

/// The layout of reset `seed` (substreams `arm_noise`, `cable_layout`).
pub fn sample_layout(config: &EnvConfig, seed: u64) -> Result<CableLayout, EnvError> {
    let c = config.cable_task();
    let n = config.sticks;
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
            Pose { pos: [x, y, scene.exit(i).offset[2]], quat: yaw_quat(c.slot_yaw) }
        })
        .collect();
    let mut rng = Rng::substream(seed, "cable_layout", &[]);
    let want_crossing = n >= 2 && rng.uniform() < c.crossing_fraction;
    // Stacking order: layers[i] = height rank of wire i (0 lies lowest).
    let mut layers: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        layers.swap(i, rng.below(i as u64 + 1) as usize);
    }
    let k = c.segments;
    let r = c.material.radius;
    let limit = wiresort_sim::mjcf::TABLE_HALF - 0.02;
    for _ in 0..MAX_TRIES {
        let mut joints = Vec::with_capacity(n);
        let mut lines = Vec::with_capacity(n);
        for i in 0..n {
            let sign = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
            let turn = sign * rng.range(c.turn[0], c.turn[1]);
            let power = rng.range(1.0, 2.0);
            let yaw: Vec<f64> = (0..k)
                .map(|j| if j == 0 { 0.0 } else { turn * (j as f64 / (k - 1) as f64).powf(power) })
                .collect();
            // Segment 1 rises by the wire's layer, segment 2 levels off again.
            let rise = layers[i] as f64 * (2.0 * r + 0.0005);
            let seg = c.segment_length();
            let mut pitch = vec![0.0; k];
            if k > 1 && rise > 0.0 {
                pitch[1] = (rise / seg).min(0.5).asin();
            }
            let (q, line) = chain(scene.exit(i).offset, c.length, &yaw, &pitch);
            joints.push(q);
            lines.push(line);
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
        let crossed = (0..n).any(|i| (i + 1..n).any(|j| !crossings(&lines[i], &lines[j]).is_empty()));
        if on_table && far_from_slots && clear && crossed == want_crossing {
            return Ok(CableLayout { arm_q, joints, polylines: lines, slots });
        }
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
    fn layouts_are_seeded_and_half_of_the_pairs_cross() {
        let cfg = EnvConfig::for_cables(2);
        let a = sample_layout(&cfg, 7).unwrap();
        assert_eq!(a, sample_layout(&cfg, 7).unwrap());
        assert_ne!(a, sample_layout(&cfg, 8).unwrap());
        let crossed = (0..40)
            .filter(|&s| {
                let l = sample_layout(&cfg, s).unwrap();
                !crossings(&l.polylines[0], &l.polylines[1]).is_empty()
            })
            .count();
        assert!((16..=34).contains(&crossed), "{crossed} of 40 resets cross");
    }
}
