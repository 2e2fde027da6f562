//! The task scene as MJCF text, generated from code.
//!
//! Arm kinematics, inertias, joint properties, actuators and the grip-site offset are the values of
//! robosuite 1.5.2's Panda + PandaGripper as compiled into its `Lift` task (read off the compiled
//! model with `mujoco.mj_saveLastXML`; see `docs/model.md`). Two deliberate simplifications:
//! - arm links carry visual capsules only (no collision): only hand, fingers, pads, sticks and
//!   table collide, which removes mesh collision cost;
//! - the hand and finger collision meshes are replaced by boxes fitted to the meshes' bounding
//!   boxes (the finger boxes stop 3 mm short of the pads, so the pads do the gripping).
//!
//! Sticks use `condim = 6`: torsional friction keeps a held stick from spinning between the pads
//! and rolling friction stops a stick that was knocked from rolling across the whole table.
//!
//! Body/joint/site names keep robosuite's names without the `robot0_`/`gripper0_right_` prefixes.

use std::fmt::Write;

/// Stick geometry: a capsule whose total tip-to-tip length is [`STICK_LENGTH`].
pub const STICK_LENGTH: f64 = 0.20;
/// Stick radius (m).
pub const STICK_RADIUS: f64 = 0.0075;
/// Height of the table top (m).
pub const TABLE_TOP_Z: f64 = 0.8;
/// Half extent of the square table top in x and y (m).
pub const TABLE_HALF: f64 = 0.4;
/// World position of the Panda base (m).
pub const ROBOT_BASE: [f64; 3] = [-0.56, 0.0, 0.912];
/// Largest supported number of sticks.
pub const MAX_STICKS: usize = 8;

/// RGBA colours of the sticks: stick 0 blue, stick 1 red, then distinct hues.
pub const STICK_COLOURS: [[f32; 3]; MAX_STICKS] = [
    [0.12, 0.35, 0.85],
    [0.85, 0.15, 0.15],
    [0.15, 0.70, 0.25],
    [0.90, 0.70, 0.10],
    [0.60, 0.25, 0.75],
    [0.10, 0.75, 0.75],
    [0.95, 0.45, 0.10],
    [0.45, 0.45, 0.45],
];

/// What varies between scene variants.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SceneSpec {
    /// Number of sticks, 1..=[`MAX_STICKS`].
    pub sticks: usize,
}

/// How far past fully closed (m) the finger servos of the wire scene aim. robosuite's Panda
/// servo (kp 1000) aims at 0 when closed, so on a 2.75 mm wire it squeezes with only
/// `kp·q` ≈ 1.4 N per finger; aiming 8 mm past closed squeezes with about 9 N, a gentle grasp
/// for a real Franka Hand (70 N continuous), and the wire stays between the pads while carried.
pub const WIRE_SQUEEZE: f64 = 0.008;

/// Collision shape of the fingers below the pads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fingertips {
    /// Boxes fitted to the finger meshes' bounding boxes: they reach 9.3 mm below the grip site,
    /// 4.9 mm further than the pads (the stick task, whose 15 mm sticks stand taller than that).
    BoundingBox,
    /// Boxes that end where the pads end, 4.4 mm below the grip site, as on the real fingertip
    /// whose rubber pad covers its lower end: with bounding boxes a wire lying on the table
    /// cannot be reached by the pads (the wire task, whose servos also squeeze past closed by
    /// [`WIRE_SQUEEZE`]).
    PadLevel,
}

/// Name of stick `i`'s body (its free joint is `stick{i}_joint`, its geom `stick{i}`).
pub fn stick_body(i: usize) -> String {
    format!("stick{i}")
}

/// Name of the mocap body that shows stick `i`'s goal (visual only, never collides).
pub fn goal_body(i: usize) -> String {
    format!("goal{i}")
}

/// Returns the MJCF document for `spec`.
pub fn scene_xml(spec: SceneSpec) -> String {
    let mut x = String::with_capacity(4 * 1024);
    for i in 0..spec.sticks {
        let [r, g, b] = STICK_COLOURS[i % MAX_STICKS];
        let half = STICK_LENGTH / 2.0 - STICK_RADIUS;
        // Sticks start parked off the table in a row; reset places them.
        let park_y = -1.0 - 0.05 * i as f64;
        let _ = write!(
            x,
            r#"
    <body name="{stick}" pos="0 {park_y} {z}">
      <freejoint name="{stick}_joint"/>
      <geom name="{stick}" type="capsule" size="{STICK_RADIUS} {half}" euler="0 1.5707963267948966 0"
            density="1000" rgba="{r} {g} {b} 1" condim="6" friction="1 0.005 0.0001"/>
    </body>
    <body name="{goal}" mocap="true" pos="0 {park_y} 0">
      <geom name="{goal}" type="capsule" size="{STICK_RADIUS} {half}" euler="0 1.5707963267948966 0"
            contype="0" conaffinity="0" group="2" rgba="{r} {g} {b} 0.3"/>
    </body>"#,
            stick = stick_body(i),
            goal = goal_body(i),
            z = TABLE_TOP_Z + STICK_RADIUS,
        );
    }
    compose(Fingertips::BoundingBox, &x, "")
}

