//! `Physics`: one MuJoCo model + data with the OSC_POSE controller and the gripper command.
//!
//! A control step is 25 physics substeps of 2 ms (20 Hz control). Like robosuite's `lite_physics`
//! loop, each substep runs `mj_step1` (kinematics, mass matrix, bias forces), computes torques from
//! that state, writes the controls and runs `mj_step2`. The pose goal is set once per control step
//! on its first substep.

use std::sync::Arc;

use mujoco_rs::mujoco_c::{mj_fullM, mj_jacSite};
use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use nalgebra::Vector3;

use crate::cable::CableIds;
use crate::cable::wire_prefix;
use crate::error::{Divergence, SimError};
use crate::gripper::{FINGER_INIT_QPOS, GripperCommand};
use crate::mjcf::{self, MAX_STICKS, SceneSpec};
use crate::osc::{ARM_DOF, ArmState, Jacobian, JointMat, JointVec, OscConfig, OscPose};
use crate::rotation::mat_from_row_major;

/// Physics substeps per control step.
pub const SUBSTEPS: usize = 25;
/// Physics timestep (s).
pub const TIMESTEP: f64 = 0.002;
/// Control steps per second (`SUBSTEPS × TIMESTEP` = 1 / 20 s): the rate of a dataset's rows
/// and of its exported videos.
pub const CONTROL_HZ: u32 = 20;
const _: () = assert!((SUBSTEPS as f64 * TIMESTEP * CONTROL_HZ as f64 - 1.0).abs() < 1e-9);
/// Home posture of the arm (rad): robosuite's Panda `init_qpos`.
pub const HOME_QPOS: [f64; ARM_DOF] = [
    0.0,
    std::f64::consts::PI / 16.0,
    0.0,
    -std::f64::consts::PI / 2.0 - std::f64::consts::PI / 3.0,
    0.0,
    std::f64::consts::PI - 0.2,
    std::f64::consts::PI / 4.0,
];
/// MuJoCo state components saved for exact replay (`mjSTATE_INTEGRATION`).
pub const STATE_SPEC: u32 = mujoco_rs::mujoco_c::mjtState::mjSTATE_INTEGRATION as u32;

/// Position (m, world) and orientation (quaternion `[w, x, y, z]`) of a rigid body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position (m).
    pub pos: [f64; 3],
    /// Orientation `[w, x, y, z]`.
    pub quat: [f64; 4],
}

/// A compiled scene, shared read-only between the simulations of a vectorised env.
pub type SharedModel = Arc<MjModel>;

/// Compiles the scene with `sticks` sticks into a model shareable between threads.
pub fn compile_scene(sticks: usize) -> Result<SharedModel, SimError> {
    if sticks == 0 || sticks > MAX_STICKS {
        return Err(SimError::StickCount(sticks));
    }
    let xml = mjcf::scene_xml(SceneSpec { sticks });
    MjModel::from_xml_string(&xml)
        .map(Arc::new)
        .map_err(|e| SimError::Compile { sticks, message: e.to_string() })
}

/// Ids looked up by name once.
#[derive(Debug, Clone)]
struct Ids {
    grip_site: usize,
    hand_body: usize,
    /// Body carrying the grip site (same frame as the site).
    eef_body: usize,
    arm_qpos: [usize; ARM_DOF],
    arm_dof: [usize; ARM_DOF],
    finger_qpos: [usize; 2],
    finger_dof: [usize; 2],
    /// qpos address of each stick's free joint (7 values: pos, quat).
    stick_qpos: Vec<usize>,
    /// dof address of each stick's free joint (6 values).
    stick_dof: Vec<usize>,
    /// mocap index of each goal marker.
    goal_mocap: Vec<usize>,
    /// The cables `wire0_`, `wire1_`, ... (none in the stick scene).
    cables: Vec<CableIds>,
    /// Control ranges of the two finger servos (m), as compiled.
    finger_ctrl_range: [[f64; 2]; 2],
}

