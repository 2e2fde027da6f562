//! The DPFM-BC policy: samples an action chunk by Euler integration of the learned velocity
//! field, executes its first E actions, then re-plans.
//!
//! Shape timeline of [`DpfmPolicy::act`] at a re-planning step: observation (D) → [+ phase and
//! active one-hots from the phase tracker] → normalised input (1, D') → noise a₀ (1, H, 7) from
//! the episode's seeded stream → I Euler steps of the U-Net → chunk (1, H, 7) in [−1, 1] → first E
//! actions de-normalised and queued. Between re-plans the queue is popped; the phase tracker still
//! sees every observation.

use std::collections::VecDeque;
use std::path::Path;

use tch::{Device, Kind, Tensor, nn};
use wiresort_env::Rng;

use crate::checkpoint::{META, ModelConfig, load_meta};
use crate::chunks::ChunkConfig;
use crate::error::PolicyError;
use crate::flow::euler_sample;
use crate::policy::{InputPipeline, Policy, load_weights};
use crate::unet::Unet1d;

/// Where the initial noise a₀ (H, 7) of each re-plan comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseMode {
    /// A fresh draw from the episode's seeded stream at every re-plan (the sampler as trained).
    #[default]
    Fresh,
    /// One draw per episode, reused at every re-plan: the chunk becomes a deterministic, smooth
    /// function of the observation, so consecutive re-plans cannot switch between modes.
    Episode,
    /// a₀ = 0 at every re-plan (the flow from the mean of the prior).
    Zero,
}

/// DPFM-BC policy loaded from a checkpoint directory.
pub struct DpfmPolicy {
    _vs: nn::VarStore,
    net: Unet1d,
    io: InputPipeline,
    chunk: ChunkConfig,
    rng: Rng,
    queue: VecDeque<[f32; 7]>,
    device: Device,
    noise_mode: NoiseMode,
    /// The episode's draw under [`NoiseMode::Episode`] (H·7 values), made at the first re-plan.
    episode_noise: Option<Vec<f32>>,
}

impl std::fmt::Debug for DpfmPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DpfmPolicy").field("io", &self.io).field("chunk", &self.chunk).finish()
    }
}

impl DpfmPolicy {
    /// Loads `dir` (`checkpoint.json` + `model.safetensors`, EMA weights) onto `device`.
    pub fn load(dir: &Path, device: Device) -> Result<Self, PolicyError> {
        let meta = load_meta(dir)?;
        let ModelConfig::Dpfm(model) = &meta.model else {
            return Err(PolicyError::Checkpoint {
                path: dir.join(META),
                message: "`model` is not a DPFM policy".into(),
            });
        };
        let (unet, chunk) = (model.unet.clone(), model.chunk);
        unet.validate().map_err(|message| PolicyError::Checkpoint { path: dir.join(META), message })?;
        let mut io = InputPipeline::new(meta, dir);
        io.use_attached_detector()?;
        let mut vs = nn::VarStore::new(device);
        let net = crate::fit::init_locked(|| Unet1d::new(&vs.root(), 7, io.input_dim(), &unet));
        load_weights(&mut vs, dir)?;
        Ok(Self {
            _vs: vs,
            net,
            io,
            chunk,
            rng: Rng::from_seed(0),
            queue: VecDeque::new(),
            device,
            noise_mode: NoiseMode::Fresh,
            episode_noise: None,
        })
    }

    /// Executes `exec` actions per chunk and integrates with `steps` Euler steps instead of the
    /// trained config (the horizon stays: the network was trained for it); for sweeps.
    pub fn set_execution(&mut self, exec: Option<usize>, steps: Option<usize>) -> Result<(), PolicyError> {
        let c = ChunkConfig {
            exec: exec.unwrap_or(self.chunk.exec),
            steps: steps.unwrap_or(self.chunk.steps),
            ..self.chunk
        };
        if c.exec == 0 || c.exec > c.horizon || c.steps == 0 {
            return Err(PolicyError::Invalid(format!(
                "cannot execute {} of {} actions per chunk with {} Euler steps (need 1 ≤ exec ≤ horizon, steps ≥ 1)",
                c.exec, c.horizon, c.steps
            )));
        }
        self.chunk = c;
        Ok(())
    }

    /// Chooses where each re-plan's initial noise comes from (default [`NoiseMode::Fresh`]).
    pub fn set_noise(&mut self, mode: NoiseMode) {
        self.noise_mode = mode;
        self.episode_noise = None;
    }

    /// The initial noise a₀ of the next re-plan (H·7 values).
    fn next_noise(&mut self) -> Vec<f32> {
        let n = self.chunk.horizon * 7;
        let rng = &mut self.rng;
        let mut draw = || (0..n).map(|_| rng.normal() as f32).collect::<Vec<f32>>();
        match self.noise_mode {
            NoiseMode::Fresh => draw(),
            NoiseMode::Episode => self.episode_noise.get_or_insert_with(draw).clone(),
            NoiseMode::Zero => vec![0.0; n],
        }
    }

    /// The input pipeline (metadata, layout check).
    pub fn io(&self) -> &InputPipeline {
        &self.io
    }

    /// Samples one chunk for normalised input `x` (D'): (H) actions, de-normalised.
    pub fn sample_chunk(&mut self, x: &[f32]) -> Result<Vec<[f32; 7]>, PolicyError> {
        let h = self.chunk.horizon;
        let noise = self.next_noise();
        let out = tch::no_grad(|| {
            let a0 = Tensor::from_slice(&noise).view([1, h as i64, 7]).to_device(self.device);
            let cond = Tensor::from_slice(x).view([1, x.len() as i64]).to_device(self.device);
            euler_sample(&self.net, &a0, &cond, self.chunk.steps).to_kind(Kind::Float).to_device(Device::Cpu)
        });
        let mut flat = vec![0f32; h * 7];
        out.view([-1]).f_copy_data(&mut flat, h * 7)?;
        Ok(flat.chunks_exact(7).map(|c| self.io.output(c.try_into().expect("7 values"))).collect())
    }
}

impl Policy for DpfmPolicy {
    fn action_norm(&self) -> &crate::normalizer::Normalizer {
        &self.io.meta.action_norm
    }

    fn gripper_levels(&self) -> Option<&crate::GripperLevels> {
        self.io.meta.gripper_levels.as_ref()
    }

    fn set_phase_source(&mut self, source: &crate::PhaseSourceSpec) -> Result<(), PolicyError> {
        self.io.set_phase_source(source)
    }

    fn reset(&mut self, seed: u64) {
        self.io.reset();
        self.queue.clear();
        self.rng = Rng::from_seed(seed);
        self.episode_noise = None;
    }

    fn act(&mut self, obs: &[f32]) -> Result<[f32; 7], PolicyError> {
        let x = self.io.input(obs)?;
        if self.queue.is_empty() {
            let chunk = self.sample_chunk(&x)?;
            self.queue.extend(chunk.into_iter().take(self.chunk.exec));
        }
        Ok(self.queue.pop_front().expect("a chunk has at least one action"))
    }
}
