//! Ensembles of MLPs evaluated as one batched matmul per layer.
//!
//! An [`EnsembleMlp`] of E members maps x (E, B, in) — or a shared (B, in) broadcast to every
//! member — to (E, B, out): each hidden layer is `baddbmm` (E, B, in)×(E, in, h) → LayerNorm over
//! h with per-member affine → ReLU; the head is a plain batched linear. The critic ensemble is
//! E = 4 (or any size) members; actors are E = 1. One code path serves both, and the batched form
//! is one kernel per layer instead of E.

use tch::{Kind, Tensor, nn};

use crate::config::Precision;
use crate::fused::{self, RowStats};

/// One batched linear layer: weight (E, in, out), bias (E, 1, out).
#[derive(Debug)]
struct Layer {
    w: Tensor,
    b: Tensor,
    /// LayerNorm gain and bias (E, 1, out); `None` for the head.
    ln: Option<(Tensor, Tensor)>,
    /// The var-store names of w, b, and the LayerNorm gain and bias.
    names: [String; 4],
}

/// An ensemble of MLPs (see the module docs).
#[derive(Debug)]
pub struct EnsembleMlp {
    layers: Vec<Layer>,
    members: i64,
    precision: Precision,
}

/// What [`EnsembleMlp::forward_tape`] keeps for [`EnsembleMlp::backward`], per layer.
#[derive(Debug)]
pub struct Tape {
    steps: Vec<Step>,
}

#[derive(Debug)]
struct Step {
    /// The layer's input (E, B, in), or the shared (B, in) for the first, in the compute kind
    /// (bf16 under [`Precision::Bf16`]: cast once in the forward, read again by the weight
    /// gradient).
    input: Tensor,
    /// The layer's weights (E, in, out) in the compute kind, as the forward multiplied them.
    w: Tensor,
    /// Hidden layers: the pre-LayerNorm z and the output (both in the compute kind) and the row
    /// statistics.
    hidden: Option<(Tensor, Tensor, RowStats)>,
}

/// Which gradients [`EnsembleMlp::backward`] computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Need {
    /// Every parameter's (for the network's own update).
    Weights,
    /// Only the input's, columns `start..start + len` of the shared (B, in) input, summed over
    /// members (e.g. ∂Q/∂action for an actor update through a frozen critic).
    Input { start: i64, len: i64 },
}

/// Gradients from [`EnsembleMlp::backward`].
#[derive(Debug)]
pub struct Grads {
    /// (var-store name, gradient) of every parameter, for [`Need::Weights`].
    pub params: Vec<(String, Tensor)>,
    /// (B, len), for [`Need::Input`].
    pub input: Option<Tensor>,
}

impl EnsembleMlp {
    /// `members` MLPs `input → hidden… → output` under `vs`. Weights start as in torch's
    /// `nn.Linear` (U(±1/√fan_in)); with `head_scale` = Some(s) the head's weights are U(±s) and
    /// its bias 0 (a near-zero initial output, e.g. for a residual actor).
    pub fn new(
        vs: &nn::Path,
        members: usize,
        input: usize,
        hidden: &[usize],
        output: usize,
        head_scale: Option<f64>,
        precision: Precision,
    ) -> Self {
        let e = members as i64;
        let mut dims = vec![input];
        dims.extend_from_slice(hidden);
        dims.push(output);
        let n = dims.len() - 1;
        let layers = (0..n)
            .map(|i| {
                let (fi, fo) = (dims[i] as i64, dims[i + 1] as i64);
                let bound = 1.0 / (fi as f64).sqrt();
                let last = i + 1 == n;
                let (wb, bb) = match (last, head_scale) {
                    (true, Some(s)) => (s, 0.0),
                    _ => (bound, bound),
                };
                let p = vs / format!("l{i}");
                let w = p.uniform("w", &[e, fi, fo], -wb, wb);
                let b =
                    if bb > 0.0 { p.uniform("b", &[e, 1, fo], -bb, bb) } else { p.zeros("b", &[e, 1, fo]) };
                let ln = (!last).then(|| (p.ones("ln_g", &[e, 1, fo]), p.zeros("ln_b", &[e, 1, fo])));
                let names = ["w", "b", "ln_g", "ln_b"].map(|k| p.path(k));
                Layer { w, b, ln, names }
            })
            .collect();
        Self { layers, members: e, precision }
    }