impl Ids {
    fn lookup(model: &MjModel) -> Result<Self, SimError> {
        let id = |kind: MjtObjBase, label: &'static str, name: &str| {
            model
                .name_to_id(kind, name)
                .ok_or_else(|| SimError::MissingElement { kind: label, name: name.to_string() })
        };
        let joint = |name: &str| id(MjtObjBase::mjOBJ_JOINT, "joint", name);
        let qposadr = model.jnt_qposadr();
        let dofadr = model.jnt_dofadr();
        let mut arm_qpos = [0; ARM_DOF];
        let mut arm_dof = [0; ARM_DOF];
        for i in 0..ARM_DOF {
            let j = joint(&format!("joint{}", i + 1))?;
            arm_qpos[i] = qposadr[j] as usize;
            arm_dof[i] = dofadr[j] as usize;
        }
        let mut finger_qpos = [0; 2];
        let mut finger_dof = [0; 2];
        for i in 0..2 {
            let j = joint(&format!("finger_joint{}", i + 1))?;
            finger_qpos[i] = qposadr[j] as usize;
            finger_dof[i] = dofadr[j] as usize;
        }
        let mut stick_qpos = Vec::new();
        let mut stick_dof = Vec::new();
        let mut goal_mocap = Vec::new();
        let mocapid = model.body_mocapid();
        for i in 0..MAX_STICKS {
            let Some(j) = model.name_to_id(MjtObjBase::mjOBJ_JOINT, &format!("stick{i}_joint")) else {
                break;
            };
            stick_qpos.push(qposadr[j] as usize);
            stick_dof.push(dofadr[j] as usize);
        }
        let mut cables = Vec::new();
        for i in 0..MAX_STICKS {
            match CableIds::find(model, &wire_prefix(i)) {
                Some(ids) => cables.push(ids?),
                None => break,
            }
        }
        for i in 0..stick_qpos.len().max(cables.len()) {
            let g = id(MjtObjBase::mjOBJ_BODY, "body", &mjcf::goal_body(i))?;
            goal_mocap.push(mocapid[g] as usize);
        }
        Ok(Self {
            grip_site: id(MjtObjBase::mjOBJ_SITE, "site", "grip_site")?,
            hand_body: id(MjtObjBase::mjOBJ_BODY, "body", "right_hand")?,
            eef_body: id(MjtObjBase::mjOBJ_BODY, "body", "eef")?,
            arm_qpos,
            arm_dof,
            finger_qpos,
            finger_dof,
            stick_qpos,
            stick_dof,
            goal_mocap,
            cables,
            finger_ctrl_range: {
                let r = model.actuator_ctrlrange();
                let a = |name: &str| id(MjtObjBase::mjOBJ_ACTUATOR, "actuator", name);
                [r[a("gripper_finger_joint1")?], r[a("gripper_finger_joint2")?]]
            },
        })
    }
}

/// The simulated Panda + sticks with its controllers. `Send`, so a `VecEnv` can own many.
pub struct Physics {
    data: MjData<Arc<MjModel>>,
    ids: Ids,
    osc: OscPose,
    gripper: GripperCommand,
    /// Scratch: 3×nv linear and angular Jacobians, nv×nv mass matrix.
    jacp: Vec<f64>,
    jacr: Vec<f64>,
    mfull: Vec<f64>,
}

impl Physics {
    /// Physics over a compiled scene (see [`compile_scene`]); the arm starts at [`HOME_QPOS`].
    pub fn new(model: SharedModel) -> Result<Self, SimError> {
        let ids = Ids::lookup(&model)?;
        let nv = model.ffi().nv as usize;
        let data = MjData::new(model);
        let mut p = Self {
            data,
            ids,
            osc: OscPose::new(OscConfig::default(), HOME_QPOS),
            gripper: GripperCommand::default(),
            jacp: vec![0.0; 3 * nv],
            jacr: vec![0.0; 3 * nv],
            mfull: vec![0.0; nv * nv],
        };
        p.reset(HOME_QPOS, &[], &[]);
        Ok(p)
    }

    /// Number of sticks in the scene.
    pub fn sticks(&self) -> usize {
        self.ids.stick_qpos.len()
    }

