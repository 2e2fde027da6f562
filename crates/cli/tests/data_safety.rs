//! Nothing a user typed loses data: every command that writes refuses to replace what it did not
//! create (unless `--force`), contradicting options are refused, and a killed command leaves no
//! partial file under a final name (and no temporary file after the next run).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_wiresort"))
}

fn wiresort(args: &[&str]) -> Output {
    bin().args(args).output().expect("runs the binary")
}

fn ok(o: &Output) {
    assert!(o.status.success(), "stderr: {}", String::from_utf8_lossy(&o.stderr));
}

/// Asserts failure and returns stderr.
fn refused(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "expected a refusal; stdout: {}", String::from_utf8_lossy(&o.stdout));
    err
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wiresort-safety-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A 2-demo N = 1 collection into `out` (`extra` may give its own `--episodes`).
fn collect(out: &Path, extra: &[&str]) -> Output {
    let episodes: &[&str] = if extra.contains(&"--episodes") { &[] } else { &["--episodes", "2"] };
    let args = [&["collect", "--sticks", "1", "--seed", "4", "--out", s(out)][..], episodes, extra].concat();
    wiresort(&args)
}

/// Entries of `dir` whose name ends in `.tmp`.
fn temps(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect()
}

#[test]
fn collect_refuses_to_replace_a_dataset_and_empty_or_clashing_outputs() {
    let d = temp_dir("collect");
    let out = d.join("d.h5");
    std::fs::write(&out, b"somebody's dataset").unwrap();
    let err = refused(&collect(&out, &[]));
    assert!(err.contains("d.h5") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read(&out).unwrap(), b"somebody's dataset", "left untouched");
    ok(&collect(&out, &["--force"]));
    assert!(std::fs::read(&out).unwrap().starts_with(b"\x89HDF"), "replaced by a dataset");

    let err = refused(&collect(&d.join("e.h5"), &["--episodes", "0"]));
    assert!(err.contains("episodes") && err.contains("at least one"), "{err}");
    assert!(!d.join("e.h5").exists(), "nothing written");

    let f = d.join("f.h5");
    let err = refused(&collect(&f, &["--save-failures", s(&f)]));
    assert!(err.contains("failures file"), "{err}");
    let fail = d.join("fail.h5");
    std::fs::write(&fail, b"x").unwrap();
    let err = refused(&collect(&f, &["--save-failures", s(&fail)]));
    assert!(err.contains("fail.h5") && !f.exists(), "{err}");
    assert!(temps(&d).is_empty(), "{:?}", temps(&d));
    std::fs::remove_dir_all(d).ok();
}

/// Starts a long collection (with SIGHUP ignored if `nohup`) and waits until its temporary file
/// exists.
fn start_long_collect(out: &Path, nohup: bool) -> (std::process::Child, PathBuf) {
    use std::os::unix::process::CommandExt;
    let mut cmd = bin();
    cmd.args([
        "--quiet",
        "collect",
        "--sticks",
        "2",
        "--episodes",
        "5000",
        "--workers",
        "1",
        "--out",
        s(out),
    ]);
    // The child's dispositions must not depend on what the test inherited: a test run started
    // in the background of a non-interactive shell ignores SIGINT, which the child would keep.
    // SAFETY: only sets signal dispositions in the child before exec.
    unsafe {
        cmd.pre_exec(move || {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            libc::signal(libc::SIGTERM, libc::SIG_DFL);
            libc::signal(libc::SIGHUP, if nohup { libc::SIG_IGN } else { libc::SIG_DFL });
            Ok(())
        });
    }
    let child = cmd.spawn().unwrap();
    let name = out.file_name().unwrap().to_string_lossy();
    let tmp = out.with_file_name(format!(".{name}.{}.tmp", child.id()));
    let start = Instant::now();
    while !tmp.exists() {
        assert!(start.elapsed() < Duration::from_secs(60), "no temporary file {}", tmp.display());
        std::thread::sleep(Duration::from_millis(20));
    }
    (child, tmp)
}

fn signal(child: &std::process::Child, sig: libc::c_int) {
    // SAFETY: sends a signal to our own child process.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, sig) }, 0);
}

