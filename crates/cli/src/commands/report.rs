//! `wiresort report`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;

/// Arguments of `report`.
#[derive(Args, Debug)]
pub struct ReportArgs {
    /// A pipeline dir, a sweep dir, or a BC/RL run dir.
    dir: PathBuf,
    /// Replace files of the report's names (report.md, *.png) that an earlier report did not
    /// write; without it they are refused.
    #[arg(long)]
    force: bool,
}

/// Writes a rollout trace (`trace.jsonl`) for an RL run that has none, so the report can plot it
/// (on the run's own task: sticks or wires, its object count).
fn ensure_trace(run: &Path) -> Result<()> {
    let path = run.join("trace.jsonl");
    if path.is_file() || !wiresort_rl::is_rl_run(run) {
        return Ok(());
    }
    let env = wiresort_rl::policy::run_task(run)?;
    let (steps, _) = wiresort_rl::trace::trace_rollout(run, &env, wiresort_eval::eval_seed(1000, 0))
        .with_context(|| format!("tracing a rollout of {}", run.display()))?;
    let text: String =
        steps.iter().map(|s| serde_json::to_string(s).map(|l| l + "\n")).collect::<Result<_, _>>()?;
    Ok(wiresort_io::atomic_write(&path, text.as_bytes())?)
}

/// Writes the report of `dir` (tracing one rollout of each RL run first) and returns its path.
pub fn write_report(dir: &Path, force: bool) -> Result<PathBuf> {
    ensure_trace(dir)?;
    ensure_trace(&dir.join("residual"))?;
    Ok(wiresort_report::write_report(dir, force)?)
}

/// `wiresort report DIR`.
pub fn run(a: &ReportArgs) -> Result<()> {
    let md = write_report(&a.dir, a.force)?;
    println!("wrote {}", md.display());
    Ok(())
}

/// Arguments of `compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Evaluation JSON of policy A (e.g. the base), once per evaluation seed
    /// (`wiresort eval … --out FILE`).
    #[arg(long = "a", value_name = "EVAL_JSON", required = true)]
    a: Vec<PathBuf>,
    /// Evaluation JSON of policy B (e.g. the refined policy) on the same resets, in the order of
    /// the A files.
    #[arg(long = "b", value_name = "EVAL_JSON", required = true)]
    b: Vec<PathBuf>,
    /// Name of policy A in the table.
    #[arg(long, default_value = "A")]
    a_name: String,
    /// Name of policy B in the table.
    #[arg(long, default_value = "B")]
    b_name: String,
    /// Also write the comparison as JSON (one object per row; written atomically).
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

/// `wiresort compare --a A.json --b B.json`: one row per pair of files, and a pooled row when
/// there are several.
pub fn compare(a: &CompareArgs) -> Result<()> {
    use wiresort_report::compare::{compare, markdown};
    let seed_of = |p: &Path| -> String {
        std::fs::read_to_string(p)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v["seed"].as_u64())
            .map_or_else(|| p.display().to_string(), |s| format!("seed {s}"))
    };
    // The pooled comparison first: it refuses unequal file counts before any row is made.
    let pooled = compare("pooled", &a.a, &a.b)?;
    let mut rows = Vec::new();
    for (fa, fb) in a.a.iter().zip(&a.b) {
        rows.push(compare(&seed_of(fa), std::slice::from_ref(fa), std::slice::from_ref(fb))?);
    }
    if a.a.len() > 1 {
        rows.push(pooled);
    }
    print!("{}", markdown(&rows, &a.a_name, &a.b_name));
    if let Some(out) = &a.json {
        wiresort_io::atomic_write(out, serde_json::to_string_pretty(&rows)?.as_bytes())?;
        println!("wrote {}", out.display());
    }
    Ok(())
}
