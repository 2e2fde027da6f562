//! The `Policy` interface used by evaluation and RL, and the input pipeline every policy family
//! shares (normalisation, phase context, the obs layout check). The families live in
//! [`crate::mlp_policy`] and [`crate::dpfm_policy`]; [`crate::loader`] picks one from a checkpoint.

use std::path::{Path, PathBuf};

use wiresort_env::TaskKind;
use wiresort_oracle::{OracleConfig, PhaseTracker, context_one_hot};

use crate::phase_detector::{PhaseSource, PhaseSourceSpec};

use crate::checkpoint::CheckpointMeta;
use crate::condition::Condition;
use crate::error::PolicyError;

/// A policy acting on raw observations (normalisation handled inside).
pub trait Policy: Send + std::fmt::Debug {
    /// Starts an episode (clears per-episode state such as the phase tracker or a queued action
    /// chunk); `seed` seeds any sampling noise of the episode, so evaluation is reproducible.
    fn reset(&mut self, seed: u64);
    /// The action for observation `obs` (one per control step, in order).
    fn act(&mut self, obs: &[f32]) -> Result<[f32; 7], PolicyError>;
    /// The normaliser of the network's action space (residual RL corrects actions there).
    fn action_norm(&self) -> &crate::normalizer::Normalizer;
    /// The gripper levels the policy executes (a residual on it executes them too).
    fn gripper_levels(&self) -> Option<&crate::GripperLevels> {
        None
    }
    /// Takes the `obs+phase` context from `source` from the next episode on (the phase tracker
    /// by default). Errors for a policy without a phase context, or a detector trained for
    /// another observation layout.
    fn set_phase_source(&mut self, source: &PhaseSourceSpec) -> Result<(), PolicyError> {
        match source.detector() {
            None => Ok(()),
            Some(dir) => Err(PolicyError::Invalid(format!(
                "this policy takes no phase context, so the phase detector {} has nothing to feed",
                dir.display()
            ))),
        }
    }
}

/// What every learned policy does to an observation before its network: check the layout,
/// update the phase tracker (`obs+phase`), append its one-hots, normalise.
#[derive(Debug)]
pub struct InputPipeline {
    /// The checkpoint metadata.
    pub meta: CheckpointMeta,
    phase: Option<PhaseSource>,
    pub(crate) dir: PathBuf,
    /// An object-set policy's input normaliser for the object count last seen.
    set_norm: Option<(usize, crate::normalizer::Normalizer)>,
}

impl InputPipeline {
    /// The pipeline of the checkpoint in `dir`.
    pub fn new(meta: CheckpointMeta, dir: &Path) -> Self {
        let mut p = Self { meta, phase: None, dir: dir.to_path_buf(), set_norm: None };
        p.reset();
        p
    }

    /// Network input dimension D'.
    pub fn input_dim(&self) -> usize {
        self.meta.condition.input_dim(self.meta.obs_layout.dim(), self.meta.obs_layout.objects())
    }

    /// A fresh phase tracker for the task the policy was trained on (its object geometry
    /// included; the stick goal yaw as recorded, for checkpoints older than the stored task).
    fn fresh_tracker(&self) -> PhaseTracker {
        let mut task = self.meta.task();
        if task.task == TaskKind::Sticks {
            task.goal_yaw = self.meta.goal_yaw;
        }
        PhaseTracker::for_env(OracleConfig::for_env(&task), &task, self.meta.tracker_order.clone())
    }

    /// Restarts the phase source (the tracker, or what [`InputPipeline::set_phase_source`] set).
    pub fn reset(&mut self) {
        if self.meta.condition != Condition::ObsPhase {
            return;
        }
        let tracker = self.fresh_tracker();
        match self.phase.as_mut() {
            Some(p) => p.restart(tracker),
            None => self.phase = Some(PhaseSource::Tracker(Box::new(tracker))),
        }
    }

