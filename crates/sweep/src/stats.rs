//! Statistics across seeds: mean, sample standard deviation and Student-t intervals.

/// Two-sided 95 % quantile of Student's t with `df` degrees of freedom (`df` ≥ 1; tabulated to
/// 30, then 1.96 + 2.5 / df, within 0.002 of the exact value).
pub fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145,
        2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048,
        2.045, 2.042,
    ];
    match df {
        0 => f64::NAN,
        1..=30 => T[df - 1],
        _ => 1.96 + 2.5 / df as f64,
    }
}

/// Mean, sample standard deviation (n − 1) and the 95 % t-interval of the mean of `xs`. With one
/// value the deviation and the interval are NaN (one seed says nothing about the spread).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MeanInterval {
    /// Number of values.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation.
    pub std: f64,
    /// Half-width of the 95 % interval: t(0.975, n − 1) · std / √n.
    pub half_width: f64,
}

impl MeanInterval {
    /// Of `xs` (empty: every field NaN but `n`).
    pub fn of(xs: &[f64]) -> Self {
        let n = xs.len();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let std = if n > 1 {
            (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            f64::NAN
        };
        let half_width = if n > 1 { t975(n - 1) * std / (n as f64).sqrt() } else { f64::NAN };
        Self { n, mean, std, half_width }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interval_matches_a_hand_computation() {
        // 0.9, 0.95, 1.0: mean 0.95, std 0.05, half-width 4.303 · 0.05 / √3 = 0.12422.
        let m = MeanInterval::of(&[0.9, 0.95, 1.0]);
        assert_eq!(m.n, 3);
        assert!((m.mean - 0.95).abs() < 1e-12);
        assert!((m.std - 0.05).abs() < 1e-12);
        assert!((m.half_width - 0.124_218).abs() < 1e-5, "{}", m.half_width);
        let one = MeanInterval::of(&[0.5]);
        assert_eq!(one.mean, 0.5);
        assert!(one.std.is_nan() && one.half_width.is_nan());
        // The large-df approximation joins the table and tends to the normal quantile.
        assert!((t975(31) - 2.040).abs() < 0.002 && (t975(120) - 1.980).abs() < 0.002);
    }
}
