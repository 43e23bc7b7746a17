//! Structure recovery by full lagged conditioning (corrected Theorem 2, docs/THEORY.md; Tigramite's
//! "FullCI"): X → Y is an edge iff Y ⟂̸ X | L_{t-1} \ {X}, for every target Y ∈ (g_t, r_t) and
//! every lagged X ∈ L_{t-1} = (g_{t-1}, a_{t-1}, r_{t-1}).
//!
//! The paper's printed conditioning sets (erratum E4, index typos fixed) are available as
//! [`Conditioning::PaperForm`]: r_{t-1} is neither tested nor conditioned on, so with r → g
//! edges spurious g → g edges appear through g_{j,t-2} → r_{t-1} → g_{i,t}.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::edges::EdgeMatrix;
use super::preselect::{Pc1Params, pc1};
use crate::ci::{CiResult, CiTest};
use crate::error::{CausalError, Result};
use crate::masks::Masks;
use crate::multitest::{Correction, adjust_p_values};
use crate::var::Var;

/// Which conditioning sets the tests use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Conditioning {
    /// Corrected Theorem 2: every lagged variable except the tested one, r_{t-1} included.
    #[default]
    Full,
    /// The paper's sets (§B.2) with the index typos fixed: g_{t-1} \ {X} and a_{t-1};
    /// r_{t-1} omitted (and c^{r→g} not tested).
    PaperForm,
}

/// Settings of FullCI recovery.
///
/// | name | default | purpose | range |
/// |---|---|---|---|
/// | `alpha` | 0.05 | level of each decision after correction | (0, 1) |
/// | `correction` | `holm` | multiple-testing control over all tests | none, bonferroni, holm, bh, by |
/// | `conditioning` | `full` | corrected sets or the paper's (E4) | full, paper-form |
/// | `preselect` | none | PC1 parent preselection (PCMCI) | see [`Pc1Params`] |
///
/// Holm is the default because exact recovery needs family-wise control: with ~250 tests at
/// d = 10, uncorrected α = 0.05 gives about a dozen false edges.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FullCiParams {
    /// Decision level.
    pub alpha: f64,
    /// Multiple-testing correction.
    pub correction: Correction,
    /// Conditioning sets.
    pub conditioning: Conditioning,
    /// Optional PC1 preselection.
    pub preselect: Option<Pc1Params>,
}

impl Default for FullCiParams {
    fn default() -> Self {
        FullCiParams {
            alpha: 0.05,
            correction: Correction::Holm,
            conditioning: Conditioning::Full,
            preselect: None,
        }
    }
}

impl FullCiParams {
    /// Validates the settings.
    ///
    /// # Errors
    /// `InvalidParam` naming the field, value and range.
    pub fn check(&self) -> Result<()> {
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return Err(CausalError::InvalidParam {
                name: "alpha",
                value: self.alpha.to_string(),
                allowed: "0 < alpha < 1".into(),
            });
        }
        if let Some(p) = &self.preselect {
            p.check()?;
        }
        Ok(())
    }
}

/// The outcome of a structure recovery.
#[derive(Debug, Clone, PartialEq)]
pub struct Recovery {
    /// Estimated masks (`g_to_o` all 1: lagged data do not identify rendering).
    pub masks: Masks,
    /// Raw p-values (1 where not tested).
    pub p_values: EdgeMatrix,
    /// Corrected p-values (1 where not tested).
    pub adjusted: EdgeMatrix,
    /// Effect sizes (partial correlations for linear tests; 0 where not tested).
    pub effects: EdgeMatrix,
    /// Test statistics (0 where not tested).
    pub statistics: EdgeMatrix,
    /// 1 where a final test was run, 0 where not (paper form's r column, preselected out).
    pub tested: EdgeMatrix,
    /// Name of the CI test.
    pub test: &'static str,
    /// Number of tests in the correction family.
    pub n_tests: usize,
    /// Sample size the test reported (0 for oracles).
    pub n: usize,
    /// The settings used.
    pub params: FullCiParams,
}

