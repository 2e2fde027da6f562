//! The `rules` reference of `phase_audit` is the expert's own labelling on the expert's
//! rollouts, the physical-event labels follow the same episode closely, and an audited
//! evaluation reports the tracker's agreement without changing the success numbers.

use wiresort_env::{EnvConfig, WireSortEnv};
use wiresort_eval::phase_audit::RolloutLabels;
use wiresort_eval::{Actor, Audit, evaluate, evaluate_audited};
use wiresort_oracle::{Expert, ObjectGeometry, OracleConfig, PhaseTracker, TaskView};

#[test]
fn the_ground_truth_of_an_expert_rollout_is_the_experts_labels() {
    let cfg = EnvConfig::for_sticks(2);
    let mut env = WireSortEnv::new(cfg.clone()).unwrap();
    let oracle = OracleConfig::for_env(&cfg);
    for (seed, order) in [(11u64, vec![1, 0]), (12, vec![0, 1])] {
        let mut obs = env.reset(seed).unwrap();
        let mut expert = Expert::for_episode(&order, &env);
        let mut tracker = PhaseTracker::for_env(oracle.clone(), &cfg, None);
        let mut rec = RolloutLabels::default();
        let mut labels = Vec::new();
        loop {
            let state = env.privileged();
            let step = expert.act(&state);
            rec.push(
                TaskView::from_privileged(&state, ObjectGeometry::of(&cfg)),
                step.action.0[6],
                tracker.update(&obs).unwrap(),
                None,
            );
            labels.push((step.phase, step.active));
            let s = env.step(&step.action).unwrap();
            if s.done() {
                assert!(s.success, "the expert solves seed {seed}");
                break;
            }
            obs = s.obs;
        }
        assert_eq!(rec.executed_order(), order, "the hindsight order is the order the expert followed");
        assert_eq!(rec.rule_labels(&oracle), labels, "seed {seed}");
        let audit = rec.audit(&oracle);
        assert_eq!(audit.rules.tracker.steps, labels.len());
        assert!(audit.rules.tracker.rate() > 0.9, "tracker {}", audit.rules.tracker.rate());
        assert!(audit.rules.learned.is_none() && audit.events.hybrid.is_none());
        // The events see the same objects handled in the same order, and the same phases but
        // for the boundaries (the expert's pauses at its hover point, its release count).
        let ev = &audit.rules_vs_events;
        assert!(ev.active + 3 >= ev.steps, "seed {seed}: the object switches with the expert's: {ev:?}");
        assert!(ev.rate() > 0.8, "seed {seed}: expert labels vs events {}", ev.rate());
        let events = rec.event_labels();
        let sequence = |l: &[(wiresort_oracle::Phase, usize)]| {
            let mut s: Vec<(wiresort_oracle::Phase, usize)> = l.to_vec();
            s.dedup();
            s
        };
        assert_eq!(sequence(&events), sequence(&labels), "seed {seed}: the same phase sequence");
    }
}

#[test]
fn an_audited_evaluation_reports_the_audit_and_the_same_numbers() {
    let cfg = EnvConfig::for_sticks(1);
    let actor = || Ok(Actor::Oracle(vec![vec![0]]));
    let plain = evaluate(&cfg, &actor, 2, 5, 1, &|_| {}).unwrap();
    let audited = evaluate_audited(&cfg, &actor, 2, 5, 1, Some(&Audit::default()), &|_| {}).unwrap();
    assert_eq!(plain.success_rate, audited.success_rate);
    assert_eq!(plain.return_mean, audited.return_mean);
    assert!(plain.phase_audit.is_none());
    let a = audited.phase_audit.unwrap();
    assert_eq!(a.rules.tracker.steps, audited.per_episode.iter().map(|e| e.length).sum::<usize>());
    assert!(a.rules.tracker.rate() > 0.95, "{}", a.rules.tracker.rate());
    assert_eq!(a.events.tracker.steps, a.rules.tracker.steps);
}
