//! Where along a stick the expert grasps it: at the centre, or slid along the stick's axis until
//! the open fingers come down clear of the other sticks.
//!
//! With three or more sticks on the table a neighbour often lies within the open fingers' reach
//! of a stick's centre (6.6 cm to either side across the stick); the fingers then land on it, the
//! descent stalls, and the grasp fails or drags the neighbour off its goal (measured: every expert
//! failure at N = 3 with the study's centre grasp). Sliding the grasp a few centimetres along the
//! stick clears the neighbour in most of those layouts.

use wiresort_env::TaskKind;
use wiresort_env::cable_layout::GRASP_FROM_TIP;
use wiresort_sim::cable_scene::{TOOTH_BACK, TOOTH_HALF_LENGTH, TOOTH_HALF_WIDTH, teeth_middles};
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
/// Where along a wire (m from the usual grasp point, + towards the tip) its grasp may slide, in
/// the order tried. The first four lie on the chain's last 4.4 cm segment, straight from 4.4 cm
/// before the tip to the tip, and hold the end as rigidly as the usual point; +8 mm leaves the
/// pads 1.2 cm of wire before the tip. The rest lie on the body behind it ([`grasp_pose`]): an
/// end dragged among the teeth (a neighbour's carry pulls a seated wire back by 1–5 cm, or drags
/// a loose end across the comb) is reached only behind them, and carried by its body
/// (docs/studies/wire_expert.md, "A faster expert, grasps behind the teeth").
const WIRE_OFFSETS: [f64; 10] = [0.0, -0.01, 0.008, -0.02, -0.03, -0.04, -0.05, -0.06, -0.07, -0.08];
/// Angles (rad) the fingers may close at off square across a wire, in the order tried, where no
/// square grasp of [`WIRE_OFFSETS`] clears the teeth: an end lying diagonally across the band of
/// teeth is square to it nowhere clear of them, but the fingers turned towards the lanes fit
/// between two slots' teeth. The pads still close on the wire (it lies in their plane at any
/// angle); the carry turns the end, whatever the angle, to its slot's heading.
const WIRE_SKEWS: [f64; 8] = [0.3, -0.3, 0.6, -0.6, 0.9, -0.9, 1.2, -1.2];
/// Free space (m) kept between the fingers' footprint and a comb tooth: the fingers come down
/// 1 cm in front of the teeth at the usual grasp point of a seated wire, so the sticks' margin
/// would never clear them.
const TOOTH_MARGIN: f64 = 0.003;
/// Intervals of the points sampled along a tooth's 2 cm (4 mm apart).
const TOOTH_SAMPLES: usize = 5;

/// Horizontal distance (m) from the rectangle of half-sizes `half_along` (along the unit vector
/// `a`) × `half_across` (along `n`, `a` turned a quarter) centred at the origin to the point `d`.
fn outside_footprint(d: [f64; 2], a: [f64; 2], n: [f64; 2], half_along: f64, half_across: f64) -> f64 {
    let dx = ((d[0] * a[0] + d[1] * a[1]).abs() - half_along).max(0.0);
    let dy = ((d[0] * n[0] + d[1] * n[1]).abs() - half_across).max(0.0);
    (dx * dx + dy * dy).sqrt()
}

/// +1 where [`axis`] points along wire (or stick) `s`'s heading, towards a wire's tip; −1 where
/// it points the other way.
fn towards_tip(v: &TaskView, s: usize) -> f64 {
    let a = axis(v, s);
    let (sin, cos) = v.objects[s].yaw.sin_cos();
    if a[0] * cos + a[1] * sin >= 0.0 { 1.0 } else { -1.0 }
}

/// Unit vector along stick `s`'s axis, oriented so that the same stick gives the same vector
/// whichever of its two headings (modulo π) a view reports.
pub(crate) fn axis(v: &TaskView, s: usize) -> [f64; 2] {
    let (sin, cos) = v.objects[s].yaw.sin_cos();
    if cos > 1e-9 || (cos.abs() <= 1e-9 && sin > 0.0) { [cos, sin] } else { [-cos, -sin] }
}

