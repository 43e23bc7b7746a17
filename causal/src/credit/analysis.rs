//! The credit pipeline as `learn-masks`, `verify` and the examples run it: the Lasso mask
//! learner, the Fisher-z confirmation of its edges, then the three credit routes (structural,
//! multi-horizon direct, single return-to-go) and their metrics against the true g^min
//! (paper §3.1, Theorem 1 corrected in docs/THEORY.md).
//!
//! Settings are validated once by [`CreditAnalysisBuilder::build`]; [`CreditAnalysis::run`]
//! then only fails on data that cannot support a route.

use serde::Serialize;

use super::horizons::{
    HorizonCredit, HorizonScreen, default_horizons, direct_credit_horizons, horizon_bound,
};
use super::routes::{DirectCredit, SetMetrics, direct_credit, returns_to_go, structural_credit};
use crate::ci::{CiTest, FisherZ};
use crate::confirm::{Confirmation, confirm_edges};
use crate::data::LaggedData;
use crate::error::{CausalError, Result};
use crate::lasso::{LassoLearner, LassoValidParams, SelectionRule};
use crate::learn::{LearnedStructure, MaskLearner};
use crate::masks::Masks;
use crate::multitest::Correction;
use crate::theory::g_min;
use crate::var::Var;

/// Unchecked settings of a [`CreditAnalysis`]; [`CreditAnalysisBuilder::build`] validates them.
///
/// | name | default | purpose | range |
/// |---|---|---|---|
/// | `selection` | `stability` | λ rule of the Lasso mask learner and of the return-to-go regression | [`SelectionRule`] |
/// | `rtg_selection` | = `selection` | λ rule of the return-to-go regression alone | [`SelectionRule`] |
/// | `gamma` | 0.5 | discount of the return-to-go | [0, 1] |
/// | `confirm_alpha` | `Some(0.05)` | Holm level of the Fisher-z confirmation (`None`: raw masks) | (0, 1) |
/// | `horizons` | `None` (= [`horizon_bound`] of the confirmed masks) | horizons H of the multi-horizon direct route | 1..=1000 |
/// | `horizon_alpha` | 0.01 | Holm level of its joint clustered Wald tests | (0, 1) |
/// | `seed` | 0 | CV folds and stability subsamples | any |
#[derive(Debug, Clone, PartialEq)]
pub struct CreditAnalysisBuilder {
    selection: SelectionRule,
    rtg_selection: Option<SelectionRule>,
    gamma: f64,
    confirm_alpha: Option<f64>,
    horizons: Option<usize>,
    horizon_alpha: f64,
    seed: u64,
}

impl Default for CreditAnalysisBuilder {
    fn default() -> Self {
        CreditAnalysisBuilder {
            selection: SelectionRule::Stability,
            rtg_selection: None,
            gamma: 0.5,
            confirm_alpha: Some(0.05),
            horizons: None,
            horizon_alpha: 0.01,
            seed: 0,
        }
    }
}

