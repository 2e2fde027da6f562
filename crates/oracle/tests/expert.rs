//! The expert solves the task, its labels follow the phase order, the tracker reproduces them,
//! and episodes are deterministic.

use wiresort_env::{EnvConfig, WireSortEnv};
use wiresort_oracle::{OracleConfig, OrderMode, Phase, PlannedEpisode, plan, run_expert};

fn episodes(sticks: usize, mode: OrderMode, n: usize) -> (WireSortEnv, Vec<wiresort_oracle::Episode>) {
    let mut env = WireSortEnv::new(EnvConfig::for_sticks(sticks)).unwrap();
    let eps = plan(mode, sticks, 7, n)
        .iter()
        .map(|p| run_expert(&mut env, p, &OracleConfig::default()).unwrap())
        .collect();
    (env, eps)
}

#[test]
fn one_stick_is_solved_well_inside_the_horizon() {
    let (_, eps) = episodes(1, OrderMode::Fixed, 6);
    for e in &eps {
        assert!(e.success, "seed {} failed after {} steps", e.seed, e.len());
        assert!(e.len() < 200, "seed {}: {} steps", e.seed, e.len());
        assert_eq!(e.obs.len(), e.len() + 1);
        assert_eq!(e.states.len(), e.len());
        assert!(*e.dones.last().unwrap() && e.dones[..e.len() - 1].iter().all(|d| !d));
    }
}

#[test]
fn two_sticks_in_both_orders_follow_the_phase_sequence() {
    let (env, eps) = episodes(2, OrderMode::Paired, 2);
    assert_eq!(eps[0].seed, eps[1].seed, "paired episodes share the reset");
    for e in &eps {
        assert!(e.success, "order {:?} failed", e.order);
        // The active stick switches once, in the planned order, and within one stick the phase
        // index only grows except for retries (none expected here).
        assert_eq!(e.actives[0] as usize, e.order[0]);
        assert_eq!(*e.actives.last().unwrap() as usize, e.order[1]);
        for w in e.phases.windows(2).zip(e.actives.windows(2)) {
            let ((p0, p1), (a0, a1)) = ((w.0[0], w.0[1]), (w.1[0], w.1[1]));
            if a0 == a1 {
                assert!(p1 >= p0, "phase went back from {} to {} on stick {a0}", p0.name(), p1.name());
            } else {
                assert_eq!((p0, p1), (Phase::Retreat, Phase::Approach));
            }
        }
        let d = e.phase_durations();
        assert!(d.iter().take(6).all(|&n| n > 0), "every phase up to Place occurs: {d:?}");
        // The tracker with the known order reproduces every label; inferring the order it may
        // only disagree while the hand starts to move.
        let cfg = OracleConfig::default();
        assert_eq!(e.tracker_agreement(&env, &cfg, Some(e.order.clone())).unwrap(), 1.0);
        assert!(e.tracker_agreement(&env, &cfg, None).unwrap() > 0.95);
    }
}

#[test]
fn episodes_are_deterministic() {
    let (_, a) = episodes(2, OrderMode::Fixed, 1);
    let (_, b) = episodes(2, OrderMode::Fixed, 1);
    assert_eq!(a, b);
}

#[test]
fn a_bad_order_is_an_error() {
    let mut env = WireSortEnv::new(EnvConfig::for_sticks(2)).unwrap();
    let p = PlannedEpisode { index: 0, seed: 1, order: vec![0, 0] };
    let e = run_expert(&mut env, &p, &OracleConfig::default()).unwrap_err();
    assert!(e.to_string().contains("permutation"), "{e}");
}

#[test]
fn the_expert_lays_wires_into_their_slots_and_the_tracker_follows_it() {
    for n in [1, 2] {
        let cfg = EnvConfig::for_cables(n);
        let oracle = OracleConfig::for_env(&cfg);
        let mut env = WireSortEnv::new(cfg).unwrap();
        for p in plan(OrderMode::Random, n, 3, 2) {
            let e = run_expert(&mut env, &p, &oracle).unwrap();
            assert!(e.success, "{n} wire(s), seed {} failed after {} steps", e.seed, e.len());
            assert!(e.len() < env.config().horizon, "{} steps", e.len());
            // The tracker reads the same phases off the observations.
            let agree = e.tracker_agreement(&env, &oracle, Some(e.order.clone())).unwrap();
            assert!(agree > 0.97, "tracker agreement {agree}");
        }
    }
}