/// Distance (m) between the open fingers' footprint when grasping stick `s` at offset `u` along
/// its axis and the nearest other stick's surface (negative: they overlap). The footprint is the
/// rectangle the two fingers and the gap between them cover, grown by [`MARGIN`].
fn clearance(v: &TaskView, s: usize, u: f64, opening: f64) -> f64 {
    let a = axis(v, s);
    let n = [-a[1], a[0]];
    let c = v.objects[s].pos;
    let g = [c[0] + u * a[0], c[1] + u * a[1]];
    let half_along = FINGER_HALF_WIDTH + MARGIN;
    let half_across = opening.min(MAX_OPENING) / 2.0 + FINGER_OUTSIDE + MARGIN;
    let radius = v.geometry.diameter / 2.0;
    let half_len = v.geometry.half_length;
    let mut best = f64::INFINITY;
    for (j, other) in v.objects.iter().enumerate() {
        if j == s {
            continue;
        }
        let (sin, cos) = other.yaw.sin_cos();
        for k in 0..SAMPLES {
            let t = half_len * (2.0 * k as f64 / (SAMPLES - 1) as f64 - 1.0);
            let p = [other.pos[0] + t * cos - g[0], other.pos[1] + t * sin - g[1]];
            best = best.min(outside_footprint(p, a, n, half_along, half_across) - radius);
        }
    }
    best
}

/// Distance (m) between the open fingers' footprint when grasping wire `s` at offset `u` along
/// its axis, the fingers closing `skew` (rad) off square across it, and the nearest tooth of a
/// solid comb (negative: they overlap; infinite without teeth): the footprint of [`clearance`],
/// grown by [`TOOTH_MARGIN`]. Other wires do not count: the fingers push a wire aside where a
/// tooth stops them (and in a crowd of ends no point of a wire's last segment clears the 8.8
/// cm-wide footprint of [`clearance`]; docs/studies/wire_expert.md).
fn tooth_clearance(v: &TaskView, s: usize, u: f64, skew: f64, opening: f64) -> f64 {
    let (g, yaw) = grasp_pose(v, s, u);
    footprint_tooth_clearance(v, g, [(yaw + skew).cos(), (yaw + skew).sin()], opening)
}

