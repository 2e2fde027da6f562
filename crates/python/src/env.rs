//! `Env` and `VecEnv`: the task's environments for Python.

use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use wiresort_env::{Action, EnvConfig, EnvError, StepInfo, WireSortEnv};
use wiresort_oracle::{OracleConfig, PhaseTracker};
use wiresort_sim::render::Renderer;

use crate::errors::value_error;

/// A validated configuration from its JSON text (the `wiresort.make_config` output).
pub fn parse_config(config_json: &str) -> PyResult<EnvConfig> {
    EnvConfig::from_json(config_json).map_err(value_error)
}

/// A NumPy shape as Python prints it: `(7,)`, `(3, 7)`.
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")),
    }
}

/// A 1-D float32 action array as an [`Action`] (7 finite values), with the env's messages.
pub fn action_from(a: &PyReadonlyArrayDyn<'_, f32>) -> PyResult<Action> {
    if a.ndim() != 1 {
        return Err(PyValueError::new_err(format!(
            "action has shape {}, expected (7,) (dx, dy, dz, droll, dpitch, dyaw, grip)",
            shape_text(a.shape())
        )));
    }
    let v = a.as_slice().map_err(|e| PyValueError::new_err(e.to_string()))?;
    let action = Action::from_slice(v).map_err(value_error)?;
    action.check_finite().map_err(value_error)?;
    Ok(action)
}

/// Fills `info` with a step's diagnostics: `step`, `placed` (N bools), `pos_errors` and
/// `yaw_errors` (N floats, m and rad), `taut` (wires pulled taut) and `divergence` (message or
/// `None`).
fn put_step_info(info: &Bound<'_, PyDict>, i: &StepInfo) -> PyResult<()> {
    info.set_item("step", i.step)?;
    info.set_item("placed", i.placed.clone())?;
    info.set_item("pos_errors", i.placement_errors.iter().map(|e| e.pos).collect::<Vec<_>>())?;
    info.set_item("yaw_errors", i.placement_errors.iter().map(|e| e.yaw).collect::<Vec<_>>())?;
    info.set_item("taut", i.taut.clone())?;
    info.set_item("divergence", i.divergence.clone())?;
    Ok(())
}

/// One environment of the task (sticks or wires), with the phase tracker's labels in `info`.
///
/// `reset(seed)` gives the same observation as `WireSortEnv::reset(seed)` in Rust and as
/// `wiresort env rollout --seed`; `step(action)` takes a float32 array of shape (7,).
#[pyclass(module = "wiresort._native", unsendable)]
pub struct Env {
    pub(crate) env: WireSortEnv,
    tracker: PhaseTracker,
    renderer: Option<(Renderer, wiresort_sim::viewpoint::ViewPoint)>,
}

impl Env {
    fn tracker_for(cfg: &EnvConfig) -> PhaseTracker {
        PhaseTracker::for_env(OracleConfig::for_env(cfg), cfg, None)
    }

    /// Puts the tracker's labels of `obs` into `info` (`phase` name, `active` object).
    fn put_phase(&mut self, info: &Bound<'_, PyDict>, obs: &[f32]) -> PyResult<()> {
        let (phase, active) = self.tracker.update(obs).map_err(value_error)?;
        info.set_item("phase", phase.name())?;
        info.set_item("active", active)?;
        Ok(())
    }
}

#[pymethods]
impl Env {
    /// An environment over the configuration `config_json` (JSON of `EnvConfig`).
    #[new]
    fn new(config_json: &str) -> PyResult<Self> {
        let cfg = parse_config(config_json)?;
        let tracker = Self::tracker_for(&cfg);
        Ok(Self { env: WireSortEnv::new(cfg).map_err(value_error)?, tracker, renderer: None })
    }

