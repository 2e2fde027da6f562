//! Demonstrations as an offline replay buffer of n-step transitions (RLPD-style mixing).
//!
//! Each demo of the HDF5 dataset becomes transitions with the actions the demo actually executed
//! (`executed_actions` when collected with action noise, else the labels), normalised by the
//! agent's action normaliser; the base action at each state is approximated by the expert's
//! label there (the frozen base was cloned from those labels; running the base on every demo
//! state would cost one chunk sample per state). Rewards follow the run's reward mode: the stored
//! shaped rewards, or the success bonus alone for `sparse`. A demo whose last step is a success
//! ended by termination; any other ended by the time limit.

use std::path::Path;

use ndarray::Axis;
use wiresort_dataset::DemoFile;
use wiresort_env::{EnvConfig, ObsLayout, RewardMode};
use wiresort_policy::{NormKind, Normalizer};

use crate::error::RlError;
use crate::nstep::{Recorded, episode_transitions};
use crate::replay::Replay;

/// The demonstrations, ready for training.
#[derive(Debug)]
pub struct Offline {
    /// The transitions (normalised observations).
    pub buffer: Replay,
    /// Observation normaliser fitted on every demo step (z-score).
    pub obs_norm: Normalizer,
    /// Observation layout of the dataset.
    pub layout: ObsLayout,
    /// The env config the demos were collected with.
    pub env_config: EnvConfig,
    /// Demos read.
    pub demos: usize,
}

fn rows(a: &ndarray::Array2<f32>) -> Vec<Vec<f32>> {
    a.axis_iter(Axis(0)).map(|r| r.to_vec()).collect()
}

fn actions(a: &ndarray::Array2<f32>, norm: &Normalizer) -> Vec<[f32; 7]> {
    a.axis_iter(Axis(0))
        .map(|r| {
            let mut v: [f32; 7] = r.as_slice().expect("contiguous").try_into().expect("7 actions");
            norm.normalize(&mut v);
            v.map(|x| x.clamp(-1.0, 1.0))
        })
        .collect()
}

/// Reads every demo of `path` into n-step transitions (n, γ) under `reward`; `action_norm` maps
/// env actions into the agent's action space.
pub fn load_offline(
    path: &Path,
    action_norm: &Normalizer,
    reward: RewardMode,
    n: usize,
    gamma: f64,
) -> Result<Offline, RlError> {
    let f = DemoFile::open(path)?;
    let meta = f.meta().clone();
    let demos: Vec<_> = (0..f.len()).map(|i| f.demo(i)).collect::<Result<_, _>>()?;
    let all: Vec<ndarray::ArrayView2<f32>> = demos.iter().map(|d| d.obs.view()).collect();
    let stacked = ndarray::concatenate(Axis(0), &all)
        .map_err(|e| RlError::Checkpoint { path: path.to_path_buf(), message: format!("/data: {e}") })?;
    let obs_norm = Normalizer::fit(NormKind::Zscore, stacked.view());
    let total: usize = demos.iter().map(|d| d.obs.nrows()).sum();
    let mut buffer = Replay::new(meta.obs_layout.dim(), total.max(1));
    let bonus = meta.env_config.success_bonus;
    for d in &demos {
        let norm_rows = |a: &ndarray::Array2<f32>| {
            let mut r = rows(a);
            for row in &mut r {
                obs_norm.normalize(row);
            }
            r
        };
        let (obs, next_obs) = (norm_rows(&d.obs), norm_rows(&d.next_obs));
        let base = actions(&d.actions, action_norm);
        let action = actions(d.executed_actions.as_ref().unwrap_or(&d.actions), action_norm);
        let rewards: Vec<f64> = match reward {
            RewardMode::Shaped => d.rewards.iter().map(|&r| r as f64).collect(),
            RewardMode::Sparse => d.successes.iter().map(|&s| if s == 1 { bonus } else { 0.0 }).collect(),
        };
        let terminal = d.successes.last() == Some(&1) && meta.env_config.terminate_on_success;
        let ep = Recorded {
            obs: &obs,
            next_obs: &next_obs,
            base: &base,
            action: &action,
            rewards: &rewards,
            terminal,
        };
        for t in episode_transitions(&ep, n, gamma) {
            buffer.push(&t);
        }
    }
    Ok(Offline { buffer, obs_norm, layout: meta.obs_layout, env_config: meta.env_config, demos: demos.len() })
}
