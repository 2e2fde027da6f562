//! `WireSortEnv`: the single-environment API (`reset(seed)`, `step(&Action)`).

use wiresort_sim::{Physics, Pose, SharedModel};

use crate::cable_config::TaskKind;
use crate::cable_layout::{CableLayout, SETTLE_ATTEMPTS, sample_layout, settled_clear};
use crate::cable_task::{WireState, separated};
use crate::config::EnvConfig;
use crate::error::EnvError;
use crate::obs::{ACTION_DIM, ACTION_NAMES, ObsLayout};
use crate::reset::sample_placement;
use crate::task::{self, PlacementError};

/// A wire whose end lies this fraction of its free length from the clamp is called taut.
pub const TAUT_FRACTION: f64 = 0.97;

/// One 7-D OSC_POSE action `[dx, dy, dz, droll, dpitch, dyaw, grip]`. Values outside [−1, 1]
/// are clipped by the controller (like robosuite); non-finite values are rejected by `step`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Action(pub [f32; ACTION_DIM]);

impl Action {
    /// The zero action (hold pose, leave the gripper target where it is).
    pub const ZERO: Action = Action([0.0; ACTION_DIM]);

    /// An action from a slice of exactly 7 values.
    pub fn from_slice(v: &[f32]) -> Result<Self, EnvError> {
        let a: [f32; ACTION_DIM] = v.try_into().map_err(|_| EnvError::ActionLength { got: v.len() })?;
        Ok(Self(a))
    }

    /// Refuses NaN and infinite values, naming the first offending component.
    pub fn check_finite(&self) -> Result<(), EnvError> {
        match self.0.iter().position(|v| !v.is_finite()) {
            Some(index) => {
                Err(EnvError::ActionNotFinite { index, name: ACTION_NAMES[index], value: self.0[index] })
            }
            None => Ok(()),
        }
    }
}

/// Diagnostics of one step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepInfo {
    /// Control steps taken in this episode (1 after the first step).
    pub step: usize,
    /// Position and yaw error of every stick.
    pub placement_errors: Vec<PlacementError>,
    /// Which sticks are within tolerance.
    pub placed: Vec<bool>,
    /// Set when the physics diverged: the episode is truncated, and the returned observation is
    /// the last valid one.
    pub divergence: Option<String>,
    /// Wires pulled taut after the step: the end lies at least [`TAUT_FRACTION`] of the free
    /// length from the clamp (the wire is inextensible; a hand that pulls on pulls it out of the
    /// fingers). Empty for sticks.
    pub taut: Vec<usize>,
}

/// Result of one step.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Observation after the step (`obs_dim()` values).
    pub obs: Vec<f32>,
    /// Reward of the step.
    pub reward: f64,
    /// The episode ended because the task was solved (with `terminate_on_success`).
    pub terminated: bool,
    /// The episode ended for another reason: horizon reached, or physics divergence.
    pub truncated: bool,
    /// Every stick is placed after this step.
    pub success: bool,
    /// Diagnostics.
    pub info: StepInfo,
}

impl Step {
    /// Whether the episode is over.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// Privileged simulator state for scripted experts; never part of the observation contract.
#[derive(Debug, Clone, PartialEq)]
pub struct PrivilegedState {
    /// Grip-site position (m).
    pub eef_pos: [f64; 3],
    /// Grip-site orientation `[w, x, y, z]`.
    pub eef_quat: [f64; 4],
    /// Grip-site orientation, row-major 3×3.
    pub eef_mat: [f64; 9],
    /// Finger opening (m).
    pub gripper_width: f64,
    /// Stick poses.
    pub sticks: Vec<Pose>,
    /// Linear speed of each stick (m/s).
    pub stick_speeds: Vec<f64>,
    /// Goal poses.
    pub goals: Vec<Pose>,
    /// Goal yaw (rad).
    pub goal_yaw: f64,
    /// The wires (wire task; empty for sticks).
    pub wires: Vec<WireState>,
}

/// The wire-sorting task over one MuJoCo simulation.
pub struct WireSortEnv {
    config: EnvConfig,
    physics: Physics,
    layout: ObsLayout,
    t: usize,
    /// False before the first reset and after the episode ended.
    running: bool,
    last_obs: Vec<f32>,
}

impl WireSortEnv {
    /// Validates `config` and compiles its scene.
    pub fn new(config: EnvConfig) -> Result<Self, EnvError> {
        config.validate()?;
        let model = config.compile_model()?;
        Self::with_model(config, model)
    }

