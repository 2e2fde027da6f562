//! The rollout ground truth of `phase_audit` is the expert's own labelling on the expert's
//! rollouts, and an audited evaluation reports the tracker's agreement without changing the
//! success numbers.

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
        assert_eq!(rec.ground_truth(&oracle), labels, "seed {seed}");
        let audit = rec.audit(&oracle);
        assert_eq!(audit.tracker.steps, labels.len());
        assert!(audit.tracker.rate() > 0.9, "tracker {}", audit.tracker.rate());
        assert!(audit.learned.is_none() && audit.hybrid.is_none());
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
    assert_eq!(a.tracker.steps, audited.per_episode.iter().map(|e| e.length).sum::<usize>());
    assert!(a.tracker.rate() > 0.95, "{}", a.tracker.rate());
}
