//! Ensembles: the executed action is the members' mean (gripper: their most frequent level), an
//! ensemble saved as one checkpoint loads and acts the same, members of another dataset or too
//! few members are refused.

mod common;

use std::ops::ControlFlow;
use std::path::PathBuf;

use common::{dataset, dir};
use tch::Device;
use wiresort_env::ObsLayout;
use wiresort_policy::{BcConfig, Ensemble, Policy, PolicyError, TrainConfig, load_policy, train_bc};

fn trained(data: &std::path::Path, out: PathBuf, seed: u64) -> PathBuf {
    let train = TrainConfig { epochs: 2, batch_size: 64, threads: 1, seed, ..TrainConfig::default() };
    let cfg = BcConfig { train, ..BcConfig::default() };
    train_bc(data, &out, &cfg, Device::Cpu, false, &mut |_| ControlFlow::Continue(())).unwrap();
    out
}

#[test]
fn an_ensemble_executes_the_mean_of_its_members() {
    let d = dir("ensemble");
    let data = dataset(&d, 1, 3);
    let runs: Vec<PathBuf> = (0..3).map(|s| trained(&data, d.join(format!("s{s}")), s)).collect();
    let layout = ObsLayout::new(1);
    let mut ens = Ensemble::load(&runs, Device::Cpu, &layout).unwrap();
    assert_eq!(ens.len(), 3);
    let mut members: Vec<Box<dyn Policy>> =
        runs.iter().map(|r| load_policy(r, Device::Cpu, &layout).unwrap()).collect();
    ens.reset(7);
    members.iter_mut().for_each(|m| m.reset(7));
    for t in 0..3 {
        let obs: Vec<f32> = (0..layout.dim()).map(|i| ((i + 11 * t) as f32 * 0.37).sin()).collect();
        let a = ens.act(&obs).unwrap();
        let each: Vec<[f32; 7]> = members.iter_mut().map(|m| m.act(&obs).unwrap()).collect();
        for k in 0..6 {
            let mean = each.iter().map(|x| x[k]).sum::<f32>() / 3.0;
            assert!((a[k] - mean).abs() < 1e-6, "dim {k}: {} vs mean {mean}", a[k]);
        }
        // Stick demos command ±1: the majority of the members' levels.
        let closes = each.iter().filter(|x| x[6] > 0.0).count();
        assert_eq!(a[6], if closes >= 2 { 1.0 } else { -1.0 }, "{each:?}");
    }
    // The members differ (other seeds), so the mean is not just one of them.
    let obs = vec![0.3f32; layout.dim()];
    let each: Vec<[f32; 7]> = members.iter_mut().map(|m| m.act(&obs).unwrap()).collect();
    assert!(each[0][..6] != each[1][..6]);
    // Saved as one checkpoint it loads like any policy and acts the same, also once the member
    // runs are gone (their files were copied).
    let saved = d.join("saved");
    wiresort_policy::ensemble_checkpoint::save(&saved, &runs, false).unwrap();
    runs.iter().for_each(|r| std::fs::remove_dir_all(r).unwrap());
    let mut loaded = load_policy(&saved, Device::Cpu, &layout).unwrap();
    ens.reset(3);
    loaded.reset(3);
    assert_eq!(ens.act(&obs).unwrap().map(f32::to_bits), loaded.act(&obs).unwrap().map(f32::to_bits));
    // A residual base acts through a batch of episodes: K copies of the ensemble.
    let batch = wiresort_policy::load_policy_batch(&saved, Device::Cpu, &layout, 2).unwrap();
    assert_eq!(batch.action_norm(), ens.action_norm());
    let e = wiresort_policy::ensemble_checkpoint::save(&saved, &runs, false).unwrap_err().to_string();
    assert!(e.contains("--force"), "{e}");
    let e = wiresort_policy::MlpPolicy::load(&saved, Device::Cpu).unwrap_err().to_string();
    assert!(e.contains("is an ensemble of 3"), "{e}");
    // Replaced (--force) by an ensemble of two: the third member goes with the old checkpoint.
    let two: Vec<PathBuf> = (0..2).map(|k| d.join(format!("x{k}"))).collect();
    for (k, x) in two.iter().enumerate() {
        wiresort_policy::checkpoint::copy_checkpoint(&saved.join(format!("members/m{k}")), x).unwrap();
    }
    wiresort_policy::ensemble_checkpoint::save(&saved, &two, true).unwrap();
    assert_eq!(wiresort_policy::checkpoint::load_meta(&saved).unwrap().members.len(), 2);
    assert!(!saved.join("members/m2").exists());
    load_policy(&saved, Device::Cpu, &layout).unwrap();
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn members_of_another_dataset_or_a_lone_member_are_refused() {
    let d = dir("ensemble-bad");
    let (da, db) = (d.join("a"), d.join("b"));
    [&da, &db].iter().for_each(|p| std::fs::create_dir_all(p).unwrap());
    let (one, other) = (dataset(&da, 1, 3), dataset(&db, 1, 4));
    let a = trained(&one, d.join("a/run"), 0);
    let b = trained(&other, d.join("b/run"), 0);
    let layout = ObsLayout::new(1);
    let e = Ensemble::load(&[a.clone(), b.clone()], Device::Cpu, &layout).unwrap_err().to_string();
    assert!(e.contains(&b.display().to_string()) && e.contains("other actions"), "{e}");
    let e = Ensemble::load(std::slice::from_ref(&a), Device::Cpu, &layout).unwrap_err();
    assert!(matches!(e, PolicyError::Invalid(ref m) if m.contains("at least two")), "{e}");
    // Another observation layout names the member.
    let e = Ensemble::load(&[a.clone(), a], Device::Cpu, &ObsLayout::new(2)).unwrap_err().to_string();
    assert!(e.contains("expects observations"), "{e}");
    std::fs::remove_dir_all(d).ok();
}
