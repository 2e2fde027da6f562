//! The gripper command levels a policy executes: the ones its demonstrations use.
//!
//! The env applies only the sign of the gripper command (robosuite's `PandaGripper`: +1 closes,
//! −1 opens, 0 holds the fingers' target), at full finger speed. A regression head outputs values
//! near the labels, not on them. Where the demonstrations hold (label 0: the wire expert opens
//! the fingers only as far as the neighbouring wires allow and then holds), an output of ±0.05
//! moves the fingers at full speed: measured on the wire task, an MLP-BC policy whose hold output
//! wandered by a few hundredths closed its fingers on nothing 1–2 cm above the wire in every
//! episode. A policy therefore executes the demonstrated level nearest its output; with levels
//! {−1, +1} (the stick expert) that is the sign the env applies anyway.

use serde::{Deserialize, Serialize};

/// The distinct gripper labels of a training set, ascending (at most [`GripperLevels::MAX`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct GripperLevels(Vec<f32>);

impl GripperLevels {
    /// A label set with more distinct values than this is continuous: no levels are kept.
    pub const MAX: usize = 3;

    /// The levels of `labels` (the gripper column of the training actions); `None` when there
    /// are none or more than [`GripperLevels::MAX`] distinct values (or a non-finite one).
    pub fn of_labels(labels: impl IntoIterator<Item = f32>) -> Option<Self> {
        let mut levels: Vec<f32> = Vec::new();
        for g in labels {
            if !g.is_finite() {
                return None;
            }
            if !levels.contains(&g) {
                if levels.len() == Self::MAX {
                    return None;
                }
                levels.push(g);
            }
        }
        levels.sort_by(f32::total_cmp);
        (!levels.is_empty()).then_some(Self(levels))
    }

    /// The levels, ascending.
    pub fn levels(&self) -> &[f32] {
        &self.0
    }

    /// The level nearest `g` (the lower one on a tie).
    pub fn decode(&self, g: f32) -> f32 {
        self.0.iter().copied().min_by(|a, b| (a - g).abs().total_cmp(&(b - g).abs())).unwrap_or(g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_are_decoded_to_the_nearest_demonstrated_level() {
        let wires = GripperLevels::of_labels([0.0, -1.0, 0.0, 1.0, 1.0]).unwrap();
        assert_eq!(wires.levels(), &[-1.0, 0.0, 1.0]);
        // A hold output that wandered by a few hundredths still holds; a clear command acts.
        assert_eq!(wires.decode(0.04), 0.0);
        assert_eq!(wires.decode(-0.3), 0.0);
        assert_eq!(wires.decode(0.7), 1.0);
        assert_eq!(wires.decode(-0.51), -1.0);
        // The stick expert only opens or closes: the decoded command is the sign.
        let sticks = GripperLevels::of_labels([1.0, -1.0, -1.0]).unwrap();
        assert_eq!(sticks.decode(0.04), 1.0);
        assert_eq!(sticks.decode(-0.2), -1.0);
        // Continuous labels keep the raw output.
        assert_eq!(GripperLevels::of_labels([0.1, 0.2, 0.3, 0.4]), None);
        assert_eq!(GripperLevels::of_labels([0.0, f32::NAN]), None);
        assert_eq!(GripperLevels::of_labels([]), None);
    }
}
