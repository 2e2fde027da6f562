//! Reports: `report.md` plus PNG plots for a BC run, an RL run, a sweep or a whole pipeline dir.
//!
//! Everything is read from the run dirs' contract files (`metrics.jsonl`, `eval*.json`,
//! `trace.jsonl`, `summary.json`, `pipeline.json`, `collect/demos.h5`), so a report can be
//! regenerated at any time without re-running anything.

pub mod compare;
pub mod plot;
pub mod stats;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::plot::{Bar, Panel, Series};

/// Errors of report generation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// A file could not be read or is malformed.
    #[error("{}: {message}", path.display())]
    Input {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// An output of the report was refused or could not be written.
    #[error(transparent)]
    Output(#[from] wiresort_io::OutputError),
    /// A plot could not be drawn or written.
    #[error("{}: cannot draw: {message}", path.display())]
    Plot {
        /// The PNG.
        path: PathBuf,
        /// Why.
        message: String,
    },
}

fn input(path: &Path) -> impl Fn(String) -> ReportError + '_ {
    move |message| ReportError::Input { path: path.to_path_buf(), message }
}

fn read_json(path: &Path) -> Result<Value, ReportError> {
    let text = std::fs::read_to_string(path).map_err(|e| input(path)(e.to_string()))?;
    serde_json::from_str(&text).map_err(|e| input(path)(format!("not JSON: {e}")))
}

fn read_jsonl(path: &Path) -> Result<Vec<Value>, ReportError> {
    let text = std::fs::read_to_string(path).map_err(|e| input(path)(e.to_string()))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| serde_json::from_str(l).map_err(|e| input(path)(format!("line {}: {e}", i + 1))))
        .collect()
}

fn num(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or(f64::NAN)
}

/// The study's success rate for a policy of a pipeline on `task`, where it reported one (the
/// study had sticks only: none for wires).
pub fn study_reference(task: wiresort_env::TaskKind, sticks: usize, policy: &str) -> Option<f64> {
    if !task.is_sticks() {
        return None;
    }
    match (sticks, policy) {
        (1, "mlp") => Some(0.94),
        (1, "dpfm") => Some(0.82),
        (1, "residual") => Some(0.99),
        (1, "sac") => Some(0.33),
        (2, "mlp") => Some(0.90),
        (2, "dpfm") => Some(0.60),
        (2, "residual") => Some(0.75),
        _ => None,
    }
}

/// A report being assembled: markdown text and the plots written so far.
struct Doc {
    md: String,
    /// The files written into the report's directory (only those may be replaced).
    owned: wiresort_io::OwnedFiles,
}

impl Doc {
    fn image(&mut self, file: &str, caption: &str) {
        let _ = writeln!(self.md, "![{caption}]({file})\n");
    }

    /// The path of a file the report writes (refused when it exists and a report did not write it).
    fn path(&mut self, file: &str) -> Result<PathBuf, ReportError> {
        Ok(self.owned.claim(file)?)
    }
}

/// The training runs behind the BC checkpoint in `run`: itself, or an ensemble's members (label
/// and run dir each; the label is empty for a single run).
fn bc_runs(run: &Path) -> Result<Vec<(String, PathBuf)>, ReportError> {
    if run.join("metrics.jsonl").is_file() {
        return Ok(vec![(String::new(), run.to_path_buf())]);
    }
    let meta = run.join("checkpoint.json");
    let text = std::fs::read_to_string(&meta).map_err(|e| input(&meta)(format!("cannot read: {e}")))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| input(&meta)(format!("invalid: {e}")))?;
    let members: Vec<(String, PathBuf)> = v["members"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|m| m.as_str())
        .map(|m| (format!("{} ", m.rsplit('/').next().unwrap_or(m)), run.join(m)))
        .collect();
    if members.is_empty() {
        return Err(input(run)("no metrics.jsonl (and not an ensemble of runs)".into()));
    }
    Ok(members)
}

/// BC learning curve of the run in `run` (metrics.jsonl with `epoch` records; an ensemble: each
/// member's).
fn bc_section(doc: &mut Doc, name: &str, run: &Path) -> Result<(), ReportError> {
    fit_section(doc, "BC", name, run, "")
}

