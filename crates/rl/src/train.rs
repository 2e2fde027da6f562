//! The online training loop shared by residual TD3 and SAC.
//!
//! Per env step (for each of K environments): base action at s_t → actor residual (+ exploration)
//! → clip(base + α·residual) → env step → n-step accumulator → online replay. Then
//! `critic_updates` critic updates per collected transition on minibatches mixing
//! `offline_frac` demonstrations, and after `warmup_steps` one actor update every `actor_every`
//! steps. Every `log_every` steps a [`TrainRecord`] goes to `metrics.jsonl`; every `eval_every`
//! steps the current policy is saved and evaluated ([`EvalRecord`]).
//!
//! Resumable state: at the first moment after every `checkpoint_every` env steps when every
//! environment has finished its episode (finished ones wait), `train_state.safetensors` (agent,
//! optimiser moments, online replay) and `train_state.json` (step counters, RNG states, the open
//! logging window, the length of `metrics.jsonl`) are written atomically. `--resume` restarts from
//! there: the continuation equals an uninterrupted run.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;
use tch::{Device, Tensor};
use wiresort_env::rng::derive_seed;
use wiresort_env::{Action, EnvConfig, Rng, WireSortEnv};
use wiresort_io::{Kept, MetricsLog};
use wiresort_policy::fit::{seeded_init, write_or_check_config};
use wiresort_policy::{Normalizer, PolicyBatch, load_policy_batch};

use crate::agent::Agent;
use crate::config::{Algo, RlConfig};
use crate::error::{RlError, io};
use crate::nstep::{NStep, StepRecord};
use crate::offline::{Offline, load_offline};
use crate::policy::{RlPolicyMeta, base_batch_normalised, copy_base, executed_action, save_policy};
use crate::records::Window;
pub use crate::records::{EvalRecord, HIST_BINS, Record, TrainRecord};
use crate::replay::{Replay, mixed_batch};
use crate::run_state::{Progress, load_state, save_state};
pub use crate::run_state::{STATE, STATE_JSON};
use crate::workers::{Worker, step_workers};

/// Metrics log.
pub const METRICS: &str = wiresort_io::metrics::METRICS_JSONL;
/// Config fields that `--resume` may change: how long the run goes on, how often it logs and
/// evaluates, and its thread count (a resumed run with another thread count continues correctly
/// but not bit for bit). Extending a run continues from its last checkpoint.
pub const EXTENDABLE: &[&str] =
    &["rl.steps", "rl.log_every", "rl.eval_every", "rl.eval_episodes", "rl.threads"];

/// Inputs of a run.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// Demonstrations (offline buffer and observation normaliser).
    pub dataset: PathBuf,
    /// Frozen base policy (required for residual TD3, absent for SAC).
    pub base: Option<PathBuf>,
    /// Run directory.
    pub out: PathBuf,
    /// Hyper-parameters.
    pub config: RlConfig,
    /// Training device.
    pub device: Device,
    /// Continue from the run dir's training state.
    pub resume: bool,
    /// A learned phase detector for an `obs+phase` base (copied into `base/phase_detector`;
    /// `None`: the base's own source, the tracker unless it carries a detector).
    pub phase_detector: Option<PathBuf>,
}

/// What a finished run reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// Env steps done.
    pub env_steps: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// The last periodic evaluation, if any.
    pub last_eval: Option<EvalRecord>,
    /// Whether `on_record` stopped the run early.
    pub stopped: bool,
}

fn finite(what: &str, v: f64, step: u64) -> Result<(), RlError> {
    if v.is_finite() { Ok(()) } else { Err(RlError::NonFinite { what: what.into(), step }) }
}

/// Trains per `spec`; `on_record` sees every metrics record and may stop the run (resumable from
/// the last checkpoint).
pub fn train(
    spec: &RunSpec,
    on_record: &mut dyn FnMut(&Record) -> ControlFlow<()>,
) -> Result<RunSummary, RlError> {
    let mut t = Trainer::open(spec)?;
    while t.p.env_steps < t.cfg.steps {
        let collected = t.collect()?;
        t.learn(collected)?;
        let records = t.log_and_eval()?;
        if t.publish(&records, on_record)? {
            return Ok(t.summary(true));
        }
        t.checkpoint_when_due()?;
    }
    t.finish()
}