    /// Number of members E.
    pub fn members(&self) -> usize {
        self.members as usize
    }

    /// x (E, B, in) or (B, in) → (E, B, out), differentiable by libtorch's autograd.
    pub fn forward(&self, x: &Tensor) -> Tensor {
        self.run(x, self.members, &|t| t.shallow_clone(), fused::Path::Ops, false).0
    }

    /// The same values as [`EnsembleMlp::forward`] without autograd, through the fused
    /// LayerNorm + ReLU (for forwards that are never back-propagated: targets, diagnostics).
    pub fn infer(&self, x: &Tensor) -> Tensor {
        tch::no_grad(|| self.run(x, self.members, &|t| t.shallow_clone(), fused::Path::Auto, false).0)
    }

    /// The members `idx` (K distinct indices) only, as [`EnsembleMlp::infer`]: x (K, B, in) or
    /// (B, in) → (K, B, out), the same values as rows `idx` of the full forward at K/E of its cost
    /// (e.g. the 2 target heads of a Bellman target out of 4).
    pub fn infer_members(&self, x: &Tensor, idx: &Tensor) -> Tensor {
        tch::no_grad(|| self.run(x, idx.size()[0], &|t| t.index_select(0, idx), fused::Path::Auto, false).0)
    }

    /// The forward of [`EnsembleMlp::infer`] keeping what [`EnsembleMlp::backward`] needs:
    /// x (B, in) → (E, B, out) and the tape.
    pub fn forward_tape(&self, x: &Tensor) -> (Tensor, Tape) {
        let (y, tape) =
            tch::no_grad(|| self.run(x, self.members, &|t| t.shallow_clone(), fused::Path::Auto, true));
        (y, tape.expect("kept"))
    }

    /// Back-propagates `dout` = ∂L/∂y (E, B, out) through the forward that made `tape` by hand
    /// (matmuls for the linear layers, [`fused::backward`] for LayerNorm + ReLU), computing only
    /// what `need` asks for. The same gradients as libtorch's autograd of
    /// [`EnsembleMlp::forward`] (tested), with a third fewer passes over the activations.
    pub fn backward(&self, tape: &Tape, dout: &Tensor, need: Need) -> Grads {
        tch::no_grad(|| {
            let mut params = Vec::new();
            let mut grad = dout.shallow_clone();
            for (i, (l, st)) in self.layers.iter().zip(&tape.steps).enumerate().rev() {
                let (dz, db) = match (&st.hidden, &l.ln) {
                    (Some((z, out, stats)), Some((g, _))) => {
                        let lg = fused::backward(&grad, z, out, stats, g, fused::Path::Auto);
                        if need == Need::Weights {
                            params.push((l.names[2].clone(), lg.dg));
                            params.push((l.names[3].clone(), lg.dbeta));
                        }
                        (lg.dz, lg.dbias)
                    }
                    _ => {
                        let db = grad.sum_dim_intlist(1, true, Kind::Float);
                        (grad, db)
                    }
                };
                // dz in the compute kind once, for both products below.
                let dz = self.compute(&dz);
                if need == Need::Weights {
                    let x_t = st.input.transpose(-1, -2);
                    params.push((l.names[0].clone(), x_t.matmul(&dz).to_kind(Kind::Float)));
                    params.push((l.names[1].clone(), db));
                }
                grad = match (i, need) {
                    (0, Need::Weights) => break,
                    (0, Need::Input { start, len }) => {
                        let w = st.w.narrow(1, start, len).transpose(-1, -2);
                        let dx = dz.matmul(&w).to_kind(Kind::Float);
                        return Grads { params, input: Some(dx.sum_dim_intlist(0, false, Kind::Float)) };
                    }
                    // In the compute kind: the fused backward below reads bf16.
                    _ => dz.matmul(&st.w.transpose(-1, -2)),
                };
            }
            Grads { params, input: None }
        })
    }

