//! End-to-end tests of the `wiresort` binary in isolated temporary directories.

use std::path::PathBuf;
use std::process::{Command, Output};

fn wiresort(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_wiresort")).args(args).output().expect("runs the binary")
}

fn stdout_json(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

fn r_path(p: &std::path::Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wiresort-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn env_info_json_reports_dims_and_index_map() {
    let v = stdout_json(&wiresort(&["env", "info", "--sticks", "2", "--json"]));
    assert_eq!(v["obs_dim"], 70);
    assert_eq!(v["action_dim"], 7);
    assert_eq!(v["index_map"]["stick1_goal"], serde_json::json!([67, 70]));
    let v = stdout_json(&wiresort(&["env", "info", "--sticks", "1", "--json"]));
    assert_eq!(v["obs_dim"], 60);
}

#[test]
fn bench_env_json_has_the_contract_keys() {
    let v =
        stdout_json(&wiresort(&["bench", "env", "--sticks", "1", "--steps", "40", "--envs", "2", "--json"]));
    for key in ["steps_per_second", "steps_per_cpu_second", "us_per_substep"] {
        assert!(v[key].as_f64().unwrap() > 0.0, "{key}: {v}");
    }
    assert_eq!(v["steps"], 40);
    assert_eq!(v["envs"], 2);
}

#[test]
fn rollout_writes_observations_with_a_named_header() {
    let dir = temp_dir("rollout");
    let actions = dir.join("a.csv");
    let mut text = String::from("dx,dy,dz,droll,dpitch,dyaw,grip\n");
    for _ in 0..10 {
        text.push_str("1,0,0,0,0,0,0\n");
    }
    std::fs::write(&actions, text).unwrap();
    for ext in ["csv", "npy"] {
        let out = dir.join(format!("obs.{ext}"));
        let o = wiresort(&[
            "env",
            "rollout",
            "--sticks",
            "1",
            "--seed",
            "0",
            "--no-init-noise",
            "--actions",
            actions.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(out.exists());
    }
    let csv = std::fs::read_to_string(dir.join("obs.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 60);
    let x = header.iter().position(|h| *h == "eef_pos[0]").unwrap();
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 11);
    let dx = rows[10][x] - rows[0][x];
    assert!((0.10..=0.12).contains(&dx), "+1 on x for 10 steps moved {dx} m");
    let cols: Vec<String> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("obs.columns.json")).unwrap()).unwrap();
    assert_eq!(cols.len(), 60);
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bad_input_gives_clear_errors() {
    let dir = temp_dir("bad");
    let cfg = dir.join("cfg.json");
    std::fs::write(&cfg, r#"{"sticks": 2, "horizn": 5}"#).unwrap();
    let o = wiresort(&["env", "info", "--config", cfg.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("horizn") && err.contains("cfg.json"), "{err}");

    let o = wiresort(&["env", "info", "--sticks", "0"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("`objects`: 0 is not in 1..=8"));

    // One task however it is spelled: an N = 2 wire file asked for three wires is the
    // three-wire task (solid comb, its horizon), as `--task cables --wires 3` alone.
    let wires2 = dir.join("wires2.json");
    std::fs::write(&wires2, r#"{"task": "cables", "wires": 2}"#).unwrap();
    let from_file = stdout_json(&wiresort(&[
        "env",
        "info",
        "--config",
        wires2.to_str().unwrap(),
        "--wires",
        "3",
        "--json",
    ]));
    let from_flags = stdout_json(&wiresort(&["env", "info", "--task", "cables", "--objects", "3", "--json"]));
    assert_eq!(from_file["config"], from_flags["config"]);
    assert_eq!(from_file["config"]["cables"]["comb"], "solid");
    assert_eq!(from_file["objects"], 3);

    let actions = dir.join("nan.csv");
    std::fs::write(&actions, "0,0,0,0,0,0,0\n0,0,nan,0,0,0,0\n").unwrap();
    let o = wiresort(&[
        "env",
        "rollout",
        "--actions",
        actions.to_str().unwrap(),
        "--out",
        dir.join("o.csv").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("dz") && err.contains("finite"), "{err}");
    assert!(!dir.join("o.csv").exists(), "no partial output");

    let o = wiresort(&[
        "env",
        "rollout",
        "--actions",
        dir.join("missing.csv").to_str().unwrap(),
        "--out",
        "x.csv",
    ]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.csv"));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn help_explains_every_subcommand() {
    let o = wiresort(&["--help"]);
    let text = String::from_utf8_lossy(&o.stdout);
    for cmd in ["env", "bench", "demo", "pipeline", "report", "render", "sweep"] {
        assert!(text.contains(cmd), "{text}");
    }
    let o = wiresort(&["env", "rollout", "--help"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("--no-init-noise"));
    for (path, expect) in [
        (&["train", "--help"][..], "dpfm"),
        (&["train", "dpfm", "--help"][..], "h8_e4_i20"),
        (&["train", "bc", "--help"][..], "--resume"),
        (&["dataset", "--help"][..], "chunks"),
        (&["dataset", "--help"][..], "phase-accuracy"),
        (&["train", "phase", "--help"][..], "--arch"),
        (&["eval", "--help"][..], "--phase-audit"),
        (&["compare", "--help"][..], "McNemar"),
        (&["bench", "--help"][..], "train"),
        (&["train", "residual", "--help"][..], "--offline-frac"),
        (&["train", "sac", "--help"][..], "--preset"),
        (&["sweep", "residual", "--help"][..], "--alphas"),
        (&["sweep", "run", "--help"][..], "--launcher"),
        (&["sweep", "run", "--help"][..], "--sbatch-arg"),
        (&["pipeline", "--help"][..], "quick"),
        (&["bench", "rl", "--help"][..], "--obs-dim"),
    ] {
        let o = wiresort(path);
        assert!(String::from_utf8_lossy(&o.stdout).contains(expect), "{path:?} lacks {expect}");
    }
}

#[test]
fn demo_runs_and_lifts_the_stick() {
    let o = wiresort(&["demo", "--bench-steps", "20"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("grasp held"), "{text}");
    assert!(text.contains("steps/CPU-s"), "{text}");
}

#[test]
fn collect_info_replay_round_trip() {
    let dir = temp_dir("collect");
    let out = dir.join("d.h5");
    let o = wiresort(&[
        "collect",
        "--sticks",
        "1",
        "--episodes",
        "2",
        "--order",
        "fixed",
        "--seed",
        "3",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    let v = stdout_json(&o);
    assert_eq!(v["demos"], 2);
    let info = stdout_json(&wiresort(&["dataset", "info", out.to_str().unwrap(), "--json"]));
    assert_eq!(info["demos"], 2);
    assert_eq!(info["obs_dim"], 60);
    assert_eq!(info["success_rate"], 1.0);
    assert_eq!(info["transitions"], v["transitions"]);
    let r = stdout_json(&wiresort(&["dataset", "replay", out.to_str().unwrap(), "--demo", "1", "--json"]));
    assert_eq!(r["max_obs_deviation"], 0.0);
    let o = wiresort(&["dataset", "info", dir.join("nope.h5").to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("nope.h5: no such file"));
    let o = wiresort(&["dataset", "replay", out.to_str().unwrap(), "--demo", "9"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("out of range"));
    let o = wiresort(&[
        "collect",
        "--sticks",
        "2",
        "--episodes",
        "3",
        "--order",
        "paired",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("multiple of 2"));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn oracle_stats_reports_success_and_agreement() {
    let v = stdout_json(&wiresort(&["oracle", "stats", "--sticks", "1", "--episodes", "2", "--json"]));
    assert_eq!(v["success_rate"], 1.0);
    assert_eq!(v["tracker_agreement"], 1.0);
    assert!(v["length_mean"].as_f64().unwrap() > 20.0);
}

#[test]
fn train_bc_and_dpfm_then_eval_smoke() {
    let dir = temp_dir("bc");
    let data = dir.join("d.h5");
    let run = dir.join("run");
    let o = wiresort(&[
        "collect",
        "--sticks",
        "1",
        "--episodes",
        "2",
        "--seed",
        "4",
        "--out",
        data.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let d = data.to_str().unwrap();
    let bc = [
        "train",
        "bc",
        "--dataset",
        d,
        "--out",
        run.to_str().unwrap(),
        "--epochs",
        "1",
        "--threads",
        "1",
        "--ema-decay",
        "0.9",
    ];
    let dpfm_run = dir.join("dpfm");
    let dp = dpfm_run.to_str().unwrap();
    let dpfm = [
        "train",
        "dpfm",
        "--dataset",
        d,
        "--out",
        dp,
        "--epochs",
        "1",
        "--threads",
        "1",
        "--channels",
        "16,32",
        "--config",
        "h4_e2_i3",
        "--snapshot-every",
        "1",
    ];
    for args in [&bc[..], &dpfm[..]] {
        let o = wiresort(args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let out = std::path::Path::new(args[5]);
        for f in [
            "model.safetensors",
            "checkpoint.json",
            "config.json",
            "metrics.jsonl",
            "train_state.safetensors",
        ] {
            assert!(out.join(f).exists(), "{f}");
        }
        let eval = ["eval", "--checkpoint", args[5], "--episodes", "2", "--json"];
        let v = stdout_json(&wiresort(&eval));
        for key in ["success_rate", "return_mean", "return_std", "length_mean", "episodes", "seed"] {
            assert!(!v[key].is_null(), "{key}");
        }
        assert_eq!(v["episodes"], 2);
        assert_eq!(v, stdout_json(&wiresort(&eval)), "same seed, same numbers");
    }
    // The two policies on the same resets, compared pair by pair.
    let files: Vec<String> = [r_path(&run), r_path(&dpfm_run)]
        .iter()
        .enumerate()
        .map(|(i, ck)| {
            let f = dir.join(format!("eval_{i}.json")).to_str().unwrap().to_string();
            let o = wiresort(&["eval", "--checkpoint", ck, "--episodes", "2", "--out", &f]);
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            f
        })
        .collect();
    let cmp_json = dir.join("cmp.json");
    let o = wiresort(&[
        "compare",
        "--a",
        &files[0],
        "--b",
        &files[1],
        "--a-name",
        "mlp",
        "--json",
        cmp_json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains("| episodes | mlp | B |") && table.contains("| 2 (seed 1000) |"), "{table}");
    let rows: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&cmp_json).unwrap()).unwrap();
    assert_eq!(rows[0]["episodes"], 2);
    let o = wiresort(&["compare", "--a", &files[0], "--b", &files[1], "--b", &files[0]]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("one B file per A file"));
    // `train bc` keeps its last epoch by default, `train dpfm` its best validation epoch.
    let config = |d: &std::path::Path| std::fs::read_to_string(d.join("config.json")).unwrap();
    assert!(config(&run).contains("\"keep\": \"last\"") && !config(&dpfm_run).contains("keep"));
    // The snapshot is a checkpoint eval takes; --force clears it with the rest of the old run.
    let snap = dpfm_run.join("snapshots").join("epoch_0001");
    let v = stdout_json(&wiresort(&[
        "eval",
        "--checkpoint",
        snap.to_str().unwrap(),
        "--episodes",
        "1",
        "--json",
    ]));
    assert_eq!(v["episodes"], 1);
    // An ensemble of the two (one dataset) is a checkpoint that acts; options for one DPFM
    // network are refused on it, and so is replacing it without --force.
    let r = run.to_str().unwrap();
    let ens_dir = dir.join("ens");
    let e = ens_dir.to_str().unwrap();
    let o = wiresort(&["ensemble", "--out", e, r, dp]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = wiresort(&["eval", "--checkpoint", e, "--episodes", "1"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && text.contains("ensemble of 2"),
        "{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = wiresort(&["eval", "--checkpoint", e, "--episodes", "1", "--exec", "1"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("is an ensemble"));
    let o = wiresort(&["ensemble", "--out", e, r, dp]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--force"));
    // `train bc --members 2` trains two seeds and writes their ensemble; again it needs --resume
    // (then a no-op for the finished members).
    let m = dir.join("members");
    let members = [&bc[..4], &["--out", m.to_str().unwrap(), "--epochs", "1", "--members", "2"]].concat();
    for extra in [&[][..], &["--resume"]] {
        let o = wiresort(&[&members[..], extra].concat());
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let o = wiresort(&members);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--force"));
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(m.join("checkpoint.json")).unwrap()).unwrap();
    assert_eq!(meta["members"], serde_json::json!(["members/m0", "members/m1"]));
    let w = |k: &str| std::fs::read(m.join("members").join(k).join("model.safetensors")).unwrap();
    assert!(w("m0") != w("m1"), "the members' seeds differ");
    let o = wiresort(&["eval", "--checkpoint", m.to_str().unwrap(), "--episodes", "1"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("ensemble of 2"));
    // Its report plots every member's learning curve.
    let o = wiresort(&["report", m.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(m.join("report.md")).unwrap();
    assert!(md.contains("an ensemble of 2"), "{md}");
    let o = wiresort(&[&dpfm[..dpfm.len() - 2], &["--force"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!dpfm_run.join("snapshots").exists(), "--force removed the old snapshots");
    let o = wiresort(&[&dpfm[..], &["--force"]].concat());
    assert!(o.status.success() && snap.exists(), "{}", String::from_utf8_lossy(&o.stderr));
    // DAgger: the BC policy acts and the expert labels; the new file starts with the old demos,
    // and the old demos' resets are refused.
    let dag = dir.join("dagger.h5");
    let g = dag.to_str().unwrap();
    let dagger = ["collect", "--dagger", r, "--include", d, "--episodes", "1", "--out", g, "--quiet"];
    let o = wiresort(&[&dagger[..], &["--seed", "5"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(stdout_json(&wiresort(&["dataset", "info", g, "--json"]))["demos"], 3);
    let o = wiresort(&[&dagger[..], &["--seed", "4", "--force"]].concat());
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("another seed"));
    assert_eq!(
        stdout_json(&wiresort(&["dataset", "info", g, "--json"]))["demos"],
        3,
        "the refused run left it"
    );
    // The checkpoint knows its task: another task or object count is refused by name.
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("checkpoint.json")).unwrap()).unwrap();
    assert_eq!(meta["env"]["sticks"], 1, "the task is stored");
    for (extra, says) in [
        (&["--task", "cables"][..], "trained on the sticks task"),
        (&["--sticks", "2"][..], "trained for 1 object"),
    ] {
        let o = wiresort(&[&["eval", "--checkpoint", r, "--episodes", "1"][..], extra].concat());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(says), "{extra:?}: {err}");
    }
    // Training into a finished run needs --resume; resuming a finished run is a no-op.
    let o = wiresort(&dpfm);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--resume"));
    let o = wiresort(&[&dpfm[..], &["--resume"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let c = stdout_json(&wiresort(&["dataset", "chunks", d, "--horizon", "8", "--exec", "4", "--json"]));
    let (e, h) = (c["exec_crossing"].as_f64().unwrap(), c["horizon_crossing"].as_f64().unwrap());
    assert!(0.0 < e && e <= h && h < 1.0, "{c}");
    let o =
        stdout_json(&wiresort(&["eval", "--policy", "oracle", "--sticks", "1", "--episodes", "2", "--json"]));
    assert_eq!(o["success_rate"], 1.0);
    // The whole residual loop on the DPFM base, one and two environments: a row each, with rates.
    let bench = ["bench", "residual", "--base", dp, "--dataset", d, "--envs", "1,2", "--presets", "cpu"];
    let o = wiresort(&[&bench[..], &["--steps", "8", "--threads", "1"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let rows: Vec<Vec<&str>> =
        text.lines().filter(|l| l.starts_with("cpu")).map(|l| l.split_whitespace().collect()).collect();
    assert_eq!(rows.len(), 2, "{text}");
    for r in &rows {
        assert!(r[3].parse::<f64>().unwrap() > 0.0 && r[4].parse::<f64>().unwrap() > 0.0, "{text}");
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn wire_demos_train_a_policy_that_evaluates_on_the_wire_task() {
    let dir = temp_dir("wires");
    let data = dir.join("w.h5");
    let run = dir.join("run");
    let (d, r) = (data.to_str().unwrap(), run.to_str().unwrap());
    let o = wiresort(&["collect", "--task", "cables", "--wires", "1", "--episodes", "1", "--out", d]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = wiresort(&["train", "bc", "--dataset", d, "--out", r, "--epochs", "1", "--threads", "1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // No --task needed: the checkpoint evaluates on the wire task it was trained on.
    let v = stdout_json(&wiresort(&["eval", "--checkpoint", r, "--episodes", "1", "--json"]));
    assert_eq!(v["episodes"], 1, "{v}");
    let o = wiresort(&["eval", "--checkpoint", r, "--episodes", "1", "--task", "sticks"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("trained on the cables task"));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn an_object_set_policy_trains_on_two_counts_and_evaluates_at_a_third() {
    let dir = temp_dir("object-set");
    let (one, two, set, flat) = (dir.join("n1.h5"), dir.join("n2.h5"), dir.join("set"), dir.join("flat"));
    let (one, two, set, flat) =
        (one.to_str().unwrap(), two.to_str().unwrap(), set.to_str().unwrap(), flat.to_str().unwrap());
    for (n, out) in [("1", one), ("2", two)] {
        let o = wiresort(&["collect", "--sticks", n, "--episodes", "1", "--out", out]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let train = ["train", "bc", "--dataset", one, "--also-dataset", two, "--epochs", "1", "--threads", "1"];
    let o = wiresort(&[&train[..], &["--out", flat]].concat());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("hold different tasks"),
        "a flat MLP takes datasets of one task only"
    );
    let o = wiresort(&[&train[..], &["--out", set, "--object-set"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v =
        stdout_json(&wiresort(&["eval", "--checkpoint", set, "--sticks", "3", "--episodes", "1", "--json"]));
    assert_eq!(v["episodes"], 1, "{v}");
    assert_eq!(v["per_episode"][0]["length"], 825, "a three-stick episode, to the N = 3 horizon: {v}");
    // A flat policy keeps refusing another N.
    let o = wiresort(&["train", "bc", "--dataset", two, "--out", flat, "--epochs", "1", "--threads", "1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = wiresort(&["eval", "--checkpoint", flat, "--sticks", "3", "--episodes", "1"]);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("contradicts"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_trained_phase_detector_is_scored_and_feeds_an_obs_phase_policy() {
    let dir = temp_dir("phase");
    let data = dir.join("d.h5");
    let (d, det, bc, bco) = (data.to_str().unwrap(), dir.join("det"), dir.join("bc"), dir.join("bc_obs"));
    let o = wiresort(&["collect", "--sticks", "1", "--episodes", "2", "--seed", "3", "--out", d]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (det, bc, bco) = (det.to_str().unwrap(), bc.to_str().unwrap(), bco.to_str().unwrap());
    let o = wiresort(&[
        "train",
        "phase",
        "--dataset",
        d,
        "--out",
        det,
        "--epochs",
        "2",
        "--hidden",
        "16",
        "--threads",
        "1",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && text.contains("validation accuracy"),
        "{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v = stdout_json(&wiresort(&["dataset", "phase-accuracy", d, "--phase-model", det, "--json"]));
    assert_eq!(v[0]["source"], "tracker");
    assert!(v[0]["accuracy"].as_f64().unwrap() > 0.99, "the tracker reproduces the expert's labels: {v}");
    assert!(v[1]["accuracy"].as_f64().unwrap() > 0.0, "{v}");
    assert!(v[2]["source"].as_str().unwrap().starts_with("hybrid"), "{v}");
    assert_eq!(v[2]["phase_accuracy"], v[0]["phase_accuracy"], "the hybrid's phase is the tracker's");
    for (run, cond) in [(bc, "obs+phase"), (bco, "obs")] {
        let o = wiresort(&[
            "train",
            "bc",
            "--dataset",
            d,
            "--out",
            run,
            "--epochs",
            "1",
            "--threads",
            "1",
            "--condition",
            cond,
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let eval = ["eval", "--checkpoint", bc, "--episodes", "1", "--json", "--phase-audit"];
    let v = stdout_json(&wiresort(&[&eval[..], &["--phase-model", det]].concat()));
    let audit = &v["phase_audit"]["events"];
    assert!(audit["learned"]["steps"].as_u64().unwrap() > 0, "{v}");
    assert_eq!(audit["learned"]["steps"], audit["tracker"]["steps"]);
    assert_eq!(audit["learned"]["steps"], v["phase_audit"]["rules"]["learned"]["steps"]);
    let plain = stdout_json(&wiresort(&eval));
    assert!(
        plain["phase_audit"]["events"]["learned"].is_null()
            && plain["phase_audit"]["events"]["tracker"]["steps"].as_u64().unwrap() > 0
    );
    for (args, says) in [
        (
            vec!["eval", "--checkpoint", bco, "--episodes", "1", "--phase-model", det],
            "takes no phase context",
        ),
        (vec!["eval", "--checkpoint", bc, "--episodes", "1", "--phase-model", bc], "no detector.json"),
        (vec!["eval", "--checkpoint", det, "--episodes", "1"], "is a phase detector"),
        (vec!["eval", "--checkpoint", bc, "--phase-source", "learned"], "--phase-model"),
    ] {
        let o = wiresort(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(says), "{args:?}: {err}");
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn render_writes_a_gif_or_says_why_not() {
    let d = temp_dir("render");
    let out = d.join("video");
    let o = wiresort(&[
        "render",
        "--policy",
        "oracle",
        "--episodes",
        "1",
        "--every",
        "25",
        "--width",
        "64",
        "--height",
        "48",
        "--out",
        out.to_str().unwrap(),
    ]);
    if !o.status.success() {
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("EGL"), "a failure must name the missing renderer: {err}");
        eprintln!("SKIPPED render smoke test: no offscreen renderer on this machine ({err})");
        return;
    }
    let gif = std::fs::read(out.join("episode_0.gif")).unwrap();
    assert!(gif.starts_with(b"GIF89a") && gif.len() > 1_000, "{} bytes", gif.len());
    assert_eq!(u16::from_le_bytes([gif[6], gif[7]]), 64, "GIF width");
    assert_eq!(u16::from_le_bytes([gif[8], gif[9]]), 48, "GIF height");
    std::fs::remove_dir_all(d).ok();
}
