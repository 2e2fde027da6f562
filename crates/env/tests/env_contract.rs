//! Contract tests of the environment API: layout, determinism, VecEnv equivalence, bad input.

use wiresort_env::{Action, EnvConfig, EnvError, InitRegion, Rect, Rng, VecEnv, WireSortEnv, episode_seed};

fn random_actions(seed: u64, n: usize) -> Vec<Action> {
    let mut r = Rng::substream(seed, "test_actions", &[]);
    (0..n).map(|_| Action(std::array::from_fn(|_| r.range(-1.0, 1.0) as f32))).collect()
}

#[test]
fn dims_and_index_map_match_the_state() {
    for n in 1..=4 {
        let mut env = WireSortEnv::new(EnvConfig::for_sticks(n)).unwrap();
        assert_eq!(env.obs_dim(), 50 + 10 * n);
        assert_eq!(env.action_dim(), 7);
        let obs = env.reset(11).unwrap();
        assert_eq!(obs.len(), env.obs_dim());
        let map = env.obs_index_map();
        let priv_state = env.privileged();
        let eef = &obs[map.range("eef_pos").unwrap()];
        for k in 0..3 {
            assert!((eef[k] as f64 - priv_state.eef_pos[k]).abs() < 1e-6);
        }
        for i in 0..n {
            let pos = &obs[map.range(&format!("stick{i}_pos")).unwrap()];
            let goal = &obs[map.range(&format!("stick{i}_goal")).unwrap()];
            for k in 0..3 {
                assert!((pos[k] as f64 - priv_state.sticks[i].pos[k]).abs() < 1e-6);
                assert!((goal[k] as f64 - priv_state.goals[i].pos[k]).abs() < 1e-6);
            }
        }
        let cos = &obs[map.range("joint_pos_cos").unwrap()];
        let q = &obs[map.range("joint_pos").unwrap()];
        assert!((cos[3] - q[3].cos()).abs() < 1e-6);
        let width = &obs[map.range("gripper_qpos").unwrap()];
        assert!((width[0] - width[1] - priv_state.gripper_width as f32).abs() < 1e-6);
    }
}

#[test]
fn same_seed_same_bits_over_200_steps() {
    let cfg = EnvConfig { horizon: 500, ..EnvConfig::for_sticks(2) };
    let actions = random_actions(5, 200);
    let run = |seed| {
        let mut env = WireSortEnv::new(cfg.clone()).unwrap();
        let mut bits: Vec<u32> = env.reset(seed).unwrap().iter().map(|v| v.to_bits()).collect();
        for a in &actions {
            let s = env.step(a).unwrap();
            bits.extend(s.obs.iter().map(|v| v.to_bits()));
            bits.push((s.reward as f32).to_bits());
        }
        bits
    };
    let a = run(42);
    assert_eq!(a.len(), 201 * 70 + 200);
    assert_eq!(a, run(42), "same seed and actions give identical bits");
    assert_ne!(a, run(43), "another seed gives another episode");
}

#[test]
fn vec_env_equals_envs_stepped_one_by_one_with_auto_reset() {
    let cfg = EnvConfig { horizon: 25, seed: 9, ..EnvConfig::for_sticks(1) };
    let k = 3;
    let steps = 60;
    let actions: Vec<Vec<Action>> = (0..k).map(|i| random_actions(100 + i as u64, steps)).collect();

    let mut venv = VecEnv::new(cfg.clone(), k, 2).unwrap();
    let mut batched = vec![venv.reset().unwrap()];
    let mut batched_rewards = Vec::new();
    for t in 0..steps {
        let batch: Vec<Action> = (0..k).map(|i| actions[i][t]).collect();
        let out = venv.step(&batch).unwrap();
        batched.push(out.iter().map(|s| s.reset_obs.clone().unwrap_or_else(|| s.step.obs.clone())).collect());
        batched_rewards.push(out.iter().map(|s| s.step.reward).collect::<Vec<_>>());
    }
    assert_eq!(venv.episodes(), vec![2, 2, 2], "horizon 25 over 60 steps resets twice");

    for i in 0..k {
        let mut env = WireSortEnv::new(cfg.clone()).unwrap();
        let mut episode = 0;
        let obs = env.reset(episode_seed(cfg.seed, i, episode)).unwrap();
        assert_eq!(obs, batched[0][i]);
        for t in 0..steps {
            let s = env.step(&actions[i][t]).unwrap();
            assert_eq!(s.reward, batched_rewards[t][i], "env {i} step {t}");
            let next = if s.done() {
                episode += 1;
                env.reset(episode_seed(cfg.seed, i, episode)).unwrap()
            } else {
                s.obs
            };
            assert_eq!(next, batched[t + 1][i], "env {i} step {t}");
        }
    }
    assert!(matches!(venv.step(&[Action::ZERO]), Err(EnvError::BatchSize { envs: 3, actions: 1 })));
}

