//! The statistics drawn as bands: the Wilson score interval for rates, mean ± 1.96 standard
//! errors for means.
//!
//! Wilson interval: E. B. Wilson, "Probable inference, the law of succession, and statistical
//! inference", JASA 22 (1927), eq. for p̂ ± z·sqrt(p̂(1−p̂)/k + z²/4k²) / (1 + z²/k).

/// Normal quantile of the 95% bands.
pub const Z95: f64 = 1.96;

/// Wilson score interval for `successes` out of `trials` at normal quantile `z`.
/// `trials` = 0 gives the uninformative (0, 1).
///
/// ```
/// let (lo, hi) = adacred_experiments::plot::wilson(10, 10, 1.96);
/// assert!(lo > 0.69 && lo < 0.73 && (hi - 1.0).abs() < 1e-12);
/// ```
pub fn wilson(successes: usize, trials: usize, z: f64) -> (f64, f64) {
    if trials == 0 {
        return (0.0, 1.0);
    }
    let k = trials as f64;
    let p = successes as f64 / k;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * k)) / (1.0 + z2 / k);
    let half = z * (p * (1.0 - p) / k + z2 / (4.0 * k * k)).sqrt() / (1.0 + z2 / k);
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// The mean of `xs` (non-empty) and mean ± [`Z95`] standard errors (sample variance; 0 for
/// one value), the lower end clamped at 0.
///
/// ```
/// let (m, (lo, hi)) = adacred_experiments::plot::stats::mean_band(&[1.0, 3.0]);
/// assert_eq!(m, 2.0);
/// assert!((lo - 0.04).abs() < 1e-12 && (hi - 3.96).abs() < 1e-12);
/// ```
pub fn mean_band(xs: &[f64]) -> (f64, (f64, f64)) {
    let k = xs.len();
    let mean = xs.iter().sum::<f64>() / k as f64;
    let var = if k > 1 {
        xs.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / (k - 1) as f64
    } else {
        0.0
    };
    let se = (var / k as f64).sqrt();
    (mean, ((mean - Z95 * se).max(0.0), mean + Z95 * se))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_contains_the_estimate_and_shrinks_with_trials() {
        for (s, k) in [(0, 5), (3, 7), (7, 7), (50, 100)] {
            let (lo, hi) = wilson(s, k, Z95);
            let p = s as f64 / k as f64;
            assert!(lo <= p && p <= hi && 0.0 <= lo && hi <= 1.0);
        }
        let w = |k| {
            let (a, b) = wilson(k / 2, k, Z95);
            b - a
        };
        assert!(w(1000) < w(100) && w(100) < w(10));
    }

    #[test]
    fn mean_band_of_one_value_is_a_point() {
        assert_eq!(mean_band(&[4.0]), (4.0, (4.0, 4.0)));
    }
}
