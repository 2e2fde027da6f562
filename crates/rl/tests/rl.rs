//! Residual TD3 and SAC end to end on a tiny task: reproducible metrics, a critic that learns,
//! exact kill-and-resume, a NaN stop that keeps the last checkpoint, a zero residual that executes
//! the base exactly, and a policy that refuses another observation layout.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use tch::{Device, Tensor};
use wiresort_dataset::{CollectOptions, collect};
use wiresort_env::{Action, EnvConfig, ObsLayout, WireSortEnv};
use wiresort_oracle::{OracleConfig, OrderMode};
use wiresort_policy::{BcConfig, MlpConfig, Policy, TrainConfig, load_policy, train_bc};
use wiresort_rl::train::{METRICS, STATE_JSON};
use wiresort_rl::{Algo, Precision, Record, RlConfig, RlError, RlPolicy, RunSpec, Schedule, train};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wiresort-rl-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Three N = 1 demos with a 120-step horizon and a 1-epoch MLP-BC base trained on them.
fn fixture(d: &Path) -> (PathBuf, PathBuf) {
    let data = d.join("demos.h5");
    let opts = CollectOptions {
        env: EnvConfig { horizon: 120, ..EnvConfig::for_sticks(1) },
        oracle: OracleConfig::default(),
        order: OrderMode::Fixed,
        demos: 3,
        seed: 5,
        workers: 1,
        out: data.clone(),
        failures_out: None,
        overwrite: false,
        include: None,
    };
    collect(&opts, &|_| {}).unwrap();
    let base = d.join("base");
    let cfg = BcConfig {
        mlp: MlpConfig { hidden: vec![32, 32], ..MlpConfig::default() },
        train: TrainConfig { epochs: 1, batch_size: 64, threads: 1, ..TrainConfig::default() },
        ..BcConfig::default()
    };
    train_bc(&data, &base, &cfg, Device::Cpu, false, &mut |_| ControlFlow::Continue(())).unwrap();
    (data, base)
}

fn tiny(algo: Algo) -> RlConfig {
    let c = RlConfig {
        hidden: vec![32, 32],
        batch_size: 32,
        buffer_capacity: 5_000,
        learning_starts: 100,
        warmup_steps: 200,
        steps: 600,
        log_every: 100,
        eval_every: 300,
        eval_episodes: 1,
        checkpoint_every: 150,
        threads: 1,
        envs: 1,
        precision: Precision::F32,
        ..RlConfig::cpu()
    };
    match algo {
        Algo::ResidualTd3 => c,
        Algo::Sac => RlConfig { algo, alpha: 1.0, critics: 2, ..c },
    }
}

fn spec(data: &Path, base: Option<&Path>, out: &Path, config: RlConfig, resume: bool) -> RunSpec {
    RunSpec {
        dataset: data.to_path_buf(),
        base: base.map(Path::to_path_buf),
        out: out.to_path_buf(),
        config,
        device: Device::Cpu,
        resume,
        phase_detector: None,
    }
}

fn go(s: &RunSpec) -> Result<wiresort_rl::RunSummary, RlError> {
    train(s, &mut |_| ControlFlow::Continue(()))
}

/// The metrics records without the wall-clock field.
fn records(out: &Path) -> Vec<Record> {
    std::fs::read_to_string(out.join(METRICS))
        .unwrap()
        .lines()
        .map(|l| match serde_json::from_str(l).unwrap() {
            Record::Train(t) => {
                Record::Train(wiresort_rl::train::TrainRecord { steps_per_s: 0.0, wall_s: 0.0, ..t })
            }
            e => e,
        })
        .collect()
}

fn actor_bytes(out: &Path) -> Vec<u8> {
    std::fs::read(out.join("actor.safetensors")).unwrap()
}

