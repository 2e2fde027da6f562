//! The MLP of MLP-BC: `in → [hidden, ReLU] × k → 7·H, tanh`, optionally with the shared
//! per-object encoder ([`crate::object_encoder`]) in front: concatenated per-object encodings,
//! or with `object_set` pooled ones, so one network runs at any number of objects. With the
//! `gmm` head ([`crate::head`]) the last layer parameterises a Gaussian mixture instead.

use serde::{Deserialize, Serialize};
use tch::{Tensor, nn, nn::Module};
use wiresort_env::ObjectBlocks;

use crate::head::ActionHead;
use crate::object_encoder::{ObjectEncoder, linears};

/// Network shape.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MlpConfig {
    /// Widths of the hidden layers.
    pub hidden: Vec<usize>,
    /// Widths of the shared per-object encoder (none: the flat input feeds the trunk).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_encoder: Option<Vec<usize>>,
    /// Pool the object encodings (attention and max over objects) instead of concatenating them:
    /// the network then takes any number of objects (needs `object_encoder`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub object_set: bool,
    /// Predict a chunk of the next H actions and execute the first E of it (MLP-BC; none: one
    /// action per step, as before, and left out of the JSON).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chunk: Option<crate::chunks::ActionChunk>,
    /// How the last layer becomes actions (tanh + MSE, or a Gaussian mixture; the default tanh
    /// is left out of the JSON, so configs from before the head existed are unchanged).
    #[serde(default, skip_serializing_if = "ActionHead::is_tanh")]
    pub head: ActionHead,
}

impl MlpConfig {
    /// Actions per prediction, H (1 without a chunk).
    pub fn horizon(&self) -> usize {
        self.chunk.map_or(1, |c| c.horizon)
    }
}

impl Default for MlpConfig {
    fn default() -> Self {
        Self {
            hidden: vec![256, 256, 256],
            object_encoder: None,
            object_set: false,
            chunk: None,
            head: ActionHead::Tanh,
        }
    }
}

/// The network. Shapes: input (B, in) → output (B, out) in (−1, 1); the last layer has
/// `head.outputs(out)` values.
#[derive(Debug)]
pub struct Mlp {
    objects: Option<ObjectEncoder>,
    layers: Vec<nn::Linear>,
    head: ActionHead,
    /// Action values per prediction, out = 7·H.
    out: usize,
}

impl Mlp {
    /// Creates the layers under `path` (variables `l0`, `l1`, ...) for a flat input.
    pub fn new(path: &nn::Path, input: usize, output: usize, cfg: &MlpConfig) -> Self {
        Self::with_objects(path, input, output, cfg, None)
    }

    /// As [`Mlp::new`], with the shared object encoder (variables `e0`, `e1`, ...) over `blocks`
    /// where `cfg.object_encoder` asks for one (an input without objects stays flat).
    pub fn with_objects(
        path: &nn::Path,
        input: usize,
        output: usize,
        cfg: &MlpConfig,
        blocks: Option<ObjectBlocks>,
    ) -> Self {
        let objects = ObjectEncoder::new(path, blocks, cfg.object_encoder.as_deref(), cfg.object_set);
        let trunk_in = objects.as_ref().map_or(input, |o| o.output_dim(input));
        let mut dims = vec![trunk_in];
        dims.extend(&cfg.hidden);
        dims.push(cfg.head.outputs(output));
        Self { objects, layers: linears(path, "l", &dims), head: cfg.head, out: output }
    }

    /// The last layer's values, (B, in) → (B, head.outputs(out)).
    fn raw(&self, x: &Tensor) -> Tensor {
        let last = self.layers.len() - 1;
        let mut h = match &self.objects {
            Some(o) => o.forward(x),
            None => x.shallow_clone(),
        };
        for (i, l) in self.layers.iter().enumerate() {
            h = l.forward(&h);
            if i < last {
                h = h.relu();
            }
        }
        h
    }