    /// `t` in the kind the matmuls run in (bf16 under [`Precision::Bf16`], else `t` itself).
    fn compute(&self, t: &Tensor) -> Tensor {
        match self.precision {
            Precision::F32 => t.shallow_clone(),
            Precision::Bf16 => t.to_kind(Kind::BFloat16),
        }
    }

    /// The layers on `members` rows of the stacked weights, each weight tensor picked by `pick`;
    /// with `keep`, the tape for [`EnsembleMlp::backward`].
    fn run(
        &self,
        x: &Tensor,
        members: i64,
        pick: &dyn Fn(&Tensor) -> Tensor,
        path: fused::Path,
        keep: bool,
    ) -> (Tensor, Option<Tape>) {
        let mut steps = Vec::new();
        let mut h = x.shallow_clone();
        for l in &self.layers {
            // Each operand cast to the compute kind once (a shared input before it is expanded).
            let (w, b, x) = (self.compute(&pick(&l.w)), self.compute(&pick(&l.b)), self.compute(&h));
            let input = if x.dim() == 2 {
                x.unsqueeze(0).expand([members, -1, -1], false)
            } else {
                x.shallow_clone()
            };
            // Hidden layers hand z to the fused LayerNorm in the compute kind (it reads bf16 and
            // writes its output in bf16, the next layer's input); the head's output is f32.
            let z = b.baddbmm(&input, &w, 1.0, 1.0);
            let z = if l.ln.is_some() { z } else { z.to_kind(Kind::Float) };
            let (out, hidden) = match &l.ln {
                Some((g, beta)) => {
                    let (out, stats) = fused::forward(&z, &pick(g), &pick(beta), keep, path);
                    let hidden = stats.map(|s| (z, out.shallow_clone(), s));
                    (out, hidden)
                }
                None => (z, None),
            };
            if keep {
                steps.push(Step { input: x, w, hidden });
            }
            h = out;
        }
        (h, keep.then_some(Tape { steps }))
    }
}

