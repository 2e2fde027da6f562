//! Where a trainer runs and what it does with its run directory: the device option and the
//! preparation (resume, force) shared by every training command.

use std::ops::ControlFlow;
use std::path::Path;

use anyhow::{Context, Result, bail};
use wiresort_policy::{EpochMetrics, TrainReport};

/// Where to train.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum DeviceArg {
    /// CUDA when libtorch sees a GPU, else the CPU.
    Auto,
    /// The CPU.
    Cpu,
    /// The first CUDA GPU.
    Cuda,
}

impl DeviceArg {
    /// The tch device.
    pub fn device(self) -> Result<tch::Device> {
        Ok(match self {
            DeviceArg::Auto => tch::Device::cuda_if_available(),
            DeviceArg::Cpu => tch::Device::Cpu,
            DeviceArg::Cuda if tch::Cuda::is_available() => tch::Device::Cuda(0),
            DeviceArg::Cuda => {
                bail!("--device cuda: libtorch sees no CUDA GPU (this build or machine is CPU-only)")
            }
        })
    }
}

/// Where a trainer reads and writes, and how it treats an existing run.
pub struct RunDir<'a> {
    /// The dataset.
    pub dataset: &'a Path,
    /// The run directory.
    pub out: &'a Path,
    /// Continue the run in `out`.
    pub resume: bool,
    /// Start over in `out`.
    pub force: bool,
}

impl RunDir<'_> {
    /// Prepares the run directory, runs `train` on `device` with a progress bar over `epochs`
    /// and prints its report.
    pub fn train(
        &self,
        device: DeviceArg,
        epochs: usize,
        train: impl FnOnce(
            tch::Device,
            &mut dyn FnMut(&EpochMetrics) -> ControlFlow<()>,
        ) -> Result<TrainReport, wiresort_policy::PolicyError>,
    ) -> Result<TrainReport> {
        let device = device.device()?;
        prepare_run_dir(self.out, self.dataset, self.resume, self.force, wiresort_policy::fit::TRAIN_STATE)?;
        let bar = crate::progress::Progress::new(epochs as u64, "epochs");
        let report = train(device, &mut |m| {
            let msg = format!(
                "train {:.4} valid {:.4}{}",
                m.train_loss,
                m.valid_loss,
                if m.best { " *" } else { "" }
            );
            bar.update(m.epoch as u64, msg);
            ControlFlow::Continue(())
        })
        .with_context(|| format!("training on {} into {}", self.dataset.display(), self.out.display()))?;
        bar.finish();
        println!(
            "trained {} epochs ({} steps, {:.1} s since this start, on {device:?}); best epoch {} (valid loss {:.5}); epoch {} saved in {}",
            report.epochs,
            report.steps,
            report.wall_seconds,
            report.best_epoch,
            report.best_valid_loss,
            report.kept_epoch,
            report.run_dir.display()
        );
        Ok(report)
    }
}

/// Refuses a run directory the trainer may not write (see [`wiresort_io::check_run_dir`]). With
/// `force` (and not `resume`), removes the previous run's files first — of a BC or an RL run:
/// weights, checkpoints and snapshots, resumable state, config, metrics, evaluations and traces — so nothing of
/// it passes for the new run's; other files stay. `dataset` is checked first, so a mistyped path
/// does not cost the old run.
pub fn prepare_run_dir(dir: &Path, dataset: &Path, resume: bool, force: bool, state: &str) -> Result<()> {
    wiresort_io::check_run_dir(dir, resume, force, state)?;
    if !force || resume || !dir.is_dir() {
        return Ok(());
    }
    if !dataset.is_file() {
        bail!("{}: no such dataset (the run in {} is left as it was)", dataset.display(), dir.display());
    }
    let names = [
        wiresort_policy::checkpoint::WEIGHTS,
        wiresort_policy::checkpoint::META,
        wiresort_policy::fit::TRAIN_STATE,
        wiresort_rl::train::STATE,
        wiresort_rl::train::STATE_JSON,
        wiresort_rl::train::METRICS,
        wiresort_rl::policy::RL_META,
        wiresort_rl::policy::ACTOR,
        wiresort_rl::policy::CRITIC,
        "config.json",
        "trace.jsonl",
    ];
    let evals = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .filter(|n| n.starts_with("eval") && n.ends_with(".json"));
    for name in names.iter().map(|n| n.to_string()).chain(evals) {
        let p = dir.join(&name);
        if p.is_file() {
            std::fs::remove_file(&p).with_context(|| format!("removing {}", p.display()))?;
        }
    }
    for sub in [wiresort_rl::policy::BASE_DIR, wiresort_policy::fit::SNAPSHOTS] {
        let p = dir.join(sub);
        if p.is_dir() {
            std::fs::remove_dir_all(&p).with_context(|| format!("removing {}", p.display()))?;
        }
    }
    Ok(())
}
