//! MLP-BC: the network can overfit a small batch, training is reproducible, checkpoints round
//! trip exactly, a checkpoint refuses another observation layout, a NaN loss stops training.

use std::path::{Path, PathBuf};

use tch::{Device, Tensor, nn, nn::Module, nn::OptimizerConfig};
use wiresort_dataset::{CollectOptions, collect};
use wiresort_env::{EnvConfig, ObsLayout};
use wiresort_oracle::{OracleConfig, OrderMode};
use wiresort_policy::{BcConfig, Condition, Mlp, MlpConfig, MlpPolicy, Policy, PolicyError, train_bc};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wiresort-bc-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn dataset(d: &Path, sticks: usize, demos: usize) -> PathBuf {
    let out = d.join("demos.h5");
    let opts = CollectOptions {
        env: EnvConfig::for_sticks(sticks),
        oracle: OracleConfig::default(),
        order: OrderMode::Fixed,
        demos,
        seed: 2,
        workers: 2,
        out: out.clone(),
        failures_out: None,
    };
    collect(&opts, &|_| {}).unwrap();
    out
}

fn quick(condition: Condition) -> BcConfig {
    BcConfig { condition, epochs: 2, batch_size: 64, threads: 1, ..BcConfig::default() }
}

#[test]
fn the_mlp_overfits_a_small_batch() {
    tch::manual_seed(0);
    let vs = nn::VarStore::new(Device::Cpu);
    let net = Mlp::new(&vs.root(), 10, 7, &MlpConfig::default());
    let x = Tensor::randn([64, 10], (tch::Kind::Float, Device::Cpu));
    let y = Tensor::rand([64, 7], (tch::Kind::Float, Device::Cpu)) * 1.6 - 0.8;
    let mut opt = nn::Adam::default().build(&vs, 1e-3).unwrap();
    let mut loss = 1.0;
    for _ in 0..1500 {
        let l = net.forward(&x).mse_loss(&y, tch::Reduction::Mean);
        opt.backward_step(&l);
        loss = l.double_value(&[]);
    }
    assert!(loss < 1e-3, "loss {loss}");
}

#[test]
fn training_is_reproducible_and_checkpoints_round_trip() {
    let d = dir("repro");
    let data = dataset(&d, 1, 3);
    for cond in [Condition::Obs, Condition::ObsPhase] {
        let (a, b) = (d.join(format!("a-{}", cond.name())), d.join(format!("b-{}", cond.name())));
        train_bc(&data, &a, &quick(cond), &mut |_| {}).unwrap();
        train_bc(&data, &b, &quick(cond), &mut |_| {}).unwrap();
        assert_eq!(
            std::fs::read(a.join("model.safetensors")).unwrap(),
            std::fs::read(b.join("model.safetensors")).unwrap(),
            "same seed, same weights ({})",
            cond.name()
        );
        let metrics = std::fs::read_to_string(a.join("metrics.jsonl")).unwrap();
        assert_eq!(metrics.lines().count(), 2);
        // Reloading gives bit-identical actions.
        let obs: Vec<f32> = (0..60).map(|i| (i as f32 * 0.37).sin()).collect();
        let mut p = MlpPolicy::load(&a, Device::Cpu).unwrap();
        let mut q = MlpPolicy::load(&a, Device::Cpu).unwrap();
        let (x, y) = (p.act(&obs).unwrap(), q.act(&obs).unwrap());
        assert_eq!(x.map(f32::to_bits), y.map(f32::to_bits));
        assert!(x.iter().all(|v| (-1.0..=1.0).contains(v)));
        // Another layout is a clear error.
        let e = p.check_layout(&ObsLayout::new(2)).unwrap_err().to_string();
        assert!(e.contains("expects observations of 60 values") && e.contains("gives 70"), "{e}");
        assert!(matches!(p.act(&obs[..59]), Err(PolicyError::ObsLayout { .. })));
    }
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn a_non_finite_loss_stops_training_with_a_clear_error() {
    let d = dir("nan");
    let data = dataset(&d, 1, 2);
    // An absurd learning rate blows the weights up within a few steps.
    let cfg = BcConfig { lr: 1e30, ..quick(Condition::Obs) };
    let msg = train_bc(&data, &d.join("run"), &cfg, &mut |_| {}).unwrap_err().to_string();
    assert!(msg.contains("not finite") && msg.contains("run"), "{msg}");
    let bad = BcConfig { lr: f64::NAN, ..quick(Condition::Obs) };
    let msg = train_bc(&data, &d.join("run2"), &bad, &mut |_| {}).unwrap_err().to_string();
    assert!(msg.contains("lr"), "{msg}");
    std::fs::remove_dir_all(d).ok();
}
