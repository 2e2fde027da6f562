//! Where along a stick the expert grasps it: at the centre, or slid along the stick's axis until
//! the open fingers come down clear of the other sticks.
//!
//! With three or more sticks on the table a neighbour often lies within the open fingers' reach
//! of a stick's centre (6.6 cm to either side across the stick); the fingers then land on it, the
//! descent stalls, and the grasp fails or drags the neighbour off its goal (measured: every expert
//! failure at N = 3 with the study's centre grasp). Sliding the grasp a few centimetres along the
//! stick clears the neighbour in most of those layouts.

use wiresort_sim::mjcf::ROBOT_BASE;

use crate::view::TaskView;

/// Horizontal distance (m) from the robot's base beyond which nearer grasp points are preferred.
const REACH: f64 = 0.72;

/// Half-width (m) of a finger along the grasped object's axis (the finger boxes' half-size).
const FINGER_HALF_WIDTH: f64 = 0.0105;
/// How far a finger reaches beyond its pad, away from the object (m): open fingers cover
/// `opening / 2 + FINGER_OUTSIDE` to either side of the grip site.
const FINGER_OUTSIDE: f64 = 0.026;
/// Largest finger opening of the Panda gripper (m).
const MAX_OPENING: f64 = 0.08;
/// Free space (m) kept between the fingers' footprint and any other object.
const MARGIN: f64 = 0.01;
/// Candidate offsets are this far apart (m).
const STEP: f64 = 0.01;
/// Points sampled along each other stick's axis for the distance test.
const SAMPLES: usize = 41;

/// Unit vector along stick `s`'s axis, oriented so that the same stick gives the same vector
/// whichever of its two headings (modulo π) a view reports.
pub(crate) fn axis(v: &TaskView, s: usize) -> [f64; 2] {
    let (sin, cos) = v.sticks[s].yaw.sin_cos();
    if cos > 1e-9 || (cos.abs() <= 1e-9 && sin > 0.0) { [cos, sin] } else { [-cos, -sin] }
}

/// Distance (m) between the open fingers' footprint when grasping stick `s` at offset `u` along
/// its axis and the nearest other stick's surface (negative: they overlap). The footprint is the
/// rectangle the two fingers and the gap between them cover, grown by [`MARGIN`].
fn clearance(v: &TaskView, s: usize, u: f64, opening: f64) -> f64 {
    let a = axis(v, s);
    let n = [-a[1], a[0]];
    let c = v.sticks[s].pos;
    let g = [c[0] + u * a[0], c[1] + u * a[1]];
    let half_along = FINGER_HALF_WIDTH + MARGIN;
    let half_across = opening.min(MAX_OPENING) / 2.0 + FINGER_OUTSIDE + MARGIN;
    let radius = v.geometry.diameter / 2.0;
    let half_len = v.geometry.half_length;
    let mut best = f64::INFINITY;
    for (j, other) in v.sticks.iter().enumerate() {
        if j == s {
            continue;
        }
        let (sin, cos) = other.yaw.sin_cos();
        for k in 0..SAMPLES {
            let t = half_len * (2.0 * k as f64 / (SAMPLES - 1) as f64 - 1.0);
            let p = [other.pos[0] + t * cos - g[0], other.pos[1] + t * sin - g[1]];
            let dx = ((p[0] * a[0] + p[1] * a[1]).abs() - half_along).max(0.0);
            let dy = ((p[0] * n[0] + p[1] * n[1]).abs() - half_across).max(0.0);
            best = best.min((dx * dx + dy * dy).sqrt() - radius);
        }
    }
    best
}

/// How the expert grasps a stick: where along it and how wide it opens the fingers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspChoice {
    /// Offset of the grasp point from the stick's centre along its axis (m).
    pub offset: f64,
    /// Finger opening to descend with (m; at least the gripper's full opening means fully open).
    pub opening: f64,
}

/// The grasp of stick `s`: at the centre, fingers as wide as `openings[0]`, when `slide` is 0;
/// else the first opening of `openings` (widest first) for which some offset within ±`slide` (in
/// steps of 1 cm; those within [`REACH`] of the robot's base first, then by how far beyond it;
/// then the smallest first, positive side first) keeps the footprint clear of every other stick;
/// if none does, the choice with the most clearance.
pub fn choose_grasp(v: &TaskView, s: usize, slide: f64, openings: &[f64]) -> GraspChoice {
    let first = openings.first().copied().unwrap_or(MAX_OPENING);
    let centre = GraspChoice { offset: 0.0, opening: first };
    if slide <= 0.0 || v.sticks.len() < 2 || v.geometry.half_length <= 0.0 {
        return centre;
    }
    let steps = (slide / STEP).round().max(1.0) as i32;
    // Offsets by how far (whole cm) they take the hand beyond `REACH` of the robot's base, then
    // by |offset| (positive side first): a grasp far out leaves the elbow at its limit after the
    // lift, where the OSC cannot pull the hand back.
    let mut order: Vec<i32> =
        (0..=2 * steps).map(|k| if k % 2 == 1 { (k + 1) / 2 } else { -(k / 2) }).collect();
    let beyond_cm = |i: i32| {
        let p = point_on(v, s, slide * i as f64 / steps as f64);
        (((p[0] - ROBOT_BASE[0]).hypot(p[1] - ROBOT_BASE[1]) - REACH).max(0.0) * 100.0).ceil() as i64
    };
    order.sort_by_key(|&i| beyond_cm(i));
    let mut best = (f64::NEG_INFINITY, centre);
    for &opening in openings {
        for &i in &order {
            let choice = GraspChoice { offset: slide * i as f64 / steps as f64, opening };
            let free = clearance(v, s, choice.offset, opening);
            if free >= 0.0 {
                return choice;
            }
            if free > best.0 {
                best = (free, choice);
            }
        }
    }
    best.1
}

