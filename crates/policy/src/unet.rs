//! The velocity network of DPFM-BC: a 1-D temporal U-Net over an action chunk, conditioned by
//! FiLM on [observation features, τ embedding], in the style of Chi et al.'s `ConditionalUnet1D`
//! (written from the paper's description: residual blocks of Conv1d → GroupNorm → Mish, FiLM
//! scale and bias per channel, strided-conv down-sampling, transposed-conv up-sampling, skip
//! connections).
//!
//! Shapes: chunk (B, H, A) + τ (B) + condition (B, C) → velocity (B, H, A). Inside, time runs
//! along the last axis: (B, A, H') with H' = H rounded up to a multiple of 2^(levels − 1) (zero
//! padded at the end, cropped on the way out), so odd horizons work.

use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor, nn, nn::Module};

use wiresort_env::ObjectBlocks;

use crate::conv::{Conv, ConvPath, UpConv};
use crate::object_encoder::ObjectEncoder;

/// Shape of the U-Net.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UnetConfig {
    /// Channels per resolution level (Chi et al. use [256, 512, 1024]).
    pub channels: Vec<usize>,
    /// Temporal kernel size.
    pub kernel: usize,
    /// GroupNorm groups (every channel count must be divisible by it).
    pub groups: usize,
    /// Width of the sinusoidal τ embedding.
    pub time_embed: usize,
    /// Hidden widths of a Mish MLP that encodes the policy input before FiLM (empty: the raw
    /// input feeds FiLM, as in Chi et al.'s low-dimensional setting; also what a checkpoint
    /// without this field means).
    #[serde(default)]
    pub cond_mlp: Vec<usize>,
    /// Widths of a shared per-object encoder in front of `cond_mlp` ([`crate::object_encoder`]:
    /// the same small ReLU MLP over every stick's or wire's block of the input; none: the flat
    /// input, as before, and left out of the JSON).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_encoder: Option<Vec<usize>>,
}

impl Default for UnetConfig {
    fn default() -> Self {
        Self {
            channels: vec![32, 64, 128],
            kernel: 5,
            groups: 8,
            time_embed: 64,
            cond_mlp: vec![256, 256],
            object_encoder: None,
        }
    }
}

impl UnetConfig {
    /// Errors on shapes that cannot be built.
    pub fn validate(&self) -> Result<(), String> {
        if self.channels.is_empty()
            || self.kernel.is_multiple_of(2)
            || self.groups == 0
            || self.time_embed < 4
        {
            return Err(format!(
                "unet: channels must be non-empty, kernel odd, groups ≥ 1 and time_embed ≥ 4 (got {self:?})"
            ));
        }
        if let Some(c) = self.channels.iter().find(|&&c| c % self.groups != 0) {
            return Err(format!("unet: {c} channels are not divisible into {} groups", self.groups));
        }
        Ok(())
    }

    /// Temporal length the network computes on for a horizon of `h` steps.
    pub fn padded_horizon(&self, h: usize) -> usize {
        let m = 1 << (self.channels.len() - 1);
        h.div_ceil(m) * m
    }
}

impl UnetConfig {
    /// Multiply-adds ×2 of one forward pass of one sample (chunk of `horizon` steps of `action`
    /// values, `cond`-dimensional policy input), counting convolutions and linear layers; a
    /// training step costs about 3× this per sample (forward + backward). Without the object
    /// encoder (a few per cent of the whole where there is one).
    pub fn forward_flops(&self, action: usize, cond: usize, horizon: usize) -> f64 {
        let k = self.kernel as f64;
        let mut enc = 0.0;
        let mut width = cond;
        for &w in &self.cond_mlp {
            enc += 2.0 * (width * w) as f64;
            width = w;
        }
        let c_film = (width + self.time_embed) as f64;
        let res = |cin: f64, cout: f64, t: f64| {
            2.0 * (cin * cout * k * t
                + cout * cout * k * t
                + c_film * 2.0 * cout
                + if cin != cout { cin * cout * t } else { 0.0 })
        };
        let ch: Vec<f64> = self.channels.iter().map(|&c| c as f64).collect();
        let t = |i: usize| (self.padded_horizon(horizon) >> i) as f64;
        let d = self.time_embed as f64;
        let mut f = enc + 2.0 * (d * 4.0 * d * 2.0);
        for i in 0..ch.len() {
            let cin = if i == 0 { action as f64 } else { ch[i - 1] };
            f += res(cin, ch[i], t(i)) + res(ch[i], ch[i], t(i));
            if i + 1 < ch.len() {
                f += 2.0 * ch[i] * ch[i] * 3.0 * t(i + 1);
                f += res(2.0 * ch[i + 1], ch[i], t(i + 1))
                    + res(ch[i], ch[i], t(i + 1))
                    + 2.0 * ch[i] * ch[i] * 4.0 * t(i + 1);
            }
        }
        let last = *ch.last().expect("validated");
        f += 2.0 * res(last, last, t(ch.len() - 1));
        f + 2.0 * (ch[0] * ch[0] * k * t(0) + ch[0] * action as f64 * t(0))
    }
}

