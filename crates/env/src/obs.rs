//! Observation layout: 50 proprioceptive values, then 10 per stick (`50 + 10·N`, f32).
//!
//! | field           | dims | content                                             |
//! |-----------------|------|-----------------------------------------------------|
//! | joint_pos       | 7    | arm joint angles (rad)                              |
//! | joint_pos_cos   | 7    | cos of the joint angles                             |
//! | joint_pos_sin   | 7    | sin of the joint angles                             |
//! | joint_vel       | 7    | joint velocities (rad/s)                            |
//! | joint_acc       | 7    | joint accelerations (rad/s², MuJoCo `qacc`)         |
//! | eef_pos         | 3    | grip-site position (m, world)                       |
//! | eef_quat        | 4    | hand body orientation `[w, x, y, z]`                |
//! | eef_site_quat   | 4    | grip-site orientation `[w, x, y, z]`                |
//! | gripper_qpos    | 2    | finger joint positions (m)                          |
//! | gripper_qvel    | 2    | finger joint velocities (m/s)                       |
//! | stick{i}_pos    | 3    | stick centre (m, world)                             |
//! | stick{i}_quat   | 4    | stick orientation `[w, x, y, z]` (axis = local x)   |
//! | stick{i}_goal   | 3    | goal position of the stick centre (m, world)        |
//!
//! The wire task (`task = "cables"`) has the same 50 proprioceptive values, then per wire
//! `3·K + 13` (`K` = `cables.keypoints`, 8 by default: 37 per wire):
//!
//! | field             | dims | content                                                  |
//! |-------------------|------|----------------------------------------------------------|
//! | wire{i}_keypoints | 3·K  | points evenly spaced by arc length, the tip last (m)     |
//! | wire{i}_end_pos   | 3    | free end (tip) position (m, world)                       |
//! | wire{i}_end_dir   | 3    | unit direction the free end points (last segment)        |
//! | wire{i}_slot_pos  | 3    | where the free end must lie (m, world)                   |
//! | wire{i}_slot_dir  | 3    | unit direction the free end must point                   |
//! | wire{i}_placed    | 1    | 1 when the end is within the slot's tolerances, else 0   |

use serde::{Deserialize, Serialize};
use std::ops::Range;

/// Number of proprioceptive dimensions.
pub const PROPRIO_DIM: usize = 50;
/// Dimensions per stick.
pub const PER_STICK_DIM: usize = 10;
/// Action dimensions: `[dx, dy, dz, droll, dpitch, dyaw, grip]`.
pub const ACTION_DIM: usize = 7;
/// Names of the action components.
pub const ACTION_NAMES: [&str; ACTION_DIM] = ["dx", "dy", "dz", "droll", "dpitch", "dyaw", "grip"];

/// One named slice of the observation vector.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ObsField {
    /// Field name, e.g. `eef_pos` or `stick1_quat`.
    pub name: String,
    /// First index.
    pub start: usize,
    /// One past the last index.
    pub end: usize,
}

impl ObsField {
    /// The index range.
    pub fn range(&self) -> Range<usize> {
        self.start..self.end
    }
}

/// Where an observation's objects lie: `count` contiguous blocks of `size` values each, the first
/// at `start` (after the proprioceptive fields), in object order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ObjectBlocks {
    /// Index of the first object value.
    pub start: usize,
    /// Values per object.
    pub size: usize,
    /// Number of objects.
    pub count: usize,
}

/// The ordered index map of an observation vector.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ObsLayout {
    fields: Vec<ObsField>,
}

impl ObsLayout {
    /// The layout for `sticks` sticks.
    pub fn new(sticks: usize) -> Self {
        Self::build(|push| {
            for i in 0..sticks {
                push(format!("stick{i}_pos"), 3);
                push(format!("stick{i}_quat"), 4);
                push(format!("stick{i}_goal"), 3);
            }
        })
    }

    /// The layout for `wires` wires observed through `keypoints` keypoints each.
    pub fn for_wires(wires: usize, keypoints: usize) -> Self {
        Self::build(|push| {
            for i in 0..wires {
                push(format!("wire{i}_keypoints"), 3 * keypoints);
                push(format!("wire{i}_end_pos"), 3);
                push(format!("wire{i}_end_dir"), 3);
                push(format!("wire{i}_slot_pos"), 3);
                push(format!("wire{i}_slot_dir"), 3);
                push(format!("wire{i}_placed"), 1);
            }
        })
    }