/// Candidates L_{t-1} for a given conditioning mode.
fn candidates(d: usize, m: usize, cond: Conditioning) -> Vec<Var> {
    let mut c: Vec<Var> = (0..d)
        .map(|j| Var::g(j, -1))
        .chain((0..m).map(|k| Var::a(k, -1)))
        .collect();
    if cond == Conditioning::Full {
        c.push(Var::r(-1));
    }
    c
}

/// Recovers the lagged structure of a latent MDP with `d` latents and `m` action columns by
/// FullCI with the CI test `test` (statistical test on data, or an oracle on the truth).
///
/// Targets run in parallel (rayon); results do not depend on the thread count.
///
/// # Errors
/// Invalid parameters, or the first CI-test error (which names the variables).
///
/// # Complexity
/// (d + 1) · (d + m + 1) tests; with a linear test (Fisher-z, Student-t, the population
/// oracle) and no preselection, one factorization of the lagged set for all targets
/// ([`CiTest::full_conditional_all`]): O(p³) after the covariance, p = d + m + 1.
pub fn full_ci(test: &dyn CiTest, d: usize, m: usize, params: &FullCiParams) -> Result<Recovery> {
    params.check()?;
    if d == 0 {
        return Err(CausalError::InvalidParam {
            name: "d",
            value: "0".into(),
            allowed: ">= 1".into(),
        });
    }
    let cands = candidates(d, m, params.conditioning);
    let targets: Vec<Var> = (0..d)
        .map(|i| Var::g(i, 0))
        .chain(std::iter::once(Var::r(0)))
        .collect();
    let per_target: Vec<Result<Vec<(Var, CiResult)>>> = match &params.preselect {
        // every target conditions on the same lagged set: one factorization serves them all
        None => match test.full_conditional_all(&targets, &cands) {
            Ok(all) => all
                .into_iter()
                .map(|res| Ok(cands.iter().copied().zip(res).collect()))
                .collect(),
            Err(e) => vec![Err(e)],
        },
        Some(p) => targets
            .par_iter()
            .map(|&y| {
                let mut selected = pc1(test, y, &cands, p)?;
                selected.sort();
                if selected.is_empty() {
                    return Ok(Vec::new());
                }
                let res = test.full_conditional(y, &selected)?;
                Ok(selected.into_iter().zip(res).collect())
            })
            .collect(),
    };

    let mut p_values = EdgeMatrix::filled(d, m, 1.0);
    let mut effects = EdgeMatrix::filled(d, m, 0.0);
    let mut statistics = EdgeMatrix::filled(d, m, 0.0);
    let mut tested = EdgeMatrix::filled(d, m, 0.0);
    let mut family: Vec<(Var, Var, f64)> = Vec::new();
    let mut n = 0;
    for (y, res) in targets.iter().zip(per_target) {
        for (x, r) in res? {
            if !(0.0..=1.0).contains(&r.p_value) {
                return Err(CausalError::Numerical(format!(
                    "test {} returned p-value {} for {x} -> {y}",
                    test.name(),
                    r.p_value
                )));
            }
            p_values.set(*y, x, r.p_value)?;
            effects.set(*y, x, r.effect)?;
            statistics.set(*y, x, r.statistic)?;
            tested.set(*y, x, 1.0)?;
            family.push((*y, x, r.p_value));
            n = r.n;
        }
    }
    let raw: Vec<f64> = family.iter().map(|f| f.2).collect();
    let adj = adjust_p_values(&raw, params.correction)?;
    let mut adjusted = EdgeMatrix::filled(d, m, 1.0);
    for ((y, x, _), a) in family.iter().zip(&adj) {
        adjusted.set(*y, *x, *a)?;
    }
    // An edge is decided on the corrected p-value; untested entries stay at 1.
    let masks = adjusted.to_masks(|p| p <= params.alpha);
    Ok(Recovery {
        masks,
        p_values,
        adjusted,
        effects,
        statistics,
        tested,
        test: test.name(),
        n_tests: family.len(),
        n,
        params: *params,
    })
}
