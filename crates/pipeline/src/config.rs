//! Pipeline configs: typed, with the embedded `quick`, `n1`, `n1_200`, `n2`, `cables1`, `cables2`, `cables3`.

use serde::{Deserialize, Serialize};
use wiresort_env::TaskKind;
use wiresort_oracle::OrderMode;
use wiresort_policy::{BcConfig, Condition, DpfmConfig, PhaseTrainConfig};
use wiresort_rl::RlConfig;

use crate::PipelineError;

/// The embedded configs by name.
pub const EMBEDDED: [(&str, &str); 7] = [
    ("quick", include_str!("../configs/quick.json")),
    ("n1", include_str!("../configs/n1.json")),
    ("n1_200", include_str!("../configs/n1_200.json")),
    ("n2", include_str!("../configs/n2.json")),
    ("cables1", include_str!("../configs/cables1.json")),
    ("cables2", include_str!("../configs/cables2.json")),
    ("cables3", include_str!("../configs/cables3.json")),
];

/// A whole pipeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineConfig {
    /// Short name (the default output directory is `runs/pipeline-NAME`).
    pub name: String,
    /// What the run is, printed at the start and in the report (its data and training budgets).
    pub label: String,
    /// The task (`sticks` when left out; `cables` for wires, with their default config).
    #[serde(default, skip_serializing_if = "TaskKind::is_sticks")]
    pub task: TaskKind,
    /// Objects (sticks, or wires with `"task": "cables"`).
    pub sticks: usize,
    /// Run seed: every stage derives its own from it.
    pub seed: u64,
    /// Demonstration collection.
    pub collect: CollectStage,
    /// A learned phase detector trained on the demos; every `obs+phase` policy of the pipeline
    /// then takes its phase context from it instead of the heuristic tracker.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<PhaseStage>,
    /// Behaviour-cloning policies (each its own stage).
    pub bc: Vec<BcStage>,
    /// Residual TD3 on one of the BC policies.
    pub residual: Option<ResidualStage>,
    /// Final evaluation of every policy.
    pub eval: EvalStage,
}

/// Demonstration collection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollectStage {
    /// Successful demos to keep.
    pub demos: usize,
    /// Stick order mode.
    pub order: OrderMode,
    /// DART-style Gaussian noise on executed actions (labels stay the expert's).
    pub action_noise: f64,
}

/// The learned phase detector (`wiresort train phase`), trained on the collected demos into
/// `phase/` and attached to every `obs+phase` BC policy's checkpoint (`phase_detector/`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseStage {
    /// Detector network and training (missing fields: the `train phase` defaults, a GRU of 128
    /// for 30 epochs).
    #[serde(default)]
    pub config: PhaseTrainConfig,
}

/// Which BC trainer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", content = "config", rename_all = "snake_case")]
pub enum BcKind {
    /// MLP-BC.
    MlpBc(BcConfig),
    /// DPFM-BC.
    Dpfm(DpfmConfig),
}

/// One behaviour-cloning stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BcStage {
    /// Stage name (run dir `bc_NAME`).
    pub name: String,
    /// Trainer and its config.
    #[serde(flatten)]
    pub kind: BcKind,
    /// Networks trained (seeds seed, seed + 1, …) and acting as one ensemble (their mean action;
    /// `wiresort ensemble`): 1, the default, for a single network (left out of the JSON then, so
    /// stage hashes from before it are unchanged).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub members: usize,
}

impl BcKind {
    /// What the policy is conditioned on.
    pub fn condition(&self) -> Condition {
        match self {
            BcKind::MlpBc(c) => c.condition,
            BcKind::Dpfm(c) => c.condition,
        }
    }
}

fn one() -> usize {
    1
}

fn is_one(v: &usize) -> bool {
    *v == 1
}

/// Residual TD3.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResidualStage {
    /// Name of the BC stage whose policy is the frozen base.
    pub base: String,
    /// RL config (missing fields: the CPU preset).
    pub config: RlConfig,
}

/// Evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalStage {
    /// Episodes per policy.
    pub episodes: usize,
    /// Evaluation seed (held-out resets).
    pub seed: u64,
}