/// One online run in progress: its agent, buffers, environments and counters. Each loop
/// iteration is [`collect`](Self::collect) → [`learn`](Self::learn) →
/// [`log_and_eval`](Self::log_and_eval) → [`publish`](Self::publish) →
/// [`checkpoint_when_due`](Self::checkpoint_when_due).
struct Trainer {
    cfg: RlConfig,
    out: PathBuf,
    dev: Device,
    /// One batch of `envs` base episodes (residual TD3): the re-planning ones share each network
    /// call.
    base: Option<Box<dyn PolicyBatch>>,
    action_norm: Normalizer,
    offline: Offline,
    env_cfg: EnvConfig,
    meta: RlPolicyMeta,
    agent: Agent,
    online: Replay,
    p: Progress,
    metrics: MetricsLog,
    workers: Vec<Worker>,
    explore_rng: Rng,
    batch_rng: Rng,
    update_rng: Rng,
    last_eval: Option<EvalRecord>,
    window_start: Instant,
    /// A checkpoint is due: finished episodes wait until every environment has finished.
    draining: bool,
}

impl Trainer {
    /// Checks the run directory, copies the base (and its phase detector), writes or checks the
    /// config, builds the agent and the environments, and restores the state on `--resume`.
    fn open(spec: &RunSpec) -> Result<Self, RlError> {
        let cfg = spec.config.clone();
        cfg.validate()?;
        let out = &spec.out;
        std::fs::create_dir_all(out).map_err(io(out))?;
        if !spec.resume && out.join(STATE_JSON).exists() {
            return Err(RlError::Config(format!(
                "{} already holds a run; pass {} or use another {}",
                out.display(),
                wiresort_io::options::RESUME,
                wiresort_io::options::OUT
            )));
        }
        // Base policy and action space.
        let base_dir = match (cfg.algo, &spec.base) {
            (Algo::ResidualTd3, Some(b)) => Some(if spec.resume {
                out.join(crate::policy::BASE_DIR)
            } else {
                let dst = copy_base(b, out)?;
                if let Some(d) = &spec.phase_detector {
                    wiresort_policy::phase_detector::attach(&dst, d)?;
                }
                dst
            }),
            (Algo::ResidualTd3, None) => {
                return Err(RlError::Config(format!(
                    "residual TD3 needs a base policy ({} RUN_DIR)",
                    wiresort_io::options::BASE
                )));
            }
            (Algo::Sac, Some(_)) => {
                return Err(RlError::Config("SAC learns the whole action: give no base policy".into()));
            }
            (Algo::Sac, None) => None,
        };
        let offline_probe = wiresort_dataset::DemoFile::open(&spec.dataset)?;
        let layout = offline_probe.meta().obs_layout.clone();
        drop(offline_probe);
        let mut base: Option<Box<dyn PolicyBatch>> =
            base_dir.as_ref().map(|d| load_policy_batch(d, Device::Cpu, &layout, cfg.envs)).transpose()?;
        let action_norm = match base.as_ref() {
            Some(b) => b.action_norm().clone(),
            None => Normalizer {
                kind: wiresort_policy::NormKind::Minmax,
                shift: vec![0.0; 7],
                scale: vec![1.0; 7],
            },
        };
        let offline = load_offline(&spec.dataset, &action_norm, cfg.reward, cfg.n_step, cfg.gamma)?;
        let env_cfg = EnvConfig { reward: cfg.reward, ..offline.env_config.clone() };
        let mut resolved = serde_json::json!({
            "rl": cfg,
            "dataset": spec.dataset.display().to_string(),
            "base": spec.base.as_ref().map(|b| b.display().to_string()),
            "env": env_cfg,
        });
        if let Some(d) = &spec.phase_detector {
            resolved["phase_detector"] = serde_json::json!(d.display().to_string());
        }
        write_or_check_config(out, &resolved, spec.resume, EXTENDABLE)?;
        let meta = RlPolicyMeta {
            algo: cfg.algo,
            alpha: cfg.alpha,
            hidden: cfg.hidden.clone(),
            critic_hidden: cfg.critic_hidden.clone(),
            critics: cfg.critics,
            precision: cfg.precision,
            obs_norm: offline.obs_norm.clone(),
            action_norm: action_norm.clone(),
            obs_layout: layout.clone(),
            env: Some(env_cfg.clone()),
            has_base: base_dir.is_some(),
            env_steps: 0,
            wiresort_version: env!("CARGO_PKG_VERSION").into(),
        };
        let d = layout.dim();
        let mut agent = seeded_init(cfg.seed, cfg.threads, || Agent::new(&cfg, d, spec.device));
        let mut online = Replay::new(d, cfg.buffer_capacity);
        let mut p = Progress {
            env_steps: 0,
            episodes: 0,
            worker_episodes: vec![0; cfg.envs],
            last_checkpoint: 0,
            next_log: cfg.log_every,
            next_eval: if cfg.eval_every > 0 { cfg.eval_every } else { u64::MAX },
            explore_rng: Rng::substream(cfg.seed, "explore", &[]).state(),
            batch_rng: Rng::substream(cfg.seed, "batch", &[]).state(),
            update_rng: Rng::substream(cfg.seed, "update", &[]).state(),
            window: Window::default(),
            metrics_len: 0,
            wall_s: 0.0,
        };
        let kept = if spec.resume {
            p = load_state(out, &mut agent, &mut online, &cfg)?;
            // Drop records written after the checkpoint: the continuation writes them again.
            Kept::Bytes(p.metrics_len)
        } else {
            Kept::Nothing
        };
        let metrics = MetricsLog::open(out, kept)?;
        let model = env_cfg.compile_model().map_err(wiresort_env::EnvError::from)?;
        let workers: Vec<Worker> = (0..cfg.envs)
            .map(|i| -> Result<Worker, RlError> {
                let mut w = Worker {
                    env: WireSortEnv::with_model(env_cfg.clone(), model.clone())?,
                    acc: NStep::new(cfg.n_step, cfg.gamma),
                    obs: Vec::new(),
                    episode: p.worker_episodes[i],
                    ret: 0.0,
                    len: 0,
                    active: true,
                };
                w.reset(base.as_deref_mut(), cfg.seed, i)?;
                Ok(w)
            })
            .collect::<Result<_, _>>()?;
        let (explore_rng, batch_rng, update_rng) =
            (Rng::from_state(p.explore_rng), Rng::from_state(p.batch_rng), Rng::from_state(p.update_rng));
        Ok(Self {
            out: out.clone(),
            dev: spec.device,
            base,
            action_norm,
            offline,
            env_cfg,
            meta,
            agent,
            online,
            p,
            metrics,
            workers,
            explore_rng,
            batch_rng,
            update_rng,
            last_eval: None,
            window_start: Instant::now(),
            draining: false,
            cfg,
        })
    }

