//! The sweep's description: the command, its axes and seeds, and the points they expand to.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::SweepError;
use crate::error::file_err;

/// File of the spec in the sweep directory.
pub const SPEC_JSON: &str = "sweep.json";
/// Version of [`SweepSpec`]'s layout.
pub const SPEC_VERSION: u32 = 1;
/// Flags a sweep sets on every point itself; the command may not give them (nor a grid axis).
const RESERVED: [&str; 6] = ["out", "seed", "resume", "force", "threads", "workers"];

/// One axis of the grid: a flag of the command and the values it takes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// The flag without its dashes, e.g. `alpha` for `--alpha`.
    pub flag: String,
    /// Its values, as typed.
    pub values: Vec<String>,
}

impl Axis {
    /// Parses `flag=v1,v2,…` (the `--grid` syntax).
    pub fn parse(text: &str) -> Result<Self, SweepError> {
        let (flag, values) = text
            .split_once('=')
            .ok_or_else(|| SweepError::Spec(format!("grid axis `{text}`: expected FLAG=V1,V2,…")))?;
        let axis = Axis {
            flag: flag.trim_start_matches('-').to_string(),
            values: values.split(',').map(str::to_string).collect(),
        };
        axis.validate()?;
        Ok(axis)
    }

    fn validate(&self) -> Result<(), SweepError> {
        let ok_name =
            |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !ok_name(&self.flag) {
            return Err(SweepError::Spec(format!(
                "grid axis flag `{}`: letters, digits and `-` only",
                self.flag
            )));
        }
        if RESERVED.contains(&self.flag.as_str()) {
            return Err(SweepError::Spec(format!(
                "--{} is set by the sweep on every point (seeds: --seeds; threads: the sweep's --threads)",
                self.flag
            )));
        }
        if let Some(v) =
            self.values.iter().enumerate().find_map(|(i, v)| self.values[..i].contains(v).then_some(v))
        {
            return Err(SweepError::Spec(format!("grid axis `{}`: value {v} is repeated", self.flag)));
        }
        if self.values.is_empty() || self.values.iter().any(|v| !ok_name(&v.replace(['.', '+'], "_"))) {
            return Err(SweepError::Spec(format!(
                "grid axis `{}`: values must be non-empty and made of letters, digits, `.`, `+`, `-` (got {:?})",
                self.flag, self.values
            )));
        }
        Ok(())
    }
}

/// The evaluation every point of a training sweep ends with (`wiresort eval` of its run dir).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FinalEval {
    /// Held-out episodes.
    pub episodes: usize,
    /// Evaluation seed of training seed 0; the point with training seed `s` is evaluated on
    /// `seed + s`, so that seeds vary the held-out episodes too.
    pub seed: u64,
}

/// One point of the sweep: a combination of axis values and a seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Point {
    /// Its position in [`SweepSpec::points`] (the Slurm array index).
    pub index: usize,
    /// Name of its run dir and state file, e.g. `alpha0.1_seed2`.
    pub name: String,
    /// Its seed (the training seed, or the evaluation seed of an `eval` sweep).
    pub seed: u64,
    /// Its axis values, by flag.
    pub values: BTreeMap<String, String>,
}

/// What a sweep runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandKind {
    /// `train …`: a run dir per point, then its final evaluation.
    Train,
    /// `eval …`: an evaluation report per point.
    Eval,
    /// `collect …`: a dataset shard per point (`points/<name>.h5`), each seed its own resets;
    /// `train bc|dpfm --dataset SWEEP_DIR` trains on every shard.
    Collect,
}

/// A sweep: stored as [`SPEC_JSON`] in its directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// [`SPEC_VERSION`].
    pub version: u32,
    /// The wiresort command of every point, without `--out`, `--seed` and the axes' flags,
    /// e.g. `["train", "bc", "--dataset", "demos.h5", "--epochs", "40"]`.
    pub command: Vec<String>,
    /// `train` or `eval`.
    pub kind: CommandKind,
    /// Working directory the command's relative paths are relative to (where the sweep was
    /// created; array tasks run from it).
    pub cwd: PathBuf,
    /// Grid axes (their product is the grid).
    pub axes: Vec<Axis>,
    /// Seeds: an axis of their own, innermost.
    pub seeds: Vec<u64>,
    /// Threads of every point (`--threads` of a training, `--workers` of an evaluation); fixed
    /// for the sweep, since a resumed training must run as it started.
    pub threads: usize,
    /// Final evaluation of training points (`None` for an `eval` sweep).
    pub final_eval: Option<FinalEval>,
    /// Every grid point × seed.
    pub points: Vec<Point>,
}

