//! Derived policy inputs computed from the observation, appended after it (before any
//! `obs+phase` one-hots) in training and at inference alike.
//!
//! `relative-yaw` (stick task): the grasp and the carry depend on the hand's heading relative
//! to each stick's axis and to the fixed goal heading, modulo a half turn (a stick is
//! symmetric). From raw quaternions a network must learn that wrap-around itself; here it gets
//! `(cos 2h, sin 2h)` of the grip site's heading `h`, then `(cos 2Δᵢ, sin 2Δᵢ)` with
//! `Δᵢ = heading(stick i) − h` for every stick: `2 + 2N` values, continuous across the wrap.

use serde::{Deserialize, Serialize};
use wiresort_env::ObsLayout;
use wiresort_sim::rotation::heading_of_x_axis;

use crate::error::PolicyError;

/// Which derived inputs a policy gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Features {
    /// The observation only.
    #[default]
    None,
    /// Hand heading and hand-to-stick headings as half-turn-periodic cos/sin pairs.
    RelativeYaw,
}

impl Features {
    /// Whether no features are added.
    pub fn is_none(&self) -> bool {
        *self == Features::None
    }

    /// Values appended for observations of `layout`.
    pub fn dim(self, layout: &ObsLayout) -> usize {
        match self {
            Features::None => 0,
            Features::RelativeYaw => 2 + 2 * layout.sticks(),
        }
    }

    /// Errors unless these features exist for observations of `layout`.
    pub fn check(self, layout: &ObsLayout) -> Result<(), PolicyError> {
        if self == Features::RelativeYaw && layout.is_wires() {
            return Err(PolicyError::Invalid(
                "relative-yaw features need sticks (quaternions per object); the wire task has none".into(),
            ));
        }
        Ok(())
    }

    /// Appends the features of `obs` (laid out by `layout`) to `out`.
    pub fn append(self, obs: &[f32], layout: &ObsLayout, out: &mut Vec<f32>) {
        if self == Features::None {
            return;
        }
        let heading = |name: &str| {
            let r = layout.range(name).expect("checked layout has the field");
            let q = [
                obs[r.start] as f64,
                obs[r.start + 1] as f64,
                obs[r.start + 2] as f64,
                obs[r.start + 3] as f64,
            ];
            heading_of_x_axis(&q)
        };
        let mut push = |a: f64| out.extend([(2.0 * a).cos() as f32, (2.0 * a).sin() as f32]);
        let hand = heading("eef_site_quat");
        push(hand);
        for i in 0..layout.sticks() {
            push(heading(&format!("stick{i}_quat")) - hand);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quat_of_heading(h: f64) -> [f32; 4] {
        [(h / 2.0).cos() as f32, 0.0, 0.0, (h / 2.0).sin() as f32]
    }

    #[test]
    fn relative_yaw_is_half_turn_periodic_and_relative_to_the_hand() {
        let layout = ObsLayout::new(2);
        let mut obs = vec![0f32; layout.dim()];
        let put = |obs: &mut Vec<f32>, name: &str, h: f64| {
            let r = layout.range(name).unwrap();
            obs[r].copy_from_slice(&quat_of_heading(h));
        };
        put(&mut obs, "eef_site_quat", 0.3);
        put(&mut obs, "stick0_quat", 0.3 + 0.5);
        put(&mut obs, "stick1_quat", 0.3 + 0.5 + std::f64::consts::PI);
        let mut f = Vec::new();
        Features::RelativeYaw.append(&obs, &layout, &mut f);
        assert_eq!(f.len(), Features::RelativeYaw.dim(&layout));
        let close = |a: f32, b: f64| (a as f64 - b).abs() < 1e-5;
        assert!(close(f[0], 0.6f64.cos()) && close(f[1], 0.6f64.sin()), "{f:?}");
        // Stick 1 is stick 0 turned by half a turn: the same features.
        assert!(close(f[2], 1f64.cos()) && close(f[3], 1f64.sin()), "{f:?}");
        assert!(close(f[4], f[2] as f64) && close(f[5], f[3] as f64), "{f:?}");
        let mut none = Vec::new();
        Features::None.append(&obs, &layout, &mut none);
        assert!(none.is_empty());
        assert!(Features::RelativeYaw.check(&ObsLayout::for_wires(1, 8)).is_err());
    }
}
