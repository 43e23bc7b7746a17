//! Hyperparameters of the Lasso mask learner, in the linfa style (`linfa-elasticnet`): an
//! unchecked builder [`LassoParams`] whose [`LassoParams::check`] validates every field once and
//! returns the checked [`LassoValidParams`] that the fitting functions take.
//!
//! | name | default | purpose | allowed |
//! |------|---------|---------|---------|
//! | `n_lambdas` | 50 | length of the log-spaced λ path | 2 ..= 10 000 |
//! | `lambda_min_ratio` | 1e-3 | ε: the path runs from λ_max down to ε·λ_max | 0 < ε < 1 |
//! | `lambda_ratios` | none | explicit path as fractions of λ_max (overrides the two above) | non-empty, each in (0, 1], non-increasing |
//! | `tol` | 1e-8 | duality-gap tolerance, relative to yᵀy/n | 0 < tol < 1 |
//! | `max_sweeps` | 100 000 | coordinate-descent sweeps per λ | ≥ 1 |
//! | `screening` | true | sequential strong rule + KKT check | — |
//! | `selection` | BIC | how λ (or the support) is chosen | see [`Selection`] |
//! | `refinement` | none | adaptive or thresholded Lasso | see [`Refinement`] |
//! | `bic_refit` | true | score BIC/EBIC on an OLS refit of each path support | — |

use serde::{Deserialize, Serialize};

use crate::error::{CausalError, Result};

/// How the regularization (and so the support) of each target is chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum Selection {
    /// Bayesian information criterion n·ln(RSS/n) + df·ln n along the path, df = |support|
    /// (Zou, Hastie & Tibshirani 2007, "On the degrees of freedom of the lasso").
    Bic,
    /// Extended BIC (Chen & Chen 2008): BIC + 2γ·ln C(p, df), 0 ≤ γ ≤ 1 (γ = 0 is BIC).
    Ebic {
        /// γ in [0, 1]; 0.5 is the usual choice.
        gamma: f64,
    },
    /// K-fold cross-validation by episode: every episode lies in exactly one fold; folds are
    /// assigned deterministically from `seed` (glmnet `cv.glmnet` with `foldid` by episode).
    CrossValidation {
        /// Number of folds, ≥ 2 (and ≤ the number of episodes).
        folds: usize,
        /// Seed of the episode → fold assignment.
        seed: u64,
        /// One-standard-error rule: the largest λ whose CV error is within one SE of the minimum.
        one_se: bool,
    },
    /// Stability selection (Meinshausen & Bühlmann 2010) with complementary-pairs subsampling
    /// (Shah & Samworth 2013).
    Stability(StabilityParams),
}

/// What stability selection subsamples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SubsampleUnit {
    /// Whole episodes (recommended: rows of one episode are dependent).
    Episodes,
    /// Individual rows.
    Rows,
}

/// Parameters of stability selection.
///
/// The units (episodes or rows) are dealt into `blocks` groups by a seeded hash; each of the
/// `pairs` draws splits the blocks into two random halves and fits the Lasso path on each half,
/// so 2·`pairs` subsamples of about n/2 rows. The selection probability of an edge is its
/// largest selection frequency over Λ = {λ on the path : λ ≥ `min_lambda_ratio`·λ_max}; edges
/// with probability ≥ `threshold` are selected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StabilityParams {
    /// Complementary pairs of half-samples, 1 ..= 10 000 (default 50: 100 subsamples).
    pub pairs: usize,
    /// Selection-probability threshold π_thr in (0.5, 1] (default 0.75).
    pub threshold: f64,
    /// Subsampling unit (default episodes).
    pub unit: SubsampleUnit,
    /// Number of blocks the units are dealt into, 2 ..= 4096 (default 32).
    pub blocks: usize,
    /// Seed of the block assignment and of the half splits.
    pub seed: u64,
    /// Lower end of Λ as a fraction of λ_max, in (0, 1] (default 0.1).
    pub min_lambda_ratio: f64,
}