impl SweepSpec {
    /// Expands `axes` × `seeds` into points. `command` is the wiresort command without the
    /// program name (`train …` or `eval …`).
    pub fn new(
        command: Vec<String>,
        axes: Vec<Axis>,
        seeds: Vec<u64>,
        threads: usize,
        final_eval: Option<FinalEval>,
        cwd: PathBuf,
    ) -> Result<Self, SweepError> {
        if threads == 0 {
            return Err(SweepError::Spec("--threads: at least 1".into()));
        }
        let kind = match command.first().map(String::as_str) {
            Some("train") => CommandKind::Train,
            Some("eval") => CommandKind::Eval,
            Some("collect") => CommandKind::Collect,
            _ => {
                return Err(SweepError::Spec(format!(
                    "the command must be a `train …`, `eval …` or `collect …` command of wiresort, got {command:?}"
                )));
            }
        };
        if kind != CommandKind::Train && final_eval.is_some() {
            return Err(SweepError::Spec("only a `train` sweep has a final evaluation".into()));
        }
        if kind == CommandKind::Train && final_eval.is_none() {
            return Err(SweepError::Spec("a `train` sweep needs its final evaluation".into()));
        }
        if seeds.is_empty() {
            return Err(SweepError::Spec("--seeds: give at least one seed".into()));
        }
        let mut unique = seeds.clone();
        unique.sort_unstable();
        unique.dedup();
        if unique.len() != seeds.len() {
            return Err(SweepError::Spec(format!("--seeds {seeds:?}: a seed is repeated")));
        }
        for (i, a) in axes.iter().enumerate() {
            a.validate()?;
            if axes[..i].iter().any(|b| b.flag == a.flag) {
                return Err(SweepError::Spec(format!("grid axis --{} given twice", a.flag)));
            }
        }
        for arg in &command {
            let Some(flag) = arg.strip_prefix("--") else { continue };
            let flag = flag.split('=').next().unwrap_or(flag);
            if RESERVED.contains(&flag) {
                return Err(SweepError::Spec(format!(
                    "the command gives --{flag}; the sweep sets it on every point (leave it out{})",
                    if flag == "threads" || flag == "workers" { "; give the sweep's --threads" } else { "" }
                )));
            }
            if axes.iter().any(|a| a.flag == flag) {
                return Err(SweepError::Spec(format!(
                    "the command gives --{flag}, which is also a grid axis (leave it out of the command)"
                )));
            }
        }
        let mut points = Vec::new();
        let mut combos: Vec<BTreeMap<String, String>> = vec![BTreeMap::new()];
        for a in &axes {
            combos = combos
                .into_iter()
                .flat_map(|c| {
                    a.values.iter().map(move |v| {
                        let mut c = c.clone();
                        c.insert(a.flag.clone(), v.clone());
                        c
                    })
                })
                .collect();
        }
        for values in combos {
            for &seed in &seeds {
                let mut name: String =
                    axes.iter().map(|a| format!("{}{}_", a.flag, values[&a.flag])).collect();
                name.push_str(&format!("seed{seed}"));
                points.push(Point { index: points.len(), name, seed, values: values.clone() });
            }
        }
        Ok(Self { version: SPEC_VERSION, command, kind, cwd, axes, seeds, threads, final_eval, points })
    }

    /// Reads `dir/sweep.json`.
    pub fn load(dir: &Path) -> Result<Self, SweepError> {
        let path = dir.join(SPEC_JSON);
        let text = std::fs::read_to_string(&path).map_err(file_err(&path))?;
        let spec: SweepSpec = serde_json::from_str(&text).map_err(file_err(&path))?;
        if spec.version != SPEC_VERSION {
            return Err(SweepError::File {
                path,
                message: format!("field `version`: {} (this wiresort reads {SPEC_VERSION})", spec.version),
            });
        }
        // The points must be what the command, axes and seeds expand to (a hand-edited file).
        let rebuilt = SweepSpec::new(
            spec.command.clone(),
            spec.axes.clone(),
            spec.seeds.clone(),
            spec.threads,
            spec.final_eval.clone(),
            spec.cwd.clone(),
        )
        .map_err(|e| SweepError::File { path: path.clone(), message: e.to_string() })?;
        if rebuilt != spec {
            return Err(SweepError::File {
                path,
                message: "field `points` (or `kind`): not what the command, axes and seeds expand to; the file was edited".into(),
            });
        }
        Ok(spec)
    }

