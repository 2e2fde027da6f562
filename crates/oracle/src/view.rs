//! `TaskView`: the geometry the phase machine and the expert read. Built either from privileged
//! simulator state (the oracle) or from an observation vector through the env's index map (the
//! phase tracker); both carry the same quantities.

use wiresort_env::cable_layout::GRASP_FROM_TIP;
use wiresort_env::{EnvConfig, ObsLayout, PrivilegedState, TaskKind};
use wiresort_sim::mjcf::{STICK_LENGTH, STICK_RADIUS, TABLE_TOP_Z};
use wiresort_sim::rotation::{heading_of_x_axis, quat_to_matrix, wrap_half_pi, wrap_pi};

use crate::error::OracleError;

/// Position and heading of one stick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectView {
    /// Centre (m, world).
    pub pos: [f64; 3],
    /// Heading of the stick axis (rad); meaningful modulo π.
    pub yaw: f64,
}

/// What kind of object the machine handles: its size, symmetry and success tolerances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectGeometry {
    /// The task the objects belong to: what the expert asks when sticks and wires differ.
    pub task: TaskKind,
    /// Height of the object's axis when it rests on the table (m).
    pub resting_z: f64,
    /// Diameter the fingers close on (m).
    pub diameter: f64,
    /// Half the length of a stick's axis segment (m; the capsule's cylinder half-length); 0 for
    /// a wire's grasp point, which has no rigid extent.
    pub half_length: f64,
    /// Whether the object looks the same turned by π (a stick); a wire's end has a direction.
    pub half_turn_symmetric: bool,
    /// Placed: within this distance of the goal (m) ...
    pub pos_tol: f64,
    /// ... and this angle of the goal yaw (rad).
    pub yaw_tol: f64,
    /// Whether each slot has solid teeth either side (the wire comb from N = 3 on;
    /// `wiresort_sim::cable_scene::Comb::Solid`): obstacles the fingers must clear.
    pub solid_teeth: bool,
}

impl ObjectGeometry {
    /// The objects of the task `config` configures. For wires the "object" is the grasp point
    /// 2 cm before the free end, heading towards the end, and its goal is that point when the
    /// end lies in its slot.
    pub fn of(config: &EnvConfig) -> Self {
        let (pos_tol, yaw_tol) = config.tolerances();
        match config.task {
            TaskKind::Sticks => Self {
                task: TaskKind::Sticks,
                resting_z: TABLE_TOP_Z + STICK_RADIUS,
                diameter: 2.0 * STICK_RADIUS,
                half_length: STICK_LENGTH / 2.0 - STICK_RADIUS,
                half_turn_symmetric: true,
                pos_tol,
                yaw_tol,
                solid_teeth: false,
            },
            TaskKind::Cables => {
                let r = config.cable_task().material.radius;
                Self {
                    task: TaskKind::Cables,
                    resting_z: TABLE_TOP_Z + r,
                    diameter: 2.0 * r,
                    half_length: 0.0,
                    half_turn_symmetric: false,
                    pos_tol,
                    yaw_tol,
                    solid_teeth: config.cable_task().comb == wiresort_sim::cable_scene::Comb::Solid,
                }
            }
        }
    }

    /// An angle error wrapped by the object's symmetry: to (−π/2, π/2] or (−π, π].
    pub fn wrap(&self, a: f64) -> f64 {
        if self.half_turn_symmetric { wrap_half_pi(a) } else { wrap_pi(a) }
    }
}

