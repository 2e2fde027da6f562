//! Typed task configuration. Unknown keys are errors; [`EnvConfig::validate`] names the field of
//! any impossible value. Regions left out (`null`) take the default layout for the stick count.

use serde::{Deserialize, Serialize};
use wiresort_sim::mjcf::{MAX_STICKS, STICK_LENGTH, TABLE_HALF};

use crate::cable_config::{CableTaskConfig, TaskKind};
use crate::error::ConfigError;
use wiresort_sim::cable_scene::Comb;

/// Reward mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum RewardMode {
    /// `−Σᵢ(‖pᵢ − pᵢ*‖ + 0.1·eᵢ) + 50·1[success]`.
    #[default]
    Shaped,
    /// `50·1[success]` only.
    Sparse,
}

/// An axis-aligned rectangle on the table (world x, y in metres), `[lo, hi]` per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rect {
    /// x range (m).
    pub x: [f64; 2],
    /// y range (m).
    pub y: [f64; 2],
}

/// Where a stick may start: a rectangle for its centre and a yaw range (rad).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitRegion {
    /// x range of the centre (m).
    pub x: [f64; 2],
    /// y range of the centre (m).
    pub y: [f64; 2],
    /// Yaw range of the stick axis (rad); a stick's yaw is only defined modulo π.
    pub yaw: [f64; 2],
}

/// The task configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// The task: `sticks` (default; left out of the JSON) or `cables`.
    #[serde(skip_serializing_if = "TaskKind::is_sticks")]
    pub task: TaskKind,
    /// Number of objects (sticks, or wires for `task = "cables"`), 1..=8. JSON reads it as
    /// `objects`, `sticks` or `wires` and writes `sticks` (so files keep their bytes).
    #[serde(rename = "sticks", alias = "wires", alias = "objects")]
    pub objects: usize,
    /// Episode length in control steps (20 Hz).
    pub horizon: usize,
    /// Reward mode.
    pub reward: RewardMode,
    /// Success bonus added to the reward once every stick is placed.
    pub success_bonus: f64,
    /// Weight of the yaw error in the shaped reward (λ_rot).
    pub yaw_weight: f64,
    /// A stick is placed when its centre is within this distance of its goal (m) ...
    pub success_pos_tol: f64,
    /// ... and its yaw within this angle of the goal yaw, modulo π (rad).
    pub success_yaw_tol: f64,
    /// End the episode (terminated) as soon as every stick is placed.
    pub terminate_on_success: bool,
    /// Standard deviation of the Gaussian noise added to the arm's home posture at reset (rad);
    /// 0 starts exactly at home (robosuite `initialization_noise=None`).
    pub init_noise: f64,
    /// Goal yaw of every stick (rad): a fixed task constant, not part of the observation.
    pub goal_yaw: f64,
    /// Start region of each stick (`None`: the default layout for `sticks`).
    pub init_regions: Option<Vec<InitRegion>>,
    /// Goal band of each stick (`None`: the default layout for `sticks`).
    pub goal_regions: Option<Vec<Rect>>,
    /// Smallest allowed distance between the surfaces of two sticks at reset (m).
    pub min_stick_gap: f64,
    /// Smallest allowed distance between a stick's start and its goal (m).
    pub min_goal_distance: f64,
    /// Smallest gap between a stick at reset and the goal pose of every other stick (m), so no
    /// stick starts where another is to be placed; 0 (the default, left out of the JSON): no
    /// such check, the study's layout.
    #[serde(skip_serializing_if = "is_zero")]
    pub goal_clearance: f64,
    /// Run seed: resets of a `VecEnv` and of CLI commands derive from it.
    pub seed: u64,
    /// The wire task's settings (`task = "cables"`; `None` takes the defaults). The stick fields
    /// above that concern sticks only (regions, gaps, tolerances, goal yaw) are ignored by it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cables: Option<CableTaskConfig>,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            task: TaskKind::Sticks,
            objects: 1,
            horizon: 500,
            reward: RewardMode::Shaped,
            success_bonus: 50.0,
            yaw_weight: 0.1,
            success_pos_tol: 0.03,
            success_yaw_tol: 0.1745,
            terminate_on_success: true,
            init_noise: 0.02,
            goal_yaw: 0.0,
            init_regions: None,
            goal_regions: None,
            min_stick_gap: 0.02,
            min_goal_distance: 0.08,
            goal_clearance: 0.0,
            seed: 0,
            cables: None,
        }
    }
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// `base` with the top-level fields named in `overrides` replaced, through serde: a field `T` does
/// not have is an error naming it where `T` denies unknown fields. Any serde config (the task's,
/// the RL trainer's, the expert's) is overlaid this way.
pub fn overlay<T: Serialize + serde::de::DeserializeOwned>(
    base: &T,
    overrides: &serde_json::Map<String, serde_json::Value>,
) -> Result<T, serde_json::Error> {
    let mut v = serde_json::to_value(base)?;
    for (k, x) in overrides {
        v[k] = x.clone();
    }
    serde_json::from_value(v)
}

