//! The wire-harness scene: N cables clamped side by side in a bundle on the table, their free
//! ends to be laid into the slots of a comb.
//!
//! Wire `i` is the composite `wire{i}_` (see [`crate::cable`]); the clamp is one static box whose
//! wires leave it along +x at table height, `exit_spacing` apart, wire 0 on the −y side. Slot `i`
//! is the mocap marker `goal{i}` (as the stick goals): two visual comb teeth either side of the
//! place where the free end should lie, pointing the way the end should point. With
//! [`Comb::Drawn`] the comb is drawn, not simulated: its teeth do not collide (the wire is laid
//! into the slot from above). With [`Comb::Solid`] every slot has a pair of colliding teeth
//! [`TOOTH_BACK`] behind the end's place (clear of the fingers, which hold the wire
//! `GRASP_FROM_TIP` = 2 cm behind it): a seated wire cannot be swept sideways out of its slot.

use std::fmt::Write;

use mujoco_rs::prelude::MjModel;

use crate::cable::{CABLE_PLUGIN, CableSpec, Placement, load_cable_plugin, wire_prefix};
use crate::error::SimError;
use crate::mjcf::{self, Fingertips, MAX_STICKS, STICK_COLOURS, TABLE_TOP_Z};
use crate::physics::SharedModel;

/// How the comb's teeth are simulated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Comb {
    /// Visual teeth only: nothing holds a laid end but friction.
    #[default]
    Drawn,
    /// Colliding teeth either side of each slot, [`TOOTH_BACK`] behind the end's place.
    Solid,
}

impl Comb {
    /// Whether this is the default (configs leave it out of their JSON).
    pub fn is_drawn(&self) -> bool {
        *self == Comb::Drawn
    }
}

/// How far behind the end's place (along the slot, towards the clamp) the solid teeth's
/// middles lie (m): the finger boxes reach 1.05 cm either side of the grasp point, 2 cm behind
/// the end, so teeth 2 cm long around 5 cm behind it leave 9.5 mm between fingers and teeth.
pub const TOOTH_BACK: f64 = 0.05;
/// Half-length of a solid tooth along the slot (m).
pub const TOOTH_HALF_LENGTH: f64 = 0.01;
/// Half-height of a solid tooth (m): 2 cm tall, standing on the table (1 cm teeth gave the
/// same expert success at N = 3).
pub const TOOTH_HALF_HEIGHT: f64 = 0.01;
/// Half-thickness of a solid tooth across the slot (m).
pub const TOOTH_HALF_WIDTH: f64 = 0.002;
/// Free play of a seated wire either side between the solid teeth (m).
pub const TOOTH_PLAY: f64 = 0.005;

/// Offset across the slot (m) of a solid tooth's middle from the slot's axis, for wires of
/// radius `r`.
pub fn tooth_offset(r: f64) -> f64 {
    r + TOOTH_PLAY + TOOTH_HALF_WIDTH
}

/// Middles (x, y; m) of the two teeth of a slot whose axis has heading `heading` (rad), for wires
/// of radius `r`, given a point on the axis `back` metres in front of the teeth (the end's place
/// with [`TOOTH_BACK`]).
pub fn teeth_middles(point: [f64; 2], back: f64, heading: f64, r: f64) -> [[f64; 2]; 2] {
    let (s, c) = heading.sin_cos();
    let side = tooth_offset(r);
    [1.0, -1.0].map(|k| [point[0] - back * c - k * side * s, point[1] - back * s + k * side * c])
}

/// What varies between wire scenes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CableScene {
    /// Number of wires, 1..=[`MAX_STICKS`].
    pub wires: usize,
    /// Every wire's material, length and discretisation.
    pub cable: CableSpec,
    /// World xy where the middle wire leaves the clamp (m).
    pub clamp_xy: [f64; 2],
    /// Distance between neighbouring wires at the clamp (m).
    pub exit_spacing: f64,
    /// Drawn or colliding comb teeth.
    pub comb: Comb,
}

