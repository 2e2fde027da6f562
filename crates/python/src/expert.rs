//! The scripted expert and the observation-driven phase tracker.

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use wiresort_oracle::OracleConfig;

use crate::env::{Env, parse_config};
use crate::errors::value_error;

/// The scripted 8-phase expert for the episode an `Env` was just reset to (make one per
/// episode, right after `reset`). It acts from privileged simulator state, as in collection.
#[pyclass(module = "wiresort._native", unsendable)]
pub struct Expert {
    inner: wiresort_oracle::Expert,
}

#[pymethods]
impl Expert {
    /// The expert handling the objects of `env` in `order` (a permutation of 0..N; default
    /// 0, 1, …). On wires the physical order (the wire on top first) takes precedence where the
    /// layout demands it, as in `wiresort collect`.
    #[new]
    #[pyo3(signature = (env, order = None))]
    fn new(env: PyRef<'_, Env>, order: Option<Vec<usize>>) -> PyResult<Self> {
        let n = env.env.config().objects;
        let order = order.unwrap_or_else(|| (0..n).collect());
        let mut sorted = order.clone();
        sorted.sort_unstable();
        if sorted != (0..n).collect::<Vec<_>>() {
            return Err(PyValueError::new_err(format!("order {order:?} is not a permutation of 0..{n}")));
        }
        Ok(Self { inner: wiresort_oracle::Expert::for_episode(&order, &env.env) })
    }

    /// `(action, phase, active)`: the action (float32 (7,)) for `env`'s current state, the
    /// phase's name and the object being handled.
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        env: PyRef<'py, Env>,
    ) -> (Bound<'py, PyArray1<f32>>, &'static str, usize) {
        let s = self.inner.act(&env.env.privileged());
        (PyArray1::from_vec(py, s.action.0.to_vec()), s.phase.name(), s.active)
    }

    /// Whether every object has been handled.
    #[getter]
    fn complete(&self) -> bool {
        self.inner.complete()
    }
}

/// The phase tracker: the expert's phase machine fed observations only (what `obs+phase`
/// policies condition on). Call `update` once per observation, in order; `reset` between
/// episodes.
#[pyclass(module = "wiresort._native", unsendable)]
pub struct PhaseTracker {
    cfg: wiresort_env::EnvConfig,
    inner: wiresort_oracle::PhaseTracker,
}

#[pymethods]
impl PhaseTracker {
    /// A tracker for observations of the task `config_json` describes.
    #[new]
    fn new(config_json: &str) -> PyResult<Self> {
        let cfg = parse_config(config_json)?;
        let inner = wiresort_oracle::PhaseTracker::for_env(OracleConfig::for_env(&cfg), &cfg, None);
        Ok(Self { cfg, inner })
    }

    /// Forgets the episode.
    fn reset(&mut self) {
        self.inner =
            wiresort_oracle::PhaseTracker::for_env(OracleConfig::for_env(&self.cfg), &self.cfg, None);
    }

    /// `(phase, active)` of the step whose observation is `obs` (float32 (D,)).
    fn update(&mut self, obs: PyReadonlyArray1<'_, f32>) -> PyResult<(&'static str, usize)> {
        let obs = obs.as_slice().map_err(|e| PyValueError::new_err(e.to_string()))?;
        let (phase, active) = self.inner.update(obs).map_err(value_error)?;
        Ok((phase.name(), active))
    }
}
