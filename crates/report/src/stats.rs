//! Interval estimates for success rates.

/// 95 % Wilson score interval of `k` successes in `n` trials, as (low, high) in [0, 1].
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let z = 1.959_963_984_540_054_f64;
    let (n, p) = (n as f64, k as f64 / n as f64);
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denom;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Two-sided exact McNemar test of a paired comparison: `fixed` pairs where only the second
/// policy succeeded, `broken` where only the first did. The p value of
/// min(fixed, broken) or fewer under Binomial(fixed + broken, ½), doubled and capped at 1
/// (1 when there is no discordant pair).
pub fn mcnemar_exact(fixed: usize, broken: usize) -> f64 {
    let n = fixed + broken;
    let k = fixed.min(broken);
    // Σ_{i ≤ k} C(n, i) / 2ⁿ, in logs so that n in the thousands neither overflows nor underflows.
    let ln_half_n = -(n as f64) * std::f64::consts::LN_2;
    let mut ln_c = 0.0; // ln C(n, 0)
    let mut tail = 0.0;
    for i in 0..=k {
        if i > 0 {
            ln_c += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        tail += (ln_c + ln_half_n).exp();
    }
    (2.0 * tail).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mcnemar_matches_the_exact_binomial_tail() {
        // 13 / 4: 2·P(X ≤ 4 | 17, ½) = 2·3214/131072 = 0.04904; 12 / 1: 2·14/8192 = 0.003418.
        assert!((mcnemar_exact(13, 4) - 0.049_04).abs() < 1e-4, "{}", mcnemar_exact(13, 4));
        assert!((mcnemar_exact(1, 12) - 0.003_418).abs() < 1e-5, "{}", mcnemar_exact(1, 12));
        assert_eq!(mcnemar_exact(0, 0), 1.0);
        assert_eq!(mcnemar_exact(3, 3), 1.0);
        // Symmetric in its arguments, and finite for large counts.
        assert_eq!(mcnemar_exact(5, 25), mcnemar_exact(25, 5));
        let big = mcnemar_exact(600, 400);
        assert!(big > 0.0 && big < 1e-9, "{big}");
    }

    #[test]
    fn wilson_matches_known_values() {
        // 99/100: (0.9455, 0.9982); 50/100: (0.4038, 0.5962); 0/20: (0, 0.1611).
        let close = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 5e-4 && (a.1 - b.1).abs() < 5e-4;
        assert!(close(wilson(99, 100), (0.9455, 0.9982)), "{:?}", wilson(99, 100));
        assert!(close(wilson(50, 100), (0.4038, 0.5962)), "{:?}", wilson(50, 100));
        assert!(close(wilson(0, 20), (0.0, 0.1611)), "{:?}", wilson(0, 20));
        assert_eq!(wilson(0, 0), (0.0, 1.0));
    }
}
