//! The Slurm launcher: one `sbatch` job array per submission, one array task per point, and the
//! tasks' states from `squeue`, `scontrol` and (where the cluster keeps accounting) `sacct`.
//! Only Slurm's own commands are used; nothing of ours runs between submissions.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde::{Deserialize, Serialize};

use crate::SweepError;
use crate::error::file_err;

/// Options of the array job (`sbatch`'s own flags).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmOptions {
    /// `--partition`.
    pub partition: Option<String>,
    /// `--time` (e.g. `02:00:00`).
    pub time: Option<String>,
    /// `--cpus-per-task`; also the libtorch threads of each task.
    pub cpus_per_task: usize,
    /// `--mem` (e.g. `8G`).
    pub mem: Option<String>,
    /// Further `sbatch` arguments, as given (e.g. `--qos=long`, `--account=lab`).
    pub extra: Vec<String>,
}

/// One `sbatch` call.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Submission {
    /// The array job's id.
    pub job: String,
    /// The point indices it runs.
    pub indices: Vec<usize>,
    /// Its `sbatch` arguments.
    pub args: Vec<String>,
    /// Unix time of the submission.
    pub time: u64,
}

/// Folder of the scripts, logs and submissions.
pub fn slurm_dir(dir: &Path) -> PathBuf {
    dir.join("slurm")
}

/// `0,1,2,5,7,8` → `0-2,5,7-8` (sbatch's `--array` syntax).
pub fn array_ranges(indices: &[usize]) -> String {
    let mut sorted = indices.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    let mut parts = Vec::new();
    let mut i = 0;
    while i < sorted.len() {
        let mut j = i;
        while j + 1 < sorted.len() && sorted[j + 1] == sorted[j] + 1 {
            j += 1;
        }
        parts.push(if i == j { sorted[i].to_string() } else { format!("{}-{}", sorted[i], sorted[j]) });
        i = j + 1;
    }
    parts.join(",")
}

/// The batch script: every array task runs `wiresort sweep task DIR --index $SLURM_ARRAY_TASK_ID`
/// from the sweep's working directory. The job's options are `sbatch` arguments
/// ([`sbatch_args`]), recorded in each [`Submission`].
pub fn script(dir: &Path, cwd: &Path, exe: &Path) -> String {
    let q = |p: &Path| shell_quote(&p.display().to_string());
    format!(
        "#!/bin/bash\n# Written by `wiresort sweep`: one array task per point of sweep.json (options: slurm/submissions.jsonl).\nset -euo pipefail\ncd {}\nexec {} sweep task {} --index \"$SLURM_ARRAY_TASK_ID\"\n",
        q(cwd),
        q(exe),
        q(dir)
    )
}

/// The `sbatch` arguments of a submission of `indices`. `--requeue`: a task that Slurm requeues
/// (preemption with `PreemptMode=REQUEUE`, node failure) runs again and resumes its point.
pub fn sbatch_args(dir: &Path, indices: &[usize], opts: &SlurmOptions) -> Vec<String> {
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "sweep".into());
    let mut a = vec![
        "--parsable".to_string(),
        format!("--array={}", array_ranges(indices)),
        format!("--job-name=wiresort-{name}"),
        format!("--output={}", slurm_dir(dir).join("%A_%a.log").display()),
        format!("--cpus-per-task={}", opts.cpus_per_task),
        "--requeue".into(),
    ];
    a.extend(opts.partition.iter().map(|p| format!("--partition={p}")));
    a.extend(opts.time.iter().map(|t| format!("--time={t}")));
    a.extend(opts.mem.iter().map(|m| format!("--mem={m}")));
    a.extend(opts.extra.iter().cloned());
    a
}

fn shell_quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "/._-+=:%@,".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