    /// The compiled model.
    pub fn model(&self) -> &MjModel {
        self.data.model()
    }

    /// The simulation data, read-only (body poses of objects the physics layer does not name,
    /// such as cable segments).
    pub fn data(&self) -> &MjData<Arc<MjModel>> {
        &self.data
    }

    /// The simulation data, mutable (the renderer's scene update, the stage timers).
    pub(crate) fn data_mut(&mut self) -> &mut MjData<Arc<MjModel>> {
        &mut self.data
    }

    /// Resets to arm posture `arm_q`, fingers at their reset opening, zero velocities, the given
    /// stick poses and goal marker poses (missing entries stay parked off the table), then runs
    /// `mj_forward`. The controller's goal and the gripper command are reset too.
    pub fn reset(&mut self, arm_q: [f64; ARM_DOF], sticks: &[Pose], goals: &[Pose]) {
        self.data.reset();
        let ids = &self.ids;
        {
            let qpos = self.data.qpos_mut();
            for i in 0..ARM_DOF {
                qpos[ids.arm_qpos[i]] = arm_q[i];
            }
            for i in 0..2 {
                qpos[ids.finger_qpos[i]] = FINGER_INIT_QPOS[i];
            }
            for (pose, &adr) in sticks.iter().zip(&ids.stick_qpos) {
                qpos[adr..adr + 3].copy_from_slice(&pose.pos);
                qpos[adr + 3..adr + 7].copy_from_slice(&pose.quat);
            }
        }
        for (pose, &m) in goals.iter().zip(&ids.goal_mocap) {
            self.data.mocap_pos_mut()[m] = pose.pos;
            self.data.mocap_quat_mut()[m] = pose.quat;
        }
        self.osc.set_home(HOME_QPOS);
        self.osc.clear_goal();
        self.gripper = GripperCommand::default();
        self.data.forward();
    }

    /// One control step: `arm` = `[dx, dy, dz, droll, dpitch, dyaw]` in [−1, 1] (clipped),
    /// `grip` = gripper command (+1 closes). Runs [`SUBSTEPS`] physics steps.
    pub fn control_step(&mut self, arm: &[f64; 6], grip: f64) -> Result<(), Divergence> {
        self.gripper.apply(grip);
        let finger_ctrl = self.gripper.ctrl_in(self.ids.finger_ctrl_range);
        for sub in 0..SUBSTEPS {
            self.data.step1();
            let state = self.arm_state();
            if sub == 0 {
                self.osc.set_delta_goal(arm, &state);
            }
            let tau = self.osc.torques(&state);
            let ctrl = self.data.ctrl_mut();
            ctrl[..ARM_DOF].copy_from_slice(&tau);
            ctrl[ARM_DOF..ARM_DOF + 2].copy_from_slice(&finger_ctrl);
            self.data.step2();
        }
        self.check_divergence()
    }

    /// Reads the controller inputs from the current data (after `mj_step1` or `mj_forward`).
    fn arm_state(&mut self) -> ArmState {
        let nv = self.jacp.len() / 3;
        let site = self.ids.grip_site;
        // SAFETY: the buffers hold 3·nv and nv·nv values as MuJoCo requires, and the model and
        // data pointers come from the live `MjData`.
        unsafe {
            let m = self.data.model().ffi() as *const _;
            let d = self.data.ffi() as *const _;
            mj_jacSite(m, d, self.jacp.as_mut_ptr(), self.jacr.as_mut_ptr(), site as i32);
            mj_fullM(m, d, self.mfull.as_mut_ptr());
        }
        let dof = self.ids.arm_dof;
        let mut jac = Jacobian::zeros();
        let mut mass = JointMat::zeros();
        for (c, &dc) in dof.iter().enumerate() {
            for r in 0..3 {
                jac[(r, c)] = self.jacp[r * nv + dc];
                jac[(r + 3, c)] = self.jacr[r * nv + dc];
            }
            for (r, &dr) in dof.iter().enumerate() {
                mass[(r, c)] = self.mfull[dr * nv + dc];
            }
        }
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        let bias = self.data.qfrc_bias();
        let q = JointVec::from_fn(|i, _| qpos[self.ids.arm_qpos[i]]);
        let qd = JointVec::from_fn(|i, _| qvel[dof[i]]);
        let bias = JointVec::from_fn(|i, _| bias[dof[i]]);
        let sp = self.data.site_xpos()[site];
        let sm = self.data.site_xmat()[site];
        ArmState { q, qd, mass, jac, bias, site_pos: Vector3::from(sp), site_rot: mat_from_row_major(&sm) }
    }