impl CreditAnalysisBuilder {
    /// λ rule of the Lasso mask learner (and of the return-to-go regression unless
    /// [`Self::rtg_selection`] is set).
    pub fn selection(mut self, rule: SelectionRule) -> Self {
        self.selection = rule;
        self
    }
    /// λ rule of the return-to-go regression alone.
    pub fn rtg_selection(mut self, rule: SelectionRule) -> Self {
        self.rtg_selection = Some(rule);
        self
    }
    /// Discount γ of the return-to-go R_{t+1} = Σ_k γ^k r_{t+1+k}.
    pub fn gamma(mut self, gamma: f64) -> Self {
        self.gamma = gamma;
        self
    }
    /// Holm level of the confirmation of each Lasso edge given the target's other learned
    /// parents; `None` keeps the raw Lasso masks.
    pub fn confirm_alpha(mut self, alpha: Option<f64>) -> Self {
        self.confirm_alpha = alpha;
        self
    }
    /// Horizons H of the multi-horizon direct route (`None`: [`horizon_bound`] of the masks
    /// the structural route reads, min(d, L̂ + 2); `Some(h)`: exactly h).
    pub fn horizons(mut self, horizons: Option<usize>) -> Self {
        self.horizons = horizons;
        self
    }
    /// Family-wise level of the multi-horizon route's joint clustered tests.
    pub fn horizon_alpha(mut self, alpha: f64) -> Self {
        self.horizon_alpha = alpha;
        self
    }
    /// Seed of the CV folds and stability subsamples.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Validates the settings.
    ///
    /// # Errors
    /// [`CausalError::InvalidParam`] naming `gamma` unless 0 ≤ γ ≤ 1, `confirm_alpha` or
    /// `horizon_alpha` unless 0 < α < 1, `horizons` unless 1 ≤ H ≤ 1000.
    pub fn build(self) -> Result<CreditAnalysis> {
        if !(0.0..=1.0).contains(&self.gamma) {
            return Err(invalid("gamma", self.gamma, "0 <= gamma <= 1"));
        }
        if let Some(a) = self.confirm_alpha
            && !(a > 0.0 && a < 1.0)
        {
            return Err(invalid("confirm_alpha", a, "0 < alpha < 1"));
        }
        if !(self.horizon_alpha > 0.0 && self.horizon_alpha < 1.0) {
            return Err(invalid(
                "horizon_alpha",
                self.horizon_alpha,
                "0 < alpha < 1",
            ));
        }
        if let Some(h) = self.horizons
            && !(1..=1000).contains(&h)
        {
            return Err(invalid("horizons", h, "1 <= horizons <= 1000"));
        }
        let rtg_rule = self.rtg_selection.unwrap_or(self.selection);
        Ok(CreditAnalysis {
            lasso: self.selection.params(self.seed)?,
            rtg: rtg_rule.params(self.seed)?,
            horizon: SelectionRule::CvMin.params(self.seed)?,
            settings: self,
        })
    }
}

