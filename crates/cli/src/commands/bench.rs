//! `wiresort bench env`.

use anyhow::Result;
use clap::Args;
use wiresort_env::bench::bench_env;

use crate::TaskArgs;

/// Arguments of `bench env`.
#[derive(Args, Debug)]
pub struct BenchEnvArgs {
    #[command(flatten)]
    task: TaskArgs,
    /// Control steps in total (over all environments).
    #[arg(long, default_value_t = 5000)]
    steps: usize,
    /// Parallel environments (a VecEnv); one worker thread per environment up to --threads.
    #[arg(long, default_value_t = 1)]
    envs: usize,
    /// Worker threads (default: as many as --envs).
    #[arg(long)]
    threads: Option<usize>,
    /// Seed of the random actions and resets.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print JSON (`steps_per_second`, `steps_per_cpu_second`, `us_per_substep`, ...).
    #[arg(long)]
    json: bool,
}

/// Runs the benchmark and prints its table or JSON.
pub fn env(args: &BenchEnvArgs) -> Result<()> {
    let mut cfg = args.task.load()?;
    cfg.seed = args.seed;
    let report = bench_env(&cfg, args.steps, args.envs, args.threads.unwrap_or(args.envs))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_table(&[report]);
    }
    Ok(())
}

/// Prints benchmark reports as one table.
pub fn print_table(reports: &[wiresort_env::bench::BenchReport]) {
    println!(
        "{:>6} {:>5} {:>7} {:>8} {:>10} {:>12} {:>14} {:>10}",
        "sticks", "envs", "threads", "steps", "wall s", "steps/s", "steps/CPU-s", "µs/substep"
    );
    for r in reports {
        println!(
            "{:>6} {:>5} {:>7} {:>8} {:>10.2} {:>12.1} {:>14.1} {:>10.2}",
            r.sticks,
            r.envs,
            r.threads,
            r.steps,
            r.wall_seconds,
            r.steps_per_second,
            r.steps_per_cpu_second,
            r.us_per_substep
        );
    }
}