/// The grasp point and heading of a wire whose end is at `tip` pointing along `dir`, and the
/// goal of that point when the end lies at `slot` pointing along `slot_dir`.
fn wire_object(
    tip: [f64; 3],
    dir: [f64; 3],
    slot: [f64; 3],
    slot_dir: [f64; 3],
) -> (ObjectView, ([f64; 3], f64)) {
    let h = (dir[0] * dir[0] + dir[1] * dir[1]).sqrt().max(1e-9);
    let (ux, uy) = (dir[0] / h, dir[1] / h);
    let pos = [tip[0] - GRASP_FROM_TIP * ux, tip[1] - GRASP_FROM_TIP * uy, tip[2]];
    let goal = [slot[0] - GRASP_FROM_TIP * slot_dir[0], slot[1] - GRASP_FROM_TIP * slot_dir[1], slot[2]];
    (ObjectView { pos, yaw: uy.atan2(ux) }, (goal, slot_dir[1].atan2(slot_dir[0])))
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
    /// The objects (sticks, or wires at their grasp points).
    pub objects: Vec<ObjectView>,
    /// Goal positions.
    pub goals: Vec<[f64; 3]>,
    /// Goal yaw of every object (the task constant for sticks; each slot's own for wires).
    pub goal_yaws: Vec<f64>,
    /// The kind of object.
    pub geometry: ObjectGeometry,
    /// Every wire's centre line, its points from the clamp towards the tip, the tip last (m):
    /// the chain's joints after the clamp exit from the simulator, the observed keypoints from an
    /// observation (the same points with the default `keypoints` = segments); empty for sticks.
    pub bodies: Vec<Vec<[f64; 3]>>,
}

impl TaskView {
    /// From privileged simulator state of objects shaped as `geometry`.
    pub fn from_privileged(p: &PrivilegedState, geometry: ObjectGeometry) -> Self {
        let (sticks, goals): (Vec<_>, Vec<_>) = if geometry.task == TaskKind::Sticks {
            (
                p.sticks.iter().map(|s| ObjectView { pos: s.pos, yaw: heading_of_x_axis(&s.quat) }).collect(),
                p.goals.iter().map(|g| (g.pos, p.goal_yaw)).collect(),
            )
        } else {
            p.wires.iter().map(|w| wire_object(w.tip, w.tip_dir, w.slot.pos, w.slot_dir())).unzip()
        };
        let (goals, goal_yaws) = goals.into_iter().unzip();
        let bodies = p.wires.iter().map(|w| w.polyline.iter().skip(1).copied().collect()).collect();
        Self {
            eef_pos: p.eef_pos,
            eef_mat: p.eef_mat,
            gripper_width: p.gripper_width,
            objects: sticks,
            goals,
            goal_yaws,
            geometry,
            bodies,
        }
    }

    /// From an observation vector laid out by `layout`; `goal_yaw` is the sticks' task constant
    /// (wires read their slot's direction from the observation).
    pub fn from_obs(
        obs: &[f32],
        layout: &ObsLayout,
        goal_yaw: f64,
        geometry: ObjectGeometry,
    ) -> Result<Self, OracleError> {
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
        let n = layout.objects();
        let mut sticks = Vec::with_capacity(n);
        let mut goals = Vec::with_capacity(n);
        let mut goal_yaws = Vec::with_capacity(n);
        let mut bodies = Vec::new();
        for i in 0..n {
            if layout.is_wires() {
                let get = |name: &str| field(&format!("wire{i}_{name}")).map(arr3);
                bodies.push(
                    field(&format!("wire{i}_keypoints"))?
                        .chunks_exact(3)
                        .map(|p| [p[0], p[1], p[2]])
                        .collect(),
                );
                let (s, (g, yaw)) =
                    wire_object(get("end_pos")?, get("end_dir")?, get("slot_pos")?, get("slot_dir")?);
                sticks.push(s);
                goals.push(g);
                goal_yaws.push(yaw);
                continue;
            }
            goal_yaws.push(goal_yaw);
            let q = arr4(field(&format!("stick{i}_quat"))?);
            sticks
                .push(ObjectView { pos: arr3(field(&format!("stick{i}_pos"))?), yaw: heading_of_x_axis(&q) });
            goals.push(arr3(field(&format!("stick{i}_goal"))?));
        }
        Ok(Self {
            eef_pos: arr3(field("eef_pos")?),
            eef_mat,
            gripper_width: fingers[0] - fingers[1],
            objects: sticks,
            goals,
            goal_yaws,
            geometry,
            bodies,
        })
    }

    /// Whether object `s` lies on its goal (within the task's distance and angle tolerances).
    pub fn placed(&self, s: usize) -> bool {
        let (st, g) = (&self.objects[s], &self.goals[s]);
        let d = ((st.pos[0] - g[0]).powi(2) + (st.pos[1] - g[1]).powi(2) + (st.pos[2] - g[2]).powi(2)).sqrt();
        d <= self.geometry.pos_tol
            && self.geometry.wrap(st.yaw - self.goal_yaws[s]).abs() <= self.geometry.yaw_tol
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
