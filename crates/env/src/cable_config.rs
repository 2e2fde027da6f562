//! The wire task's typed configuration (`task = "cables"`): the wire, the bundle, the comb, the
//! random layout and the success tolerances.

use serde::{Deserialize, Serialize};
use wiresort_sim::cable::{CableSpec, WireMaterial};
use wiresort_sim::cable_scene::{CableScene, Comb};
use wiresort_sim::mjcf::TABLE_HALF;

use crate::error::ConfigError;

/// Which task an environment simulates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum TaskKind {
    /// Rigid sticks to goal poses (the reference study's task).
    #[default]
    Sticks,
    /// Deformable wires from a clamped bundle into the slots of a comb.
    Cables,
}

impl TaskKind {
    /// Lower-case name (`sticks`, `cables`).
    pub fn name(self) -> &'static str {
        match self {
            TaskKind::Sticks => "sticks",
            TaskKind::Cables => "cables",
        }
    }

    /// The instruction an episode of `n` objects carries where a dataset format wants a task
    /// string (LeRobot's `task`): "sort 3 wires into the comb", "place 2 sticks at their goals".
    pub fn instruction(self, n: usize) -> String {
        let s = if n == 1 { "" } else { "s" };
        match self {
            TaskKind::Sticks => {
                format!("place {n} stick{s} at {}", if n == 1 { "its goal" } else { "their goals" })
            }
            TaskKind::Cables => format!("sort {n} wire{s} into the comb"),
        }
    }

    /// The cameras this task is shown from (`wiresort render --camera`, Python's `render()`,
    /// reports, the dataset export's videos), the default first.
    pub fn cameras(self) -> &'static [wiresort_sim::viewpoint::Camera] {
        use wiresort_sim::viewpoint::Camera;
        match self {
            TaskKind::Sticks => Camera::STICKS,
            TaskKind::Cables => Camera::WIRES,
        }
    }

    /// The default camera's viewpoint.
    pub fn viewpoint(self) -> wiresort_sim::viewpoint::ViewPoint {
        self.cameras()[0].view
    }

    /// The viewpoint of camera `name` (`None`: the default); the error lists this task's cameras.
    pub fn camera_view(self, name: Option<&str>) -> Result<wiresort_sim::viewpoint::ViewPoint, String> {
        match name {
            None => Ok(self.viewpoint()),
            Some(n) => wiresort_sim::viewpoint::Camera::find(self.cameras(), n).map(|c| c.view),
        }
    }

    /// Widths of the shared per-object encoder a behaviour-cloning MLP of this task gets by
    /// default (empty: none): wires are keypoint chains, where the encoder pays (N = 2 fixed
    /// order: 93 % with it, docs/studies/learning_on_wires.md); sticks keep the study's flat MLP.
    pub fn default_object_encoder(self) -> Vec<usize> {
        match self {
            TaskKind::Sticks => Vec::new(),
            TaskKind::Cables => vec![64, 64],
        }
    }

    /// Whether this is the stick task (configs leave the default out of their JSON).
    pub fn is_sticks(&self) -> bool {
        *self == TaskKind::Sticks
    }
}