/// The wall time of every finished stage of the pipeline in `dir` (`stage.json`'s `seconds`;
/// `policies`: the BC stage names and `residual`), in the order the stages run.
fn stage_times_section(doc: &mut Doc, dir: &Path, policies: &[String]) -> Result<(), ReportError> {
    let mut stages = vec!["collect".to_string(), "phase".to_string()];
    for n in policies {
        let train = if n == "residual" { n.clone() } else { format!("bc_{n}") };
        stages.extend([train, format!("eval_{n}")]);
    }
    let mut rows = String::new();
    for st in &stages {
        let marker = dir.join(st).join("stage.json");
        if !marker.is_file() {
            continue;
        }
        let v = read_json(&marker)?;
        let time = match v["seconds"].as_f64() {
            Some(t) if t >= 60.0 => format!("{:.1} min", t / 60.0),
            Some(t) => format!("{t:.0} s"),
            None => "not recorded".into(),
        };
        let resumed =
            if v["resumed"].as_bool() == Some(true) { " (resumed: the last part only)" } else { "" };
        let _ = writeln!(rows, "| `{st}` | {time}{resumed} |");
    }
    if !rows.is_empty() {
        let _ = writeln!(
            doc.md,
            "Wall time of each stage on this machine:\n\n| stage | wall time |\n|---|---|\n{rows}"
        );
    }
    Ok(())
}

/// Learning curve of the phase detector trained in `run`, with its validation accuracy.
fn phase_detector_section(doc: &mut Doc, run: &Path) -> Result<(), ReportError> {
    let meta = run.join("detector.json");
    let text = std::fs::read_to_string(&meta).map_err(|e| input(&meta)(format!("cannot read: {e}")))?;
    let v: Value = serde_json::from_str(&text).map_err(|e| input(&meta)(format!("invalid: {e}")))?;
    let note = format!(
        " Per-step accuracy of (phase, active object) on the validation demos: {:.2} % (epoch {}); \
         every `obs+phase` policy of this pipeline takes its phase from this detector.",
        100.0 * num(&v, "valid_accuracy"),
        num(&v, "epoch")
    );
    fit_section(doc, "phase detector", "phase", run, &note)
}

/// The learning curve of a supervised run (`kind` BC or phase detector) named `name`, then `note`.
fn fit_section(doc: &mut Doc, kind: &str, name: &str, run: &Path, note: &str) -> Result<(), ReportError> {
    let runs = bc_runs(run)?;
    let mut series = Vec::new();
    let mut m = Vec::new();
    for (label, dir) in &runs {
        m = read_jsonl(&dir.join("metrics.jsonl"))?;
        for k in ["train_loss", "valid_loss"] {
            series.push(Series {
                name: format!("{label}{}", k.replace('_', " ")),
                points: m.iter().map(|r| (num(r, "epoch"), num(r, k))).collect(),
                dots: false,
            });
        }
    }
    let file = format!("{}_{name}_loss.png", if kind == "BC" { "bc" } else { "fit" });
    plot::panels_png(
        &doc.path(&file)?,
        (1, 1),
        &[Panel { title: format!("{name}: {kind} loss"), x: "epoch".into(), y: "loss".into(), series }],
    )?;
    let last = m.last().map(|r| (num(r, "epoch"), num(r, "valid_loss"))).unwrap_or((0.0, f64::NAN));
    let members = if runs.len() > 1 { format!(", an ensemble of {}", runs.len()) } else { String::new() };
    let _ = writeln!(
        doc.md,
        "### {kind} `{name}` ({}{members})\n\n{} epochs, final validation loss {:.4}{}.{note}\n",
        run.display(),
        last.0,
        last.1,
        if runs.len() > 1 { " (the last member)" } else { "" }
    );
    doc.image(&file, &format!("{name} loss"));
    Ok(())
}

