//! AdamW whose state can be saved and restored, so an interrupted run resumes exactly.
//!
//! tch's built-in optimisers keep their moments inside libtorch with no accessor; this one keeps
//! the first and second moments as tensors beside the parameters (decoupled weight decay as in
//! Loshchilov & Hutter, bias-corrected moments as in Kingma & Ba). The arithmetic matches
//! `torch.optim.AdamW` (`p ← p·(1 − lr·wd)`, then `p ← p − lr·m̂ / (√v̂ + ε)`).

use std::collections::BTreeMap;
use std::sync::Mutex;

use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor, nn::VarStore};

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
    pub fn step(&mut self, lr: f64) {
        self.update(lr, |_, p| p.grad());
    }

    /// Applies one update from explicit gradients, one per parameter by var-store name (e.g.
    /// from a hand-written backward pass). Panics if a parameter has none.
    pub fn step_with(&mut self, lr: f64, grads: &[(String, Tensor)]) {
        let by_name: BTreeMap<&str, &Tensor> = grads.iter().map(|(k, g)| (k.as_str(), g)).collect();
        self.update(lr, |name, _| {
            by_name.get(name).unwrap_or_else(|| panic!("no gradient for `{name}`")).shallow_clone()
        });
    }

    /// One update with gradient `grad(name, parameter)` (undefined: the parameter is skipped).
    ///
    /// `p − lr·m̂/(√v̂ + ε)` is evaluated as `p + m / d` with `d = −(√v + ε·√bc₂)·bc₁/(lr·√bc₂)`
    /// (the same value; bc₁, bc₂ the bias corrections). On contiguous CPU f32 tensors the whole
    /// update is one loop over the elements (split across libtorch's thread count): these passes
    /// are memory-bound, and as six tch ops they were ~5 % of an RL critic update; elsewhere it
    /// runs as those six ops.
    fn update(&mut self, lr: f64, grad: impl Fn(&str, &Tensor) -> Tensor) {
        self.step += 1;
        let c = self.cfg;
        let bc1 = 1.0 - c.beta1.powi(self.step as i32);
        let sqrt_bc2 = (1.0 - c.beta2.powi(self.step as i32)).sqrt();
        let k = Coeffs {
            decay: 1.0 - lr * c.weight_decay,
            b1: 1.0 - c.beta1,
            b2: 1.0 - c.beta2,
            eps: c.eps * sqrt_bc2,
            scale: if lr == 0.0 { 0.0 } else { -bc1 / (lr * sqrt_bc2) },
        };
        tch::no_grad(|| {
            for (name, p, m, v) in &mut self.slots {
                let g = grad(name, p);
                if !g.defined() {
                    continue;
                }
                let fused = [&*p, &g, &*m, &*v]
                    .iter()
                    .all(|t| t.device() == Device::Cpu && t.kind() == Kind::Float && t.is_contiguous());
                if fused {
                    update_loop(p, &g, m, v, k);
                    continue;
                }
                if c.weight_decay != 0.0 {
                    let _ = p.g_mul_scalar_(k.decay);
                }
                let _ = m.lerp_(&g, k.b1);
                let _ = v.lerp_(&g.square(), k.b2);
                if lr == 0.0 {
                    continue;
                }
                let mut d = v.sqrt();
                let _ = d.g_add_scalar_(k.eps);
                let _ = d.g_mul_scalar_(k.scale);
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

/// The per-step constants of one AdamW update (see [`AdamW::update`]).
#[derive(Debug, Clone, Copy)]
struct Coeffs {
    /// 1 − lr·wd.
    decay: f64,
    /// 1 − β₁.
    b1: f64,
    /// 1 − β₂.
    b2: f64,
    /// ε·√bc₂.
    eps: f64,
    /// −bc₁/(lr·√bc₂), or 0 at lr 0 (moments only).
    scale: f64,
}

/// The AdamW update of one contiguous CPU f32 parameter in one pass: p·decay, m and v lerped
/// toward g and g², then p + m/((√v + eps)·scale).
fn update_loop(p: &mut Tensor, g: &Tensor, m: &mut Tensor, v: &mut Tensor, k: Coeffs) {
    let n = p.numel();
    // SAFETY: the four are distinct contiguous CPU f32 tensors of `n` values (the optimiser's own
    // moments, a parameter and its gradient), alive for this call; nothing else touches them
    // while the update runs under `no_grad`.
    let (pv, gv, mv, vv) = unsafe {
        (
            std::slice::from_raw_parts_mut(p.data_ptr() as *mut f32, n),
            std::slice::from_raw_parts(g.data_ptr() as *const f32, n),
            std::slice::from_raw_parts_mut(m.data_ptr() as *mut f32, n),
            std::slice::from_raw_parts_mut(v.data_ptr() as *mut f32, n),
        )
    };
    let (decay, b1, b2, eps, scale) =
        (k.decay as f32, k.b1 as f32, k.b2 as f32, k.eps as f32, k.scale as f32);
    let kernel = |p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]| {
        for i in 0..p.len() {
            let gi = g[i];
            m[i] += b1 * (gi - m[i]);
            v[i] += b2 * (gi * gi - v[i]);
            let mut pi = p[i] * decay;
            if scale != 0.0 {
                pi += m[i] / ((v[i].sqrt() + eps) * scale);
            }
            p[i] = pi;
        }
    };
    // Parts of ≥ 64k values on libtorch's own threads (see `parallel`).
    let parts = crate::parallel::threads().min(n / 65_536).max(1);
    let per = n.div_ceil(parts);
    let chunks: Vec<_> = pv
        .chunks_mut(per)
        .zip(gv.chunks(per))
        .zip(mv.chunks_mut(per).zip(vv.chunks_mut(per)))
        .map(Mutex::new)
        .collect();
    crate::parallel::run_parts(chunks.len(), &|t| {
        let mut guard = chunks[t].lock().expect("one part per thread");
        let ((p, g), (m, v)) = &mut *guard;
        kernel(p, g, m, v);
    });
}

/// Cosine decay from `peak` at step 0 to 0 at `total` steps.
pub fn cosine_lr(peak: f64, step: usize, total: usize) -> f64 {
    0.5 * peak * (1.0 + (std::f64::consts::PI * step as f64 / total.max(1) as f64).cos())
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind, nn, nn::OptimizerConfig};

    /// Same updates as libtorch's own AdamW (to float rounding) on a small regression, through
    /// the one-pass loop (f32) and the tch-op path (f64), from stored or explicit gradients.
    #[test]
    fn matches_libtorch_adamw() {
        #[derive(PartialEq)]
        enum Which {
            Ours,
            OursExplicit,
            Libtorch,
        }
        let run = |which: Which, kind: Kind| {
            // Fixed values instead of the global RNG, which tests running beside this one also draw from.
            let wave = |n: i64, f: f64| (Tensor::arange(n, (kind, Device::Cpu)) * f).sin();
            let mut vs = nn::VarStore::new(Device::Cpu);
            let mut lin = nn::linear(vs.root() / "l", 5, 3, Default::default());
            vs.set_kind(kind);
            tch::no_grad(|| {
                lin.ws.copy_(&(wave(15, 1.3) * 0.4).view([3, 5]));
                lin.bs.as_mut().unwrap().copy_(&(wave(3, 0.7) * 0.1));
            });
            let x = wave(160, 0.37).view([32, 5]);
            let y = wave(96, 0.91).view([32, 3]);
            let cfg = AdamWConfig { weight_decay: 0.01, ..Default::default() };
            let mut mine = AdamW::new(&vs, cfg);
            let mut theirs =
                nn::AdamW { wd: cfg.weight_decay, ..Default::default() }.build(&vs, 1e-2).unwrap();
            for _ in 0..50 {
                let loss = nn::Module::forward(&lin, &x).mse_loss(&y, tch::Reduction::Mean);
                match which {
                    Which::Ours => mine.backward_step(&loss, 1e-2),
                    Which::OursExplicit => {
                        let mut vars = vs.variables();
                        vars.values_mut().for_each(|t| t.zero_grad());
                        loss.backward();
                        let grads: Vec<(String, Tensor)> =
                            vars.iter_mut().map(|(k, t)| (k.clone(), t.grad().copy())).collect();
                        // The stored gradients are cleared: the update must use the explicit ones.
                        vars.values_mut().for_each(|t| t.zero_grad());
                        mine.step_with(1e-2, &grads);
                    }
                    Which::Libtorch => theirs.backward_step(&loss),
                }
            }
            lin.ws.to_kind(Kind::Float).copy()
        };
        for kind in [Kind::Float, Kind::Double] {
            let want = run(Which::Libtorch, kind);
            for which in [Which::Ours, Which::OursExplicit] {
                let diff = (run(which, kind) - &want).abs().max().double_value(&[]);
                assert!(diff < 1e-5, "{kind:?}: max weight difference {diff}");
            }
        }
    }

    #[test]
    fn cosine_schedule_ends_at_zero() {
        assert_eq!(cosine_lr(1.0, 0, 10), 1.0);
        assert!((cosine_lr(1.0, 5, 10) - 0.5).abs() < 1e-12);
        assert!(cosine_lr(1.0, 10, 10).abs() < 1e-12);
    }
}