    fn check_divergence(&self) -> Result<(), Divergence> {
        let finite = self.data.qpos().iter().chain(self.data.qvel()).all(|v| v.is_finite());
        let reason = if !finite {
            Some("non-finite qpos/qvel".to_string())
        } else {
            self.data
                .warning()
                .iter()
                .enumerate()
                .find(|(_, w)| w.number > 0)
                .map(|(i, w)| format!("MuJoCo warning {} (x{})", warning_name(i), w.number))
        };
        match reason {
            Some(reason) => Err(Divergence { time: self.data.time(), reason }),
            None => Ok(()),
        }
    }

    /// Simulation time (s).
    pub fn time(&self) -> f64 {
        self.data.time()
    }

    /// Grip-site (end-effector) position (m, world).
    pub fn eef_pos(&self) -> [f64; 3] {
        self.data.site_xpos()[self.ids.grip_site]
    }

    /// Grip-site orientation as a quaternion `[w, x, y, z]`. Taken from the site's body (the
    /// site has no offset rotation), whose quaternion MuJoCo composes along the kinematic chain,
    /// so it does not flip sign the way a matrix-to-quaternion conversion can.
    pub fn eef_site_quat(&self) -> [f64; 4] {
        self.data.xquat()[self.ids.eef_body]
    }

    /// Grip-site orientation as a row-major 3×3 matrix.
    pub fn eef_site_mat(&self) -> [f64; 9] {
        self.data.site_xmat()[self.ids.grip_site]
    }

    /// Hand body orientation `[w, x, y, z]` (robosuite's `eef_quat`).
    pub fn hand_quat(&self) -> [f64; 4] {
        self.data.xquat()[self.ids.hand_body]
    }

    /// Arm joint positions, velocities and accelerations.
    pub fn arm_joints(&self) -> ([f64; ARM_DOF], [f64; ARM_DOF], [f64; ARM_DOF]) {
        let (qpos, qvel, qacc) = (self.data.qpos(), self.data.qvel(), self.data.qacc());
        let q = std::array::from_fn(|i| qpos[self.ids.arm_qpos[i]]);
        let qd = std::array::from_fn(|i| qvel[self.ids.arm_dof[i]]);
        let qdd = std::array::from_fn(|i| qacc[self.ids.arm_dof[i]]);
        (q, qd, qdd)
    }

    /// Finger joint positions (m) and velocities (m/s).
    pub fn fingers(&self) -> ([f64; 2], [f64; 2]) {
        let (qpos, qvel) = (self.data.qpos(), self.data.qvel());
        let q = std::array::from_fn(|i| qpos[self.ids.finger_qpos[i]]);
        let qd = std::array::from_fn(|i| qvel[self.ids.finger_dof[i]]);
        (q, qd)
    }

    /// Opening between the fingers (m): finger 1 position minus finger 2 position.
    pub fn gripper_width(&self) -> f64 {
        let (q, _) = self.fingers();
        q[0] - q[1]
    }

    /// Pose of stick `i`.
    pub fn stick_pose(&self, i: usize) -> Pose {
        let a = self.ids.stick_qpos[i];
        let qpos = self.data.qpos();
        Pose {
            pos: [qpos[a], qpos[a + 1], qpos[a + 2]],
            quat: [qpos[a + 3], qpos[a + 4], qpos[a + 5], qpos[a + 6]],
        }
    }