/// RL learning curves, residual histogram over training and the rollout trace of `run`.
fn rl_section(doc: &mut Doc, name: &str, run: &Path) -> Result<(), ReportError> {
    let m = read_jsonl(&run.join("metrics.jsonl"))?;
    let train: Vec<&Value> = m.iter().filter(|r| r["kind"] == "train").collect();
    let evals: Vec<&Value> = m.iter().filter(|r| r["kind"] == "eval").collect();
    let pts = |rs: &[&Value], k: &str| -> Vec<(f64, f64)> {
        rs.iter().map(|r| (num(r, "env_steps"), num(r, k))).collect()
    };
    let windows: Vec<&Value> = train.iter().copied().filter(|r| num(r, "window_episodes") > 0.0).collect();
    let s = |name: &str, points: Vec<(f64, f64)>, dots: bool| Series { name: name.into(), points, dots };
    let panels = [
        Panel {
            title: "success".into(),
            x: "env steps".into(),
            y: "success rate".into(),
            series: vec![
                s("training episodes", pts(&windows, "success"), false),
                s("evaluation", pts(&evals, "success"), true),
            ],
        },
        Panel {
            title: "episode return".into(),
            x: "env steps".into(),
            y: "return".into(),
            series: vec![
                s("training episodes", pts(&windows, "episode_return"), false),
                s("evaluation", pts(&evals, "episode_return"), true),
            ],
        },
        Panel {
            title: "critic".into(),
            x: "env steps".into(),
            y: "value".into(),
            series: vec![
                s("Q", pts(&train, "q"), false),
                s("target Q", pts(&train, "target_q"), false),
                s("advantage Q(a)−Q(a_base)", pts(&train, "advantage"), false),
            ],
        },
        Panel {
            title: "residual and losses".into(),
            x: "env steps".into(),
            y: "value".into(),
            series: vec![
                s("|α·residual|", pts(&train, "residual_l1"), false),
                s("critic loss", pts(&train, "critic_loss"), false),
                s("actor loss", pts(&train, "actor_loss"), false),
            ],
        },
    ];
    let file = format!("rl_{name}_curves.png");
    plot::panels_png(&doc.path(&file)?, (2, 2), &panels)?;
    let _ = writeln!(doc.md, "### RL `{name}` ({})\n", run.display());
    if let Some(last) = evals.last() {
        let _ = writeln!(
            doc.md,
            "Last periodic evaluation at {} env steps: {:.1} % over {} episodes.\n",
            num(last, "env_steps"),
            100.0 * num(last, "success"),
            num(last, "episodes")
        );
    }
    doc.image(&file, &format!("{name} learning curves"));
    let xs: Vec<f64> = train.iter().map(|r| num(r, "env_steps")).collect();
    let cols: Vec<Vec<u64>> = train
        .iter()
        .map(|r| {
            r["residual_hist"]
                .as_array()
                .map(|a| a.iter().map(|v| v.as_u64().unwrap_or(0)).collect())
                .unwrap_or_default()
        })
        .collect();
    if !cols.is_empty() {
        let file = format!("rl_{name}_residual_hist.png");
        plot::heatmap_png(
            &doc.path(&file)?,
            "executed residual values over training (each column scaled to its max)",
            "env steps",
            "residual (before α)",
            &xs,
            &cols,
            (-1.0, 1.0),
        )?;
        doc.image(&file, "residual histogram");
    }
    let trace = run.join("trace.jsonl");
    if trace.is_file() {
        let t = read_jsonl(&trace)?;
        let p = |k: &str| t.iter().map(|r| (num(r, "t"), num(r, k))).collect::<Vec<_>>();
        let panels = [
            Panel {
                title: "critic value of the executed action".into(),
                x: "step".into(),
                y: "Q".into(),
                series: vec![s("Q(a_final)", p("q_final"), false), s("sticks placed", p("placed"), false)],
            },
            Panel {
                title: "advantage and residual".into(),
                x: "step".into(),
                y: "value".into(),
                series: vec![
                    s("Q(a_final) − Q(a_base)", p("advantage"), false),
                    s("|α·residual|", p("residual_l1"), false),
                ],
            },
        ];
        let file = format!("rl_{name}_trace.png");
        plot::panels_png(&doc.path(&file)?, (2, 1), &panels)?;
        doc.image(&file, "rollout trace");
    }
    Ok(())
}

/// One evaluated policy for the summary table and the charts.
struct Evaluated {
    name: String,
    successes: usize,
    episodes: usize,
    ret: f64,
    lengths: Vec<f64>,
}

fn read_eval(name: &str, path: &Path) -> Result<Evaluated, ReportError> {
    let v = read_json(path)?;
    let per = v["per_episode"].as_array().ok_or_else(|| input(path)("`per_episode` is missing".into()))?;
    Ok(Evaluated {
        name: name.into(),
        successes: per.iter().filter(|e| e["success"] == true).count(),
        episodes: per.len(),
        ret: num(&v, "return_mean"),
        lengths: per.iter().map(|e| num(e, "length")).collect(),
    })
}