    /// An environment over an already compiled scene (shared between the envs of a `VecEnv`).
    pub fn with_model(config: EnvConfig, model: SharedModel) -> Result<Self, EnvError> {
        config.validate()?;
        let physics = Physics::new(model)?;
        let (have, kind) = match config.task {
            TaskKind::Sticks => (physics.sticks(), "sticks"),
            TaskKind::Cables => (physics.cables(), "wires"),
        };
        if have != config.objects {
            return Err(EnvError::Config(crate::error::ConfigError::Invalid {
                field: "sticks".into(),
                reason: format!("{} but the model has {have} {kind}", config.objects),
            }));
        }
        let layout = ObsLayout::for_config(&config);
        let last_obs = vec![0.0; layout.dim()];
        Ok(Self { config, physics, layout, t: 0, running: false, last_obs })
    }

    /// The configuration.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// Observation dimension (`50 + 10·N` for sticks, `50 + (3·K + 13)·N` for wires).
    pub fn obs_dim(&self) -> usize {
        self.layout.dim()
    }

    /// Action dimension (7).
    pub fn action_dim(&self) -> usize {
        ACTION_DIM
    }

    /// The observation index map.
    pub fn obs_index_map(&self) -> &ObsLayout {
        &self.layout
    }

    /// Starts an episode; the reset is a pure function of (config, `seed`).
    pub fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        match self.config.task {
            TaskKind::Sticks => {
                let p = sample_placement(&self.config, seed)?;
                self.physics.reset(p.arm_q, &p.sticks, &p.goals);
            }
            TaskKind::Cables => self.reset_wires(seed)?,
        }
        self.t = 0;
        self.running = true;
        self.last_obs = self.observation();
        Ok(self.last_obs.clone())
    }

    /// Lays the wires out for reset `seed` and lets them settle under gravity with the arm
    /// holding still; a layout that diverges, penetrates or keeps moving is an error naming the
    /// cable settings (they make the simulation unstable).
    fn reset_wires(&mut self, seed: u64) -> Result<(), EnvError> {
        for attempt in 0..SETTLE_ATTEMPTS as u64 {
            let layout = sample_layout(&self.config, seed, attempt)?;
            self.settle_layout(seed, &layout)?;
            let wires = self.wires();
            let lines: Vec<_> = wires.iter().map(|w| w.polyline.clone()).collect();
            let grasps: Vec<_> = wires.iter().map(|w| w.grasp).collect();
            if settled_clear(&lines, &grasps) {
                // The episode starts from the state's own forward pass, as a restored one does.
                self.physics.forward();
                return Ok(());
            }
        }
        Err(EnvError::Placement { seed, tries: SETTLE_ATTEMPTS })
    }

    /// Sets `layout`, lets it settle and checks that it came to rest without diverging or
    /// penetrating (an error naming `cables` otherwise).
    fn settle_layout(&mut self, seed: u64, layout: &CableLayout) -> Result<(), EnvError> {
        let c = self.config.cable_task();
        self.physics.reset(layout.arm_q, &[], &layout.slots);
        for (i, q) in layout.joints.iter().enumerate() {
            self.physics.set_cable_joints(i, q);
        }
        let unstable = |reason: String| {
            EnvError::Config(crate::error::ConfigError::Invalid {
                field: "cables".into(),
                reason: format!(
                    "reset seed {seed}: the wire layout did not settle ({reason}); the material, segments, damping or armature make the simulation unstable"
                ),
            })
        };
        for _ in 0..c.settle_steps {
            self.physics.control_step(&[0.0; 6], 0.0).map_err(|d| unstable(d.to_string()))?;
        }
        let depth = self.physics.max_penetration();
        if depth > 2.0 * c.material.radius {
            return Err(unstable(format!("contacts penetrate {:.1} mm", 1e3 * depth)));
        }
        let speed = (0..self.config.objects).map(|i| self.physics.cable_joint_speed(i)).fold(0.0, f64::max);
        if speed.is_nan() || speed >= 5.0 {
            return Err(unstable(format!("a wire still turns at {speed:.1} rad/s")));
        }
        Ok(())
    }

