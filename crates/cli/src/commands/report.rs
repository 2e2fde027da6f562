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