#[test]
fn bad_actions_are_errors_and_leave_the_sim_untouched() {
    let mut env = WireSortEnv::new(EnvConfig::for_sticks(1)).unwrap();
    assert!(matches!(env.step(&Action::ZERO), Err(EnvError::EpisodeOver)), "step before reset");
    env.reset(3).unwrap();
    let mut nan = Action::ZERO;
    nan.0[5] = f32::NAN;
    let e = env.step(&nan).unwrap_err();
    assert!(e.to_string().contains("dyaw"), "{e}");
    let mut inf = Action::ZERO;
    inf.0[0] = f32::INFINITY;
    assert!(env.step(&inf).is_err());
    assert!(matches!(Action::from_slice(&[0.0; 6]), Err(EnvError::ActionLength { got: 6 })));

    // The rejected actions did not advance or corrupt the simulation.
    let a = Action([0.3, 0.0, -0.2, 0.0, 0.0, 0.1, 1.0]);
    let after_bad = env.step(&a).unwrap();
    let mut fresh = WireSortEnv::new(EnvConfig::for_sticks(1)).unwrap();
    fresh.reset(3).unwrap();
    assert_eq!(after_bad, fresh.step(&a).unwrap());

    // Out-of-range values are clipped like robosuite: 5.0 acts as 1.0.
    let mut big = WireSortEnv::new(EnvConfig::for_sticks(1)).unwrap();
    big.reset(3).unwrap();
    let mut one = WireSortEnv::new(EnvConfig::for_sticks(1)).unwrap();
    one.reset(3).unwrap();
    let s5 = big.step(&Action([5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])).unwrap();
    let s1 = one.step(&Action([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])).unwrap();
    assert_eq!(s5.obs, s1.obs);
}

#[test]
fn horizon_truncates_and_then_step_is_an_error() {
    let mut env = WireSortEnv::new(EnvConfig { horizon: 3, ..EnvConfig::for_sticks(1) }).unwrap();
    env.reset(0).unwrap();
    let s1 = env.step(&Action::ZERO).unwrap();
    assert!(!s1.done() && s1.reward < 0.0, "shaped reward is negative away from the goal");
    env.step(&Action::ZERO).unwrap();
    let s3 = env.step(&Action::ZERO).unwrap();
    assert!(s3.truncated && !s3.terminated && !s3.success);
    assert_eq!(s3.info.step, 3);
    assert!(matches!(env.step(&Action::ZERO), Err(EnvError::EpisodeOver)));
}

#[test]
fn a_stick_starting_on_its_goal_terminates_with_the_bonus() {
    let goal = Rect { x: [0.0, 0.0], y: [0.0, 0.0] };
    let start = InitRegion { x: [0.0, 0.0], y: [0.0, 0.0], yaw: [0.05, 0.05] };
    let cfg = EnvConfig {
        init_regions: Some(vec![start]),
        goal_regions: Some(vec![goal]),
        min_goal_distance: 0.0,
        ..EnvConfig::for_sticks(1)
    };
    let mut env = WireSortEnv::new(cfg).unwrap();
    env.reset(1).unwrap();
    let s = env.step(&Action::ZERO).unwrap();
    assert!(s.success && s.terminated && !s.truncated);
    assert!((s.reward - 50.0).abs() < 0.05, "bonus minus ~0.005 yaw penalty: {}", s.reward);
    assert!(s.info.placed[0]);
}

#[test]
fn config_errors_surface_through_the_constructor() {
    let e = WireSortEnv::new(EnvConfig { objects: 0, ..EnvConfig::default() }).err().unwrap();
    assert!(e.to_string().contains("`objects`"), "{e}");
    let e = WireSortEnv::new(EnvConfig { horizon: 0, ..EnvConfig::default() }).err().unwrap();
    assert!(e.to_string().contains("`horizon`"), "{e}");
}
