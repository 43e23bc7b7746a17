//! The multi-horizon direct credit route: one L1 regression per horizon of r_{t+1+k} on
//! (g_t, r_t), screened by episode-clustered (joint) Wald tests with Holm.

use serde::{Deserialize, Serialize};

use super::routes::{DirectCredit, SetMetrics, direct_credit_columns, returns_to_go};
use crate::data::LaggedData;
use crate::error::{CausalError, Result};
use crate::lasso::LassoValidParams;
use crate::masks::Masks;
use crate::stats::cluster::{cluster_robust_pvalues, joint_cluster_pvalues};
use crate::theory::g_min;
use crate::var::{Node, Var};

/// The multi-horizon direct route: one L1 regression per horizon k = 0..H−1 of the single
/// future reward r_{t+1+k} on (g_t, r_t), and the credit mask is the union of the supports.
///
/// Why: the return-to-go coefficients are Σ_k γ^k β_k with β_k = (A^k)ᵀ w_gr the horizon-k
/// coefficients, so a latent whose shortest path to r has length L enters the RTG only
/// through γ^L·β_L and is buried under the RTG's summed noise (docs/EXPERIMENTS.md). Each β_k
/// is estimated against one reward's noise, without the γ^k shrinkage; in the linear-Gaussian
/// model with exogenous actions ∪_{k<d} supp β_k = g^min up to exact cancellation (a path of
/// length L gives β_L ≠ 0 generically),
/// [`population_horizon_coefficients`](super::population_horizon_coefficients).
///
/// Rows whose episode ends before t + 1 + k are dropped from horizon k (no truncation bias).
/// Each horizon uses `params` (with its own λ); a horizon with fewer than 2 usable rows is
/// skipped with a warning.
///
/// # Errors
/// [`CausalError::InvalidParam`] (`horizons`) unless 1 ≤ H ≤ 1000, (`alpha`) unless
/// 0 < α < 1; [`CausalError::Data`] if
/// the view has no r@0 or g@0 column or its episodes are not contiguous; as
/// [`direct_credit_columns`] otherwise.
pub fn direct_credit_horizons(
    data: &LaggedData,
    horizons: usize,
    params: &LassoValidParams,
    screen: HorizonScreen,
) -> Result<HorizonCredit> {
    if !(1..=1000).contains(&horizons) {
        return Err(CausalError::InvalidParam {
            name: "horizons",
            value: horizons.to_string(),
            allowed: "1 <= horizons <= 1000".into(),
        });
    }
    if let HorizonScreen::LassoThenCluster { alpha } | HorizonScreen::JointCluster { alpha } =
        screen
        && !(alpha > 0.0 && alpha < 1.0)
    {
        return Err(CausalError::InvalidParam {
            name: "alpha",
            value: alpha.to_string(),
            allowed: "0 < alpha < 1".into(),
        });
    }
    let r0 = data.column(Var::r(0))?;
    let episodes = data.episodes();
    // contiguity check (returns_to_go validates it and is cheap)
    returns_to_go(r0, episodes, 0.0)?;
    let mut tags = Vec::new();
    let mut cols: Vec<&[f64]> = Vec::new();
    for i in 0..data.d() {
        if let Ok(c) = data.column(Var::g(i, 0)) {
            tags.push(Var::g(i, 0));
            cols.push(c);
        }
    }
    tags.push(Var::r(0));
    cols.push(r0);
    let n = data.n();
    let mut per_horizon = Vec::with_capacity(horizons);
    let mut union = Vec::new();
    let mut warnings = Vec::new();
    let mut tests: Vec<HorizonTest> = Vec::new();
    let mut joint_support = vec![false; tags.len()];
    for k in 0..horizons {
        let rows: Vec<usize> = (0..n)
            .filter(|&i| i + 1 + k < n && episodes[i + 1 + k] == episodes[i])
            .collect();
        if rows.len() < 2 {
            warnings.push(format!(
                "horizon {k}: {} usable rows (episodes too short); skipped",
                rows.len()
            ));
            continue;
        }
        let mut x = Vec::with_capacity(rows.len() * cols.len());
        for c in &cols {
            x.extend(rows.iter().map(|&i| c[i]));
        }
        let y: Vec<f64> = rows.iter().map(|&i| r0[i + 1 + k]).collect();
        let ep: Vec<u32> = rows.iter().map(|&i| episodes[i]).collect();
        let fit = direct_credit_columns(&x, &tags, &ep, &y, data.d(), params)?;
        let subset: Vec<usize> = match screen {
            HorizonScreen::None => Vec::new(),
            HorizonScreen::LassoThenCluster { .. } => {
                (0..tags.len()).filter(|&j| fit.fit.selected[j]).collect()
            }
            HorizonScreen::JointCluster { .. } => {
                for (j, sel) in fit.fit.selected.iter().enumerate() {
                    joint_support[j] |= *sel;
                }
                Vec::new()
            }
        };
        if !subset.is_empty() {
            let pv = cluster_robust_pvalues(&x, tags.len(), &y, &ep, &subset)?;
            for (j, p) in subset.iter().zip(pv) {
                if let Node::Latent(i) = tags[*j].node {
                    tests.push(HorizonTest {
                        horizon: Some(k),
                        latent: i,
                        p,
                        p_adjusted: 1.0,
                        selected: false,
                    });
                }
            }
        }
        if screen == HorizonScreen::None {
            union.extend_from_slice(&fit.latents);
        }
        per_horizon.push((k, fit));
    }
    if let HorizonScreen::JointCluster { .. } = screen {
        // common rows: usable at every fitted horizon (episodes are contiguous)
        let hmax = per_horizon.last().map_or(0, |(k, _)| *k);
        let rows: Vec<usize> = (0..n)
            .filter(|&i| i + 1 + hmax < n && episodes[i + 1 + hmax] == episodes[i])
            .collect();
        let subset: Vec<usize> = (0..tags.len())
            .filter(|&j| joint_support[j] && tags[j].is_latent())
            .collect();
        if !subset.is_empty() && rows.len() > subset.len() + 1 {
            let mut x = Vec::with_capacity(rows.len() * cols.len());
            for c in &cols {
                x.extend(rows.iter().map(|&i| c[i]));
            }
            let ks: Vec<usize> = per_horizon.iter().map(|(k, _)| *k).collect();
            let ys: Vec<Vec<f64>> = ks
                .iter()
                .map(|k| rows.iter().map(|&i| r0[i + 1 + k]).collect())
                .collect();
            let ep: Vec<u32> = rows.iter().map(|&i| episodes[i]).collect();
            // the refit keeps every latent any horizon selected, plus r_t
            let mut design: Vec<usize> = subset.clone();
            design.push(tags.len() - 1);
            let pv = joint_cluster_pvalues(&x, tags.len(), &ys, &ep, &design)?;
            for (j, p) in subset.iter().zip(pv) {
                if let Node::Latent(i) = tags[*j].node {
                    tests.push(HorizonTest {
                        horizon: None,
                        latent: i,
                        p,
                        p_adjusted: 1.0,
                        selected: false,
                    });
                }
            }
        }
    }
    if let HorizonScreen::LassoThenCluster { alpha } | HorizonScreen::JointCluster { alpha } =
        screen
    {
        let p: Vec<f64> = tests.iter().map(|t| t.p).collect();
        if !p.is_empty() {
            let adj = crate::multitest::adjust_p_values(&p, crate::multitest::Correction::Holm)?;
            for (t, a) in tests.iter_mut().zip(adj) {
                t.p_adjusted = a;
                t.selected = a <= alpha;
                if t.selected {
                    union.push(t.latent);
                }
            }
        }
    }
    union.sort_unstable();
    union.dedup();
    Ok(HorizonCredit {
        latents: union,
        per_horizon,
        tests,
        warnings,
    })
}