    /// Advances one control step (25 physics substeps).
    pub fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        if !self.running {
            return Err(EnvError::EpisodeOver);
        }
        action.check_finite()?;
        let a = action.0.map(f64::from);
        let result = self.physics.control_step(&[a[0], a[1], a[2], a[3], a[4], a[5]], a[6]);
        self.t += 1;
        // The wires are read once per step: errors, separation and the observation share them.
        let wires = self.wires();
        let (errors, placed) = self.placement_errors(&wires);
        let (mut reward, mut success) = task::reward(&errors, &self.config);
        if success && self.config.task == TaskKind::Cables {
            success = separated(&wires, self.config.cable_task().separation_length);
            if !success {
                reward -= self.config.success_bonus;
            }
        }
        let divergence = result.err().map(|d| d.to_string() + &self.taut_wires());
        let taut = if divergence.is_some() || wires.is_empty() {
            Vec::new()
        } else {
            let length = self.config.cable_task().length;
            (0..wires.len()).filter(|&i| wires[i].chord() >= TAUT_FRACTION * length).collect()
        };
        let obs = if divergence.is_some() {
            reward = 0.0;
            success = false;
            self.last_obs.clone()
        } else {
            self.observation_with(&wires)
        };
        let terminated = success && self.config.terminate_on_success;
        let truncated = !terminated && (self.t >= self.config.horizon || divergence.is_some());
        if terminated || truncated {
            self.running = false;
        }
        self.last_obs.clone_from(&obs);
        Ok(Step {
            obs,
            reward,
            terminated,
            truncated,
            success,
            info: StepInfo { step: self.t, placement_errors: errors, placed, divergence, taut },
        })
    }

    /// The wires' state (empty for the stick task).
    pub fn wires(&self) -> Vec<WireState> {
        match self.config.task {
            TaskKind::Sticks => Vec::new(),
            TaskKind::Cables => {
                let c = self.config.cable_task();
                (0..self.config.objects).map(|i| WireState::read(&self.physics, i, &c)).collect()
            }
        }
    }

    /// For a divergence diagnostic: the wires that were pulled (nearly) taut before the step,
    /// from the last observation (end position against where the wire leaves the clamp). An
    /// inextensible wire pulled straight makes the hand and the wire's constraints fight.
    fn taut_wires(&self) -> String {
        if self.config.task != TaskKind::Cables {
            return String::new();
        }
        let c = self.config.cable_task();
        let scene = c.scene(self.config.objects);
        let mut out = String::new();
        for i in 0..self.config.objects {
            let Some(r) = self.layout.range(&format!("wire{i}_end_pos")) else { continue };
            let (end, exit) = (&self.last_obs[r], scene.exit(i).offset);
            let d = (0..3).map(|j| (f64::from(end[j]) - exit[j]).powi(2)).sum::<f64>().sqrt();
            if d > TAUT_FRACTION * c.length {
                out += &format!(
                    "; wire {i} was pulled taut (its end {:.1} cm from the clamp, free length {:.1} cm)",
                    100.0 * d,
                    100.0 * c.length
                );
            }
        }
        out
    }

    /// Every object's error to its goal, and whether it counts as placed (`wires`: the wires'
    /// state, empty for sticks).
    fn placement_errors(&self, wires: &[WireState]) -> (Vec<PlacementError>, Vec<bool>) {
        let errors: Vec<PlacementError> = match self.config.task {
            TaskKind::Sticks => (0..self.config.objects)
                .map(|i| {
                    let goal = self.physics.goal_pose(i);
                    task::stick_error(&self.physics.stick_pose(i), &goal.pos, self.config.goal_yaw)
                })
                .collect(),
            TaskKind::Cables => wires.iter().map(WireState::error).collect(),
        };
        let placed = errors.iter().map(|e| task::placed(e, &self.config)).collect();
        (errors, placed)
    }

    /// The current observation (layout in [`crate::obs`]).
    pub fn observation(&self) -> Vec<f32> {
        self.observation_with(&self.wires())
    }

    /// The observation given the wires' current state (empty for sticks).
    fn observation_with(&self, wires: &[WireState]) -> Vec<f32> {
        let p = &self.physics;
        let mut o: Vec<f64> = Vec::with_capacity(self.layout.dim());
        let (q, qd, qdd) = p.arm_joints();
        o.extend_from_slice(&q);
        o.extend(q.iter().map(|v| v.cos()));
        o.extend(q.iter().map(|v| v.sin()));
        o.extend_from_slice(&qd);
        o.extend_from_slice(&qdd);
        o.extend_from_slice(&p.eef_pos());
        o.extend_from_slice(&p.hand_quat());
        o.extend_from_slice(&p.eef_site_quat());
        let (fq, fqd) = p.fingers();
        o.extend_from_slice(&fq);
        o.extend_from_slice(&fqd);
        match self.config.task {
            TaskKind::Sticks => {
                for i in 0..self.config.objects {
                    let s = p.stick_pose(i);
                    o.extend_from_slice(&s.pos);
                    o.extend_from_slice(&s.quat);
                    o.extend_from_slice(&p.goal_pose(i).pos);
                }
            }
            TaskKind::Cables => {
                let k = self.config.cable_task().keypoints;
                for w in wires {
                    o.extend(w.keypoints(k).into_iter().flatten());
                    o.extend_from_slice(&w.tip);
                    o.extend_from_slice(&w.tip_dir);
                    o.extend_from_slice(&w.slot.pos);
                    o.extend_from_slice(&w.slot_dir());
                    o.push(if task::placed(&w.error(), &self.config) { 1.0 } else { 0.0 });
                }
            }
        }
        debug_assert_eq!(o.len(), self.layout.dim());
        o.into_iter().map(|v| v as f32).collect()
    }

    /// Privileged state for scripted experts (the oracle).
    pub fn privileged(&self) -> PrivilegedState {
        let p = &self.physics;
        let n = if self.config.task == TaskKind::Sticks { self.config.objects } else { 0 };
        let goals = (0..self.config.objects).map(|i| p.goal_pose(i)).collect();
        PrivilegedState {
            eef_pos: p.eef_pos(),
            eef_quat: p.eef_site_quat(),
            eef_mat: p.eef_site_mat(),
            gripper_width: p.gripper_width(),
            sticks: (0..n).map(|i| p.stick_pose(i)).collect(),
            stick_speeds: (0..n).map(|i| p.stick_speed(i)).collect(),
            goals,
            goal_yaw: self.config.goal_heading(),
            wires: self.wires(),
        }
    }

    /// Control steps taken in the current episode.
    pub fn elapsed(&self) -> usize {
        self.t
    }

    /// The simulation state vector for exact replay (see [`Physics::state`]).
    pub fn sim_state(&self) -> Vec<f64> {
        self.physics.state()
    }

    /// Starts an episode from a state saved with [`WireSortEnv::sim_state`] (exact replay);
    /// the episode's step counter restarts at 0.
    pub fn restore(&mut self, state: &[f64]) -> Result<Vec<f32>, EnvError> {
        self.physics.set_state(state)?;
        self.t = 0;
        self.running = true;
        self.last_obs = self.observation();
        Ok(self.last_obs.clone())
    }

    /// The physics (read-only), e.g. for rendering.
    pub fn physics(&self) -> &Physics {
        &self.physics
    }

    /// Mutable physics, for offscreen renderers (which update their scene from MuJoCo's data):
    /// changing the state through it outside [`WireSortEnv::step`] breaks the episode's
    /// determinism.
    pub fn physics_mut(&mut self) -> &mut Physics {
        &mut self.physics
    }

    /// Applies `actions` from reset `seed` and returns the observations: row 0 after reset, row k
    /// after action k−1. Stops early if the episode ends.
    pub fn rollout(&mut self, seed: u64, actions: &[Action]) -> Result<Vec<Vec<f32>>, EnvError> {
        let mut out = vec![self.reset(seed)?];
        for a in actions {
            let s = self.step(a)?;
            let done = s.done();
            out.push(s.obs);
            if done {
                break;
            }
        }
        Ok(out)
    }
}
