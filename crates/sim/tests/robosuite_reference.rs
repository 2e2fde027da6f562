//! Replays the recorded robosuite 1.5.2 `Lift`/OSC_POSE trajectories (`tests/data/robosuite-lift-osc`,
//! copied from the project's shared reference folder) and checks that our arm follows them:
//! at most 1 cm grip-site position error and 0.05 rad hand orientation error over 100 steps.

use std::path::PathBuf;

use wiresort_sim::rotation::{quat_to_matrix, rotation_angle_between};
use wiresort_sim::{Physics, compile_scene};

fn read_csv(path: &PathBuf) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').map(|v| v.trim().parse().unwrap()).collect())
        .collect()
}

/// (max position error m, max orientation error rad, max finger error m) over the sequence.
fn replay(name: &str) -> (f64, f64, f64) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/robosuite-lift-osc");
    let actions = read_csv(&dir.join(format!("{name}.actions.csv")));
    let reference = read_csv(&dir.join(format!("{name}.robosuite.csv")));
    assert_eq!(actions.len() + 1, reference.len());
    let mut p = Physics::new(compile_scene(1).unwrap()).unwrap();
    let (mut pos_err, mut ori_err, mut finger_err) = (0.0f64, 0.0f64, 0.0f64);
    for (k, row) in reference.iter().enumerate() {
        if k > 0 {
            let a = &actions[k - 1];
            p.control_step(&[a[0], a[1], a[2], a[3], a[4], a[5]], a[6]).unwrap();
        }
        let e = p.eef_pos();
        let d = ((e[0] - row[0]).powi(2) + (e[1] - row[1]).powi(2) + (e[2] - row[2]).powi(2)).sqrt();
        pos_err = pos_err.max(d);
        // robosuite reports (x, y, z, w); ours is (w, x, y, z).
        let theirs = quat_to_matrix(&[row[6], row[3], row[4], row[5]]);
        let ours = quat_to_matrix(&p.hand_quat());
        ori_err = ori_err.max(rotation_angle_between(&theirs, &ours));
        let (f, _) = p.fingers();
        finger_err = finger_err.max((f[0] - row[14]).abs()).max((f[1] - row[15]).abs());
    }
    eprintln!("{name}: max |Δp| {pos_err:.2e} m, max |Δθ| {ori_err:.2e} rad, max finger {finger_err:.2e} m");
    (pos_err, ori_err, finger_err)
}

fn check(name: &str) {
    let (p, o, f) = replay(name);
    // The issue asks for 1 cm and 0.05 rad; we match to micrometres, so guard much tighter.
    assert!(p <= 1e-3, "{name}: position error {p} m > 1 mm");
    assert!(o <= 5e-3, "{name}: orientation error {o} rad > 0.005");
    assert!(f <= 0.002, "{name}: finger error {f} m > 2 mm");
}

#[test]
fn sine_x() {
    check("sine_x");
}

#[test]
fn sine_y() {
    check("sine_y");
}

#[test]
fn sine_z() {
    check("sine_z");
}

#[test]
fn sine_yaw() {
    check("sine_yaw");
}

#[test]
fn sine_roll_pitch() {
    check("sine_roll_pitch");
}

#[test]
fn random_walk_grip() {
    check("random_walk_grip");
}
