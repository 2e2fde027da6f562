//! DPFM-BC: reproducible training and sampling, exact resume with the EMA, checkpoints that
//! refuse another observation layout or a mismatched network, and a policy that acts in chunks.

mod common;

use std::ops::ControlFlow;
use std::path::Path;

use common::{dataset, dir};
use tch::Device;
use wiresort_env::ObsLayout;
use wiresort_policy::{
    ChunkConfig, Condition, DpfmConfig, DpfmModel, DpfmPolicy, NoiseMode, Policy, TrainConfig, UnetConfig,
    load_policy, load_policy_batch, train_dpfm,
};

fn tiny(condition: Condition, epochs: usize) -> DpfmConfig {
    DpfmConfig {
        condition,
        model: DpfmModel {
            unet: UnetConfig {
                channels: vec![16, 32],
                kernel: 3,
                groups: 4,
                time_embed: 16,
                cond_mlp: vec![32],
                object_encoder: None,
            },
            chunk: ChunkConfig { horizon: 5, exec: 2, steps: 3 },
        },
        train: TrainConfig { epochs, batch_size: 64, threads: 1, lr: 1e-3, ..TrainConfig::default() },
        ..DpfmConfig::default()
    }
}

fn train(data: &Path, out: &Path, cfg: &DpfmConfig, resume: bool) -> wiresort_policy::TrainReport {
    train_dpfm(data, out, cfg, Device::Cpu, resume, &mut |_| ControlFlow::Continue(())).unwrap()
}

fn rollout(p: &mut dyn Policy, seed: u64) -> Vec<u32> {
    p.reset(seed);
    (0..7)
        .flat_map(|t| {
            let obs: Vec<f32> = (0..60).map(|i| ((i + t) as f32 * 0.37).sin()).collect();
            p.act(&obs).unwrap()
        })
        .map(f32::to_bits)
        .collect()
}

#[test]
fn same_seed_same_weights_and_samples_and_layout_is_checked() {
    let d = dir("dpfm-repro");
    let data = dataset(&d, 1, 2);
    for cond in [Condition::Obs, Condition::ObsPhase] {
        let (a, b) = (d.join(format!("a-{}", cond.name())), d.join(format!("b-{}", cond.name())));
        train(&data, &a, &tiny(cond, 1), false);
        train(&data, &b, &tiny(cond, 1), false);
        let w = |p: &Path| std::fs::read(p.join("model.safetensors")).unwrap();
        assert!(w(&a) == w(&b), "same seed, same EMA weights ({})", cond.name());
        let mut p = DpfmPolicy::load(&a, Device::Cpu).unwrap();
        let mut q = load_policy(&b, Device::Cpu, &ObsLayout::new(1)).unwrap();
        let (x, y) = (rollout(&mut p, 5), rollout(q.as_mut(), 5));
        assert_eq!(x, y, "same checkpoint and episode seed, same actions");
        assert_ne!(x, rollout(&mut p, 6), "another episode seed samples other chunks");
        assert!(x.iter().all(|&v| (-1.0..=1.0).contains(&f32::from_bits(v))));
        // Executing fewer actions per chunk re-plans more often: other actions from step E on.
        p.set_execution(Some(1), None).unwrap();
        let z = rollout(&mut p, 5);
        assert_eq!(z[..7], x[..7], "the first action comes from the same first chunk");
        assert_ne!(z, x);
        assert!(p.set_execution(Some(6), None).is_err(), "exec beyond the horizon of 5");
        p.set_execution(Some(2), None).unwrap();
        // Noise modes: one draw per episode makes re-plans at a repeated observation repeat the
        // chunk; a₀ = 0 makes the policy independent of the episode seed.
        let still = |p: &mut DpfmPolicy, seed: u64| -> Vec<[f32; 7]> {
            p.reset(seed);
            let obs: Vec<f32> = (0..60).map(|i| (i as f32 * 0.37).sin()).collect();
            (0..4).map(|_| p.act(&obs).unwrap()).collect()
        };
        let fresh = still(&mut p, 5);
        assert_ne!(fresh[..2], fresh[2..], "fresh noise: another chunk at the second re-plan");
        p.set_noise(NoiseMode::Episode);
        let ep = still(&mut p, 5);
        assert_eq!(ep[..2], ep[2..], "episode noise: the same chunk again");
        assert_ne!(ep, still(&mut p, 6));
        p.set_noise(NoiseMode::Zero);
        assert_eq!(still(&mut p, 5), still(&mut p, 6), "zero noise ignores the seed");
        let e = load_policy(&a, Device::Cpu, &ObsLayout::new(2)).unwrap_err().to_string();
        assert!(e.contains("expects observations of 60 values") && e.contains("gives 70"), "{e}");
    }
    std::fs::remove_dir_all(d).ok();
}

