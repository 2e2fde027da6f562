//! The learned phase detector's network: a causal sequence model over the observation history
//! that outputs (phase, active object) logits at every step.
//!
//! Shapes: input (B, T, D) normalised observations → logits (B, T, 8 + N) (the phase's 8 logits,
//! then the active object's N). Two architectures, both causal (step t sees steps ≤ t only):
//! - `gru`: a stacked GRU (hidden H, `layers` layers) and a linear head;
//! - `tcn`: a temporal convolution stack (kernel K, dilations 1, 2, 4, …, one per layer, ReLU,
//!   residual connections), receptive field `1 + (K − 1)(2^layers − 1)` steps, and a linear head.
//!
//! Streaming ([`PhaseNet::stream`]) gives exactly the sequence outputs one step at a time: the GRU
//! carries its hidden state, the TCN keeps a window of its receptive field (tested).

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};
use tch::nn::{self, Module, RNN};
use tch::{Kind, Tensor};
use wiresort_oracle::Phase;

/// Sequence architecture of the phase detector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum PhaseArch {
    /// Gated recurrent unit (unbounded memory).
    #[default]
    Gru,
    /// Causal dilated temporal convolution (a fixed window of history).
    Tcn,
}

/// Shape of the phase detector's network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhaseNetConfig {
    /// Architecture.
    pub arch: PhaseArch,
    /// Hidden width (GRU state / TCN channels).
    pub hidden: usize,
    /// GRU layers, or TCN layers (dilation doubles per layer).
    pub layers: usize,
    /// TCN kernel size (unused by the GRU).
    pub kernel: usize,
}

impl Default for PhaseNetConfig {
    fn default() -> Self {
        Self { arch: PhaseArch::Gru, hidden: 128, layers: 1, kernel: 3 }
    }
}

impl PhaseNetConfig {
    /// Steps of history the TCN sees (the step itself included); `None` for the GRU.
    pub fn receptive_field(&self) -> Option<usize> {
        match self.arch {
            PhaseArch::Gru => None,
            PhaseArch::Tcn => Some(1 + (self.kernel - 1) * ((1usize << self.layers) - 1)),
        }
    }

    /// Errors unless the shape is usable.
    pub fn validate(&self) -> Result<(), String> {
        if self.hidden == 0 || self.layers == 0 {
            return Err(format!("hidden ({}) and layers ({}) must be at least 1", self.hidden, self.layers));
        }
        if self.arch == PhaseArch::Tcn && (self.kernel < 2 || self.layers > 12) {
            return Err(format!(
                "a TCN needs kernel ≥ 2 and at most 12 layers (got kernel {}, {} layers)",
                self.kernel, self.layers
            ));
        }
        Ok(())
    }
}

#[derive(Debug)]
struct Tcn {
    convs: Vec<nn::Conv1D>,
    dilations: Vec<i64>,
    kernel: i64,
}

impl Tcn {
    /// (B, D, T) → (B, H, T), causal.
    fn forward(&self, x: &Tensor) -> Tensor {
        let mut h = x.shallow_clone();
        for (i, (conv, &d)) in self.convs.iter().zip(&self.dilations).enumerate() {
            let padded = h.constant_pad_nd([(self.kernel - 1) * d, 0]);
            let y = conv.forward(&padded).relu();
            h = if i == 0 { y } else { y + h };
        }
        h
    }
}

#[derive(Debug)]
enum Body {
    Gru(nn::GRU),
    Tcn(Tcn),
}

/// The detector network (see the module docs for shapes).
#[derive(Debug)]
pub struct PhaseNet {
    body: Body,
    head: nn::Linear,
    cfg: PhaseNetConfig,
    sticks: usize,
}

impl PhaseNet {
    /// A network under `p` for observations of `obs_dim` values and `sticks` objects.
    pub fn new(p: &nn::Path, obs_dim: usize, sticks: usize, cfg: &PhaseNetConfig) -> Self {
        let h = cfg.hidden as i64;
        let body = match cfg.arch {
            PhaseArch::Gru => Body::Gru(nn::gru(
                p / "gru",
                obs_dim as i64,
                h,
                nn::RNNConfig { num_layers: cfg.layers as i64, batch_first: true, ..Default::default() },
            )),
            PhaseArch::Tcn => {
                let dilations: Vec<i64> = (0..cfg.layers).map(|l| 1i64 << l).collect();
                let convs = dilations
                    .iter()
                    .enumerate()
                    .map(|(l, &d)| {
                        let input = if l == 0 { obs_dim as i64 } else { h };
                        let c = nn::ConvConfig { dilation: d, ..Default::default() };
                        nn::conv1d(p / format!("tcn{l}"), input, h, cfg.kernel as i64, c)
                    })
                    .collect();
                Body::Tcn(Tcn { convs, dilations, kernel: cfg.kernel as i64 })
            }
        };
        let head = nn::linear(p / "head", h, (Phase::COUNT + sticks) as i64, Default::default());
        Self { body, head, cfg: cfg.clone(), sticks }
    }

    /// Number of objects.
    pub fn objects(&self) -> usize {
        self.sticks
    }

