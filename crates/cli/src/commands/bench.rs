//! `wiresort bench`: env, train, rl and residual throughput.

use std::path::PathBuf;

use anyhow::{Context, Result};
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
    /// Also time MuJoCo's stages (MuJoCo's own timers: collision, constraint build, solver, ...)
    /// and print µs per physics substep for each.
    #[arg(long)]
    stages: bool,
}

/// Network of `bench train`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum NetArg {
    /// MLP-BC (3×256).
    Mlp,
    /// DPFM U-Net (flow-matching loss on chunks).
    Unet,
}

/// How `bench train` computes the U-Net's convolutions.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConvArg {
    /// libtorch's conv1d / conv_transpose1d (what training uses).
    Library,
    /// Pad, unfold and one matmul over all (sample, time) rows.
    Matmul,
}

/// Arguments of `bench train`.
#[derive(Args, Debug)]
pub struct BenchTrainArgs {
    /// Network.
    #[arg(long, value_enum, default_value_t = NetArg::Mlp)]
    net: NetArg,
    /// Input dimension (60: N=1 observations).
    #[arg(long, default_value_t = 60)]
    input_dim: usize,
    /// Minibatch size.
    #[arg(long, default_value_t = 256)]
    batch: usize,
    /// Timed steps.
    #[arg(long, default_value_t = 300)]
    steps: usize,
    /// Untimed warm-up steps.
    #[arg(long, default_value_t = 20)]
    warmup: usize,
    /// libtorch threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// U-Net channels per level.
    #[arg(long, value_delimiter = ',', default_value = "64,128,256")]
    channels: Vec<usize>,
    /// U-Net input-encoder widths (none by default).
    #[arg(long, value_delimiter = ',')]
    cond_mlp: Vec<usize>,
    /// U-Net chunk horizon.
    #[arg(long, default_value_t = 8)]
    horizon: usize,
    /// U-Net convolutions: libtorch's conv ops, or pad + unfold + one matmul.
    #[arg(long, value_enum, default_value_t = ConvArg::Library)]
    conv: ConvArg,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Times BC training steps.
pub fn train(args: &BenchTrainArgs) -> Result<()> {
    use wiresort_policy::bench::{BenchNet, bench_train};
    let net = match args.net {
        NetArg::Mlp => BenchNet::Mlp(Default::default()),
        NetArg::Unet => {
            let unet = wiresort_policy::UnetConfig {
                channels: args.channels.clone(),
                cond_mlp: args.cond_mlp.clone(),
                ..Default::default()
            };
            unet.validate().map_err(anyhow::Error::msg)?;
            let conv = match args.conv {
                ConvArg::Library => wiresort_policy::conv::ConvPath::Library,
                ConvArg::Matmul => wiresort_policy::conv::ConvPath::Matmul,
            };
            BenchNet::Unet { unet, horizon: args.horizon, conv }
        }
    };
    let r = bench_train(&net, args.input_dim, args.batch, args.steps, args.warmup, args.threads);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        let gflop = r.gflop_per_step.map(|g| {
            format!(
                ", {g:.2} GFLOP/step ({:.0} GFLOP/s), one chunk at batch 1 with 20 Euler steps {:.1} ms",
                g * r.steps_per_second,
                r.chunk_ms_i20.unwrap_or(f64::NAN)
            )
        });
        println!(
            "{:?} batch {} threads {}: {} parameters, {:.1} steps/s ({:.2} ms/step){}",
            args.net,
            r.batch,
            r.threads,
            r.parameters,
            r.steps_per_second,
            r.ms_per_step,
            gflop.unwrap_or_default()
        );
    }
    Ok(())
}