    /// Writes `dir/sweep.json` atomically.
    pub fn save(&self, dir: &Path) -> Result<(), SweepError> {
        std::fs::create_dir_all(dir).map_err(file_err(dir))?;
        let text = serde_json::to_string_pretty(self).expect("a spec serialises");
        wiresort_io::atomic_write(&dir.join(SPEC_JSON), text.as_bytes())?;
        Ok(())
    }

    /// The point at array index `index`.
    pub fn point(&self, index: usize) -> Result<&Point, SweepError> {
        self.points.get(index).ok_or_else(|| {
            SweepError::Spec(format!(
                "no point {index}: the sweep has {} (0..{})",
                self.points.len(),
                self.points.len()
            ))
        })
    }

    /// Arguments of the point's own command (without the program name): the command, the
    /// axis flags, `--seed` and the output (its run dir, or its eval report).
    pub fn point_args(&self, dir: &Path, p: &Point) -> Vec<String> {
        let mut args = self.command.clone();
        for a in &self.axes {
            args.push(format!("--{}", a.flag));
            args.push(p.values[&a.flag].clone());
        }
        args.extend(["--seed".to_string(), p.seed.to_string()]);
        let out = match self.kind {
            CommandKind::Train => run_dir(dir, p),
            CommandKind::Eval => eval_report(dir, p),
            CommandKind::Collect => shard_file(dir, p),
        };
        args.extend(["--out".to_string(), out.display().to_string()]);
        args
    }

    /// Arguments of a training point's final evaluation (`None` for an `eval` sweep).
    pub fn final_eval_args(&self, dir: &Path, p: &Point) -> Option<Vec<String>> {
        let e = self.final_eval.as_ref()?;
        Some(
            [
                "eval",
                "--checkpoint",
                &run_dir(dir, p).display().to_string(),
                "--episodes",
                &e.episodes.to_string(),
                "--seed",
                &(e.seed + p.seed).to_string(),
                "--workers",
                &self.threads.to_string(),
                "--out",
                &eval_report(dir, p).display().to_string(),
                "--force",
            ]
            .map(str::to_string)
            .to_vec(),
        )
    }

    /// The axis values of a point without its seed, as `flag=value, …` (`-` when there are no
    /// axes): the group it belongs to across seeds.
    pub fn group_label(&self, p: &Point) -> String {
        if self.axes.is_empty() {
            return "-".into();
        }
        self.axes.iter().map(|a| format!("{}={}", a.flag, p.values[&a.flag])).collect::<Vec<_>>().join(", ")
    }
}

/// The run dir of a training point.
pub fn run_dir(dir: &Path, p: &Point) -> PathBuf {
    dir.join(&p.name)
}

/// The dataset shard of a `collect` point (`wiresort collect --out`).
pub fn shard_file(dir: &Path, p: &Point) -> PathBuf {
    dir.join("points").join(format!("{}.h5", p.name))
}

/// The dataset shards of a `collect` sweep in point order (the files of the points not yet done
/// are missing).
pub fn shard_files(spec: &SweepSpec, dir: &Path) -> Vec<PathBuf> {
    spec.points.iter().map(|p| shard_file(dir, p)).collect()
}

