//! The MLP of MLP-BC: `in → [hidden, ReLU] × k → 7, tanh`.

use serde::{Deserialize, Serialize};
use tch::{Tensor, nn, nn::Module};

/// Network shape.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MlpConfig {
    /// Widths of the hidden layers.
    pub hidden: Vec<usize>,
}

impl Default for MlpConfig {
    fn default() -> Self {
        Self { hidden: vec![256, 256, 256] }
    }
}

/// The network. Shapes: input (B, in) → output (B, out) in (−1, 1).
#[derive(Debug)]
pub struct Mlp {
    layers: Vec<nn::Linear>,
}

impl Mlp {
    /// Creates the layers under `path` (variables `l0`, `l1`, ...).
    pub fn new(path: &nn::Path, input: usize, output: usize, cfg: &MlpConfig) -> Self {
        let mut dims = vec![input];
        dims.extend(&cfg.hidden);
        dims.push(output);
        let layers = dims
            .windows(2)
            .enumerate()
            .map(|(i, w)| nn::linear(path / format!("l{i}"), w[0] as i64, w[1] as i64, Default::default()))
            .collect();
        Self { layers }
    }
}

impl Module for Mlp {
    fn forward(&self, x: &Tensor) -> Tensor {
        let last = self.layers.len() - 1;
        let mut h = x.shallow_clone();
        for (i, l) in self.layers.iter().enumerate() {
            h = l.forward(&h);
            h = if i < last { h.relu() } else { h.tanh() };
        }
        h
    }
}