/// Mish, x·tanh(softplus(x)) (libtorch's fused kernel, which is stable for large |x|).
pub fn mish(x: &Tensor) -> Tensor {
    x.mish()
}

/// Conv1d (same padding) → GroupNorm → Mish. (B, Cin, T) → (B, Cout, T).
#[derive(Debug)]
struct ConvBlock {
    conv: Conv,
    norm: nn::GroupNorm,
}

impl ConvBlock {
    fn new(p: nn::Path, cin: usize, cout: usize, cfg: &UnetConfig) -> Self {
        Self {
            conv: Conv::new(&p / "conv", cin, cout, cfg.kernel, 1, (cfg.kernel / 2) as i64),
            norm: nn::group_norm(&p / "norm", cfg.groups as i64, cout as i64, Default::default()),
        }
    }

    fn forward(&self, x: &Tensor, path: ConvPath) -> Tensor {
        mish(&self.norm.forward(&self.conv.forward(x, path)))
    }
}

/// Residual block with FiLM: `b1(scale(c) ⊙ b0(x) + bias(c)) + skip(x)`.
/// x (B, Cin, T), c (B, C) → (B, Cout, T).
#[derive(Debug)]
pub struct ResBlock {
    b0: ConvBlock,
    b1: ConvBlock,
    film: nn::Linear,
    skip: Option<Conv>,
    cout: i64,
}

impl ResBlock {
    /// A block from `cin` to `cout` channels conditioned on `cond` features.
    pub fn new(p: nn::Path, cin: usize, cout: usize, cond: usize, cfg: &UnetConfig) -> Self {
        Self {
            b0: ConvBlock::new(&p / "b0", cin, cout, cfg),
            b1: ConvBlock::new(&p / "b1", cout, cout, cfg),
            film: nn::linear(&p / "film", cond as i64, 2 * cout as i64, Default::default()),
            skip: (cin != cout).then(|| Conv::new(&p / "skip", cin, cout, 1, 1, 0)),
            cout: cout as i64,
        }
    }

    /// Forward pass (convolutions by libtorch's ops).
    pub fn forward(&self, x: &Tensor, c: &Tensor) -> Tensor {
        self.forward_with(x, c, ConvPath::Library)
    }

    /// Forward pass with the convolutions computed along `path`.
    pub fn forward_with(&self, x: &Tensor, c: &Tensor, path: ConvPath) -> Tensor {
        let film = self.film.forward(&mish(c)).unsqueeze(-1); // (B, 2·Cout, 1)
        let (scale, bias) = (film.narrow(1, 0, self.cout), film.narrow(1, self.cout, self.cout));
        let h = self.b1.forward(&(self.b0.forward(x, path) * scale + bias), path);
        h + self.skip.as_ref().map_or_else(|| x.shallow_clone(), |s| s.forward(x, path))
    }
}

/// Sinusoidal embedding of scalars: (B) → (B, d) = [sin(t·f_k), cos(t·f_k)], f_k geometric from
/// 1 down to 1/10⁴.
pub fn sinusoidal(t: &Tensor, d: usize) -> Tensor {
    let half = (d / 2) as i64;
    let k = Tensor::arange(half, (Kind::Float, t.device()));
    let freqs = (k * (-(10_000f64.ln()) / (half - 1).max(1) as f64)).exp();
    let arg = t.to_kind(Kind::Float).unsqueeze(1) * freqs.unsqueeze(0);
    Tensor::cat(&[arg.sin(), arg.cos()], 1)
}