impl Default for StabilityParams {
    fn default() -> Self {
        StabilityParams {
            pairs: 50,
            threshold: 0.75,
            unit: SubsampleUnit::Episodes,
            blocks: 32,
            seed: 0,
            min_lambda_ratio: 0.1,
        }
    }
}

/// A second stage on top of the plain Lasso.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum Refinement {
    /// Plain Lasso.
    None,
    /// Adaptive Lasso (Zou 2006): penalty weights w_j = 1/|b_j|^γ from the OLS fit b on the
    /// standardized design (a tiny ridge, with a warning, if the design is singular); features
    /// with b_j = 0 are excluded. Implemented by rescaling column j by |b_j|^γ. The weights come
    /// from the full data and are reused in every CV fold and stability subsample.
    Adaptive {
        /// γ > 0 (1 is the usual choice).
        gamma: f64,
    },
    /// Thresholded Lasso: after selection, coefficients whose fully standardized magnitude
    /// |β_j|·sd(x_j)/sd(y) is below `tau` are set to zero.
    Threshold {
        /// τ ≥ 0.
        tau: f64,
    },
}

/// Checked Lasso parameters; build them with [`LassoParams`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LassoValidParams {
    n_lambdas: usize,
    lambda_min_ratio: f64,
    lambda_ratios: Option<Vec<f64>>,
    tol: f64,
    max_sweeps: usize,
    screening: bool,
    selection: Selection,
    refinement: Refinement,
    bic_refit: bool,
}

impl Default for LassoValidParams {
    fn default() -> Self {
        LassoValidParams {
            n_lambdas: 50,
            lambda_min_ratio: 1e-3,
            lambda_ratios: None,
            tol: 1e-8,
            max_sweeps: 100_000,
            screening: true,
            selection: Selection::Bic,
            refinement: Refinement::None,
            bic_refit: true,
        }
    }
}

impl LassoValidParams {
    /// Length of the λ path.
    pub fn n_lambdas(&self) -> usize {
        self.lambda_ratios
            .as_ref()
            .map_or(self.n_lambdas, |r| r.len())
    }
    /// ε of the default grid.
    pub fn lambda_min_ratio(&self) -> f64 {
        self.lambda_min_ratio
    }
    /// The path as fractions of λ_max, in decreasing order: the explicit ratios if given, else
    /// ε^{k/(K−1)} for k = 0..K (log-spaced from 1 to ε, as scikit-learn's `_alpha_grid`).
    pub fn ratios(&self) -> Vec<f64> {
        if let Some(r) = &self.lambda_ratios {
            return r.clone();
        }
        let k = self.n_lambdas;
        let le = self.lambda_min_ratio.ln();
        (0..k)
            .map(|i| {
                if i == 0 {
                    1.0
                } else if i == k - 1 {
                    self.lambda_min_ratio
                } else {
                    (le * i as f64 / (k - 1) as f64).exp()
                }
            })
            .collect()
    }
    /// Duality-gap tolerance relative to yᵀy/n.
    pub fn tol(&self) -> f64 {
        self.tol
    }
    /// Sweeps per λ.
    pub fn max_sweeps(&self) -> usize {
        self.max_sweeps
    }
    /// Whether strong-rule screening is on.
    pub fn screening(&self) -> bool {
        self.screening
    }
    /// The selection rule.
    pub fn selection(&self) -> &Selection {
        &self.selection
    }
    /// The refinement stage.
    pub fn refinement(&self) -> Refinement {
        self.refinement
    }
    /// Whether BIC/EBIC are scored on OLS refits of the path supports.
    pub fn bic_refit(&self) -> bool {
        self.bic_refit
    }
}

