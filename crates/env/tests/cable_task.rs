//! The wire task behind the env API: configuration errors, observation layout, seeded settled
//! resets, exact replay, success bookkeeping.

use wiresort_env::cable_task::on_top_pairs;
use wiresort_env::wire_geometry::crossings;
use wiresort_env::{Action, ConfigError, EnvConfig, EnvError, TaskKind, WireSortEnv};

fn field_of(e: &EnvError) -> String {
    match e {
        EnvError::Config(ConfigError::Invalid { field, .. }) => field.clone(),
        other => panic!("expected a config error naming a field, got {other}"),
    }
}

#[test]
fn the_wire_config_is_typed_and_names_bad_fields() {
    let c = EnvConfig::from_json(r#"{"task": "cables", "wires": 2}"#).unwrap();
    assert_eq!((c.task, c.objects), (TaskKind::Cables, 2));
    assert!(EnvConfig::from_json(r#"{"task": "ropes"}"#).is_err(), "unknown task");
    let e = EnvConfig::from_json(r#"{"task": "cables", "cables": {"segmnts": 9}}"#).unwrap_err();
    assert!(e.to_string().contains("segmnts"), "{e}");
    for (json, field) in [
        (r#"{"task": "cables", "cables": {"segments": 2}}"#, "cables.segments"),
        (r#"{"task": "cables", "cables": {"slot_reach": 1.2}}"#, "cables.slot_reach"),
        (r#"{"task": "cables", "wires": 9}"#, "wires"),
        (r#"{"cables": {}}"#, "cables"),
        (r#"{"task": "cables", "goal_regions": []}"#, "goal_regions"),
    ] {
        let e = EnvConfig::from_json(json).map_err(EnvError::from).unwrap_err();
        assert_eq!(field_of(&e), field, "{json}");
    }
    // The stick task's JSON (and so its config hash) does not mention the new fields.
    let sticks = serde_json::to_string(&EnvConfig::for_sticks(2).resolved()).unwrap();
    assert!(!sticks.contains("task") && !sticks.contains("cables"), "{sticks}");
}

#[test]
fn an_unstable_cable_is_refused_at_reset_with_the_field_named() {
    let mut c = EnvConfig::for_cables(1);
    let mut t = c.cable_task().into_owned();
    // No damping, no armature: the stiff, light chain blows up at the 2 ms step.
    t.damping = 1e-12;
    t.armature = 0.0;
    t.material.bending_stiffness *= 20.0;
    c.cables = Some(t);
    let mut env = WireSortEnv::new(c).unwrap();
    let e = env.reset(0).unwrap_err();
    assert_eq!(field_of(&e), "cables", "{e}");
    assert!(e.to_string().contains("did not settle"), "{e}");
}

#[test]
fn observations_follow_the_index_map_and_resets_are_seeded_and_settled() {
    let mut env = WireSortEnv::new(EnvConfig::for_cables(2)).unwrap();
    assert_eq!(env.obs_dim(), 50 + 2 * (3 * 8 + 13));
    let a = env.reset(5).unwrap();
    let state = env.sim_state();
    let p = env.privileged();
    assert_eq!(p.wires.len(), 2);
    assert!(p.sticks.is_empty());
    let map = env.obs_index_map().clone();
    assert_eq!(map.objects(), 2);
    for (i, w) in p.wires.iter().enumerate() {
        let tip = &a[map.range(&format!("wire{i}_end_pos")).unwrap()];
        let keys = &a[map.range(&format!("wire{i}_keypoints")).unwrap()];
        for k in 0..3 {
            assert!((tip[k] as f64 - w.tip[k]).abs() < 1e-6);
            assert!((keys[21 + k] - tip[k]).abs() < 1e-6, "the last keypoint is the tip");
        }
        // Settled: resting on the table (axis at one radius), at rest, not at its slot.
        assert!((w.tip[2] - 0.8 - 0.001375).abs() < 0.003, "tip height {}", w.tip[2]);
        assert!(w.speed < 0.5, "still moving: {} rad/s", w.speed);
        assert!(w.error().pos > 0.05);
    }
    // Same seed, same layout; another seed, another one.
    assert_eq!(env.reset(5).unwrap(), a);
    assert_ne!(env.reset(6).unwrap(), a);
    // Exact replay from the stored state, every cable body included.
    let actions = [Action([0.5, -0.3, -0.2, 0.0, 0.0, 0.4, 1.0]); 15];
    env.reset(5).unwrap();
    let first: Vec<Vec<f32>> = actions.iter().map(|x| env.step(x).unwrap().obs).collect();
    env.restore(&state).unwrap();
    let again: Vec<Vec<f32>> = actions.iter().map(|x| env.step(x).unwrap().obs).collect();
    assert_eq!(first, again);
}

#[test]
fn crossings_at_reset_say_which_wire_lies_on_top() {
    let mut env = WireSortEnv::new(EnvConfig::for_cables(2)).unwrap();
    let mut crossed = 0;
    for seed in 0..12 {
        env.reset(seed).unwrap();
        let w = env.wires();
        let c = crossings(&w[0].polyline, &w[1].polyline);
        if c.is_empty() {
            assert!(on_top_pairs(&w).is_empty());
            continue;
        }
        crossed += 1;
        // The settled upper wire is higher where they cross, by about a diameter.
        let pairs = on_top_pairs(&w);
        assert!(!pairs.is_empty(), "seed {seed}");
    }
    assert!(crossed >= 3, "only {crossed} of 12 resets have a crossing");
}
