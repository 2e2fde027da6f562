//! Ensembles of MLPs evaluated as one batched matmul per layer.
//!
//! An [`EnsembleMlp`] of E members maps x (E, B, in) — or a shared (B, in) broadcast to every
//! member — to (E, B, out): each hidden layer is `baddbmm` (E, B, in)×(E, in, h) → LayerNorm over
//! h with per-member affine → ReLU; the head is a plain batched linear. The critic ensemble is
//! E = 4 (or any size) members; actors are E = 1. One code path serves both, and the batched form
//! is one kernel per layer instead of E.

use tch::{Kind, Tensor, nn};

use crate::config::Precision;

/// One batched linear layer: weight (E, in, out), bias (E, 1, out).
#[derive(Debug)]
struct Layer {
    w: Tensor,
    b: Tensor,
    /// LayerNorm gain and bias (E, 1, out); `None` for the head.
    ln: Option<(Tensor, Tensor)>,
}

/// An ensemble of MLPs (see the module docs).
#[derive(Debug)]
pub struct EnsembleMlp {
    layers: Vec<Layer>,
    members: i64,
    precision: Precision,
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
                Layer { w, b, ln }
            })
            .collect();
        Self { layers, members: e, precision }
    }

    /// Number of members E.
    pub fn members(&self) -> usize {
        self.members as usize
    }

    /// x (E, B, in) or (B, in) → (E, B, out).
    pub fn forward(&self, x: &Tensor) -> Tensor {
        self.forward_layers(x, self.members, |t| t.shallow_clone())
    }

    /// The members `idx` (K distinct indices) only: x (K, B, in) or (B, in) → (K, B, out), the
    /// same values as rows `idx` of [`EnsembleMlp::forward`] at K/E of its cost (e.g. the 2
    /// target heads of a Bellman target out of 4).
    pub fn forward_members(&self, x: &Tensor, idx: &Tensor) -> Tensor {
        self.forward_layers(x, idx.size()[0], |t| t.index_select(0, idx))
    }

    /// The layers on `members` rows of the stacked weights, each weight tensor picked by `pick`.
    fn forward_layers(&self, x: &Tensor, members: i64, pick: impl Fn(&Tensor) -> Tensor) -> Tensor {
        let mut h =
            if x.dim() == 2 { x.unsqueeze(0).expand([members, -1, -1], false) } else { x.shallow_clone() };
        for l in &self.layers {
            let (w, b) = (pick(&l.w), pick(&l.b));
            h = match self.precision {
                Precision::F32 => b.baddbmm(&h, &w, 1.0, 1.0),
                Precision::Bf16 => {
                    let bf = Kind::BFloat16;
                    b.to_kind(bf).baddbmm(&h.to_kind(bf), &w.to_kind(bf), 1.0, 1.0).to_kind(Kind::Float)
                }
            };
            if let Some((g, beta)) = &l.ln {
                // LayerNorm without affine, then the per-member affine as one `addcmul` and an
                // in-place ReLU: two fewer passes over (E, B, h) forward and backward than
                // `·g + b` then `relu()` (measured 23.4 → 19.8 ms per critic-ensemble forward +
                // backward at E 4, B 512, h 512).
                let last = *h.size().last().expect("3-d");
                let n = h.layer_norm([last], None::<Tensor>, None::<Tensor>, 1e-5, false);
                h = pick(beta).addcmul(&n, &pick(g)).relu_();
            }
        }
        h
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
            let sub = net.forward_members(&x, &idx);
            assert_eq!(sub.size(), [2, 6, 1]);
            let full = net.forward(&x).index_select(0, &idx);
            assert!(f64::try_from((sub - full).abs().max()).unwrap() < 1e-6);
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
