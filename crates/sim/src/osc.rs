//! Operational-space pose controller (robosuite 1.5 `OSC_POSE`, delta mode, world-frame axes).
//!
//! Per control step the goal is set once from the current grip-site pose:
//! `p* = p + 0.05·clip(Δp)`, `R* = R(0.5·clip(Δω))·R`. Every physics substep then computes
//! `τ = Jₚᵀ Λₚ (kp·eₚ − kd·v) + Jᵣᵀ Λᵣ (kp·e_ω − kd·ω) + bias + Nᵀ M (kₙ(q₀ − q) − 2√kₙ·q̇)`
//! with position and orientation decoupled (robosuite's `uncouple_pos_ori`), `Λ = (J M⁻¹ Jᵀ)⁻¹`,
//! the dynamically consistent null-space projector `N = I − M⁻¹ Jᵀ Λ J`, and clips the result to
//! the torque limits.

use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Vector3};

use crate::rotation::{axis_angle_to_matrix, orientation_error};

/// Number of arm joints.
pub const ARM_DOF: usize = 7;
/// 7-vector of joint quantities.
pub type JointVec = SVector<f64, ARM_DOF>;
/// 7×7 joint-space matrix (mass matrix).
pub type JointMat = SMatrix<f64, ARM_DOF, ARM_DOF>;
/// 6×7 Jacobian: rows 0..3 linear, 3..6 angular (world frame).
pub type Jacobian = SMatrix<f64, 6, ARM_DOF>;

/// Controller gains and limits (robosuite `default_panda.json` values by default).
#[derive(Debug, Clone, PartialEq)]
pub struct OscConfig {
    /// Stiffness for position and orientation.
    pub kp: f64,
    /// Damping ratio (1 = critically damped: kd = 2·ratio·√kp).
    pub damping_ratio: f64,
    /// Null-space joint stiffness pulling towards the home posture.
    pub nullspace_kp: f64,
    /// Metres per unit of translational input.
    pub pos_scale: f64,
    /// Radians per unit of rotational input.
    pub ori_scale: f64,
    /// Absolute torque limit per joint (N·m).
    pub torque_limits: [f64; ARM_DOF],
}

impl Default for OscConfig {
    fn default() -> Self {
        Self {
            kp: 150.0,
            damping_ratio: 1.0,
            nullspace_kp: 10.0,
            pos_scale: 0.05,
            ori_scale: 0.5,
            torque_limits: [80.0, 80.0, 80.0, 80.0, 80.0, 12.0, 12.0],
        }
    }
}

/// Arm state the controller reads each substep (all in world coordinates).
#[derive(Debug, Clone)]
pub struct ArmState {
    /// Joint positions (rad).
    pub q: JointVec,
    /// Joint velocities (rad/s).
    pub qd: JointVec,
    /// Arm block of the joint-space mass matrix (armature included).
    pub mass: JointMat,
    /// Grip-site Jacobian restricted to the arm joints.
    pub jac: Jacobian,
    /// Bias forces C(q, q̇) + g(q) of the arm joints.
    pub bias: JointVec,
    /// Grip-site position (m).
    pub site_pos: Vector3<f64>,
    /// Grip-site orientation.
    pub site_rot: Matrix3<f64>,
}

/// The goal pose held during one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseGoal {
    /// Goal grip-site position (m).
    pub pos: Vector3<f64>,
    /// Goal grip-site orientation.
    pub rot: Matrix3<f64>,
}

/// OSC_POSE controller state: its configuration, the null-space home posture and the goal.
#[derive(Debug, Clone)]
pub struct OscPose {
    config: OscConfig,
    home: JointVec,
    goal: Option<PoseGoal>,
}

impl OscPose {
    /// Creates a controller whose null-space target is `home`.
    pub fn new(config: OscConfig, home: [f64; ARM_DOF]) -> Self {
        Self { config, home: JointVec::from(home), goal: None }
    }

    /// The configuration.
    pub fn config(&self) -> &OscConfig {
        &self.config
    }

    /// The current goal, if one was set.
    pub fn goal(&self) -> Option<&PoseGoal> {
        self.goal.as_ref()
    }

    /// Sets the null-space target posture.
    pub fn set_home(&mut self, home: [f64; ARM_DOF]) {
        self.home = JointVec::from(home);
    }

    /// Drops the goal (the next [`OscPose::torques`] holds the current pose).
    pub fn clear_goal(&mut self) {
        self.goal = None;
    }

    /// Sets the goal from a 6-D delta `[dx, dy, dz, droll, dpitch, dyaw]` in [−1, 1] (clipped).
    pub fn set_delta_goal(&mut self, delta: &[f64; 6], state: &ArmState) {
        let c = |v: f64| v.clamp(-1.0, 1.0);
        let dp = Vector3::new(c(delta[0]), c(delta[1]), c(delta[2])) * self.config.pos_scale;
        let dw = Vector3::new(c(delta[3]), c(delta[4]), c(delta[5])) * self.config.ori_scale;
        self.goal =
            Some(PoseGoal { pos: state.site_pos + dp, rot: axis_angle_to_matrix(&dw) * state.site_rot });
    }