    /// Takes the phase context from `source` (loads a learned detector on the CPU, checking it
    /// was trained on this policy's observation layout); restarts the episode.
    pub fn set_phase_source(&mut self, source: &PhaseSourceSpec) -> Result<(), PolicyError> {
        if self.meta.condition != Condition::ObsPhase {
            if let Some(d) = source.detector() {
                return Err(PolicyError::Invalid(format!(
                    "{} is an `{}` policy: it takes no phase context, so the phase detector {} has nothing to feed",
                    self.dir.display(),
                    self.meta.condition.name(),
                    d.display()
                )));
            }
            return Ok(());
        }
        let p = PhaseSource::new(source, self.fresh_tracker())?;
        if let Some(d) = p.detector() {
            d.check_layout(&self.meta.obs_layout)?;
        }
        self.phase = Some(p);
        Ok(())
    }

    /// Takes the phase context from the detector attached to the checkpoint
    /// (`phase_detector/`, see [`crate::phase_detector::attach`]), if there is one.
    pub fn use_attached_detector(&mut self) -> Result<(), PolicyError> {
        let attached = self.dir.join(crate::phase_detector::ATTACHED);
        if self.meta.condition == Condition::ObsPhase
            && attached.join(crate::phase_detector::DETECTOR_META).is_file()
        {
            self.set_phase_source(&PhaseSourceSpec::Learned(attached))?;
        }
        Ok(())
    }

    fn layout_error(&self, got: usize) -> PolicyError {
        PolicyError::ObsLayout {
            path: self.dir.clone(),
            expected: self.meta.obs_layout.dim(),
            sticks: self.meta.obs_layout.objects(),
            got,
        }
    }

    /// Errors unless the policy was trained on observations of `layout` (an object-set policy:
    /// of its task at any object count).
    pub fn check_layout(&self, layout: &wiresort_env::ObsLayout) -> Result<(), PolicyError> {
        let same = if self.meta.object_set() {
            let (a, b) = (layout.object_blocks(), self.meta.obs_layout.object_blocks());
            layout.is_wires() == self.meta.obs_layout.is_wires() && a.start == b.start && a.size == b.size
        } else {
            *layout == self.meta.obs_layout
        };
        if !same {
            return Err(self.layout_error(layout.dim()));
        }
        Ok(())
    }

    /// The object count of an object-set policy's observation `obs` (D = P + N·S, N ≥ 1).
    fn object_count(&self, obs: &[f32]) -> Option<usize> {
        let b = self.meta.obs_layout.object_blocks();
        (obs.len() > b.start && (obs.len() - b.start).is_multiple_of(b.size))
            .then(|| (obs.len() - b.start) / b.size)
    }

    /// The normalised network input (D') for `obs` (D), updating the phase tracker: call once
    /// per control step, in order.
    pub fn input(&mut self, obs: &[f32]) -> Result<Vec<f32>, PolicyError> {
        if self.meta.object_set() {
            let n = self.object_count(obs).ok_or_else(|| self.layout_error(obs.len()))?;
            if self.set_norm.as_ref().is_none_or(|(m, _)| *m != n) {
                let start = self.meta.obs_layout.object_blocks().start;
                self.set_norm = Some((n, self.meta.input_norm.for_objects(start, n)));
            }
            let mut x = obs.to_vec();
            self.set_norm.as_ref().expect("set above").1.normalize(&mut x);
            return Ok(x);
        }
        if obs.len() != self.meta.obs_layout.dim() {
            return Err(self.layout_error(obs.len()));
        }
        let mut x = obs.to_vec();
        if let Some(t) = self.phase.as_mut() {
            let (phase, active) = t.update(obs)?;
            x.extend(context_one_hot(phase, active, t.objects()));
        }
        self.meta.input_norm.normalize(&mut x);
        Ok(x)
    }

    /// De-normalises a network action, clips it to the action box and decodes the gripper
    /// command to the nearest demonstrated level ([`crate::GripperLevels`]).
    pub fn output(&self, mut a: [f32; 7]) -> [f32; 7] {
        self.meta.action_norm.denormalize(&mut a);
        let mut a = a.map(|v| v.clamp(-1.0, 1.0));
        if let Some(levels) = &self.meta.gripper_levels {
            a[6] = levels.decode(a[6]);
        }
        a
    }
}
