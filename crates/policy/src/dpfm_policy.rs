//! The DPFM-BC policy: samples an action chunk by Euler integration of the learned velocity
//! field, executes its first E actions, then re-plans.
//!
//! Shape timeline of [`DpfmPolicy::act`] at a re-planning step: observation (D) → [+ phase and
//! active one-hots from the phase tracker] → normalised input (1, D') → noise a₀ (1, H, 7) from
//! the episode's seeded stream → I Euler steps of the U-Net → chunk (1, H, 7) in [−1, 1] → first E
//! actions de-normalised and queued. Between re-plans the queue is popped; the phase tracker still
//! sees every observation. As a [`PolicyBatch`] of K episodes, the B episodes that re-plan in a
//! step are sampled together: inputs (B, D'), noise (B, H, 7).

use std::collections::VecDeque;
use std::path::Path;

use tch::{Device, Kind, Tensor, nn};
use wiresort_env::Rng;

use crate::batch::PolicyBatch;
use crate::checkpoint::{META, ModelConfig, load_meta, load_weights};
use crate::chunks::ChunkConfig;
use crate::conv::ConvPath;
use crate::dpfm::UnetVelocity;
use crate::error::PolicyError;
use crate::flow::euler_sample;
use crate::policy::{InputPipeline, Policy};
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

/// One episode's state: input pipeline (phase tracker), noise stream, queued actions.
#[derive(Debug)]
struct Episode {
    io: InputPipeline,
    rng: Rng,
    queue: VecDeque<[f32; 7]>,
    /// The episode's draw under [`NoiseMode::Episode`] (H·7 values), made at the first re-plan.
    episode_noise: Option<Vec<f32>>,
}

impl Episode {
    fn reset(&mut self, seed: u64) {
        self.io.reset();
        self.queue.clear();
        self.rng = Rng::from_seed(seed);
        self.episode_noise = None;
    }

    /// The initial noise a₀ of the next re-plan (`n` = H·7 values).
    fn next_noise(&mut self, mode: NoiseMode, n: usize) -> Vec<f32> {
        let rng = &mut self.rng;
        let mut draw = || (0..n).map(|_| rng.normal() as f32).collect::<Vec<f32>>();
        match mode {
            NoiseMode::Fresh => draw(),
            NoiseMode::Episode => self.episode_noise.get_or_insert_with(draw).clone(),
            NoiseMode::Zero => vec![0.0; n],
        }
    }
}

/// DPFM-BC policy loaded from a checkpoint directory: one network and K ≥ 1 episodes (one as a
/// [`Policy`], K as a [`PolicyBatch`], whose re-planning episodes share one batched sampling).
pub struct DpfmPolicy {
    _vs: nn::VarStore,
    net: Unet1d,
    chunk: ChunkConfig,
    device: Device,
    noise_mode: NoiseMode,
    /// Library convs for one episode (bit-identical to the committed evaluations), matmul convs
    /// for a batch (see [`crate::conv`]).
    conv_path: ConvPath,
    episodes: Vec<Episode>,
}

impl std::fmt::Debug for DpfmPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DpfmPolicy")
            .field("io", &self.episodes[0].io)
            .field("chunk", &self.chunk)
            .field("episodes", &self.episodes.len())
            .finish()
    }
}

impl DpfmPolicy {
    /// Loads `dir` (`checkpoint.json` + `model.safetensors`, EMA weights) onto `device`.
    pub fn load(dir: &Path, device: Device) -> Result<Self, PolicyError> {
        Self::load_batch(dir, device, 1)
    }

