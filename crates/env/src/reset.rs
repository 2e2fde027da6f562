//! Seeded reset: arm posture noise, goal positions in their bands, stick poses in their regions,
//! rejection-sampled so sticks do not overlap. A pure function of (config, seed).

use wiresort_sim::mjcf::{STICK_LENGTH, STICK_RADIUS, TABLE_TOP_Z};
use wiresort_sim::rotation::yaw_quat;
use wiresort_sim::{HOME_QPOS, Pose};

use crate::config::EnvConfig;
use crate::error::EnvError;
use crate::rng::Rng;

/// Attempts per stick before a reset gives up.
pub const MAX_TRIES: usize = 10_000;

/// Everything a reset sets.
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// Arm joint angles (rad).
    pub arm_q: [f64; 7],
    /// Stick poses, resting on the table.
    pub sticks: Vec<Pose>,
    /// Goal poses (goal yaw for all).
    pub goals: Vec<Pose>,
}

/// The placement for reset `seed` (substreams `arm_noise`, `goals`, `sticks`).
pub fn sample_placement(config: &EnvConfig, seed: u64) -> Result<Placement, EnvError> {
    let mut noise = Rng::substream(seed, "arm_noise", &[]);
    let mut arm_q = HOME_QPOS;
    if config.init_noise > 0.0 {
        for q in &mut arm_q {
            *q += config.init_noise * noise.normal();
        }
    }
    let z = TABLE_TOP_Z + STICK_RADIUS;
    let clearance = 2.0 * STICK_RADIUS + config.min_stick_gap;

    let mut rng = Rng::substream(seed, "goals", &[]);
    let mut goals: Vec<Pose> = Vec::with_capacity(config.objects);
    for band in config.goal_regions() {
        let mut tries = 0;
        let pose = loop {
            let p = Pose {
                pos: [rng.range(band.x[0], band.x[1]), rng.range(band.y[0], band.y[1]), z],
                quat: yaw_quat(config.goal_yaw),
            };
            if goals.iter().all(|g| stick_distance(g, &p) >= clearance) {
                break p;
            }
            tries += 1;
            if tries >= MAX_TRIES {
                return Err(EnvError::Placement { seed, tries });
            }
        };
        goals.push(pose);
    }

    let mut rng = Rng::substream(seed, "sticks", &[]);
    let mut sticks: Vec<Pose> = Vec::with_capacity(config.objects);
    for (i, (region, goal)) in config.init_regions().iter().zip(&goals).enumerate() {
        let mut tries = 0;
        let pose = loop {
            let p = Pose {
                pos: [rng.range(region.x[0], region.x[1]), rng.range(region.y[0], region.y[1]), z],
                quat: yaw_quat(rng.range(region.yaw[0], region.yaw[1])),
            };
            let far_from_goal = planar_distance(&p.pos, &goal.pos) >= config.min_goal_distance;
            // Off (0) by default: then no draw is rejected for it, so resets are unchanged.
            let clear_of_goals = config.goal_clearance <= 0.0
                || goals.iter().enumerate().all(|(j, g)| {
                    j == i || stick_distance(g, &p) >= 2.0 * STICK_RADIUS + config.goal_clearance
                });
            if far_from_goal && clear_of_goals && sticks.iter().all(|s| stick_distance(s, &p) >= clearance) {
                break p;
            }
            tries += 1;
            if tries >= MAX_TRIES {
                return Err(EnvError::Placement { seed, tries });
            }
        };
        sticks.push(pose);
    }
    Ok(Placement { arm_q, sticks, goals })
}

fn planar_distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// End points (x, y) of the axis segment of a stick lying flat with pose `p`.
fn axis_segment(p: &Pose) -> ([f64; 2], [f64; 2]) {
    let yaw = wiresort_sim::rotation::heading_of_x_axis(&p.quat);
    let h = STICK_LENGTH / 2.0 - STICK_RADIUS;
    let (s, c) = yaw.sin_cos();
    ([p.pos[0] - h * c, p.pos[1] - h * s], [p.pos[0] + h * c, p.pos[1] + h * s])
}

