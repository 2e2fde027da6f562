//! `dataset replay`: restore a demo's first simulator state, re-apply its actions, and measure
//! how far the observations and states drift from the recorded ones (0 for an exact replay).

use serde::Serialize;
use wiresort_env::{Action, WireSortEnv};

use crate::error::DatasetError;
use crate::reader::DemoFile;

/// Result of replaying one demo.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayReport {
    /// Demo index.
    pub demo: usize,
    /// Steps replayed.
    pub steps: usize,
    /// Largest |replayed − recorded| over all next-observation values.
    pub max_obs_deviation: f64,
    /// Largest |replayed − recorded| over all simulator state values.
    pub max_state_deviation: f64,
    /// Whether the replayed episode ends in success like the recorded one.
    pub success_matches: bool,
}

/// Replays demo `i` of `file`.
pub fn replay(file: &DemoFile, i: usize) -> Result<ReplayReport, DatasetError> {
    let demo = file.demo(i)?;
    let mut env = WireSortEnv::new(file.meta().env_config.clone())?;
    let mut max_obs: f64 = 0.0;
    let mut max_state: f64 = 0.0;
    let mut last_success = false;
    if demo.is_empty() {
        return Ok(ReplayReport {
            demo: i,
            steps: 0,
            max_obs_deviation: 0.0,
            max_state_deviation: 0.0,
            success_matches: true,
        });
    }
    let first = demo.states.row(0).to_vec();
    let obs0 = env.restore(&first)?;
    for (a, b) in obs0.iter().zip(demo.obs.row(0)) {
        max_obs = max_obs.max((*a as f64 - *b as f64).abs());
    }
    for t in 0..demo.len() {
        let state = env.sim_state();
        for (a, b) in state.iter().zip(demo.states.row(t)) {
            max_state = max_state.max((a - b).abs());
        }
        let executed = demo.executed_actions.as_ref().unwrap_or(&demo.actions);
        let action = Action::from_slice(&executed.row(t).to_vec())?;
        let step = env.step(&action)?;
        for (a, b) in step.obs.iter().zip(demo.next_obs.row(t)) {
            max_obs = max_obs.max((*a as f64 - *b as f64).abs());
        }
        last_success = step.success;
        if step.done() {
            break;
        }
    }
    Ok(ReplayReport {
        demo: i,
        steps: demo.len(),
        max_obs_deviation: max_obs,
        max_state_deviation: max_state,
        success_matches: last_success == demo.success,
    })
}
