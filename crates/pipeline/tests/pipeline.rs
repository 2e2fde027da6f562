//! The pipeline end to end on a tiny config: every stage runs once (each policy evaluated as
//! soon as it is trained), a re-run skips them all, an interrupted residual stage resumes while
//! finished stages are skipped, a changed config is refused with the stage named.

use std::path::PathBuf;

use tch::Device;
use wiresort_pipeline::{Observer, Outcome, PipelineConfig, PipelineError, run};

/// Records (stage, outcome) pairs.
#[derive(Default)]
struct Log(Vec<(String, Outcome, bool)>);

impl Observer for Log {
    fn stage(&mut self, name: &str, outcome: Option<Outcome>, resume: bool) {
        if let Some(o) = outcome {
            self.0.push((name.into(), o, resume));
        }
    }
}

fn tiny() -> PipelineConfig {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/tiny.json");
    PipelineConfig::load(p.to_str().unwrap()).unwrap()
}

/// Every `*.tmp` file under `dir`.
fn temps(dir: &std::path::Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(temps(&p));
        } else if p.to_string_lossy().ends_with(".tmp") {
            out.push(p);
        }
    }
    out
}

#[test]
fn a_folder_of_other_files_is_not_a_pipeline_dir() {
    let d = std::env::temp_dir().join(format!("wiresort-pipeline-foreign-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    wiresort_pipeline::check_dir(&d, false).unwrap(); // empty
    std::fs::write(d.join("thesis.tex"), b"mine").unwrap();
    let e = wiresort_pipeline::check_dir(&d, false).unwrap_err().to_string();
    assert!(e.contains("holds no pipeline") && e.contains("--force"), "{e}");
    wiresort_pipeline::check_dir(&d, true).unwrap();
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn stages_run_once_skip_resume_and_refuse_a_changed_config() {
    let d = std::env::temp_dir().join(format!("wiresort-pipeline-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    let cfg = tiny();
    let mut log = Log::default();
    let s = run(&cfg, &d, Device::Cpu, &mut log).unwrap();
    let names: Vec<&str> = log.0.iter().map(|x| x.0.as_str()).collect();
    assert_eq!(names, ["collect", "bc_mlp", "eval_mlp", "bc_dpfm", "eval_dpfm", "residual", "eval_residual"]);
    assert!(log.0.iter().all(|x| x.1 == Outcome::Ran && !x.2));
    assert_eq!(s.policies.len(), 3);
    assert_eq!(s.residual_base.as_deref(), Some("mlp"));
    assert!(temps(&d).is_empty(), "temporary files left: {:?}", temps(&d));
    wiresort_pipeline::check_dir(&d, false).unwrap();
    assert!(s.policies.iter().all(|p| p.episodes == 3 && (0.0..=1.0).contains(&p.success)));
    // Everything finished: a second run skips every stage and reports the same summary.
    let mut again = Log::default();
    assert_eq!(run(&cfg, &d, Device::Cpu, &mut again).unwrap(), s);
    assert!(again.0.iter().all(|x| x.1 == Outcome::Skipped));
    // A kill during the residual stage: its marker is gone, its last checkpoint is there.
    std::fs::remove_file(d.join("residual/stage.json")).unwrap();
    std::fs::remove_dir_all(d.join("eval_residual")).unwrap();
    let mut resumed = Log::default();
    run(&cfg, &d, Device::Cpu, &mut resumed).unwrap();
    let ran: Vec<(&str, bool)> =
        resumed.0.iter().filter(|x| x.1 == Outcome::Ran).map(|x| (x.0.as_str(), x.2)).collect();
    assert_eq!(ran, [("residual", true), ("eval_residual", false)]);
    // Another residual config: the finished stage refuses instead of silently mixing results.
    let mut changed = cfg.clone();
    changed.residual.as_mut().unwrap().config.alpha = 0.3;
    match run(&changed, &d, Device::Cpu, &mut Log::default()) {
        Err(PipelineError::Changed { stage, .. }) => assert_eq!(stage, "residual"),
        other => panic!("expected a changed-config error, got {other:?}"),
    }
    // ... and leaves the directory's record of its config as it was.
    let stored: PipelineConfig =
        serde_json::from_str(&std::fs::read_to_string(d.join("pipeline.json")).unwrap()).unwrap();
    assert_eq!(stored, cfg);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn the_wire_task_runs_through_every_stage() {
    // The tiny config on wires (`"task": "cables"`): collect, both BC trainers (the MLP as an
    // ensemble of two, which the residual stage then takes as its base), the residual stage on
    // the wire env and the evaluations, and the checkpoints know their task.
    let d = std::env::temp_dir().join(format!("wiresort-pipeline-wires-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    let mut cfg = tiny();
    cfg.task = wiresort_env::TaskKind::Cables;
    cfg.collect.demos = 2;
    cfg.eval.episodes = 1;
    cfg.bc[0].members = 2;
    let s = run(&cfg, &d, Device::Cpu, &mut Log::default()).unwrap();
    assert_eq!(s.policies.len(), 3);
    let meta = wiresort_policy::checkpoint::load_meta(&d.join("bc_mlp")).unwrap();
    assert_eq!(meta.members, ["members/m0", "members/m1"]);
    wiresort_pipeline::check_dir(&d, false).unwrap();
    for p in &s.policies {
        let task = wiresort_rl::policy::run_task(std::path::Path::new(&p.run_dir)).unwrap();
        assert_eq!(task.task, wiresort_env::TaskKind::Cables, "{}", p.name);
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_phase_stage_trains_a_detector_that_the_obs_phase_policies_carry() {
    // A detector trained on the pipeline's demos goes into `phase/` and beside the weights of
    // the `obs+phase` MLP (not of the `obs` DPFM); the policy's stage depends on it.
    let d = std::env::temp_dir().join(format!("wiresort-pipeline-phase-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/tiny_phase.json");
    let cfg = PipelineConfig::load(p.to_str().unwrap()).unwrap();
    let mut log = Log::default();
    let s = run(&cfg, &d, Device::Cpu, &mut log).unwrap();
    let names: Vec<&str> = log.0.iter().map(|x| x.0.as_str()).collect();
    assert_eq!(names, ["collect", "phase", "bc_mlp", "eval_mlp", "bc_dpfm", "eval_dpfm"]);
    assert_eq!(s.policies.len(), 2);
    let attached = d.join("bc_mlp").join(wiresort_policy::phase_detector::ATTACHED);
    assert_eq!(
        std::fs::read(attached.join("model.safetensors")).unwrap(),
        std::fs::read(d.join("phase/model.safetensors")).unwrap()
    );
    assert!(!d.join("bc_dpfm").join(wiresort_policy::phase_detector::ATTACHED).exists());
    // Without the detector the obs+phase policy would be another policy: its stage refuses.
    let mut without = cfg.clone();
    without.phase = None;
    match run(&without, &d, Device::Cpu, &mut Log::default()) {
        Err(PipelineError::Changed { stage, .. }) => assert_eq!(stage, "bc_mlp"),
        other => panic!("expected a changed-config error, got {other:?}"),
    }
    std::fs::remove_dir_all(&d).ok();
}