/// Unchecked Lasso parameters (builder). Defaults are in the module table.
///
/// ```
/// use adacred_causal::lasso::{LassoParams, Selection};
/// let p = LassoParams::new().n_lambdas(30).selection(Selection::Ebic { gamma: 0.5 }).check().unwrap();
/// assert_eq!(p.n_lambdas(), 30);
/// let err = LassoParams::new().lambda_min_ratio(1.5).check().unwrap_err();
/// assert!(err.to_string().contains("lambda_min_ratio"));
/// ```
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LassoParams(LassoValidParams);

fn invalid(name: &'static str, value: impl ToString, allowed: &str) -> CausalError {
    CausalError::InvalidParam {
        name,
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

impl LassoParams {
    /// The defaults.
    pub fn new() -> Self {
        Self::default()
    }
    /// Length of the log-spaced path (2 ..= 10 000).
    pub fn n_lambdas(mut self, k: usize) -> Self {
        self.0.n_lambdas = k;
        self
    }
    /// ε, the smallest λ as a fraction of λ_max (0 < ε < 1).
    pub fn lambda_min_ratio(mut self, eps: f64) -> Self {
        self.0.lambda_min_ratio = eps;
        self
    }
    /// An explicit path as fractions of λ_max (each in (0, 1], non-increasing).
    pub fn lambda_ratios(mut self, ratios: Vec<f64>) -> Self {
        self.0.lambda_ratios = Some(ratios);
        self
    }
    /// Duality-gap tolerance relative to yᵀy/n (0 < tol < 1).
    pub fn tol(mut self, tol: f64) -> Self {
        self.0.tol = tol;
        self
    }
    /// Coordinate-descent sweeps per λ (≥ 1).
    pub fn max_sweeps(mut self, s: usize) -> Self {
        self.0.max_sweeps = s;
        self
    }
    /// Strong-rule screening on/off (results agree; off is the naive reference).
    pub fn screening(mut self, on: bool) -> Self {
        self.0.screening = on;
        self
    }
    /// The selection rule.
    pub fn selection(mut self, s: Selection) -> Self {
        self.0.selection = s;
        self
    }
    /// The refinement stage.
    pub fn refinement(mut self, r: Refinement) -> Self {
        self.0.refinement = r;
        self
    }
    /// Score BIC/EBIC on OLS refits of the path supports (true) or on the Lasso fits (false).
    pub fn bic_refit(mut self, on: bool) -> Self {
        self.0.bic_refit = on;
        self
    }

    /// Validates every field.
    ///
    /// # Errors
    /// [`CausalError::InvalidParam`] naming the first bad field, its value and the allowed range.
    pub fn check_ref(&self) -> Result<&LassoValidParams> {
        let p = &self.0;
        if !(2..=10_000).contains(&p.n_lambdas) {
            return Err(invalid("n_lambdas", p.n_lambdas, "2 ..= 10000"));
        }
        if !(p.lambda_min_ratio > 0.0 && p.lambda_min_ratio < 1.0) {
            return Err(invalid(
                "lambda_min_ratio",
                p.lambda_min_ratio,
                "0 < lambda_min_ratio < 1",
            ));
        }
        if let Some(r) = &p.lambda_ratios {
            if r.is_empty() || r.len() > 10_000 {
                return Err(invalid(
                    "lambda_ratios",
                    format!("{} values", r.len()),
                    "1 ..= 10000 values",
                ));
            }
            for (i, &x) in r.iter().enumerate() {
                if !(x > 0.0 && x <= 1.0) {
                    return Err(invalid(
                        "lambda_ratios",
                        format!("[{i}] = {x}"),
                        "each ratio in (0, 1]",
                    ));
                }
                if i > 0 && x > r[i - 1] {
                    return Err(invalid(
                        "lambda_ratios",
                        format!("[{i}] = {x} > [{}] = {}", i - 1, r[i - 1]),
                        "a non-increasing sequence",
                    ));
                }
            }
        }
        if !(p.tol > 0.0 && p.tol < 1.0) {
            return Err(invalid("tol", p.tol, "0 < tol < 1"));
        }
        if p.max_sweeps == 0 {
            return Err(invalid("max_sweeps", 0, ">= 1"));
        }
        match &p.selection {
            Selection::Bic => {}
            Selection::Ebic { gamma } => {
                if !(0.0..=1.0).contains(gamma) {
                    return Err(invalid("ebic.gamma", gamma, "0 <= gamma <= 1"));
                }
            }
            Selection::CrossValidation { folds, .. } => {
                if !(2..=1000).contains(folds) {
                    return Err(invalid("cv.folds", folds, "2 ..= 1000"));
                }
            }
            Selection::Stability(s) => {
                if !(1..=10_000).contains(&s.pairs) {
                    return Err(invalid("stability.pairs", s.pairs, "1 ..= 10000"));
                }
                if !(s.threshold > 0.5 && s.threshold <= 1.0) {
                    return Err(invalid(
                        "stability.threshold",
                        s.threshold,
                        "0.5 < threshold <= 1",
                    ));
                }
                if !(2..=4096).contains(&s.blocks) {
                    return Err(invalid("stability.blocks", s.blocks, "2 ..= 4096"));
                }
                if !(s.min_lambda_ratio > 0.0 && s.min_lambda_ratio <= 1.0) {
                    return Err(invalid(
                        "stability.min_lambda_ratio",
                        s.min_lambda_ratio,
                        "0 < min_lambda_ratio <= 1",
                    ));
                }
            }
        }
        match p.refinement {
            Refinement::None => {}
            Refinement::Adaptive { gamma } => {
                if !(gamma > 0.0 && gamma <= 10.0) {
                    return Err(invalid("adaptive.gamma", gamma, "0 < gamma <= 10"));
                }
            }
            Refinement::Threshold { tau } => {
                if !(tau >= 0.0 && tau.is_finite()) {
                    return Err(invalid("threshold.tau", tau, "finite, >= 0"));
                }
            }
        }
        Ok(&self.0)
    }

    /// Validates and returns the checked parameters.
    ///
    /// # Errors
    /// As [`LassoParams::check_ref`].
    pub fn check(self) -> Result<LassoValidParams> {
        self.check_ref()?;
        Ok(self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_grid_is_log_spaced() {
        let p = LassoParams::new().check().unwrap();
        let r = p.ratios();
        assert_eq!(r.len(), 50);
        assert_eq!(r[0], 1.0);
        assert_eq!(r[49], 1e-3);
        let step = r[1] / r[0];
        for w in r.windows(2) {
            assert!((w[1] / w[0] - step).abs() < 1e-12);
        }
    }

    #[test]
    fn errors_name_field_and_range() {
        let cases: Vec<(LassoParams, &str)> = vec![
            (LassoParams::new().n_lambdas(1), "n_lambdas"),
            (LassoParams::new().tol(0.0), "tol"),
            (LassoParams::new().max_sweeps(0), "max_sweeps"),
            (
                LassoParams::new().lambda_ratios(vec![0.5, 0.6]),
                "lambda_ratios",
            ),
            (LassoParams::new().lambda_ratios(vec![]), "lambda_ratios"),
            (
                LassoParams::new().selection(Selection::Ebic { gamma: 2.0 }),
                "ebic.gamma",
            ),
            (
                LassoParams::new().selection(Selection::CrossValidation {
                    folds: 1,
                    seed: 0,
                    one_se: false,
                }),
                "cv.folds",
            ),
            (
                LassoParams::new().selection(Selection::Stability(StabilityParams {
                    threshold: 0.5,
                    ..Default::default()
                })),
                "stability.threshold",
            ),
            (
                LassoParams::new().refinement(Refinement::Adaptive { gamma: f64::NAN }),
                "adaptive.gamma",
            ),
            (
                LassoParams::new().refinement(Refinement::Threshold { tau: -1.0 }),
                "threshold.tau",
            ),
        ];
        for (p, field) in cases {
            let e = p.check().unwrap_err().to_string();
            assert!(e.contains(field) && e.contains("allowed"), "{e}");
        }
    }
}
