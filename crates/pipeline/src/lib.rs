//! The whole pipeline as stages, each a run dir under one pipeline dir:
//! `collect/demos.h5` → `phase/` (a learned phase detector, optional) → `bc_NAME/` (MLP-BC,
//! DPFM-BC; an `obs+phase` one with the detector attached) → `residual/`, every policy evaluated
//! as soon as it is trained (`eval_NAME/eval.json`).
//!
//! A finished stage writes `stage.json` holding a content hash of its config and of the stages it
//! depends on; a later run skips a stage whose hash matches, resumes one that was interrupted
//! (the trainers' own `--resume`), and refuses one whose config changed (delete that stage's
//! directory, or choose another pipeline dir). `pipeline.json` holds the resolved config.

pub mod config;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use serde::{Deserialize, Serialize};
use tch::Device;
use wiresort_dataset::{CollectOptions, collect};
use wiresort_env::EnvConfig;
use wiresort_env::rng::derive_seed;
use wiresort_oracle::OracleConfig;
use wiresort_policy::{Condition, EpochMetrics, train_bc, train_dpfm, train_phase};

pub use config::{BcKind, BcStage, PhaseStage, PipelineConfig};

/// Errors of the pipeline.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// The pipeline config is invalid.
    #[error("pipeline config: {0}")]
    Config(String),
    /// A finished stage was produced by another config.
    #[error("{}: stage `{stage}` was finished with another config (hash {found}, now {expected}); delete that directory to redo it, or use another --out", dir.display())]
    Changed {
        /// The stage.
        stage: String,
        /// Its directory.
        dir: PathBuf,
        /// Hash on disk.
        found: String,
        /// Hash of the current config.
        expected: String,
    },
    /// File system.
    #[error("{}: {message}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// A stage failed.
    #[error("stage `{stage}`: {message}")]
    Stage {
        /// The stage.
        stage: String,
        /// Its error.
        message: String,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> PipelineError + '_ {
    move |e| PipelineError::Io { path: path.to_path_buf(), message: e.to_string() }
}

fn stage_err(stage: &str) -> impl FnOnce(String) -> PipelineError + '_ {
    move |message| PipelineError::Stage { stage: stage.to_string(), message }
}

/// The completion marker of a stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct StageMarker {
    stage: String,
    hash: String,
    /// Wall seconds of the run that finished the stage (absent in markers written before the
    /// field existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    seconds: Option<f64>,
    /// Whether that run resumed an interrupted one (its seconds are then the last part only).
    #[serde(default)]
    resumed: bool,
}

/// What happened to a stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Its outputs existed with the same config hash.
    Skipped,
    /// It ran (from the start or resumed).
    Ran,
}

/// Progress callbacks (the CLI draws bars from them).
pub trait Observer: Send {
    /// A stage starts (`resume`: continuing an interrupted run) or is skipped.
    fn stage(&mut self, name: &str, outcome: Option<Outcome>, resume: bool);
    /// A BC epoch finished.
    fn bc_epoch(&mut self, _stage: &str, _m: &EpochMetrics, _epochs: usize) {}
    /// An RL metrics record.
    fn rl_record(&mut self, _stage: &str, _r: &wiresort_rl::Record, _steps: u64) {}
    /// A demo was collected.
    fn demo(&mut self, _done: usize, _total: usize) {}
    /// An evaluation episode of policy `name` finished (`done` of `total`; `successes` so far).
    fn eval_episode(&mut self, _name: &str, _done: usize, _total: usize, _successes: usize) {}
    /// A policy was evaluated.
    fn evaluated(&mut self, _name: &str, _success: f64, _episodes: usize) {}
}

/// The summary of a pipeline run (`eval/summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Config name.
    pub name: String,
    /// Config label.
    pub label: String,
    /// Per policy: (name, success rate, episodes, mean return, mean length).
    pub policies: Vec<PolicyResult>,
    /// The BC stage the residual policy refines, if there is one.
    #[serde(default)]
    pub residual_base: Option<String>,
}

