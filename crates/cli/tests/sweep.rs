//! `sweep run` with the local launcher: seeds × grid expand into run dirs, every point trains and
//! is evaluated on its own held-out seed, a second run continues (done points are skipped, one
//! without its evaluation runs again), another sweep into the same directory is refused, and the summary's
//! statistics are those of the points' evaluation reports. The Slurm launcher is tested on a
//! real one-node Slurm by tests/slurm/run.sh.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn wiresort(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_wiresort")).args(args).output().expect("runs the binary")
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "stderr: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wiresort-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn local_sweep_over_seeds_and_a_grid_continues_and_summarises() {
    let d = temp_dir("local");
    let data = d.join("d.h5");
    ok(&wiresort(&[
        "--quiet",
        "collect",
        "--sticks",
        "1",
        "--episodes",
        "3",
        "--seed",
        "2",
        "--out",
        s(&data),
    ]));
    let out = d.join("sw");
    let run = |epochs: &str| {
        wiresort(&[
            "--quiet",
            "sweep",
            "run",
            "--out",
            s(&out),
            "--seeds",
            "3,5",
            "--grid",
            epochs,
            "--final-episodes",
            "2",
            "--threads",
            "1",
            "--",
            "train",
            "bc",
            "--dataset",
            s(&data),
            "--hidden",
            "16,16",
        ])
    };
    let text = ok(&run("epochs=1,2"));
    assert!(text.contains("4 points (2 grid points × 2 seeds), 4 to run"), "{text}");
    for p in ["epochs1_seed3", "epochs1_seed5", "epochs2_seed3", "epochs2_seed5"] {
        assert!(out.join(p).join("checkpoint.json").is_file(), "{p} trained");
        let state = json(&out.join("points").join(format!("{p}.json")));
        assert_eq!(state["status"], "done", "{p}");
    }
    // Training seed s is evaluated on --eval-seed (1000) + s.
    let e = json(&out.join("points/epochs2_seed5.eval.json"));
    assert_eq!((e["seed"].as_u64(), e["episodes"].as_u64()), (Some(1005), Some(2)));
    let cfg = json(&out.join("epochs2_seed5/config.json"));
    assert!(cfg.to_string().contains("\"seed\":5"), "{cfg}");

    // The summary is the mean and spread of the points' own reports.
    let g = json(&out.join("summary.json"));
    let g = g.as_array().unwrap();
    assert_eq!(g.len(), 2);
    assert_eq!(g[1]["group"], "epochs=2");
    assert_eq!(g[1]["seeds"], serde_json::json!([3, 5]));
    let rates: Vec<f64> = ["epochs2_seed3", "epochs2_seed5"]
        .iter()
        .map(|p| json(&out.join(format!("points/{p}.eval.json")))["success_rate"].as_f64().unwrap())
        .collect();
    assert!((g[1]["stats"]["mean"].as_f64().unwrap() - (rates[0] + rates[1]) / 2.0).abs() < 1e-12);

    // Again: nothing to do. A point whose evaluation was lost runs again (and only it).
    assert!(ok(&run("epochs=1,2")).contains("0 to run"));
    std::fs::remove_file(out.join("points/epochs1_seed5.eval.json")).unwrap();
    let text = ok(&run("epochs=1,2"));
    assert!(text.contains("1 to run") && text.contains("== point epochs1_seed5"), "{text}");
    // Another grid into the same directory is refused, naming the file.
    let o = run("epochs=1,3");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("sweep.json") && err.contains("another sweep"), "{err}");

    // Status and summary read the directory.
    let st = ok(&wiresort(&["sweep", "status", s(&out)]));
    assert!(st.contains("4 done, 0 running, 0 pending, 0 failed, 0 not started"), "{st}");
    let sm = ok(&wiresort(&["sweep", "summary", s(&out)]));
    assert!(sm.contains("| epochs=1 | 2 |"), "{sm}");
    // A sweep of an eval command: the seeds are evaluation seeds.
    let ev = d.join("ev");
    let ck = out.join("epochs2_seed3");
    let text = ok(&wiresort(&[
        "--quiet",
        "sweep",
        "run",
        "--out",
        s(&ev),
        "--seeds",
        "7,8",
        "--threads",
        "1",
        "--",
        "eval",
        "--checkpoint",
        s(&ck),
        "--episodes",
        "2",
    ]));
    assert!(text.contains("2 points (1 grid points × 2 seeds)"), "{text}");
    assert_eq!(json(&ev.join("points/seed8.eval.json"))["seed"].as_u64(), Some(8));
    // Bad sweeps are refused before anything runs.
    let o = wiresort(&[
        "sweep",
        "run",
        "--out",
        s(&d.join("bad")),
        "--",
        "train",
        "bc",
        "--dataset",
        s(&data),
        "--seed",
        "1",
    ]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("--seed"), "{o:?}");
    assert!(!d.join("bad").exists());
    let o = wiresort(&[
        "sweep",
        "run",
        "--out",
        s(&d.join("bad")),
        "--partition",
        "x",
        "--",
        "eval",
        "--checkpoint",
        s(&ck),
    ]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("apply to --launcher slurm"), "{o:?}");
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn a_collect_sweep_writes_shards_that_train_together_and_continues() {
    let d = temp_dir("collect");
    let out = d.join("shards");
    let run = || {
        wiresort(&[
            "--quiet",
            "sweep",
            "run",
            "--out",
            s(&out),
            "--seeds",
            "0,1",
            "--threads",
            "1",
            "--",
            "collect",
            "--objects",
            "1",
            "--episodes",
            "2",
        ])
    };
    let text = ok(&run());
    assert!(text.contains("2 points (1 grid points × 2 seeds), 2 to run"), "{text}");
    assert!(text.contains("2 of 2 shards: 4 demos"), "{text}");
    let shards = [out.join("points/seed0.h5"), out.join("points/seed1.h5")];
    // Each shard is the collection of its seed, byte for byte.
    let alone = d.join("alone.h5");
    ok(&wiresort(&[
        "--quiet",
        "collect",
        "--objects",
        "1",
        "--episodes",
        "2",
        "--seed",
        "1",
        "--out",
        s(&alone),
    ]));
    assert_eq!(std::fs::read(&alone).unwrap(), std::fs::read(&shards[1]).unwrap());
    // A lost shard is collected again; the others are left alone.
    let kept = std::fs::metadata(&shards[0]).unwrap().modified().unwrap();
    std::fs::remove_file(&shards[1]).unwrap();
    std::fs::remove_file(out.join("points/seed1.json")).unwrap();
    let text = ok(&run());
    assert!(text.contains("1 to run"), "{text}");
    assert_eq!(std::fs::metadata(&shards[0]).unwrap().modified().unwrap(), kept);
    assert_eq!(std::fs::read(&alone).unwrap(), std::fs::read(&shards[1]).unwrap());
    // `train bc --dataset SWEEP_DIR` trains on every shard.
    let bc = d.join("bc");
    ok(&wiresort(&[
        "--quiet",
        "train",
        "bc",
        "--dataset",
        s(&out),
        "--out",
        s(&bc),
        "--epochs",
        "1",
        "--hidden",
        "16,16",
        "--threads",
        "1",
    ]));
    let config = json(&bc.join("config.json"));
    assert_eq!(config["also_datasets"].as_array().map(Vec::len), Some(1), "{config}");
    std::fs::remove_dir_all(d).ok();
}