#[test]
fn residual_td3_is_reproducible_learns_and_resumes_exactly() {
    let d = dir("td3");
    let (data, base) = fixture(&d);
    let (a, b, c) = (d.join("a"), d.join("b"), d.join("c"));
    let sa = go(&spec(&data, Some(&base), &a, tiny(Algo::ResidualTd3), false)).unwrap();
    assert_eq!(sa.env_steps, 600);
    go(&spec(&data, Some(&base), &b, tiny(Algo::ResidualTd3), false)).unwrap();
    let ra = records(&a);
    let rb = records(&b);
    for (x, y) in ra.iter().zip(&rb) {
        assert_eq!(x, y, "same seed, same metrics");
    }
    assert_eq!(ra.len(), rb.len());
    assert!(actor_bytes(&a) == actor_bytes(&b), "same seed, same actor");
    // The critic learns: its loss falls from the first window with updates to the last.
    let losses: Vec<f64> = ra
        .iter()
        .filter_map(|r| {
            if let Record::Train(t) = r { (t.critic_updates > 0).then_some(t.critic_loss) } else { None }
        })
        .collect();
    assert!(losses.len() >= 3 && losses.last().unwrap() < &losses[0], "critic loss {losses:?}");
    assert!(ra.iter().any(|r| matches!(r, Record::Eval(_))), "periodic evaluation recorded");
    // Beside metrics.jsonl, one TensorBoard event file with a record per metrics line (and its
    // header): every line's numbers as scalars (tests/python/test_tensorboard.py reads them).
    let events: Vec<_> = std::fs::read_dir(&a)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(wiresort_io::metrics::EVENTS_PREFIX))
        .collect();
    assert_eq!(events.len(), 1, "one event file per training process");
    let bytes = std::fs::read(events[0].path()).unwrap();
    let mut at = 0;
    let mut n = 0;
    while at < bytes.len() {
        at += 16 + u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize;
        n += 1;
    }
    assert_eq!((at, n), (bytes.len(), ra.len() + 1), "whole records: the header and one per line");
    // Kill after 400 steps (after at least one checkpoint), resume, compare with the whole run.
    let stop = go_until(&spec(&data, Some(&base), &c, tiny(Algo::ResidualTd3), false), 400);
    assert!(stop.stopped && c.join(STATE_JSON).exists());
    let e = go(&spec(&data, Some(&base), &c, RlConfig { alpha: 0.3, ..tiny(Algo::ResidualTd3) }, true))
        .unwrap_err();
    assert!(e.to_string().contains("rl.alpha"), "resume with another config: {e}");
    go(&spec(&data, Some(&base), &c, tiny(Algo::ResidualTd3), true)).unwrap();
    assert_eq!(records(&c), ra, "resumed metrics equal the uninterrupted run's");
    assert!(actor_bytes(&c) == actor_bytes(&a), "resumed actor equals the uninterrupted run's");
    // A finished run can be extended: `steps` may change on resume, the config records it.
    let longer = RlConfig { steps: 700, ..tiny(Algo::ResidualTd3) };
    assert_eq!(go(&spec(&data, Some(&base), &c, longer, true)).unwrap().env_steps, 700);
    let stored = std::fs::read_to_string(c.join("config.json")).unwrap();
    assert!(stored.contains("\"steps\": 700"), "extended config recorded: {stored}");
    // A fresh run refuses a directory that already holds one.
    assert!(go(&spec(&data, Some(&base), &a, tiny(Algo::ResidualTd3), false)).is_err());
    std::fs::remove_dir_all(d).ok();
}

/// Several environments share one batched base and one actor forward per step: the run is
/// reproducible, resumes exactly, and collects from every environment.
#[test]
fn parallel_environments_are_reproducible_and_resume_exactly() {
    let d = dir("envs");
    let (data, base) = fixture(&d);
    let cfg =
        RlConfig { envs: 3, steps: 700, eval_every: 0, checkpoint_every: 100, ..tiny(Algo::ResidualTd3) };
    let (a, b, c) = (d.join("a"), d.join("b"), d.join("c"));
    assert!(go(&spec(&data, Some(&base), &a, cfg.clone(), false)).unwrap().env_steps >= 700);
    go(&spec(&data, Some(&base), &b, cfg.clone(), false)).unwrap();
    let ra = records(&a);
    assert_eq!(ra, records(&b), "same seed, same metrics");
    assert!(actor_bytes(&a) == actor_bytes(&b), "same seed, same actor");
    let Some(Record::Train(last)) = ra.last() else { panic!("no record") };
    assert!(last.episodes >= 3 && last.critic_updates > 0, "{last:?}");
    let stop = go_until(&spec(&data, Some(&base), &c, cfg.clone(), false), 600);
    assert!(stop.stopped && c.join(STATE_JSON).exists());
    go(&spec(&data, Some(&base), &c, cfg, true)).unwrap();
    assert_eq!(records(&c), ra, "resumed metrics equal the uninterrupted run's");
    assert!(actor_bytes(&c) == actor_bytes(&a), "resumed actor equals the uninterrupted run's");
    std::fs::remove_dir_all(d).ok();
}

fn go_until(s: &RunSpec, steps: u64) -> wiresort_rl::RunSummary {
    train(s, &mut |r| match r {
        Record::Train(t) if t.env_steps >= steps => ControlFlow::Break(()),
        _ => ControlFlow::Continue(()),
    })
    .unwrap()
}