    /// Joint torques for `state` (N·m), clipped to the torque limits.
    pub fn torques(&self, state: &ArmState) -> [f64; ARM_DOF] {
        let cfg = &self.config;
        let goal = self.goal.unwrap_or(PoseGoal { pos: state.site_pos, rot: state.site_rot });
        let kd = 2.0 * cfg.kp.sqrt() * cfg.damping_ratio;

        let jp = state.jac.fixed_rows::<3>(0).into_owned();
        let jr = state.jac.fixed_rows::<3>(3).into_owned();
        let v = jp * state.qd;
        let w = jr * state.qd;
        let e_p = goal.pos - state.site_pos;
        let e_w = orientation_error(&goal.rot, &state.site_rot);
        let force = cfg.kp * e_p - kd * v;
        let torque = cfg.kp * e_w - kd * w;

        // A = M⁻¹Jᵀ (7×6) once; J M⁻¹ Jᵀ = J·A, whose diagonal 3×3 blocks are Jₚ M⁻¹ Jₚᵀ and
        // Jᵣ M⁻¹ Jᵣᵀ.
        let a = solve_spd(&state.mass, &state.jac.transpose());
        let jmj = state.jac * a;
        let lambda_pos = pinv3(&jmj.fixed_view::<3, 3>(0, 0).into_owned());
        let lambda_ori = pinv3(&jmj.fixed_view::<3, 3>(3, 3).into_owned());
        let lambda_full = pinv6(&jmj);

        let mut tau =
            jp.transpose() * (lambda_pos * force) + jr.transpose() * (lambda_ori * torque) + state.bias;

        // Null-space posture torque Nᵀ·p with N = I − A Λ J, without forming N:
        // Nᵀ p = p − Jᵀ (Λ (Aᵀ p)).
        let kv = 2.0 * cfg.nullspace_kp.sqrt();
        let posture = state.mass * (cfg.nullspace_kp * (self.home - state.q) - kv * state.qd);
        tau += posture - state.jac.transpose() * (lambda_full * (a.transpose() * posture));

        let mut out = [0.0; ARM_DOF];
        for (i, o) in out.iter_mut().enumerate() {
            let lim = cfg.torque_limits[i];
            *o = tau[i].clamp(-lim, lim);
        }
        out
    }
}

/// `M⁻¹·B` for the symmetric positive-definite mass matrix (Cholesky; SVD pseudo-inverse as a
/// fallback for a degenerate matrix).
fn solve_spd(m: &JointMat, b: &SMatrix<f64, ARM_DOF, 6>) -> SMatrix<f64, ARM_DOF, 6> {
    match m.cholesky() {
        Some(c) => c.solve(b),
        None => m.pseudo_inverse(1e-12).unwrap_or_else(|_| JointMat::zeros()) * b,
    }
}

/// Pseudo-inverse as numpy's `pinv` (singular values below 1e-15·σₘₐₓ dropped).
fn pinv3(m: &Matrix3<f64>) -> Matrix3<f64> {
    match m.cholesky() {
        Some(c) => c.inverse(),
        None => m.pseudo_inverse(1e-15 * m.norm()).unwrap_or_else(|_| Matrix3::zeros()),
    }
}

fn pinv6(m: &Matrix6<f64>) -> Matrix6<f64> {
    match m.cholesky() {
        Some(c) => c.inverse(),
        None => m.pseudo_inverse(1e-15 * m.norm()).unwrap_or_else(|_| Matrix6::zeros()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> ArmState {
        let mut jac = Jacobian::zeros();
        for i in 0..6 {
            jac[(i, i)] = 1.0;
        }
        ArmState {
            q: JointVec::zeros(),
            qd: JointVec::zeros(),
            mass: JointMat::identity() * 2.0,
            jac,
            bias: JointVec::from_element(0.5),
            site_pos: Vector3::new(0.1, 0.2, 0.3),
            site_rot: Matrix3::identity(),
        }
    }

    #[test]
    fn holding_pose_at_home_gives_bias_torques() {
        let osc = OscPose::new(OscConfig::default(), [0.0; 7]);
        let tau = osc.torques(&state());
        for t in tau {
            assert!((t - 0.5).abs() < 1e-12, "{tau:?}");
        }
    }

    #[test]
    fn position_goal_pushes_along_the_error_with_task_space_inertia() {
        let s = state();
        let mut osc = OscPose::new(OscConfig::default(), [0.0; 7]);
        osc.set_delta_goal(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], &s);
        let tau = osc.torques(&s);
        // e = 0.05 m, Λ = (J M⁻¹ Jᵀ)⁻¹ = 2 on the x row: τ₀ = 2·150·0.05 + bias.
        assert!((tau[0] - (2.0 * 150.0 * 0.05 + 0.5)).abs() < 1e-9, "{tau:?}");
        assert!((tau[1] - 0.5).abs() < 1e-9);
    }

    #[test]
    fn inputs_are_clipped_and_torques_limited() {
        let s = state();
        let mut osc = OscPose::new(OscConfig::default(), [0.0; 7]);
        osc.set_delta_goal(&[5.0, 0.0, 0.0, 0.0, 0.0, 0.0], &s);
        assert!((osc.goal().unwrap().pos.x - 0.15).abs() < 1e-12);
        let mut big = s.clone();
        big.bias = JointVec::from_element(1e3);
        let tau = osc.torques(&big);
        assert_eq!(tau[0], 80.0);
        assert_eq!(tau[6], 12.0);
    }
}