impl CableScene {
    /// Where wire `i` leaves the clamp, running along +x (world), its axis at resting height.
    pub fn exit(&self, i: usize) -> Placement {
        let y = self.clamp_xy[1] + (i as f64 - (self.wires as f64 - 1.0) / 2.0) * self.exit_spacing;
        Placement::clamped([self.clamp_xy[0], y, TABLE_TOP_Z + self.cable.material.radius], 0.0)
    }

    /// The MJCF document.
    pub fn xml(&self) -> String {
        let mut b = String::with_capacity(4096);
        let r = self.cable.material.radius;
        let half_y = (self.wires as f64 * self.exit_spacing) / 2.0 + 0.01;
        let _ = write!(
            b,
            r#"
    <body name="clamp" pos="{cx} {cy} {cz}">
      <geom name="clamp" type="box" size="0.015 {half_y} 0.01" rgba="0.25 0.25 0.28 1" friction="1 0.005 0.0001"/>
    </body>"#,
            cx = self.clamp_xy[0] - 0.015,
            cy = self.clamp_xy[1],
            cz = TABLE_TOP_Z + 0.01,
        );
        for i in 0..self.wires {
            let [cr, cg, cb] = STICK_COLOURS[i % MAX_STICKS];
            let _ = write!(
                b,
                "\n    {}",
                self.cable.composite_xml(&wire_prefix(i), self.exit(i), [cr, cg, cb, 1.0])
            );
            // The slot: the end's place marked by a dot, and its teeth.
            let _ = write!(
                b,
                r#"
    <body name="{goal}" mocap="true" pos="0 {park} {z}">{teeth}
      <geom type="sphere" size="{dot}" contype="0" conaffinity="0" group="2" rgba="{cr} {cg} {cb} 0.4"/>
    </body>"#,
                goal = mjcf::goal_body(i),
                park = -1.0 - 0.05 * i as f64,
                z = TABLE_TOP_Z + r,
                dot = 2.0 * r,
                teeth = self.teeth_xml(),
            );
        }
        mjcf::compose(
            Fingertips::PadLevel,
            &b,
            &format!("<extension><plugin plugin=\"{CABLE_PLUGIN}\"/></extension>"),
        )
    }

    /// The two teeth of one slot, in the slot's frame (x along the slot, origin at the end's
    /// place, at the wire's resting height).
    fn teeth_xml(&self) -> String {
        let r = self.cable.material.radius;
        let mut b = String::new();
        for side in [1.0, -1.0] {
            let _ = match self.comb {
                // Drawn: 3 cm long either side of the end's place.
                Comb::Drawn => write!(
                    b,
                    r#"
      <geom type="box" size="0.015 0.002 0.004" pos="-0.01 {y} 0" contype="0" conaffinity="0" group="2" rgba="0.3 0.3 0.3 0.6"/>"#,
                    y = side * (r + 0.006),
                ),
                Comb::Solid => write!(
                    b,
                    r#"
      <geom type="box" size="{TOOTH_HALF_LENGTH} {TOOTH_HALF_WIDTH} {TOOTH_HALF_HEIGHT}" pos="{x} {y} {z}" friction="0.5 0.005 0.0001" rgba="0.3 0.3 0.3 1"/>"#,
                    x = -TOOTH_BACK,
                    y = side * tooth_offset(r),
                    z = TOOTH_HALF_HEIGHT - r,
                ),
            };
        }
        b
    }

    /// Loads the cable plugin and compiles the scene.
    pub fn compile(&self) -> Result<SharedModel, SimError> {
        if self.wires == 0 || self.wires > MAX_STICKS {
            return Err(SimError::StickCount(self.wires));
        }
        load_cable_plugin()?;
        MjModel::from_xml_string(&self.xml())
            .map(std::sync::Arc::new)
            .map_err(|e| SimError::Compile { sticks: self.wires, message: e.to_string() })
    }
}
