//! Reward and success of the task, as pure functions of stick and goal poses.

use wiresort_sim::Pose;
use wiresort_sim::rotation::{heading_of_x_axis, wrap_half_pi};

use crate::config::{EnvConfig, RewardMode};

/// Placement errors of one object: a stick's centre and yaw, or a wire end's position and
/// direction, against its goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacementError {
    /// Distance between stick centre and goal (m).
    pub pos: f64,
    /// |yaw − goal yaw| modulo π (rad), in [0, π/2].
    pub yaw: f64,
}

/// Errors of a stick pose against its goal position and the task's goal yaw.
pub fn stick_error(stick: &Pose, goal_pos: &[f64; 3], goal_yaw: f64) -> PlacementError {
    let d = (0..3).map(|k| (stick.pos[k] - goal_pos[k]).powi(2)).sum::<f64>().sqrt();
    let yaw = wrap_half_pi(heading_of_x_axis(&stick.quat) - goal_yaw).abs();
    PlacementError { pos: d, yaw }
}

/// Whether one stick is within the success tolerances.
pub fn placed(e: &PlacementError, config: &EnvConfig) -> bool {
    let (pos_tol, yaw_tol) = config.tolerances();
    e.pos <= pos_tol && e.yaw <= yaw_tol
}

/// Success (every stick placed) and the reward for it.
pub fn reward(errors: &[PlacementError], config: &EnvConfig) -> (f64, bool) {
    let success = errors.iter().all(|e| placed(e, config));
    let bonus = if success { config.success_bonus } else { 0.0 };
    let r = match config.reward {
        RewardMode::Shaped => -errors.iter().map(|e| e.pos + config.yaw_weight * e.yaw).sum::<f64>() + bonus,
        RewardMode::Sparse => bonus,
    };
    (r, success)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;
    use wiresort_sim::rotation::yaw_quat;

    fn pose(x: f64, y: f64, yaw: f64) -> Pose {
        Pose { pos: [x, y, 0.8075], quat: yaw_quat(yaw) }
    }

    #[test]
    fn shaped_reward_at_known_states() {
        let c = EnvConfig::for_sticks(2);
        let goal = [0.0, 0.0, 0.8075];
        // 0.1 m off and 0.5 rad off: −(0.1 + 0.05) each, no bonus.
        let e = stick_error(&pose(0.1, 0.0, 0.5), &goal, 0.0);
        assert!((e.pos - 0.1).abs() < 1e-12 && (e.yaw - 0.5).abs() < 1e-12);
        let (r, s) = reward(&[e, e], &c);
        assert!(!s);
        assert!((r + 0.3).abs() < 1e-12, "{r}");
        // Both placed: the bonus minus the small residual errors.
        let ok = stick_error(&pose(0.01, 0.0, PI + 0.05), &goal, 0.0);
        assert!((ok.yaw - 0.05).abs() < 1e-9, "yaw symmetric modulo π: {}", ok.yaw);
        let (r, s) = reward(&[ok, ok], &c);
        assert!(s);
        assert!((r - (50.0 - 2.0 * (0.01 + 0.005))).abs() < 1e-9, "{r}");
    }

    #[test]
    fn success_needs_every_stick_and_both_tolerances() {
        let c = EnvConfig::for_sticks(2);
        let goal = [0.0, 0.0, 0.8075];
        let good = stick_error(&pose(0.02, 0.0, 0.1), &goal, 0.0);
        let far = stick_error(&pose(0.031, 0.0, 0.0), &goal, 0.0);
        let turned = stick_error(&pose(0.0, 0.0, 0.18), &goal, 0.0);
        assert!(reward(&[good, good], &c).1);
        assert!(!reward(&[good, far], &c).1);
        assert!(!reward(&[turned, good], &c).1);
        let sparse = EnvConfig { reward: RewardMode::Sparse, ..c };
        assert_eq!(reward(&[good, far], &sparse).0, 0.0);
        assert_eq!(reward(&[good, good], &sparse).0, 50.0);
    }
}
