//! An ensemble of behaviour-cloning policies acting as one: every member sees the same
//! observation and the executed action is their mean.
//!
//! Shape timeline of [`Ensemble::act`]: observation (D) → each of the M members' own input
//! pipeline, network and de-normalisation → M actions (M, 7) in [−1, 1] → mean over M of the six
//! arm dimensions; the gripper command is the members' most frequent demonstrated level (ties:
//! the earliest member's), or their mean where the demonstrations have no levels.
//!
//! An ensemble is also a checkpoint ([`crate::ensemble_checkpoint::save`]): `checkpoint.json` is the first member's with the
//! members' directories listed (`members/m0`, `members/m1`, …, copies of the members' files), so
//! `eval`, `render`, a residual base and the Python package load it like any policy.
//!
//! At 200 demonstrations single MLP-BC runs differ by ±15 points of success with the training
//! seed alone (docs/studies/bc_200_demos.md); averaging members trained on the same data with other
//! seeds removes the part of each network's error that the others do not share.

use std::path::PathBuf;

use crate::error::PolicyError;
use crate::gripper::GripperLevels;
use crate::normalizer::Normalizer;
use crate::phase_detector::PhaseSourceSpec;
use crate::policy::Policy;

/// M ≥ 2 policies trained on the same dataset (the same action normaliser and gripper levels).
#[derive(Debug)]
pub struct Ensemble {
    members: Vec<Box<dyn Policy>>,
}

impl Ensemble {
    /// The ensemble of `members`, the first one's checkpoint being `dirs[0]` and so on (the paths
    /// name the offending member in errors). Errors unless there are at least two and all share
    /// the first one's action normaliser and gripper levels (the same training data).
    pub fn new(members: Vec<Box<dyn Policy>>, dirs: &[PathBuf]) -> Result<Self, PolicyError> {
        if members.len() < 2 {
            return Err(PolicyError::Invalid(format!(
                "an ensemble needs at least two members, got {}",
                members.len()
            )));
        }
        let first = &members[0];
        for (i, m) in members.iter().enumerate().skip(1) {
            let name = dirs.get(i).map_or_else(|| format!("member {i}"), |d| d.display().to_string());
            let first_name = dirs.first().map_or_else(|| "member 0".into(), |d| d.display().to_string());
            if m.action_norm() != first.action_norm() || m.gripper_levels() != first.gripper_levels() {
                return Err(PolicyError::Invalid(format!(
                    "ensemble member {name} was trained on other actions than {first_name} (its action \
                     normaliser or gripper levels differ): ensemble runs of the same dataset"
                )));
            }
        }
        Ok(Self { members })
    }

    /// The number of members M.
    pub fn len(&self) -> usize {
        self.members.len()
    }

    /// Always false: an ensemble has at least two members.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The gripper command of the members' commands `g` (M).
    fn gripper(&self, g: &[f32]) -> f32 {
        if self.gripper_levels().is_none() {
            return g.iter().sum::<f32>() / g.len() as f32;
        }
        let count = |v: f32| g.iter().filter(|&&x| x == v).count();
        // The first of the most frequent: max_by_key keeps the last maximum, so scan reversed.
        g.iter().rev().copied().max_by_key(|&v| count(v)).unwrap_or(g[0])
    }
}

impl Policy for Ensemble {
    fn reset(&mut self, seed: u64) {
        for (i, m) in self.members.iter_mut().enumerate() {
            m.reset(wiresort_env::rng::derive_seed(seed, "ensemble_member", &[i as u64]));
        }
    }

    fn act(&mut self, obs: &[f32]) -> Result<[f32; 7], PolicyError> {
        let actions = self.members.iter_mut().map(|m| m.act(obs)).collect::<Result<Vec<_>, _>>()?;
        let m = actions.len() as f32;
        let mut a = [0f32; 7];
        for (d, v) in a.iter_mut().enumerate().take(6) {
            *v = actions.iter().map(|x| x[d]).sum::<f32>() / m;
        }
        let g: Vec<f32> = actions.iter().map(|x| x[6]).collect();
        a[6] = self.gripper(&g);
        Ok(a)
    }

    fn action_norm(&self) -> &Normalizer {
        self.members[0].action_norm()
    }

    fn gripper_levels(&self) -> Option<&GripperLevels> {
        self.members[0].gripper_levels()
    }

    fn set_phase_source(&mut self, source: &PhaseSourceSpec) -> Result<(), PolicyError> {
        self.members.iter_mut().try_for_each(|m| m.set_phase_source(source))
    }
}
