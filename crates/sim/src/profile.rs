//! Where the physics time goes: MuJoCo's own per-stage timers (`mjData.timer`), switched on by
//! installing a clock as `mjcb_time`, read and cleared per control step.
//!
//! MuJoCo times a stage only while `mjcb_time` is set; the callback is process-global, so
//! [`enable_stage_timers`] affects every `MjData` in the process (a clock read per stage, well
//! under 1 % of a substep). Benchmarks turn it on; training never does.

use std::sync::OnceLock;
use std::time::Instant;

use mujoco_rs::mujoco_c::{mjTimerStat, mjcb_time, mjtNum};
use serde::Serialize;

use crate::Physics;

/// MuJoCo's timer stages in `mjtTimer` order, with the names MuJoCo's simulate viewer uses.
pub const STAGES: [&str; 15] = [
    "step",
    "forward",
    "inverse",
    "position",
    "velocity",
    "actuation",
    "constraint",
    "advance",
    "pos_kinematics",
    "pos_inertia",
    "pos_collision",
    "pos_make",
    "pos_project",
    "col_broadphase",
    "col_narrowphase",
];

fn epoch() -> &'static Instant {
    static EPOCH: OnceLock<Instant> = OnceLock::new();
    EPOCH.get_or_init(Instant::now)
}

/// Microseconds since the first call (MuJoCo sums differences of it).
unsafe extern "C" fn clock_us() -> mjtNum {
    epoch().elapsed().as_secs_f64() * 1e6
}

/// Installs the stage clock (idempotent). Every later `mj_step` in the process records its stage
/// durations in `mjData.timer`.
pub fn enable_stage_timers() {
    epoch();
    // SAFETY: mjcb_time is a plain global function pointer MuJoCo reads at each timed stage;
    // writing it once before stepping (and only ever the same value) is the documented use.
    unsafe { mjcb_time = Some(clock_us) };
}

/// Accumulated stage durations (µs) and call counts over some physics steps.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StageTimes {
    /// Total µs per stage, in [`STAGES`] order.
    pub micros: [f64; 15],
    /// Number of timed calls per stage.
    pub calls: [u64; 15],
}

impl StageTimes {
    /// Adds another set of times.
    pub fn add(&mut self, other: &StageTimes) {
        for i in 0..15 {
            self.micros[i] += other.micros[i];
            self.calls[i] += other.calls[i];
        }
    }

    /// `(stage, µs per physics step)` over `steps` physics steps, in [`STAGES`] order.
    pub fn per_step(&self, steps: usize) -> Vec<(&'static str, f64)> {
        STAGES.iter().zip(self.micros).map(|(&s, us)| (s, us / steps.max(1) as f64)).collect()
    }
}

impl Physics {
    /// The stage times MuJoCo accumulated since the last call (or reset), then clears them.
    /// All zero unless [`enable_stage_timers`] was called.
    pub fn take_stage_times(&mut self) -> StageTimes {
        // SAFETY: only the timer array (15 plain structs MuJoCo writes while stepping) is
        // touched, between steps.
        let timer: &mut [mjTimerStat; 15] = unsafe { &mut self.data_mut().ffi_mut().timer };
        let mut t = StageTimes::default();
        for (i, stat) in timer.iter_mut().enumerate() {
            t.micros[i] = stat.duration;
            t.calls[i] = stat.number.max(0) as u64;
            stat.duration = 0.0;
            stat.number = 0;
        }
        t
    }
}