    /// Observation size D.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.env.obs_dim()
    }

    /// Action size (7).
    #[getter]
    fn action_dim(&self) -> usize {
        self.env.action_dim()
    }

    /// The observation index map: `[(name, start, length), ...]` in order.
    fn obs_fields(&self) -> Vec<(String, usize, usize)> {
        self.env.obs_index_map().fields().iter().map(|f| (f.name.clone(), f.start, f.end - f.start)).collect()
    }

    /// The resolved configuration as JSON.
    fn config_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.env.config().resolved()).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Starts the episode with reset seed `seed`; returns `(obs, info)`, obs float32 (D,).
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        let env = &mut self.env;
        let obs = py.detach(|| env.reset(seed)).map_err(value_error)?;
        self.tracker = Self::tracker_for(self.env.config());
        let info = PyDict::new(py);
        self.put_phase(&info, &obs)?;
        Ok((PyArray1::from_vec(py, obs), info))
    }

    /// One control step: `(obs, reward, terminated, truncated, info)`; `info` has `success`,
    /// per-object `placed`, `pos_errors` (m), `yaw_errors` (rad), the tracker's `phase` and
    /// `active` object for the new observation, `taut` and `divergence`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArrayDyn<'py, f32>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f64, bool, bool, Bound<'py, PyDict>)> {
        let action = action_from(&action)?;
        let env = &mut self.env;
        let step = py.detach(|| env.step(&action)).map_err(value_error)?;
        let info = PyDict::new(py);
        info.set_item("success", step.success)?;
        put_step_info(&info, &step.info)?;
        self.put_phase(&info, &step.obs)?;
        Ok((PyArray1::from_vec(py, step.obs), step.reward, step.terminated, step.truncated, info))
    }

    /// An RGB frame of the current state, uint8 (height, width, 3), from MuJoCo's offscreen
    /// renderer (EGL; headless), seen from `camera`: one of the task's cameras (wires: `front`,
    /// the default, `top`, `side`; sticks: `front`), as `wiresort render --camera`.
    #[pyo3(signature = (width = 480, height = 360, camera = None))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        width: usize,
        height: usize,
        camera: Option<&str>,
    ) -> PyResult<Bound<'py, PyArrayDyn<u8>>> {
        let view = self.env.config().task.camera_view(camera).map_err(PyValueError::new_err)?;
        if self.renderer.as_ref().is_none_or(|(r, v)| r.size() != (width, height) || *v != view) {
            let r = Renderer::new(self.env.physics(), width, height, view).map_err(value_error)?;
            self.renderer = Some((r, view));
        }
        let (renderer, _) = self.renderer.as_mut().expect("made above");
        let rgb = renderer.frame(self.env.physics_mut()).map_err(value_error)?;
        PyArray1::from_vec(py, rgb).reshape(vec![height, width, 3])
    }

    /// Control steps taken in the current episode.
    #[getter]
    fn elapsed(&self) -> usize {
        self.env.elapsed()
    }
}

/// K environments stepped in parallel by Rust threads (the GIL released), with same-step
/// autoreset: when an episode ends, `step` returns the next episode's first observation and the
/// final one separately.
///
/// Environment `i`'s `k`-th episode resets with `episode_seed(run_seed, i, k)`, whatever the
/// number of threads.
#[pyclass(module = "wiresort._native", unsendable)]
pub struct VecEnv {
    inner: wiresort_env::VecEnv,
    obs_dim: usize,
    objects: usize,
}

/// What `VecEnv.step` returns: obs (K, D), rewards (K,), terminated (K,), truncated (K,),
/// success (K,), final_obs (K, D) (rows of envs that did not finish are zero), placed (K, N),
/// pos_errors (K, N), yaw_errors (K, N).
type VecStepArrays<'py> = (
    Bound<'py, PyArrayDyn<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArrayDyn<f32>>,
    Bound<'py, PyArrayDyn<bool>>,
    Bound<'py, PyArrayDyn<f64>>,
    Bound<'py, PyArrayDyn<f64>>,
);

