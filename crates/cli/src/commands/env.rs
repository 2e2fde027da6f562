//! `wiresort env info` and `wiresort env rollout`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use wiresort_env::{ACTION_DIM, Action, WireSortEnv};

use crate::TaskArgs;
use crate::table;

/// Arguments of `env info`.
#[derive(Args, Debug)]
pub struct InfoArgs {
    #[command(flatten)]
    task: TaskArgs,
    /// Print JSON (`objects`, `obs_dim`, `action_dim`, `index_map`, `config`) instead of a table.
    #[arg(long)]
    json: bool,
}

/// Arguments of `env rollout`.
#[derive(Args, Debug)]
pub struct RolloutArgs {
    #[command(flatten)]
    task: TaskArgs,
    /// Reset seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Start exactly at the home posture (robosuite `initialization_noise=None`).
    #[arg(long)]
    no_init_noise: bool,
    /// Actions: CSV (optional header row) or NPY, one 7-D action per row.
    #[arg(long, value_name = "FILE")]
    actions: PathBuf,
    /// Output: `.csv` (header from the index map) or `.npy` (+ `FILE.columns.json`). An
    /// existing file is refused unless --force.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Replace --out if it exists.
    #[arg(long)]
    force: bool,
}

/// Prints dimensions and the index map.
pub fn info(args: &InfoArgs) -> Result<()> {
    let cfg = args.task.load()?;
    let env = WireSortEnv::new(cfg.clone())?;
    let map = env.obs_index_map();
    if args.json {
        let v = serde_json::json!({
            "objects": cfg.objects,
            "sticks": cfg.objects,
            "obs_dim": env.obs_dim(),
            "action_dim": env.action_dim(),
            "index_map": map.to_json(),
            "config": cfg.resolved(),
            "mujoco_version": wiresort_sim::mujoco_version(),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("sticks      {}", cfg.objects);
        println!("obs_dim     {}", env.obs_dim());
        println!("action_dim  {}  (dx, dy, dz, droll, dpitch, dyaw, grip; +grip closes)", env.action_dim());
        println!("mujoco      {}", wiresort_sim::mujoco_version());
        println!("\n{:<16} {:>5} {:>5}", "field", "start", "end");
        for f in map.fields() {
            println!("{:<16} {:>5} {:>5}", f.name, f.start, f.end);
        }
    }
    Ok(())
}

/// Runs an action file through the env and writes the observations.
pub fn rollout(args: &RolloutArgs) -> Result<()> {
    for p in table::outputs(&args.out) {
        wiresort_io::check_new_file(&p, args.force)?;
    }
    let mut cfg = args.task.load()?;
    if args.no_init_noise {
        cfg.init_noise = 0.0;
    }
    cfg.horizon = cfg.horizon.max(1);
    let rows = table::read(&args.actions, ACTION_DIM)?;
    // A rollout file may be longer than an episode: lift the horizon so every action is applied.
    cfg.horizon = cfg.horizon.max(rows.len());
    let actions = rows
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let v: Vec<f32> = r.iter().map(|&x| x as f32).collect();
            Action::from_slice(&v).with_context(|| format!("{}: row {}", args.actions.display(), i + 1))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut env = WireSortEnv::new(cfg)?;
    let obs =
        env.rollout(args.seed, &actions).with_context(|| format!("rollout of {}", args.actions.display()))?;
    table::write(&args.out, &env.obs_index_map().column_names(), &obs)?;
    eprintln!(
        "wrote {} observations ({} columns) to {}{}",
        obs.len(),
        env.obs_dim(),
        args.out.display(),
        if obs.len() < actions.len() + 1 { " (episode ended early: task solved)" } else { "" }
    );
    Ok(())
}