fn run(cmd: &mut Command) -> Result<String, SweepError> {
    let shown = format!("{cmd:?}").replace('"', "");
    let out = cmd.output().map_err(|e| SweepError::Slurm {
        command: shown.clone(),
        message: format!("{e} (is Slurm installed and on PATH, and SLURM_CONF set where needed?)"),
    })?;
    if !out.status.success() {
        return Err(SweepError::Slurm {
            command: shown,
            message: format!("{}: {}", out.status, String::from_utf8_lossy(&out.stderr).trim()),
        });
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Submits `indices` of the sweep in `dir` as one array job; records it in
/// `slurm/submissions.jsonl`.
pub fn submit(
    dir: &Path,
    cwd: &Path,
    exe: &Path,
    indices: &[usize],
    opts: &SlurmOptions,
) -> Result<Submission, SweepError> {
    let sdir = slurm_dir(dir);
    std::fs::create_dir_all(&sdir).map_err(file_err(&sdir))?;
    let path = sdir.join("sweep.sbatch");
    wiresort_io::atomic_write(&path, script(dir, cwd, exe).as_bytes())?;
    let args = sbatch_args(dir, indices, opts);
    let out = run(Command::new("sbatch").args(&args).arg(&path))?;
    // `--parsable` prints `jobid` or `jobid;cluster`.
    let job = out.trim().split(';').next().unwrap_or("").to_string();
    if job.is_empty() || !job.chars().all(|c| c.is_ascii_digit()) {
        return Err(SweepError::Slurm {
            command: "sbatch --parsable".into(),
            message: format!("unexpected output {out:?}"),
        });
    }
    let time =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let sub = Submission { job, indices: indices.to_vec(), args, time };
    let log = sdir.join("submissions.jsonl");
    let mut f = std::fs::OpenOptions::new().create(true).append(true).open(&log).map_err(file_err(&log))?;
    writeln!(f, "{}", serde_json::to_string(&sub).expect("serialises")).map_err(file_err(&log))?;
    f.sync_all().map_err(file_err(&log))?;
    Ok(sub)
}

/// Every submission of the sweep in `dir`, oldest first.
pub fn submissions(dir: &Path) -> Result<Vec<Submission>, SweepError> {
    let path = slurm_dir(dir).join("submissions.jsonl");
    if !path.exists() {
        return Ok(vec![]);
    }
    let text = std::fs::read_to_string(&path).map_err(file_err(&path))?;
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .enumerate()
        .map(|(i, l)| {
            serde_json::from_str(l)
                .map_err(|e| SweepError::File { path: path.clone(), message: format!("line {}: {e}", i + 1) })
        })
        .collect()
}

/// The latest submission of each point index: index → array task id `<job>_<index>`.
pub fn latest_tasks(subs: &[Submission]) -> BTreeMap<usize, String> {
    let mut m = BTreeMap::new();
    for s in subs {
        for &i in &s.indices {
            m.insert(i, format!("{}_{i}", s.job));
        }
    }
    m
}

/// Slurm's state (`PENDING`, `RUNNING`, `CANCELLED`, …) of each array task `<job>_<index>` of
/// `jobs` that Slurm still knows: `squeue` for queued and running tasks, then `scontrol` for
/// recently finished ones, then `sacct` where accounting is on (its absence is not an error).
pub fn task_states(jobs: &[String]) -> Result<BTreeMap<String, String>, SweepError> {
    let mut states = BTreeMap::new();
    if jobs.is_empty() {
        return Ok(states);
    }
    let list = jobs.join(",");
    // squeue fails for job ids it has forgotten: ask per job then.
    let queued =
        run(Command::new("squeue").args(["--noheader", "--array", "--format=%F_%K|%T", "--jobs", &list]))
            .or_else(|_| {
                let mut all = String::new();
                for j in jobs {
                    if let Ok(o) = run(Command::new("squeue").args([
                        "--noheader",
                        "--array",
                        "--format=%F_%K|%T",
                        "--jobs",
                        j,
                    ])) {
                        all += &o;
                    }
                }
                Ok::<_, SweepError>(all)
            })?;
    for line in queued.lines() {
        if let Some((id, st)) = line.trim().split_once('|') {
            states.insert(id.to_string(), st.to_string());
        }
    }
    for j in jobs {
        if let Ok(text) = run(Command::new("scontrol").args(["show", "job", "-o", j])) {
            for line in text.lines() {
                let field =
                    |k: &str| line.split_whitespace().find_map(|w| w.strip_prefix(k).map(str::to_string));
                if let (Some(aj), Some(at), Some(st)) =
                    (field("ArrayJobId="), field("ArrayTaskId="), field("JobState="))
                {
                    states.entry(format!("{aj}_{at}")).or_insert(st);
                }
            }
        }
        if let Ok(text) = run(Command::new("sacct").args([
            "--noheader",
            "--parsable2",
            "-X",
            "--format=JobID,State",
            "-j",
            j,
        ])) {
            for line in text.lines() {
                if let Some((id, st)) = line.split_once('|') {
                    let st = st.split_whitespace().next().unwrap_or(st);
                    states.entry(id.to_string()).or_insert_with(|| st.to_string());
                }
            }
        }
    }
    Ok(states)
}

/// Whether a Slurm state means the task will still run or is running.
pub fn is_active(state: &str) -> bool {
    matches!(
        state,
        "PENDING"
            | "CONFIGURING"
            | "RUNNING"
            | "COMPLETING"
            | "REQUEUED"
            | "REQUEUE_HOLD"
            | "REQUEUE_FED"
            | "RESIZING"
            | "SUSPENDED"
            | "STAGE_OUT"
            | "SIGNALING"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_ranges_compress_runs() {
        assert_eq!(array_ranges(&[0, 1, 2, 5, 7, 8]), "0-2,5,7-8");
        assert_eq!(array_ranges(&[3]), "3");
        assert_eq!(array_ranges(&[2, 0, 1, 1]), "0-2");
    }

    #[test]
    fn script_runs_the_task_from_the_sweeps_cwd_with_the_options() {
        let opts = SlurmOptions {
            partition: Some("cpu".into()),
            time: Some("01:00:00".into()),
            cpus_per_task: 2,
            mem: Some("4G".into()),
            extra: vec!["--qos=long".into()],
        };
        let s = script(Path::new("/s/my sweep"), Path::new("/w"), Path::new("/b/wiresort"));
        for want in
            ["cd /w\n", "exec /b/wiresort sweep task '/s/my sweep' --index \"$SLURM_ARRAY_TASK_ID\"\n"]
        {
            assert!(s.contains(want), "{want} not in\n{s}");
        }
        let a = sbatch_args(Path::new("/s/my sweep"), &[0, 1, 4], &opts).join(" ");
        assert_eq!(
            a,
            "--parsable --array=0-1,4 --job-name=wiresort-my sweep --output=/s/my sweep/slurm/%A_%a.log \
             --cpus-per-task=2 --requeue --partition=cpu --time=01:00:00 --mem=4G --qos=long"
        );
        assert!(is_active("PENDING") && !is_active("CANCELLED") && !is_active("COMPLETED"));
    }
}