/// The default start region of stick `i` of `n`: stick 0 on the −Y side, stick 1 on +Y, further
/// sticks alternate sides. One stick may start anywhere in the reachable band of the table.
pub fn default_init_region(i: usize, n: usize) -> InitRegion {
    let half_turn = std::f64::consts::FRAC_PI_2;
    if n == 1 {
        return InitRegion { x: [-0.15, 0.15], y: [-0.25, 0.25], yaw: [-half_turn, half_turn] };
    }
    let y = if i.is_multiple_of(2) { [-0.28, -0.14] } else { [0.14, 0.28] };
    InitRegion { x: [-0.15, 0.15], y, yaw: [-half_turn, half_turn] }
}

/// The default goal band of stick `i` of `n`: narrow bands near the table centre, ordered along
/// y (stick 0 most negative), 12 cm apart so open fingers clear a stick already placed (closer
/// for more than five sticks, to stay on the table).
pub fn default_goal_region(i: usize, n: usize) -> Rect {
    let spacing = if n > 1 { (0.56 / (n as f64 - 1.0)).min(0.12) } else { 0.0 };
    let centre = (i as f64 - (n as f64 - 1.0) / 2.0) * spacing;
    let half = if n == 1 { 0.04 } else { 0.015 };
    // N = 2 puts the bands at y ∈ ±[0.045, 0.075]: stick 0 on the −Y side, stick 1 on +Y.
    Rect { x: [-0.04, 0.04], y: [centre - half, centre + half] }
}

impl EnvConfig {
    /// The default configuration for `sticks` sticks.
    pub fn for_sticks(sticks: usize) -> Self {
        Self {
            objects: sticks,
            horizon: Self::stick_horizon(sticks),
            goal_clearance: Self::stick_goal_clearance(sticks),
            ..Self::default()
        }
    }

    /// [`EnvConfig::goal_clearance`] of the stick task for `sticks` sticks: none for one or two
    /// (the study's layout); 2 cm for three and four, where a 20 cm stick starting across another
    /// stick's goal band was the expert's main failure (N = 3: 80 % → 94 %, N = 4: 56 % → 81 %,
    /// docs/studies/stick_expert.md); none from five on, where the default regions leave no start clear of
    /// every goal.
    pub fn stick_goal_clearance(sticks: usize) -> f64 {
        if (3..=4).contains(&sticks) { 0.02 } else { 0.0 }
    }

    /// Horizon of the stick task for `sticks` sticks (control steps): the study's 500 for one or
    /// two sticks; from three on, 1.5× the expert's 99th-percentile successful episode length
    /// measured without a horizon in the way, in the N = 3–4 layout (`goal_clearance`): N = 3:
    /// 549 → 825, N = 4: 699 → 1050, and 225 more steps per further stick, as for wires
    /// (`docs/studies/stick_expert.md`).
    pub fn stick_horizon(sticks: usize) -> usize {
        match sticks {
            0..=2 => 500,
            n => 825 + 225 * (n - 3),
        }
    }

    /// The default horizon of `task` with `objects` objects.
    pub fn default_horizon(task: TaskKind, objects: usize) -> usize {
        match task {
            TaskKind::Sticks => Self::stick_horizon(objects),
            TaskKind::Cables => Self::cable_horizon(objects),
        }
    }

    /// Horizon of the wire task for `wires` wires (control steps): 1.5× the expert's 99th
    /// percentile episode length, measured in `docs/studies/wire_expert.md`.
    pub fn cable_horizon(wires: usize) -> usize {
        100 + 150 * wires
    }

