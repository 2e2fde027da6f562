//! Datasets: a tiny collection round trip, byte-identical output, exact replay, atomic writes,
//! and a clear error for every kind of broken file (fixtures generated here).

use std::path::{Path, PathBuf};

use wiresort_dataset::{CollectOptions, DatasetError, DemoFile, SCHEMA_VERSION, collect, replay, summarize};
use wiresort_env::EnvConfig;
use wiresort_oracle::{OracleConfig, OrderMode};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wiresort-ds-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn tiny(out: &Path, sticks: usize, order: OrderMode, demos: usize, workers: usize) {
    tiny_on(out, EnvConfig::for_sticks(sticks), order, demos, workers);
}

fn tiny_on(out: &Path, env: EnvConfig, order: OrderMode, demos: usize, workers: usize) {
    let opts = CollectOptions {
        oracle: OracleConfig::for_env(&env),
        env,
        order,
        demos,
        seed: 5,
        workers,
        out: out.to_path_buf(),
        failures_out: None,
        overwrite: false,
        include: None,
    };
    let r = collect(&opts, &|_| {}).unwrap();
    assert_eq!(r.demos, demos);
}

#[test]
fn collected_file_reads_back_with_the_documented_layout() {
    let d = dir("layout");
    let path = d.join("n1.h5");
    tiny(&path, 1, OrderMode::Fixed, 3, 2);
    let f = DemoFile::open(&path).unwrap();
    assert_eq!(f.len(), 3);
    assert_eq!(f.meta().obs_layout.dim(), 60);
    assert_eq!(f.meta().order_mode, "fixed");
    assert_eq!(f.meta().seed, 5);
    let mut total = 0;
    for i in 0..f.len() {
        let demo = f.demo(i).unwrap();
        let t = demo.len();
        total += t as u64;
        assert!(demo.success);
        assert_eq!(demo.obs.dim(), (t, 60));
        assert_eq!(demo.next_obs.dim(), (t, 60));
        assert_eq!(demo.actions.dim(), (t, 7));
        assert_eq!(demo.states.nrows(), t);
        assert_eq!(demo.dones[t - 1], 1);
        assert_eq!(demo.successes[t - 1], 1);
        assert_eq!(demo.obs.row(1), demo.next_obs.row(0), "next_obs is obs shifted by one");
        let r = replay(&f, i).unwrap();
        assert_eq!(r.max_obs_deviation, 0.0, "replay is exact");
        assert_eq!(r.max_state_deviation, 0.0);
        assert!(r.success_matches);
    }
    assert_eq!(f.total(), total);
    let (train, valid) = (f.mask("train").unwrap(), f.mask("valid").unwrap());
    assert_eq!(train.len() + valid.len(), 3);
    assert_eq!(valid.len(), 1);
    let s = summarize(&f).unwrap();
    assert_eq!(s.order_balance.get("[0]"), Some(&3));
    assert!(s.phase_histogram["approach"].as_u64().unwrap() > 0);
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn same_seed_gives_the_same_bytes_whatever_the_workers() {
    let d = dir("bytes");
    let (a, b) = (d.join("a.h5"), d.join("b.h5"));
    tiny(&a, 2, OrderMode::Random, 2, 1);
    tiny(&b, 2, OrderMode::Random, 2, 2);
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let f = DemoFile::open(&a).unwrap();
    let orders: Vec<Vec<usize>> = (0..2).map(|i| f.demo(i).unwrap().order).collect();
    assert!(orders.contains(&vec![0, 1]) && orders.contains(&vec![1, 0]), "balanced: {orders:?}");
    // Object timestamps are off (what keeps files written at other times identical): the object
    // headers carry no modification-time message, so their creation lists report it off.
    let h = hdf5::File::open(&a).unwrap();
    assert!(!h.group("data").unwrap().create_plist().unwrap().obj_track_times());
    assert!(!h.group("data/demo_0").unwrap().create_plist().unwrap().obj_track_times());
    assert!(!h.group("data/demo_0/obs").unwrap().create_plist().unwrap().obj_track_times());
    assert!(!h.dataset("data/demo_0/obs/eef_pos").unwrap().create_plist().unwrap().obj_track_times());
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn wire_demos_are_byte_identical_whatever_the_workers_and_replay_exactly() {
    let d = dir("wires");
    let (a, b) = (d.join("a.h5"), d.join("b.h5"));
    tiny_on(&a, EnvConfig::for_cables(2), OrderMode::Random, 2, 1);
    tiny_on(&b, EnvConfig::for_cables(2), OrderMode::Random, 2, 2);
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let f = DemoFile::open(&a).unwrap();
    assert!(f.meta().obs_layout.is_wires());
    assert_eq!(f.meta().obs_layout.dim(), 50 + 37 * 2);
    let r = replay(&f, 1).unwrap();
    assert_eq!((r.max_obs_deviation, r.max_state_deviation), (0.0, 0.0), "every cable body is in the state");
    assert!(r.success_matches);
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn paired_demos_share_resets() {
    let d = dir("paired");
    let path = d.join("p.h5");
    tiny(&path, 2, OrderMode::Paired, 2, 2);
    let f = DemoFile::open(&path).unwrap();
    let (x, y) = (f.demo(0).unwrap(), f.demo(1).unwrap());
    assert_eq!(x.seed, y.seed);
    assert_ne!(x.order, y.order);
    assert_eq!(x.obs.row(0), y.obs.row(0), "same reset, same first observation");
    std::fs::remove_dir_all(d).ok();
}

fn open_err(path: &Path) -> String {
    DemoFile::open(path).unwrap_err().to_string()
}

#[test]
fn observations_are_stored_per_field_and_schema_1_files_still_read() {
    let d = dir("schema");
    let v2 = d.join("v2.h5");
    tiny(&v2, 2, OrderMode::Fixed, 1, 1);
    let (demo, layout) = {
        let file = DemoFile::open(&v2).unwrap();
        assert_eq!(file.schema_version(), SCHEMA_VERSION);
        (file.demo(0).unwrap(), file.meta().obs_layout.clone())
    };
    {
        let f = hdf5::File::open(&v2).unwrap();
        let obs = f.group("data/demo_0/obs").unwrap();
        assert_eq!(obs.member_names().unwrap().len(), layout.fields().len());
        for field in layout.fields() {
            let a: ndarray::Array2<f32> = obs.dataset(&field.name).unwrap().read_2d().unwrap();
            assert_eq!(a, demo.obs.slice(ndarray::s![.., field.start..field.end]), "{}", field.name);
        }
    }
    // The same demo as schema 1 wrote it: flat (T, D) arrays.
    let v1 = d.join("v1.h5");
    std::fs::copy(&v2, &v1).unwrap();
    {
        let f = hdf5::File::open_rw(&v1).unwrap();
        let data = f.group("data").unwrap();
        data.delete_attr("schema_version").unwrap();
        data.new_attr::<u32>().create("schema_version").unwrap().write_scalar(&1u32).unwrap();
        let g = f.group("data/demo_0").unwrap();
        for (key, rows) in [("obs", &demo.obs), ("next_obs", &demo.next_obs)] {
            g.unlink(key).unwrap();
            g.new_dataset_builder().with_data(rows.view()).create(key).unwrap();
        }
    }
    {
        let old = DemoFile::open(&v1).unwrap();
        assert_eq!(old.schema_version(), 1);
        assert_eq!(old.demo(0).unwrap(), demo);
    }
    // A schema-2 file missing one field names it.
    {
        let f = hdf5::File::open_rw(&v2).unwrap();
        f.group("data/demo_0/next_obs").unwrap().unlink("eef_pos").unwrap();
    }
    let e = DemoFile::open(&v2).unwrap().demo(0).unwrap_err().to_string();
    assert!(e.contains("/data/demo_0/next_obs/eef_pos") && e.contains("v2.h5"), "{e}");
}

#[test]
fn broken_files_give_clear_errors() {
    let d = dir("broken");
    let good = d.join("good.h5");
    tiny(&good, 1, OrderMode::Fixed, 1, 1);

    let missing = d.join("missing.h5");
    assert!(matches!(DemoFile::open(&missing), Err(DatasetError::Missing { .. })));
    assert!(open_err(&missing).contains("missing.h5"));

    let text = d.join("text.h5");
    std::fs::write(&text, "not hdf5").unwrap();
    let e = open_err(&text);
    assert!(e.contains("text.h5") && e.contains("not an HDF5 file"), "{e}");

    let truncated = d.join("truncated.h5");
    let bytes = std::fs::read(&good).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let e = match DemoFile::open(&truncated) {
        Err(e) => e.to_string(),
        Ok(f) => f.demo(0).unwrap_err().to_string(),
    };
    assert!(e.contains("truncated.h5"), "{e}");

    // Another schema version, and not a wiresort file at all.
    let other = d.join("other.h5");
    std::fs::copy(&good, &other).unwrap();
    {
        let f = hdf5::File::open_rw(&other).unwrap();
        let data = f.group("data").unwrap();
        data.delete_attr("schema_version").unwrap();
        data.new_attr::<u32>().create("schema_version").unwrap().write_scalar(&(SCHEMA_VERSION + 1)).unwrap();
    }
    let e = open_err(&other);
    assert!(e.contains(&format!("schema_version {}", SCHEMA_VERSION + 1)) && e.contains("other.h5"), "{e}");
    let foreign = d.join("foreign.h5");
    hdf5::File::create(&foreign).unwrap().create_group("data").unwrap();
    assert!(open_err(&foreign).contains("not a wiresort dataset"));

    // A demo missing a dataset, and one with a wrong shape.
    let holes = d.join("holes.h5");
    std::fs::copy(&good, &holes).unwrap();
    hdf5::File::open_rw(&holes).unwrap().group("data/demo_0").unwrap().unlink("actions").unwrap();
    let e = DemoFile::open(&holes).unwrap().demo(0).unwrap_err().to_string();
    assert!(e.contains("/data/demo_0/actions") && e.contains("missing"), "{e}");
    let shape = d.join("shape.h5");
    std::fs::copy(&good, &shape).unwrap();
    {
        let f = hdf5::File::open_rw(&shape).unwrap();
        let g = f.group("data/demo_0").unwrap();
        g.unlink("rewards").unwrap();
        g.new_dataset::<f32>().shape(3).create("rewards").unwrap();
    }
    let e = DemoFile::open(&shape).unwrap().demo(0).unwrap_err().to_string();
    assert!(e.contains("/data/demo_0/rewards") && e.contains("shape"), "{e}");
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn an_unfinished_writer_leaves_nothing_behind() {
    let d = dir("atomic");
    let path = d.join("never.h5");
    let meta = wiresort_dataset::collect::meta_for(&EnvConfig::for_sticks(1), OrderMode::Fixed, 0, 0.0);
    let w = wiresort_dataset::DemoWriter::create(&path, &meta).unwrap();
    drop(w);
    assert!(!path.exists());
    assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0, "temporary file removed");
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn noisy_collection_keeps_expert_labels_and_replays_exactly() {
    let d = dir("noise");
    let path = d.join("noisy.h5");
    let opts = CollectOptions {
        env: EnvConfig::for_sticks(1),
        oracle: OracleConfig { action_noise: 0.1, ..OracleConfig::default() },
        order: OrderMode::Fixed,
        demos: 1,
        seed: 5,
        workers: 1,
        out: path.clone(),
        failures_out: None,
        overwrite: false,
        include: None,
    };
    collect(&opts, &|_| {}).unwrap();
    let f = DemoFile::open(&path).unwrap();
    assert_eq!(f.meta().action_noise, 0.1);
    let demo = f.demo(0).unwrap();
    let executed = demo.executed_actions.as_ref().expect("executed actions stored");
    assert_ne!(executed, &demo.actions, "labels differ from what was executed");
    assert_eq!(executed.column(6), demo.actions.column(6), "no noise on the gripper");
    assert_eq!(replay(&f, 0).unwrap().max_state_deviation, 0.0, "replay uses the executed actions");
    let bad =
        CollectOptions { oracle: OracleConfig { action_noise: -1.0, ..OracleConfig::default() }, ..opts };
    assert!(collect(&bad, &|_| {}).unwrap_err().to_string().contains("action noise"));
    std::fs::remove_dir_all(d).ok();
}

/// A driver that holds the arm still (the gripper follows the expert): every episode it drives
/// fails at the horizon, so the expert's labels are corrections of states no demo visits.
struct Still;

impl wiresort_oracle::Driver for Still {
    fn reset(&mut self, _seed: u64) {}

    fn action(
        &mut self,
        _obs: &[f32],
        label: &wiresort_env::Action,
    ) -> Result<wiresort_env::Action, wiresort_oracle::OracleError> {
        Ok(wiresort_env::Action([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, label.0[6]]))
    }
}

#[test]
fn a_driven_collection_keeps_every_episode_after_the_included_demos() {
    let d = dir("driven");
    let env = EnvConfig { horizon: 150, ..EnvConfig::for_sticks(1) };
    let base = d.join("base.h5");
    tiny_on(&base, env.clone(), OrderMode::Fixed, 2, 1);
    let opts = |out: &Path, seed: u64, workers: usize| CollectOptions {
        oracle: OracleConfig::for_env(&env),
        env: env.clone(),
        order: OrderMode::Fixed,
        demos: 2,
        seed,
        workers,
        out: out.to_path_buf(),
        failures_out: None,
        overwrite: false,
        include: Some(base.clone()),
    };
    let factory =
        || -> Result<Box<dyn wiresort_oracle::Driver>, wiresort_oracle::OracleError> { Ok(Box::new(Still)) };
    let driven = wiresort_dataset::Driven {
        make_driver: &factory,
        policy: "still".into(),
        beta: 0.0,
        takeover_idle: None,
    };
    let (one, two) = (d.join("one.h5"), d.join("two.h5"));
    for (out, workers) in [(&one, 1), (&two, 2)] {
        let r = wiresort_dataset::collect_driven(&opts(out, 6, workers), Some(&driven), &|_| {}).unwrap();
        assert_eq!((r.demos, r.attempts, r.failures), (2, 2, 2), "both driven episodes kept, both failed");
    }
    assert_eq!(std::fs::read(&one).unwrap(), std::fs::read(&two).unwrap(), "byte-identical across workers");
    let (f, b) = (DemoFile::open(&one).unwrap(), DemoFile::open(&base).unwrap());
    assert_eq!(f.len(), 4);
    for i in 0..2 {
        assert_eq!(f.demo(i).unwrap(), b.demo(i).unwrap(), "the included demos come first, unchanged");
    }
    let rounds = &f.meta().rounds;
    assert_eq!(rounds.len(), 2, "{rounds:?}");
    assert_eq!((rounds[0].demos, rounds[0].policy.as_deref(), rounds[0].seed), (2, None, 5));
    assert_eq!((rounds[1].demos, rounds[1].policy.as_deref(), rounds[1].seed), (2, Some("still"), 6));
    let demo = f.demo(2).unwrap();
    assert!(!demo.success && demo.len() == 150, "driven to the horizon");
    let executed = demo.executed_actions.as_ref().expect("executed actions stored");
    assert!(executed.columns().into_iter().take(6).all(|c| c.iter().all(|&v| v == 0.0)), "the driver acted");
    assert!(demo.actions.column(2).iter().any(|&v| v != 0.0), "the labels are the expert's");
    assert_eq!(replay(&f, 2).unwrap().max_state_deviation, 0.0, "replay uses the executed actions");
    // A plain file has no rounds attribute; reusing the included demos' resets is refused.
    assert!(b.meta().rounds.is_empty());
    let e = wiresort_dataset::collect_driven(&opts(&d.join("same.h5"), 5, 1), Some(&driven), &|_| {})
        .unwrap_err();
    assert!(e.to_string().contains("another seed"), "{e}");
    // Another task's file is refused by name.
    let other = d.join("n2.h5");
    tiny(&other, 2, OrderMode::Fixed, 1, 1);
    let e = wiresort_dataset::collect_driven(
        &CollectOptions { include: Some(other.clone()), ..opts(&d.join("x.h5"), 6, 1) },
        Some(&driven),
        &|_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("n2.h5") && e.contains("env_config_hash"), "{e}");
    assert!(!d.join("same.h5").exists() && !d.join("x.h5").exists(), "nothing written on refusal");
    std::fs::remove_dir_all(d).ok();
}