/// Polyak update `target ← (1 − τ)·target + τ·online` over two var stores of the same layout.
pub fn polyak(target: &nn::VarStore, online: &nn::VarStore, tau: f64) {
    let src = online.variables();
    tch::no_grad(|| {
        for (name, mut t) in target.variables() {
            let s = &src[&name];
            let _ = t.lerp_(s, tau);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    #[test]
    fn batched_members_equal_separate_evaluation_and_are_independent() {
        tch::manual_seed(0);
        let vs = nn::VarStore::new(Device::Cpu);
        let net = EnsembleMlp::new(&vs.root(), 3, 5, &[8, 8], 2, None, Precision::F32);
        let x = Tensor::randn([4, 5], (Kind::Float, Device::Cpu));
        let y = net.forward(&x);
        assert_eq!(y.size(), [3, 4, 2]);
        // Member 1 by hand: the same math one member at a time.
        let mut h = x.shallow_clone();
        for l in &net.layers {
            h = h.matmul(&l.w.get(1)) + l.b.get(1);
            if let Some((g, b)) = &l.ln {
                h = (h.layer_norm([8], None::<Tensor>, None::<Tensor>, 1e-5, false) * g.get(1) + b.get(1))
                    .relu();
            }
        }
        assert!(f64::try_from((y.get(1) - h).abs().max()).unwrap() < 1e-5);
        assert!(f64::try_from((y.get(0) - y.get(1)).abs().max()).unwrap() > 1e-3, "members differ");
        // A gradient through member 0 only touches member 0's weights.
        y.get(0).sum(Kind::Float).backward();
        let g = net.layers[0].w.grad();
        assert!(f64::try_from(g.get(0).abs().sum(Kind::Float)).unwrap() > 0.0);
        assert_eq!(f64::try_from(g.get(1).abs().sum(Kind::Float)).unwrap(), 0.0);
    }

    #[test]
    fn a_subset_of_members_equals_those_rows_of_the_full_forward() {
        tch::manual_seed(2);
        let vs = nn::VarStore::new(Device::Cpu);
        for precision in [Precision::F32, Precision::Bf16] {
            let net = EnsembleMlp::new(&vs.root(), 4, 5, &[8, 8], 1, None, precision);
            let x = Tensor::randn([6, 5], (Kind::Float, Device::Cpu));
            let idx = Tensor::from_slice(&[3i64, 1]);
            let sub = net.infer_members(&x, &idx);
            assert_eq!(sub.size(), [2, 6, 1]);
            let full = net.forward(&x).index_select(0, &idx);
            assert!(f64::try_from((sub - full).abs().max()).unwrap() < 1e-6);
        }
    }

    /// The hand-written backward equals libtorch's autograd: every parameter's gradient, and the
    /// input's on a column range; the fused forward equals the autograd one.
    #[test]
    fn manual_backward_matches_autograd() {
        // bf16: one rounding of z flips the next layer's bf16 casts, so ~1e-3 apart forward.
        for (precision, tol_fwd, tol) in [(Precision::F32, 1e-5, 1e-4), (Precision::Bf16, 1e-2, 3e-2)] {
            tch::manual_seed(4);
            let vs = nn::VarStore::new(Device::Cpu);
            let net = EnsembleMlp::new(&vs.root().sub("c"), 3, 9, &[48, 40], 2, None, precision);
            let f = (Kind::Float, Device::Cpu);
            let x = Tensor::randn([300, 9], f);
            let dout = Tensor::randn([3, 300, 2], f);
            let rel = |a: &Tensor, b: &Tensor| {
                ((a - b).abs().max() / b.abs().max().clamp_min(1e-6)).double_value(&[])
            };
            // Autograd reference.
            let xg = x.set_requires_grad(true);
            let y = net.forward(&xg);
            (&y * &dout).sum(Kind::Float).backward();
            let (out, tape) = net.forward_tape(&x.detach());
            let r = rel(&out, &y.detach());
            assert!(r < tol_fwd, "{precision:?}: fused forward = autograd forward ({r})");
            assert!(rel(&net.infer(&x.detach()), &out) == 0.0, "infer = forward_tape");
            let grads = net.backward(&tape, &dout, Need::Weights);
            let vars = vs.variables();
            assert_eq!(grads.params.len(), vars.len(), "every parameter has a gradient");
            for (name, g) in &grads.params {
                let r = rel(g, &vars[name].grad());
                assert!(r < tol, "{precision:?} {name}: relative difference {r}");
            }
            let dx = net.backward(&tape, &dout, Need::Input { start: 4, len: 5 }).input.unwrap();
            assert_eq!(dx.size(), [300, 5]);
            let r = rel(&dx, &xg.grad().narrow(1, 4, 5));
            assert!(r < tol, "{precision:?} input gradient: relative difference {r}");
        }
    }

    #[test]
    fn a_near_zero_head_starts_near_zero_and_bf16_agrees_with_f32() {
        tch::manual_seed(1);
        let vs = nn::VarStore::new(Device::Cpu);
        let net = EnsembleMlp::new(&vs.root(), 1, 6, &[16], 3, Some(1e-3), Precision::F32);
        let x = Tensor::randn([10, 6], (Kind::Float, Device::Cpu));
        let y = net.forward(&x);
        assert!(f64::try_from(y.abs().max()).unwrap() < 0.05);
        let bf = EnsembleMlp {
            layers: std::mem::take(&mut { net }.layers),
            members: 1,
            precision: Precision::Bf16,
        };
        let z = bf.forward(&x);
        assert!(f64::try_from((z - y).abs().max()).unwrap() < 5e-3);
    }

    #[test]
    fn polyak_moves_targets_by_tau() {
        let (a, b) = (nn::VarStore::new(Device::Cpu), nn::VarStore::new(Device::Cpu));
        let _ = a.root().zeros("w", &[2]);
        let _ = b.root().ones("w", &[2]);
        polyak(&a, &b, 0.25);
        assert_eq!(Vec::<f32>::try_from(&a.variables()["w"]).unwrap(), vec![0.25, 0.25]);
    }
}