    /// The head's training loss for inputs `x` (B, in) and normalised targets `y` (B, out) over
    /// the entries `mask` (B, out) keeps ([`ActionHead::loss`]).
    pub fn loss(&self, x: &Tensor, y: &Tensor, mask: Option<&Tensor>) -> Tensor {
        self.head.loss(&self.raw(x), y, mask)
    }
}

impl Module for Mlp {
    fn forward(&self, x: &Tensor) -> Tensor {
        self.head.act(&self.raw(x), self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    #[test]
    fn the_object_encoder_shares_its_weights_and_keeps_the_objects_apart() {
        tch::manual_seed(0);
        let vs = nn::VarStore::new(Device::Cpu);
        let blocks = ObjectBlocks { start: 2, size: 3, count: 2 };
        let cfg = MlpConfig { hidden: vec![8], object_encoder: Some(vec![4]), ..MlpConfig::default() };
        // 2 proprio + 2 objects × 3 + 1 context value.
        let net = Mlp::with_objects(&vs.root(), 9, 7, &cfg, Some(blocks));
        let names: Vec<String> = vs.variables().into_keys().collect();
        assert!(names.contains(&"e0.weight".to_string()) && !names.iter().any(|n| n.starts_with("e1")));
        // The trunk sees 2 + 2·4 + 1 = 11 values.
        assert_eq!(vs.variables()["l0.weight"].size(), vec![8, 11]);
        let x = Tensor::randn([5, 9], (Kind::Float, Device::Cpu));
        assert_eq!(net.forward(&x).size(), vec![5, 7]);
        // Swapping the two objects changes the output (their order is kept), and the encoding
        // of each object is the same function of its block.
        let swapped =
            Tensor::cat(&[x.narrow(1, 0, 2), x.narrow(1, 5, 3), x.narrow(1, 2, 3), x.narrow(1, 8, 1)], 1);
        assert!(!net.forward(&x).allclose(&net.forward(&swapped), 1e-6, 1e-6, false));
        let o = net.objects.as_ref().unwrap();
        let e = o.forward(&x);
        let es = o.forward(&swapped);
        assert!(e.narrow(1, 2, 4).allclose(&es.narrow(1, 6, 4), 1e-6, 1e-6, false));
    }

    #[test]
    fn the_object_set_runs_at_any_count_and_ignores_the_objects_order() {
        tch::manual_seed(0);
        let vs = nn::VarStore::new(Device::Cpu);
        // Trained with 2 objects of 3 values behind 2 proprioceptive values.
        let blocks = ObjectBlocks { start: 2, size: 3, count: 2 };
        let cfg = MlpConfig {
            hidden: vec![8],
            object_encoder: Some(vec![4]),
            object_set: true,
            ..MlpConfig::default()
        };
        let net = Mlp::with_objects(&vs.root(), 8, 7, &cfg, Some(blocks));
        // Each object is encoded beside the proprioception (3 + 2 → 4), scored 4 → 1, and the
        // trunk sees 2 + 2·4 values whatever the count.
        assert_eq!(vs.variables()["e0.weight"].size(), vec![4, 5]);
        assert_eq!(vs.variables()["s.weight"].size(), vec![1, 4]);
        assert_eq!(vs.variables()["l0.weight"].size(), vec![8, 10]);
        for n in [1, 2, 4] {
            let x = Tensor::randn([5, 2 + 3 * n], (Kind::Float, Device::Cpu));
            let y = net.forward(&x);
            assert_eq!(y.size(), vec![5, 7]);
            // Reversing the objects' order gives the same action.
            let mut parts = vec![x.narrow(1, 0, 2)];
            parts.extend((0..n).rev().map(|k| x.narrow(1, 2 + 3 * k, 3)));
            assert!(y.allclose(&net.forward(&Tensor::cat(&parts, 1)), 1e-5, 1e-5, false), "n = {n}");
        }
    }
}
