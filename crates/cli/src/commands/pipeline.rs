//! `wiresort pipeline`: collect → BC → residual RL → eval, resumable, one dir per stage.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use wiresort_pipeline::{Observer, Outcome, PipelineConfig};

use super::run_dir::DeviceArg;
use crate::progress::Progress;

/// Arguments of `pipeline`.
#[derive(Args, Debug)]
pub struct PipelineArgs {
    /// Embedded config (`quick`: a real N = 1 run of about 8 minutes on 2 cores; `n1`, `n2`: the study's tasks, hours; `n1_200`: N = 1 from the study's 200 demos, BC only, ~30 min)
    /// or a JSON file with the same fields.
    #[arg(long, default_value = "quick")]
    config: String,
    /// Pipeline directory (default `runs/pipeline-NAME`). Re-running skips finished stages and
    /// resumes an interrupted one.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Where to train.
    #[arg(long, value_enum, default_value_t = DeviceArg::Auto)]
    device: DeviceArg,
    /// Skip writing the report at the end.
    #[arg(long)]
    no_report: bool,
    /// Skip rendering the GIF of one evaluated episode (`render/episode_0.gif`).
    #[arg(long)]
    no_render: bool,
    /// Write into a non-empty --out that holds no pipeline (files of the same names are
    /// replaced); without it such a directory is refused.
    #[arg(long)]
    force: bool,
}

/// Draws one progress bar per stage.
struct Bars {
    bar: Option<Progress>,
}

impl Bars {
    fn bar(&mut self, len: u64, unit: &str) -> &Progress {
        self.bar.get_or_insert_with(|| Progress::new(len, unit))
    }
}

impl Observer for Bars {
    fn stage(&mut self, name: &str, outcome: Option<Outcome>, resume: bool) {
        match outcome {
            None => println!("▶ {name}{}", if resume { " (resuming)" } else { "" }),
            Some(Outcome::Skipped) => println!("✓ {name}: finished earlier with the same config, skipped"),
            Some(Outcome::Ran) => {
                if let Some(b) = self.bar.take() {
                    b.finish();
                }
                println!("✓ {name}");
            }
        }
    }

    fn demo(&mut self, done: usize, total: usize) {
        self.bar(total as u64, "demos").set_position(done as u64);
    }

    fn bc_epoch(&mut self, _stage: &str, m: &wiresort_policy::EpochMetrics, epochs: usize) {
        let b = self.bar(epochs as u64, "epochs");
        b.update(m.epoch as u64, format!("train {:.4} valid {:.4}", m.train_loss, m.valid_loss));
    }

    fn rl_record(&mut self, _stage: &str, r: &wiresort_rl::Record, steps: u64) {
        if let wiresort_rl::Record::Train(t) = r {
            let b = self.bar(steps, "env steps");
            let msg = format!(
                "success {:.0} %  |res| {:.3}  {:.0} steps/s",
                100.0 * t.success,
                t.residual_l1,
                t.steps_per_s
            );
            b.update(t.env_steps, msg);
        }
    }

    fn eval_episode(&mut self, _name: &str, done: usize, total: usize, successes: usize) {
        let b = self.bar(total as u64, "episodes");
        b.update(done as u64, format!("success {:.1} %", 100.0 * successes as f64 / done.max(1) as f64));
    }

    fn evaluated(&mut self, name: &str, success: f64, episodes: usize) {
        if let Some(b) = self.bar.take() {
            b.finish();
        }
        println!("  {name}: success {:.1} % over {episodes} episodes", 100.0 * success);
    }
}

