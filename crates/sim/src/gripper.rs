//! Parallel-gripper command (robosuite 1.5 `PandaGripper` + `SimpleGripController`).
//!
//! The command `g ∈ [−1, 1]` (+1 closes) moves each finger's normalised target by `0.2·sign(g)`
//! per control step, clipped to [−1, 1]; the target maps linearly onto each finger actuator's
//! control range (finger 1: [0, 0.04] m, finger 2: [−0.04, 0] m). From a zero target (0.02 m
//! per finger) five steps of +1 reach the fully closed target, ten steps go from open to closed.

/// Fraction of the normalised range the target moves per control step.
pub const GRIPPER_SPEED: f64 = 0.2;
/// Control ranges of the two finger servos (m).
pub const FINGER_CTRL_RANGE: [[f64; 2]; 2] = [[0.0, 0.04], [-0.04, 0.0]];
/// Finger joint positions after reset (m), as robosuite's `PandaGripper.init_qpos`.
pub const FINGER_INIT_QPOS: [f64; 2] = [0.020833, -0.020833];

/// The gripper's normalised finger targets, one per finger, in [−1, 1].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GripperCommand {
    target: [f64; 2],
}

impl GripperCommand {
    /// Applies one control step's command `g` (only its sign counts, as in robosuite).
    pub fn apply(&mut self, g: f64) {
        let s = if g > 0.0 {
            1.0
        } else if g < 0.0 {
            -1.0
        } else {
            0.0
        };
        self.target[0] = (self.target[0] - GRIPPER_SPEED * s).clamp(-1.0, 1.0);
        self.target[1] = (self.target[1] + GRIPPER_SPEED * s).clamp(-1.0, 1.0);
    }

    /// The normalised targets (restored from a saved state with [`GripperCommand::from_targets`]).
    pub fn targets(&self) -> [f64; 2] {
        self.target
    }

    /// A command with the given normalised targets (clipped to [−1, 1]).
    pub fn from_targets(t: [f64; 2]) -> Self {
        Self { target: [t[0].clamp(-1.0, 1.0), t[1].clamp(-1.0, 1.0)] }
    }

    /// Servo set-points (m) for the two finger actuators of robosuite's control ranges.
    pub fn ctrl(&self) -> [f64; 2] {
        self.ctrl_in(FINGER_CTRL_RANGE)
    }

    /// Servo set-points (m) for finger actuators whose control ranges are `ranges`.
    pub fn ctrl_in(&self, ranges: [[f64; 2]; 2]) -> [f64; 2] {
        let map = |t: f64, [lo, hi]: [f64; 2]| 0.5 * (lo + hi) + 0.5 * (hi - lo) * t;
        [map(self.target[0], ranges[0]), map(self.target[1], ranges[1])]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closing_takes_five_steps_from_the_middle() {
        let mut g = GripperCommand::default();
        assert_eq!(g.ctrl(), [0.02, -0.02]);
        for _ in 0..5 {
            g.apply(0.3);
        }
        let c = g.ctrl();
        assert!(c[0].abs() < 1e-12 && c[1].abs() < 1e-12, "{c:?}");
        g.apply(1.0);
        assert!(g.ctrl()[0].abs() < 1e-12, "stays closed");
        for _ in 0..10 {
            g.apply(-1.0);
        }
        assert!((g.ctrl()[0] - 0.04).abs() < 1e-12 && (g.ctrl()[1] + 0.04).abs() < 1e-12);
        g.apply(0.0);
        assert!((g.ctrl()[0] - 0.04).abs() < 1e-12, "zero holds");
    }
}