impl Summary {
    /// The result of the policy `name`.
    pub fn policy(&self, name: &str) -> Option<&PolicyResult> {
        self.policies.iter().find(|p| p.name == name)
    }
}

/// One evaluated policy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyResult {
    /// Stage name.
    pub name: String,
    /// Run dir.
    pub run_dir: String,
    /// Success rate (0–1).
    pub success: f64,
    /// Episodes.
    pub episodes: usize,
    /// Mean return.
    pub return_mean: f64,
    /// Mean length.
    pub length_mean: f64,
    /// Index of its first successful evaluation episode (the one the report's rollout shows).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_success: Option<usize>,
}

/// What a stage does, given its directory and the observer.
type StageBody<'b> = dyn FnMut(&Path, &mut dyn Observer) -> Result<(), PipelineError> + 'b;

struct Runner<'a> {
    dir: PathBuf,
    obs: &'a mut dyn Observer,
}

impl Runner<'_> {
    /// Runs `body(stage_dir, observer)` unless the stage is finished with `hash`.
    fn stage(&mut self, name: &str, hash: &str, body: &mut StageBody<'_>) -> Result<Outcome, PipelineError> {
        let sdir = self.dir.join(name);
        let marker = sdir.join("stage.json");
        if marker.is_file() {
            let text = std::fs::read_to_string(&marker).map_err(io(&marker))?;
            let m: StageMarker = serde_json::from_str(&text)
                .map_err(|e| PipelineError::Io { path: marker.clone(), message: format!("invalid: {e}") })?;
            if m.hash == hash {
                self.obs.stage(name, Some(Outcome::Skipped), false);
                return Ok(Outcome::Skipped);
            }
            return Err(PipelineError::Changed {
                stage: name.into(),
                dir: sdir,
                found: m.hash,
                expected: hash.into(),
            });
        }
        let resume = sdir.exists();
        std::fs::create_dir_all(&sdir).map_err(io(&sdir))?;
        self.obs.stage(name, None, resume);
        let start = std::time::Instant::now();
        body(&sdir, &mut *self.obs)?;
        let marker_json = StageMarker {
            stage: name.into(),
            hash: hash.into(),
            seconds: Some(start.elapsed().as_secs_f64()),
            resumed: resume,
        };
        let text =
            serde_json::to_string_pretty(&marker_json).map_err(|e| PipelineError::Config(e.to_string()))?;
        write_atomic(&marker, text.as_bytes())?;
        self.obs.stage(name, Some(Outcome::Ran), resume);
        Ok(Outcome::Ran)
    }
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), PipelineError> {
    wiresort_io::atomic_write(path, bytes)
        .map_err(|e| PipelineError::Io { path: path.to_path_buf(), message: e.to_string() })
}

/// The resolved config of a pipeline dir (its presence marks a directory as a pipeline's).
pub const PIPELINE_JSON: &str = "pipeline.json";

/// Refuses `dir` as a pipeline directory when it exists, is not empty and holds no pipeline
/// (no [`PIPELINE_JSON`]), unless `force`: a pipeline must not write into a user's folder.
pub fn check_dir(dir: &Path, force: bool) -> Result<(), PipelineError> {
    if dir.exists() && !dir.is_dir() {
        return Err(PipelineError::Io {
            path: dir.to_path_buf(),
            message: "is a file; give a directory".into(),
        });
    }
    if force || dir.join(PIPELINE_JSON).is_file() {
        return Ok(());
    }
    wiresort_io::check_run_dir(dir, false, false, PIPELINE_JSON).map_err(|_| PipelineError::Io {
        path: dir.to_path_buf(),
        message: "exists, is not empty and holds no pipeline (pipeline.json); choose another --out, or pass --force to write into it".into(),
    })
}

fn hash_of(parts: &[&serde_json::Value]) -> String {
    wiresort_policy::checkpoint::fnv1a_hex(serde_json::to_string(parts).expect("JSON").as_bytes())
}