/// Configuration of the wire task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CableTaskConfig {
    /// The wire's material (default: UL 1015 18 AWG PVC hook-up wire, `docs/model.md`).
    pub material: WireMaterial,
    /// Free length of every wire, clamp to tip (m).
    pub length: f64,
    /// Capsule segments per wire (the convergence study in `docs/model.md` chose the default).
    pub segments: usize,
    /// Joint damping of the cable (N·m·s/rad).
    pub damping: f64,
    /// Joint armature of the cable (kg·m²).
    pub armature: f64,
    /// World xy where the middle wire leaves the clamp (m); wires leave along +x.
    pub clamp_xy: [f64; 2],
    /// Distance between neighbouring wires at the clamp (m).
    pub exit_spacing: f64,
    /// How far each slot lies from its wire's clamp exit, as a fraction of the wire's length
    /// (straight-line distance). The default 0.985 leaves 5 mm of slack, nearly where the
    /// relaxed, straight wire ends: an elastic wire bowed into a slot nearer its clamp springs
    /// back out of it when released (measured: 2–3 cm at 0.95).
    pub slot_reach: f64,
    /// Distance between neighbouring slots along y (m), slot 0 on the −y side.
    pub slot_spacing: f64,
    /// Direction the comb points (rad, heading in the table plane): with `slot_fan` 0 every free
    /// end must point this way in its slot.
    pub slot_yaw: f64,
    /// How the comb fans out: slot `i` points `slot_yaw + slot_fan·φᵢ`, `φᵢ` the heading from
    /// wire `i`'s clamp exit to its slot. 0 makes the slots parallel, 1 (the default) radial:
    /// each slot points straight away from the bundle, and a wire laid in holds little end
    /// moment that springs it out when released (expert at N = 3, 30 episodes: parallel 50 %,
    /// 0.75: 70 %, 1: 87 %, 1.5: 70 %; docs/studies/wire_expert.md).
    pub slot_fan: f64,
    /// Whether the comb's teeth collide (`solid`) or are only drawn (`drawn`, the default,
    /// left out of the JSON so the configs and datasets made before the option are unchanged):
    /// solid teeth keep a seated end from being swept out of its slot by another wire's body.
    #[serde(skip_serializing_if = "Comb::is_drawn")]
    pub comb: Comb,
    /// Keypoints per wire in the observation (evenly spaced by arc length, the tip last).
    pub keypoints: usize,
    /// Range of each wire's total turn from clamp to tip at reset (rad, either sign).
    pub turn: [f64; 2],
    /// Fraction of N ≥ 2 resets drawn with at least one crossing.
    pub crossing_fraction: f64,
    /// Control steps the layout settles under gravity at reset (the arm holds still).
    pub settle_steps: usize,
    /// A wire's end is in its slot when within this distance of the slot (m) ...
    pub end_pos_tol: f64,
    /// ... and its direction within this angle of the slot's (rad).
    pub end_dir_tol: f64,
    /// Wires are separated when no two cross within this arc length of their tips (m).
    pub separation_length: f64,
}

impl Default for CableTaskConfig {
    fn default() -> Self {
        Self {
            material: WireMaterial::ul1015_18awg(),
            length: 0.35,
            segments: 8,
            damping: CableSpec::DAMPING,
            armature: CableSpec::ARMATURE,
            clamp_xy: [-0.24, 0.0],
            exit_spacing: 0.012,
            slot_reach: 0.985,
            slot_spacing: 0.05,
            slot_yaw: 0.0,
            slot_fan: 1.0,
            comb: Comb::Drawn,
            keypoints: 8,
            turn: [1.0, 2.0],
            crossing_fraction: 0.6,
            settle_steps: 20,
            end_pos_tol: 0.015,
            end_dir_tol: 15f64.to_radians(),
            separation_length: 0.08,
        }
    }
}

impl CableTaskConfig {
    /// The cable every wire is made of.
    pub fn cable(&self) -> CableSpec {
        CableSpec {
            material: self.material,
            length: self.length,
            segments: self.segments,
            damping: self.damping,
            armature: self.armature,
        }
    }

    /// The scene with `wires` wires.
    pub fn scene(&self, wires: usize) -> CableScene {
        CableScene {
            wires,
            cable: self.cable(),
            clamp_xy: self.clamp_xy,
            exit_spacing: self.exit_spacing,
            comb: self.comb,
        }
    }

    /// World xy of slot `i` of `n`: `slot_spacing` apart along y (slot 0 on −y), at
    /// `slot_reach` of the length from the wire's clamp exit.
    pub fn slot_xy(&self, i: usize, n: usize) -> [f64; 2] {
        let y = self.clamp_xy[1] + (i as f64 - (n as f64 - 1.0) / 2.0) * self.slot_spacing;
        let exit = self.scene(n).exit(i).offset;
        let reach = self.slot_reach * self.length;
        let dy = (y - exit[1]).abs().min(reach);
        [exit[0] + (reach * reach - dy * dy).sqrt(), y]
    }

    /// The direction slot `i` of `n` points (rad): `slot_yaw + slot_fan·φᵢ`.
    pub fn slot_heading(&self, i: usize, n: usize) -> f64 {
        let [x, y] = self.slot_xy(i, n);
        let exit = self.scene(n).exit(i).offset;
        self.slot_yaw + self.slot_fan * (y - exit[1]).atan2(x - exit[0])
    }