    /// One step of every active environment: base actions in one batched call, the residuals
    /// of all of them in one actor forward (obs (M, D), base (M, 7) → residual (M, 7)), the
    /// physics, and the finished n-step transitions into the online replay. Returns M, the
    /// transitions collected.
    fn collect(&mut self) -> Result<u64, RlError> {
        let (cfg, dev) = (&self.cfg, self.dev);
        let d = self.agent.obs_dim();
        let workers = &mut self.workers;
        let obs: Vec<Option<&[f32]>> = workers.iter().map(|w| w.active.then_some(w.obs.as_slice())).collect();
        let bases = base_batch_normalised(self.base.as_deref_mut(), &obs)?;
        let acting: Vec<usize> = (0..workers.len()).filter(|&i| workers[i].active).collect();
        let m = acting.len();
        let (mut obs_n, mut base_n) = (Vec::with_capacity(m), Vec::with_capacity(m * 7));
        for &i in &acting {
            let w = &mut workers[i];
            let b = bases[i].expect("an active worker has a base action").norm;
            let mut o = w.obs.clone();
            self.offline.obs_norm.normalize(&mut o);
            if let Some(t) = w.acc.ready(&o, b) {
                self.online.push(&t);
            }
            obs_n.push(o);
            base_n.extend(b);
        }
        let o = Tensor::from_slice(&obs_n.concat()).view([m as i64, d as i64]).to_device(dev);
        let b = Tensor::from_slice(&base_n).view([m as i64, 7]).to_device(dev);
        self.agent.at_step(self.p.env_steps);
        let alpha = self.agent.alpha();
        let r_t = self.agent.act(&o, &b, true, &mut self.explore_rng).to_device(Device::Cpu);
        let mut r = vec![0f32; m * 7];
        r_t.view([-1]).f_copy_data(&mut r, m * 7)?;
        let levels = self.base.as_ref().and_then(|b| b.gripper_levels());
        let mut actions: Vec<Option<Action>> = vec![None; workers.len()];
        let mut executed = Vec::with_capacity(m);
        for (k, &i) in acting.iter().enumerate() {
            let r: [f32; 7] = r[k * 7..k * 7 + 7].try_into().expect("7 values");
            let (a_n, a_env) =
                executed_action(&bases[i].expect("active"), &r, alpha, &self.action_norm, levels);
            self.p.window.add_residual(&r, alpha);
            actions[i] = Some(Action(a_env));
            executed.push(a_n);
        }
        let mut steps = step_workers(workers, &actions, cfg.threads);
        let mut stepped = Vec::with_capacity(m);
        for (k, &i) in acting.iter().enumerate() {
            let step = steps[i].take().expect("an acting worker stepped")?;
            let w = &mut workers[i];
            let o = std::mem::take(&mut obs_n[k]);
            w.acc.record(StepRecord {
                obs: o,
                base: bases[i].expect("active").norm,
                action: executed[k],
                reward: step.reward,
            });
            (w.ret, w.len) = (w.ret + step.reward, w.len + 1);
            stepped.push(step);
        }
        // Truncated episodes bootstrap from the base action at their final observation.
        let finals: Vec<Option<&[f32]>> = {
            let mut f = vec![None; workers.len()];
            for (k, &i) in acting.iter().enumerate() {
                let s = &stepped[k];
                if s.done() && !s.terminated {
                    f[i] = Some(s.obs.as_slice());
                }
            }
            f
        };
        let last_bases = if finals.iter().any(Option::is_some) {
            base_batch_normalised(self.base.as_deref_mut(), &finals)?
        } else {
            vec![None; workers.len()]
        };
        for (k, step) in stepped.into_iter().enumerate() {
            let i = acting[k];
            let w = &mut workers[i];
            if step.done() {
                let mut next_n = step.obs.clone();
                self.offline.obs_norm.normalize(&mut next_n);
                let last_base = last_bases[i].map_or([0.0; 7], |b| b.norm);
                for t in w.acc.finish(step.terminated, &next_n, last_base) {
                    self.online.push(&t);
                }
                self.p.window.add_episode(step.success, w.ret, w.len);
                self.p.episodes += 1;
                w.episode += 1;
                if self.draining {
                    w.active = false;
                } else {
                    w.reset(self.base.as_deref_mut(), cfg.seed, i)?;
                }
            } else {
                w.obs = step.obs;
            }
        }
        self.p.env_steps += m as u64;
        Ok(m as u64)
    }

