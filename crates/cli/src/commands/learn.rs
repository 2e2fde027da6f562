//! `wiresort train bc` and `wiresort eval`.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use wiresort_eval::{Actor, EvalError, evaluate};
use wiresort_policy::{BcConfig, Condition, MlpPolicy, NormKind, train_bc};

use super::oracle::{Order, episode_bar};
use crate::TaskArgs;

/// Input conditioning on the command line.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CondArg {
    /// The observation only.
    Obs,
    /// Observation + phase and active-stick one-hots (oracle labels in training, the phase
    /// tracker at inference).
    #[value(name = "obs+phase")]
    ObsPhase,
}

/// Arguments of `train bc`.
#[derive(Args, Debug)]
pub struct TrainBcArgs {
    /// Demonstration dataset (HDF5 from `wiresort collect`).
    #[arg(long, value_name = "FILE")]
    dataset: PathBuf,
    /// Run directory (config.json, metrics.jsonl, model.safetensors, checkpoint.json).
    #[arg(long, value_name = "RUN_DIR")]
    out: PathBuf,
    /// Policy input.
    #[arg(long, value_enum, default_value_t = CondArg::Obs)]
    condition: CondArg,
    /// Passes over the training split.
    #[arg(long, default_value_t = 100)]
    epochs: usize,
    /// Minibatch size.
    #[arg(long, default_value_t = 256)]
    batch_size: usize,
    /// Peak learning rate (cosine schedule).
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    /// Use min/max normalisation instead of z-score.
    #[arg(long)]
    minmax: bool,
    /// Run seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// libtorch threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
}

/// Arguments of `eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Run directory of a trained policy.
    #[arg(long, value_name = "RUN_DIR", conflicts_with = "policy")]
    checkpoint: Option<PathBuf>,
    /// Evaluate the scripted expert instead (`oracle`).
    #[arg(long, value_parser = ["oracle"])]
    policy: Option<String>,
    /// Stick order of the expert (with --policy oracle).
    #[arg(long, value_enum, default_value_t = Order::Fixed)]
    order: Order,
    #[command(flatten)]
    task: TaskArgs,
    /// Episodes.
    #[arg(long, default_value_t = 100)]
    episodes: usize,
    /// Evaluation seed (held-out resets: the `eval_reset` substream).
    #[arg(long, default_value_t = 1000)]
    seed: u64,
    /// Parallel workers (0: one per core).
    #[arg(long, default_value_t = 0)]
    workers: usize,
    /// Also write the report to this JSON file.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Trains MLP-BC.
pub fn train(args: &TrainBcArgs) -> Result<()> {
    let cfg = BcConfig {
        condition: match args.condition {
            CondArg::Obs => Condition::Obs,
            CondArg::ObsPhase => Condition::ObsPhase,
        },
        norm: if args.minmax { NormKind::Minmax } else { NormKind::Zscore },
        epochs: args.epochs,
        batch_size: args.batch_size,
        lr: args.lr,
        seed: args.seed,
        threads: args.threads,
        ..BcConfig::default()
    };
    let bar = ProgressBar::new(args.epochs as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} epoch {pos}/{len}  {msg}  [{elapsed_precise}, ETA {eta}]")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let report = train_bc(&args.dataset, &args.out, &cfg, &mut |m| {
        bar.inc(1);
        bar.set_message(format!(
            "train {:.4} valid {:.4}{}",
            m.train_loss,
            m.valid_loss,
            if m.best { " *" } else { "" }
        ));
    })
    .with_context(|| format!("training on {}", args.dataset.display()))?;
    bar.finish_and_clear();
    println!(
        "trained {} steps in {:.1} s; best epoch {} (valid loss {:.5}) saved in {}",
        report.steps,
        report.wall_seconds,
        report.best_epoch,
        report.best_valid_loss,
        report.run_dir.display()
    );
    Ok(())
}

/// Evaluates a checkpoint or the expert.
pub fn eval(args: &EvalArgs) -> Result<()> {
    let (env_cfg, label) = match (&args.checkpoint, &args.policy) {
        (Some(dir), _) => {
            let meta = wiresort_policy::checkpoint::load_meta(dir)?;
            let mut cfg = args.task.load()?;
            cfg.sticks = meta.obs_layout.sticks();
            cfg.init_regions = None;
            cfg.goal_regions = None;
            (cfg, format!("{} ({})", dir.display(), meta.condition.name()))
        }
        (None, Some(_)) => (args.task.load()?, format!("oracle ({:?} order)", args.order).to_lowercase()),
        (None, None) => bail!("give --checkpoint RUN_DIR or --policy oracle"),
    };
    tch::set_num_threads(1);
    let sticks = env_cfg.sticks;
    let order_mode: wiresort_oracle::OrderMode = args.order.into();
    let make_actor = || -> Result<Actor, EvalError> {
        match &args.checkpoint {
            Some(dir) => {
                let p = MlpPolicy::load(dir, tch::Device::Cpu)?;
                p.check_layout(&wiresort_env::ObsLayout::new(sticks))?;
                Ok(Actor::Learned(Box::new(p)))
            }
            // Random/paired order: episodes cycle through the permutations.
            None if order_mode == wiresort_oracle::OrderMode::Fixed => {
                Ok(Actor::Oracle(vec![(0..sticks).collect()]))
            }
            None => Ok(Actor::Oracle(wiresort_oracle::permutations(sticks))),
        }
    };
    let bar = episode_bar(args.episodes);
    let ok = AtomicUsize::new(0);
    let report = evaluate(&env_cfg, &make_actor, args.episodes, args.seed, args.workers, &|r| {
        let s = ok.fetch_add(r.success as usize, Ordering::Relaxed) + r.success as usize;
        bar.inc(1);
        bar.set_message(format!("success {:.1} %", 100.0 * s as f64 / bar.position() as f64));
    })?;
    bar.finish_and_clear();
    let text = serde_json::to_string_pretty(&report)?;
    if let Some(out) = &args.out {
        crate::table::atomic_write(out, text.as_bytes())?;
    }
    if args.json {
        println!("{text}");
    } else {
        println!(
            "{label}: success {:.1} % over {} episodes (seed {}), return {:.1} ± {:.1}, length {:.1}",
            100.0 * report.success_rate,
            report.episodes,
            report.seed,
            report.return_mean,
            report.return_std,
            report.length_mean
        );
        if !report.failures_by_phase.is_empty() {
            println!("  failures by final phase: {:?}", report.failures_by_phase);
        }
    }
    Ok(())
}
