//! What a policy is conditioned on.

use std::ops::Range;

use ndarray::ArrayView2;
use serde::{Deserialize, Serialize};
use tch::Tensor;
use wiresort_env::Rng;
use wiresort_oracle::Phase;

use crate::error::PolicyError;
use crate::normalizer::{NormKind, Normalizer};

/// Policy input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Condition {
    /// The observation only.
    #[default]
    #[serde(rename = "obs")]
    Obs,
    /// The observation followed by the phase one-hot (8) and the active-stick one-hot (N):
    /// oracle labels from the dataset at training time, the phase tracker at inference time.
    #[serde(rename = "obs+phase")]
    ObsPhase,
}

impl Condition {
    /// Input dimension for an observation of `obs_dim` values and `sticks` sticks.
    pub fn input_dim(self, obs_dim: usize, sticks: usize) -> usize {
        match self {
            Condition::Obs => obs_dim,
            Condition::ObsPhase => obs_dim + Phase::COUNT + sticks,
        }
    }

    /// Columns of the phase/active one-hots at the end of an input of `input_dim` values
    /// (empty for `obs`).
    pub fn context_columns(self, input_dim: usize, sticks: usize) -> Range<usize> {
        input_dim - self.input_dim(0, sticks)..input_dim
    }

    /// Name as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Condition::Obs => "obs",
            Condition::ObsPhase => "obs+phase",
        }
    }
}

/// How a policy trains on the phase/active one-hots of `obs+phase` (no effect for `obs`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ContextTraining {
    /// Feed the one-hots as 0/1 instead of z-scoring them with the observation.
    pub raw: bool,
    /// Probability with which a training sample's one-hots are zeroed (no context), so the
    /// network cannot lean on the labels alone (N = 2 DPFM obs+phase: 0 → 21 %, 0.5 → 82 %,
    /// 0.75 → 94 %; MLP-BC: 0 → 89 %, 0.75 → 11 %).
    pub dropout: f64,
}

impl ContextTraining {
    /// Errors unless the dropout lies in [0, 1).
    pub fn validate(&self) -> Result<(), PolicyError> {
        if !(0.0..1.0).contains(&self.dropout) {
            return Err(PolicyError::Invalid(format!(
                "context dropout must lie in [0, 1) (got {})",
                self.dropout
            )));
        }
        Ok(())
    }

    /// The input normaliser (`kind`, with `raw` applied) fitted on training inputs `rows`
    /// (N, D') of `condition` with `sticks` sticks, and the dropout bound to the one-hot columns.
    pub(crate) fn fit(
        &self,
        condition: Condition,
        rows: ArrayView2<f32>,
        kind: NormKind,
        sticks: usize,
    ) -> Result<(Normalizer, ContextDropout), PolicyError> {
        self.validate()?;
        let cols = condition.context_columns(rows.ncols(), sticks);
        let mut norm = Normalizer::fit(kind, rows);
        if self.raw {
            norm.pass_through(cols.clone());
        }
        Ok((norm, ContextDropout { p: self.dropout, cols }))
    }
}

/// Context dropout bound to the input columns of the one-hots (see [`ContextTraining::fit`]).
#[derive(Debug, Clone)]
pub(crate) struct ContextDropout {
    p: f64,
    cols: Range<usize>,
}

impl ContextDropout {
    /// A training batch `x` (B, D') with the one-hot columns zeroed in each row with probability
    /// `p` (drawn from `rng`; no draws when `p` is 0 or there is no context).
    pub(crate) fn apply(&self, x: &Tensor, rng: &mut Rng) -> Tensor {
        let (p, cols) = (self.p, &self.cols);
        if p <= 0.0 || cols.is_empty() {
            return x.shallow_clone();
        }
        let b = x.size()[0];
        let keep: Vec<f32> = (0..b).map(|_| if rng.uniform() < p { 0.0 } else { 1.0 }).collect();
        let keep = Tensor::from_slice(&keep).to_device(x.device()).to_kind(x.kind()).unsqueeze(1);
        let (lo, n) = (cols.start as i64, cols.len() as i64);
        let ctx = x.narrow(1, lo, n) * keep;
        Tensor::cat(&[x.narrow(1, 0, lo), ctx, x.narrow(1, lo + n, x.size()[1] - lo - n)], 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    #[test]
    fn context_dropout_zeroes_whole_context_rows_and_nothing_else() {
        let x = Tensor::ones([400, 6], (Kind::Float, Device::Cpu));
        let half = ContextDropout { p: 0.5, cols: 3..5 };
        let y = half.apply(&x, &mut Rng::from_seed(0));
        let (obs, ctx, tail) = (y.narrow(1, 0, 3), y.narrow(1, 3, 2), y.narrow(1, 5, 1));
        assert_eq!(obs.min().double_value(&[]), 1.0);
        assert_eq!(tail.min().double_value(&[]), 1.0);
        // Per row, both context columns are kept or both dropped; about half the rows dropped.
        let kept = ctx.sum_dim_intlist(1, false, Kind::Float);
        let dropped = kept.eq(0.0).sum(Kind::Int64).int64_value(&[]);
        assert_eq!(kept.eq(2.0).sum(Kind::Int64).int64_value(&[]) + dropped, 400);
        assert!((150..250).contains(&dropped), "{dropped} of 400 rows dropped");
        let same = ContextDropout { p: 0.0, cols: 3..5 }.apply(&x, &mut Rng::from_seed(0));
        assert_eq!((same - &x).abs().max().double_value(&[]), 0.0);
        assert!(ContextTraining { dropout: 1.0, ..Default::default() }.validate().is_err());
    }

    #[test]
    fn the_context_columns_are_the_last_ones() {
        assert_eq!(Condition::ObsPhase.context_columns(80, 2), 70..80);
        assert!(Condition::Obs.context_columns(70, 2).is_empty());
    }
}