    /// World xy of the middles of slot `i` of `n`'s two teeth (where [`Comb::Solid`] teeth
    /// stand).
    pub fn teeth_xy(&self, i: usize, n: usize) -> [[f64; 2]; 2] {
        use wiresort_sim::cable_scene::{TOOTH_BACK, teeth_middles};
        teeth_middles(self.slot_xy(i, n), TOOTH_BACK, self.slot_heading(i, n), self.material.radius)
    }

    /// Checks every value for `wires` wires; the error names the field (prefixed `cables.`).
    pub fn validate(&self, wires: usize) -> Result<(), ConfigError> {
        let bad = |field: &str, reason: String| {
            Err(ConfigError::Invalid { field: format!("cables.{field}"), reason })
        };
        let m = &self.material;
        for (name, v) in [
            ("material.radius", m.radius),
            ("material.bending_stiffness", m.bending_stiffness),
            ("material.torsional_stiffness", m.torsional_stiffness),
            ("material.linear_density", m.linear_density),
            ("material.friction", m.friction),
            ("length", self.length),
            ("damping", self.damping),
            ("exit_spacing", self.exit_spacing),
            ("slot_spacing", self.slot_spacing),
            ("end_pos_tol", self.end_pos_tol),
            ("end_dir_tol", self.end_dir_tol),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(name, format!("{v} must be a positive number"));
            }
        }
        if !self.slot_yaw.is_finite() {
            return bad("slot_yaw", format!("{} must be finite", self.slot_yaw));
        }
        if !(0.0..=3.0).contains(&self.slot_fan) {
            return bad("slot_fan", format!("{} is not in 0..=3", self.slot_fan));
        }
        if !(self.armature.is_finite() && self.armature >= 0.0) {
            return bad("armature", format!("{} must be a non-negative number", self.armature));
        }
        if !(0.0005..=0.005).contains(&m.radius) {
            return bad("material.radius", format!("{} m is not a wire radius (0.5–5 mm)", m.radius));
        }
        if !(0.1..=0.6).contains(&self.length) {
            return bad("length", format!("{} m is outside 0.1–0.6 m", self.length));
        }
        if !(4..=80).contains(&self.segments) {
            return bad("segments", format!("{} is not in 4..=80", self.segments));
        }
        if self.segment_length() < 4.0 * m.radius {
            return bad(
                "segments",
                format!(
                    "{} segments make {:.1} mm segments, shorter than twice the wire's diameter",
                    self.segments,
                    1e3 * self.segment_length()
                ),
            );
        }
        if self.exit_spacing < 2.0 * m.radius + 0.001 {
            return bad(
                "exit_spacing",
                format!("{} m leaves the wires touching at the clamp", self.exit_spacing),
            );
        }
        if !(1..=32).contains(&self.keypoints) {
            return bad("keypoints", format!("{} is not in 1..=32", self.keypoints));
        }
        if !(self.turn[0].is_finite()
            && self.turn[1].is_finite()
            && 0.0 <= self.turn[0]
            && self.turn[0] <= self.turn[1]
            && self.turn[1] <= 3.0)
        {
            return bad("turn", format!("{:?} is not a range [lo, hi] within [0, 3] rad", self.turn));
        }
        if !(0.0..=1.0).contains(&self.crossing_fraction) {
            return bad("crossing_fraction", format!("{} is not in [0, 1]", self.crossing_fraction));
        }
        if !(self.separation_length.is_finite() && self.separation_length >= 0.0) {
            return bad(
                "separation_length",
                format!("{} must be a non-negative number", self.separation_length),
            );
        }
        if !(0.5..=0.99).contains(&self.slot_reach) {
            return bad(
                "slot_reach",
                format!("{} is not in [0.5, 0.99] (nearer 1 the wire is pulled taut)", self.slot_reach),
            );
        }
        for v in self.clamp_xy {
            if !(v.is_finite() && v.abs() < TABLE_HALF - 0.05) {
                return bad(
                    "clamp_xy",
                    format!("{v} m is not on the table (within ±{:.2} m)", TABLE_HALF - 0.05),
                );
            }
        }
        for i in 0..wires {
            let [sx, sy] = self.slot_xy(i, wires);
            if sx.abs() > TABLE_HALF - 0.05 || sy.abs() > TABLE_HALF - 0.05 {
                return bad("slot_spacing", format!("slot {i} at ({sx:.3}, {sy:.3}) m is off the table"));
            }
        }
        Ok(())
    }

    /// Segment length (m).
    pub fn segment_length(&self) -> f64 {
        self.length / self.segments as f64
    }
}
