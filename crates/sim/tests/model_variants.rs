//! Every scene variant compiles, and 1,000 physics steps with the controller holding the home
//! pose raise no MuJoCo warning and produce no NaN (Menagerie-style model test).

use wiresort_sim::mjcf::{MAX_STICKS, STICK_RADIUS, TABLE_TOP_Z};
use wiresort_sim::rotation::yaw_quat;
use wiresort_sim::{HOME_QPOS, Physics, Pose, SUBSTEPS, compile_scene};

#[test]
fn every_variant_compiles_and_steps_cleanly() {
    for n in 1..=MAX_STICKS {
        let model = compile_scene(n).unwrap_or_else(|e| panic!("{n} sticks: {e}"));
        let mut p = Physics::new(model).unwrap();
        assert_eq!(p.sticks(), n);
        let z = TABLE_TOP_Z + STICK_RADIUS;
        let sticks: Vec<Pose> = (0..n)
            .map(|i| Pose {
                pos: [0.0, -0.3 + 0.6 * (i as f64 + 0.5) / n as f64, z],
                quat: yaw_quat(0.05 * i as f64),
            })
            .collect();
        p.reset(HOME_QPOS, &sticks, &sticks);
        // 1,000 physics steps = 40 control steps of 25 substeps.
        for _ in 0..1000 / SUBSTEPS {
            p.control_step(&[0.0; 6], 0.0).unwrap_or_else(|e| panic!("{n} sticks: {e}"));
        }
        for (i, s) in sticks.iter().enumerate() {
            let now = p.stick_pose(i);
            assert!(now.pos.iter().chain(&now.quat).all(|v| v.is_finite()));
            // Resting sticks stay put on the table (no explosion, no sinking).
            assert!((now.pos[2] - z).abs() < 1e-3, "{n} sticks: stick {i} z = {}", now.pos[2]);
            let moved = ((now.pos[0] - s.pos[0]).powi(2) + (now.pos[1] - s.pos[1]).powi(2)).sqrt();
            assert!(moved < 1e-3, "{n} sticks: stick {i} slid {moved} m: {:?} -> {:?}", s.pos, now.pos);
        }
    }
}

#[test]
fn bad_stick_counts_are_errors() {
    assert!(compile_scene(0).is_err());
    assert!(compile_scene(MAX_STICKS + 1).is_err());
}

#[test]
fn divergence_is_reported_not_hidden() {
    let mut p = Physics::new(compile_scene(1).unwrap()).unwrap();
    let mut state = p.state();
    // Corrupt the first arm joint velocity (after time and qpos in mjSTATE_INTEGRATION order).
    let nq = p.model().ffi().nq as usize;
    state[1 + nq] = f64::NAN;
    p.set_state(&state).unwrap();
    let err = p.control_step(&[0.0; 6], 0.0).unwrap_err();
    assert!(err.reason.contains("BADQ") || err.reason.contains("non-finite"), "{err}");
}

#[test]
fn state_round_trip_replays_exactly() {
    let mut a = Physics::new(compile_scene(2).unwrap()).unwrap();
    for k in 0..5 {
        a.control_step(&[0.5, -0.2, 0.1, 0.0, 0.0, 0.3], if k < 3 { 1.0 } else { -1.0 }).unwrap();
    }
    let saved = a.state();
    let mut b = Physics::new(compile_scene(2).unwrap()).unwrap();
    b.set_state(&saved).unwrap();
    for _ in 0..5 {
        a.control_step(&[-0.3, 0.2, 0.0, 0.1, 0.0, -0.2], 1.0).unwrap();
        b.control_step(&[-0.3, 0.2, 0.0, 0.1, 0.0, -0.2], 1.0).unwrap();
    }
    assert_eq!(a.state(), b.state(), "replay from a saved state is bit-identical");
    assert!(b.set_state(&saved[1..]).is_err());
}