    /// Loads `dir` with `k ≥ 1` episodes (see [`PolicyBatch`]).
    pub fn load_batch(dir: &Path, device: Device, k: usize) -> Result<Self, PolicyError> {
        let meta = load_meta(dir)?;
        meta.check_single(dir)?;
        let ModelConfig::Dpfm(model) = &meta.model else {
            return Err(PolicyError::Checkpoint {
                path: dir.join(META),
                message: "`model` is not a DPFM policy".into(),
            });
        };
        let (unet, chunk) = (model.unet.clone(), model.chunk);
        unet.validate().map_err(|message| PolicyError::Checkpoint { path: dir.join(META), message })?;
        let episodes = (0..k.max(1))
            .map(|_| -> Result<Episode, PolicyError> {
                let mut io = InputPipeline::new(meta.clone(), dir);
                io.use_attached_detector()?;
                Ok(Episode { io, rng: Rng::from_seed(0), queue: VecDeque::new(), episode_noise: None })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut vs = nn::VarStore::new(device);
        let (input, blocks) = (episodes[0].io.input_dim(), Some(meta.obs_layout.object_blocks()));
        let net = crate::fit::init_locked(|| Unet1d::with_objects(&vs.root(), 7, input, &unet, blocks));
        load_weights(&mut vs, dir)?;
        let conv_path = if k > 1 { ConvPath::Matmul } else { ConvPath::Library };
        Ok(Self { _vs: vs, net, chunk, device, noise_mode: NoiseMode::Fresh, conv_path, episodes })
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
        for e in &mut self.episodes {
            e.episode_noise = None;
        }
    }

    /// The input pipeline (metadata, layout check).
    pub fn io(&self) -> &InputPipeline {
        &self.episodes[0].io
    }

    /// Samples one chunk per row of `x` (B rows of D' normalised inputs) from the initial noise
    /// `noise` (B rows of H·7): (B) chunks of (H) de-normalised actions.
    fn sample_chunks(&self, x: &[Vec<f32>], noise: &[Vec<f32>]) -> Result<Vec<Vec<[f32; 7]>>, PolicyError> {
        let (b, h) = (x.len() as i64, self.chunk.horizon);
        let out = tch::no_grad(|| {
            let a0 = Tensor::from_slice(&noise.concat()).view([b, h as i64, 7]).to_device(self.device);
            let cond = Tensor::from_slice(&x.concat()).view([b, -1]).to_device(self.device);
            euler_sample(&UnetVelocity(&self.net, self.conv_path), &a0, &cond, self.chunk.steps)
                .to_kind(Kind::Float)
                .to_device(Device::Cpu)
        });
        let len = x.len() * h * 7;
        let mut flat = vec![0f32; len];
        out.view([-1]).f_copy_data(&mut flat, len)?;
        let io = &self.episodes[0].io;
        Ok(flat
            .chunks_exact(h * 7)
            .map(|c| c.chunks_exact(7).map(|a| io.output(a.try_into().expect("7 values"))).collect())
            .collect())
    }
}

impl PolicyBatch for DpfmPolicy {
    fn len(&self) -> usize {
        self.episodes.len()
    }

    fn reset(&mut self, i: usize, seed: u64) {
        self.episodes[i].reset(seed);
    }

    fn act(&mut self, obs: &[Option<&[f32]>]) -> Result<Vec<Option<[f32; 7]>>, PolicyError> {
        crate::batch::check_len(obs.len(), self.episodes.len())?;
        let (mode, n) = (self.noise_mode, self.chunk.horizon * 7);
        let (mut replan, mut x, mut noise) = (Vec::new(), Vec::new(), Vec::new());
        for (i, (e, o)) in self.episodes.iter_mut().zip(obs).enumerate() {
            if let Some(o) = o {
                let input = e.io.input(o)?;
                if e.queue.is_empty() {
                    replan.push(i);
                    x.push(input);
                    noise.push(e.next_noise(mode, n));
                }
            }
        }
        if !replan.is_empty() {
            let chunks = self.sample_chunks(&x, &noise)?;
            for (i, c) in replan.into_iter().zip(chunks) {
                self.episodes[i].queue.extend(c.into_iter().take(self.chunk.exec));
            }
        }
        Ok(self
            .episodes
            .iter_mut()
            .zip(obs)
            .map(|(e, o)| o.map(|_| e.queue.pop_front().expect("a chunk has at least one action")))
            .collect())
    }

    fn action_norm(&self) -> &crate::normalizer::Normalizer {
        &self.episodes[0].io.meta.action_norm
    }

    fn gripper_levels(&self) -> Option<&crate::GripperLevels> {
        self.episodes[0].io.meta.gripper_levels.as_ref()
    }
}

impl Policy for DpfmPolicy {
    fn action_norm(&self) -> &crate::normalizer::Normalizer {
        PolicyBatch::action_norm(self)
    }

    fn gripper_levels(&self) -> Option<&crate::GripperLevels> {
        PolicyBatch::gripper_levels(self)
    }

    fn set_phase_source(&mut self, source: &crate::PhaseSourceSpec) -> Result<(), PolicyError> {
        self.episodes.iter_mut().try_for_each(|e| e.io.set_phase_source(source))
    }

    fn reset(&mut self, seed: u64) {
        self.episodes[0].reset(seed);
    }

    /// The first episode's action (a single-episode policy).
    fn act(&mut self, obs: &[f32]) -> Result<[f32; 7], PolicyError> {
        let mut all: Vec<Option<&[f32]>> = vec![None; self.episodes.len()];
        all[0] = Some(obs);
        Ok(PolicyBatch::act(self, &all)?[0].expect("episode 0 acted"))
    }
}