/// Distance between the axes of two flat sticks (m); surfaces touch at `2·radius`.
pub fn stick_distance(a: &Pose, b: &Pose) -> f64 {
    let (a0, a1) = axis_segment(a);
    let (b0, b1) = axis_segment(b);
    segment_distance(a0, a1, b0, b1)
}

fn point_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    let (qx, qy) = (a[0] + t * dx, a[1] + t * dy);
    ((p[0] - qx).powi(2) + (p[1] - qy).powi(2)).sqrt()
}

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Distance between two 2-D segments (0 when they cross).
fn segment_distance(a0: [f64; 2], a1: [f64; 2], b0: [f64; 2], b1: [f64; 2]) -> f64 {
    let d1 = cross(a0, a1, b0);
    let d2 = cross(a0, a1, b1);
    let d3 = cross(b0, b1, a0);
    let d4 = cross(b0, b1, a1);
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return 0.0;
    }
    point_segment(a0, b0, b1)
        .min(point_segment(a1, b0, b1))
        .min(point_segment(b0, a0, a1))
        .min(point_segment(b1, a0, a1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_distance_known_cases() {
        assert_eq!(segment_distance([-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]), 0.0);
        assert!((segment_distance([0.0, 0.0], [1.0, 0.0], [0.0, 0.5], [1.0, 0.5]) - 0.5).abs() < 1e-12);
        assert!((segment_distance([0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 1.0]) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn placements_are_reproducible_inside_regions_and_apart() {
        for n in 1..=wiresort_sim::mjcf::MAX_STICKS {
            let c = EnvConfig::for_sticks(n);
            for seed in 0..20 {
                let p = sample_placement(&c, seed).unwrap();
                assert_eq!(p, sample_placement(&c, seed).unwrap());
                for (i, (s, r)) in p.sticks.iter().zip(c.init_regions()).enumerate() {
                    assert!(s.pos[0] >= r.x[0] && s.pos[0] <= r.x[1], "stick {i} x");
                    assert!(s.pos[1] >= r.y[0] && s.pos[1] <= r.y[1], "stick {i} y");
                    for t in &p.sticks[i + 1..] {
                        assert!(stick_distance(s, t) >= 2.0 * STICK_RADIUS + c.min_stick_gap);
                    }
                }
                for (g, r) in p.goals.iter().zip(c.goal_regions()) {
                    assert!(g.pos[1] >= r.y[0] && g.pos[1] <= r.y[1]);
                }
                for (i, s) in p.sticks.iter().enumerate() {
                    for (j, g) in p.goals.iter().enumerate() {
                        if c.goal_clearance > 0.0 && i != j {
                            assert!(stick_distance(s, g) >= 2.0 * STICK_RADIUS + c.goal_clearance, "n {n}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn noise_is_off_when_asked() {
        let c = EnvConfig { init_noise: 0.0, ..EnvConfig::for_sticks(1) };
        assert_eq!(sample_placement(&c, 3).unwrap().arm_q, HOME_QPOS);
        let noisy = sample_placement(&EnvConfig::for_sticks(1), 3).unwrap().arm_q;
        assert_ne!(noisy, HOME_QPOS);
    }

    #[test]
    fn impossible_regions_fail_with_a_clear_error() {
        let mut c = EnvConfig::for_sticks(2);
        let r = c.init_regions()[0];
        c.init_regions = Some(vec![r, r]);
        c.init_regions.as_mut().unwrap().iter_mut().for_each(|r| {
            r.x = [0.0, 0.0];
            r.y = [-0.2, -0.2];
        });
        let e = sample_placement(&c, 1).unwrap_err();
        assert!(e.to_string().contains("no non-overlapping placement"), "{e}");
    }
}
