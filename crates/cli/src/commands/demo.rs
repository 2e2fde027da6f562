//! `wiresort demo`: the quick-start job until the full pipeline lands. Resets the env, runs a
//! short scripted motion (move above stick 0 with the fingers across it, descend, close, lift),
//! prints what happened, then benchmarks the env on 1 and 2 cores.
//!
//! The motion is a simple proportional controller on privileged state; the real 8-phase oracle
//! lives in its own crate.

use anyhow::Result;
use clap::Args;
use wiresort_env::bench::bench_env;
use wiresort_env::{Action, EnvConfig, PrivilegedState, WireSortEnv};
use wiresort_sim::rotation::{heading_of_x_axis, wrap_half_pi};

/// Arguments of `demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Reset seed of the scripted episode.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Control steps per benchmark run (0 skips the benchmark).
    #[arg(long, default_value_t = 4000)]
    bench_steps: usize,
}

struct Stage {
    name: &'static str,
    /// Offset of the grip-site target above the stick centre (m).
    height: f64,
    /// Gripper command during the stage.
    grip: f32,
    /// Steps to spend at most.
    max_steps: usize,
}

/// Proportional action towards `target` with the fingers closing across stick 0's axis.
fn track(s: &PrivilegedState, target: [f64; 3], grip: f32) -> Action {
    let gain = 20.0; // 5 cm error saturates the ±0.05 m/step command
    let mut a = [0.0f32; 7];
    for k in 0..3 {
        a[k] = (gain * (target[k] - s.eef_pos[k])).clamp(-1.0, 1.0) as f32;
    }
    // The fingers close along the grip site's x axis: point it across the stick.
    let finger_axis = s.eef_mat[3].atan2(s.eef_mat[0]);
    let stick_yaw = heading_of_x_axis(&s.sticks[0].quat);
    let yaw_err = wrap_half_pi(stick_yaw + std::f64::consts::FRAC_PI_2 - finger_axis);
    a[5] = (4.0 * yaw_err).clamp(-1.0, 1.0) as f32;
    a[6] = grip;
    Action(a)
}

/// Runs the demo.
pub fn run(args: &DemoArgs) -> Result<()> {
    let cfg = EnvConfig::for_sticks(1);
    let mut env = WireSortEnv::new(cfg.clone())?;
    env.reset(args.seed)?;
    let start = env.privileged();
    let p0 = start.sticks[0].pos;
    println!(
        "wiresort demo: Panda + 1 stick (MuJoCo {}), reset seed {}",
        wiresort_sim::mujoco_version(),
        args.seed
    );
    println!(
        "  stick 0 at ({:+.3}, {:+.3}) yaw {:+.2} rad; goal at ({:+.3}, {:+.3}); hand at ({:+.3}, {:+.3}, {:.3})",
        p0[0],
        p0[1],
        heading_of_x_axis(&start.sticks[0].quat),
        start.goals[0].pos[0],
        start.goals[0].pos[1],
        start.eef_pos[0],
        start.eef_pos[1],
        start.eef_pos[2]
    );
    let stages = [
        Stage { name: "approach", height: 0.10, grip: -1.0, max_steps: 40 },
        // Pads span 11.6 mm above to 4.4 mm below the grip site and the fingertips reach 9.3 mm
        // below it: 2 mm above the stick centre puts the pads across the stick's equator while
        // the tips clear the table.
        Stage { name: "descend", height: 0.002, grip: -1.0, max_steps: 30 },
        Stage { name: "grasp", height: 0.002, grip: 1.0, max_steps: 12 },
        Stage { name: "lift", height: 0.15, grip: 1.0, max_steps: 30 },
    ];
    println!(
        "\n  {:<9} {:>5}  {:>26}  {:>9}  {:>9}",
        "stage", "steps", "grip site (x, y, z) m", "width m", "stick z m"
    );
    let mut grasp_centre = p0;
    for stage in &stages {
        let mut steps = 0;
        while steps < stage.max_steps {
            let s = env.privileged();
            let centre = if stage.name == "lift" { grasp_centre } else { s.sticks[0].pos };
            let target = [centre[0], centre[1], centre[2] + stage.height];
            let step = env.step(&track(&s, target, stage.grip))?;
            steps += 1;
            if step.done() {
                break;
            }
            let reached = (0..3).all(|k| (target[k] - env.privileged().eef_pos[k]).abs() < 0.003);
            if stage.name != "grasp" && reached {
                break;
            }
        }
        let s = env.privileged();
        if stage.name == "grasp" {
            grasp_centre = s.sticks[0].pos;
        }
        println!(
            "  {:<9} {:>5}  ({:+.3}, {:+.3}, {:.3})  {:>9.4}  {:>9.4}",
            stage.name, steps, s.eef_pos[0], s.eef_pos[1], s.eef_pos[2], s.gripper_width, s.sticks[0].pos[2]
        );
    }
    let lifted = env.privileged().sticks[0].pos[2] - p0[2];
    println!(
        "\n  stick 0 lifted {:.3} m after {} control steps: {}",
        lifted,
        env.elapsed(),
        if lifted > 0.08 { "grasp held" } else { "grasp failed" }
    );

    if args.bench_steps > 0 {
        println!("\nenvironment benchmark (random actions, 1 stick):");
        let reports = [1usize, 2]
            .iter()
            .map(|&k| bench_env(&cfg, args.bench_steps, k, k, false))
            .collect::<Result<Vec<_>, _>>()?;
        super::bench::print_table(&reports);
        println!(
            "  scaling 1 → 2 envs: {:.2}x steps/s",
            reports[1].steps_per_second / reports[0].steps_per_second
        );
    }
    Ok(())
}