#[test]
fn an_interrupted_collect_leaves_nothing_and_a_killed_one_is_cleaned_up_next_time() {
    let d = temp_dir("signals");
    let out = d.join("d.h5");
    for sig in [libc::SIGINT, libc::SIGTERM] {
        let (mut child, tmp) = start_long_collect(&out, false);
        signal(&child, sig);
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(130), "signal {sig}: exit status");
        assert!(!tmp.exists() && !out.exists(), "signal {sig}: {:?}", temps(&d));
    }
    // Under nohup SIGHUP stays ignored: the run goes on (a closed terminal does not end it).
    let (mut child, tmp) = start_long_collect(&out, true);
    signal(&child, libc::SIGHUP);
    std::thread::sleep(Duration::from_millis(300));
    assert!(child.try_wait().unwrap().is_none(), "SIGHUP ended a run started with it ignored");
    signal(&child, libc::SIGINT);
    assert_eq!(child.wait().unwrap().code(), Some(130));
    assert!(!tmp.exists());
    // SIGKILL cannot be handled: the temporary file stays until the next collection of that file.
    let (mut child, tmp) = start_long_collect(&out, false);
    signal(&child, libc::SIGKILL);
    child.wait().unwrap();
    assert!(tmp.exists() && !out.exists());
    ok(&collect(&out, &[]));
    assert!(out.exists() && temps(&d).is_empty(), "{:?}", temps(&d));
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn trainers_write_only_into_new_empty_or_their_own_run_dirs() {
    let d = temp_dir("train");
    let data = d.join("d.h5");
    ok(&collect(&data, &[]));
    let train = |out: &Path, extra: &[&str]| {
        let args = [
            &["train", "bc", "--dataset", s(&data), "--out", s(out), "--epochs", "1", "--threads", "1"][..],
            extra,
        ]
        .concat();
        wiresort(&args)
    };
    // A folder of the user's own files.
    let mine = d.join("mine");
    std::fs::create_dir_all(&mine).unwrap();
    std::fs::write(mine.join("config.json"), b"{\"my\": \"settings\"}").unwrap();
    std::fs::write(mine.join("notes.txt"), b"keep me").unwrap();
    let err = refused(&train(&mine, &[]));
    assert!(err.contains("mine") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read(mine.join("config.json")).unwrap(), b"{\"my\": \"settings\"}");
    // A finished run without its resumable state (as committed under results/).
    let run = d.join("run");
    ok(&train(&run, &[]));
    std::fs::remove_file(run.join("train_state.safetensors")).unwrap();
    let before = std::fs::read(run.join("model.safetensors")).unwrap();
    let err = refused(&train(&run, &[]));
    assert!(err.contains("finished run"), "{err}");
    assert_eq!(std::fs::read(run.join("model.safetensors")).unwrap(), before, "checkpoint untouched");
    // --force starts over; files of other names stay.
    ok(&train(&mine, &["--force"]));
    assert_eq!(std::fs::read(mine.join("notes.txt")).unwrap(), b"keep me");
    assert!(mine.join("model.safetensors").exists());
    // Starting over removes the previous run's files (an old evaluation must not pass for the new
    // run's) — but not when the dataset is mistyped.
    std::fs::write(mine.join("eval_1000.json"), b"{}").unwrap();
    let bad = ["train", "bc", "--dataset", "nope.h5", "--out", s(&mine), "--epochs", "1", "--force"];
    assert!(refused(&wiresort(&bad)).contains("nope.h5"));
    assert!(mine.join("eval_1000.json").exists() && mine.join("train_state.safetensors").exists());
    ok(&train(&mine, &["--force"]));
    assert!(!mine.join("eval_1000.json").exists(), "the old run's evaluation is gone");
    assert!(refused(&train(&mine, &["--force", "--resume"])).contains("cannot be used with"));
    // The RL trainers follow the same rule.
    let o = wiresort(&[
        "train",
        "residual",
        "--base",
        s(&run),
        "--dataset",
        s(&data),
        "--out",
        s(&mine),
        "--steps",
        "10",
    ]);
    assert!(refused(&o).contains("already holds a"), "RL into a BC run dir is refused");

    // Evaluation: options that contradict the checkpoint are refused, not overridden.
    let err = refused(&wiresort(&["eval", "--checkpoint", s(&run), "--sticks", "2", "--episodes", "1"]));
    assert!(err.contains("--objects 2") && err.contains("1 object"), "{err}");
    let cfg = d.join("two.json");
    std::fs::write(&cfg, r#"{"sticks": 2}"#).unwrap();
    let err = refused(&wiresort(&["eval", "--checkpoint", s(&run), "--config", s(&cfg), "--episodes", "1"]));
    assert!(err.contains("two.json") && err.contains("2 object"), "{err}");
    let err = refused(&wiresort(&["eval", "--checkpoint", s(&run), "--order", "random", "--episodes", "1"]));
    assert!(err.contains("--order"), "{err}");
    ok(&wiresort(&["eval", "--checkpoint", s(&run), "--sticks", "1", "--episodes", "1"]));
    let report = d.join("eval.json");
    std::fs::write(&report, b"old").unwrap();
    let args = ["eval", "--checkpoint", s(&run), "--episodes", "1", "--out", s(&report)];
    assert!(refused(&wiresort(&args)).contains("--force"));
    ok(&wiresort(&[&args[..], &["--force"]].concat()));
    assert!(std::fs::read_to_string(&report).unwrap().contains("success_rate"));

    // Reports replace only their own files.
    std::fs::write(run.join("report.md"), b"my analysis").unwrap();
    let err = refused(&wiresort(&["report", s(&run)]));
    assert!(err.contains("report.md") && err.contains("not written by wiresort"), "{err}");
    assert_eq!(std::fs::read(run.join("report.md")).unwrap(), b"my analysis");
    ok(&wiresort(&["report", s(&run), "--force"]));
    ok(&wiresort(&["report", s(&run)]));
    assert!(std::fs::read_to_string(run.join("report.md")).unwrap().contains("# wiresort BC run"));

    // A sweep into a folder of other files (a foreign summary.json) is refused before any training.
    let sweep = d.join("sweep");
    std::fs::create_dir_all(&sweep).unwrap();
    std::fs::write(sweep.join("summary.json"), b"[]").unwrap();
    let o = wiresort(&[
        "sweep",
        "residual",
        "--base",
        s(&run),
        "--dataset",
        s(&data),
        "--out",
        s(&sweep),
        "--alphas",
        "0.1",
        "--offline-fracs",
        "0.5",
        "--steps",
        "10",
    ]);
    assert!(refused(&o).contains("holds no sweep.json"));
    assert_eq!(std::fs::read_dir(&sweep).unwrap().count(), 1, "nothing trained or written");

    // A pipeline into a non-empty folder that holds no pipeline.
    let o = wiresort(&["pipeline", "--config", "quick", "--out", s(&mine)]);
    assert!(refused(&o).contains("holds no pipeline"));
    std::fs::remove_dir_all(d).ok();
}

#[test]
fn rollout_and_render_outputs_are_not_replaced_silently() {
    let d = temp_dir("render");
    let actions = d.join("a.csv");
    std::fs::write(&actions, "0,0,0,0,0,0,0\n").unwrap();
    let out = d.join("obs.csv");
    std::fs::write(&out, b"mine").unwrap();
    let args = ["env", "rollout", "--sticks", "1", "--actions", s(&actions), "--out", s(&out)];
    assert!(refused(&wiresort(&args)).contains("--force"));
    assert_eq!(std::fs::read(&out).unwrap(), b"mine");
    ok(&wiresort(&[&args[..], &["--force"]].concat()));

    let video = d.join("video");
    std::fs::create_dir_all(&video).unwrap();
    std::fs::write(video.join("episode_0.gif"), b"my gif").unwrap();
    let args = [
        "render",
        "--policy",
        "oracle",
        "--every",
        "25",
        "--width",
        "32",
        "--height",
        "24",
        "--out",
        s(&video),
    ];
    let err = refused(&wiresort(&args));
    assert!(err.contains("episode_0.gif") && err.contains("not written by wiresort"), "{err}");
    assert_eq!(std::fs::read(video.join("episode_0.gif")).unwrap(), b"my gif");
    let err = refused(&wiresort(&["render", "--checkpoint", s(&d), "--sticks", "2", "--out", s(&video)]));
    assert!(err.contains("--objects"), "{err}");
    std::fs::remove_dir_all(d).ok();
}