    /// The updates owed for the `collected` transitions of the last step, once the replay
    /// holds `learning_starts`: `critic_updates` critic updates per transition, then one actor
    /// update per `actor_every` env steps past the warm-up, on batches mixing demonstrations.
    fn learn(&mut self, collected: u64) -> Result<(), RlError> {
        let (cfg, dev) = (&self.cfg, self.dev);
        if (self.online.len() as u64) < cfg.learning_starts.min(cfg.buffer_capacity as u64) || collected == 0
        {
            return Ok(());
        }
        let (offline, online) = (&self.offline.buffer, &self.online);
        let sample = |rng: &mut Rng| mixed_batch(offline, online, cfg.batch_size, cfg.offline_frac, rng, dev);
        for _ in 0..cfg.critic_updates as u64 * collected {
            let s = self.agent.update_critic(&sample(&mut self.batch_rng), &mut self.update_rng);
            finite("critic loss", s.loss, self.p.env_steps)?;
            self.p.window.add_critic(s);
        }
        for step in self.p.env_steps - collected + 1..=self.p.env_steps {
            if step > cfg.warmup_steps && step % cfg.actor_every as u64 == 0 {
                let s = self.agent.update_actor(&sample(&mut self.batch_rng), &mut self.update_rng);
                finite("actor loss", s.loss, self.p.env_steps)?;
                self.p.window.add_actor(s);
            }
        }
        Ok(())
    }

