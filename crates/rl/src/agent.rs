//! The learner: actor, critic ensemble, their targets, optimisers, and one update of each.
//!
//! Shapes: obs (B, D) normalised; base, action (B, 7) in the base's normalised action space
//! [−1, 1]; critic input [obs, action] (B, D + 7) → Q (E, B, 1); actor input [obs, base]
//! (B, D + 7) → residual (B, 7) in [−1, 1] (TD3: tanh head, initialised near zero; SAC: a
//! tanh-squashed Gaussian, 14 outputs = mean and log-std). The executed action is
//! clip(base + α·residual, −1, 1); SAC runs with base = 0 and α = 1, i.e. it learns the action.

use std::collections::BTreeMap;
use std::path::Path;

use tch::{Device, Kind, Tensor, nn};
use wiresort_env::Rng;
use wiresort_policy::fit::copy_named_into;
use wiresort_policy::{AdamW, AdamWConfig};

use crate::config::{Algo, RlConfig};
use crate::error::RlError;
use crate::nets::{EnsembleMlp, Need, polyak};
use crate::replay::Batch;

/// SAC's log-std range.
const LOG_STD: (f64, f64) = (-5.0, 2.0);

/// Rows of each actor batch on which the advantage diagnostic is measured: a mean over 128
/// samples per update (thousands per log window) is plenty, and it costs a quarter of a critic
/// forward at batch 512 instead of a whole one.
pub const ADVANTAGE_ROWS: usize = 128;

/// What one update reports (means over the batch).
#[derive(Debug, Clone, Copy, Default)]
pub struct CriticStats {
    /// Σ over heads of the per-head MSE.
    pub loss: f64,
    /// Mean Q over heads and batch.
    pub q: f64,
    /// Mean Bellman target.
    pub target_q: f64,
    /// Mean |Q − y| over heads and batch.
    pub td_error: f64,
}

/// What one actor update reports.
#[derive(Debug, Clone, Copy, Default)]
pub struct ActorStats {
    /// Actor loss.
    pub loss: f64,
    /// Mean over heads of Q(s, a_final) − Q(s, a_base), over the first [`ADVANTAGE_ROWS`] rows.
    pub advantage: f64,
    /// Mean |α·residual|.
    pub residual_l1: f64,
    /// SAC temperature (0 for TD3).
    pub temperature: f64,
}

/// A network with its own var store (so it can be saved, copied and Polyak-averaged alone).
#[derive(Debug)]
pub struct Net {
    /// Its variables.
    pub vs: nn::VarStore,
    /// The ensemble.
    pub net: EnsembleMlp,
}

impl Net {
    fn new(
        device: Device,
        members: usize,
        input: usize,
        hidden: &[usize],
        output: usize,
        head: Option<f64>,
        cfg: &RlConfig,
    ) -> Self {
        let vs = nn::VarStore::new(device);
        let net = EnsembleMlp::new(&vs.root(), members, input, hidden, output, head, cfg.precision);
        Self { vs, net }
    }

    /// A copy with the same weights.
    fn copy(
        &self,
        device: Device,
        members: usize,
        input: usize,
        hidden: &[usize],
        output: usize,
        cfg: &RlConfig,
    ) -> Self {
        let mut n = Self::new(device, members, input, hidden, output, None, cfg);
        n.vs.copy(&self.vs).expect("same layout");
        n
    }
}

/// The residual (TD3) or full (SAC) actor's output for input x (B, D + 7); differentiable when
/// `grad` (else through the fused no-gradient forward).
pub fn actor_mean(actor: &EnsembleMlp, algo: Algo, x: &Tensor, grad: bool) -> Tensor {
    let out = if grad { actor.forward(x) } else { actor.infer(x) }.squeeze_dim(0);
    match algo {
        Algo::ResidualTd3 => out.tanh(),
        Algo::Sac => out.narrow(1, 0, 7).tanh(),
    }
}

/// A squashed Gaussian sample and its log-density (B, 7), (B, 1) from SAC's actor, with standard
/// normal noise `eps` (B, 7).
fn sac_sample(actor: &EnsembleMlp, x: &Tensor, eps: &Tensor) -> (Tensor, Tensor) {
    let out = actor.forward(x).squeeze_dim(0);
    let mean = out.narrow(1, 0, 7);
    let log_std = out.narrow(1, 7, 7).clamp(LOG_STD.0, LOG_STD.1);
    let u = &mean + log_std.exp() * eps;
    let a = u.tanh();
    let gauss = (eps.square() * -0.5 - &log_std - 0.5 * (2.0 * std::f64::consts::PI).ln()).sum_dim_intlist(
        1,
        true,
        Kind::Float,
    );
    let squash = (a.square().neg() + (1.0 + 1e-6)).log().sum_dim_intlist(1, true, Kind::Float);
    (a, gauss - squash)
}