/// The point of stick `s` at offset `u` along its axis (m, world; the centre's height).
pub fn point_on(v: &TaskView, s: usize, u: f64) -> [f64; 3] {
    let a = axis(v, s);
    let c = v.sticks[s].pos;
    [c[0] + u * a[0], c[1] + u * a[1], c[2]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::view::{ObjectGeometry, StickView};

    fn view(sticks: &[([f64; 2], f64)]) -> TaskView {
        TaskView {
            eef_pos: [0.0, 0.0, 1.0],
            eef_mat: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            gripper_width: 0.08,
            sticks: sticks.iter().map(|&(p, yaw)| StickView { pos: [p[0], p[1], 0.8], yaw }).collect(),
            goals: vec![[0.0; 3]; sticks.len()],
            goal_yaws: vec![0.0; sticks.len()],
            geometry: ObjectGeometry {
                resting_z: 0.8,
                diameter: 0.015,
                half_length: 0.0925,
                half_turn_symmetric: true,
                pos_tol: 0.01,
                yaw_tol: 0.1,
            },
        }
    }

    #[test]
    fn a_clear_stick_is_grasped_at_its_centre_and_sliding_off_keeps_it_there() {
        let v = view(&[([0.0, 0.0], 0.0), ([0.0, 0.3], 0.0)]);
        assert_eq!(choose_grasp(&v, 0, 0.06, &[0.08]), GraspChoice { offset: 0.0, opening: 0.08 });
        let crowded = view(&[([0.0, 0.0], 0.0), ([-0.02, 0.05], 0.0)]);
        assert_eq!(choose_grasp(&crowded, 0, 0.0, &[0.08, 0.04]), GraspChoice { offset: 0.0, opening: 0.08 });
    }

    #[test]
    fn a_neighbour_across_one_half_moves_the_grasp_to_the_other_half() {
        // Stick 0 along x at the origin; stick 1 perpendicular to it at x = −1 cm, its end 2.75 cm
        // from stick 0's axis (within the open fingers' reach): the grasp slides 2 cm towards +x.
        let v = view(&[([0.0, 0.0], 0.0), ([-0.01, 0.12], std::f64::consts::FRAC_PI_2)]);
        let u = choose_grasp(&v, 0, 0.06, &[0.08]).offset;
        assert!((u - 0.02).abs() < 1e-12, "{u}");
        assert!(clearance(&v, 0, u, 0.08) >= 0.0);
        assert!(clearance(&v, 0, 0.0, 0.08) < 0.0);
        // The same stick reported with the opposite heading gets the same point.
        let mut flipped = v.clone();
        flipped.sticks[0].yaw = std::f64::consts::PI;
        let w = choose_grasp(&flipped, 0, 0.06, &[0.08]).offset;
        let (p, q) = (point_on(&v, 0, u), point_on(&flipped, 0, w));
        assert!((p[0] - q[0]).abs() < 1e-12 && (p[1] - q[1]).abs() < 1e-12, "{p:?} {q:?}");
    }

    #[test]
    fn a_stick_beyond_reach_is_grasped_on_its_near_half() {
        // A clear stick pointing at the robot's base, its centre 0.77 m out: the grasp slides
        // 5 cm towards the base (to 0.72 m), the nearest point within reach; without slides, or
        // within reach, it stays at the centre.
        let far = ROBOT_BASE[0] + 0.77;
        let v = view(&[([far, 0.0], 0.0), ([far, 0.4], 0.0)]);
        let u = choose_grasp(&v, 0, 0.06, &[0.08]).offset;
        assert!((u + 0.05).abs() < 1e-12, "{u}");
        assert!((point_on(&v, 0, u)[0] - ROBOT_BASE[0] - REACH).abs() < 1e-9);
        assert_eq!(choose_grasp(&v, 0, 0.0, &[0.08]).offset, 0.0);
        let near = view(&[([ROBOT_BASE[0] + 0.6, 0.0], 0.0), ([ROBOT_BASE[0] + 0.6, 0.4], 0.0)]);
        assert_eq!(choose_grasp(&near, 0, 0.06, &[0.08]).offset, 0.0);
    }

    #[test]
    fn a_neighbour_along_the_whole_stick_narrows_the_fingers_instead() {
        // A parallel neighbour 6 cm away: no offset clears fully open fingers (8.6 cm with the
        // margin), fingers opened to 3 cm (5.1 cm) clear it at the centre.
        let v = view(&[([0.0, 0.0], 0.0), ([0.0, 0.06], 0.0)]);
        assert!((-6..=6).all(|i| clearance(&v, 0, i as f64 * 0.01, 0.08) < 0.0));
        assert_eq!(choose_grasp(&v, 0, 0.06, &[0.08, 0.03]), GraspChoice { offset: 0.0, opening: 0.03 });
    }
}