/// The evaluation table and bar chart; `reference` is the task and object count whose study
/// numbers are shown beside (none where it is `None`).
fn eval_section(
    doc: &mut Doc,
    reference: Option<(wiresort_env::TaskKind, usize)>,
    evals: &[Evaluated],
) -> Result<(), ReportError> {
    let _ = writeln!(
        doc.md,
        "## Evaluation\n\n| policy | success (95 % Wilson interval) | episodes | mean return | study |\n|---|---|---|---|---|"
    );
    let mut bars = Vec::new();
    for e in evals {
        let (lo, hi) = stats::wilson(e.successes, e.episodes);
        let p = e.successes as f64 / e.episodes.max(1) as f64;
        let study = reference.and_then(|(task, sticks)| study_reference(task, sticks, &e.name));
        let _ = writeln!(
            doc.md,
            "| {} | {:.1} % ({:.1}–{:.1} %) | {} | {:.1} | {} |",
            e.name,
            100.0 * p,
            100.0 * lo,
            100.0 * hi,
            e.episodes,
            e.ret,
            study.map_or("—".into(), |s| format!("{:.0} %", 100.0 * s))
        );
        bars.push(Bar { label: e.name.clone(), value: p, interval: (lo, hi), reference: study });
    }
    doc.md.push('\n');
    // The legend names the red study tick only where there is one (the study had no wires).
    let title = if bars.iter().any(|b| b.reference.is_some()) {
        "Success per policy (black: 95 % Wilson interval, red: the study)"
    } else {
        "Success per policy (black: 95 % Wilson interval)"
    };
    plot::bars_png(&doc.path("success.png")?, title, "success (%)", &bars, true)?;
    doc.image("success.png", "success per policy");
    let groups: Vec<(String, Vec<f64>)> = evals.iter().map(|e| (e.name.clone(), e.lengths.clone())).collect();
    plot::histogram_png(&doc.path("episode_lengths.png")?, "Episode lengths", "steps", &groups, 25)?;
    doc.image("episode_lengths.png", "episode lengths");
    Ok(())
}

/// Mean steps per phase over the demos of `dataset`.
fn phase_section(doc: &mut Doc, dataset: &Path) -> Result<(), ReportError> {
    let f = wiresort_dataset::DemoFile::open(dataset).map_err(|e| input(dataset)(e.to_string()))?;
    let mut sums = [0f64; wiresort_oracle::Phase::COUNT];
    let n = f.len().min(200);
    for i in 0..n {
        let d = f.demo(i).map_err(|e| input(dataset)(e.to_string()))?;
        for &p in d.phase.iter() {
            sums[(p as usize).min(sums.len() - 1)] += 1.0;
        }
    }
    let bars: Vec<Bar> = wiresort_oracle::Phase::ALL
        .iter()
        .zip(sums)
        .map(|(ph, s)| {
            let v = s / n.max(1) as f64;
            Bar { label: ph.name().into(), value: v, interval: (v, v), reference: None }
        })
        .collect();
    plot::bars_png(
        &doc.path("phase_durations.png")?,
        &format!("Mean steps per phase and demo (first {n} demos)"),
        "steps",
        &bars,
        false,
    )?;
    let _ = writeln!(doc.md, "## Demonstrations\n\n{} demos in `{}`.\n", f.len(), dataset.display());
    doc.image("phase_durations.png", "phase durations");
    Ok(())
}

