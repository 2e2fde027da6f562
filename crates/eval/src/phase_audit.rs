//! Phase labels on policy rollouts: two references from privileged simulator state, and how
//! often the heuristic tracker and a learned detector agree with each.
//!
//! - `events` (the ground truth for a policy's rollouts): labels from physical events — which
//!   object is lifted next, where the hand is, what the fingers are commanded to do
//!   ([`crate::event_phases`]).
//! - `rules`: the expert's own labelling rules on exact state, below.
//!
//! The `rules` reference of a rollout (defined after the episode, with hindsight): the expert's phase
//! machine ([`PhaseMachine`], the rules that label the demonstrations) fed the privileged state
//! of every step (exact poses, not observations), told the object order the policy actually
//! followed — objects in the order in which each was first lifted 2 cm above its resting
//! height, then the never-lifted ones by index. On the expert's own rollouts this reproduces its
//! labels; on a policy's it says which object the policy was working on and in which phase,
//! without guessing the object from the hand's motion as the tracker must.

use serde::Serialize;
use wiresort_oracle::{ObjectOrder, OracleConfig, Phase, PhaseMachine, TaskView};
use wiresort_policy::phase_detector::PhaseAccuracy;

use crate::event_phases::event_labels;

/// Height above its resting height at which an object counts as lifted (m).
pub const LIFTED: f64 = 0.02;

/// Agreement of the phase sources with both references over evaluated rollouts.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PhaseAudit {
    /// Against the physical events: the ground truth on a policy's rollouts.
    pub events: SourceScores,
    /// Against the expert's labelling rules on exact state (its labels on its own rollouts).
    pub rules: SourceScores,
    /// The `rules` labels scored against the `events`: on expert rollouts, how far the labels the
    /// detector is trained on sit from the events (the ceiling of a detector scored on events).
    pub rules_vs_events: PhaseAccuracy,
}

impl PhaseAudit {
    /// Adds the counts of `other`.
    pub fn merge(&mut self, other: &PhaseAudit) {
        self.events.merge(&other.events);
        self.rules.merge(&other.rules);
        self.rules_vs_events.merge(&other.rules_vs_events);
    }
}

/// Agreement of each phase source with one reference.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SourceScores {
    /// The heuristic tracker (on observations).
    pub tracker: PhaseAccuracy,
    /// The learned detector, when one was given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub learned: Option<PhaseAccuracy>,
    /// The tracker's phase with the detector's active object (`--phase-source hybrid`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hybrid: Option<PhaseAccuracy>,
}

impl SourceScores {
    /// Adds the counts of `other`.
    pub fn merge(&mut self, other: &SourceScores) {
        self.tracker.merge(&other.tracker);
        for (mine, theirs) in [(&mut self.learned, &other.learned), (&mut self.hybrid, &other.hybrid)] {
            match (mine.as_mut(), theirs) {
                (Some(a), Some(b)) => a.merge(b),
                (None, Some(b)) => *mine = Some(b.clone()),
                _ => {}
            }
        }
    }
}

/// One rollout's record: the privileged view and each source's labels, step by step.
#[derive(Debug, Default)]
pub struct RolloutLabels {
    views: Vec<TaskView>,
    grips: Vec<f32>,
    tracker: Vec<(Phase, usize)>,
    learned: Vec<(Phase, usize)>,
}

impl RolloutLabels {
    /// Records one step: the view before it, the gripper command executed (> 0 closes) and each
    /// source's labels.
    pub fn push(
        &mut self,
        view: TaskView,
        grip: f32,
        tracker: (Phase, usize),
        learned: Option<(Phase, usize)>,
    ) {
        self.views.push(view);
        self.grips.push(grip);
        self.tracker.push(tracker);
        self.learned.extend(learned);
    }

    /// The object order the rollout followed (first lifts, then the rest by index).
    pub fn executed_order(&self) -> Vec<usize> {
        let Some(first) = self.views.first() else { return Vec::new() };
        let n = first.objects.len();
        let rest = first.geometry.resting_z;
        let mut lifted: Vec<(usize, usize)> = (0..n)
            .filter_map(|s| {
                self.views.iter().position(|v| v.objects[s].pos[2] > rest + LIFTED).map(|t| (t, s))
            })
            .collect();
        lifted.sort();
        let mut order: Vec<usize> = lifted.into_iter().map(|(_, s)| s).collect();
        let never: Vec<usize> = (0..n).filter(|s| !order.contains(s)).collect();
        order.extend(never);
        order
    }

    /// The `rules` labels of every step (see the module docs).
    pub fn rule_labels(&self, cfg: &OracleConfig) -> Vec<(Phase, usize)> {
        let order = self.executed_order();
        let mut m = PhaseMachine::new(cfg.clone(), ObjectOrder::Given(order.clone()), order.len());
        self.views.iter().map(|v| m.update(v)).collect()
    }

    /// The `events` labels of every step ([`crate::event_phases`]).
    pub fn event_labels(&self) -> Vec<(Phase, usize)> {
        event_labels(&self.views, &self.grips)
    }

    /// Each source's agreement with both references.
    pub fn audit(&self, cfg: &OracleConfig) -> PhaseAudit {
        let rules = self.rule_labels(cfg);
        let events = self.event_labels();
        let score = |pred: &[(Phase, usize)], truth: &[(Phase, usize)]| {
            let mut a = PhaseAccuracy::default();
            for (p, t) in pred.iter().zip(truth) {
                a.add(*p, *t);
            }
            a
        };
        let hybrid: Vec<(Phase, usize)> =
            self.tracker.iter().zip(&self.learned).map(|(t, l)| (t.0, l.1)).collect();
        let sources = |truth: &[(Phase, usize)]| SourceScores {
            tracker: score(&self.tracker, truth),
            learned: (!self.learned.is_empty()).then(|| score(&self.learned, truth)),
            hybrid: (!hybrid.is_empty()).then(|| score(&hybrid, truth)),
        };
        PhaseAudit {
            events: sources(&events),
            rules: sources(&rules),
            rules_vs_events: score(&rules, &events),
        }
    }
}