    /// The layout of an environment configured by `config` (its task and object count).
    pub fn for_config(config: &crate::EnvConfig) -> Self {
        match config.task {
            crate::TaskKind::Sticks => Self::new(config.objects),
            crate::TaskKind::Cables => Self::for_wires(config.objects, config.cable_task().keypoints),
        }
    }

    /// The proprioceptive fields followed by what `objects` pushes.
    fn build(objects: impl FnOnce(&mut dyn FnMut(String, usize))) -> Self {
        let mut fields = Vec::new();
        let mut at = 0;
        let mut push = |name: String, len: usize| {
            fields.push(ObsField { name, start: at, end: at + len });
            at += len;
        };
        for (name, len) in [
            ("joint_pos", 7),
            ("joint_pos_cos", 7),
            ("joint_pos_sin", 7),
            ("joint_vel", 7),
            ("joint_acc", 7),
            ("eef_pos", 3),
            ("eef_quat", 4),
            ("eef_site_quat", 4),
            ("gripper_qpos", 2),
            ("gripper_qvel", 2),
        ] {
            push(name.to_string(), len);
        }
        objects(&mut push);
        Self { fields }
    }

    /// Total dimension.
    pub fn dim(&self) -> usize {
        self.fields.last().map_or(0, |f| f.end)
    }

    /// The fields in order.
    pub fn fields(&self) -> &[ObsField] {
        &self.fields
    }

    /// The range of field `name`, if present.
    pub fn range(&self, name: &str) -> Option<Range<usize>> {
        self.fields.iter().find(|f| f.name == name).map(ObsField::range)
    }

    /// Number of objects (sticks or wires) this layout describes.
    pub fn objects(&self) -> usize {
        self.fields.iter().filter(|f| f.name.ends_with("_goal") || f.name.ends_with("_slot_pos")).count()
    }

    /// The objects' blocks: every object's fields follow the proprioceptive ones, object by object
    /// (10 values per stick, 5 + 3·keypoints per wire).
    pub fn object_blocks(&self) -> ObjectBlocks {
        let count = self.objects();
        let start =
            self.fields.iter().position(|f| f.name.starts_with("stick") || f.name.starts_with("wire"));
        let start = start.map_or(self.dim(), |i| self.fields[i].start);
        let size = (self.dim() - start).checked_div(count).unwrap_or(0);
        ObjectBlocks { start, size, count }
    }

    /// Whether this is a wire-task layout.
    pub fn is_wires(&self) -> bool {
        self.fields.iter().any(|f| f.name.ends_with("_slot_pos"))
    }

    /// Column names, one per dimension (`eef_pos[0]`, ...), e.g. for CSV headers.
    pub fn column_names(&self) -> Vec<String> {
        self.fields
            .iter()
            .flat_map(|f| (0..f.end - f.start).map(move |k| format!("{}[{k}]", f.name)))
            .collect()
    }

    /// The index map as an ordered JSON object `{name: [start, end], ...}`.
    pub fn to_json(&self) -> serde_json::Value {
        let map: serde_json::Map<String, serde_json::Value> =
            self.fields.iter().map(|f| (f.name.clone(), serde_json::json!([f.start, f.end]))).collect();
        serde_json::Value::Object(map)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn objects_lie_in_equal_blocks_after_the_fifty_proprioceptive_values() {
        assert_eq!(ObsLayout::new(3).object_blocks(), ObjectBlocks { start: 50, size: 10, count: 3 });
        let w = ObsLayout::for_wires(2, 8);
        assert_eq!(w.object_blocks(), ObjectBlocks { start: 50, size: 37, count: 2 });
        assert_eq!(w.range("wire1_keypoints").unwrap().start, 50 + 37);
    }

    #[test]
    fn dims_follow_fifty_plus_ten_per_stick() {
        for n in 1..=4 {
            let l = ObsLayout::new(n);
            assert_eq!(l.dim(), 50 + 10 * n);
            assert_eq!(l.objects(), n);
            assert_eq!(l.column_names().len(), l.dim());
        }
        let l = ObsLayout::new(2);
        assert_eq!(l.range("eef_pos"), Some(35..38));
        assert_eq!(l.range("gripper_qvel"), Some(48..50));
        assert_eq!(l.range("stick1_goal"), Some(67..70));
        assert_eq!(l.to_json()["stick0_pos"], serde_json::json!([50, 53]));
        let json = l.to_json();
        let keys: Vec<&String> = json.as_object().unwrap().keys().collect();
        assert_eq!(keys[0], "joint_pos", "the JSON keeps layout order");
    }
}