/// One resolution level of the down path.
#[derive(Debug)]
struct Down {
    r0: ResBlock,
    r1: ResBlock,
    down: Option<Conv>,
}

/// One resolution level of the up path.
#[derive(Debug)]
struct Up {
    r0: ResBlock,
    r1: ResBlock,
    up: UpConv,
}

/// The conditional 1-D U-Net.
#[derive(Debug)]
pub struct Unet1d {
    objects: Option<ObjectEncoder>,
    encoder: Vec<nn::Linear>,
    time: (nn::Linear, nn::Linear),
    down: Vec<Down>,
    mid: (ResBlock, ResBlock),
    up: Vec<Up>,
    head: (ConvBlock, Conv),
    cfg: UnetConfig,
}

/// τ is scaled by this before the sinusoidal embedding, so its frequencies span τ ∈ [0, 1].
const TAU_SCALE: f64 = 1000.0;

impl Unet1d {
    /// A U-Net for `action`-dimensional chunks and `cond`-dimensional conditioning.
    pub fn new(p: &nn::Path, action: usize, cond: usize, cfg: &UnetConfig) -> Self {
        Self::with_objects(p, action, cond, cfg, None)
    }

    /// As [`Unet1d::new`], with the shared object encoder (variables `objects/e0`, …) over
    /// `blocks` of the conditioning where `cfg.object_encoder` asks for one.
    pub fn with_objects(
        p: &nn::Path,
        action: usize,
        cond: usize,
        cfg: &UnetConfig,
        blocks: Option<ObjectBlocks>,
    ) -> Self {
        let objects = ObjectEncoder::new(&(p / "objects"), blocks, cfg.object_encoder.as_deref(), false);
        let cond = objects.as_ref().map_or(cond, |o| o.output_dim(cond));
        let d = cfg.time_embed;
        let time = (
            nn::linear(p / "time" / "l0", d as i64, 4 * d as i64, Default::default()),
            nn::linear(p / "time" / "l1", 4 * d as i64, d as i64, Default::default()),
        );
        let mut width = cond;
        let encoder = cfg
            .cond_mlp
            .iter()
            .enumerate()
            .map(|(i, &w)| {
                let l = nn::linear(p / "encoder" / i, width as i64, w as i64, Default::default());
                width = w;
                l
            })
            .collect();
        let c = width + d;
        let ch = &cfg.channels;
        let last = ch.len() - 1;
        let down = (0..ch.len())
            .map(|i| {
                let q = p / "down" / i;
                let cin = if i == 0 { action } else { ch[i - 1] };
                Down {
                    r0: ResBlock::new(&q / "r0", cin, ch[i], c, cfg),
                    r1: ResBlock::new(&q / "r1", ch[i], ch[i], c, cfg),
                    down: (i < last).then(|| Conv::new(&q / "down", ch[i], ch[i], 3, 2, 1)),
                }
            })
            .collect();
        let mid = (
            ResBlock::new(p / "mid" / "r0", ch[last], ch[last], c, cfg),
            ResBlock::new(p / "mid" / "r1", ch[last], ch[last], c, cfg),
        );
        // Up levels go from level i + 1 back to level i, for i = last − 1 … 0.
        let up = (0..last)
            .rev()
            .map(|i| {
                let q = p / "up" / i;
                Up {
                    r0: ResBlock::new(&q / "r0", 2 * ch[i + 1], ch[i], c, cfg),
                    r1: ResBlock::new(&q / "r1", ch[i], ch[i], c, cfg),
                    up: UpConv::new(&q / "up", ch[i], ch[i], 2),
                }
            })
            .collect();
        let head = (
            ConvBlock::new(p / "head" / "block", ch[0], ch[0], cfg),
            Conv::new(p / "head" / "out", ch[0], action, 1, 1, 0),
        );
        Self { objects, encoder, time, down, mid, up, head, cfg: cfg.clone() }
    }

    /// Velocity for chunk `a` (B, H, A) at flow time `tau` (B) given conditioning `cond` (B, C).
    pub fn forward(&self, a: &Tensor, tau: &Tensor, cond: &Tensor) -> Tensor {
        self.forward_with(a, tau, cond, ConvPath::Library)
    }

