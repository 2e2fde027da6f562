//! The phase machine in DAgger labelling (`OracleConfig::resync`): where a policy, not the
//! expert, put the hand, the phase follows the state; without resync the events decide alone.

use std::f64::consts::FRAC_PI_2;

use wiresort_env::EnvConfig;
use wiresort_oracle::{ObjectGeometry, ObjectOrder, OracleConfig, Phase, PhaseMachine, TaskView};
use wiresort_sim::mjcf::{STICK_RADIUS, TABLE_TOP_Z};

/// One stick along y at the origin of the table (its goal 30 cm away), the hand at `eef` with
/// its fingers closing along x (across the stick) opened to `width`.
fn view(eef: [f64; 3], width: f64, stick_z: f64) -> TaskView {
    TaskView {
        eef_pos: eef,
        eef_mat: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        gripper_width: width,
        objects: vec![wiresort_oracle::view::ObjectView { pos: [0.0, 0.0, stick_z], yaw: FRAC_PI_2 }],
        goals: vec![[0.3, 0.0, TABLE_TOP_Z + STICK_RADIUS]],
        goal_yaws: vec![FRAC_PI_2],
        geometry: ObjectGeometry::of(&EnvConfig::for_sticks(1)),
        bodies: vec![],
    }
}

fn machine(resync: bool) -> PhaseMachine {
    PhaseMachine::new(OracleConfig { resync, ..OracleConfig::default() }, ObjectOrder::Given(vec![0]), 1)
}

#[test]
fn a_slanted_descent_is_labelled_descend_and_a_grasp_by_the_policy_lift() {
    let rest = TABLE_TOP_Z + STICK_RADIUS;
    let start = view([-0.2, 0.1, rest + 0.2], 0.08, rest);
    // 4 cm above the stick, aligned, never having hovered at 8 cm: the events wait for a hover.
    let low = view([0.0, 0.0, rest + 0.04], 0.08, rest);
    let (mut plain, mut dagger) = (machine(false), machine(true));
    for m in [&mut plain, &mut dagger] {
        assert_eq!(m.update(&start).0, Phase::Approach);
    }
    assert_eq!(plain.update(&low).0, Phase::Approach, "the expert's own machine waits for the hover");
    assert_eq!(dagger.update(&low).0, Phase::Descend);
    // At grasp height, aligned: close.
    let at = view([0.0, 0.0, rest + 0.002], 0.08, rest);
    assert_eq!(machine_after(&start, &at).0, Phase::Grasp);
    // Closed on the stick while the machine thought it was approaching: lift it.
    let closed = view([0.0, 0.01, rest + 0.002], 2.0 * STICK_RADIUS + 0.001, rest);
    assert_eq!(machine_after(&start, &closed).0, Phase::Lift);
    // Fingers shut on nothing beside the stick: not held, approach again.
    let missed = view([0.03, 0.0, rest + 0.002], 0.0, rest);
    let mut m = machine(true);
    m.update(&start);
    m.update(&closed);
    assert_eq!(m.update(&missed).0, Phase::Approach, "lifting nothing, on the table: start over");
    // Unaligned at grasp height (the 200-demo policies' failure): approach, i.e. back up.
    let beside = view([0.03, 0.0, rest + 0.002], 0.08, rest);
    assert_eq!(machine_after(&start, &beside).0, Phase::Approach);
}

/// The label of `then` after a resyncing machine saw `first`.
fn machine_after(first: &TaskView, then: &TaskView) -> (Phase, usize) {
    let mut m = machine(true);
    m.update(first);
    m.update(then)
}

#[test]
fn over_a_solid_comb_a_wire_held_by_its_body_behind_the_end_is_held() {
    // The end along +x, its last segment straight; behind it the body turns towards +y, so a
    // grasp 6 cm back lies 2 cm off the end's line.
    let cfg = EnvConfig::for_cables(3);
    let oracle = OracleConfig::for_env(&cfg);
    let geometry = ObjectGeometry::of(&cfg);
    let z = geometry.resting_z;
    let body = vec![[-0.15, 0.09, z], [-0.11, 0.07, z], [-0.07, 0.045, z], [-0.044, 0.0, z], [0.0, 0.0, z]];
    let view = |grip: [f64; 3]| TaskView {
        eef_pos: grip,
        eef_mat: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        gripper_width: geometry.diameter + 0.001,
        objects: vec![wiresort_oracle::view::ObjectView { pos: [-0.02, 0.0, z], yaw: 0.0 }],
        goals: vec![[0.3, 0.0, z]],
        goal_yaws: vec![0.0],
        geometry,
        bodies: vec![body.clone()],
    };
    let m = PhaseMachine::new(oracle.clone(), ObjectOrder::Given(vec![0]), 1);
    let at = |arc: f64| {
        let (p, _) = wiresort_oracle::grasp_point::body_point(&body, arc).unwrap();
        view([p[0], p[1], p[2] + oracle.grasp_height])
    };
    assert!(m.holding(&at(0.02), 0), "the usual grasp");
    let behind = at(0.08);
    assert!(behind.eef_pos[1] > 0.015, "off the end's line: {:?}", behind.eef_pos);
    assert!(m.holding(&behind, 0), "on the body, within the grasp's slide");
    assert!(!m.holding(&at(0.13), 0), "beyond the slide");
    let mut open = at(0.08);
    open.gripper_width = 0.016;
    assert!(!m.holding(&open, 0), "fingers open");
}