/// Writes `report.md` and its PNGs into `dir` (a pipeline dir, a sweep dir, or a run dir) and
/// returns the path of `report.md`. Files of those names that an earlier report did not write
/// are refused unless `force`.
pub fn write_report(dir: &Path, force: bool) -> Result<PathBuf, ReportError> {
    // A report written before manifests existed is recognised by its own title.
    let legacy = std::fs::read_to_string(dir.join("report.md")).is_ok_and(|t| t.starts_with("# wiresort "));
    let owned = wiresort_io::OwnedFiles::open(dir, force)?.adopting_legacy(legacy);
    let mut doc = Doc { md: String::new(), owned };
    if dir.join("pipeline.json").is_file() {
        let cfg = read_json(&dir.join("pipeline.json"))?;
        let sticks = cfg["sticks"].as_u64().unwrap_or(1) as usize;
        let _ = writeln!(
            doc.md,
            "# wiresort pipeline `{}`\n\n> {}\n",
            cfg["name"].as_str().unwrap_or("?"),
            cfg["label"].as_str().unwrap_or("")
        );
        let env = match cfg["task"].as_str() {
            Some("cables") => wiresort_env::EnvConfig::for_cables(sticks),
            _ => wiresort_env::EnvConfig::for_sticks(sticks),
        };
        plot::geometry_png(&doc.path("geometry.png")?, &env, 30)?;
        doc.image("geometry.png", "task geometry");
        let mut evals = Vec::new();
        let mut names: Vec<String> = cfg["bc"]
            .as_array()
            .map(|a| a.iter().filter_map(|b| b["name"].as_str().map(String::from)).collect())
            .unwrap_or_default();
        if !cfg["residual"].is_null() {
            names.push("residual".into());
        }
        for n in &names {
            let e = dir.join(format!("eval_{n}")).join("eval.json");
            if e.is_file() {
                evals.push(read_eval(n, &e)?);
            }
        }
        if !evals.is_empty() {
            eval_section(&mut doc, Some((env.task, sticks)), &evals)?;
        }
        rollout_section(&mut doc, dir)?;
        let demos = dir.join("collect").join("demos.h5");
        if demos.is_file() {
            phase_section(&mut doc, &demos)?;
        }
        let _ = writeln!(doc.md, "## Training\n");
        stage_times_section(&mut doc, dir, &names)?;
        if dir.join("phase").join("detector.json").is_file() {
            phase_detector_section(&mut doc, &dir.join("phase"))?;
        }
        for n in &names {
            let run = if n == "residual" { dir.join("residual") } else { dir.join(format!("bc_{n}")) };
            if !run.join("metrics.jsonl").is_file() && !run.join("members").is_dir() {
                continue;
            }
            if n == "residual" { rl_section(&mut doc, n, &run)? } else { bc_section(&mut doc, n, &run)? }
        }
    } else if dir.join(wiresort_sweep::spec::SPEC_JSON).is_file() {
        sweep_section(&mut doc, dir)?;
    } else if dir.join("scaling.json").is_file() {
        scaling_section(&mut doc, dir)?;
    } else if dir.join("rl_policy.json").is_file() {
        let _ = writeln!(doc.md, "# wiresort RL run `{}`\n", dir.display());
        rl_section(&mut doc, "run", dir)?;
        add_run_evals(&mut doc, dir)?;
    } else if dir.join("checkpoint.json").is_file() {
        let _ = writeln!(doc.md, "# wiresort BC run `{}`\n", dir.display());
        bc_section(&mut doc, "run", dir)?;
        add_run_evals(&mut doc, dir)?;
    } else {
        return Err(input(dir)("not a pipeline, sweep, scaling or run directory (no pipeline.json, sweep.json, scaling.json, rl_policy.json or checkpoint.json)".into()));
    }
    let md = doc.path("report.md")?;
    wiresort_io::atomic_write(&md, doc.md.as_bytes())?;
    Ok(md)
}

/// The rendered episode of a pipeline (`render/render.json` + its GIF), when there is one.
fn rollout_section(doc: &mut Doc, dir: &Path) -> Result<(), ReportError> {
    let info = dir.join("render").join("render.json");
    if !info.is_file() {
        return Ok(());
    }
    let v = read_json(&info)?;
    let gif = v["gif"].as_str().unwrap_or("render/episode_0.gif");
    let _ = writeln!(
        doc.md,
        "## Rollout\n\nOne held-out evaluation episode of `{}` (seed {}, episode 0 of the evaluation): {} steps, {}.\n",
        v["policy"].as_str().unwrap_or("?"),
        v["seed"],
        v["steps"],
        if v["success"].as_bool().unwrap_or(false) { "success" } else { "failure" }
    );
    doc.image(gif, "rendered rollout");
    Ok(())
}

/// Evaluation files `eval_*.json` of a single run dir.
fn add_run_evals(doc: &mut Doc, dir: &Path) -> Result<(), ReportError> {
    let mut evals = Vec::new();
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| input(dir)(e.to_string()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("eval") && n.ends_with(".json"))
        })
        .collect();
    files.sort();
    for f in &files {
        let stem = f.file_stem().and_then(|s| s.to_str()).unwrap_or("eval").to_string();
        evals.push(read_eval(&stem, f)?);
    }
    if !evals.is_empty() {
        eval_section(doc, None, &evals)?;
    }
    Ok(())
}