    /// [`Unet1d::forward`] with the convolutions computed along `path`.
    pub fn forward_with(&self, a: &Tensor, tau: &Tensor, cond: &Tensor, path: ConvPath) -> Tensor {
        let h = a.size()[1];
        let hp = self.cfg.padded_horizon(h as usize) as i64;
        let mut x = a.transpose(1, 2); // (B, A, H)
        if hp > h {
            x = x.constant_pad_nd([0, hp - h]);
        }
        let temb = sinusoidal(&(tau * TAU_SCALE), self.cfg.time_embed);
        let temb = self.time.1.forward(&mish(&self.time.0.forward(&temb)));
        let mut feat = cond.to_kind(x.kind());
        if let Some(o) = &self.objects {
            feat = o.forward(&feat);
        }
        for l in &self.encoder {
            feat = mish(&l.forward(&feat));
        }
        let c = Tensor::cat(&[temb, feat], 1);
        let mut skips = Vec::with_capacity(self.down.len());
        for d in &self.down {
            x = d.r1.forward_with(&d.r0.forward_with(&x, &c, path), &c, path);
            skips.push(x.shallow_clone());
            if let Some(conv) = &d.down {
                x = conv.forward(&x, path);
            }
        }
        x = self.mid.1.forward_with(&self.mid.0.forward_with(&x, &c, path), &c, path);
        for u in &self.up {
            let s = skips.pop().expect("one skip per level");
            x = Tensor::cat(&[x, s], 1);
            x = u.up.forward(&u.r1.forward_with(&u.r0.forward_with(&x, &c, path), &c, path), path);
        }
        let out = self.head.1.forward(&self.head.0.forward(&x, path), path); // (B, A, H')
        out.narrow(2, 0, h).transpose(1, 2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    fn cfg() -> UnetConfig {
        UnetConfig {
            channels: vec![16, 32, 64],
            kernel: 5,
            groups: 8,
            time_embed: 16,
            cond_mlp: vec![24],
            object_encoder: None,
        }
    }

    #[test]
    fn the_object_encoder_feeds_the_conditioning_and_keeps_the_objects_apart() {
        tch::manual_seed(3);
        let vs = nn::VarStore::new(Device::Cpu);
        // 2 proprio + 2 objects × 3 + 1 context value; each object 3 → 4, so 2 + 8 + 1 = 11
        // values reach the Mish encoder.
        let blocks = ObjectBlocks { start: 2, size: 3, count: 2 };
        let with = UnetConfig { object_encoder: Some(vec![4]), ..cfg() };
        let net = Unet1d::with_objects(&vs.root(), 7, 9, &with, Some(blocks));
        let vars = vs.variables();
        assert_eq!(vars["objects.e0.weight"].size(), vec![4, 3]);
        assert_eq!(vars["encoder.0.weight"].size(), vec![24, 11]);
        let a = Tensor::randn([5, 4, 7], (Kind::Float, Device::Cpu));
        let tau = Tensor::rand([5], (Kind::Float, Device::Cpu));
        let c = Tensor::randn([5, 9], (Kind::Float, Device::Cpu));
        assert_eq!(net.forward(&a, &tau, &c).size(), vec![5, 4, 7]);
        let swapped =
            Tensor::cat(&[c.narrow(1, 0, 2), c.narrow(1, 5, 3), c.narrow(1, 2, 3), c.narrow(1, 8, 1)], 1);
        assert!(!net.forward(&a, &tau, &c).allclose(&net.forward(&a, &tau, &swapped), 1e-6, 1e-6, false));
        // A checkpoint written before the field existed reads as the flat network, and the flat
        // network's JSON stays as it was.
        let old = r#"{"channels":[16],"kernel":5,"groups":8,"time_embed":16,"cond_mlp":[24]}"#;
        assert_eq!(serde_json::from_str::<UnetConfig>(old).unwrap().object_encoder, None);
        assert!(!serde_json::to_string(&cfg()).unwrap().contains("object_encoder"));
        // Without blocks (or widths) the input stays flat.
        let flat_vs = nn::VarStore::new(Device::Cpu);
        Unet1d::with_objects(&flat_vs.root(), 7, 9, &with, None);
        assert_eq!(flat_vs.variables()["encoder.0.weight"].size(), vec![24, 9]);
    }

    #[test]
    fn shapes_for_odd_and_even_horizons() {
        let vs = nn::VarStore::new(Device::Cpu);
        let net = Unet1d::new(&vs.root(), 7, 12, &cfg());
        for h in [1, 3, 4, 5, 8, 16] {
            let a = Tensor::randn([3, h, 7], (Kind::Float, Device::Cpu));
            let out = net.forward(
                &a,
                &Tensor::rand([3], (Kind::Float, Device::Cpu)),
                &Tensor::zeros([3, 12], (Kind::Float, Device::Cpu)),
            );
            assert_eq!(out.size(), vec![3, h, 7], "horizon {h}");
        }
        assert_eq!(cfg().padded_horizon(5), 8);
        assert_eq!(cfg().padded_horizon(8), 8);
    }

    #[test]
    fn film_conditioning_changes_the_output() {
        tch::manual_seed(1);
        let vs = nn::VarStore::new(Device::Cpu);
        let net = Unet1d::new(&vs.root(), 7, 12, &cfg());
        let a = Tensor::randn([2, 8, 7], (Kind::Float, Device::Cpu));
        let tau = Tensor::from_slice(&[0.3f32, 0.3]);
        let c0 = Tensor::zeros([2, 12], (Kind::Float, Device::Cpu));
        let c1 = Tensor::ones([2, 12], (Kind::Float, Device::Cpu));
        let d_cond = (net.forward(&a, &tau, &c0) - net.forward(&a, &tau, &c1)).abs().max().double_value(&[]);
        let d_tau =
            (net.forward(&a, &tau, &c0) - net.forward(&a, &(&tau + 0.5), &c0)).abs().max().double_value(&[]);
        assert!(d_cond > 1e-3 && d_tau > 1e-3, "condition {d_cond}, tau {d_tau}");
    }

    #[test]
    fn mish_is_the_composed_formula_and_stable() {
        let x = Tensor::from_slice(&[-100.0f64, -5.0, -0.5, 0.0, 0.5, 5.0, 100.0]);
        let composed = &x * x.softplus().tanh();
        assert!((mish(&x) - composed).abs().max().double_value(&[]) < 1e-12);
        assert!(mish(&x).isfinite().all().int64_value(&[]) == 1);
    }

    /// Central finite differences (f64) against autograd for one residual block with FiLM, with
    /// respect to its input, its conditioning and its FiLM weights.
    #[test]
    fn residual_block_gradients_match_finite_differences() {
        tch::manual_seed(2);
        let mut vs = nn::VarStore::new(Device::Cpu);
        let block = ResBlock::new(vs.root() / "b", 4, 8, 3, &UnetConfig { groups: 2, ..cfg() });
        vs.double();
        let x = Tensor::randn([2, 4, 6], (Kind::Double, Device::Cpu)).set_requires_grad(true);
        let c = Tensor::randn([2, 3], (Kind::Double, Device::Cpu)).set_requires_grad(true);
        let w = Tensor::randn([2, 8, 6], (Kind::Double, Device::Cpu));
        let f = |x: &Tensor, c: &Tensor| (block.forward(x, c) * &w).sum(Kind::Double);
        f(&x, &c).backward();
        let film = vs.variables()["b.film.weight"].shallow_clone();
        let analytic = [x.grad(), c.grad(), film.grad()];
        let eps = 1e-6;
        for (k, (t, g)) in [&x, &c, &film].into_iter().zip(&analytic).enumerate() {
            let flat = t.detach().view([-1]);
            for i in [0, flat.size()[0] / 2, flat.size()[0] - 1] {
                let orig = flat.double_value(&[i]);
                let probe = |v: f64| {
                    tch::no_grad(|| {
                        let _ = flat.get(i).fill_(v);
                    });
                    tch::no_grad(|| f(&x, &c).double_value(&[]))
                };
                let numeric = (probe(orig + eps) - probe(orig - eps)) / (2.0 * eps);
                probe(orig);
                let a = g.view([-1]).double_value(&[i]);
                assert!(
                    (numeric - a).abs() < 1e-6 * (1.0 + a.abs()),
                    "input {k} element {i}: fd {numeric}, autograd {a}"
                );
            }
        }
    }
}
