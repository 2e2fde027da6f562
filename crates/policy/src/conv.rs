//! The U-Net's 1-D convolutions, computable two ways with the same weights: libtorch's conv ops
//! (training, and the single-episode policy whose evaluations are committed) or im2col and one
//! matmul over all (sample, time) rows (batched inference).
//!
//! Why the second: at the batch sizes of policy inference the conv ops are overhead-bound, and
//! from batch 2 on libtorch hands them to oneDNN, which re-plans and reorders per call. Measured
//! with libtorch 2.13 on one core (PyTorch, `torch.no_grad`, 128 → 128 channels, kernel 5, 2 time
//! steps): batch 1 227 µs (conv) vs 100 µs (matmul), batch 8 355 vs 192 µs; the transposed conv
//! of the up path (32 channels, 4 steps) 60 µs at batch 1 and 233 µs at batch 8.

use tch::{Tensor, nn, nn::Module};

/// How convolutions are computed (the same function up to float rounding, ~1e-6 relative).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConvPath {
    /// libtorch's `conv1d` / `conv_transpose1d` (autograd, training).
    #[default]
    Library,
    /// Pad, unfold and one matmul (inference at small batches).
    Matmul,
}

/// A Conv1d (stride s, symmetric zero padding p) that remembers its geometry.
/// (B, Cin, T) → (B, Cout, ⌊(T + 2p − k)/s⌋ + 1).
#[derive(Debug)]
pub struct Conv {
    layer: nn::Conv1D,
    stride: i64,
    padding: i64,
}

impl Conv {
    /// A conv from `cin` to `cout` channels with kernel `k` (weights under `p`, as `nn::conv1d`).
    pub fn new(p: nn::Path, cin: usize, cout: usize, k: usize, stride: i64, padding: i64) -> Self {
        let c = nn::ConvConfig { stride, padding, ..Default::default() };
        Self { layer: nn::conv1d(p, cin as i64, cout as i64, k as i64, c), stride, padding }
    }

    /// Forward pass.
    pub fn forward(&self, x: &Tensor, path: ConvPath) -> Tensor {
        match path {
            ConvPath::Library => self.layer.forward(x),
            ConvPath::Matmul => {
                let (b, cin) = (x.size()[0], x.size()[1]);
                let w = &self.layer.ws; // (Cout, Cin, k)
                let (cout, k) = (w.size()[0], w.size()[2]);
                let xp = if self.padding > 0 {
                    x.constant_pad_nd([self.padding, self.padding])
                } else {
                    x.shallow_clone()
                };
                let cols = xp.unfold(2, k, self.stride); // (B, Cin, T', k)
                let t = cols.size()[2];
                let cols = cols.permute([0, 2, 1, 3]).reshape([b * t, cin * k]);
                let wt = w.view([cout, cin * k]).tr();
                let y = match &self.layer.bs {
                    Some(bias) => bias.addmm(&cols, &wt),
                    None => cols.matmul(&wt),
                };
                y.view([b, t, cout]).permute([0, 2, 1])
            }
        }
    }
}

/// A ConvTranspose1d with kernel 2s and padding s/2 (the U-Net's 2× up-sampling: s = 2, k = 4,
/// p = 1): (B, C, T) → (B, Cout, s·T).
#[derive(Debug)]
pub struct UpConv {
    layer: nn::ConvTranspose1D,
    stride: i64,
}

impl UpConv {
    /// Up-sampling by `stride` (even) from `cin` to `cout` channels.
    pub fn new(p: nn::Path, cin: usize, cout: usize, stride: i64) -> Self {
        assert!(stride >= 2 && stride % 2 == 0, "an even up-sampling stride");
        let c = nn::ConvTransposeConfig { stride, padding: stride / 2, ..Default::default() };
        Self { layer: nn::conv_transpose1d(p, cin as i64, cout as i64, 2 * stride, c), stride }
    }

    /// Forward pass. The matmul path: z = xᵀW (B, T, Cout, 2, s) holds every input step's
    /// contribution to the two output blocks of s steps it overlaps (τ and τ + 1); the sum of the
    /// two shifted halves is the full output (T + 1 blocks), cropped by the padding s/2 at both ends.
    pub fn forward(&self, x: &Tensor, path: ConvPath) -> Tensor {
        match path {
            ConvPath::Library => self.layer.forward(x),
            ConvPath::Matmul => {
                let (b, cin, t) = (x.size()[0], x.size()[1], x.size()[2]);
                let w = &self.layer.ws; // (Cin, Cout, 2s)
                let (cout, s) = (w.size()[1], self.stride);
                let z = x.transpose(1, 2).reshape([b * t, cin]).matmul(&w.view([cin, cout * 2 * s]));
                let z = z.view([b, t, cout, 2, s]);
                let first = z.select(3, 0).constant_pad_nd([0, 0, 0, 0, 0, 1]); // blocks τ
                let second = z.select(3, 1).constant_pad_nd([0, 0, 0, 0, 1, 0]); // blocks τ + 1
                let full = (first + second).permute([0, 2, 1, 3]).reshape([b, cout, (t + 1) * s]);
                let y = full.narrow(2, s / 2, t * s);
                match &self.layer.bs {
                    Some(bias) => y + bias.view([1, cout, 1]),
                    None => y,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    fn close(a: &Tensor, b: &Tensor) -> f64 {
        assert_eq!(a.size(), b.size());
        (a - b).abs().max().double_value(&[])
    }

    #[test]
    fn matmul_convolutions_equal_the_library_ops() {
        tch::manual_seed(3);
        let vs = nn::VarStore::new(Device::Cpu);
        let convs = [
            Conv::new(vs.root() / "same", 6, 10, 5, 1, 2),
            Conv::new(vs.root() / "point", 6, 4, 1, 1, 0),
            Conv::new(vs.root() / "down", 6, 6, 3, 2, 1),
        ];
        let up = UpConv::new(vs.root() / "up", 6, 5, 2);
        for (b, t) in [(1, 8), (3, 4), (5, 2), (2, 1)] {
            let x = Tensor::randn([b, 6, t], (Kind::Float, Device::Cpu));
            for c in &convs {
                let d = close(&c.forward(&x, ConvPath::Matmul), &c.forward(&x, ConvPath::Library));
                assert!(d < 1e-5, "conv at batch {b}, length {t}: {d}");
            }
            let d = close(&up.forward(&x, ConvPath::Matmul), &up.forward(&x, ConvPath::Library));
            assert!(d < 1e-5, "up-conv at batch {b}, length {t}: {d}");
        }
    }
}