/// A sweep dir: `summary.json` rows with `alpha`, `offline_frac`, `success`.
/// `scaling.json`: success against the number of demonstrations, one series per method.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ScalingSpec {
    /// Title of the report.
    title: String,
    /// One point per (series, demos).
    points: Vec<ScalingPoint>,
}

/// One trained policy of a data-scaling study.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ScalingPoint {
    /// Series (method and task), e.g. `MLP-BC, N = 1`.
    series: String,
    /// Demonstrations it was trained on.
    demos: usize,
    /// Its `wiresort eval --out` files (relative to the directory), pooled.
    evals: Vec<PathBuf>,
}

/// A data-scaling directory: a table with Wilson intervals and `scaling.png`.
fn scaling_section(doc: &mut Doc, dir: &Path) -> Result<(), ReportError> {
    let path = dir.join("scaling.json");
    let text = std::fs::read_to_string(&path).map_err(|e| input(&path)(e.to_string()))?;
    let spec: ScalingSpec = serde_json::from_str(&text).map_err(|e| input(&path)(e.to_string()))?;
    let _ = writeln!(
        doc.md,
        "# {}

| series | demos | success | 95 % interval | episodes |
|---|---|---|---|---|",
        spec.title
    );
    let mut series: Vec<Series> = Vec::new();
    for p in &spec.points {
        let (mut k, mut n) = (0, 0);
        for e in &p.evals {
            let ev = read_eval(&p.series, &dir.join(e))?;
            (k, n) = (k + ev.successes, n + ev.episodes);
        }
        let (lo, hi) = stats::wilson(k, n);
        let rate = k as f64 / n.max(1) as f64;
        let _ = writeln!(
            doc.md,
            "| {} | {} | {:.1} % | {:.0}–{:.0} % | {n} |",
            p.series,
            p.demos,
            100.0 * rate,
            100.0 * lo,
            100.0 * hi
        );
        match series.iter_mut().find(|s| s.name == p.series) {
            Some(s) => s.points.push((p.demos as f64, rate)),
            None => series.push(Series {
                name: p.series.clone(),
                points: vec![(p.demos as f64, rate)],
                dots: false,
            }),
        }
    }
    for s in &mut series {
        s.points.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    doc.md.push('\n');
    plot::panels_png(
        &doc.path("scaling.png")?,
        (1, 1),
        &[Panel {
            title: "success against demonstrations".into(),
            x: "demonstrations".into(),
            y: "success rate".into(),
            series,
        }],
    )?;
    doc.image("scaling.png", "data scaling");
    Ok(())
}

fn sweep_section(doc: &mut Doc, dir: &Path) -> Result<(), ReportError> {
    let spec = wiresort_sweep::SweepSpec::load(dir).map_err(|e| input(dir)(e.to_string()))?;
    let groups = wiresort_sweep::summarise(&spec, dir).map_err(|e| input(dir)(e.to_string()))?;
    let _ = writeln!(
        doc.md,
        "# wiresort sweep `{}`\n\n`wiresort {}` over {} seed(s) per grid point ({} points). Success per seed on its own held-out episodes; mean, standard deviation and 95 % t-interval across seeds.\n\n{}",
        dir.display(),
        spec.command.join(" "),
        spec.seeds.len(),
        spec.points.len(),
        wiresort_sweep::summary::markdown(&groups)
    );
    let bars: Vec<Bar> = groups
        .iter()
        .filter(|g| !g.success.is_empty())
        .map(|g| {
            let (m, h) = (g.stats.mean, g.stats.half_width);
            let interval = if h.is_nan() { (m, m) } else { ((m - h).max(0.0), (m + h).min(1.0)) };
            Bar { label: g.group.clone(), value: m, interval, reference: None }
        })
        .collect();
    if !bars.is_empty() {
        plot::bars_png(
            &doc.path("sweep.png")?,
            "success across seeds (mean, 95 % interval)",
            "success rate",
            &bars,
            true,
        )?;
        doc.image("sweep.png", "sweep");
    }
    Ok(())
}
