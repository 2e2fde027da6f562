//! One demonstration as stored under `/data/demo_<i>`.

use ndarray::{Array1, Array2};

/// A demonstration of `T` steps (arrays in the file's layout).
#[derive(Debug, Clone, PartialEq)]
pub struct Demo {
    /// Reset seed.
    pub seed: u64,
    /// Stick order the expert followed.
    pub order: Vec<usize>,
    /// Whether the episode ended in success.
    pub success: bool,
    /// `obs` (T, D): observation before each action.
    pub obs: Array2<f32>,
    /// `next_obs` (T, D): observation after each action.
    pub next_obs: Array2<f32>,
    /// `actions` (T, 7): the expert's actions (labels).
    pub actions: Array2<f32>,
    /// `executed_actions` (T, 7), present only when the executed actions differ from the labels
    /// (collection with action noise); replay uses them.
    pub executed_actions: Option<Array2<f32>>,
    /// `rewards` (T,).
    pub rewards: Array1<f32>,
    /// `dones` (T,): 1 on the last step.
    pub dones: Array1<u8>,
    /// `success` (T,): every stick placed after the step.
    pub successes: Array1<u8>,
    /// `phase` (T,): expert phase label, 0..8.
    pub phase: Array1<u8>,
    /// `active` (T,): active stick.
    pub active: Array1<u8>,
    /// `states` (T, S): simulator state before each action (for exact replay).
    pub states: Array2<f64>,
}

impl Demo {
    /// Number of steps `T`.
    pub fn len(&self) -> usize {
        self.actions.nrows()
    }

    /// Whether the demo has no steps.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// From an expert episode.
    pub fn from_episode(ep: &wiresort_oracle::Episode) -> Self {
        let t = ep.len();
        let d = ep.obs.first().map_or(0, Vec::len);
        let s = ep.states.first().map_or(0, Vec::len);
        let rows = |v: &[Vec<f32>], cols: usize| {
            Array2::from_shape_vec((v.len(), cols), v.iter().flatten().copied().collect())
                .expect("rectangular")
        };
        Demo {
            seed: ep.seed,
            order: ep.order.clone(),
            success: ep.success,
            obs: rows(&ep.obs[..t], d),
            next_obs: rows(&ep.obs[1..], d),
            actions: Array2::from_shape_vec((t, 7), ep.actions.iter().flat_map(|a| a.0).collect())
                .expect("7 per action"),
            executed_actions: (ep.executed != ep.actions).then(|| {
                Array2::from_shape_vec((t, 7), ep.executed.iter().flat_map(|a| a.0).collect())
                    .expect("7 per action")
            }),
            rewards: Array1::from(ep.rewards.clone()),
            dones: ep.dones.iter().map(|&b| b as u8).collect(),
            successes: ep.successes.iter().map(|&b| b as u8).collect(),
            phase: ep.phases.iter().map(|p| p.index()).collect(),
            active: Array1::from(ep.actives.clone()),
            states: Array2::from_shape_vec((t, s), ep.states.iter().flatten().copied().collect())
                .expect("rectangular states"),
        }
    }
}
