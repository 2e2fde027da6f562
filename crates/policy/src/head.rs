//! The output head of MLP-BC: how the last layer's values become an action (chunk) and how they
//! are trained. `tanh`: one action through tanh, regressed by (masked) MSE, as before. `gmm`: a
//! mixture of K diagonal Gaussians over the action (chunk), trained by its negative
//! log-likelihood (robomimic's BC-GMM head); the policy acts with the mean of the heaviest
//! component, so where the demonstrations hold two answers for one state (descend or go back up,
//! this stick or that one) it picks one of them instead of averaging them into a freeze.

use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor};

use crate::error::PolicyError;

/// Smallest std of a mixture component, in normalised action units (robomimic's `min_std`).
pub const MIN_STD: f64 = 0.01;

/// How MLP-BC's last layer becomes actions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ActionHead {
    /// The action (chunk) through tanh, trained by MSE.
    #[default]
    Tanh,
    /// A mixture of `modes` diagonal Gaussians (tanh means, softplus stds above [`MIN_STD`]),
    /// trained by negative log-likelihood; acts with the heaviest component's mean.
    Gmm {
        /// Mixture components, K ≥ 1.
        modes: usize,
    },
}

impl ActionHead {
    /// Whether this is the default head (left out of the JSON then, so configs from before the
    /// head existed are unchanged).
    pub fn is_tanh(&self) -> bool {
        *self == ActionHead::Tanh
    }

    /// Errors for a mixture of no components.
    pub fn validate(&self) -> Result<(), PolicyError> {
        match self {
            ActionHead::Gmm { modes: 0 } => {
                Err(PolicyError::Invalid("head `gmm` needs at least one mode".into()))
            }
            _ => Ok(()),
        }
    }

    /// Values of the last layer for actions of `dim` values: `dim`, or K·(2·dim + 1).
    pub fn outputs(&self, dim: usize) -> usize {
        match self {
            ActionHead::Tanh => dim,
            ActionHead::Gmm { modes } => modes * (2 * dim + 1),
        }
    }

    /// The action (B, dim) in (−1, 1) from the last layer's values `raw` (B, outputs(dim)).
    pub fn act(&self, raw: &Tensor, dim: usize) -> Tensor {
        match self {
            ActionHead::Tanh => raw.tanh(),
            ActionHead::Gmm { modes } => Mixture::new(raw, *modes, dim).mode(),
        }
    }

    /// The training loss of `raw` (B, outputs(dim)) against the targets `y` (B, dim), over the
    /// entries `mask` (B, dim) keeps (all without a mask): the MSE of the tanh head, or the
    /// mixture's negative log-likelihood per sample divided by `dim`.
    pub fn loss(&self, raw: &Tensor, y: &Tensor, mask: Option<&Tensor>) -> Tensor {
        let dim = y.size()[1] as usize;
        match self {
            ActionHead::Tanh => masked_mse(&raw.tanh(), y, mask),
            ActionHead::Gmm { modes } => Mixture::new(raw, *modes, dim).nll(y, mask) / dim as f64,
        }
    }
}

/// The mean squared error of `pred` against `y` (B, D) over the entries `mask` (B, D) keeps (all
/// without a mask).
pub fn masked_mse(pred: &Tensor, y: &Tensor, mask: Option<&Tensor>) -> Tensor {
    match mask {
        None => pred.mse_loss(y, tch::Reduction::Mean),
        Some(m) => ((pred - y).square() * m).sum(pred.kind()) / m.sum(pred.kind()).clamp_min(1.0),
    }
}

/// A batch of diagonal Gaussian mixtures over D values.
#[derive(Debug)]
pub struct Mixture {
    /// Log mixture weights, (B, K).
    log_weights: Tensor,
    /// Component means in (−1, 1), (B, K, D).
    means: Tensor,
    /// Component stds ≥ [`MIN_STD`], (B, K, D).
    stds: Tensor,
}

impl Mixture {
    /// Reads `raw` (B, K·(2·D + 1)) as K means (B, K, D), then K std pre-activations, then K
    /// logits.
    pub fn new(raw: &Tensor, modes: usize, dim: usize) -> Self {
        let (b, k, d) = (raw.size()[0], modes as i64, dim as i64);
        let means = raw.narrow(1, 0, k * d).view([b, k, d]).tanh();
        let stds = raw.narrow(1, k * d, k * d).view([b, k, d]).softplus() + MIN_STD;
        let log_weights = raw.narrow(1, 2 * k * d, k).log_softmax(1, Kind::Float);
        Self { log_weights, means, stds }
    }

    /// The mean over the batch of −log p(y) for targets `y` (B, D), counting only the entries
    /// `mask` (B, D) keeps (all without a mask).
    pub fn nll(&self, y: &Tensor, mask: Option<&Tensor>) -> Tensor {
        let y = y.unsqueeze(1);
        let z = (&y - &self.means) / &self.stds;
        let log_n = z.square() * -0.5 - self.stds.log() - 0.5 * (2.0 * std::f64::consts::PI).ln();
        let log_n = match mask {
            Some(m) => log_n * m.unsqueeze(1),
            None => log_n,
        };
        let per_mode = log_n.sum_dim_intlist(2, false, Kind::Float) + &self.log_weights;
        -per_mode.logsumexp(1, false).mean(Kind::Float)
    }