/// The MJCF document of table, arm and gripper with `fingertips`, `bodies` (MJCF elements)
/// appended to the world body and `extension` (an `<extension>` element or nothing) declared.
pub fn compose(fingertips: Fingertips, bodies: &str, extension: &str) -> String {
    let mut x = String::with_capacity(16 * 1024 + bodies.len());
    x.push_str(HEADER);
    x.push_str(ARM_HEAD);
    for finger in 1..=2 {
        push_finger(&mut x, finger, fingertips);
    }
    x.push_str(ARM_TAIL);
    x.push_str(bodies);
    match fingertips {
        Fingertips::BoundingBox => x.push_str(FOOTER),
        Fingertips::PadLevel => x.push_str(
            &FOOTER
                .replace(
                    r#"ctrlrange="0 0.04" forcerange"#,
                    &format!(r#"ctrlrange="-{WIRE_SQUEEZE} 0.04" forcerange"#),
                )
                .replace(
                    r#"ctrlrange="-0.04 0" forcerange"#,
                    &format!(r#"ctrlrange="-0.04 {WIRE_SQUEEZE}" forcerange"#),
                ),
        ),
    }
    if fingertips == Fingertips::PadLevel {
        // Dense constraint Jacobians: with ~90 dofs MuJoCo would pick sparse ones, which the
        // cable scene bench measured 1.8–2.9× slower for two wires.
        x = x.replacen(r#"tolerance="1e-8""#, r#"tolerance="1e-8" jacobian="dense""#, 1);
    }
    if !extension.is_empty() {
        x = x.replacen(
            "<mujoco model=\"wiresort\">",
            &format!("<mujoco model=\"wiresort\">\n  {extension}"),
            1,
        );
    }
    x
}

/// One finger: finger 1 (`leftfinger`) slides on [0, 0.04] along +y of its frame, finger 2
/// (`rightfinger`) mirrors it on [−0.04, 0].
fn push_finger(x: &mut String, finger: usize, tips: Fingertips) {
    let (body, range, s) =
        if finger == 1 { ("leftfinger", "0 0.04", 1.0) } else { ("rightfinger", "-0.04 0", -1.0) };
    // The box spans z ∈ [0.00013, end] of the finger frame; the pads end at 0.049.
    let end = match tips {
        Fingertips::BoundingBox => 0.05385,
        Fingertips::PadLevel => 0.049,
    };
    let (box_z, box_h) = ((end + 0.00013) / 2.0, (end - 0.00013) / 2.0);
    // robosuite's pads are soft (solref 0.01 0.5): MuJoCo scales a contact's stiffness with the
    // effective mass, so a wire segment of 0.35 g pinched with 9 N sinks its whole radius into
    // them and pivots out. The wire scene's pads are near-rigid (impedance 0.99–0.999 over
    // 0.5 mm, critically damped at the fastest safe time constant) and dominate the mix; their
    // condim 4 (torsional friction) applies to the pinch, while the wire's own contacts (table,
    // other wires) are condim 3, 25 % fewer constraint rows than 4.
    let pad_contact = match tips {
        Fingertips::BoundingBox => r#"solref="0.01 0.5""#,
        Fingertips::PadLevel => r#"solref="0.004 1" solimp="0.99 0.999 0.0005" solmix="1000" condim="4""#,
    };
    let _ = write!(
        x,
        r#"
                          <body name="{body}" pos="0 0 0.0524" quat="0.707107 0 0 0.707107">
                            <inertial pos="0 0 0.05" mass="0.1" diaginertia="0.01 0.01 0.005"/>
                            <joint name="finger_joint{finger}" type="slide" axis="0 1 0" range="{range}" armature="1" damping="100" frictionloss="1"/>
                            <geom name="finger{finger}_collision" type="box" pos="0 {box_y} {box_z:.5}" size="0.01049 0.0117 {box_h:.5}"
                                  contype="0" condim="4" rgba="0.5 0.5 0.5 1"/>
                            <body name="finger_joint{finger}_tip" pos="0 {tip_y} 0.056">
                              <inertial pos="0 0 0" quat="0 0 0 1" mass="0.01" diaginertia="0.01 0.01 0.01"/>
                              <geom name="finger{finger}_pad_collision" type="box" size="0.008 0.004 0.008" pos="0 {pad_y} -0.015"
                                    quat="0 0 0 1" friction="2 0.05 0.0001" {pad_contact} rgba="0.2 0.2 0.2 1"/>
                            </body>
                          </body>"#,
        box_y = s * 0.0147,
        tip_y = s * 0.0085,
        pad_y = -s * 0.005,
    );
}

const HEADER: &str = r#"<mujoco model="wiresort">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="Euler" solver="Newton" cone="elliptic" impratio="20"
          density="1.2" viscosity="2e-05" iterations="100" tolerance="1e-8"/>
  <visual>
    <map znear="0.001"/>
    <global offwidth="640" offheight="480"/>
  </visual>
  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" density="0"/>
    </default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.85 0.85 0.85" rgb2="0.75 0.75 0.75" width="512" height="512"/>
    <material name="floor" texture="grid" texrepeat="4 4"/>
  </asset>
  <worldbody>
    <light pos="1 1 1.5" dir="-0.19245 -0.19245 -0.96225" directional="true" castshadow="false"/>
    <light pos="0 0 3" dir="0 0 -1" directional="true" castshadow="false" diffuse="0.4 0.4 0.4"/>
    <camera name="frontview" pos="1.6 0 1.45" quat="0.560842 0.430646 0.430646 0.560842"/>
    <camera name="birdview" pos="-0.2 0 3" quat="0.707107 0 0 0.707107"/>
    <camera name="agentview" pos="0.5 0 1.35" quat="0.653098 0.271041 0.271041 0.653098"/>
    <geom name="floor" type="plane" size="3 3 0.125" material="floor"/>
    <body name="table" pos="0 0 0.775">
      <geom name="table_collision" type="box" size="0.4 0.4 0.025" friction="1 0.005 0.0001" rgba="0.9 0.9 0.88 1"/>
      <geom class="visual" type="cylinder" size="0.025 0.3875" pos="0.3 0.3 -0.3875" rgba="0.5 0.5 0.5 1"/>
      <geom class="visual" type="cylinder" size="0.025 0.3875" pos="-0.3 0.3 -0.3875" rgba="0.5 0.5 0.5 1"/>
      <geom class="visual" type="cylinder" size="0.025 0.3875" pos="-0.3 -0.3 -0.3875" rgba="0.5 0.5 0.5 1"/>
      <geom class="visual" type="cylinder" size="0.025 0.3875" pos="0.3 -0.3 -0.3875" rgba="0.5 0.5 0.5 1"/>
    </body>"#;

/// Panda arm and gripper up to the fingers (values of robosuite 1.5.2's compiled `Lift` model).
const ARM_HEAD: &str = r#"
    <body name="base" pos="-0.56 0 0.912">
      <geom class="visual" type="cylinder" size="0.18 0.31" pos="-0.02 0 -0.29" rgba="0.3 0.3 0.3 1"/>
      <body name="link0">
        <inertial pos="0 0 0.05" mass="4" diaginertia="0.4 0.4 0.4"/>
        <geom class="visual" type="cylinder" size="0.06 0.07" pos="0 0 0.07" rgba="0.95 0.95 0.95 1"/>
        <site name="right_center" pos="0 0 0" size="0.01" rgba="1 0.3 0.3 0"/>
        <body name="link1" pos="0 0 0.333">
          <inertial pos="0 0 -0.07" mass="3" diaginertia="0.3 0.3 0.3"/>
          <joint name="joint1" axis="0 0 1" range="-2.8973 2.8973" armature="5" damping="0.1" frictionloss="0.1"/>
          <geom class="visual" type="capsule" fromto="0 0 -0.19 0 0 0" size="0.06" rgba="0.95 0.95 0.95 1"/>
          <body name="link2" quat="0.707107 -0.707107 0 0">
            <inertial pos="0 -0.1 0" mass="3" diaginertia="0.3 0.3 0.3"/>
            <joint name="joint2" axis="0 0 1" range="-1.7628 1.7628" armature="2.5" damping="0.1" frictionloss="0.1"/>
            <geom class="visual" type="capsule" fromto="0 0 0 0 -0.25 0" size="0.06" rgba="0.95 0.95 0.95 1"/>
            <body name="link3" pos="0 -0.316 0" quat="0.707107 0.707107 0 0">
              <inertial pos="0.04 0 -0.05" mass="2" diaginertia="0.2 0.2 0.2"/>
              <joint name="joint3" axis="0 0 1" range="-2.8973 2.8973" armature="1.6666666666666667" damping="0.1" frictionloss="0.1"/>
              <geom class="visual" type="capsule" fromto="0 0 -0.1 0.0825 0 0" size="0.055" rgba="0.95 0.95 0.95 1"/>
              <body name="link4" pos="0.0825 0 0" quat="0.707107 0.707107 0 0">
                <inertial pos="-0.04 0.05 0" mass="2" diaginertia="0.2 0.2 0.2"/>
                <joint name="joint4" axis="0 0 1" range="-3.0718 -0.0698" armature="1.25" damping="0.1" frictionloss="0.1"/>
                <geom class="visual" type="capsule" fromto="0 0 0 -0.0825 0.1 0" size="0.055" rgba="0.2 0.2 0.2 1"/>
                <body name="link5" pos="-0.0825 0.384 0" quat="0.707107 -0.707107 0 0">
                  <inertial pos="0 0 -0.15" mass="2" diaginertia="0.2 0.2 0.2"/>
                  <joint name="joint5" axis="0 0 1" range="-2.8973 2.8973" armature="1" damping="0.1" frictionloss="0.1"/>
                  <geom class="visual" type="capsule" fromto="0 0.08 -0.26 0 0 0" size="0.05" rgba="0.95 0.95 0.95 1"/>
                  <body name="link6" quat="0.707107 0.707107 0 0">
                    <inertial pos="0.06 0 0" mass="1.5" diaginertia="0.1 0.1 0.1"/>
                    <joint name="joint6" axis="0 0 1" range="-0.0175 3.7525" armature="0.8333333333333334" damping="0.01" frictionloss="0.1"/>
                    <geom class="visual" type="capsule" fromto="0 0 0 0.088 0 0" size="0.05" rgba="0.95 0.95 0.95 1"/>
                    <body name="link7" pos="0.088 0 0" quat="0.707107 0.707107 0 0">
                      <inertial pos="0 0 0.08" mass="0.5" diaginertia="0.05 0.05 0.05"/>
                      <joint name="joint7" axis="0 0 1" range="-2.8973 2.8973" armature="0.7142857142857143" damping="0.01" frictionloss="0.1"/>
                      <geom class="visual" type="cylinder" fromto="0 0 0 0 0 0.1" size="0.045" rgba="0.2 0.2 0.2 1"/>
                      <body name="right_hand" pos="0 0 0.1065" quat="0.923785 0 0 -0.382911">
                        <inertial pos="0 0 0" mass="0.5" diaginertia="0.05 0.05 0.05"/>
                        <body name="right_gripper" quat="0.707107 0 0 -0.707107">
                          <inertial pos="0 0 0.17" quat="0.707107 0.707107 0 0" mass="0.3" diaginertia="0.09 0.07 0.05"/>
                          <geom name="hand_collision" type="box" pos="0.00178 0 0.02002" size="0.10221 0.03163 0.04594"
                                rgba="0.95 0.95 0.95 1"/>
                          <body name="eef" pos="0 0 0.097">
                            <site name="grip_site" pos="0 0 0" size="0.01" rgba="1 0 0 0"/>
                          </body>"#;

/// Closes the bodies opened by [`ARM_HEAD`].
const ARM_TAIL: &str = r#"
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>"#;

const FOOTER: &str = r#"
  </worldbody>
  <actuator>
    <motor name="torq_j1" joint="joint1" ctrlrange="-80 80"/>
    <motor name="torq_j2" joint="joint2" ctrlrange="-80 80"/>
    <motor name="torq_j3" joint="joint3" ctrlrange="-80 80"/>
    <motor name="torq_j4" joint="joint4" ctrlrange="-80 80"/>
    <motor name="torq_j5" joint="joint5" ctrlrange="-80 80"/>
    <motor name="torq_j6" joint="joint6" ctrlrange="-12 12"/>
    <motor name="torq_j7" joint="joint7" ctrlrange="-12 12"/>
    <general name="gripper_finger_joint1" joint="finger_joint1" ctrlrange="0 0.04" forcerange="-20 20"
             biastype="affine" gainprm="1000" biasprm="0 -1000"/>
    <general name="gripper_finger_joint2" joint="finger_joint2" ctrlrange="-0.04 0" forcerange="-20 20"
             biastype="affine" gainprm="1000" biasprm="0 -1000"/>
  </actuator>
</mujoco>
"#;