/// Removes `dir`'s contents when it holds no resumable state file `state`.
fn fresh_unless_resumable(dir: &Path, state: &str) -> Result<bool, PipelineError> {
    if dir.join(state).is_file() {
        return Ok(true);
    }
    std::fs::remove_dir_all(dir).map_err(io(dir))?;
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    Ok(false)
}

/// Runs (or continues) the pipeline `cfg` in `dir` on `device`.
pub fn run(
    cfg: &PipelineConfig,
    dir: &Path,
    device: Device,
    obs: &mut dyn Observer,
) -> Result<Summary, PipelineError> {
    cfg.validate().map_err(PipelineError::Config)?;
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    // The record of what the directory holds: written now only for a new pipeline, and replaced
    // at the end, once every stage has matched or run with this config (a refused run leaves the
    // record of the results on disk as it was).
    let resolved = serde_json::to_string_pretty(cfg).map_err(|e| PipelineError::Config(e.to_string()))?;
    if !dir.join(PIPELINE_JSON).is_file() {
        write_atomic(&dir.join(PIPELINE_JSON), resolved.as_bytes())?;
    }
    let mut r = Runner { dir: dir.to_path_buf(), obs };
    let env = EnvConfig::for_task(cfg.task, cfg.sticks);
    let env_json = serde_json::to_value(&env).expect("JSON");
    // Collect.
    let c = &cfg.collect;
    let collect_json =
        serde_json::json!({ "collect": c, "sticks": cfg.sticks, "seed": cfg.seed, "env": env_json });
    let collect_hash = hash_of(&[&collect_json]);
    let demos = dir.join("collect").join("demos.h5");
    r.stage("collect", &collect_hash, &mut |sdir, o| {
        let out = sdir.join("demos.h5");
        if out.is_file() {
            return Ok(()); // written atomically: complete, only the marker was missing
        }
        let opts = CollectOptions {
            env: env.clone(),
            oracle: OracleConfig { action_noise: c.action_noise, ..OracleConfig::for_env(&env) },
            order: c.order,
            demos: c.demos,
            seed: derive_seed(cfg.seed, "collect", &[]),
            workers: 0,
            out,
            failures_out: None,
            overwrite: false,
            include: None,
        };
        let done = std::sync::atomic::AtomicUsize::new(0);
        let total = c.demos;
        let report = std::sync::Mutex::new(o);
        // Progress counts the successful episodes (the demos kept), not every episode run.
        collect(&opts, &|ep| {
            if !ep.success {
                return;
            }
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if let Ok(mut o) = report.lock() {
                o.demo(n.min(total), total);
            }
        })
        .map(|_| ())
        .map_err(|e| e.to_string())
        .map_err(stage_err("collect"))
    })?;
    // The learned phase detector.
    let phase_dir = dir.join("phase");
    let phase_hash = match &cfg.phase {
        None => None,
        Some(p) => {
            let h = hash_of(&[&serde_json::to_value(p).expect("JSON"), &collect_hash.clone().into()]);
            r.stage("phase", &h, &mut |sdir, o| {
                let resume = fresh_unless_resumable(sdir, wiresort_policy::fit::TRAIN_STATE)?;
                let train = wiresort_policy::TrainConfig {
                    seed: derive_seed(cfg.seed, "phase", &[]),
                    ..p.config.train.clone()
                };
                let pc = wiresort_policy::PhaseTrainConfig { train, ..p.config.clone() };
                let e = pc.train.epochs;
                train_phase(&demos, sdir, &pc, device, resume, &mut |m| {
                    o.bc_epoch("phase", m, e);
                    std::ops::ControlFlow::Continue(())
                })
                .map(|_| ())
                .map_err(|e| e.to_string())
                .map_err(stage_err("phase"))
            })?;
            Some(h)
        }
    };
    // Behaviour cloning, each policy evaluated once trained.
    let mut results = Vec::new();
    let mut bc_hashes = std::collections::BTreeMap::new();
    for b in &cfg.bc {
        let name = format!("bc_{}", b.name);
        // An `obs+phase` policy takes its phase from the pipeline's detector, when it has one.
        let detector = phase_hash.as_ref().filter(|_| b.kind.condition() == Condition::ObsPhase);
        let mut parts = vec![serde_json::to_value(b).expect("JSON"), collect_hash.clone().into()];
        parts.extend(detector.map(|h| serde_json::Value::from(h.clone())));
        let h = hash_of(&parts.iter().collect::<Vec<_>>());
        bc_hashes.insert(b.name.clone(), h.clone());
        let seed = derive_seed(cfg.seed, "bc", &[]);
        r.stage(&name, &h, &mut |sdir, o| {
            // One training into `out` with `seed` (continued where it has a training state).
            let mut train_one = |out: &Path, seed: u64| -> Result<(), PipelineError> {
                let resume = fresh_unless_resumable(out, wiresort_policy::fit::TRAIN_STATE)?;
                let mut on_epoch = |m: &EpochMetrics, epochs: usize| {
                    o.bc_epoch(&name, m, epochs);
                    std::ops::ControlFlow::Continue(())
                };
                let res = match &b.kind {
                    BcKind::MlpBc(bc) => {
                        let bc = wiresort_policy::BcConfig {
                            train: wiresort_policy::TrainConfig { seed, ..bc.train.clone() },
                            ..bc.clone()
                        };
                        let e = bc.train.epochs;
                        train_bc(&demos, out, &bc, device, resume, &mut |m| on_epoch(m, e))
                    }
                    BcKind::Dpfm(dp) => {
                        let dp = wiresort_policy::DpfmConfig {
                            train: wiresort_policy::TrainConfig { seed, ..dp.train.clone() },
                            ..dp.clone()
                        };
                        let e = dp.train.epochs;
                        train_dpfm(&demos, out, &dp, device, resume, &mut |m| on_epoch(m, e))
                    }
                };
                res.map(|_| ()).map_err(|e| e.to_string()).map_err(stage_err(&name))
            };
            // The detector goes beside the weights of the checkpoint that is loaded.
            let attach = |sdir: &Path| -> Result<(), PipelineError> {
                match detector {
                    Some(_) => wiresort_policy::phase_detector::attach(sdir, &phase_dir)
                        .map_err(|e| e.to_string())
                        .map_err(stage_err(&name)),
                    None => Ok(()),
                }
            };
            if b.members <= 1 {
                train_one(sdir, seed)?;
                return attach(sdir);
            }
            // An ensemble: the members with the seeds seed, seed + 1, … in members/mK, then the
            // ensemble checkpoint over them.
            let dirs: Vec<PathBuf> = (0..b.members)
                .map(|k| sdir.join(wiresort_policy::ensemble_checkpoint::MEMBERS).join(format!("m{k}")))
                .collect();
            for (k, d) in dirs.iter().enumerate() {
                std::fs::create_dir_all(d).map_err(io(d))?;
                train_one(d, seed + k as u64)?;
            }
            wiresort_policy::ensemble_checkpoint::save(sdir, &dirs, true)
                .map_err(|e| e.to_string())
                .map_err(stage_err(&name))?;
            dirs.iter().try_for_each(|d| attach(d))
        })?;
        // Evaluated as soon as it is trained: its numbers do not wait for the residual stage.
        results.push(eval_stage(&mut r, &env, &cfg.eval, &b.name, &dir.join(&name), &h)?);
    }
    // Residual RL.
    if let Some(res) = &cfg.residual {
        let base_hash = bc_hashes[&res.base].clone();
        let rl = wiresort_rl::RlConfig { seed: derive_seed(cfg.seed, "residual", &[]), ..res.config.clone() };
        let h = hash_of(&[
            &serde_json::to_value(&rl).expect("JSON"),
            &base_hash.into(),
            &res.base.clone().into(),
        ]);
        let base_dir = dir.join(format!("bc_{}", res.base));
        r.stage("residual", &h, &mut |sdir, o| {
            let resume = fresh_unless_resumable(sdir, wiresort_rl::train::STATE_JSON)?;
            let spec = wiresort_rl::RunSpec {
                dataset: demos.clone(),
                base: Some(base_dir.clone()),
                out: sdir.to_path_buf(),
                config: rl.clone(),
                device,
                resume,
                phase_detector: None,
            };
            wiresort_rl::train(&spec, &mut |rec| {
                o.rl_record("residual", rec, rl.steps);
                std::ops::ControlFlow::Continue(())
            })
            .map(|_| ())
            .map_err(|e| e.to_string())
            .map_err(stage_err("residual"))
        })?;
        results.push(eval_stage(&mut r, &env, &cfg.eval, "residual", &dir.join("residual"), &h)?);
    }
    let summary = Summary {
        name: cfg.name.clone(),
        label: cfg.label.clone(),
        policies: results,
        residual_base: cfg.residual.as_ref().map(|r| r.base.clone()),
    };
    let path = dir.join("summary.json");
    let text = serde_json::to_string_pretty(&summary).map_err(|x| PipelineError::Config(x.to_string()))?;
    write_atomic(&path, text.as_bytes())?;
    write_atomic(&dir.join(PIPELINE_JSON), resolved.as_bytes())?;
    Ok(summary)
}