/// Runs the benchmark and prints its table or JSON.
pub fn env(args: &BenchEnvArgs) -> Result<()> {
    let mut cfg = args.task.load()?;
    cfg.seed = args.seed;
    let report = bench_env(&cfg, args.steps, args.envs, args.threads.unwrap_or(args.envs), args.stages)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_table(std::slice::from_ref(&report));
        if let Some(stages) = &report.stages_us_per_substep {
            println!(
                "\nMuJoCo stage       µs/substep (nested: forward ⊃ position ⊃ collision ⊃ broad/narrow)"
            );
            for (stage, us) in stages {
                println!("{stage:<18} {us:>10.1}");
            }
        }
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

/// Arguments of `bench rl`.
#[derive(Args, Debug)]
pub struct BenchRlArgs {
    /// Observation size (60: N = 1, 70: N = 2).
    #[arg(long, default_value_t = 60)]
    obs_dim: usize,
    /// Timed updates per config.
    #[arg(long, default_value_t = 30)]
    steps: usize,
    /// libtorch threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Precisions to time (comma-separated; bf16 takes minutes on a CPU that emulates it).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "f32,bf16")]
    precisions: Vec<crate::commands::rl::PrecisionArg>,
}

/// Times the RL updates of the study's and the CPU preset's configs (f32 and bf16) against the
/// matmul peak, and the batched against the separate critic ensemble.
pub fn rl(args: &BenchRlArgs) -> Result<()> {
    use wiresort_rl::bench::{bench_configs, bench_ensemble_layout, bench_updates, matmul_peak};
    tch::set_num_threads(args.threads as i32);
    let (p32, p16) = (matmul_peak(tch::Kind::Float, 1024, 20), matmul_peak(tch::Kind::BFloat16, 1024, 20));
    println!("matmul peak ({} threads, 1024³): f32 {p32:.0} GFLOP/s, bf16 {p16:.0} GFLOP/s", args.threads);
    println!(
        "{:<12} {:>9} {:>6} {:>8} {:>10} {:>9} {:>11} {:>10} {:>9} {:>8}",
        "config",
        "hidden",
        "batch",
        "critics",
        "critic ms",
        "actor ms",
        "ms/env step",
        "GFLOP/step",
        "GFLOP/s",
        "of peak"
    );
    let precisions: Vec<wiresort_rl::Precision> = args.precisions.iter().map(|&p| p.into()).collect();
    for (name, c) in bench_configs(&precisions) {
        let r = bench_updates(&c, args.obs_dim, args.steps);
        let peak = if c.precision == wiresort_rl::Precision::Bf16 { p16 } else { p32 };
        println!(
            "{:<12} {:>9} {:>6} {:>8} {:>10.2} {:>9.2} {:>11.2} {:>10.2} {:>9.1} {:>7.0} %",
            name,
            format!("{:?}", c.hidden).replace(' ', ""),
            c.batch_size,
            c.critics,
            r.critic_ms,
            r.actor_ms,
            r.step_ms,
            r.step_gflop,
            r.gflops,
            100.0 * r.gflops / peak
        );
    }
    for (name, c) in bench_configs(&precisions) {
        let l = bench_ensemble_layout(&c, args.obs_dim, args.steps);
        println!(
            "{name}: critic ensemble forward+backward, one batched network {:.2} ms vs {} separate {:.2} ms (ratio {:.2}); batched, fused + hand-written backward {:.2} ms (autograd/hand-written {:.2})",
            l.batched,
            c.critics,
            l.separate,
            l.separate / l.batched,
            l.manual,
            l.batched / l.manual
        );
    }
    Ok(())
}

/// Arguments of `bench residual`.
#[derive(Args, Debug)]
pub struct BenchResidualArgs {
    /// Frozen base policy of the loop (the committed N = 1 DPFM-BC by default).
    #[arg(long, value_name = "RUN_DIR", default_value = "results/n1_dpfm_obs")]
    base: PathBuf,
    /// Demonstrations for the offline half of the batches (default: 20 expert demos collected
    /// for the base's task into a temporary folder first).
    #[arg(long, value_name = "FILE")]
    dataset: Option<PathBuf>,
    /// Parallel environment counts to time (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "1,8")]
    envs: Vec<usize>,
    /// Presets to time (comma-separated).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "cpu,study")]
    presets: Vec<crate::commands::rl::Preset>,
    /// Timed env steps with updates per point (after as many steps without updates; at least
    /// n + 1 per environment, n of the n-step returns).
    #[arg(long, default_value_t = 400)]
    steps: u64,
    /// Threads (libtorch and env stepping).
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Matmul precisions to time (comma-separated; default: each preset's own, bf16 where the CPU
    /// has native bf16, else f32).
    #[arg(long, value_enum, value_delimiter = ',')]
    precisions: Vec<crate::commands::rl::PrecisionArg>,
}

/// Times the real residual TD3 loop (env stepping, base inference, residual actor, replay and
/// updates) for each preset and environment count: env steps per second in a window before
/// updates start (env + base + actor) and in the windows after (the whole loop).
pub fn residual(args: &BenchResidualArgs) -> Result<()> {
    use wiresort_rl::{RlConfig, train};
    let tmp = std::env::temp_dir().join(format!("wiresort-bench-residual-{}", std::process::id()));
    let _cleanup = RemoveOnDrop(tmp.clone());
    std::fs::create_dir_all(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
    let dataset = match &args.dataset {
        Some(d) => d.clone(),
        None => {
            let meta = wiresort_policy::checkpoint::load_meta(&args.base)
                .with_context(|| format!("--base {}: not a BC checkpoint", args.base.display()))?;
            let env = meta.task();
            let out = tmp.join("demos.h5");
            let opts = wiresort_dataset::CollectOptions {
                oracle: wiresort_oracle::OracleConfig::for_env(&env),
                env,
                order: wiresort_oracle::OrderMode::Random,
                demos: 20,
                seed: 0,
                workers: args.threads,
                out: out.clone(),
                failures_out: None,
                overwrite: true,
                include: None,
            };
            wiresort_dataset::collect::collect(&opts, &|_| {})?;
            out
        }
    };
    println!(
        "residual TD3 loop, base {}, {} threads, {} timed steps per point (env steps per second)",
        args.base.display(),
        args.threads,
        args.steps
    );
    println!(
        "{:<7} {:>5} {:>10} {:>16} {:>12} {:>14}",
        "preset", "envs", "precision", "env+base+actor", "whole loop", "updates ms/step"
    );
    let points = args.presets.iter().flat_map(|&preset| {
        let own = vec![preset.config().precision];
        let precisions: Vec<wiresort_rl::Precision> = if args.precisions.is_empty() {
            own
        } else {
            args.precisions.iter().map(|&p| p.into()).collect()
        };
        precisions.into_iter().flat_map(move |p| args.envs.iter().map(move |&e| (preset, p, e)))
    });
    for (preset, precision, envs) in points {
        // Two windows of the same length: without updates, then with them (the online replay
        // trails the env steps by the n-step window of every environment).
        let base = RlConfig { precision, ..preset.config() };
        let warm = args.steps.max((envs * (base.n_step + 1)) as u64);
        let config = RlConfig {
            envs,
            threads: args.threads,
            steps: 2 * warm,
            learning_starts: warm.saturating_sub((envs * base.n_step) as u64).max(1),
            warmup_steps: 0,
            log_every: warm,
            eval_every: 0,
            checkpoint_every: u64::MAX / 2,
            ..base
        };
        let out = tmp.join(format!("{preset:?}_{precision:?}_{envs}"));
        let spec = wiresort_rl::RunSpec {
            dataset: dataset.clone(),
            base: Some(args.base.clone()),
            out,
            config: config.clone(),
            device: tch::Device::Cpu,
            resume: false,
            phase_detector: None,
        };
        let mut rates = Vec::new();
        train::train(&spec, &mut |r| {
            if let train::Record::Train(t) = r {
                rates.push(t.steps_per_s);
            }
            std::ops::ControlFlow::Continue(())
        })?;
        let (free, full) = (rates.first().copied().unwrap_or(0.0), rates.get(1).copied().unwrap_or(0.0));
        let updates_ms = if full > 0.0 && free > 0.0 { 1e3 * (1.0 / full - 1.0 / free) } else { f64::NAN };
        println!(
            "{:<7} {:>5} {:>10} {:>16.1} {:>12.1} {:>14.2}",
            format!("{preset:?}").to_lowercase(),
            envs,
            format!("{:?}", config.precision).to_lowercase(),
            free,
            full,
            updates_ms
        );
    }
    Ok(())
}

/// Removes a temporary folder when dropped.
struct RemoveOnDrop(PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
