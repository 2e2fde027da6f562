//! The shared per-object encoder in front of a policy network (MLP-BC's trunk, DPFM-BC's
//! conditioning encoder).
//!
//! The input (B, D') is split into the proprioceptive part (B, P), the objects (B, N, S) (one
//! block of S values per stick or wire, [`ObjectBlocks`]) and the rest (B, R) (the `obs+phase`
//! one-hots); one small MLP (`[width, ReLU] × m`, the same weights for every object) maps each
//! object to (B, N, E), and the network behind it sees `[proprio, object 0 … object N−1
//! encodings, rest]` (B, P + N·E + R), so it still knows which object is which.
//!
//! With `set` pooling each object is encoded together with the proprioception (`[object,
//! proprio]` → (B, N, E), so an encoding can say "the object my hand is over"), and the
//! encodings are pooled instead of concatenated — an attention read-out (a learned score per
//! encoding, softmax over the objects) beside a max over the objects — so the network behind it
//! sees (B, P + 2E) whatever N is (`obs` conditioning only: the `obs+phase` one-hots are N-wide).

use tch::{Tensor, nn, nn::Module};
use wiresort_env::ObjectBlocks;

/// `[width, ReLU]` layers between `dims` (variables `{prefix}0`, `{prefix}1`, … under `path`).
pub(crate) fn linears(path: &nn::Path, prefix: &str, dims: &[usize]) -> Vec<nn::Linear> {
    dims.windows(2)
        .enumerate()
        .map(|(i, w)| nn::linear(path / format!("{prefix}{i}"), w[0] as i64, w[1] as i64, Default::default()))
        .collect()
}

/// The shared encoder and where the objects lie in the input.
#[derive(Debug)]
pub struct ObjectEncoder {
    blocks: ObjectBlocks,
    layers: Vec<nn::Linear>,
    /// Set pooling: the attention score of an object's encoding (E → 1).
    score: Option<nn::Linear>,
}

impl ObjectEncoder {
    /// The encoder of widths `widths` over `blocks` under `path` (variables `e0`, `e1`, …, and
    /// `s` with `set` pooling), or `None` where there is nothing to encode (no blocks, no or
    /// empty widths, no objects).
    pub fn new(
        path: &nn::Path,
        blocks: Option<ObjectBlocks>,
        widths: Option<&[usize]>,
        set: bool,
    ) -> Option<Self> {
        let (blocks, widths) = (blocks?, widths?);
        let &width = widths.last()?;
        if blocks.count == 0 {
            return None;
        }
        let mut dims = vec![blocks.size + if set { blocks.start } else { 0 }];
        dims.extend(widths);
        let score = set.then(|| nn::linear(path / "s", width as i64, 1, Default::default()));
        Some(Self { blocks, layers: linears(path, "e", &dims), score })
    }

    /// Width E of one object's encoding.
    fn width(&self) -> usize {
        self.layers.last().map_or(self.blocks.size, |l| l.ws.size()[0] as usize)
    }

    /// Width of the encoded input for a flat input of `input` values.
    pub fn output_dim(&self, input: usize) -> usize {
        let ObjectBlocks { start, size, count } = self.blocks;
        match self.score {
            Some(_) => start + 2 * self.width(),
            None => input - size * count + self.width() * count,
        }
    }
}

impl Module for ObjectEncoder {
    /// (B, D') → (B, P + N·E + R); with set pooling (B, P + N'·S) → (B, P + 2E) for any N'.
    fn forward(&self, x: &Tensor) -> Tensor {
        let ObjectBlocks { start, size, count } = self.blocks;
        let (b, d) = (x.size()[0], x.size()[1]);
        let count = if self.score.is_some() { (d as usize - start) / size } else { count };
        let end = (start + size * count) as i64;
        let proprio = x.narrow(1, 0, start as i64);
        let mut h = x.narrow(1, start as i64, end - start as i64).reshape([b, count as i64, size as i64]);
        if self.score.is_some() {
            // Every object beside the proprioception: (B, N, S + P).
            h = Tensor::cat(&[h, proprio.unsqueeze(1).expand([b, count as i64, start as i64], false)], 2);
        }
        for l in &self.layers {
            h = l.forward(&h).relu();
        }
        match &self.score {
            None => Tensor::cat(&[proprio, h.reshape([b, -1]), x.narrow(1, end, d - end)], 1),
            Some(score) => {
                // (B, N, 1) scores → attention weights over the objects.
                let w = score.forward(&h).softmax(1, h.kind());
                let attended = (h.shallow_clone() * w).sum_dim_intlist(1, false, h.kind());
                let (max, _) = h.max_dim(1, false);
                Tensor::cat(&[proprio, attended, max], 1)
            }
        }
    }
}