/// K episodes in one batch act as K separate policies would (up to float rounding: the batch
/// computes its convolutions as matmuls), each with its own noise stream, chunk queue and phase
/// tracker, when they re-plan at different steps.
#[test]
fn a_batch_of_episodes_acts_like_separate_policies() {
    let d = dir("dpfm-batch");
    let data = dataset(&d, 1, 2);
    for cond in [Condition::Obs, Condition::ObsPhase] {
        let run = d.join(cond.name());
        train(&data, &run, &tiny(cond, 1), false);
        let mut batch = load_policy_batch(&run, Device::Cpu, &ObsLayout::new(1), 3).unwrap();
        let mut single: Vec<DpfmPolicy> =
            (0..3).map(|_| DpfmPolicy::load(&run, Device::Cpu).unwrap()).collect();
        for (i, p) in single.iter_mut().enumerate() {
            p.reset(10 + i as u64);
            batch.reset(i, 10 + i as u64);
        }
        let obs = |i: usize, t: usize| -> Vec<f32> {
            (0..60).map(|j| ((j + 3 * i + t) as f32 * 0.37).sin()).collect()
        };
        let mut worst = 0f32;
        for t in 0..9 {
            // Episode 1 pauses at step 2 and episode 2 starts at step 3: re-plans fall apart.
            let active = |i: usize| !(i == 1 && t == 2 || i == 2 && t < 3);
            let o: Vec<Vec<f32>> = (0..3).map(|i| obs(i, t)).collect();
            let refs: Vec<Option<&[f32]>> = (0..3).map(|i| active(i).then_some(o[i].as_slice())).collect();
            let got = batch.act(&refs).unwrap();
            for i in 0..3 {
                match (active(i), got[i]) {
                    (true, Some(a)) => {
                        let want = single[i].act(&o[i]).unwrap();
                        worst = a.iter().zip(want).map(|(x, y)| (x - y).abs()).fold(worst, f32::max);
                    }
                    (false, None) => {}
                    other => panic!("episode {i} at step {t}: {other:?}"),
                }
            }
        }
        assert!(worst < 1e-4, "{}: batched and separate actions differ by {worst}", cond.name());
        assert!(batch.act(&[None]).is_err(), "one entry per episode");
    }
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn an_interrupted_dpfm_run_resumes_exactly_and_refuses_another_horizon() {
    let d = dir("dpfm-resume");
    let data = dataset(&d, 1, 2);
    let cfg = tiny(Condition::Obs, 3);
    let whole = d.join("whole");
    train(&data, &whole, &cfg, false);
    let split = d.join("split");
    let stop = |m: &wiresort_policy::EpochMetrics| {
        if m.epoch == 1 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
    };
    train_dpfm(&data, &split, &cfg, Device::Cpu, false, &mut { stop }).unwrap();
    let mut other = cfg.clone();
    other.model.chunk.horizon = 8;
    let e =
        train_dpfm(&data, &split, &other, Device::Cpu, true, &mut |_| ControlFlow::Continue(())).unwrap_err();
    assert!(e.to_string().contains("model.chunk.horizon"), "{e}");
    train(&data, &split, &cfg, true);
    for f in ["model.safetensors", "train_state.safetensors", "metrics.jsonl"] {
        assert!(
            std::fs::read(whole.join(f)).unwrap() == std::fs::read(split.join(f)).unwrap(),
            "{f} differs"
        );
    }
    // A checkpoint whose metadata names another network than its weights is a clear error.
    let meta = whole.join("checkpoint.json");
    let text = std::fs::read_to_string(&meta)
        .unwrap()
        .replace("\"channels\": [\n          16,", "\"channels\": [\n          8,");
    std::fs::write(&meta, text).unwrap();
    let e = DpfmPolicy::load(&whole, Device::Cpu).unwrap_err().to_string();
    assert!(e.contains("model.safetensors"), "{e}");
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn a_dpfm_with_an_object_encoder_trains_saves_and_acts() {
    let d = dir("dpfm-objects");
    let data = dataset(&d, 1, 2);
    let mut cfg = tiny(Condition::Obs, 1);
    cfg.model.unet.object_encoder = Some(vec![8]);
    let out = d.join("run");
    assert!(train(&data, &out, &cfg, false).best_valid_loss.is_finite());
    let meta = std::fs::read_to_string(out.join("checkpoint.json")).unwrap();
    assert!(meta.contains("\"object_encoder\""), "{meta}");
    // The loaded network has the encoder's weights (loading checks every tensor's shape).
    let mut p = DpfmPolicy::load(&out, Device::Cpu).unwrap();
    let a = rollout(&mut p, 5);
    assert!(a.iter().all(|&v| (-1.0..=1.0).contains(&f32::from_bits(v))));
    std::fs::remove_dir_all(d).ok();
}