#[test]
fn the_wire_task_has_converged_in_its_segment_count() {
    // The default segment count against twice as many, on the task's own motion (the expert's
    // grasp, carry and lay-in on 2K segments replayed on K): the free end lands < 5 mm apart.
    // docs/model.md has the sweep over K and 30 seeds.
    let k = EnvConfig::for_cables(1).cable_task().segments;
    for seed in 0..3 {
        let row = wiresort_oracle::convergence::grasp_and_drag_difference(k, seed).unwrap();
        assert!(row.position < 0.005 && row.both_in_slot, "K = {k}, seed {seed}: {row:?}");
    }
}

#[test]
fn a_wire_pulled_taut_is_reported_and_slips_out_of_the_fingers() {
    // The expert grasps and lifts the wire; the hand then pulls away from the clamp at full speed.
    let mut env = WireSortEnv::new(EnvConfig::for_cables(1)).unwrap();
    env.reset(0).unwrap();
    let mut expert = wiresort_oracle::Expert::for_env(vec![0], env.config());
    loop {
        let s = expert.act(&env.privileged());
        if s.phase == Phase::Transport {
            break;
        }
        assert!(!env.step(&s.action).unwrap().done());
    }
    let pull = wiresort_env::Action([1.0, 0.0, 0.3, 0.0, 0.0, 0.0, 1.0]);
    let steps: Vec<_> = (0..10).map(|_| env.step(&pull).unwrap()).collect();
    assert!(steps.iter().any(|s| s.info.taut == vec![0]), "the pull is reported");
    assert!(steps.iter().all(|s| s.info.divergence.is_none()), "and is no crash");
    // The inextensible wire does not follow: it stays within its free length and lies on the table.
    let w = &env.wires()[0];
    assert!(w.chord() < 0.35 && w.tip[2] < wiresort_sim::mjcf::TABLE_TOP_Z + 0.01, "{w:?}");
}

#[test]
fn with_three_sticks_the_grasp_slides_clear_of_a_neighbour() {
    // A reset of `oracle stats --sticks 3 --order random` (seed 0) on which the study's centre
    // grasp lands the fingers on a neighbour three times over and gives up; sliding the grasp
    // along the stick solves it, and the tracker finds the same grasp points from observations.
    let cfg = EnvConfig::for_sticks(3);
    let oracle = OracleConfig::for_env(&cfg);
    assert!(oracle.grasp_slide > 0.0 && OracleConfig::for_env(&EnvConfig::for_sticks(2)).grasp_slide == 0.0);
    let mut env = WireSortEnv::new(cfg).unwrap();
    let p = PlannedEpisode { index: 0, seed: 4031044109141695889, order: vec![2, 0, 1] };
    let centre = run_expert(&mut env, &p, &OracleConfig { grasp_slide: 0.0, ..oracle.clone() }).unwrap();
    assert!(!centre.success);
    let e = run_expert(&mut env, &p, &oracle).unwrap();
    assert!(e.success, "failed after {} steps", e.len());
    let agree = e.tracker_agreement(&env, &oracle, Some(e.order.clone())).unwrap();
    assert!(agree > 0.99, "tracker agreement {agree}");
}