/// The evaluation report of a point (`wiresort eval --out`).
pub fn eval_report(dir: &Path, p: &Point) -> PathBuf {
    dir.join("points").join(format!("{}.eval.json", p.name))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(s: &str) -> Vec<String> {
        s.split_whitespace().map(str::to_string).collect()
    }

    #[test]
    fn grid_times_seeds_expands_in_order_with_names() {
        let axes = vec![Axis::parse("alpha=0.1,0.2").unwrap(), Axis::parse("--offline-frac=0.5").unwrap()];
        let eval = Some(FinalEval { episodes: 10, seed: 1000 });
        let s =
            SweepSpec::new(cmd("train residual --base b"), axes, vec![0, 1], 1, eval, "/w".into()).unwrap();
        let names: Vec<&str> = s.points.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "alpha0.1_offline-frac0.5_seed0",
                "alpha0.1_offline-frac0.5_seed1",
                "alpha0.2_offline-frac0.5_seed0",
                "alpha0.2_offline-frac0.5_seed1"
            ]
        );
        assert!(s.points.iter().enumerate().all(|(i, p)| p.index == i));
        let args = s.point_args(Path::new("/s"), &s.points[3]);
        assert_eq!(
            args.join(" "),
            "train residual --base b --alpha 0.2 --offline-frac 0.5 --seed 1 --out /s/alpha0.2_offline-frac0.5_seed1"
        );
        let ev = s.final_eval_args(Path::new("/s"), &s.points[3]).unwrap().join(" ");
        assert!(ev.contains("--seed 1001") && ev.contains("--episodes 10"), "{ev}");
        assert_eq!(s.group_label(&s.points[3]), "alpha=0.2, offline-frac=0.5");
    }

    #[test]
    fn a_collect_sweep_writes_one_shard_per_seed() {
        let s =
            SweepSpec::new(cmd("collect --episodes 5"), vec![], vec![0, 1], 1, None, "/w".into()).unwrap();
        assert_eq!(s.kind, CommandKind::Collect);
        let args = s.point_args(Path::new("/s"), &s.points[1]).join(" ");
        assert_eq!(args, "collect --episodes 5 --seed 1 --out /s/points/seed1.h5");
        assert_eq!(shard_files(&s, Path::new("/s"))[0], Path::new("/s/points/seed0.h5"));
        assert!(s.final_eval_args(Path::new("/s"), &s.points[0]).is_none());
    }

    #[test]
    fn bad_sweeps_are_refused_with_the_reason() {
        let eval = || Some(FinalEval { episodes: 10, seed: 1000 });
        let e = |c: &str, axes: Vec<Axis>, seeds: Vec<u64>| {
            SweepSpec::new(cmd(c), axes, seeds, 2, eval(), "/".into()).unwrap_err().to_string()
        };
        assert!(e("train bc --seed 3", vec![], vec![0]).contains("--seed"));
        assert!(e("train bc --out=x", vec![], vec![0]).contains("--out"));
        assert!(e("dataset info f", vec![], vec![0]).contains("`train …`, `eval …` or `collect …`"));
        assert!(e("collect --episodes 3", vec![], vec![0]).contains("only a `train` sweep"));
        assert!(e("train bc", vec![], vec![0, 0]).contains("repeated"));
        assert!(e("train bc", vec![], vec![]).contains("at least one"));
        let lr = Axis::parse("lr=1,2").unwrap();
        assert!(e("train bc --lr 3", vec![lr.clone()], vec![0]).contains("also a grid axis"));
        assert!(e("train bc", vec![lr.clone(), lr], vec![0]).contains("twice"));
        assert!(Axis::parse("seed=1,2").unwrap_err().to_string().contains("--seeds"));
        assert!(Axis::parse("threads=1,2").unwrap_err().to_string().contains("--threads"));
        assert!(e("train bc --threads 4", vec![], vec![0]).contains("the sweep's --threads"));
        assert!(Axis::parse("epochs=20,20").unwrap_err().to_string().contains("repeated"));
        assert!(Axis::parse("alpha").unwrap_err().to_string().contains("FLAG=V1"));
        assert!(Axis::parse("alpha=0.1,,0.2").unwrap_err().to_string().contains("non-empty"));
        assert!(Axis::parse("alpha=a/b").is_err());
    }

    #[test]
    fn spec_round_trips_and_unknown_fields_are_errors() {
        let dir = std::env::temp_dir().join(format!("wiresort-sweep-spec-{}", std::process::id()));
        let s = SweepSpec::new(cmd("eval --checkpoint c"), vec![], vec![7, 8], 2, None, "/".into()).unwrap();
        s.save(&dir).unwrap();
        assert_eq!(SweepSpec::load(&dir).unwrap(), s);
        let mut edited = s.clone();
        edited.points[1].name = "other".into();
        edited.save(&dir).unwrap();
        let e = SweepSpec::load(&dir).unwrap_err().to_string();
        assert!(e.contains("sweep.json") && e.contains("points"), "{e}");
        let text = std::fs::read_to_string(dir.join(SPEC_JSON)).unwrap().replacen('{', "{\"extra\": 1,", 1);
        std::fs::write(dir.join(SPEC_JSON), text).unwrap();
        let e = SweepSpec::load(&dir).unwrap_err().to_string();
        assert!(e.contains("sweep.json") && e.contains("extra"), "{e}");
        std::fs::remove_dir_all(dir).ok();
    }
}