    /// The records that are due: the logging window's statistics every `log_every` env steps, and
    /// every `eval_every` steps an evaluation of the policy as saved now.
    fn log_and_eval(&mut self) -> Result<Vec<Record>, RlError> {
        let cfg = &self.cfg;
        let mut records = Vec::new();
        if self.p.env_steps >= self.p.next_log {
            let p = &mut self.p;
            let wall = self.window_start.elapsed().as_secs_f64();
            p.wall_s += wall;
            records.push(Record::Train(p.window.record(p.env_steps, p.episodes, wall, p.wall_s)));
            p.window = Window::default();
            p.next_log += cfg.log_every;
            self.window_start = Instant::now();
        }
        if self.p.env_steps >= self.p.next_eval {
            self.save_policy()?;
            let e = evaluate_run(
                &self.out,
                &self.env_cfg,
                cfg.eval_episodes,
                derive_seed(cfg.seed, "periodic_eval", &[]),
                cfg.threads,
            )?;
            let rec = EvalRecord { env_steps: self.p.env_steps, ..e };
            self.last_eval = Some(rec.clone());
            records.push(Record::Eval(rec));
            self.p.next_eval += cfg.eval_every;
            tch::set_num_threads(cfg.threads as i32);
        }
        Ok(records)
    }

    /// Appends `records` to the metrics log and shows each to `on_record`; whether it asked to
    /// stop.
    fn publish(
        &mut self,
        records: &[Record],
        on_record: &mut dyn FnMut(&Record) -> ControlFlow<()>,
    ) -> Result<bool, RlError> {
        let mut stop = false;
        for r in records {
            self.metrics.append(
                &serde_json::to_value(r).map_err(|e| RlError::Config(e.to_string()))?,
                r.env_steps(),
            )?;
            stop |= on_record(r).is_break();
        }
        Ok(stop)
    }

    /// Every `checkpoint_every` env steps, lets the environments finish their episodes
    /// (finished ones wait), then saves the resumable state and the policy and starts all of
    /// them again: a resumed run continues from exactly there.
    fn checkpoint_when_due(&mut self) -> Result<(), RlError> {
        if self.p.env_steps - self.p.last_checkpoint >= self.cfg.checkpoint_every {
            self.draining = true;
        }
        if !self.draining || self.workers.iter().any(|w| w.active) {
            return Ok(());
        }
        self.draining = false;
        let p = &mut self.p;
        p.last_checkpoint = p.env_steps;
        p.worker_episodes = self.workers.iter().map(|w| w.episode).collect();
        (p.explore_rng, p.batch_rng, p.update_rng) =
            (self.explore_rng.state(), self.batch_rng.state(), self.update_rng.state());
        p.metrics_len = self.metrics.len()?;
        save_state(&self.out, &self.agent, &self.online, p)?;
        self.save_policy()?;
        for (i, w) in self.workers.iter_mut().enumerate() {
            w.reset(self.base.as_deref_mut(), self.cfg.seed, i)?;
        }
        Ok(())
    }

    /// Saves the actor and critic as the run's policy at the current env step.
    fn save_policy(&self) -> Result<(), RlError> {
        let m = RlPolicyMeta {
            env_steps: self.p.env_steps,
            alpha: self.cfg.alpha_at(self.p.env_steps),
            ..self.meta.clone()
        };
        save_policy(&self.out, &m, &self.agent.actor.vs, &self.agent.critic.vs)
    }

    fn summary(&self, stopped: bool) -> RunSummary {
        RunSummary {
            env_steps: self.p.env_steps,
            episodes: self.p.episodes,
            last_eval: self.last_eval.clone(),
            stopped,
        }
    }

    /// Saves the final policy.
    fn finish(self) -> Result<RunSummary, RlError> {
        self.save_policy()?;
        Ok(self.summary(false))
    }
}

/// Evaluates the policy saved in `dir` on `episodes` episodes.
pub fn evaluate_run(
    dir: &Path,
    env_cfg: &EnvConfig,
    episodes: usize,
    seed: u64,
    workers: usize,
) -> Result<EvalRecord, RlError> {
    let r = crate::evaluate::evaluate_dir(dir, env_cfg, episodes, seed, workers, None, &|_| {})
        .map_err(|e| RlError::Eval { dir: dir.to_path_buf(), message: e.to_string() })?;
    Ok(EvalRecord {
        env_steps: 0,
        success: r.success_rate,
        episode_return: r.return_mean,
        episode_length: r.length_mean,
        episodes: r.episodes,
    })
}