/// One episode-clustered Wald test of the multi-horizon direct route.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HorizonTest {
    /// Horizon k (target r_{t+1+k}); `None` for a joint test over all horizons.
    pub horizon: Option<usize>,
    /// Latent index i (feature g_{i,t}).
    pub latent: usize,
    /// Raw two-sided p-value.
    pub p: f64,
    /// Holm-adjusted p-value over all tests of the call.
    pub p_adjusted: f64,
    /// Whether p_adjusted ≤ α (the latent enters the credit mask).
    pub selected: bool,
}

/// How [`direct_credit_horizons`] turns the per-horizon fits into the credit mask.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum HorizonScreen {
    /// Union of the Lasso supports (λ by the params' selection rule).
    None,
    /// Lasso support, then episode-clustered Wald tests on its OLS refit, Holm over all
    /// (horizon, latent) tests at level `alpha`.
    LassoThenCluster {
        /// Family-wise level.
        alpha: f64,
    },
    /// Lasso per horizon; the union of the supports is refit by OLS on every horizon (common
    /// rows), and each latent of the union gets one joint episode-clustered Wald test of
    /// β_{0,i} = … = β_{H−1,i} = 0 (χ²_H); Holm over the latents at `alpha`.
    /// A distant ancestor's signal is spread over many horizons, and the joint test adds it up.
    JointCluster {
        /// Family-wise level.
        alpha: f64,
    },
}