    /// The comb of the wire task for `wires` wires: drawn teeth for one or two (the datasets and
    /// results made before solid teeth keep their bytes), solid from three on, where placing a
    /// wire swept the ones already seated out of their slots (expert at N = 3: 74 → 90 %,
    /// docs/studies/wire_expert.md).
    pub fn cable_comb(wires: usize) -> Comb {
        if wires >= 3 { Comb::Solid } else { Comb::Drawn }
    }

    /// The task a policy trained on observations laid out as `layout` was trained on, for
    /// checkpoints written before they stored their task: the default sticks or wires config
    /// with the layout's object count.
    pub fn for_layout(layout: &crate::ObsLayout) -> Self {
        if layout.is_wires() {
            Self::for_cables(layout.objects())
        } else {
            Self::for_sticks(layout.objects())
        }
    }

    /// The default configuration of the wire task with `wires` wires.
    pub fn for_cables(wires: usize) -> Self {
        Self {
            task: TaskKind::Cables,
            objects: wires,
            horizon: Self::cable_horizon(wires),
            cables: Some(CableTaskConfig { comb: Self::cable_comb(wires), ..CableTaskConfig::default() }),
            ..Self::default()
        }
    }

    /// The wire task's settings (defaults when left out; borrowed when set, so the per-step
    /// callers do not copy it).
    pub fn cable_task(&self) -> std::borrow::Cow<'_, CableTaskConfig> {
        match &self.cables {
            Some(c) => std::borrow::Cow::Borrowed(c),
            None => std::borrow::Cow::Owned(CableTaskConfig::default()),
        }
    }

    /// Compiles the scene this configuration simulates (sticks, or wires with their plugin).
    pub fn compile_model(&self) -> Result<wiresort_sim::SharedModel, wiresort_sim::SimError> {
        match self.task {
            TaskKind::Sticks => wiresort_sim::compile_scene(self.objects),
            TaskKind::Cables => self.cable_task().scene(self.objects).compile(),
        }
    }

    /// The heading every object must end at (rad): `goal_yaw` for sticks; for wires the comb's
    /// `cables.slot_yaw` (each slot's own direction, fanned by `slot_fan`, is in its pose).
    pub fn goal_heading(&self) -> f64 {
        match self.task {
            TaskKind::Sticks => self.goal_yaw,
            TaskKind::Cables => self.cable_task().slot_yaw,
        }
    }

    /// Success tolerances `(position (m), angle (rad))` of one object.
    pub fn tolerances(&self) -> (f64, f64) {
        match self.task {
            TaskKind::Sticks => (self.success_pos_tol, self.success_yaw_tol),
            TaskKind::Cables => {
                let c = self.cable_task();
                (c.end_pos_tol, c.end_dir_tol)
            }
        }
    }

    /// Start regions, one per stick (defaults filled in).
    pub fn init_regions(&self) -> Vec<InitRegion> {
        self.init_regions
            .clone()
            .unwrap_or_else(|| (0..self.objects).map(|i| default_init_region(i, self.objects)).collect())
    }

    /// Goal bands, one per stick (defaults filled in).
    pub fn goal_regions(&self) -> Vec<Rect> {
        self.goal_regions
            .clone()
            .unwrap_or_else(|| (0..self.objects).map(|i| default_goal_region(i, self.objects)).collect())
    }

    /// The configuration with every default filled in (what runs record).
    pub fn resolved(&self) -> Self {
        match self.task {
            TaskKind::Sticks => Self {
                init_regions: Some(self.init_regions()),
                goal_regions: Some(self.goal_regions()),
                ..self.clone()
            },
            TaskKind::Cables => Self { cables: Some(self.cable_task().into_owned()), ..self.clone() },
        }
    }

    /// The default configuration of `task` with `objects` sticks or wires.
    pub fn for_task(task: TaskKind, objects: usize) -> Self {
        match task {
            TaskKind::Sticks => Self::for_sticks(objects),
            TaskKind::Cables => Self::for_cables(objects),
        }
    }

    /// Parses a JSON configuration, rejecting unknown keys, then validates it: the fields left
    /// out take the task's defaults for the file's object count ([`EnvConfig::resolve`]).
    pub fn from_json(text: &str) -> Result<Self, ConfigError> {
        let v: serde_json::Value =
            serde_json::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        let Some(fields) = v.as_object() else {
            return Err(ConfigError::Parse(format!("expected a JSON object of EnvConfig fields, got {v}")));
        };
        Self::resolve(TaskKind::Sticks, fields)
    }

    /// Checks every value; the error names the offending field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |field: String, reason: String| Err(ConfigError::Invalid { field, reason });
        if self.objects == 0 || self.objects > MAX_STICKS {
            return bad("objects".into(), format!("{} is not in 1..={MAX_STICKS}", self.objects));
        }
        if self.horizon == 0 {
            return bad("horizon".into(), "must be at least 1 step".into());
        }
        if !self.goal_yaw.is_finite() {
            return bad("goal_yaw".into(), "must be finite".into());
        }
        for (name, v) in
            [("success_pos_tol", self.success_pos_tol), ("success_yaw_tol", self.success_yaw_tol)]
        {
            if !(v.is_finite() && v > 0.0) {
                return bad(name.into(), format!("{v} must be a positive number"));
            }
        }
        for (name, v) in [
            ("init_noise", self.init_noise),
            ("yaw_weight", self.yaw_weight),
            ("min_stick_gap", self.min_stick_gap),
            ("min_goal_distance", self.min_goal_distance),
            ("goal_clearance", self.goal_clearance),
            ("success_bonus", self.success_bonus),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name.into(), format!("{v} must be a non-negative number"));
            }
        }
        match self.task {
            TaskKind::Cables => {
                if self.init_regions.is_some() || self.goal_regions.is_some() {
                    let f = if self.init_regions.is_some() { "init_regions" } else { "goal_regions" };
                    return bad(
                        f.into(),
                        "is a stick-task setting; the wire task's layout is under `cables`".into(),
                    );
                }
                return self.cable_task().validate(self.objects);
            }
            TaskKind::Sticks => {
                if self.cables.is_some() {
                    return bad(
                        "cables".into(),
                        "is set but task is `sticks` (add \"task\": \"cables\")".into(),
                    );
                }
            }
        }
        // A stick centred at c reaches c ± L/2 along its axis: keep centres that far inside.
        let limit = TABLE_HALF - STICK_LENGTH / 2.0;
        let check_range = |field: String, r: [f64; 2], lim: f64| -> Result<(), ConfigError> {
            if !(r[0].is_finite() && r[1].is_finite()) || r[0] > r[1] {
                return Err(ConfigError::Invalid { field, reason: format!("{r:?} is not a range [lo, hi]") });
            }
            if r[0] < -lim || r[1] > lim {
                return Err(ConfigError::Invalid {
                    field,
                    reason: format!("{r:?} leaves the table (centres must stay within ±{lim:.2} m)"),
                });
            }
            Ok(())
        };
        let counts = [
            ("init_regions", self.init_regions.as_ref().map(Vec::len)),
            ("goal_regions", self.goal_regions.as_ref().map(Vec::len)),
        ];
        for (name, len) in counts {
            if let Some(len) = len.filter(|&l| l != self.objects) {
                return bad(name.into(), format!("has {len} entries for {} sticks", self.objects));
            }
        }
        for (i, r) in self.init_regions().iter().enumerate() {
            check_range(format!("init_regions[{i}].x"), r.x, limit)?;
            check_range(format!("init_regions[{i}].y"), r.y, limit)?;
            check_range(format!("init_regions[{i}].yaw"), r.yaw, 2.0 * std::f64::consts::PI)?;
        }
        for (i, r) in self.goal_regions().iter().enumerate() {
            check_range(format!("goal_regions[{i}].x"), r.x, limit)?;
            check_range(format!("goal_regions[{i}].y"), r.y, limit)?;
        }
        Ok(())
    }

    /// A stable 64-bit hash of the resolved configuration (hex), for datasets and run manifests.
    pub fn hash_hex(&self) -> String {
        let text = serde_json::to_string(&self.resolved()).expect("config serialises");
        format!("{:016x}", crate::rng::derive_seed(0, &text, &[]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_horizon_scales_with_the_object_count_unless_given() {
        assert_eq!(EnvConfig::for_sticks(1).horizon, 500);
        assert_eq!(EnvConfig::for_sticks(2).horizon, 500, "the study's horizon");
        assert_eq!(EnvConfig::for_sticks(3).horizon, 825);
        assert_eq!(EnvConfig::from_json(r#"{"sticks": 4}"#).unwrap().horizon, 1050);
        assert_eq!(EnvConfig::from_json(r#"{"sticks": 3, "horizon": 500}"#).unwrap().horizon, 500);
        assert_eq!(EnvConfig::from_json(r#"{"task": "cables", "wires": 2}"#).unwrap().horizon, 400);
        assert_eq!(EnvConfig::for_sticks(2).goal_clearance, 0.0, "the study's layout");
        assert_eq!(EnvConfig::from_json(r#"{"sticks": 3}"#).unwrap().goal_clearance, 0.02);
        let resolved = serde_json::to_value(EnvConfig::for_sticks(2)).unwrap();
        assert!(resolved.get("goal_clearance").is_none(), "N ≤ 2 configs serialise as before");
        let comb = |c: EnvConfig| c.cable_task().comb;
        assert_eq!(comb(EnvConfig::for_cables(2)), Comb::Drawn, "N ≤ 2 keep the drawn comb");
        assert_eq!(comb(EnvConfig::for_cables(3)), Comb::Solid);
        assert_eq!(comb(EnvConfig::from_json(r#"{"task": "cables", "wires": 3}"#).unwrap()), Comb::Solid);
        let given = r#"{"task": "cables", "wires": 3, "cables": {"comb": "drawn"}}"#;
        assert_eq!(comb(EnvConfig::from_json(given).unwrap()), Comb::Drawn, "a given comb is kept");
        let wires2 =
            serde_json::to_value(EnvConfig::from_json(r#"{"task": "cables", "wires": 2}"#).unwrap()).unwrap();
        assert!(wires2.pointer("/cables/comb").is_none(), "N ≤ 2 wire configs serialise as before");
        for n in 1..=MAX_STICKS {
            assert!(EnvConfig::stick_horizon(n + 1) >= EnvConfig::stick_horizon(n));
        }
    }

    #[test]
    fn unknown_keys_are_rejected_by_name() {
        let e = EnvConfig::from_json(r#"{"sticks": 2, "horizn": 10}"#).unwrap_err();
        assert!(e.to_string().contains("horizn"), "{e}");
    }

    #[test]
    fn impossible_values_name_their_field() {
        for (json, field) in [
            (r#"{"sticks": 0}"#, "sticks"),
            (r#"{"horizon": 0}"#, "horizon"),
            (r#"{"goal_regions": [{"x": [0.0, 0.5], "y": [0.0, 0.0]}]}"#, "goal_regions[0].x"),
            (
                r#"{"init_regions": [{"x": [0.1, -0.1], "y": [0.0, 0.0], "yaw": [0, 1]}]}"#,
                "init_regions[0].x",
            ),
            (r#"{"sticks": 2, "goal_regions": [{"x": [0, 0], "y": [0, 0]}]}"#, "goal_regions"),
            (r#"{"success_pos_tol": -1}"#, "success_pos_tol"),
        ] {
            let e = EnvConfig::from_json(json).unwrap_err();
            match &e {
                ConfigError::Invalid { field: f, .. } => assert_eq!(f, field, "{json}: {e}"),
                other => panic!("{json}: unexpected {other}"),
            }
        }
    }

    #[test]
    fn defaults_are_valid_for_every_supported_count() {
        for n in 1..=MAX_STICKS {
            EnvConfig::for_sticks(n).validate().unwrap();
        }
        let c = EnvConfig::for_sticks(2);
        let g = c.goal_regions();
        assert!(g[0].y[1] < 0.0 && g[1].y[0] > 0.0, "stick 0 goal on −Y, stick 1 on +Y");
        let r = c.init_regions();
        assert!(r[0].y[1] < 0.0 && r[1].y[0] > 0.0, "stick 0 starts on −Y, stick 1 on +Y");
    }

    #[test]
    fn reward_mode_is_an_enum_in_json() {
        let c = EnvConfig::from_json(r#"{"reward": "sparse"}"#).unwrap();
        assert_eq!(c.reward, RewardMode::Sparse);
        assert!(EnvConfig::from_json(r#"{"reward": "dense"}"#).is_err());
        let round = EnvConfig::from_json(&serde_json::to_string(&c.resolved()).unwrap()).unwrap();
        assert_eq!(round, c.resolved());
    }
}
