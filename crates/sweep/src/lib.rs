//! Sweeps: one wiresort command run over a grid of flag values × seeds, one run directory per
//! point under the sweep directory, launched locally (one point after another) or on a Slurm
//! cluster (one job array, one array task per point), followed and summarised across seeds.
//!
//! On disk (`DIR` = the sweep directory):
//! - `DIR/sweep.json`: the [`SweepSpec`] (command, axes, seeds, final evaluation, points);
//! - `DIR/<point>/`: the point's run directory (what the command writes);
//! - `DIR/points/<point>.json`: the point's [`PointState`] (running, trained, done, failed, and
//!   its final evaluation), written atomically by whoever runs the point;
//! - `DIR/slurm/`: the sbatch scripts, `submissions.jsonl` (job id and array indices of every
//!   submission) and one log per array task.

pub mod error;
pub mod slurm;
pub mod spec;
pub mod state;
pub mod stats;
pub mod summary;

pub use error::SweepError;
pub use spec::{Axis, FinalEval, Point, SweepSpec};
pub use state::{PointState, PointStatus};
pub use summary::{GroupSummary, summarise};
