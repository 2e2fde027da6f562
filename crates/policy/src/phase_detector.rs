//! The learned phase detector as a checkpoint and as a drop-in for the heuristic phase tracker.
//!
//! A detector run directory holds `model.safetensors` and `detector.json` ([`DetectorMeta`]: the
//! network shape, the observation normaliser, the layout and task it was trained on). At
//! inference [`PhaseDetector::update`] takes one raw observation (D) per step, in order, and
//! returns (phase, active object) like [`wiresort_oracle::PhaseTracker::update`];
//! [`PhaseSource`] is what a phase-conditioned policy's input pipeline holds: the tracker or a
//! detector.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tch::{Device, nn};
use wiresort_env::ObsLayout;
use wiresort_oracle::{Phase, PhaseTracker};

pub use crate::checkpoint::{ATTACHED, DETECTOR_META};
use crate::checkpoint::{WEIGHTS, copy_files, load_json, load_weights};
use crate::error::PolicyError;
use crate::normalizer::Normalizer;
use crate::phase_net::{PhaseNet, PhaseNetConfig, PhaseStream};

/// Everything but the detector's weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectorMeta {
    /// Network shape.
    pub model: PhaseNetConfig,
    /// Normaliser of the observation (D).
    pub input_norm: Normalizer,
    /// Observation layout it was trained on.
    pub obs_layout: ObsLayout,
    /// The task it was trained on (the dataset's env config).
    pub env: wiresort_env::EnvConfig,
    /// Dataset it was trained on.
    pub dataset: String,
    /// FNV-1a 64 fingerprint of the dataset file's bytes.
    pub dataset_fingerprint: String,
    /// Epoch the weights are from.
    pub epoch: usize,
    /// Validation loss (cross-entropy of phase plus active object) at that epoch.
    pub valid_loss: f64,
    /// Per-step accuracy of (phase, active) together on the validation demos at that epoch.
    pub valid_accuracy: f64,
    /// Version of wiresort that wrote it.
    pub wiresort_version: String,
}

/// A trained detector, streaming one episode at a time.
#[derive(Debug)]
pub struct PhaseDetector {
    _vs: nn::VarStore,
    net: PhaseNet,
    stream: PhaseStream,
    meta: DetectorMeta,
    dir: PathBuf,
}

impl PhaseDetector {
    /// Loads the detector in `dir` onto `device`.
    pub fn load(dir: &Path, device: Device) -> Result<Self, PolicyError> {
        let meta: DetectorMeta = load_json(&dir.join(DETECTOR_META))?;
        let mut vs = nn::VarStore::new(device);
        let net = crate::fit::init_locked(|| {
            PhaseNet::new(&vs.root(), meta.obs_layout.dim(), meta.obs_layout.objects(), &meta.model)
        });
        load_weights(&mut vs, dir)?;
        let stream = net.stream();
        Ok(Self { _vs: vs, net, stream, meta, dir: dir.to_path_buf() })
    }

    /// Its metadata.
    pub fn meta(&self) -> &DetectorMeta {
        &self.meta
    }

    /// Errors unless it was trained on observations of `layout` (the error names its directory).
    pub fn check_layout(&self, layout: &ObsLayout) -> Result<(), PolicyError> {
        if *layout != self.meta.obs_layout {
            return Err(PolicyError::ObsLayout {
                path: self.dir.clone(),
                expected: self.meta.obs_layout.dim(),
                sticks: self.meta.obs_layout.objects(),
                got: layout.dim(),
            });
        }
        Ok(())
    }

    /// Starts a new episode.
    pub fn reset(&mut self) {
        self.stream = self.net.stream();
    }

    /// (phase, active) of the step whose raw observation is `obs` (D); call once per step.
    pub fn update(&mut self, obs: &[f32]) -> Result<(Phase, usize), PolicyError> {
        if obs.len() != self.meta.obs_layout.dim() {
            return Err(PolicyError::ObsLayout {
                path: self.dir.clone(),
                expected: self.meta.obs_layout.dim(),
                sticks: self.meta.obs_layout.objects(),
                got: obs.len(),
            });
        }
        let mut x = obs.to_vec();
        self.meta.input_norm.normalize(&mut x);
        let logits = tch::no_grad(|| self.net.step(&x, &mut self.stream));
        let (p, a) = crate::phase_net::decode(&logits);
        let phase = Phase::from_index(p.int64_value(&[]) as u8).expect("argmax of 8 logits");
        Ok((phase, a.int64_value(&[]) as usize))
    }