/// Default horizon count of the multi-horizon route: H = d (a simple path of g→g edges has at
/// most d − 1 of them, so every latent of g^min has a nonzero β_k at some k < d).
pub fn default_horizons(d: usize) -> usize {
    d.clamp(1, 1000)
}

/// The multi-horizon direct route with the project's defaults, as `verify` and `learn-masks`
/// run it: H = [`default_horizons`], λ per horizon by 5-fold cross-validation by episode at the
/// CV minimum (a liberal screen: it rarely drops a relevant latent, which would bias the
/// refit), then [`HorizonScreen::JointCluster`] at family-wise α = 0.01.
///
/// Why the joint test: a latent L hops from r has signal at every horizon k ≥ L, and one
/// χ²_H test per latent adds it up instead of splitting α over d·H single tests. Why α = 0.01:
/// an exact-match rate ≥ 95% leaves ≤ 5% of seeds for every failure, and α bounds the
/// false-positive share alone, so it must sit well below 0.05. Measured exact g^min rates on
/// the default dataset are in docs/EXPERIMENTS.md.
///
/// # Errors
/// As [`direct_credit_horizons`].
pub fn direct_credit_default(data: &LaggedData, seed: u64) -> Result<HorizonCredit> {
    let params = crate::lasso::LassoParams::new()
        .selection(crate::lasso::Selection::CrossValidation {
            folds: 5,
            seed,
            one_se: false,
        })
        .check()?;
    direct_credit_horizons(
        data,
        default_horizons(data.d()),
        &params,
        HorizonScreen::JointCluster { alpha: 0.01 },
    )
}

/// The multi-horizon direct route's result, [`direct_credit_horizons`].
#[derive(Debug, Clone, Serialize)]
pub struct HorizonCredit {
    /// The credit mask: union over horizons of the selected latents.
    pub latents: Vec<usize>,
    /// (k, fit of r_{t+1+k} on (g_t, r_t)) per fitted horizon.
    pub per_horizon: Vec<(usize, DirectCredit)>,
    /// Every screening test (empty without screening).
    pub tests: Vec<HorizonTest>,
    /// Skipped horizons and similar handled problems.
    pub warnings: Vec<String>,
}

impl HorizonCredit {
    /// Metrics of the credit mask against the true g^min.
    pub fn metrics(&self, truth: &Masks) -> SetMetrics {
        SetMetrics::compare(&self.latents, &g_min(truth))
    }
    /// The first horizon at which each latent entered the credit mask (`None`: never): the
    /// first significant screening test, or without screening the first Lasso support.
    pub fn first_horizon(&self, d: usize) -> Vec<Option<usize>> {
        let mut out = vec![None; d];
        let mut mark = |k: usize, i: usize| {
            if i < d && out[i].is_none_or(|f| k < f) {
                out[i] = Some(k);
            }
        };
        if self.tests.is_empty() {
            for (k, fit) in &self.per_horizon {
                fit.latents.iter().for_each(|&i| mark(*k, i));
            }
        } else {
            self.tests
                .iter()
                .filter(|t| t.selected)
                .for_each(|t| match t.horizon {
                    Some(k) => mark(k, t.latent),
                    // joint test: the first horizon whose Lasso selected the latent
                    None => {
                        if let Some((k, _)) = self
                            .per_horizon
                            .iter()
                            .find(|(_, f)| f.latents.contains(&t.latent))
                        {
                            mark(*k, t.latent)
                        }
                    }
                });
        }
        out
    }
}
