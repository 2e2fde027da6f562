//! Per-dimension normalisation, fitted on the training split and stored in the checkpoint.

use ndarray::ArrayView2;
use serde::{Deserialize, Serialize};

/// Normalisation kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum NormKind {
    /// `(x − mean) / std`.
    #[default]
    Zscore,
    /// Affine map of [min, max] onto [−1, 1].
    Minmax,
}

/// `x̂ = (x − shift) / scale` per dimension. Dimensions with (near) zero spread get scale 1, so
/// constant inputs map to 0 (z-score) or stay centred (min/max) instead of dividing by zero.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    /// The kind it was fitted as.
    pub kind: NormKind,
    /// Per-dimension shift.
    pub shift: Vec<f32>,
    /// Per-dimension scale (never 0).
    pub scale: Vec<f32>,
}

/// Spreads below this are treated as zero.
const MIN_SPREAD: f64 = 1e-6;

impl Normalizer {
    /// Fits to `rows` (N, D).
    pub fn fit(kind: NormKind, rows: ArrayView2<f32>) -> Self {
        let d = rows.ncols();
        let n = rows.nrows().max(1) as f64;
        let mut shift = vec![0.0f32; d];
        let mut scale = vec![1.0f32; d];
        for j in 0..d {
            let col = rows.column(j);
            let (s, sp) = match kind {
                NormKind::Zscore => {
                    let mean = col.iter().map(|&v| v as f64).sum::<f64>() / n;
                    let var = col.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n;
                    (mean, var.sqrt())
                }
                NormKind::Minmax => {
                    let lo = col.iter().fold(f64::INFINITY, |a, &v| a.min(v as f64));
                    let hi = col.iter().fold(f64::NEG_INFINITY, |a, &v| a.max(v as f64));
                    if lo.is_finite() { (0.5 * (lo + hi), 0.5 * (hi - lo)) } else { (0.0, 1.0) }
                }
            };
            shift[j] = s as f32;
            scale[j] = if sp > MIN_SPREAD { sp as f32 } else { 1.0 };
        }
        Self { kind, shift, scale }
    }

    /// Fits an object-set normaliser of dimension `start + size` to row groups of any object
    /// count: the first `start` columns per dimension, then one block of `size` columns fitted to
    /// every object block of every row (the objects share their statistics, so the normaliser
    /// serves any N through [`Normalizer::for_objects`]). `groups`: (T_g, start + N_g·size).
    pub fn fit_set(kind: NormKind, groups: &[ArrayView2<f32>], start: usize, size: usize) -> Self {
        let proprio: Vec<ArrayView2<f32>> =
            groups.iter().map(|g| g.slice(ndarray::s![.., ..start])).collect();
        let mut blocks = Vec::new();
        for g in groups {
            for row in g.rows() {
                blocks.extend(row.iter().skip(start).copied());
            }
        }
        let blocks = ndarray::Array2::from_shape_vec((blocks.len() / size.max(1), size), blocks)
            .expect("whole object blocks");
        let head =
            Self::fit(kind, ndarray::concatenate(ndarray::Axis(0), &proprio).expect("same width").view());
        let block = Self::fit(kind, blocks.view());
        Self { kind, shift: [head.shift, block.shift].concat(), scale: [head.scale, block.scale].concat() }
    }

    /// The normaliser for `count` objects of an object-set normaliser (dimension `start + size`,
    /// [`Normalizer::fit_set`]): its object block repeated.
    pub fn for_objects(&self, start: usize, count: usize) -> Self {
        let mut n = Self {
            kind: self.kind,
            shift: self.shift[..start].to_vec(),
            scale: self.scale[..start].to_vec(),
        };
        for _ in 0..count {
            n.shift.extend_from_slice(&self.shift[start..]);
            n.scale.extend_from_slice(&self.scale[start..]);
        }
        n
    }

    /// Leaves the columns `cols` as they are (shift 0, scale 1), e.g. 0/1 one-hots.
    pub fn pass_through(&mut self, cols: std::ops::Range<usize>) {
        for j in cols {
            self.shift[j] = 0.0;
            self.scale[j] = 1.0;
        }
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.shift.len()
    }

    /// Normalises one vector in place.
    pub fn normalize(&self, x: &mut [f32]) {
        for ((v, s), c) in x.iter_mut().zip(&self.shift).zip(&self.scale) {
            *v = (*v - s) / c;
        }
    }

    /// Undoes [`Normalizer::normalize`] in place.
    pub fn denormalize(&self, x: &mut [f32]) {
        for ((v, s), c) in x.iter_mut().zip(&self.shift).zip(&self.scale) {
            *v = *v * c + s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn round_trip_and_zero_variance() {
        let rows = array![[1.0f32, 5.0, -2.0], [3.0, 5.0, 2.0], [5.0, 5.0, 0.0]];
        for kind in [NormKind::Zscore, NormKind::Minmax] {
            let n = Normalizer::fit(kind, rows.view());
            assert_eq!(n.scale[1], 1.0, "constant column gets scale 1");
            let mut x = [3.0f32, 5.0, 1.0];
            let orig = x;
            n.normalize(&mut x);
            assert!(x.iter().all(|v| v.is_finite()));
            assert!(x[1].abs() < 1e-6, "constant column maps to 0");
            n.denormalize(&mut x);
            for (a, b) in x.iter().zip(orig) {
                assert!((a - b).abs() < 1e-5);
            }
        }
        let z = Normalizer::fit(NormKind::Zscore, rows.view());
        assert!((z.shift[0] - 3.0).abs() < 1e-6 && (z.scale[0] - (8.0f32 / 3.0).sqrt()).abs() < 1e-5);
        let m = Normalizer::fit(NormKind::Minmax, rows.view());
        let mut lo = [1.0f32, 5.0, -2.0];
        m.normalize(&mut lo);
        assert_eq!(lo[0], -1.0);
        assert_eq!(lo[2], -1.0);
    }

    #[test]
    fn pass_through_columns_are_left_unchanged() {
        let rows = array![[1.0f32, 0.0, 1.0], [3.0, 1.0, 0.0], [5.0, 0.0, 0.0]];
        let mut n = Normalizer::fit(NormKind::Zscore, rows.view());
        n.pass_through(1..3);
        let mut x = [3.0f32, 1.0, 0.0];
        n.normalize(&mut x);
        assert_eq!(x, [0.0, 1.0, 0.0]);
    }

    #[test]
    fn an_object_set_normaliser_shares_the_objects_statistics_across_counts() {
        // Two proprioceptive columns, objects of one column: one row group with 1 object, one
        // with 2.
        let one = array![[0.0f32, 10.0, 1.0], [2.0, 10.0, 3.0]];
        let two = array![[4.0f32, 10.0, 5.0, 7.0]];
        let n = Normalizer::fit_set(NormKind::Zscore, &[one.view(), two.view()], 2, 1);
        assert_eq!(n.dim(), 3);
        // Proprio column 0 over 3 rows: mean 2; the objects {1, 3, 5, 7}: mean 4.
        assert!((n.shift[0] - 2.0).abs() < 1e-6 && (n.shift[2] - 4.0).abs() < 1e-6, "{n:?}");
        let four = n.for_objects(2, 4);
        assert_eq!(four.dim(), 6);
        assert!(four.shift[2..].iter().all(|&s| s == n.shift[2]) && four.scale[5] == n.scale[2]);
    }
}