impl PipelineConfig {
    /// An embedded config by name, or a JSON file.
    pub fn load(name_or_file: &str) -> Result<Self, PipelineError> {
        let (text, source) = match EMBEDDED.iter().find(|(n, _)| *n == name_or_file) {
            Some((_, t)) => (t.to_string(), format!("embedded config `{name_or_file}`")),
            None => {
                let p = std::path::Path::new(name_or_file);
                if !p.is_file() {
                    let names: Vec<&str> = EMBEDDED.iter().map(|(n, _)| *n).collect();
                    return Err(PipelineError::Config(format!(
                        "`{name_or_file}` is neither an embedded config ({}) nor a file",
                        names.join(", ")
                    )));
                }
                let t = std::fs::read_to_string(p)
                    .map_err(|e| PipelineError::Config(format!("{}: {e}", p.display())))?;
                (t, p.display().to_string())
            }
        };
        let c: Self =
            serde_json::from_str(&text).map_err(|e| PipelineError::Config(format!("{source}: {e}")))?;
        c.validate().map_err(|e| PipelineError::Config(format!("{source}: {e}")))?;
        Ok(c)
    }

    /// Cross-field checks.
    pub fn validate(&self) -> Result<(), String> {
        let mut names: Vec<&str> = self.bc.iter().map(|b| b.name.as_str()).collect();
        names.sort_unstable();
        if names.windows(2).any(|w| w[0] == w[1]) {
            return Err("`bc` stage names must be distinct".into());
        }
        if let Some(r) = &self.residual {
            if !names.contains(&r.base.as_str()) {
                return Err(format!("`residual.base` names `{}`, which is not a `bc` stage", r.base));
            }
            r.config.validate().map_err(|e| e.to_string())?;
        }
        if self.bc.iter().any(|b| b.members == 0) {
            return Err("`members` of a `bc` stage must be ≥ 1".into());
        }
        if self.phase.is_some() && !self.bc.iter().any(|b| b.kind.condition() == Condition::ObsPhase) {
            return Err("`phase` trains a detector for `obs+phase` policies, and no `bc` stage is one".into());
        }
        if self.sticks == 0 || self.collect.demos == 0 || self.eval.episodes == 0 {
            return Err("`sticks`, `collect.demos` and `eval.episodes` must be ≥ 1".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_configs_parse_and_unknown_keys_are_named() {
        for (n, _) in EMBEDDED {
            let c = PipelineConfig::load(n).unwrap();
            assert_eq!(c.name, n);
        }
        // The study's budget trains its MLP as an ensemble of three chunked networks with a
        // two-component mixture head, keeping their last epochs; a single network's stage serialises as before the field existed.
        let c = PipelineConfig::load("n1_200").unwrap();
        assert_eq!(c.bc[0].members, 3);
        let BcKind::MlpBc(bc) = &c.bc[0].kind else { panic!("the n1_200 mlp stage is MLP-BC") };
        assert_eq!(bc.train.keep, wiresort_policy::Keep::Last);
        assert_eq!(bc.mlp.chunk, Some(wiresort_policy::chunks::ActionChunk { horizon: 4, exec: 3 }));
        assert_eq!(bc.mlp.head, wiresort_policy::head::ActionHead::Gmm { modes: 2 });
        let n1 = PipelineConfig::load("n1").unwrap();
        assert!(!serde_json::to_string(&n1.bc[0]).unwrap().contains("members"));
        let mut v: serde_json::Value = serde_json::from_str(EMBEDDED[0].1).unwrap();
        v["colect"] = serde_json::json!({});
        let e = serde_json::from_value::<PipelineConfig>(v).unwrap_err().to_string();
        assert!(e.contains("colect"), "{e}");
        // A detector no policy reads is refused; cables2 feeds its obs+phase DPFM from one.
        let c2 = PipelineConfig::load("cables2").unwrap();
        assert!(c2.phase.is_some() && c2.bc.iter().any(|b| b.kind.condition() == Condition::ObsPhase));
        let mut c = PipelineConfig::load("n1").unwrap();
        c.phase = c2.phase.clone();
        let e = c.validate().unwrap_err();
        assert!(e.contains("`phase`") && e.contains("obs+phase"), "{e}");
        let e = PipelineConfig::load("nope").unwrap_err().to_string();
        assert!(e.contains("quick, n1, n1_200, n2"), "{e}");
    }
}