#[test]
fn over_a_solid_comb_the_lower_of_two_crossing_wires_is_moved_first() {
    use wiresort_env::Comb;
    use wiresort_env::cable_task::{lower_first_pairs, on_top_pairs};
    use wiresort_oracle::physical_order::episode_order;
    let keeps = |order: &[usize], before: &[(usize, usize)]| {
        let at = |o: usize| order.iter().position(|&x| x == o).unwrap();
        before.iter().all(|&(a, b)| at(a) < at(b))
    };
    for comb in [Comb::Drawn, Comb::Solid] {
        let mut cfg = EnvConfig::for_cables(3);
        cfg.cables.as_mut().unwrap().comb = comb;
        let mut env = WireSortEnv::new(cfg).unwrap();
        let mut checked = 0;
        for seed in 0..8 {
            env.reset(seed).unwrap();
            // Over the solid comb the lower one first, unless its carry wraps it round the upper
            // one (`lower_first_pairs`).
            let before = match comb {
                Comb::Drawn => on_top_pairs(&env.wires()),
                Comb::Solid => lower_first_pairs(&env.wires()),
            };
            // Only layouts whose crossings allow some order (braids over and under do not).
            if before.is_empty() || !wiresort_oracle::permutations(3).iter().any(|p| keeps(p, &before)) {
                continue;
            }
            let order = episode_order(&[0, 1, 2], &env);
            assert!(keeps(&order, &before), "{comb:?}, seed {seed}: order {order:?}, crossings {before:?}");
            checked += 1;
        }
        assert!(checked >= 2, "{comb:?}: only {checked} crossed layouts");
    }
}

#[test]
fn over_a_solid_comb_a_wire_whose_carry_crosses_a_slot_is_seated_before_it() {
    use wiresort_env::cable_task::{lower_first_pairs, sweep_pairs};
    use wiresort_oracle::physical_order::episode_order;
    let keeps = |order: &[usize], before: &[(usize, usize)]| {
        let at = |o: usize| order.iter().position(|&x| x == o).unwrap();
        before.iter().all(|&(a, b)| at(a) < at(b))
    };
    for n in [3, 4] {
        let mut env = WireSortEnv::new(EnvConfig::for_cables(n)).unwrap();
        let mut checked = 0;
        for seed in 0..12 {
            env.reset(seed).unwrap();
            let wires = env.wires();
            let sweeps = sweep_pairs(&wires);
            let mut all = lower_first_pairs(&wires);
            all.extend(&sweeps);
            // Where crossings and sweeps together allow an order, the expert's keeps them all,
            // whatever the plan.
            if sweeps.is_empty() || !wiresort_oracle::permutations(n).iter().any(|p| keeps(p, &all)) {
                continue;
            }
            for planned in [(0..n).collect::<Vec<_>>(), (0..n).rev().collect()] {
                let order = episode_order(&planned, &env);
                assert!(keeps(&order, &all), "N = {n}, seed {seed}: order {order:?}, constraints {all:?}");
            }
            checked += 1;
        }
        assert!(checked >= 2, "N = {n}: only {checked} layouts with a sweep");
    }
}

#[test]
fn the_machine_sees_a_wires_centre_line_alike_in_the_simulator_and_in_the_observation() {
    // The tracker must choose the expert's grasps, and over a solid comb those may lie on the
    // body behind the end: both views give the same centre line (the keypoints are the joints).
    let cfg = EnvConfig::for_cables(3);
    let geometry = wiresort_oracle::ObjectGeometry::of(&cfg);
    let layout = wiresort_env::ObsLayout::for_config(&cfg);
    let mut env = WireSortEnv::new(cfg.clone()).unwrap();
    let obs = env.reset(11).unwrap();
    let sim = wiresort_oracle::TaskView::from_privileged(&env.privileged(), geometry);
    let seen = wiresort_oracle::TaskView::from_obs(&obs, &layout, cfg.goal_heading(), geometry).unwrap();
    assert_eq!(sim.bodies.len(), 3);
    for (a, b) in sim.bodies.iter().zip(&seen.bodies) {
        assert_eq!(a.len(), cfg.cable_task().segments);
        assert_eq!(a.len(), b.len());
        for (p, q) in a.iter().zip(b) {
            assert!((0..3).all(|i| (p[i] - q[i]).abs() < 1e-5), "{p:?} {q:?}");
        }
    }
    // Only the solid comb's expert is the faster one: the drawn comb's (N ≤ 2) keeps its gains,
    // and its datasets their bytes.
    let (solid, drawn) = (OracleConfig::for_env(&cfg), OracleConfig::for_env(&EnvConfig::for_cables(2)));
    assert!(solid.pos_gain > drawn.pos_gain && solid.carry_speed > drawn.carry_speed);
    assert_eq!((drawn.pos_gain, drawn.carry_speed), (12.0, 0.4));
}
