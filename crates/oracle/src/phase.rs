//! The eight phases of one pick-and-place, in order.

use serde::{Deserialize, Serialize};

/// Phase of the pick-and-place of the active stick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    /// Move above the stick, fingers open and across its axis.
    Approach = 0,
    /// Go down to grasp height.
    Descend = 1,
    /// Close the fingers.
    Grasp = 2,
    /// Raise the stick.
    Lift = 3,
    /// Carry it above its goal and turn it to the goal yaw.
    Transport = 4,
    /// Lower it onto the table.
    Place = 5,
    /// Open the fingers.
    Release = 6,
    /// Move up and away.
    Retreat = 7,
}

impl Phase {
    /// Number of phases (the size of the phase one-hot).
    pub const COUNT: usize = 8;
    /// All phases in order.
    pub const ALL: [Phase; 8] = [
        Phase::Approach,
        Phase::Descend,
        Phase::Grasp,
        Phase::Lift,
        Phase::Transport,
        Phase::Place,
        Phase::Release,
        Phase::Retreat,
    ];

    /// Index 0..8 (the label stored in datasets).
    pub fn index(self) -> u8 {
        self as u8
    }

    /// The phase of a label, if valid.
    pub fn from_index(i: u8) -> Option<Phase> {
        Phase::ALL.get(i as usize).copied()
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        ["approach", "descend", "grasp", "lift", "transport", "place", "release", "retreat"][self as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_round_trip() {
        for (i, p) in Phase::ALL.iter().enumerate() {
            assert_eq!(p.index() as usize, i);
            assert_eq!(Phase::from_index(i as u8), Some(*p));
        }
        assert_eq!(Phase::from_index(8), None);
        assert_eq!(Phase::Transport.name(), "transport");
    }
}
