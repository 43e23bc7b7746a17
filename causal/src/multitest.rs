//! Multiple-testing control: adjusted p-values and rejections at level α (docs/THEORY.md, Theorem 2).
//!
//! The adjustments are those of R's `p.adjust` (Holm 1979; Benjamini & Hochberg 1995;
//! Benjamini & Yekutieli 2001), with p_(1) ≤ … ≤ p_(n) the sorted p-values:
//!
//! | [`Correction`] | name         | adjusted p_(i)                                             |
//! |----------------|--------------|------------------------------------------------------------|
//! | `None`         | `none`       | p_(i)                                                      |
//! | `Bonferroni`   | `bonferroni` | min(1, n·p_(i))                                            |
//! | `Holm`         | `holm`       | min(1, max_{k ≤ i} (n − k + 1)·p_(k))  (FWER)              |
//! | `Bh`           | `bh`         | min(1, min_{k ≥ i} n/k·p_(k))  (FDR, independent / PRDS)   |
//! | `By`           | `by`         | min(1, min_{k ≥ i} q·n/k·p_(k)), q = Σ_{j≤n} 1/j  (FDR, any dependence) |
//!
//! A hypothesis is rejected when its adjusted p-value is ≤ α. Ties get equal adjusted values,
//! so the result does not depend on the input order (permutation-equivariant).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::{CausalError, Result};

/// A multiple-testing correction; serde / text names `none|bonferroni|holm|bh|by`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Correction {
    /// No correction (per-test level α).
    #[default]
    None,
    /// Bonferroni (family-wise error rate).
    Bonferroni,
    /// Holm's step-down (family-wise error rate, uniformly more powerful than Bonferroni).
    Holm,
    /// Benjamini–Hochberg step-up (false discovery rate under independence / PRDS).
    Bh,
    /// Benjamini–Yekutieli (false discovery rate under arbitrary dependence).
    By,
}

impl Correction {
    /// Every correction, in table order.
    pub const ALL: [Correction; 5] = [
        Correction::None,
        Correction::Bonferroni,
        Correction::Holm,
        Correction::Bh,
        Correction::By,
    ];

    /// The text / serde name.
    pub const fn name(self) -> &'static str {
        match self {
            Correction::None => "none",
            Correction::Bonferroni => "bonferroni",
            Correction::Holm => "holm",
            Correction::Bh => "bh",
            Correction::By => "by",
        }
    }
}

impl fmt::Display for Correction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Correction {
    type Err = CausalError;
    /// Parses `none|bonferroni|holm|bh|by` (case-insensitive).
    fn from_str(s: &str) -> Result<Self> {
        let t = s.trim().to_ascii_lowercase();
        Correction::ALL
            .into_iter()
            .find(|c| c.name() == t)
            .ok_or_else(|| CausalError::InvalidParam {
                name: "correction",
                value: s.to_string(),
                allowed: "none, bonferroni, holm, bh or by".into(),
            })
    }
}

/// Adjusted p-values and decisions of one family of tests.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MultitestResult {
    /// The correction applied.
    pub correction: Correction,
    /// The level α.
    pub alpha: f64,
    /// Adjusted p-values, in input order, each in [0, 1].
    pub adjusted: Vec<f64>,
    /// `adjusted[i] <= alpha`, in input order.
    pub rejected: Vec<bool>,
}

fn check_p(p: &[f64]) -> Result<()> {
    match p.iter().position(|v| !(0.0..=1.0).contains(v)) {
        None => Ok(()),
        Some(i) => Err(CausalError::InvalidParam {
            name: "p_values",
            value: format!("entry {i} = {}", p[i]),
            allowed: "p-values in [0, 1] (no NaN)".into(),
        }),
    }
}

/// Adjusted p-values (input order) under `correction`; the empty family gives an empty vector.
///
/// # Errors
/// `InvalidParam` naming the first entry outside [0, 1] or NaN.
///
/// # Complexity
/// O(n log n).
///
/// ```
/// use adacred_causal::{Correction, adjust_p_values};
/// // R: p.adjust(c(0.01, 0.04, 0.03), "BH") = 0.03 0.04 0.04
/// let a = adjust_p_values(&[0.01, 0.04, 0.03], Correction::Bh).unwrap();
/// assert!((a[0] - 0.03).abs() < 1e-15 && (a[1] - 0.04).abs() < 1e-15 && (a[2] - 0.04).abs() < 1e-15);
/// ```
pub fn adjust_p_values(p: &[f64], correction: Correction) -> Result<Vec<f64>> {
    check_p(p)?;
    let n = p.len();
    let nf = n as f64;
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]).then(a.cmp(&b)));
    let mut out = vec![0.0; n];
    match correction {
        Correction::None => out.copy_from_slice(p),
        Correction::Bonferroni => {
            for (o, &v) in out.iter_mut().zip(p) {
                *o = (nf * v).min(1.0);
            }
        }
        Correction::Holm => {
            let mut run = 0.0f64;
            for (rank, &i) in order.iter().enumerate() {
                run = run.max((nf - rank as f64) * p[i]);
                out[i] = run.min(1.0);
            }
        }
        Correction::Bh | Correction::By => {
            let q = if correction == Correction::By {
                (1..=n).map(|j| 1.0 / j as f64).sum::<f64>()
            } else {
                1.0
            };
            let mut run = f64::INFINITY;
            for (rank, &i) in order.iter().enumerate().rev() {
                run = run.min(q * nf / (rank + 1) as f64 * p[i]);
                out[i] = run.min(1.0);
            }
        }
    }
    Ok(out)
}

/// Adjusts and decides at level `alpha`.
///
/// # Errors
/// `InvalidParam` unless 0 < alpha < 1, or as [`adjust_p_values`].
///
/// ```
/// use adacred_causal::{Correction, multitest};
/// let r = multitest(&[0.001, 0.02, 0.5], Correction::Holm, 0.05).unwrap();
/// assert_eq!(r.rejected, vec![true, true, false]); // 0.003, 0.04, 0.5
/// ```
pub fn multitest(p: &[f64], correction: Correction, alpha: f64) -> Result<MultitestResult> {
    if !(alpha > 0.0 && alpha < 1.0) {
        return Err(CausalError::InvalidParam {
            name: "alpha",
            value: alpha.to_string(),
            allowed: "0 < alpha < 1".into(),
        });
    }
    let adjusted = adjust_p_values(p, correction)?;
    let rejected = adjusted.iter().map(|&a| a <= alpha).collect();
    Ok(MultitestResult {
        correction,
        alpha,
        adjusted,
        rejected,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for c in Correction::ALL {
            assert_eq!(c.to_string().parse::<Correction>().unwrap(), c);
            let j = serde_json::to_string(&c).unwrap();
            assert_eq!(j, format!("\"{}\"", c.name()));
            assert_eq!(serde_json::from_str::<Correction>(&j).unwrap(), c);
        }
        assert_eq!("BH".parse::<Correction>().unwrap(), Correction::Bh);
        assert!("fdr".parse::<Correction>().is_err());
    }
}