fn invalid(name: &'static str, value: impl ToString, allowed: &str) -> CausalError {
    CausalError::InvalidParam {
        name,
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

/// The credit pipeline with validated settings: Lasso → Fisher-z confirmation (Holm) →
/// structural credit (g^min of the confirmed masks), the multi-horizon direct route
/// ([`direct_credit_horizons`], λ per horizon by 5-fold CV minimum, joint clustered Wald tests)
/// and the single return-to-go regression ([`direct_credit`]) → metrics against g^min.
///
/// ```
/// use adacred_causal::{CreditAnalysis, SelectionRule};
/// let a = CreditAnalysis::builder().selection(SelectionRule::Bic).gamma(0.9).build().unwrap();
/// assert_eq!(a.gamma(), 0.9);
/// assert!(CreditAnalysis::builder().confirm_alpha(Some(1.5)).build().is_err());
/// ```
#[derive(Debug, Clone)]
pub struct CreditAnalysis {
    settings: CreditAnalysisBuilder,
    lasso: LassoValidParams,
    rtg: LassoValidParams,
    horizon: LassoValidParams,
}

impl CreditAnalysis {
    /// The settings builder, with the defaults of `learn-masks` and `verify`.
    pub fn builder() -> CreditAnalysisBuilder {
        CreditAnalysisBuilder::default()
    }
    /// The λ rule of the mask learner.
    pub fn selection(&self) -> SelectionRule {
        self.settings.selection
    }
    /// The checked Lasso settings of the mask learner.
    pub fn lasso_params(&self) -> &LassoValidParams {
        &self.lasso
    }
    /// The discount of the return-to-go.
    pub fn gamma(&self) -> f64 {
        self.settings.gamma
    }
    /// The confirmation level (`None`: no confirmation).
    pub fn confirm_alpha(&self) -> Option<f64> {
        self.settings.confirm_alpha
    }
    /// The level of the multi-horizon route's tests.
    pub fn horizon_alpha(&self) -> f64 {
        self.settings.horizon_alpha
    }
    /// The seed.
    pub fn seed(&self) -> u64 {
        self.settings.seed
    }

    /// The whole pipeline on `data`: the Lasso learns the masks, Fisher-z on `data` confirms
    /// them, then [`Self::routes`]. `truth` (when known) gives every route its metrics.
    ///
    /// # Errors
    /// As [`LassoLearner::fit`], [`FisherZ::new`], [`confirm_edges`] and [`Self::routes`].
    ///
    /// The confirmation's Fisher-z test is built from the Lasso design's covariance
    /// ([`LassoLearner::fit_with_fisher_z`]): one pass over the data serves both (a new
    /// [`FisherZ`] on `data` only for discrete actions).
    pub fn run(&self, data: &LaggedData, truth: Option<&Masks>) -> Result<CreditAnalysisReport> {
        let learner = LassoLearner::new(self.lasso.clone());
        if self.settings.confirm_alpha.is_none() {
            let learned = learner.learn(data)?;
            return self.run_learned(data, learned, None, truth);
        }
        let (fit, fz) = learner.fit_with_fisher_z(data)?;
        match &fz {
            Some(t) => self.run_learned(data, fit.structure, Some(t), truth),
            None => self.run_learned(data, fit.structure, None, truth),
        }
    }

    /// As [`Self::run`], the confirmation by `test` (e.g. a Fisher-z engine shared with FullCI,
    /// so the covariance is computed once).
    ///
    /// # Errors
    /// As [`Self::run`].
    pub fn run_with_test(
        &self,
        data: &LaggedData,
        test: &dyn CiTest,
        truth: Option<&Masks>,
    ) -> Result<CreditAnalysisReport> {
        let learned = LassoLearner::new(self.lasso.clone()).learn(data)?;
        self.run_learned(data, learned, Some(test), truth)
    }

    /// As [`Self::run`] from masks some learner already found; the confirmation uses `test`
    /// (e.g. a Fisher-z engine shared with FullCI) or, when `None`, a new [`FisherZ`] on `data`.
    ///
    /// # Errors
    /// As [`Self::run`].
    pub fn run_learned(
        &self,
        data: &LaggedData,
        learned: LearnedStructure,
        test: Option<&dyn CiTest>,
        truth: Option<&Masks>,
    ) -> Result<CreditAnalysisReport> {
        let confirmation = match self.settings.confirm_alpha {
            None => None,
            Some(alpha) => Some(match test {
                Some(t) => confirm_edges(&learned.masks, t, alpha, Correction::Holm)?,
                None => confirm_edges(
                    &learned.masks,
                    &FisherZ::new(data)?,
                    alpha,
                    Correction::Holm,
                )?,
            }),
        };
        let masks = confirmation.as_ref().map_or(&learned.masks, |c| &c.masks);
        let mut report = self.routes(data, masks, truth)?;
        report.learned = Some(learned);
        report.confirmation = confirmation;
        Ok(report)
    }

    /// The three credit routes for given (learned, confirmed) `masks`; the report's `learned`
    /// and `confirmation` are `None`.
    ///
    /// # Errors
    /// [`CausalError::Data`] if `data` has no r@0 / g@0 column or its episodes are not
    /// contiguous; as [`direct_credit_horizons`] and [`direct_credit`] otherwise.
    pub fn routes(
        &self,
        data: &LaggedData,
        masks: &Masks,
        truth: Option<&Masks>,
    ) -> Result<CreditAnalysisReport> {
        let d = data.d();
        let true_g_min = truth.map(g_min);
        let cmp = |est: &[usize]| true_g_min.as_ref().map(|t| SetMetrics::compare(est, t));
        let latents = structural_credit(masks);
        let structural = StructuralRoute {
            vs_g_min: cmp(&latents),
            latents,
        };
        let horizons = self
            .settings
            .horizons
            .unwrap_or_else(|| horizon_bound(masks).min(default_horizons(d)));
        let alpha = self.settings.horizon_alpha;
        let credit = direct_credit_horizons(
            data,
            horizons,
            &self.horizon,
            HorizonScreen::JointCluster { alpha },
        )?;
        let direct = DirectRoute {
            horizons,
            alpha,
            first_horizon: credit.first_horizon(d),
            scores: latent_scores(&credit, d),
            vs_g_min: cmp(&credit.latents),
            credit,
        };
        let gamma = self.settings.gamma;
        let rtg = returns_to_go(data.column(Var::r(0))?, data.episodes(), gamma)?;
        let credit = direct_credit(data, &rtg, &self.rtg)?;
        let return_to_go = ReturnToGoRoute {
            gamma,
            vs_g_min: cmp(&credit.latents),
            credit,
        };
        Ok(CreditAnalysisReport {
            selection: self.settings.selection,
            learned: None,
            confirmation: None,
            masks: masks.clone(),
            structural,
            direct,
            return_to_go,
            true_g_min,
        })
    }
}

/// Per latent: 1 − the smallest Holm-adjusted p-value of its screening tests (0 if untested).
fn latent_scores(credit: &HorizonCredit, d: usize) -> Vec<f64> {
    let mut min_p = vec![1.0_f64; d];
    for t in &credit.tests {
        if t.latent < d {
            min_p[t.latent] = min_p[t.latent].min(t.p_adjusted);
        }
    }
    min_p.iter().map(|p| 1.0 - p).collect()
}

/// The structural route: g^min of the (confirmed) learned masks.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StructuralRoute {
    /// The credit mask.
    pub latents: Vec<usize>,
    /// Metrics against the true g^min (`None` without a truth).
    pub vs_g_min: Option<SetMetrics>,
}

/// The multi-horizon direct route with joint episode-clustered Wald tests.
#[derive(Debug, Clone, Serialize)]
pub struct DirectRoute {
    /// Horizons H fitted (requested, or the [`horizon_bound`] of the masks).
    pub horizons: usize,
    /// Holm level of the joint tests.
    pub alpha: f64,
    /// The route's result (its `latents` are the credit mask).
    pub credit: HorizonCredit,
    /// [`HorizonCredit::first_horizon`] of each latent.
    pub first_horizon: Vec<Option<usize>>,
    /// Per latent: 1 − the smallest Holm-adjusted p-value of its tests.
    pub scores: Vec<f64>,
    /// Metrics against the true g^min.
    pub vs_g_min: Option<SetMetrics>,
}

/// The single return-to-go regression (a finding: its coefficients shrink as γ^k).
#[derive(Debug, Clone, Serialize)]
pub struct ReturnToGoRoute {
    /// The discount γ.
    pub gamma: f64,
    /// The route's result (its `latents` are the credit mask).
    pub credit: DirectCredit,
    /// Metrics against the true g^min.
    pub vs_g_min: Option<SetMetrics>,
}

/// What [`CreditAnalysis`] found: the learned and confirmed masks and every credit route.
#[derive(Debug, Clone, Serialize)]
pub struct CreditAnalysisReport {
    /// The λ rule of the mask learner.
    pub selection: SelectionRule,
    /// The learner's raw output (`None` from [`CreditAnalysis::routes`]).
    pub learned: Option<LearnedStructure>,
    /// The confirmation of its edges (`None` without confirmation).
    pub confirmation: Option<Confirmation>,
    /// The masks the structural route read (confirmed if confirmed).
    pub masks: Masks,
    /// Structural route.
    pub structural: StructuralRoute,
    /// Multi-horizon direct route.
    pub direct: DirectRoute,
    /// Single return-to-go regression.
    pub return_to_go: ReturnToGoRoute,
    /// The true g^min, when the truth is known.
    pub true_g_min: Option<Vec<usize>>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builder_names_the_bad_field() {
        let e = CreditAnalysis::builder().gamma(1.5).build().unwrap_err();
        assert!(e.to_string().contains("gamma"), "{e}");
        let e = CreditAnalysis::builder()
            .horizons(Some(0))
            .build()
            .unwrap_err();
        assert!(e.to_string().contains("horizons"), "{e}");
        let e = CreditAnalysis::builder()
            .horizon_alpha(0.0)
            .build()
            .unwrap_err();
        assert!(e.to_string().contains("horizon_alpha"), "{e}");
        let a = CreditAnalysis::builder()
            .confirm_alpha(None)
            .build()
            .unwrap();
        assert_eq!(a.confirm_alpha(), None);
        assert_eq!(a.selection(), SelectionRule::Stability);
    }
}