    /// Number of objects.
    pub fn objects(&self) -> usize {
        self.net.objects()
    }
}

/// Where a phase-conditioned policy's (phase, active) context comes from at inference.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum PhaseSourceSpec {
    /// The heuristic, observation-driven tracker (the expert's phase machine on observations).
    #[default]
    Tracker,
    /// The learned detector in this run directory.
    Learned(PathBuf),
    /// The tracker's phase with the active object of the learned detector in this run directory
    /// (each is the better of the two at its half of the label: docs/studies/phase_detector.md).
    Hybrid(PathBuf),
}

/// The phase source a front end names (`--phase-source`, Python's `phase_source=`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PhaseSourceKind {
    /// The heuristic tracker.
    Tracker,
    /// A learned detector.
    Learned,
    /// The tracker's phase with the detector's active object.
    Hybrid,
}

impl std::str::FromStr for PhaseSourceKind {
    type Err = PolicyError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "tracker" => Ok(Self::Tracker),
            "learned" => Ok(Self::Learned),
            "hybrid" => Ok(Self::Hybrid),
            other => Err(PolicyError::Invalid(format!(
                "phase source `{other}`: expected `tracker`, `learned` or `hybrid`"
            ))),
        }
    }
}

impl PhaseSourceSpec {
    /// The source a front end asks for with `kind` and the detector run dir `model`: `None` (the
    /// policy's own: the tracker, or a detector attached to an RL run's base) when neither is
    /// given; a detector given alone implies `learned`; with `tracker` a detector is not used
    /// for acting (`eval --phase-audit` scores it). Errors name a missing detector or a directory
    /// without [`DETECTOR_META`].
    pub fn resolve(kind: Option<PhaseSourceKind>, model: Option<&Path>) -> Result<Option<Self>, PolicyError> {
        Ok(match (kind, model) {
            (None, None) => None,
            (Some(PhaseSourceKind::Tracker), _) => Some(Self::Tracker),
            (_, Some(d)) => {
                if !d.join(DETECTOR_META).is_file() {
                    return Err(PolicyError::Checkpoint {
                        path: d.to_path_buf(),
                        message: format!(
                            "not a phase detector: no {DETECTOR_META} there (train one with `wiresort train phase`)"
                        ),
                    });
                }
                Some(match kind {
                    Some(PhaseSourceKind::Hybrid) => Self::Hybrid(d.to_path_buf()),
                    _ => Self::Learned(d.to_path_buf()),
                })
            }
            (Some(_), None) => {
                return Err(PolicyError::Invalid(
                    "the learned and hybrid phase sources need a detector (a `wiresort train phase` run dir)"
                        .into(),
                ));
            }
        })
    }

    /// The detector's run directory, if the source uses one.
    pub fn detector(&self) -> Option<&Path> {
        match self {
            PhaseSourceSpec::Tracker => None,
            PhaseSourceSpec::Learned(d) | PhaseSourceSpec::Hybrid(d) => Some(d),
        }
    }
}

/// A live phase source (one per episode stream).
#[derive(Debug)]
pub enum PhaseSource {
    /// The heuristic tracker.
    Tracker(Box<PhaseTracker>),
    /// A learned detector.
    Learned(Box<PhaseDetector>),
    /// The tracker's phase, the detector's active object.
    Hybrid(Box<PhaseTracker>, Box<PhaseDetector>),
}

impl PhaseSource {
    /// The source of `spec` (a detector loaded on the CPU), with `tracker` as its tracker.
    pub fn new(spec: &PhaseSourceSpec, tracker: PhaseTracker) -> Result<Self, PolicyError> {
        let load = |d: &Path| PhaseDetector::load(d, Device::Cpu).map(Box::new);
        Ok(match spec {
            PhaseSourceSpec::Tracker => PhaseSource::Tracker(Box::new(tracker)),
            PhaseSourceSpec::Learned(d) => PhaseSource::Learned(load(d)?),
            PhaseSourceSpec::Hybrid(d) => PhaseSource::Hybrid(Box::new(tracker), load(d)?),
        })
    }

    /// Starts a new episode (`tracker`: a fresh tracker, for the sources that use one).
    pub fn restart(&mut self, tracker: PhaseTracker) {
        match self {
            PhaseSource::Tracker(t) => **t = tracker,
            PhaseSource::Learned(d) => d.reset(),
            PhaseSource::Hybrid(t, d) => {
                **t = tracker;
                d.reset();
            }
        }
    }