/// What [`Agent::actor_loss`] computes.
struct ActorLoss {
    /// The actor loss (value only).
    loss: Tensor,
    /// Its stand-in for autograd: the same gradient for the actor's weights.
    surrogate: Tensor,
    /// The actor's output (B, 7).
    residual: Tensor,
    /// SAC: log π of the sampled action (B, 1).
    logp: Option<Tensor>,
    /// Q of every head at the executed action (E, B, 1).
    q: Tensor,
    /// SAC temperature (0 for TD3).
    temp: f64,
}

/// Actor, critics, targets and optimisers.
#[derive(Debug)]
pub struct Agent {
    cfg: RlConfig,
    /// The residual scale α now (`RlConfig::alpha_at`).
    alpha: f64,
    /// The exploration std now (`RlConfig::explore_std_at`).
    explore_std: f64,
    device: Device,
    obs_dim: usize,
    /// The actor (1 member).
    pub actor: Net,
    actor_target: Net,
    /// The critic ensemble (E members).
    pub critic: Net,
    critic_target: Net,
    actor_opt: AdamW,
    critic_opt: AdamW,
    /// SAC: log of the entropy temperature (a 1-element var store).
    log_temp: Option<(nn::VarStore, Tensor, AdamW)>,
}

fn opt(vs: &nn::VarStore) -> AdamW {
    AdamW::new(vs, AdamWConfig { weight_decay: 0.0, ..AdamWConfig::default() })
}

impl Agent {
    /// A fresh agent for observations of `obs_dim` values (call under `seeded_init`).
    pub fn new(cfg: &RlConfig, obs_dim: usize, device: Device) -> Self {
        let input = obs_dim + 7;
        let (out, head) = match cfg.algo {
            Algo::ResidualTd3 => (7, Some(1e-3)),
            Algo::Sac => (14, None),
        };
        let (actor_w, critic_w) = (&cfg.hidden, cfg.critic_widths());
        let actor = Net::new(device, 1, input, actor_w, out, head, cfg);
        let critic = Net::new(device, cfg.critics, input, critic_w, 1, None, cfg);
        let actor_target = actor.copy(device, 1, input, actor_w, out, cfg);
        let critic_target = critic.copy(device, cfg.critics, input, critic_w, 1, cfg);
        let log_temp = (cfg.algo == Algo::Sac).then(|| {
            let vs = nn::VarStore::new(device);
            let t =
                vs.root().var_copy("log_temp", &Tensor::from_slice(&[cfg.sac_init_temperature.ln() as f32]));
            let o = opt(&vs);
            (vs, t, o)
        });
        let (actor_opt, critic_opt) = (opt(&actor.vs), opt(&critic.vs));
        Self {
            cfg: cfg.clone(),
            alpha: cfg.alpha_at(0),
            explore_std: cfg.explore_std_at(0),
            device,
            obs_dim,
            actor,
            actor_target,
            critic,
            critic_target,
            actor_opt,
            critic_opt,
            log_temp,
        }
    }

    /// The training device.
    pub fn device(&self) -> Device {
        self.device
    }

    /// Moves α and the exploration std to their scheduled values after `env_steps` env steps.
    pub fn at_step(&mut self, env_steps: u64) {
        self.alpha = self.cfg.alpha_at(env_steps);
        self.explore_std = self.cfg.explore_std_at(env_steps);
    }