#[pymethods]
impl VecEnv {
    /// `num_envs` environments over `config_json` on `threads` threads (0: one per core).
    #[new]
    #[pyo3(signature = (config_json, num_envs, threads = 0))]
    fn new(config_json: &str, num_envs: usize, threads: usize) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        let cfg = parse_config(config_json)?;
        let inner = wiresort_env::VecEnv::new(cfg, num_envs, threads).map_err(value_error)?;
        let obs_dim = inner.env(0).obs_dim();
        let objects = inner.env(0).config().objects;
        Ok(Self { inner, obs_dim, objects })
    }

    /// Number of environments K.
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }

    /// Threads stepping them.
    #[getter]
    fn threads(&self) -> usize {
        self.inner.threads()
    }

    /// Observation size D.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Episode counter of each environment.
    fn episodes(&self) -> Vec<u64> {
        self.inner.episodes()
    }

    /// Resets every environment to episode 0 of run seed `seed`; observations float32 (K, D).
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let inner = &mut self.inner;
        let obs = py.detach(|| inner.reset_with_seed(seed)).map_err(value_error)?;
        let k = obs.len();
        PyArray1::from_vec(py, obs.concat()).reshape(vec![k, self.obs_dim])
    }

    /// Steps every environment with its row of `actions`, float32 (K, 7); see [`VecStepArrays`].
    /// Every row is checked before any environment steps.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArrayDyn<'py, f32>,
    ) -> PyResult<VecStepArrays<'py>> {
        let k = self.inner.num_envs();
        if actions.shape() != [k, wiresort_env::ACTION_DIM] {
            return Err(PyValueError::new_err(format!(
                "actions have shape {}, expected ({k}, 7): one row per environment",
                shape_text(actions.shape())
            )));
        }
        let flat = actions.as_slice().map_err(|e| PyValueError::new_err(e.to_string()))?;
        let acts = flat
            .chunks(wiresort_env::ACTION_DIM)
            .map(|row| {
                let a = Action::from_slice(row)?;
                a.check_finite()?;
                Ok(a)
            })
            .collect::<Result<Vec<_>, EnvError>>()
            .map_err(value_error)?;
        let inner = &mut self.inner;
        let steps = py.detach(|| inner.step(&acts)).map_err(value_error)?;
        let (d, n) = (self.obs_dim, self.objects);
        let mut obs = Vec::with_capacity(k * d);
        let mut final_obs = vec![0f32; k * d];
        let (mut placed, mut pos, mut yaw) = (Vec::new(), Vec::new(), Vec::new());
        for (i, s) in steps.iter().enumerate() {
            match &s.reset_obs {
                Some(first) => {
                    obs.extend_from_slice(first);
                    final_obs[i * d..(i + 1) * d].copy_from_slice(&s.step.obs);
                }
                None => obs.extend_from_slice(&s.step.obs),
            }
            placed.extend_from_slice(&s.step.info.placed);
            pos.extend(s.step.info.placement_errors.iter().map(|e| e.pos));
            yaw.extend(s.step.info.placement_errors.iter().map(|e| e.yaw));
        }
        let col = |f: fn(&wiresort_env::VecStep) -> bool| steps.iter().map(f).collect::<Vec<bool>>();
        Ok((
            PyArray1::from_vec(py, obs).reshape(vec![k, d])?,
            PyArray1::from_vec(py, steps.iter().map(|s| s.step.reward).collect()),
            PyArray1::from_vec(py, col(|s| s.step.terminated)),
            PyArray1::from_vec(py, col(|s| s.step.truncated)),
            PyArray1::from_vec(py, col(|s| s.step.success)),
            PyArray1::from_vec(py, final_obs).reshape(vec![k, d])?,
            PyArray1::from_vec(py, placed).reshape(vec![k, n])?,
            PyArray1::from_vec(py, pos).reshape(vec![k, n])?,
            PyArray1::from_vec(py, yaw).reshape(vec![k, n])?,
        ))
    }
}

/// Reset seed of episode `episode` of environment `env_index` of a `VecEnv` with run seed
/// `run_seed`.
#[pyfunction]
pub fn episode_seed(run_seed: u64, env_index: usize, episode: u64) -> u64 {
    wiresort_env::episode_seed(run_seed, env_index, episode)
}