#[test]
fn the_residual_scale_ramps_after_the_warm_up_and_critics_may_be_wider() {
    let d = dir("ramp");
    let (data, base) = fixture(&d);
    let out = d.join("run");
    let cfg = RlConfig {
        alpha_schedule: Schedule::Linear { from: 0.0, steps: 200 },
        explore_schedule: Schedule::Linear { from: 0.5, steps: 200 },
        critic_hidden: vec![48],
        eval_every: 0,
        ..tiny(Algo::ResidualTd3)
    };
    go(&spec(&data, Some(&base), &out, cfg.clone(), false)).unwrap();
    let l1: Vec<(u64, f64)> = records(&out)
        .iter()
        .filter_map(|r| if let Record::Train(t) = r { Some((t.env_steps, t.residual_l1)) } else { None })
        .collect();
    // α is 0 through the 200-step warm-up (the base acts alone, bit for bit), then grows.
    for &(step, v) in &l1 {
        if step <= cfg.warmup_steps {
            assert_eq!(v, 0.0, "step {step}: {l1:?}");
        }
    }
    assert!(l1.last().unwrap().1 > 0.0, "{l1:?}");
    let meta = wiresort_rl::policy::load_meta(&out).unwrap();
    assert_eq!((meta.alpha, meta.critic_hidden.as_slice()), (cfg.alpha, &[48][..]));
    // The critic file holds the wider critic and loads with the policy.
    let critic = Tensor::read_safetensors(out.join("critic.safetensors")).unwrap();
    assert!(critic.iter().any(|(_, t)| t.size().contains(&48)), "critic widths");
    RlPolicy::load(&out, Device::Cpu, &ObsLayout::new(1)).unwrap();
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn a_zero_residual_acts_exactly_like_the_base_and_layouts_are_checked() {
    let d = dir("zero");
    let (data, base) = fixture(&d);
    let out = d.join("run");
    go(&spec(
        &data,
        Some(&base),
        &out,
        RlConfig { steps: 150, eval_every: 0, ..tiny(Algo::ResidualTd3) },
        false,
    ))
    .unwrap();
    // Zero the actor's head: tanh(0) = 0, so every action must be the base's, bit for bit.
    let w = out.join("actor.safetensors");
    let named: Vec<(String, Tensor)> = Tensor::read_safetensors(&w)
        .unwrap()
        .into_iter()
        .map(|(k, t)| if k.starts_with("l2.") { (k, t.zeros_like()) } else { (k, t) })
        .collect();
    Tensor::write_safetensors(&named, &w).unwrap();
    let layout = ObsLayout::new(1);
    let mut p = RlPolicy::load(&out, Device::Cpu, &layout).unwrap();
    let mut q = load_policy(&base, Device::Cpu, &layout).unwrap();
    let mut env = WireSortEnv::new(EnvConfig::for_sticks(1)).unwrap();
    let mut obs = env.reset(11).unwrap();
    p.reset(3);
    q.reset(3);
    for _ in 0..40 {
        let (x, y) = (p.act(&obs).unwrap(), q.act(&obs).unwrap());
        assert_eq!(x.map(f32::to_bits), y.map(f32::to_bits));
        obs = env.step(&Action(x)).unwrap().obs;
    }
    let e = RlPolicy::load(&out, Device::Cpu, &ObsLayout::new(2)).unwrap_err().to_string();
    assert!(e.contains("rl_policy.json") && e.contains("60 values"), "{e}");
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn sac_runs_without_a_base_and_a_nan_stops_keeping_the_last_checkpoint() {
    let d = dir("sac");
    let (data, base) = fixture(&d);
    let out = d.join("sac");
    go(&spec(&data, None, &out, RlConfig { steps: 300, eval_every: 0, ..tiny(Algo::Sac) }, false)).unwrap();
    let r = records(&out);
    let Some(Record::Train(last)) = r.last() else { panic!("no record") };
    assert!(last.actor_updates > 0 && last.temperature > 0.0 && last.critic_loss.is_finite());
    assert!(
        go(&spec(&data, Some(&base), &d.join("x"), tiny(Algo::Sac), false)).is_err(),
        "SAC takes no base"
    );
    // An absurd learning rate blows the critic up after the first checkpoint.
    let bad = RlConfig {
        critic_lr: 1e30,
        learning_starts: 250,
        checkpoint_every: 100,
        eval_every: 0,
        ..tiny(Algo::ResidualTd3)
    };
    let out = d.join("nan");
    let e = go(&spec(&data, Some(&base), &out, bad, false)).unwrap_err();
    assert!(matches!(e, RlError::NonFinite { .. }), "{e}");
    assert!(
        e.to_string().contains("loss is not finite") && e.to_string().contains("last good checkpoint"),
        "{e}"
    );
    assert!(out.join(STATE_JSON).exists() && RlPolicy::load(&out, Device::Cpu, &ObsLayout::new(1)).is_ok());
    std::fs::remove_dir_all(d).ok();
}