    /// The residual scale α now.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    fn temperature(&self) -> f64 {
        self.log_temp.as_ref().map_or(0.0, |(_, t, _)| t.double_value(&[0]).exp())
    }

    fn normal(&self, rng: &mut Rng, rows: usize) -> Tensor {
        let v: Vec<f32> = (0..rows * 7).map(|_| rng.normal() as f32).collect();
        Tensor::from_slice(&v).view([rows as i64, 7]).to_device(self.device)
    }

    /// The executed action clip(base + α·residual) (B, 7).
    fn combine(&self, base: &Tensor, residual: &Tensor) -> Tensor {
        (base + residual * self.alpha).clamp(-1.0, 1.0)
    }

    /// Residual for acting at obs (B, D), base (B, 7): TD3 adds Gaussian exploration noise
    /// (std: the scheduled `explore_std`) when `explore`; SAC samples when `explore`, else takes the mean.
    pub fn act(&self, obs: &Tensor, base: &Tensor, explore: bool, rng: &mut Rng) -> Tensor {
        tch::no_grad(|| {
            let x = Tensor::cat(&[obs, base], 1);
            let rows = obs.size()[0] as usize;
            match (self.cfg.algo, explore) {
                (Algo::ResidualTd3, true) => {
                    let r = actor_mean(&self.actor.net, Algo::ResidualTd3, &x, false);
                    (r + self.normal(rng, rows) * self.explore_std).clamp(-1.0, 1.0)
                }
                (Algo::Sac, true) => sac_sample(&self.actor.net, &x, &self.normal(rng, rows)).0,
                (algo, false) => actor_mean(&self.actor.net, algo, &x, false),
            }
        })
    }

    /// Q of every head (E, B, 1) at obs (B, D), action (B, 7) (no gradient).
    pub fn q(&self, obs: &Tensor, action: &Tensor) -> Tensor {
        self.critic.net.infer(&Tensor::cat(&[obs, action], 1))
    }

    /// One critic update on `b`; the Bellman target takes the minimum over `target_subset`
    /// distinct target heads drawn from `rng`.
    pub fn update_critic(&mut self, b: &Batch, rng: &mut Rng) -> CriticStats {
        let rows = b.obs.size()[0] as usize;
        let heads = distinct_heads(self.cfg.critics, self.cfg.target_subset, rng);
        let noise = self.normal(rng, rows);
        let y = tch::no_grad(|| {
            let x = Tensor::cat(&[&b.next_obs, &b.next_base], 1);
            let (next_action, entropy) = match self.cfg.algo {
                Algo::ResidualTd3 => {
                    let c = self.cfg.target_noise_clip;
                    let r = actor_mean(&self.actor_target.net, Algo::ResidualTd3, &x, false);
                    let r = (r + (noise * self.cfg.target_noise).clamp(-c, c)).clamp(-1.0, 1.0);
                    (self.combine(&b.next_base, &r), None)
                }
                Algo::Sac => {
                    let (a, logp) = sac_sample(&self.actor.net, &x, &noise);
                    (self.combine(&b.next_base, &a), Some(logp * self.temperature()))
                }
            };
            let idx = Tensor::from_slice(&heads.iter().map(|&h| h as i64).collect::<Vec<_>>())
                .to_device(self.device);
            let x_next = Tensor::cat(&[&b.next_obs, &next_action], 1);
            let mut q_min = self.critic_target.net.infer_members(&x_next, &idx).amin(0, false);
            if let Some(e) = entropy {
                q_min -= e;
            }
            &b.reward + &b.discount * q_min
        });
        // Forward and backward by hand (`EnsembleMlp::backward`, the same gradients as autograd):
        // loss = Σ_heads mean_B (Q − y)², so ∂loss/∂Q = 2(Q − y)/B.
        let (q, tape) = self.critic.net.forward_tape(&Tensor::cat(&[&b.obs, &b.action], 1));
        let err = &q - y.unsqueeze(0);
        let loss = err.square().mean_dim(&[1i64, 2][..], false, Kind::Float).sum(Kind::Float);
        let grads = self.critic.net.backward(&tape, &(&err * (2.0 / rows as f64)), Need::Weights);
        self.critic_opt.step_with(self.cfg.critic_lr, &grads.params);
        polyak(&self.critic_target.vs, &self.critic.vs, self.cfg.tau);
        CriticStats {
            loss: loss.double_value(&[]),
            q: q.mean(Kind::Float).double_value(&[]),
            target_q: y.mean(Kind::Float).double_value(&[]),
            td_error: err.abs().mean(Kind::Float).double_value(&[]),
        }
    }

    /// The actor's loss on `b` (value) and the surrogate whose autograd gradient is the loss's
    /// gradient for the actor (through the critic's hand-written backward).
    fn actor_loss(&self, b: &Batch, rng: &mut Rng) -> ActorLoss {
        let x = Tensor::cat(&[&b.obs, &b.base], 1);
        let rows = b.obs.size()[0] as usize;
        let (residual, logp) = match self.cfg.algo {
            Algo::ResidualTd3 => (actor_mean(&self.actor.net, Algo::ResidualTd3, &x, true), None),
            Algo::Sac => {
                let (a, l) = sac_sample(&self.actor.net, &x, &self.normal(rng, rows));
                (a, Some(l))
            }
        };
        let action = self.combine(&b.base, &residual);
        // Q and ∂Q/∂action through the frozen critic by hand (no weight gradients), then the
        // actor's gradient by autograd from the surrogate Σ action·∂L/∂action (its value is not
        // the loss; `loss` below is).
        let (q, tape) = self.critic.net.forward_tape(&Tensor::cat(&[&b.obs, &action.detach()], 1));
        let (e, bn) = (q.size()[0], rows as f64);
        let dq = match self.cfg.algo {
            // −mean over heads and rows.
            Algo::ResidualTd3 => q.full_like(-1.0 / (e as f64 * bn)),
            // −mean over rows of the minimum head.
            Algo::Sac => q.zeros_like().scatter_value(0, &q.argmin(0, true), -1.0 / bn),
        };
        let need = Need::Input { start: self.obs_dim as i64, len: 7 };
        let d_action = self.critic.net.backward(&tape, &dq, need).input.expect("input gradient");
        let through_q = (&action * d_action).sum(Kind::Float);
        let temp = self.temperature();
        let (loss, surrogate) = match &logp {
            None if self.cfg.residual_penalty > 0.0 => {
                let scale = q.abs().mean(Kind::Float) * self.cfg.residual_penalty;
                let penalty = scale * residual.square().mean(Kind::Float);
                (-q.mean(Kind::Float) + penalty.detach(), through_q + penalty)
            }
            None => (-q.mean(Kind::Float), through_q),
            Some(l) => {
                let entropy = (l * temp).mean(Kind::Float);
                ((entropy.detach() - q.amin(0, false).mean(Kind::Float)), through_q + entropy)
            }
        };
        ActorLoss { loss, surrogate, residual, logp, q, temp }
    }

    /// One actor update on `b` (TD3: maximise the mean over heads of Q(s, clip(base + α·π));
    /// SAC: the entropy-regularised objective on the minimum of two heads, and the temperature).
    pub fn update_actor(&mut self, b: &Batch, rng: &mut Rng) -> ActorStats {
        let rows = b.obs.size()[0] as usize;
        let ActorLoss { loss, surrogate, residual, logp, q, temp } = self.actor_loss(b, rng);
        self.actor_opt.backward_step(&surrogate, self.cfg.actor_lr);
        if let (Some(l), Some((_, log_temp, o))) = (&logp, self.log_temp.as_mut()) {
            let target_entropy = -7.0;
            let t_loss = -(&*log_temp * (l.detach() + target_entropy)).mean(Kind::Float);
            o.backward_step(&t_loss, self.cfg.actor_lr);
        }
        if self.cfg.algo == Algo::ResidualTd3 {
            polyak(&self.actor_target.vs, &self.actor.vs, self.cfg.tau);
        }
        let advantage = tch::no_grad(|| {
            let n = (rows.min(ADVANTAGE_ROWS)) as i64;
            let q_base = self.q(&b.obs.narrow(0, 0, n), &b.base.narrow(0, 0, n));
            (q.narrow(1, 0, n) - q_base).mean(Kind::Float).double_value(&[])
        });
        ActorStats {
            loss: loss.double_value(&[]),
            advantage,
            residual_l1: (residual.abs() * self.alpha).mean(Kind::Float).double_value(&[]),
            temperature: temp,
        }
    }

    /// Every tensor of the agent for a training state (`actor.*`, `critic.*`, targets, optimiser
    /// moments, temperature).
    pub fn to_named(&self) -> Vec<(String, Tensor)> {
        let mut out = Vec::new();
        let nets = [
            ("actor", &self.actor),
            ("actor_target", &self.actor_target),
            ("critic", &self.critic),
            ("critic_target", &self.critic_target),
        ];
        for (p, n) in nets {
            out.extend(n.vs.variables().into_iter().map(|(k, t)| (format!("{p}.{k}"), t)));
        }
        for (p, o) in [("actor_opt", &self.actor_opt), ("critic_opt", &self.critic_opt)] {
            out.extend(o.state().into_iter().map(|(k, t)| (format!("{p}.{k}"), t)));
        }
        if let Some((vs, _, o)) = &self.log_temp {
            out.extend(vs.variables().into_iter().map(|(k, t)| (format!("temp.{k}"), t)));
            out.extend(o.state().into_iter().map(|(k, t)| (format!("temp_opt.{k}"), t)));
        }
        out
    }

    /// Restores what [`Agent::to_named`] wrote; `source` names the file in errors.
    pub fn load_named(&mut self, named: &BTreeMap<String, Tensor>, source: &Path) -> Result<(), RlError> {
        let bad = |m: String| RlError::Checkpoint { path: source.to_path_buf(), message: m };
        let load_vs = |p: &str, vs: &nn::VarStore| copy_named_into(vs, named, p).map_err(bad);
        load_vs("actor", &self.actor.vs)?;
        load_vs("actor_target", &self.actor_target.vs)?;
        load_vs("critic", &self.critic.vs)?;
        load_vs("critic_target", &self.critic_target.vs)?;
        if let Some((vs, _, _)) = &self.log_temp {
            load_vs("temp", vs)?;
        }
        let strip = |p: &str| -> BTreeMap<String, Tensor> {
            named
                .iter()
                .filter_map(|(k, t)| k.strip_prefix(p).map(|s| (s.to_string(), t.shallow_clone())))
                .collect()
        };
        let src = source.display().to_string();
        let wrap = |e: wiresort_policy::PolicyError| bad(e.to_string());
        self.actor_opt.load_state(&strip("actor_opt."), &src).map_err(wrap)?;
        self.critic_opt.load_state(&strip("critic_opt."), &src).map_err(wrap)?;
        if let Some((_, _, o)) = self.log_temp.as_mut() {
            o.load_state(&strip("temp_opt."), &src).map_err(wrap)?;
        }
        Ok(())
    }

    /// Observation size D.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
}

