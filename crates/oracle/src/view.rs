//! `TaskView`: the geometry the phase machine and the expert read. Built either from privileged
//! simulator state (the oracle) or from an observation vector through the env's index map (the
//! phase tracker); both carry the same quantities.

use wiresort_env::{ObsLayout, PrivilegedState};
use wiresort_sim::rotation::{heading_of_x_axis, quat_to_matrix};

use crate::error::OracleError;

/// Position and heading of one stick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StickView {
    /// Centre (m, world).
    pub pos: [f64; 3],
    /// Heading of the stick axis (rad); meaningful modulo π.
    pub yaw: f64,
}

/// What the phase machine sees at one step.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskView {
    /// Grip-site position (m).
    pub eef_pos: [f64; 3],
    /// Grip-site orientation, row-major 3×3.
    pub eef_mat: [f64; 9],
    /// Finger opening (m).
    pub gripper_width: f64,
    /// Sticks.
    pub sticks: Vec<StickView>,
    /// Goal positions.
    pub goals: Vec<[f64; 3]>,
    /// Goal yaw of every stick (a task constant).
    pub goal_yaw: f64,
}

impl TaskView {
    /// From privileged simulator state.
    pub fn from_privileged(p: &PrivilegedState) -> Self {
        Self {
            eef_pos: p.eef_pos,
            eef_mat: p.eef_mat,
            gripper_width: p.gripper_width,
            sticks: p
                .sticks
                .iter()
                .map(|s| StickView { pos: s.pos, yaw: heading_of_x_axis(&s.quat) })
                .collect(),
            goals: p.goals.iter().map(|g| g.pos).collect(),
            goal_yaw: p.goal_yaw,
        }
    }

    /// From an observation vector laid out by `layout`; `goal_yaw` is the task constant.
    pub fn from_obs(obs: &[f32], layout: &ObsLayout, goal_yaw: f64) -> Result<Self, OracleError> {
        if obs.len() != layout.dim() {
            return Err(OracleError::ObsDim { expected: layout.dim(), got: obs.len() });
        }
        let field = |name: &str| -> Result<Vec<f64>, OracleError> {
            let r = layout.range(name).ok_or_else(|| OracleError::MissingField(name.to_string()))?;
            Ok(obs[r].iter().map(|&v| v as f64).collect())
        };
        let arr3 = |v: Vec<f64>| [v[0], v[1], v[2]];
        let arr4 = |v: Vec<f64>| [v[0], v[1], v[2], v[3]];
        let m = quat_to_matrix(&arr4(field("eef_site_quat")?));
        let mut eef_mat = [0.0; 9];
        for r in 0..3 {
            for c in 0..3 {
                eef_mat[3 * r + c] = m[(r, c)];
            }
        }
        let fingers = field("gripper_qpos")?;
        let n = layout.sticks();
        let mut sticks = Vec::with_capacity(n);
        let mut goals = Vec::with_capacity(n);
        for i in 0..n {
            let q = arr4(field(&format!("stick{i}_quat"))?);
            sticks
                .push(StickView { pos: arr3(field(&format!("stick{i}_pos"))?), yaw: heading_of_x_axis(&q) });
            goals.push(arr3(field(&format!("stick{i}_goal"))?));
        }
        Ok(Self {
            eef_pos: arr3(field("eef_pos")?),
            eef_mat,
            gripper_width: fingers[0] - fingers[1],
            sticks,
            goals,
            goal_yaw,
        })
    }

    /// Heading of the direction the fingers close along (the grip site's x axis), rad.
    pub fn finger_heading(&self) -> f64 {
        self.eef_mat[3].atan2(self.eef_mat[0])
    }

    /// Axis-angle (world x, y) that would turn the gripper axis (site z) to point straight down.
    pub fn tilt_correction(&self) -> [f64; 2] {
        let z = [self.eef_mat[2], self.eef_mat[5], self.eef_mat[8]];
        // z × (0, 0, −1) = (−z_y, z_x, 0)
        [-z[1], z[0]]
    }
}
