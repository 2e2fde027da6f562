//! AdamW whose state can be saved and restored, so an interrupted run resumes exactly.
//!
//! tch's built-in optimisers keep their moments inside libtorch with no accessor; this one keeps
//! the first and second moments as tensors beside the parameters (decoupled weight decay as in
//! Loshchilov & Hutter, bias-corrected moments as in Kingma & Ba). The arithmetic matches
//! `torch.optim.AdamW` (`p ← p·(1 − lr·wd)`, then `p ← p − lr·m̂ / (√v̂ + ε)`).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use tch::{Tensor, nn::VarStore};

use crate::error::PolicyError;

/// Hyper-parameters of [`AdamW`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdamWConfig {
    /// First-moment decay.
    pub beta1: f64,
    /// Second-moment decay.
    pub beta2: f64,
    /// Denominator offset.
    pub eps: f64,
    /// Decoupled weight decay.
    pub weight_decay: f64,
}

impl Default for AdamWConfig {
    fn default() -> Self {
        Self { beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 1e-4 }
    }
}

/// AdamW over the trainable variables of a [`VarStore`].
#[derive(Debug)]
pub struct AdamW {
    cfg: AdamWConfig,
    /// `(name, parameter, m, v)`, sorted by name.
    slots: Vec<(String, Tensor, Tensor, Tensor)>,
    step: u64,
}

impl AdamW {
    /// An optimiser for every trainable variable of `vs` (moments start at zero).
    pub fn new(vs: &VarStore, cfg: AdamWConfig) -> Self {
        let vars: BTreeMap<String, Tensor> =
            vs.variables().into_iter().filter(|(_, t)| t.requires_grad()).collect();
        let slots = vars
            .into_iter()
            .map(|(name, p)| {
                let (m, v) = (p.zeros_like(), p.zeros_like());
                (name, p, m, v)
            })
            .collect();
        Self { cfg, slots, step: 0 }
    }

    /// Updates taken so far.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Zeroes the gradients, back-propagates `loss` and applies one update at learning rate `lr`.
    pub fn backward_step(&mut self, loss: &Tensor, lr: f64) {
        for (_, p, _, _) in &mut self.slots {
            p.zero_grad();
        }
        loss.backward();
        self.step(lr);
    }

    /// Applies one update from the gradients currently stored in the parameters.
    ///
    /// `p − lr·m̂/(√v̂ + ε)` is evaluated as `p + m / d` with `d = −(√v + ε·√bc₂)·bc₁/(lr·√bc₂)`
    /// (the same value; bc₁, bc₂ the bias corrections), so one update is six passes over each
    /// parameter with one temporary instead of nine with three: these passes are memory-bound,
    /// and for the RL critic ensemble they were ~10 % of an update.
    pub fn step(&mut self, lr: f64) {
        self.step += 1;
        let c = self.cfg;
        let bc1 = 1.0 - c.beta1.powi(self.step as i32);
        let sqrt_bc2 = (1.0 - c.beta2.powi(self.step as i32)).sqrt();
        tch::no_grad(|| {
            for (_, p, m, v) in &mut self.slots {
                let g = p.grad();
                if !g.defined() {
                    continue;
                }
                if c.weight_decay != 0.0 {
                    let _ = p.g_mul_scalar_(1.0 - lr * c.weight_decay);
                }
                let _ = m.lerp_(&g, 1.0 - c.beta1);
                let _ = v.lerp_(&g.square(), 1.0 - c.beta2);
                if lr == 0.0 {
                    continue;
                }
                let mut d = v.sqrt();
                let _ = d.g_add_scalar_(c.eps * sqrt_bc2);
                let _ = d.g_mul_scalar_(-bc1 / (lr * sqrt_bc2));
                let _ = p.addcdiv_(m, &d);
            }
        });
    }

    /// The optimiser state as named tensors (`adamw.m.NAME`, `adamw.v.NAME`, `adamw.step`).
    pub fn state(&self) -> Vec<(String, Tensor)> {
        let mut out = vec![("adamw.step".to_string(), Tensor::from_slice(&[self.step as i64]))];
        for (name, _, m, v) in &self.slots {
            out.push((format!("adamw.m.{name}"), m.shallow_clone()));
            out.push((format!("adamw.v.{name}"), v.shallow_clone()));
        }
        out
    }

    /// Restores a state written by [`AdamW::state`]; `source` names the file in errors.
    pub fn load_state(&mut self, named: &BTreeMap<String, Tensor>, source: &str) -> Result<(), PolicyError> {
        let get = |key: &str| {
            named.get(key).ok_or_else(|| PolicyError::Checkpoint {
                path: source.into(),
                message: format!("optimiser state `{key}` is missing"),
            })
        };
        let step = get("adamw.step")?.int64_value(&[0]);
        tch::no_grad(|| -> Result<(), PolicyError> {
            for (name, p, m, v) in &mut self.slots {
                for (dst, key) in [(&mut *m, format!("adamw.m.{name}")), (&mut *v, format!("adamw.v.{name}"))]
                {
                    let src = get(&key)?;
                    if src.size() != p.size() {
                        return Err(PolicyError::Checkpoint {
                            path: source.into(),
                            message: format!(
                                "`{key}` has shape {:?}, the parameter {:?}",
                                src.size(),
                                p.size()
                            ),
                        });
                    }
                    dst.copy_(src);
                }
            }
            Ok(())
        })?;
        self.step = step as u64;
        Ok(())
    }
}

/// Cosine decay from `peak` at step 0 to 0 at `total` steps.
pub fn cosine_lr(peak: f64, step: usize, total: usize) -> f64 {
    0.5 * peak * (1.0 + (std::f64::consts::PI * step as f64 / total.max(1) as f64).cos())
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind, nn, nn::OptimizerConfig};

    /// Same updates as libtorch's own AdamW (to float rounding) on a small regression.
    #[test]
    fn matches_libtorch_adamw() {
        let run = |ours: bool| {
            tch::manual_seed(3);
            let vs = nn::VarStore::new(Device::Cpu);
            let lin = nn::linear(vs.root() / "l", 5, 3, Default::default());
            let x = Tensor::randn([32, 5], (Kind::Float, Device::Cpu));
            let y = Tensor::randn([32, 3], (Kind::Float, Device::Cpu));
            let cfg = AdamWConfig { weight_decay: 0.01, ..Default::default() };
            let mut mine = AdamW::new(&vs, cfg);
            let mut theirs =
                nn::AdamW { wd: cfg.weight_decay, ..Default::default() }.build(&vs, 1e-2).unwrap();
            for _ in 0..50 {
                let loss = nn::Module::forward(&lin, &x).mse_loss(&y, tch::Reduction::Mean);
                if ours {
                    mine.backward_step(&loss, 1e-2);
                } else {
                    theirs.backward_step(&loss);
                }
            }
            lin.ws.copy()
        };
        let diff = (run(true) - run(false)).abs().max().double_value(&[]);
        assert!(diff < 1e-5, "max weight difference {diff}");
    }

    #[test]
    fn cosine_schedule_ends_at_zero() {
        assert_eq!(cosine_lr(1.0, 0, 10), 1.0);
        assert!((cosine_lr(1.0, 5, 10) - 0.5).abs() < 1e-12);
        assert!(cosine_lr(1.0, 10, 10).abs() < 1e-12);
    }
}
