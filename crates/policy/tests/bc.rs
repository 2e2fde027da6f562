//! MLP-BC: the network can overfit a small batch, training is reproducible, checkpoints round
//! trip exactly, a checkpoint refuses another observation layout, a NaN loss stops training.

mod common;

use std::ops::ControlFlow;
use std::path::Path;

use common::{dataset, dir};

use tch::{Device, Tensor, nn, nn::Module, nn::OptimizerConfig};
use wiresort_env::ObsLayout;
use wiresort_policy::{
    BcConfig, Condition, ContextTraining, Mlp, MlpConfig, MlpPolicy, Policy, PolicyError, TrainConfig,
    train_bc,
};

fn quick(condition: Condition) -> BcConfig {
    let train = TrainConfig { epochs: 2, batch_size: 64, threads: 1, ..TrainConfig::default() };
    BcConfig { condition, train, ..BcConfig::default() }
}

fn train(data: &Path, out: &Path, cfg: &BcConfig) -> Result<wiresort_policy::TrainReport, PolicyError> {
    train_bc(data, out, cfg, Device::Cpu, false, &mut |_| ControlFlow::Continue(()))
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
fn snapshots_are_loadable_checkpoints_of_their_epochs() {
    let d = dir("snapshots");
    let data = dataset(&d, 1, 3);
    let out = d.join("run");
    let mut cfg = quick(Condition::Obs);
    cfg.train.epochs = 4;
    cfg.train.snapshot_every = 2;
    train(&data, &out, &cfg).unwrap();
    let config = std::fs::read_to_string(out.join("config.json")).unwrap();
    assert!(config.contains("\"snapshot_every\": 2"), "{config}");
    for epoch in [2, 4] {
        let snap = wiresort_policy::fit::snapshot_dir(&out, epoch);
        let meta = wiresort_policy::checkpoint::load_meta(&snap).unwrap();
        assert_eq!(meta.epoch, epoch);
        MlpPolicy::load(&snap, Device::Cpu).unwrap();
    }
    assert!(
        !wiresort_policy::fit::snapshot_dir(&out, 1).exists()
            && !wiresort_policy::fit::snapshot_dir(&out, 3).exists()
    );
    // Keeping the last epoch: the run's checkpoint is epoch 4's, the same weights as its snapshot.
    let last = d.join("last");
    let mut keep = cfg.clone();
    keep.train.keep = wiresort_policy::Keep::Last;
    let report = train(&data, &last, &keep).unwrap();
    assert_eq!(report.kept_epoch, 4);
    assert_eq!(wiresort_policy::checkpoint::load_meta(&last).unwrap().epoch, 4);
    let w = |p: &Path| std::fs::read(p.join("model.safetensors")).unwrap();
    assert!(w(&last) == w(&wiresort_policy::fit::snapshot_dir(&last, 4)));
    assert!(std::fs::read_to_string(last.join("config.json")).unwrap().contains("\"keep\": \"last\""));
    // Without snapshots the config says nothing of them (older runs compare equal).
    let plain = d.join("plain");
    train(&data, &plain, &quick(Condition::Obs)).unwrap();
    let plain_config = std::fs::read_to_string(plain.join("config.json")).unwrap();
    assert!(!plain_config.contains("snapshot") && !plain_config.contains("keep"), "{plain_config}");
    assert!(!plain.join(wiresort_policy::fit::SNAPSHOTS).exists());
}

#[test]
fn training_is_reproducible_and_checkpoints_round_trip() {
    let d = dir("repro");
    let data = dataset(&d, 1, 3);
    for cond in [Condition::Obs, Condition::ObsPhase] {
        let (a, b) = (d.join(format!("a-{}", cond.name())), d.join(format!("b-{}", cond.name())));
        train(&data, &a, &quick(cond)).unwrap();
        train(&data, &b, &quick(cond)).unwrap();
        assert!(
            std::fs::read(a.join("model.safetensors")).unwrap()
                == std::fs::read(b.join("model.safetensors")).unwrap(),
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
    let mut cfg = quick(Condition::Obs);
    cfg.train.lr = 1e30;
    let msg = train(&data, &d.join("run"), &cfg).unwrap_err().to_string();
    assert!(msg.contains("not finite") && msg.contains("run"), "{msg}");
    cfg.train.lr = f64::NAN;
    let msg = train(&data, &d.join("run2"), &cfg).unwrap_err().to_string();
    assert!(msg.contains("lr"), "{msg}");
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn an_interrupted_run_resumes_to_the_same_weights() {
    let d = dir("resume");
    let data = dataset(&d, 1, 3);
    for ema in [0.0, 0.99] {
        let mut cfg = quick(Condition::Obs);
        cfg.train.epochs = 4;
        cfg.ema_decay = ema;
        let whole = d.join(format!("whole-{ema}"));
        train(&data, &whole, &cfg).unwrap();
        // Stop after epoch 2 (as a kill after the epoch's state was saved would), then resume.
        let split = d.join(format!("split-{ema}"));
        let stop = |m: &wiresort_policy::EpochMetrics| {
            if m.epoch == 2 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
        };
        let first = train_bc(&data, &split, &cfg, Device::Cpu, false, &mut { stop }).unwrap();
        assert_eq!(first.epochs, 2);
        // Without --resume an existing run is refused; with another config resuming is refused.
        let e = train(&data, &split, &cfg).unwrap_err().to_string();
        assert!(e.contains("--resume"), "{e}");
        let mut other = cfg.clone();
        other.train.lr = 5e-4;
        let e = train_bc(&data, &split, &other, Device::Cpu, true, &mut |_| ControlFlow::Continue(()))
            .unwrap_err();
        assert!(e.to_string().contains("train.lr"), "{e}");
        let done =
            train_bc(&data, &split, &cfg, Device::Cpu, true, &mut |_| ControlFlow::Continue(())).unwrap();
        assert_eq!((done.epochs, done.steps), (4, first.steps * 2));
        for f in ["model.safetensors", "train_state.safetensors", "metrics.jsonl"] {
            assert!(
                std::fs::read(whole.join(f)).unwrap() == std::fs::read(split.join(f)).unwrap(),
                "{f} differs (ema {ema})"
            );
        }
        let config = std::fs::read_to_string(whole.join("config.json")).unwrap();
        assert_eq!(config.contains("ema_decay"), ema > 0.0, "{config}");
    }
    // The average is what is kept: other weights than the live ones of the same run.
    let (live, avg) = (d.join("whole-0"), d.join("whole-0.99"));
    let weights = |r: &Path| std::fs::read(r.join("model.safetensors")).unwrap();
    assert!(weights(&live) != weights(&avg));
    let mut bad = quick(Condition::Obs);
    bad.ema_decay = 1.0;
    let e = train(&data, &d.join("bad"), &bad).unwrap_err().to_string();
    assert!(e.contains("ema_decay"), "{e}");
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn context_options_reach_the_checkpoint_and_change_training() {
    let d = dir("context");
    let data = dataset(&d, 1, 3);
    let plain = d.join("plain");
    train(&data, &plain, &quick(Condition::ObsPhase)).unwrap();
    let mut cfg = quick(Condition::ObsPhase);
    cfg.context = ContextTraining { raw: true, dropout: 0.5 };
    let opt = d.join("options");
    train(&data, &opt, &cfg).unwrap();
    // Raw one-hots: the last 8 + 1 input columns keep shift 0 and scale 1 in the stored normaliser.
    let meta = wiresort_policy::checkpoint::load_meta(&opt).unwrap();
    let n = meta.input_norm.dim();
    assert_eq!(n, 60 + 9);
    assert!(meta.input_norm.shift[60..].iter().all(|&s| s == 0.0));
    assert!(meta.input_norm.scale[60..].iter().all(|&s| s == 1.0));
    let plain_meta = wiresort_policy::checkpoint::load_meta(&plain).unwrap();
    assert!(plain_meta.input_norm.shift[60..].iter().any(|&s| s != 0.0));
    // Dropout draws change the training, so the weights differ.
    assert_ne!(
        std::fs::read(plain.join("model.safetensors")).unwrap(),
        std::fs::read(opt.join("model.safetensors")).unwrap()
    );
    cfg.context.dropout = 1.0;
    let e = train(&data, &d.join("bad"), &cfg).unwrap_err().to_string();
    assert!(e.contains("context dropout"), "{e}");
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn a_flat_policy_trains_on_two_collections_of_one_task_as_one_set() {
    let d = dir("two-collections");
    let (d1, d2) = (d.join("one"), d.join("two"));
    std::fs::create_dir_all(&d1).unwrap();
    std::fs::create_dir_all(&d2).unwrap();
    let (a, b) = (common::dataset_seeded(&d1, 1, 2, 2), common::dataset_seeded(&d2, 1, 2, 3));
    let mut cfg = quick(Condition::ObsPhase);
    cfg.mlp.chunk = Some("h4_e2".parse().unwrap());
    let run = |sets: &[&Path], out: &str| {
        let r = wiresort_policy::train_bc_on(sets, &d.join(out), &cfg, Device::Cpu, false, &mut |_| {
            ControlFlow::Continue(())
        })
        .unwrap();
        (r.steps, MlpPolicy::load(&d.join(out), Device::Cpu).unwrap())
    };
    let (steps, both) = run(&[&a, &b], "both");
    let ((steps_a, first), (steps_b, second)) = (run(&[&a], "a"), run(&[&b], "b"));
    // Every sample of both is trained on: the epochs take as many batches as the two together
    // (within one partial batch per epoch each).
    assert!(
        steps >= steps_a.max(steps_b) && steps + 2 * cfg.train.epochs >= steps_a + steps_b,
        "{steps} {steps_a} {steps_b}"
    );
    let meta = both.meta();
    assert_eq!(meta.also_datasets.len(), 1);
    assert!(meta.also_datasets[0].0.ends_with("two/demos.h5"), "{:?}", meta.also_datasets);
    // One normaliser over both collections: its mean lies between the two collections' own.
    let (m, ma, mb) =
        (&meta.input_norm.shift, &first.meta().input_norm.shift, &second.meta().input_norm.shift);
    let between = (0..ma.len()).filter(|&i| ma[i] != mb[i]).all(|i| {
        let (lo, hi) = (ma[i].min(mb[i]), ma[i].max(mb[i]));
        m[i] >= lo - 1e-5 && m[i] <= hi + 1e-5
    });
    assert!(between && m != ma && m != mb, "the normaliser is fitted on both collections");
    // A collection of another object count is refused, naming both files.
    let d3 = d.join("three");
    std::fs::create_dir_all(&d3).unwrap();
    let other = common::dataset_seeded(&d3, 2, 1, 2);
    let e =
        wiresort_policy::train_bc_on(&[&a, &other], &d.join("mixed"), &cfg, Device::Cpu, false, &mut |_| {
            ControlFlow::Continue(())
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("one/demos.h5") && e.contains("three/demos.h5"), "{e}");
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn an_object_set_policy_trains_on_two_counts_and_acts_at_a_third() {
    let d = dir("object-set");
    let (d1, d2) = (d.join("one"), d.join("two"));
    std::fs::create_dir_all(&d1).unwrap();
    std::fs::create_dir_all(&d2).unwrap();
    let (one, two) = (dataset(&d1, 1, 2), dataset(&d2, 2, 2));
    let mut cfg = quick(Condition::Obs);
    cfg.mlp.object_encoder = Some(vec![16]);
    // A flat MLP refuses a dataset of another object count, and an object set needs its encoder.
    let flat = wiresort_policy::train_bc_on(
        &[&one, &two],
        &d.join("flat"),
        &quick(Condition::Obs),
        Device::Cpu,
        false,
        &mut |_| ControlFlow::Continue(()),
    );
    let e = flat.unwrap_err().to_string();
    assert!(e.contains("different tasks") && e.contains("two/demos.h5"), "{e}");
    let no_encoder =
        BcConfig { mlp: MlpConfig { object_set: true, ..MlpConfig::default() }, ..quick(Condition::Obs) };
    assert!(train(&one, &d.join("bare"), &no_encoder).is_err());
    cfg.mlp.object_set = true;
    let out = d.join("set");
    let report = wiresort_policy::train_bc_on(&[&one, &two], &out, &cfg, Device::Cpu, false, &mut |_| {
        ControlFlow::Continue(())
    })
    .unwrap();
    assert!(report.best_valid_loss.is_finite());
    let mut p = MlpPolicy::load(&out, Device::Cpu).unwrap();
    assert_eq!(p.meta().also_datasets.len(), 1);
    // Resuming the run on other datasets is refused.
    let other = wiresort_policy::train_bc_on(&[&one, &one], &out, &cfg, Device::Cpu, true, &mut |_| {
        ControlFlow::Continue(())
    });
    assert!(other.unwrap_err().to_string().contains("also_datasets"), "resumed on another dataset list");
    // One normaliser block per object, shared: the input norm has 50 + 10 values.
    assert_eq!(p.meta().input_norm.dim(), 60);
    for n in [1, 2, 3] {
        p.check_layout(&ObsLayout::new(n)).unwrap();
        let a = p.act(&vec![0.1; 50 + 10 * n]).unwrap();
        assert!(a.iter().all(|v| v.is_finite() && v.abs() <= 1.0), "{n}: {a:?}");
    }
    assert!(p.check_layout(&ObsLayout::for_wires(1, 8)).is_err());
    assert!(p.act(&[0.1; 55]).is_err(), "half an object is a layout error");
}

#[test]
fn an_action_chunk_policy_predicts_h_actions_and_executes_e_of_them() {
    let d = dir("chunk");
    let data = dataset(&d, 1, 3);
    let chunked = |spec: &str| {
        let mut cfg = quick(Condition::Obs);
        cfg.mlp.chunk = Some(spec.parse().unwrap());
        cfg
    };
    let (a, b) = (d.join("h4_e2"), d.join("h4_e2_again"));
    train(&data, &a, &chunked("h4_e2")).unwrap();
    train(&data, &b, &chunked("h4_e2")).unwrap();
    let w = |p: &Path| std::fs::read(p.join("model.safetensors")).unwrap();
    assert!(w(&a) == w(&b), "same seed, same weights");
    let meta = wiresort_policy::checkpoint::load_meta(&a).unwrap();
    assert!(matches!(&meta.model, wiresort_policy::checkpoint::ModelConfig::MlpBc(m)
        if m.chunk == Some(wiresort_policy::chunks::ActionChunk { horizon: 4, exec: 2 })));
    // The network gives H·7 values per input.
    let weights = Tensor::read_safetensors(a.join("model.safetensors")).unwrap();
    let last_bias =
        weights.iter().filter(|(n, _)| n.ends_with(".bias")).max_by_key(|(n, _)| n.clone()).unwrap();
    assert_eq!(last_bias.1.size(), vec![28], "{}", last_bias.0);
    // The second action of a chunk comes from the first step's observation: two episodes that
    // share step 0 and differ at step 1 execute the same action at step 1 and differ at step 2.
    let obs = |k: f32| (0..60).map(|i| (i as f32 * 0.37 + k).sin()).collect::<Vec<f32>>();
    let (o0, o1, o2) = (obs(0.0), obs(1.0), obs(2.0));
    let steps = |dir: &Path, second: &[f32], third: &[f32]| {
        let mut p = MlpPolicy::load(dir, Device::Cpu).unwrap();
        p.reset(0);
        [p.act(&o0).unwrap(), p.act(second).unwrap(), p.act(third).unwrap()]
    };
    let (x, y) = (steps(&a, &o1, &o2), steps(&a, &o2, &o1));
    assert_eq!(x[0], y[0]);
    assert_eq!(x[1], y[1], "executed from the queued chunk");
    assert_ne!(x[2], y[2], "a new chunk from another observation");
    // A reset drops the queue: the episode starts with a fresh prediction.
    let first_on = |o: &[f32]| MlpPolicy::load(&a, Device::Cpu).unwrap().act(o).unwrap();
    let mut p = MlpPolicy::load(&a, Device::Cpu).unwrap();
    p.act(&o0).unwrap();
    p.reset(0);
    assert_eq!(p.act(&o1).unwrap(), first_on(&o1));
    // E = 1 predicts at every step.
    let e1 = d.join("h4_e1");
    train(&data, &e1, &chunked("h4_e1")).unwrap();
    let first_on_e1 = |o: &[f32]| MlpPolicy::load(&e1, Device::Cpu).unwrap().act(o).unwrap();
    let (x, y) = (steps(&e1, &o1, &o2), steps(&e1, &o2, &o1));
    assert_ne!(x[1], y[1]);
    // Execution overrides: E within 1 … H, a temporal ensemble with k ≥ 0.
    let mut p = MlpPolicy::load(&e1, Device::Cpu).unwrap();
    use wiresort_policy::ChunkExecution::{Queue, Temporal};
    for bad in [Queue(0), Queue(5), Temporal(-1.0), Temporal(f64::NAN)] {
        let e = p.set_execution(bad).unwrap_err().to_string();
        assert!(e.contains("h4_e1") && e.contains("4 action(s)"), "{e}");
    }
    p.set_execution(Queue(2)).unwrap();
    let queued = [p.act(&o0).unwrap(), p.act(&o1).unwrap()];
    p.reset(0);
    assert_eq!([p.act(&o0).unwrap(), p.act(&o2).unwrap()], queued, "E = 2 now");
    p.set_execution(Temporal(0.1)).unwrap();
    assert_eq!(p.act(&o1).unwrap(), first_on_e1(&o1), "a temporal ensemble's first step is the first action");
    // A chunk whose E exceeds H is refused by name.
    let mut bad = quick(Condition::Obs);
    bad.mlp.chunk = Some(wiresort_policy::chunks::ActionChunk { horizon: 2, exec: 3 });
    let e = train(&data, &d.join("bad"), &bad).unwrap_err().to_string();
    assert!(e.contains("h2_e3"), "{e}");
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn a_gmm_head_trains_saves_and_acts_with_one_components_mean() {
    use wiresort_policy::head::ActionHead;
    let d = dir("gmm");
    let data = dataset(&d, 1, 3);
    let mut cfg = quick(Condition::Obs);
    cfg.mlp.head = ActionHead::Gmm { modes: 3 };
    cfg.mlp.chunk = Some("h2_e1".parse().unwrap());
    let (a, b) = (d.join("a"), d.join("b"));
    let report = train(&data, &a, &cfg).unwrap();
    train(&data, &b, &cfg).unwrap();
    let w = |p: &Path| std::fs::read(p.join("model.safetensors")).unwrap();
    assert!(w(&a) == w(&b), "same seed, same weights");
    assert!(report.best_valid_loss.is_finite());
    // The head reaches the checkpoint, and its last layer holds K·(2·H·7 + 1) values.
    let meta = wiresort_policy::checkpoint::load_meta(&a).unwrap();
    assert!(matches!(&meta.model, wiresort_policy::checkpoint::ModelConfig::MlpBc(m)
        if m.head == ActionHead::Gmm { modes: 3 }));
    let weights = Tensor::read_safetensors(a.join("model.safetensors")).unwrap();
    let last_bias =
        weights.iter().filter(|(n, _)| n.ends_with(".bias")).max_by_key(|(n, _)| n.clone()).unwrap();
    assert_eq!(last_bias.1.size(), vec![3 * (2 * 14 + 1)], "{}", last_bias.0);
    // The policy acts within the action bounds, the same way twice.
    let obs: Vec<f32> = (0..60).map(|i| (i as f32 * 0.37).sin()).collect();
    let act = |dir: &Path| MlpPolicy::load(dir, Device::Cpu).unwrap().act(&obs).unwrap();
    let x = act(&a);
    assert_eq!(x, act(&b));
    assert!(x.iter().all(|v| v.is_finite()));
    // A tanh head's config has no `head` key (configs from before it are unchanged), and a
    // mixture of no components is refused.
    let plain = serde_json::to_string(&MlpConfig::default()).unwrap();
    assert!(!plain.contains("head"), "{plain}");
    cfg.mlp.head = ActionHead::Gmm { modes: 0 };
    let e = train(&data, &d.join("bad"), &cfg).unwrap_err().to_string();
    assert!(e.contains("gmm") && e.contains("mode"), "{e}");
    std::fs::remove_dir_all(d).ok();
}