/// `k` distinct heads out of `n`, drawn without replacement.
pub fn distinct_heads(n: usize, k: usize, rng: &mut Rng) -> Vec<usize> {
    let mut all: Vec<usize> = (0..n).collect();
    for i in 0..k {
        let j = i + rng.below((n - i) as u64) as usize;
        all.swap(i, j);
    }
    all.truncate(k);
    all
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_heads_are_distinct_and_cover_the_ensemble() {
        let mut rng = Rng::from_seed(3);
        let mut seen = [0usize; 4];
        for _ in 0..400 {
            let h = distinct_heads(4, 2, &mut rng);
            assert_eq!(h.len(), 2);
            assert_ne!(h[0], h[1]);
            for &i in &h {
                seen[i] += 1;
            }
        }
        assert!(seen.iter().all(|&c| c > 150), "every head is used: {seen:?}");
    }

    #[test]
    fn the_residual_penalty_pulls_a_large_residual_back_to_the_base() {
        let cfg = RlConfig {
            hidden: vec![16],
            batch_size: 64,
            actor_lr: 1e-2,
            residual_penalty: 5.0,
            precision: crate::config::Precision::F32,
            ..RlConfig::cpu()
        };
        tch::manual_seed(0);
        let mut agent = Agent::new(&cfg, 5, Device::Cpu);
        // Push the actor's head bias so the residual starts near +1 everywhere.
        tch::no_grad(|| {
            for (k, mut v) in agent.actor.vs.variables() {
                if k == "l1.b" {
                    let _ = v.fill_(3.0);
                }
            }
        });
        let f = (Kind::Float, Device::Cpu);
        let b = crate::replay::Batch {
            obs: Tensor::randn([64, 5], f),
            base: Tensor::zeros([64, 7], f),
            action: Tensor::zeros([64, 7], f),
            reward: Tensor::ones([64, 1], f),
            next_obs: Tensor::randn([64, 5], f),
            next_base: Tensor::zeros([64, 7], f),
            discount: Tensor::zeros([64, 1], f),
        };
        let mut rng = Rng::from_seed(0);
        for _ in 0..50 {
            agent.update_critic(&b, &mut rng);
        }
        let first = agent.update_actor(&b, &mut rng).residual_l1;
        let mut last = first;
        for _ in 0..200 {
            last = agent.update_actor(&b, &mut rng).residual_l1;
        }
        assert!(first > 0.15 && last < 0.5 * first, "|α·r| {first} → {last}");
    }

    /// The actor's gradient from the surrogate (critic back-propagated by hand) equals libtorch's
    /// autograd of the actor loss through the autograd critic, for TD3 with and without the
    /// residual penalty and for SAC; the loss values agree too.
    #[test]
    fn actor_gradient_through_the_hand_written_critic_equals_autograd() {
        for (algo, penalty) in [(Algo::ResidualTd3, 0.0), (Algo::ResidualTd3, 0.5), (Algo::Sac, 0.0)] {
            let cfg = RlConfig {
                algo,
                hidden: vec![24, 16],
                batch_size: 40,
                residual_penalty: penalty,
                alpha: 0.6,
                precision: crate::config::Precision::F32,
                ..RlConfig::cpu()
            };
            tch::manual_seed(5);
            let agent = Agent::new(&cfg, 5, Device::Cpu);
            let f = (Kind::Float, Device::Cpu);
            let b = crate::replay::Batch {
                obs: Tensor::randn([40, 5], f),
                base: Tensor::rand([40, 7], f) * 1.6 - 0.8,
                action: Tensor::zeros([40, 7], f),
                reward: Tensor::zeros([40, 1], f),
                next_obs: Tensor::zeros([40, 5], f),
                next_base: Tensor::zeros([40, 7], f),
                discount: Tensor::zeros([40, 1], f),
            };
            let grads = |loss: &Tensor| {
                let mut vars = agent.actor.vs.variables();
                vars.values_mut().for_each(|t| t.zero_grad());
                loss.backward();
                vars.into_iter().map(|(k, t)| (k, t.grad().copy())).collect::<BTreeMap<_, _>>()
            };
            let ours = agent.actor_loss(&b, &mut Rng::from_seed(9));
            let ours_grads = grads(&ours.surrogate);
            // Reference: the same loss written with autograd all the way through the critic.
            let x = Tensor::cat(&[&b.obs, &b.base], 1);
            let (residual, logp) = match algo {
                Algo::ResidualTd3 => (actor_mean(&agent.actor.net, algo, &x, true), None),
                Algo::Sac => {
                    let (a, l) = sac_sample(&agent.actor.net, &x, &agent.normal(&mut Rng::from_seed(9), 40));
                    (a, Some(l))
                }
            };
            let q = agent.critic.net.forward(&Tensor::cat(&[&b.obs, &agent.combine(&b.base, &residual)], 1));
            let loss = match &logp {
                None => {
                    let scale = q.abs().mean(Kind::Float).detach() * penalty;
                    -q.mean(Kind::Float) + scale * residual.square().mean(Kind::Float)
                }
                Some(l) => (l * agent.temperature() - q.amin(0, false)).mean(Kind::Float),
            };
            assert!((loss.double_value(&[]) - ours.loss.double_value(&[])).abs() < 1e-5, "{algo:?} loss");
            let want = grads(&loss);
            for (k, g) in &want {
                let d = (&ours_grads[k] - g).abs().max().double_value(&[]);
                let scale = g.abs().max().double_value(&[]).max(1e-8);
                assert!(
                    d / scale < 1e-4,
                    "{algo:?} penalty {penalty}: {k} relative difference {}",
                    d / scale
                );
            }
        }
    }

    #[test]
    fn sac_log_density_matches_a_numeric_check_at_zero_mean() {
        // With mean 0 and std 1 (zero weights except biases), log π(a) of the squashed sample
        // equals N(u; 0, 1) − log(1 − tanh²u) summed over 7 dims.
        let vs = nn::VarStore::new(Device::Cpu);
        let net = EnsembleMlp::new(&vs.root(), 1, 3, &[4], 14, Some(0.0), crate::config::Precision::F32);
        let eps = Tensor::from_slice(&[0.3f32, -0.2, 0.1, 0.0, 0.5, -0.4, 0.2]).view([1, 7]);
        let (a, l) = sac_sample(&net, &Tensor::zeros([1, 3], (Kind::Float, Device::Cpu)), &eps);
        let mut want = 0.0;
        for &u in &[0.3f64, -0.2, 0.1, 0.0, 0.5, -0.4, 0.2] {
            want +=
                -0.5 * u * u - 0.5 * (2.0 * std::f64::consts::PI).ln() - (1.0 - u.tanh().powi(2) + 1e-6).ln();
        }
        assert!((l.double_value(&[0, 0]) - want).abs() < 1e-4);
        assert!((a.double_value(&[0, 0]) - 0.3f64.tanh()).abs() < 1e-6);
    }
}