    /// The learned detector, if the source uses one.
    pub fn detector(&self) -> Option<&PhaseDetector> {
        match self {
            PhaseSource::Tracker(_) => None,
            PhaseSource::Learned(d) | PhaseSource::Hybrid(_, d) => Some(d),
        }
    }

    /// (phase, active) of the step whose observation is `obs`.
    pub fn update(&mut self, obs: &[f32]) -> Result<(Phase, usize), PolicyError> {
        match self {
            PhaseSource::Tracker(t) => Ok(t.update(obs)?),
            PhaseSource::Learned(d) => d.update(obs),
            PhaseSource::Hybrid(t, d) => Ok((t.update(obs)?.0, d.update(obs)?.1)),
        }
    }

    /// Number of objects.
    pub fn objects(&self) -> usize {
        match self {
            PhaseSource::Tracker(t) | PhaseSource::Hybrid(t, _) => t.objects(),
            PhaseSource::Learned(d) => d.objects(),
        }
    }
}

/// Per-step agreement of predicted (phase, active) labels with reference labels.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PhaseAccuracy {
    /// Steps compared.
    pub steps: usize,
    /// Steps with phase and active object both right.
    pub both: usize,
    /// Steps with the phase right.
    pub phase: usize,
    /// Steps with the active object right.
    pub active: usize,
    /// Per reference phase: (steps with both right, steps).
    pub by_phase: [(usize, usize); Phase::COUNT],
}

impl PhaseAccuracy {
    /// Counts one step: `predicted` against `reference`.
    pub fn add(&mut self, predicted: (Phase, usize), reference: (Phase, usize)) {
        let (p, a) = (predicted.0 == reference.0, predicted.1 == reference.1);
        self.steps += 1;
        self.both += (p && a) as usize;
        self.phase += p as usize;
        self.active += a as usize;
        let slot = &mut self.by_phase[reference.0.index() as usize];
        slot.0 += (p && a) as usize;
        slot.1 += 1;
    }

    /// Adds the counts of `other`.
    pub fn merge(&mut self, other: &PhaseAccuracy) {
        self.steps += other.steps;
        self.both += other.both;
        self.phase += other.phase;
        self.active += other.active;
        for (s, o) in self.by_phase.iter_mut().zip(&other.by_phase) {
            s.0 += o.0;
            s.1 += o.1;
        }
    }

    /// Fraction of steps with both labels right (1 when nothing was compared).
    pub fn rate(&self) -> f64 {
        if self.steps == 0 { 1.0 } else { self.both as f64 / self.steps as f64 }
    }
}

/// Copies the detector in `detector` into `policy_dir/phase_detector` (atomically per file), so
/// the `obs+phase` policy in `policy_dir` loads with it as its phase source.
pub fn attach(policy_dir: &Path, detector: &Path) -> Result<(), PolicyError> {
    load_json::<DetectorMeta>(&detector.join(DETECTOR_META))?;
    copy_files(detector, &policy_dir.join(ATTACHED), &[WEIGHTS, DETECTOR_META])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_front_ends_phase_source_resolves_to_the_spec_or_a_clear_error() {
        let dir = std::env::temp_dir().join(format!("wiresort-resolve-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let kind = |s: &str| s.parse::<PhaseSourceKind>().unwrap();
        assert_eq!(PhaseSourceSpec::resolve(None, None).unwrap(), None);
        assert_eq!(
            PhaseSourceSpec::resolve(Some(kind("tracker")), None).unwrap(),
            Some(PhaseSourceSpec::Tracker)
        );
        // A directory without detector.json is refused, by name.
        let err = PhaseSourceSpec::resolve(None, Some(&dir)).unwrap_err().to_string();
        assert!(err.contains(&dir.display().to_string()) && err.contains(DETECTOR_META), "{err}");
        std::fs::write(dir.join(DETECTOR_META), "{}").unwrap();
        assert_eq!(
            PhaseSourceSpec::resolve(None, Some(&dir)).unwrap(),
            Some(PhaseSourceSpec::Learned(dir.clone()))
        );
        assert_eq!(
            PhaseSourceSpec::resolve(Some(kind("hybrid")), Some(&dir)).unwrap(),
            Some(PhaseSourceSpec::Hybrid(dir.clone()))
        );
        assert!(PhaseSourceSpec::resolve(Some(kind("learned")), None).is_err());
        let err = "oracle".parse::<PhaseSourceKind>().unwrap_err().to_string();
        assert!(err.contains("`oracle`") && err.contains("`hybrid`"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
