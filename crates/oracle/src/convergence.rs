//! Segment-count convergence of the wire task on the task's own motion (the check that a
//! scripted grasp-and-drag moves the free end by < 5 mm between K and 2K segments).
//!
//! The script is the expert's: on a wire of 2K segments it grasps 2 cm from the free end, carries
//! the end to its slot, lays it in, releases, retreats and idles to the horizon. Its actions are
//! replayed open loop on K segments from the same seeded layout (one curve, discretised), so both
//! wires see the same hand motion; what differs is only the discretisation.

use wiresort_env::{EnvConfig, WireSortEnv};

use crate::{OracleConfig, OracleError, PlannedEpisode, run_expert};

/// Control steps of the scripted episode: the N = 1 expert needs about 95, the rest is idle.
pub const SCRIPT_STEPS: usize = 150;

/// How far apart the free ends of K and 2K segments end up.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvergenceRow {
    /// Distance between the two free ends (m).
    pub position: f64,
    /// Angle between the two free-end directions (rad).
    pub direction: f64,
    /// Whether both ends lie in their slot within the task's tolerances.
    pub both_in_slot: bool,
}

fn config(segments: usize) -> EnvConfig {
    let mut cfg = EnvConfig::for_cables(1);
    cfg.terminate_on_success = false;
    cfg.horizon = SCRIPT_STEPS;
    if let Some(c) = cfg.cables.as_mut() {
        c.segments = segments;
    }
    cfg
}

/// The expert's episode from reset `seed` on 2·`k` segments, replayed on `k`.
pub fn grasp_and_drag_difference(k: usize, seed: u64) -> Result<ConvergenceRow, OracleError> {
    let fine_cfg = config(2 * k);
    let oracle = OracleConfig::for_env(&fine_cfg);
    let mut fine = WireSortEnv::new(fine_cfg)?;
    let ep = run_expert(&mut fine, &PlannedEpisode { index: 0, seed, order: vec![0] }, &oracle)?;
    let mut coarse = WireSortEnv::new(config(k))?;
    coarse.rollout(seed, &ep.actions)?;
    let (a, b) = (&fine.wires()[0], &coarse.wires()[0]);
    let d = |i: usize| a.tip[i] - b.tip[i];
    let cos = (0..3).map(|i| a.tip_dir[i] * b.tip_dir[i]).sum::<f64>().clamp(-1.0, 1.0);
    let (pos_tol, dir_tol) = fine.config().tolerances();
    let in_slot = |e: wiresort_env::task::PlacementError| e.pos <= pos_tol && e.yaw <= dir_tol;
    Ok(ConvergenceRow {
        position: (d(0) * d(0) + d(1) * d(1) + d(2) * d(2)).sqrt(),
        direction: cos.acos(),
        both_in_slot: in_slot(a.error()) && in_slot(b.error()),
    })
}
