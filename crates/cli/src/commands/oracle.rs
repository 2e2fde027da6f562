//! `wiresort oracle stats`: run the scripted expert and report its quality.

use std::time::Instant;

use anyhow::Result;
use clap::Args;
use std::sync::atomic::{AtomicUsize, Ordering};
use wiresort_env::WireSortEnv;
use wiresort_oracle::batch::run_many;
use wiresort_oracle::{Episode, OracleConfig, OrderMode, Phase, plan};

use crate::TaskArgs;

/// Options shared by the commands that run the expert over many episodes.
#[derive(Args, Debug)]
pub struct ExpertRunArgs {
    #[command(flatten)]
    pub task: TaskArgs,
    /// Episodes: run (`oracle stats`) or successful demos to keep (`collect`; a multiple of N!
    /// with --order paired).
    #[arg(long, default_value_t = 200)]
    pub episodes: usize,
    /// Stick order: fixed (0, 1, ...), random (balanced permutations), paired (each reset once per order).
    #[arg(long, value_enum, default_value_t = Order::Fixed)]
    pub order: Order,
    /// Run seed (reset seeds derive from it; the same seed gives the same episodes).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Parallel workers (0: one per core); does not change the results.
    #[arg(long, default_value_t = 0)]
    pub workers: usize,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `oracle stats`.
#[derive(Args, Debug)]
pub struct StatsArgs {
    #[command(flatten)]
    run: ExpertRunArgs,
    /// A JSON object of expert thresholds and gains overriding the task's defaults (any field of
    /// `OracleConfig`, e.g. `{"carry_height": 0.08}`), for tuning the expert; datasets are always
    /// collected with the task's own expert.
    #[arg(long, value_name = "FILE")]
    expert: Option<std::path::PathBuf>,
}

/// The task's expert config with the fields of the JSON object in `path` replaced.
fn expert_config(env: &wiresort_env::EnvConfig, path: Option<&std::path::Path>) -> Result<OracleConfig> {
    let base = OracleConfig::for_env(env);
    match path {
        Some(path) => super::overlay_json(base, path, "expert"),
        None => Ok(base),
    }
}

/// Stick order on the command line.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Order {
    /// Stick 0 first.
    Fixed,
    /// Balanced permutations.
    Random,
    /// Every reset once per permutation.
    Paired,
}

impl From<Order> for OrderMode {
    fn from(o: Order) -> Self {
        match o {
            Order::Fixed => OrderMode::Fixed,
            Order::Random => OrderMode::Random,
            Order::Paired => OrderMode::Paired,
        }
    }
}

/// A progress bar for `n` episodes showing the success rate so far.
pub fn episode_bar(n: usize) -> crate::progress::Progress {
    crate::progress::Progress::new(n as u64, "episodes")
}

/// Runs the expert and prints success, lengths, phase durations and tracker agreement.
pub fn stats(args: &StatsArgs) -> Result<()> {
    let expert = args.expert.as_deref();
    let args = &args.run;
    let env_cfg = args.task.load()?;
    let oracle_cfg = expert_config(&env_cfg, expert)?;
    let mode: OrderMode = args.order.into();
    let plans = plan(mode, env_cfg.objects, args.seed, args.episodes);
    let bar = episode_bar(plans.len());
    let successes = AtomicUsize::new(0);
    let start = Instant::now();
    let episodes = run_many(&env_cfg, &oracle_cfg, &plans, args.workers, &|ep: &Episode| {
        let s = successes.fetch_add(ep.success as usize, Ordering::Relaxed) + ep.success as usize;
        bar.inc_with(|n| format!("success {:.1} %", 100.0 * s as f64 / n as f64));
    })?;
    bar.finish();
    let wall = start.elapsed().as_secs_f64();

    let env = WireSortEnv::new(env_cfg.clone())?;
    let tracker_order = mode.tracker_order(&env_cfg);
    let n = episodes.len() as f64;
    let ok: Vec<&Episode> = episodes.iter().filter(|e| e.success).collect();
    let lens: Vec<f64> = episodes.iter().map(|e| e.len() as f64).collect();
    let mean = lens.iter().sum::<f64>() / n;
    let std = (lens.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / n).sqrt();
    // 99th percentile (nearest rank) of the successful episodes' lengths: what a horizon needs.
    let mut ok_lens: Vec<usize> = ok.iter().map(|e| e.len()).collect();
    ok_lens.sort_unstable();
    let rank = ((0.99 * ok_lens.len() as f64).ceil() as usize).checked_sub(1);
    let p99 = rank.and_then(|i| ok_lens.get(i)).copied().unwrap_or(0);
    let mut agree_steps = 0.0;
    let mut total_steps = 0.0;
    for e in &episodes {
        let a = e.tracker_agreement(&env, &oracle_cfg, tracker_order.clone())?;
        agree_steps += a * e.len() as f64;
        total_steps += e.len() as f64;
    }
    let mut phase_mean = [0.0f64; Phase::COUNT];
    for e in &ok {
        for (m, d) in phase_mean.iter_mut().zip(e.phase_durations()) {
            *m += d as f64 / ok.len().max(1) as f64;
        }
    }
    let failures: Vec<(u64, Vec<usize>, String)> = episodes
        .iter()
        .filter(|e| !e.success)
        .map(|e| (e.seed, e.order.clone(), e.phases.last().map_or("none", |p| p.name()).to_string()))
        .collect();
    let report = serde_json::json!({
        "sticks": env_cfg.objects,
        "order": mode.name(),
        "episodes": episodes.len(),
        "success_rate": ok.len() as f64 / n,
        "length_mean": mean,
        "length_std": std,
        "length_max": lens.iter().cloned().fold(0.0, f64::max),
        "length_p99_success": p99,
        "successful_lengths": ok_lens,
        "tracker_agreement": agree_steps / total_steps.max(1.0),
        "phase_steps_mean": Phase::ALL.iter().map(|p| (p.name().to_string(), serde_json::json!(phase_mean[p.index() as usize]))).collect::<serde_json::Map<_, _>>(),
        "failures": failures.iter().map(|(s, o, p)| serde_json::json!({"seed": s, "order": o, "last_phase": p})).collect::<Vec<_>>(),
        "wall_seconds": wall,
        "seed": args.seed,
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "oracle, {} object(s), {} order, {} episodes, seed {}: success {:.1} %, length {:.1} ± {:.1} (max {}, p99 of successes {p99}), tracker agreement {:.2} %, {:.1} s",
            env_cfg.objects,
            mode.name(),
            episodes.len(),
            args.seed,
            100.0 * ok.len() as f64 / n,
            mean,
            std,
            report["length_max"],
            100.0 * agree_steps / total_steps.max(1.0),
            wall
        );
        let names: Vec<String> = Phase::ALL.iter().map(|p| format!("{:>9}", p.name())).collect();
        println!("mean steps per phase (successful episodes):\n{}", names.join(""));
        println!("{}", phase_mean.iter().map(|m| format!("{m:>9.1}")).collect::<String>());
        for (s, o, p) in failures.iter().take(10) {
            println!("  failed: seed {s} order {o:?} last phase {p}");
        }
    }
    Ok(())
}