/// [`tooth_clearance`] of the footprint of fingers closing across the unit direction `a` at the
/// point `g`.
fn footprint_tooth_clearance(v: &TaskView, g: [f64; 3], a: [f64; 2], opening: f64) -> f64 {
    if !v.geometry.solid_teeth {
        return f64::INFINITY;
    }
    let n = [-a[1], a[0]];
    let half_along = FINGER_HALF_WIDTH + TOOTH_MARGIN;
    let half_across = opening.min(MAX_OPENING) / 2.0 + FINGER_OUTSIDE + TOOTH_MARGIN;
    let mut best = f64::INFINITY;
    for (goal, &yaw) in v.goals.iter().zip(&v.goal_yaws) {
        let (sin, cos) = yaw.sin_cos();
        // The goal is the grasp point's, GRASP_FROM_TIP before the end's place.
        let back = TOOTH_BACK - GRASP_FROM_TIP;
        for c in teeth_middles([goal[0], goal[1]], back, yaw, v.geometry.diameter / 2.0) {
            // The tooth's centre line, sampled every 4 mm.
            for i in 0..=TOOTH_SAMPLES {
                let t = TOOTH_HALF_LENGTH * (2.0 * i as f64 / TOOTH_SAMPLES as f64 - 1.0);
                let d = [c[0] + t * cos - g[0], c[1] + t * sin - g[1]];
                best = best.min(outside_footprint(d, a, n, half_along, half_across) - TOOTH_HALF_WIDTH);
            }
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
    /// Angle (rad) the fingers close at off square across the object's axis there (0: square;
    /// only a wire among the teeth of a solid comb is grasped at a slant, [`WIRE_SKEWS`]).
    pub skew: f64,
}

/// The grasp of stick `s`: at the centre, fingers as wide as `openings[0]`, when `slide` is 0;
/// else the first opening of `openings` (widest first) for which some offset within ±`slide` (in
/// steps of 1 cm; those within [`REACH`] of the robot's base first, then by how far beyond it;
/// then the smallest first, positive side first) keeps the footprint clear of every other stick;
/// if none does, the choice with the most clearance.
pub fn choose_grasp(v: &TaskView, s: usize, slide: f64, openings: &[f64]) -> GraspChoice {
    let first = openings.first().copied().unwrap_or(MAX_OPENING);
    let centre = GraspChoice { offset: 0.0, opening: first, skew: 0.0 };
    if slide <= 0.0 || v.objects.len() < 2 {
        return centre;
    }
    if v.geometry.task == TaskKind::Cables {
        return choose_wire_grasp(v, s, slide, openings);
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
            let choice = GraspChoice { offset: slide * i as f64 / steps as f64, opening, skew: 0.0 };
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

/// The grasp of wire `s`: the first of [`WIRE_OFFSETS`] within ±`slide` (for each opening of
/// `openings`, widest first) whose footprint clears the comb's teeth, fingers square across the
/// wire; failing that, the same with the fingers at each slant of [`WIRE_SKEWS`] in turn; else
/// the square one on the end's last segment with the most clearance. A point behind the end is
/// taken only where, besides, no other wire lies between the fingers: there they would lift the
/// wire by its body, and a second wire with it.
fn choose_wire_grasp(v: &TaskView, s: usize, slide: f64, openings: &[f64]) -> GraspChoice {
    // `axis` orients a wire's heading as it does a stick's: the sign turns "towards the tip"
    // into an offset along it.
    let towards_tip = towards_tip(v, s);
    let mut best: Option<(f64, GraspChoice)> = None;
    for skew in std::iter::once(0.0).chain(WIRE_SKEWS) {
        for &opening in openings {
            for u in WIRE_OFFSETS.into_iter().filter(|u| u.abs() <= slide + 1e-12) {
                let choice = GraspChoice { offset: towards_tip * u, opening, skew };
                let free = tooth_clearance(v, s, choice.offset, skew, opening);
                let on_end = u.abs() <= GRASP_FROM_TIP + 1e-12;
                let gap_free = || other_wires_clearance(v, s, choice.offset, skew, opening) >= 0.0;
                if free >= 0.0 && (on_end || gap_free()) {
                    return choice;
                }
                if skew == 0.0 && on_end && best.is_none_or(|(f, _)| free > f) {
                    best = Some((free, choice));
                }
            }
        }
    }
    best.map_or(
        GraspChoice { offset: 0.0, opening: openings.first().copied().unwrap_or(MAX_OPENING), skew: 0.0 },
        |(_, c)| c,
    )
}

/// Distance (m) between the gap of the open fingers when grasping wire `s` at offset `u`, `skew`
/// off square (where they would close on a wire too; one under a finger is pushed aside) and the
/// nearest other wire's surface (negative: they overlap), each wire's centre line
/// ([`TaskView::bodies`]) sampled every 5 mm; infinite without centre lines.
fn other_wires_clearance(v: &TaskView, s: usize, u: f64, skew: f64, opening: f64) -> f64 {
    let (g, yaw) = grasp_pose(v, s, u);
    let (a, radius) = ([(yaw + skew).cos(), (yaw + skew).sin()], v.geometry.diameter / 2.0);
    let n = [-a[1], a[0]];
    let half_along = FINGER_HALF_WIDTH;
    let half_across = opening.min(MAX_OPENING) / 2.0;
    let mut best = f64::INFINITY;
    for body in v.bodies.iter().enumerate().filter(|&(j, _)| j != s).map(|(_, b)| b) {
        for pair in body.windows(2) {
            let (p, q) = (pair[0], pair[1]);
            let samples = (((q[0] - p[0]).hypot(q[1] - p[1])) / 0.005).ceil().max(1.0) as usize;
            for k in 0..=samples {
                let t = k as f64 / samples as f64;
                let d = [p[0] + t * (q[0] - p[0]) - g[0], p[1] + t * (q[1] - p[1]) - g[1]];
                best = best.min(outside_footprint(d, a, n, half_along, half_across) - radius);
            }
        }
    }
    best
}

/// The point `arc` (m) before the tip along the centre line `body` (points towards the tip, the
/// tip last), and the line's heading there, towards the tip (rad); `None` if the line is
/// shorter.
pub fn body_point(body: &[[f64; 3]], arc: f64) -> Option<([f64; 3], f64)> {
    let mut left = arc;
    for pair in body.windows(2).rev() {
        let (p, q) = (pair[0], pair[1]);
        let d = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if len > 1e-9 && left <= len {
            let t = left / len;
            return Some(([q[0] - t * d[0], q[1] - t * d[1], q[2] - t * d[2]], d[1].atan2(d[0])));
        }
        left -= len;
    }
    None
}

/// Where the fingers close on object `s` at offset `u` along its axis (m, world; the axis'
/// height) and the object's heading there (rad). A stick's axis and heading, or a wire end's
/// straight last segment; behind that segment, the point `GRASP_FROM_TIP - u` before the tip
/// on the wire's centre line ([`TaskView::bodies`]; its heading there, towards the tip), where
/// the view has one.
pub fn grasp_pose(v: &TaskView, s: usize, u: f64) -> ([f64; 3], f64) {
    let line = (point_on(v, s, u), v.objects[s].yaw);
    let body = match v.bodies.get(s) {
        Some(b) if b.len() >= 2 && v.geometry.task == TaskKind::Cables => b,
        _ => return line,
    };
    // `axis` may point either way along the end: the offset towards the tip.
    let tipward = towards_tip(v, s) * u;
    let (p, q) = (body[body.len() - 2], body[body.len() - 1]);
    let last = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt();
    if tipward >= GRASP_FROM_TIP - last - 1e-9 {
        return line;
    }
    body_point(body, GRASP_FROM_TIP - tipward).unwrap_or(line)
}

/// The point of stick `s` at offset `u` along its axis (m, world; the centre's height).
pub fn point_on(v: &TaskView, s: usize, u: f64) -> [f64; 3] {
    let a = axis(v, s);
    let c = v.objects[s].pos;
    [c[0] + u * a[0], c[1] + u * a[1], c[2]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::view::{ObjectGeometry, ObjectView};
    use std::f64::consts::FRAC_PI_2;

    fn view(sticks: &[([f64; 2], f64)]) -> TaskView {
        TaskView {
            eef_pos: [0.0, 0.0, 1.0],
            eef_mat: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            gripper_width: 0.08,
            objects: sticks.iter().map(|&(p, yaw)| ObjectView { pos: [p[0], p[1], 0.8], yaw }).collect(),
            goals: vec![[0.0; 3]; sticks.len()],
            goal_yaws: vec![0.0; sticks.len()],
            geometry: ObjectGeometry {
                task: TaskKind::Sticks,
                resting_z: 0.8,
                diameter: 0.015,
                half_length: 0.0925,
                half_turn_symmetric: true,
                pos_tol: 0.01,
                yaw_tol: 0.1,
                solid_teeth: false,
            },
            bodies: vec![],
        }
    }

    #[test]
    fn a_clear_stick_is_grasped_at_its_centre_and_sliding_off_keeps_it_there() {
        let v = view(&[([0.0, 0.0], 0.0), ([0.0, 0.3], 0.0)]);
        assert_eq!(choose_grasp(&v, 0, 0.06, &[0.08]), GraspChoice { offset: 0.0, opening: 0.08, skew: 0.0 });
        let crowded = view(&[([0.0, 0.0], 0.0), ([-0.02, 0.05], 0.0)]);
        assert_eq!(
            choose_grasp(&crowded, 0, 0.0, &[0.08, 0.04]),
            GraspChoice { offset: 0.0, opening: 0.08, skew: 0.0 }
        );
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
        flipped.objects[0].yaw = std::f64::consts::PI;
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
    fn a_wire_grasp_slides_along_its_end_segment_off_the_comb_teeth() {
        // Wire 0 heading +x (towards its tip), pulled back by `short` from its place at the
        // origin: its own slot's teeth (2–4 cm behind the place) come under the footprint.
        let wire = |short: f64, yaw: f64| {
            let mut v = view(&[([-short * yaw.cos(), -short * yaw.sin()], yaw), ([0.0, 0.3], 0.0)]);
            v.geometry.half_length = 0.0;
            v.geometry.task = TaskKind::Cables;
            v.geometry.diameter = 0.0016;
            v.geometry.solid_teeth = true;
            v.goals = vec![[0.0, 0.0, 0.8], [0.0, 0.3, 0.8]];
            v.goal_yaws = vec![yaw, 0.0];
            v
        };
        let at_place = wire(0.0, 0.0);
        assert!(
            tooth_clearance(&at_place, 0, 0.0, 0.0, 0.016) >= 0.0,
            "the usual grasp of a seated wire clears them"
        );
        assert_eq!(choose_grasp(&at_place, 0, 0.02, &[0.016]).offset, 0.0);
        let pulled = wire(0.012, 0.0);
        assert!(tooth_clearance(&pulled, 0, 0.0, 0.0, 0.016) < 0.0);
        assert_eq!(
            choose_grasp(&pulled, 0, 0.02, &[0.016]).offset,
            0.008,
            "8 mm towards the tip clears them"
        );
        // Heading −x: "towards the tip" is the other way along the axis, the same point.
        let flipped = wire(0.012, std::f64::consts::PI);
        let u = choose_grasp(&flipped, 0, 0.02, &[0.016]).offset;
        let (p, q) = (point_on(&flipped, 0, u), point_on(&pulled, 0, 0.008));
        assert!((p[0] + q[0]).abs() < 1e-12 && (p[1] + q[1]).abs() < 1e-12, "{p:?} {q:?}");
        // Pulled back 1.3 cm, no point of the last segment clears them: the one with the most
        // clearance (0.5 mm short) ...
        let deep = wire(0.013, 0.0);
        let on_segment = WIRE_OFFSETS.iter().filter(|u| u.abs() <= 0.02);
        assert!(on_segment.clone().all(|&u| tooth_clearance(&deep, 0, u, 0.0, 0.016) < 0.0));
        assert_eq!(choose_grasp(&deep, 0, 0.02, &[0.016]).offset, 0.008);
        // ... unless the grasp may go behind the teeth (here, without a centre line, on the end's
        // line): 5 cm back.
        assert!(tooth_clearance(&deep, 0, -0.04, 0.0, 0.016) < 0.0);
        assert_eq!(choose_grasp(&deep, 0, 0.05, &[0.016]).offset, -0.05);
        // Pulled back 3 cm: 3 cm back is behind them already.
        assert_eq!(choose_grasp(&wire(0.03, 0.0), 0, 0.05, &[0.016]).offset, -0.03);
        // Without slides or without teeth, the usual grasp point.
        assert_eq!(choose_grasp(&pulled, 0, 0.0, &[0.016]).offset, 0.0);
        let mut drawn = wire(0.012, 0.0);
        drawn.geometry.solid_teeth = false;
        assert_eq!(choose_grasp(&drawn, 0, 0.02, &[0.016]).offset, 0.0);
    }

    #[test]
    fn body_point_walks_back_from_the_tip_along_the_centre_line() {
        let body = [[-0.1, 0.0, 0.8], [0.0, 0.0, 0.8], [0.0, 0.05, 0.8]];
        let (p, yaw) = body_point(&body, 0.0).unwrap();
        assert!((p[1] - 0.05).abs() < 1e-12 && (yaw - FRAC_PI_2).abs() < 1e-12);
        let (p, yaw) = body_point(&body, 0.08).unwrap();
        assert!((p[0] + 0.03).abs() < 1e-12 && p[1].abs() < 1e-12 && yaw.abs() < 1e-12, "{p:?} {yaw}");
        assert!(body_point(&body, 0.16).is_none(), "beyond the clamp end");
    }

    #[test]
    fn an_end_lying_across_the_teeth_is_grasped_on_its_body_behind_them_clear_of_other_wires() {
        // Wire 0's place at the origin, heading +x: its teeth lie 2–4 cm behind its grasp goal
        // (the origin). Its end crosses them at 0.6 rad, its grasp point 3 cm back; behind the
        // last segment the body runs straight along −x.
        let end_yaw: f64 = 0.6;
        let grasp = [-0.03, 0.0];
        let dir = [end_yaw.cos(), end_yaw.sin()];
        let tip = [grasp[0] + GRASP_FROM_TIP * dir[0], grasp[1] + GRASP_FROM_TIP * dir[1], 0.8];
        let joint = [tip[0] - 0.044 * dir[0], tip[1] - 0.044 * dir[1], 0.8];
        let mut body: Vec<[f64; 3]> =
            (1..=5).rev().map(|k| [joint[0] - 0.044 * k as f64, joint[1], 0.8]).collect();
        body.extend([joint, tip]);
        let mut v = view(&[(grasp, end_yaw), ([0.0, 0.3], 0.0)]);
        v.geometry.half_length = 0.0;
        v.geometry.task = TaskKind::Cables;
        v.geometry.diameter = 0.0028;
        v.geometry.solid_teeth = true;
        v.goals = vec![[0.0, 0.0, 0.8], [0.0, 0.3, 0.8]];
        v.goal_yaws = vec![0.0, 0.0];
        v.bodies = vec![body.clone(), vec![[-0.2, 0.3, 0.8], [0.0, 0.3, 0.8]]];
        let on_end = WIRE_OFFSETS.iter().filter(|u| u.abs() <= GRASP_FROM_TIP);
        assert!(
            on_end.clone().all(|&u| tooth_clearance(&v, 0, u, 0.0, 0.016) < 0.0),
            "the end is among the teeth"
        );
        let c = choose_grasp(&v, 0, 0.08, &[0.016]);
        assert!(tooth_clearance(&v, 0, c.offset, 0.0, 0.016) >= 0.0, "{c:?}");
        let (p, yaw) = grasp_pose(&v, 0, c.offset);
        assert!((p[1] - joint[1]).abs() < 1e-9 && p[0] < joint[0], "on the straight body: {p:?}");
        assert!(yaw.abs() < 1e-9, "the fingers close across the body there: {yaw}");
        // Another wire through the gap between the fingers at that point: the next point clear
        // of it and of the teeth.
        v.bodies[1] = vec![[p[0], -0.2, 0.8], [p[0], 0.2, 0.8]];
        let d = choose_grasp(&v, 0, 0.08, &[0.016]);
        assert!(d.offset < c.offset, "{d:?} after {c:?}");
        assert!(
            other_wires_clearance(&v, 0, d.offset, 0.0, 0.016) >= 0.0
                && tooth_clearance(&v, 0, d.offset, 0.0, 0.016) >= 0.0
        );
        // With slides no longer than the end's, nothing behind it is tried.
        assert!(choose_grasp(&v, 0, 0.02, &[0.016]).offset.abs() <= GRASP_FROM_TIP);
    }

    #[test]
    fn an_end_lying_diagonally_across_the_band_of_teeth_is_grasped_with_the_fingers_turned_to_the_lanes() {
        // Slots at y = 0 and ±5 cm, all heading +x: their teeth lie 2–4 cm behind the grasp goals
        // (x = 0), 7.8 mm to either side of each slot. Wire 0's end lies diagonally across that
        // band, its grasp point midway between two slots (y = 2.5 cm), heading π/2 − 0.6.
        let yaw = FRAC_PI_2 - 0.6;
        let mut v = view(&[([-0.03, 0.025], yaw), ([0.0, 0.3], 0.0), ([0.0, -0.3], 0.0)]);
        v.geometry.half_length = 0.0;
        v.geometry.task = TaskKind::Cables;
        v.geometry.diameter = 0.0016;
        v.geometry.solid_teeth = true;
        v.goals = vec![[0.0, 0.0, 0.8], [0.0, 0.05, 0.8], [0.0, -0.05, 0.8]];
        v.goal_yaws = vec![0.0; 3];
        let on_end = WIRE_OFFSETS.iter().filter(|u| u.abs() <= GRASP_FROM_TIP);
        assert!(
            on_end.clone().all(|&u| tooth_clearance(&v, 0, u, 0.0, 0.016) < 0.0),
            "square across the wire, the fingers land on teeth everywhere along its end"
        );
        // Turned 0.6 rad, the fingers close along the lanes: the footprint's narrow side fits
        // between the two slots' teeth.
        let c = choose_grasp(&v, 0, 0.02, &[0.016]);
        assert!(c.skew != 0.0 && c.offset.abs() <= GRASP_FROM_TIP, "{c:?}");
        assert!(tooth_clearance(&v, 0, c.offset, c.skew, 0.016) >= 0.0, "{c:?}");
        assert!(tooth_clearance(&v, 0, 0.0, 0.6, 0.016) >= 0.0);
        // Without teeth (a drawn comb) the fingers stay square.
        v.geometry.solid_teeth = false;
        assert_eq!(choose_grasp(&v, 0, 0.02, &[0.016]).skew, 0.0);
    }

    #[test]
    fn a_neighbour_along_the_whole_stick_narrows_the_fingers_instead() {
        // A parallel neighbour 6 cm away: no offset clears fully open fingers (8.6 cm with the
        // margin), fingers opened to 3 cm (5.1 cm) clear it at the centre.
        let v = view(&[([0.0, 0.0], 0.0), ([0.0, 0.06], 0.0)]);
        assert!((-6..=6).all(|i| clearance(&v, 0, i as f64 * 0.01, 0.08) < 0.0));
        assert_eq!(
            choose_grasp(&v, 0, 0.06, &[0.08, 0.03]),
            GraspChoice { offset: 0.0, opening: 0.03, skew: 0.0 }
        );
    }
}