    /// Logits (B, T, 8 + N) of inputs `x` (B, T, D).
    pub fn forward(&self, x: &Tensor) -> Tensor {
        let features = match &self.body {
            Body::Gru(g) => g.seq(x).0,
            Body::Tcn(t) => t.forward(&x.transpose(1, 2)).transpose(1, 2),
        };
        self.head.forward(&features)
    }

    /// A fresh streaming state (one episode, batch 1).
    pub fn stream(&self) -> PhaseStream {
        match &self.body {
            Body::Gru(g) => PhaseStream::Gru(g.zero_state(1)),
            Body::Tcn(_) => PhaseStream::Window(VecDeque::new()),
        }
    }

    /// Logits (8 + N) of the next step given its input `x` (D), advancing `state`.
    pub fn step(&self, x: &[f32], state: &mut PhaseStream) -> Tensor {
        let device = self.head.ws.device();
        let t = Tensor::from_slice(x).to_device(device).view([1, x.len() as i64]);
        match (&self.body, state) {
            (Body::Gru(g), PhaseStream::Gru(s)) => {
                *s = g.step(&t, s);
                let top = s.value().get(self.cfg.layers as i64 - 1);
                self.head.forward(&top).view([-1])
            }
            (Body::Tcn(tcn), PhaseStream::Window(w)) => {
                let field = self.cfg.receptive_field().unwrap_or(1);
                if w.len() == field {
                    w.pop_front();
                }
                w.push_back(t);
                let seq: Vec<&Tensor> = w.iter().collect();
                // (1, T', D) → (1, D, T') → last step's features (H).
                let x = Tensor::cat(&seq, 0).unsqueeze(0).transpose(1, 2);
                let f = tcn.forward(&x).select(2, -1);
                self.head.forward(&f).view([-1])
            }
            _ => unreachable!("a stream is made by the same network"),
        }
    }
}

/// Per-episode state of a streaming detector (from [`PhaseNet::stream`]).
#[derive(Debug)]
pub enum PhaseStream {
    /// The GRU's hidden state (layers, 1, H).
    Gru(nn::GRUState),
    /// The TCN's window of past inputs, each (1, D).
    Window(VecDeque<Tensor>),
}

/// The (phase, active) decoded from logits (…, 8 + N): argmax of each part, as int64 tensors (…).
pub fn decode(logits: &Tensor) -> (Tensor, Tensor) {
    let n = logits.size().last().copied().unwrap_or(0) - Phase::COUNT as i64;
    let phase = logits.narrow(-1, 0, Phase::COUNT as i64).argmax(-1, false);
    let active = logits.narrow(-1, Phase::COUNT as i64, n).argmax(-1, false);
    (phase.to_kind(Kind::Int64), active.to_kind(Kind::Int64))
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    fn streamed_equals_sequence(cfg: PhaseNetConfig) {
        let vs = nn::VarStore::new(Device::Cpu);
        let net = PhaseNet::new(&vs.root(), 5, 2, &cfg);
        let x = Tensor::randn([1, 40, 5], (Kind::Float, Device::Cpu));
        let full = tch::no_grad(|| net.forward(&x)).squeeze_dim(0);
        let mut s = net.stream();
        for t in 0..40 {
            let v: Vec<f32> = Vec::try_from(x.get(0).get(t)).unwrap();
            let y = tch::no_grad(|| net.step(&v, &mut s));
            let diff = (y - full.get(t)).abs().max().double_value(&[]);
            assert!(diff < 1e-5, "{:?} step {t}: streamed differs by {diff}", cfg.arch);
        }
    }

    #[test]
    fn streaming_gives_the_sequence_outputs() {
        streamed_equals_sequence(PhaseNetConfig { hidden: 16, layers: 2, ..Default::default() });
        // Receptive field 1 + 2·7 = 15 < 40 steps: the window slides.
        let tcn = PhaseNetConfig { arch: PhaseArch::Tcn, hidden: 16, layers: 3, kernel: 3 };
        assert_eq!(tcn.receptive_field(), Some(15));
        streamed_equals_sequence(tcn);
    }

    #[test]
    fn outputs_are_causal() {
        let tcn = PhaseNetConfig { arch: PhaseArch::Tcn, hidden: 8, layers: 2, kernel: 3 };
        for cfg in [PhaseNetConfig { hidden: 8, ..Default::default() }, tcn] {
            let vs = nn::VarStore::new(Device::Cpu);
            let net = PhaseNet::new(&vs.root(), 3, 3, &cfg);
            let x = Tensor::randn([2, 12, 3], (Kind::Float, Device::Cpu));
            let y = x.copy();
            let _ = y.narrow(1, 8, 4).fill_(7.0);
            let (a, b) = tch::no_grad(|| (net.forward(&x), net.forward(&y)));
            assert_eq!(a.size(), [2, 12, Phase::COUNT as i64 + 3]);
            let past = (a.narrow(1, 0, 8) - b.narrow(1, 0, 8)).abs().max().double_value(&[]);
            assert!(past < 1e-6, "{:?}: steps before 8 must not see later inputs ({past})", cfg.arch);
            assert!((a.narrow(1, 8, 4) - b.narrow(1, 8, 4)).abs().max().double_value(&[]) > 0.0);
        }
    }
}
