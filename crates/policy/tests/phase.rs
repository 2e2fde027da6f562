//! The learned phase detector: it learns the expert's labels of a few demos, training is
//! reproducible, the saved detector streams the labels it was scored on, it is a drop-in phase
//! source for an `obs+phase` policy, and a detector for another layout or an `obs` policy is
//! refused with the directory named.

mod common;

use std::ops::ControlFlow;

use common::{dataset, dir};
use tch::Device;
use wiresort_dataset::DemoFile;
use wiresort_oracle::Phase;
use wiresort_policy::phase_detector::PhaseAccuracy;
use wiresort_policy::{
    BcConfig, Condition, MlpPolicy, PhaseArch, PhaseDetector, PhaseNetConfig, PhaseSourceSpec,
    PhaseTrainConfig, Policy, TrainConfig, train_bc, train_phase,
};

fn config(arch: PhaseArch) -> PhaseTrainConfig {
    PhaseTrainConfig {
        model: PhaseNetConfig {
            arch,
            hidden: 32,
            layers: if arch == PhaseArch::Tcn { 4 } else { 1 },
            kernel: 3,
        },
        train: TrainConfig { epochs: 40, batch_size: 2, lr: 3e-3, threads: 1, ..TrainConfig::default() },
        obs_noise: 0.0,
    }
}

/// Per-step accuracy of the detector in `run`, streamed over every demo of `data`.
fn streamed_accuracy(run: &std::path::Path, data: &std::path::Path) -> f64 {
    let mut det = PhaseDetector::load(run, Device::Cpu).unwrap();
    let f = DemoFile::open(data).unwrap();
    let mut acc = PhaseAccuracy::default();
    for i in 0..f.len() {
        let d = f.demo(i).unwrap();
        det.reset();
        for (t, obs) in d.obs.rows().into_iter().enumerate() {
            let truth = (Phase::from_index(d.phase[t]).unwrap(), d.active[t] as usize);
            acc.add(det.update(&obs.to_vec()).unwrap(), truth);
        }
    }
    acc.rate()
}

#[test]
fn detectors_learn_the_labels_reproducibly_and_plug_into_a_policy() {
    let d = dir("phase");
    let data = dataset(&d, 2, 6);
    for arch in [PhaseArch::Gru, PhaseArch::Tcn] {
        let run = d.join(format!("{arch:?}"));
        let report =
            train_phase(&data, &run, &config(arch), Device::Cpu, false, &mut |_| ControlFlow::Continue(()))
                .unwrap();
        assert_eq!(report.epochs, 40);
        let acc = streamed_accuracy(&run, &data);
        // The most frequent phase alone is right on well under half the steps.
        assert!(acc > 0.8, "{arch:?}: streamed accuracy {acc} on its training demos");
        let meta = PhaseDetector::load(&run, Device::Cpu).unwrap().meta().clone();
        assert!(meta.valid_accuracy > 0.5, "{arch:?}: {}", meta.valid_accuracy);
        assert_eq!(meta.obs_layout.objects(), 2);
    }
    // Same seed and config: the same weights, bit for bit.
    let again = d.join("again");
    train_phase(&data, &again, &config(PhaseArch::Gru), Device::Cpu, false, &mut |_| {
        ControlFlow::Continue(())
    })
    .unwrap();
    let bytes = |p: std::path::PathBuf| std::fs::read(p.join("model.safetensors")).unwrap();
    assert_eq!(bytes(d.join("Gru")), bytes(again), "a seeded detector run is reproducible");

    // A drop-in phase source for an obs+phase policy.
    let bc = d.join("bc");
    let train = TrainConfig { epochs: 1, batch_size: 64, threads: 1, ..TrainConfig::default() };
    let cfg = BcConfig { condition: Condition::ObsPhase, train, ..BcConfig::default() };
    train_bc(&data, &bc, &cfg, Device::Cpu, false, &mut |_| ControlFlow::Continue(())).unwrap();
    let mut p = MlpPolicy::load(&bc, Device::Cpu).unwrap();
    let obs = DemoFile::open(&data).unwrap().demo(0).unwrap().obs.row(0).to_vec();
    let with_tracker = p.act(&obs).unwrap();
    p.set_phase_source(&PhaseSourceSpec::Learned(d.join("Gru"))).unwrap();
    p.reset(0);
    let with_detector = p.act(&obs).unwrap();
    assert!(with_detector.iter().all(|v| v.is_finite()));
    p.set_phase_source(&PhaseSourceSpec::Hybrid(d.join("Gru"))).unwrap();
    p.reset(0);
    assert!(p.act(&obs).unwrap().iter().all(|v| v.is_finite()));
    p.set_phase_source(&PhaseSourceSpec::Tracker).unwrap();
    p.reset(0);
    assert_eq!(p.act(&obs).unwrap(), with_tracker, "back to the tracker");

    // Another layout, or a policy without phase context, is refused by name.
    let one = dir("phase-one");
    let data1 = dataset(&one, 1, 2);
    let small = TrainConfig { epochs: 1, batch_size: 2, threads: 1, ..TrainConfig::default() };
    let run1 = one.join("det");
    train_phase(
        &data1,
        &run1,
        &PhaseTrainConfig { train: small, ..config(PhaseArch::Gru) },
        Device::Cpu,
        false,
        &mut |_| ControlFlow::Continue(()),
    )
    .unwrap();
    let err = p.set_phase_source(&PhaseSourceSpec::Learned(run1.clone())).unwrap_err().to_string();
    assert!(err.contains(&run1.display().to_string()), "{err}");
    let obs_bc = d.join("bc_obs");
    let cfg = BcConfig { condition: Condition::Obs, ..cfg };
    train_bc(&data, &obs_bc, &cfg, Device::Cpu, false, &mut |_| ControlFlow::Continue(())).unwrap();
    let mut q = MlpPolicy::load(&obs_bc, Device::Cpu).unwrap();
    let err = q.set_phase_source(&PhaseSourceSpec::Learned(d.join("Gru"))).unwrap_err().to_string();
    assert!(err.contains("takes no phase context"), "{err}");
    // A detector directory is not a policy.
    let err = MlpPolicy::load(&d.join("Gru"), Device::Cpu).unwrap_err().to_string();
    assert!(err.contains("phase detector"), "{err}");
    std::fs::remove_dir_all(d).ok();
    std::fs::remove_dir_all(one).ok();
}