/// Runs the pipeline and prints its summary.
pub fn run(a: &PipelineArgs) -> Result<()> {
    let started = std::time::Instant::now();
    let cfg = PipelineConfig::load(&a.config)?;
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from(format!("runs/pipeline-{}", cfg.name)));
    wiresort_pipeline::check_dir(&out, a.force)?;
    println!("pipeline `{}` → {}\n  {}", cfg.name, out.display(), cfg.label);
    let summary = wiresort_pipeline::run(&cfg, &out, a.device.device()?, &mut Bars { bar: None })
        .with_context(|| format!("pipeline in {}", out.display()))?;
    println!("\n| policy | success | episodes | return | length |\n|---|---|---|---|---|");
    for p in &summary.policies {
        println!(
            "| {} | {:.1} % | {} | {:.1} | {:.1} |",
            p.name,
            100.0 * p.success,
            p.episodes,
            p.return_mean,
            p.length_mean
        );
    }
    let video = if a.no_render { None } else { render_one(&cfg, &summary, &out) };
    let report = if a.no_report { None } else { Some(super::report::write_report(&out, false)?) };
    println!("\n{}", achieved(&summary, started.elapsed().as_secs_f64()));
    if let Some(md) = report {
        println!("report: {}", md.display());
    }
    if let Some(gif) = video {
        println!("video:  {}", gif.display());
    }
    Ok(())
}

/// Renders the first successful evaluation episode (episode 0 if none succeeded) of the last
/// policy (the residual one where there is one) into
/// `out/render/` and records it in `render/render.json` for the report. A machine without EGL
/// gets a warning, not a failed pipeline.
fn render_one(
    cfg: &PipelineConfig,
    summary: &wiresort_pipeline::Summary,
    out: &std::path::Path,
) -> Option<PathBuf> {
    let p = summary.policies.last()?;
    let dir = out.join("render");
    let source = super::render::Source::Checkpoint(std::path::Path::new(&p.run_dir));
    let episode = p.first_success.unwrap_or(0);
    let result = super::render::render(
        &source,
        episode..episode + 1,
        cfg.eval.seed,
        super::render::View::default(),
        &dir,
        false,
    )
    .and_then(|r| {
        let r = r.into_iter().next().context("no episode rendered")?;
        let info = serde_json::json!({
            "policy": p.name, "run_dir": p.run_dir, "seed": cfg.eval.seed, "episode": episode,
            "gif": format!("render/{}", r.gif.file_name().map(|n| n.to_string_lossy()).unwrap_or_default()),
            "steps": r.steps, "success": r.success,
        });
        let path = wiresort_io::OwnedFiles::open(&dir, false)?.claim("render.json")?;
        wiresort_io::atomic_write(&path, serde_json::to_string_pretty(&info)?.as_bytes())?;
        Ok(r.gif)
    });
    match result {
        Ok(gif) => Some(gif),
        Err(e) => {
            eprintln!("warning: no rollout video: {e:#}");
            None
        }
    }
}

/// The closing line: every policy's success, how the residual changed its base, the time.
fn achieved(s: &wiresort_pipeline::Summary, seconds: f64) -> String {
    let name = |n: &str| match n {
        "mlp" => "MLP-BC".to_string(),
        "dpfm" => "DPFM-BC".to_string(),
        "residual" => "residual TD3".to_string(),
        other => other.to_string(),
    };
    let mut parts: Vec<String> = s
        .policies
        .iter()
        .filter(|p| p.name != "residual")
        .map(|p| format!("{} {:.0} %", name(&p.name), 100.0 * p.success))
        .collect();
    if let Some(r) = s.policy("residual") {
        let base = s.residual_base.as_deref().and_then(|b| s.policy(b));
        parts.push(match base {
            Some(b) => {
                let d = (100.0 * (r.success - b.success)).round();
                format!(
                    "residual TD3 on {} {:.0} % ({:+.0} point{} over its base)",
                    name(&b.name),
                    100.0 * r.success,
                    d,
                    if d.abs() == 1.0 { "" } else { "s" }
                )
            }
            None => format!("residual TD3 {:.0} %", 100.0 * r.success),
        });
    }
    let episodes = s.policies.first().map_or(0, |p| p.episodes);
    format!(
        "`{}` done in {}: {} (success over {episodes} held-out episodes each)",
        s.name,
        crate::progress::clock(seconds),
        parts.join(", ")
    )
}