    /// The mean of each mixture's heaviest component, (B, D) (the first one on ties).
    pub fn mode(&self) -> Tensor {
        let (b, _, d) = self.means.size3().expect("means are (B, K, D)");
        let best = self.log_weights.argmax(1, false).view([b, 1, 1]).expand([b, 1, d], false);
        self.means.gather(1, &best, false).squeeze_dim(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    fn raw_of(means: &[f32], std_pre: &[f32], logits: &[f32]) -> Tensor {
        let v: Vec<f32> = means.iter().chain(std_pre).chain(logits).copied().collect();
        Tensor::from_slice(&v).view([1, -1])
    }

    #[test]
    fn the_mixture_nll_is_the_analytic_gaussian_mixture_density() {
        // K = 2, D = 1: means tanh(0.5), tanh(−1); stds softplus(0) + 0.01 = ln 2 + 0.01,
        // softplus(1) + 0.01; weights softmax(0.3, −0.2).
        let raw = raw_of(&[0.5, -1.0], &[0.0, 1.0], &[0.3, -0.2]);
        let y = Tensor::from_slice(&[0.1f32]).view([1, 1]);
        let nll = Mixture::new(&raw, 2, 1).nll(&y, None).double_value(&[]);
        let (m, s) = ([0.5f64.tanh(), (-1f64).tanh()], [2f64.ln() + 0.01, (1f64.exp() + 1.0).ln() + 0.01]);
        let w = [
            0.3f64.exp() / (0.3f64.exp() + (-0.2f64).exp()),
            (-0.2f64).exp() / (0.3f64.exp() + (-0.2f64).exp()),
        ];
        let p: f64 = (0..2)
            .map(|k| {
                w[k] * (-0.5 * ((0.1 - m[k]) / s[k]).powi(2)).exp()
                    / (s[k] * (2.0 * std::f64::consts::PI).sqrt())
            })
            .sum();
        assert!((nll + p.ln()).abs() < 1e-5, "nll {nll} against {}", -p.ln());
    }

    #[test]
    fn a_masked_entry_does_not_change_the_nll() {
        let raw = Tensor::randn([3, 2 * (2 * 4 + 1)], (Kind::Float, Device::Cpu));
        let y = Tensor::randn([3, 4], (Kind::Float, Device::Cpu)).tanh();
        let mask = Tensor::from_slice(&[1f32, 1., 1., 0.]).view([1, 4]).expand([3, 4], false);
        let mix = Mixture::new(&raw, 2, 4);
        let other = y.copy();
        let _ = other.narrow(1, 3, 1).fill_(0.9);
        let a = mix.nll(&y, Some(&mask)).double_value(&[]);
        let b = mix.nll(&other, Some(&mask)).double_value(&[]);
        assert!((a - b).abs() < 1e-6);
        assert!((mix.nll(&other, None).double_value(&[]) - a).abs() > 1e-4);
    }

    #[test]
    fn the_mode_is_the_heaviest_components_mean_not_the_average() {
        // Two components at tanh(2) and tanh(−2): the heavier (second) one is the action.
        let raw = raw_of(&[2.0, -2.0], &[0.0, 0.0], &[-1.0, 1.0]);
        let a = ActionHead::Gmm { modes: 2 }.act(&raw, 1).double_value(&[0, 0]);
        assert!((a - (-2f64).tanh()).abs() < 1e-6, "{a}");
        assert_eq!(ActionHead::Gmm { modes: 2 }.outputs(7), 30);
        assert_eq!(ActionHead::Tanh.outputs(7), 7);
        assert!(ActionHead::Gmm { modes: 0 }.validate().is_err());
    }

    #[test]
    fn fitting_a_two_valued_target_gives_one_of_the_values_not_their_mean() {
        // Half the samples want −0.8 and half +0.8 for the same input: MSE learns ≈ 0, the
        // mixture's mode one of ±0.8.
        // A fixed start (not libtorch's global generator, which tests on other threads draw from):
        // the tanh output, or two means apart, equal std pre-activations and nearly equal weights.
        let y = Tensor::from_slice(&[-0.8f32, 0.8]).repeat([64]).view([128, 1]);
        let starts: [(ActionHead, &[f32], bool); 2] = [
            (ActionHead::Tanh, &[0.3], false),
            (ActionHead::Gmm { modes: 2 }, &[-0.3, 0.3, 0.0, 0.0, 0.1, 0.0], true),
        ];
        for (head, start, far_from_zero) in starts {
            assert_eq!(start.len(), head.outputs(1));
            let mut raw = raw_of(start, &[], &[]).set_requires_grad(true);
            for _ in 0..2000 {
                let loss = head.loss(&raw.expand([128, -1], false), &y, None);
                raw.zero_grad();
                loss.backward();
                tch::no_grad(|| {
                    let g = raw.grad();
                    let _ = raw.g_sub_(&(g * 0.05));
                });
            }
            let a = head.act(&raw, 1).double_value(&[0, 0]);
            if far_from_zero {
                assert!((a.abs() - 0.8).abs() < 0.05, "{head:?}: {a}");
            } else {
                assert!(a.abs() < 0.05, "{head:?}: {a}");
            }
        }
    }
}
