//! `wiresort render`: GIFs of policy (or expert) rollouts from MuJoCo's offscreen renderer.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;

/// Arguments of `render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Run dir of a BC or RL policy.
    #[arg(long, value_name = "RUN_DIR", conflicts_with = "policy")]
    checkpoint: Option<PathBuf>,
    /// Render the scripted expert instead (`oracle`; the study's Figure 2).
    #[arg(long, value_parser = ["oracle"])]
    policy: Option<String>,
    /// Sticks (for `--policy oracle`; a checkpoint knows its own).
    #[arg(long, default_value_t = 1)]
    sticks: usize,
    /// Episodes (one GIF each).
    #[arg(long, default_value_t = 1)]
    episodes: usize,
    /// Evaluation seed (episode i resets like episode i of `wiresort eval --seed`).
    #[arg(long, default_value_t = 1000)]
    seed: u64,
    /// Render every this many control steps (20 Hz).
    #[arg(long, default_value_t = 2)]
    every: usize,
    /// Frame width.
    #[arg(long, default_value_t = 480)]
    width: usize,
    /// Frame height.
    #[arg(long, default_value_t = 360)]
    height: usize,
    /// Output directory (`episode_K.gif` and its last frame `episode_K_last.png`).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

/// Renders the episodes.
#[cfg(feature = "render")]
pub fn run(a: &RenderArgs) -> Result<()> {
    use wiresort_env::{Action, EnvConfig, ObsLayout, WireSortEnv};
    use wiresort_oracle::{Expert, OracleConfig};
    use wiresort_policy::Policy;
    let sticks = match &a.checkpoint {
        Some(d) => wiresort_rl::policy::run_sticks(d)?,
        None if a.policy.is_some() => a.sticks,
        None => bail!("give --checkpoint RUN_DIR or --policy oracle"),
    };
    let layout = ObsLayout::new(sticks);
    let mut policy: Option<Box<dyn Policy>> = a
        .checkpoint
        .as_ref()
        .map(|d| wiresort_rl::policy::load_any(d, tch::Device::Cpu, &layout))
        .transpose()?;
    let mut env = WireSortEnv::new(EnvConfig::for_sticks(sticks))?;
    let mut renderer = wiresort_sim::render::Renderer::new(env.physics(), a.width, a.height)
        .context("`wiresort render` needs an EGL library (e.g. Debian's libegl1 + libgl1-mesa-dri for software rendering)")?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let orders = wiresort_oracle::permutations(sticks);
    for ep in 0..a.episodes {
        let seed = wiresort_eval::eval_seed(a.seed, ep);
        let mut obs = env.reset(seed)?;
        let mut expert = match &mut policy {
            Some(p) => {
                p.reset(wiresort_env::rng::derive_seed(seed, "policy_noise", &[]));
                None
            }
            None => Some(Expert::new(OracleConfig::default(), orders[ep % orders.len()].clone())),
        };
        let mut frames = vec![renderer.frame(env.physics_mut())?];
        let mut t = 0usize;
        let success = loop {
            let action = match (&mut expert, &mut policy) {
                (Some(e), _) => e.act(&env.privileged()).action,
                (None, Some(p)) => Action(p.act(&obs)?),
                (None, None) => unreachable!("an expert or a policy"),
            };
            let step = env.step(&action)?;
            t += 1;
            if t.is_multiple_of(a.every) || step.done() {
                frames.push(renderer.frame(env.physics_mut())?);
            }
            if step.done() {
                break step.success;
            }
            obs = step.obs;
        };
        renderer.save_png(&a.out.join(format!("episode_{ep}_last.png")))?;
        let path = a.out.join(format!("episode_{ep}.gif"));
        write_gif(&path, a.width, a.height, &frames, (5 * a.every) as u16)?;
        println!("{}: {} steps, success {success}, {} frames", path.display(), t, frames.len());
    }
    Ok(())
}

/// Writes RGB frames (`width × height × 3` bytes each) as a looping GIF, `delay` centiseconds
/// per frame, through a temporary file.
#[cfg(feature = "render")]
fn write_gif(path: &Path, width: usize, height: usize, frames: &[Vec<u8>], delay: u16) -> Result<()> {
    let tmp = path.with_extension("gif.tmp");
    {
        let f = std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        let mut enc = gif::Encoder::new(std::io::BufWriter::new(f), width as u16, height as u16, &[])?;
        enc.set_repeat(gif::Repeat::Infinite)?;
        for rgb in frames {
            let mut frame = gif::Frame::from_rgb_speed(width as u16, height as u16, rgb, 10);
            frame.delay = delay;
            enc.write_frame(&frame)?;
        }
    }
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
}

/// Without the `render` feature: a clear error.
#[cfg(not(feature = "render"))]
pub fn run(_a: &RenderArgs) -> Result<()> {
    let _ = (Path::new(""), PathBuf::new());
    bail!("this wiresort was built without the `render` feature (cargo build --release --features render)")
}
