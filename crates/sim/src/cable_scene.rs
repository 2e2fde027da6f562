//! The wire-harness scene: N cables clamped side by side in a bundle on the table, their free
//! ends to be laid into the slots of a comb.
//!
//! Wire `i` is the composite `wire{i}_` (see [`crate::cable`]); the clamp is one static box whose
//! wires leave it along +x at table height, `exit_spacing` apart, wire 0 on the −y side. Slot `i`
//! is the mocap marker `goal{i}` (as the stick goals): two visual comb teeth either side of the
//! place where the free end should lie, pointing the way the end should point. The comb is drawn,
//! not simulated: its teeth do not collide (the wire is laid into the slot from above).

use std::fmt::Write;

use mujoco_rs::prelude::MjModel;

use crate::cable::{CABLE_PLUGIN, CableSpec, Placement, load_cable_plugin};
use crate::error::SimError;
use crate::mjcf::{self, Fingertips, MAX_STICKS, STICK_COLOURS, TABLE_TOP_Z};
use crate::physics::SharedModel;

/// Name prefix of wire `i`'s composite.
pub fn wire_prefix(i: usize) -> String {
    format!("wire{i}_")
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
            // The slot: teeth 3 cm long either side of the end's place, the end marked by a dot.
            let gap = r + 0.006;
            let _ = write!(
                b,
                r#"
    <body name="{goal}" mocap="true" pos="0 {park} {z}">
      <geom type="box" size="0.015 0.002 0.004" pos="-0.01 {gap} 0" contype="0" conaffinity="0" group="2" rgba="0.3 0.3 0.3 0.6"/>
      <geom type="box" size="0.015 0.002 0.004" pos="-0.01 -{gap} 0" contype="0" conaffinity="0" group="2" rgba="0.3 0.3 0.3 0.6"/>
      <geom type="sphere" size="{dot}" contype="0" conaffinity="0" group="2" rgba="{cr} {cg} {cb} 0.4"/>
    </body>"#,
                goal = mjcf::goal_body(i),
                park = -1.0 - 0.05 * i as f64,
                z = TABLE_TOP_Z + r,
                dot = 2.0 * r,
            );
        }
        mjcf::compose(
            Fingertips::PadLevel,
            &b,
            &format!("<extension><plugin plugin=\"{CABLE_PLUGIN}\"/></extension>"),
        )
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
