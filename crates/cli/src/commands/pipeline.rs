//! `wiresort pipeline`: collect → BC → residual RL → eval, resumable, one dir per stage.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use wiresort_pipeline::{Observer, Outcome, PipelineConfig};

use super::learn::DeviceArg;

/// Arguments of `pipeline`.
#[derive(Args, Debug)]
pub struct PipelineArgs {
    /// Embedded config (`quick`: a smoke run of minutes; `n1`, `n2`: the study's tasks, hours)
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
}

/// Draws one progress bar per stage.
struct Bars {
    bar: Option<ProgressBar>,
}

impl Bars {
    fn bar(&mut self, len: u64, unit: &str) -> &ProgressBar {
        self.bar.get_or_insert_with(|| {
            let b = ProgressBar::new(len);
            let t =
                format!("  {{bar:30}} {{pos}}/{{len}} {unit}  {{msg}}  [{{elapsed_precise}}, ETA {{eta}}]");
            b.set_style(ProgressStyle::with_template(&t).unwrap_or_else(|_| ProgressStyle::default_bar()));
            b
        })
    }
}

impl Observer for Bars {
    fn stage(&mut self, name: &str, outcome: Option<Outcome>, resume: bool) {
        match outcome {
            None => println!("▶ {name}{}", if resume { " (resuming)" } else { "" }),
            Some(Outcome::Skipped) => println!("✓ {name}: finished earlier with the same config, skipped"),
            Some(Outcome::Ran) => {
                if let Some(b) = self.bar.take() {
                    b.finish_and_clear();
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
        b.set_position(m.epoch as u64);
        b.set_message(format!("train {:.4} valid {:.4}", m.train_loss, m.valid_loss));
    }

    fn rl_record(&mut self, _stage: &str, r: &wiresort_rl::Record, steps: u64) {
        if let wiresort_rl::Record::Train(t) = r {
            let b = self.bar(steps, "env steps");
            b.set_position(t.env_steps);
            b.set_message(format!(
                "success {:.0} %  |res| {:.3}  {:.0} steps/s",
                100.0 * t.success,
                t.residual_l1,
                t.steps_per_s
            ));
        }
    }

    fn evaluated(&mut self, name: &str, success: f64, episodes: usize) {
        println!("  {name}: success {:.1} % over {episodes} episodes", 100.0 * success);
    }
}

/// Runs the pipeline and prints its summary.
pub fn run(a: &PipelineArgs) -> Result<()> {
    let cfg = PipelineConfig::load(&a.config)?;
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from(format!("runs/pipeline-{}", cfg.name)));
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
    if !a.no_report {
        let md = super::report::write_report(&out)?;
        println!("report: {}", md.display());
    }
    Ok(())
}
