//! Step responses of the OSC_POSE controller from the noise-free home posture, against the values
//! robosuite 1.5.2 gives (in the brackets).

use wiresort_sim::rotation::{mat_from_row_major, rotation_angle_between};
use wiresort_sim::{HOME_QPOS, Physics, compile_scene};

fn physics() -> Physics {
    Physics::new(compile_scene(1).unwrap()).unwrap()
}

#[test]
fn reset_puts_the_grip_site_where_robosuite_has_it() {
    let p = physics();
    let e = p.eef_pos();
    let want = [-0.102768, 0.0, 1.011044];
    for k in 0..3 {
        assert!((e[k] - want[k]).abs() < 1e-4, "eef {e:?} vs robosuite {want:?}");
    }
    let (f, _) = p.fingers();
    assert!((f[0] - 0.020833).abs() < 1e-9 && (f[1] + 0.020833).abs() < 1e-9);
}

#[test]
fn plus_x_for_ten_steps_moves_about_eleven_centimetres() {
    let mut p = physics();
    let start = p.eef_pos();
    for _ in 0..10 {
        p.control_step(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0.0).unwrap();
    }
    let end = p.eef_pos();
    let (dx, dy, dz) = (end[0] - start[0], end[1] - start[1], end[2] - start[2]);
    eprintln!("dx {dx:.4} dy {dy:.5} dz {dz:.5} (robosuite: 0.111, 0, -0.0097)");
    assert!((0.10..=0.12).contains(&dx), "dx = {dx}");
    assert!(dy.abs() < 0.002, "dy = {dy}");
    assert!(dz.abs() < 0.015, "dz = {dz}");
}

#[test]
fn plus_yaw_for_five_steps_turns_the_hand_about_a_quarter_radian() {
    let mut p = physics();
    let r0 = mat_from_row_major(&p.eef_site_mat());
    for _ in 0..5 {
        p.control_step(&[0.0, 0.0, 0.0, 0.0, 0.0, 1.0], 0.0).unwrap();
    }
    let r1 = mat_from_row_major(&p.eef_site_mat());
    let rel = r1 * r0.transpose();
    let yaw = rel[(1, 0)].atan2(rel[(0, 0)]);
    let total = rotation_angle_between(&r0, &r1);
    eprintln!("yaw {yaw:.4} total {total:.4} (robosuite: 0.265)");
    assert!((0.22..=0.31).contains(&yaw), "yaw = {yaw}");
    assert!((total - yaw).abs() < 0.02, "rotation is about world z: {total} vs {yaw}");
}

#[test]
fn gripper_closes_within_eight_to_twelve_steps() {
    let mut p = physics();
    let mut closed_at = None;
    for step in 1..=20 {
        p.control_step(&[0.0; 6], 1.0).unwrap();
        let (f, _) = p.fingers();
        if closed_at.is_none() && f[0] < 0.002 && -f[1] < 0.002 {
            closed_at = Some(step);
        }
    }
    eprintln!("closed at {closed_at:?} (robosuite: 8)");
    let s = closed_at.expect("fingers never closed");
    assert!((8..=12).contains(&s), "closed after {s} steps");
}

#[test]
fn zero_action_holds_the_hand_still() {
    let mut p = physics();
    let start = p.eef_pos();
    let mut worst: f64 = 0.0;
    for _ in 0..100 {
        p.control_step(&[0.0; 6], 0.0).unwrap();
        let e = p.eef_pos();
        let d = ((e[0] - start[0]).powi(2) + (e[1] - start[1]).powi(2) + (e[2] - start[2]).powi(2)).sqrt();
        worst = worst.max(d);
    }
    eprintln!("max drift {worst:.6} m");
    assert!(worst < 1e-3, "hand drifted {worst} m");
    let (q, _, _) = p.arm_joints();
    for (a, b) in q.iter().zip(HOME_QPOS) {
        assert!((a - b).abs() < 0.01, "posture drifted: {q:?}");
    }
}