    /// Linear speed of stick `i` (m/s).
    pub fn stick_speed(&self, i: usize) -> f64 {
        let a = self.ids.stick_dof[i];
        let v = &self.data.qvel()[a..a + 3];
        (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
    }

    /// Goal marker pose of stick `i`.
    pub fn goal_pose(&self, i: usize) -> Pose {
        let m = self.ids.goal_mocap[i];
        Pose { pos: self.data.mocap_pos()[m], quat: self.data.mocap_quat()[m] }
    }

    /// Number of cables in the scene.
    pub fn cables(&self) -> usize {
        self.ids.cables.len()
    }

    /// Handles of cable `i`.
    pub fn cable(&self, i: usize) -> &CableIds {
        &self.ids.cables[i]
    }

    /// Cable `i` as `segments + 1` points from the clamp to the free tip (m).
    pub fn cable_polyline(&self, i: usize) -> Vec<[f64; 3]> {
        self.ids.cables[i].polyline(&self.data)
    }

    /// Largest joint angular speed of cable `i` (rad/s): 0 when the wire is at rest (its first
    /// segment is fixed to the clamp, so every motion shows in its joints).
    pub fn cable_joint_speed(&self, i: usize) -> f64 {
        let qvel = self.data.qvel();
        self.ids.cables[i]
            .joint_dof()
            .iter()
            .map(|&adr| (qvel[adr].powi(2) + qvel[adr + 1].powi(2) + qvel[adr + 2].powi(2)).sqrt())
            .fold(0.0, f64::max)
    }

    /// Sets the ball-joint rotations of cable `i` (`[w, x, y, z]` per joint, from the clamp
    /// outwards; missing entries keep their value), zeroes its velocities and runs `mj_forward`.
    pub fn set_cable_joints(&mut self, i: usize, quats: &[[f64; 4]]) {
        let ids = &self.ids.cables[i];
        {
            let qpos = self.data.qpos_mut();
            for (q, &adr) in quats.iter().zip(ids.joint_qpos()) {
                qpos[adr..adr + 4].copy_from_slice(q);
            }
        }
        let qvel = self.data.qvel_mut();
        for &adr in ids.joint_dof() {
            qvel[adr..adr + 3].fill(0.0);
        }
        self.data.forward();
    }

    /// Deepest penetration between any two geoms in the current contacts (m, ≥ 0).
    pub fn max_penetration(&self) -> f64 {
        self.data.contact().iter().map(|c| -c.dist).fold(0.0, f64::max)
    }

    /// Length of [`Physics::state`]'s vector.
    pub fn state_len(&self) -> usize {
        self.model().state_size(STATE_SPEC) + 2
    }

    /// Full state for exact replay: MuJoCo's `mjSTATE_INTEGRATION` followed by the gripper's two
    /// normalised targets (the only controller state that persists between control steps).
    pub fn state(&self) -> Vec<f64> {
        let mut s = self.data.state(STATE_SPEC).into_vec();
        s.extend_from_slice(&self.gripper.targets());
        s
    }

    /// Recomputes what derives from the state (kinematics, accelerations) with `mj_forward`, as
    /// [`Physics::set_state`] ends: after it, observations read the same as after a restore of
    /// this state (after a step, MuJoCo's accelerations belong to the step's last substep).
    pub fn forward(&mut self) {
        self.data.forward();
    }

    /// Restores a vector from [`Physics::state`] and recomputes derived quantities.
    pub fn set_state(&mut self, state: &[f64]) -> Result<(), SimError> {
        let n = self.state_len();
        if state.len() != n {
            return Err(SimError::StateLength { expected: n, got: state.len() });
        }
        self.data.set_state(&state[..n - 2], STATE_SPEC).map_err(|e| SimError::State(e.to_string()))?;
        self.gripper = GripperCommand::from_targets([state[n - 2], state[n - 1]]);
        self.osc.clear_goal();
        self.data.forward();
        Ok(())
    }
}

fn warning_name(i: usize) -> &'static str {
    const NAMES: [&str; 8] =
        ["INERTIA", "CONTACTFULL", "CNSTRFULL", "VGEOMFULL", "BADQPOS", "BADQVEL", "BADQACC", "BADCTRL"];
    NAMES.get(i).copied().unwrap_or("UNKNOWN")
}