/// The `eval_NAME` stage of the policy in `run_dir` (whose stage hash is `h`): `e.episodes`
/// held-out episodes, then its row of the summary.
fn eval_stage(
    r: &mut Runner<'_>,
    env: &EnvConfig,
    e: &config::EvalStage,
    name: &str,
    run_dir: &Path,
    h: &str,
) -> Result<PolicyResult, PipelineError> {
    let stage = format!("eval_{name}");
    let eh = hash_of(&[&serde_json::to_value(e).expect("JSON"), &h.into()]);
    r.stage(&stage, &eh, &mut |sdir, o| {
        let (done, ok) = (AtomicUsize::new(0), AtomicUsize::new(0));
        let report = {
            let o = std::sync::Mutex::new(&mut *o);
            evaluate(run_dir, env, e.episodes, e.seed, &|r| {
                let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                let k = ok.fetch_add(usize::from(r.success), Ordering::Relaxed) + usize::from(r.success);
                if let Ok(mut o) = o.lock() {
                    o.eval_episode(name, n, e.episodes, k);
                }
            })
            .map_err(stage_err(&stage))?
        };
        let text = serde_json::to_string_pretty(&report).map_err(|x| PipelineError::Config(x.to_string()))?;
        write_atomic(&sdir.join("eval.json"), text.as_bytes())?;
        o.evaluated(name, report.success_rate, report.episodes);
        Ok(())
    })?;
    let path = r.dir.join(&stage).join("eval.json");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).map_err(io(&path))?)
        .map_err(|x| PipelineError::Io { path: path.clone(), message: x.to_string() })?;
    let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    Ok(PolicyResult {
        name: name.to_string(),
        run_dir: run_dir.display().to_string(),
        success: f("success_rate"),
        episodes: v["episodes"].as_u64().unwrap_or(0) as usize,
        return_mean: f("return_mean"),
        length_mean: f("length_mean"),
        first_success: v["per_episode"]
            .as_array()
            .and_then(|eps| eps.iter().position(|ep| ep["success"].as_bool() == Some(true))),
    })
}

/// Evaluates a BC or RL run dir on `episodes` held-out episodes (2 workers); `on_done` sees
/// every finished episode.
pub fn evaluate(
    run_dir: &Path,
    env: &EnvConfig,
    episodes: usize,
    seed: u64,
    on_done: &(dyn Fn(&wiresort_eval::EpisodeResult) + Sync),
) -> Result<wiresort_eval::EvalReport, String> {
    wiresort_rl::evaluate_dir(run_dir, env, episodes, seed, 2, None, on_done).map_err(|e| e.to_string())
}
