//! Credit masks: which latents a credit-assignment method must keep (paper §3.1, Theorem 1,
//! corrected in DESIGN §4), estimated two ways and compared with the true g^min.
//!
//! - **Structural route**: g^min of the learned masks (reachability to r along g→g edges),
//!   [`structural_credit`].
//! - **Direct route**: an L1-sparse regression of the discounted return-to-go
//!   R_{t+1} = Σ_{k≥0} γ^k r_{t+1+k} on (g_t, r_t); the latents in its support form the credit
//!   mask, [`direct_credit`]. In the linear-Gaussian model without r→g feedback and with
//!   exogenous zero-mean actions, E[R_{t+1} | g_t, r_t] = Σ_k γ^k w_grᵀ A^k g_t
//!   = w_grᵀ (I − γA)⁻¹ g_t (r_t has coefficient 0), so the population support is g^min up to
//!   exact cancellations; [`population_rtg_coefficients`] computes it.
//! - **Multi-horizon direct route**: one L1 regression per horizon of r_{t+1+k} on (g_t, r_t),
//!   k < H, screened by episode-clustered (joint) Wald tests with Holm; the credit mask is the
//!   selected latents,
//!   [`direct_credit_horizons`]. It removes the γ^k shrinkage that makes the RTG regression
//!   miss distant ancestors of r (the default in `verify` and `learn-masks`).
//! - [`SetMetrics`]: exact match, precision, recall of an estimated set against the truth.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::data::LaggedData;
use crate::error::{CausalError, Result};
use crate::lasso::{Design, Feature, LassoLearner, LassoValidParams, TargetFit};
use crate::masks::Masks;
use crate::theory::g_min;
use crate::var::{Node, Var};

/// Exact match, precision and recall of an estimated index set against the true one.
///
/// Conventions: precision = 1 when nothing is estimated (no false claim), recall = 1 when the
/// truth is empty.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SetMetrics {
    /// Estimated set = true set.
    pub exact: bool,
    /// |est ∩ truth| / |est|.
    pub precision: f64,
    /// |est ∩ truth| / |truth|.
    pub recall: f64,
    /// |est ∩ truth|.
    pub true_positives: usize,
    /// |est \ truth|.
    pub false_positives: usize,
    /// |truth \ est|.
    pub false_negatives: usize,
}

impl SetMetrics {
    /// Compares two index sets (duplicates ignored, order irrelevant).
    ///
    /// ```
    /// use adacred_causal::SetMetrics;
    /// let s = SetMetrics::compare(&[0, 2, 3], &[0, 1, 2]);
    /// assert_eq!((s.true_positives, s.false_positives, s.false_negatives), (2, 1, 1));
    /// assert!((s.precision - 2.0 / 3.0).abs() < 1e-15 && !s.exact);
    /// assert!(SetMetrics::compare(&[1, 0], &[0, 1]).exact);
    /// ```
    pub fn compare(estimated: &[usize], truth: &[usize]) -> Self {
        let mut e = estimated.to_vec();
        let mut t = truth.to_vec();
        e.sort_unstable();
        e.dedup();
        t.sort_unstable();
        t.dedup();
        let tp = e.iter().filter(|x| t.binary_search(x).is_ok()).count();
        let fp = e.len() - tp;
        let fneg = t.len() - tp;
        SetMetrics {
            exact: e == t,
            precision: if e.is_empty() {
                1.0
            } else {
                tp as f64 / e.len() as f64
            },
            recall: if t.is_empty() {
                1.0
            } else {
                tp as f64 / t.len() as f64
            },
            true_positives: tp,
            false_positives: fp,
            false_negatives: fneg,
        }
    }
}

/// The structural credit mask: g^min of the (learned) masks (DESIGN §4).
pub fn structural_credit(masks: &Masks) -> Vec<usize> {
    g_min(masks)
}

/// The direct credit route's result.
#[derive(Debug, Clone)]
pub struct DirectCredit {
    /// Latents in the support of the return-to-go regression: the credit mask.
    pub latents: Vec<usize>,
    /// Whether r_t is in the support.
    pub reward: bool,
    /// Coefficient of each latent g_{i,t}, original scale (0 where not selected or absent).
    pub coef_g: Vec<f64>,
    /// Coefficient of r_t (0 if absent or not selected).
    pub coef_r: f64,
    /// Intercept.
    pub intercept: f64,
    /// Chosen λ (`None` for stability selection).
    pub lambda: Option<f64>,
    /// Edge score of each latent (|β^std|/sd(R) or selection probability).
    pub score_g: Vec<f64>,
    /// The full Lasso fit of the return-to-go target (feature order: the given tags).
    pub fit: TargetFit,
    /// Handled problems (constant features, absent latents, ...).
    pub warnings: Vec<String>,
}

impl DirectCredit {
    /// Metrics of the credit mask against the true g^min.
    pub fn metrics(&self, truth: &Masks) -> SetMetrics {
        SetMetrics::compare(&self.latents, &g_min(truth))
    }
}

/// Direct route on a lagged view: features are its time-0 columns g_{i,0} (i < d) and r_0
/// (whichever exist), and `rtg[row]` must be R_{t+1} = Σ_{k≥0} γ^k r_{t+1+k} for the row whose
/// time-0 slice is t (e.g. from [`returns_to_go`], or computed by the data source).
///
/// Near the end of a finite episode the return-to-go is truncated, so its regression on g_t
/// differs from the infinite-horizon coefficients there; long episodes (≫ 1/(1−γ)) make that
/// negligible. Cross-validation and episode subsampling use the view's episode ids.
///
/// # Errors
/// [`CausalError::Data`] if `rtg.len() != n`, a value is not finite, or there is no g@0
/// column; as [`LassoLearner::fit_design`] otherwise.
pub fn direct_credit(
    data: &LaggedData,
    rtg: &[f64],
    params: &LassoValidParams,
) -> Result<DirectCredit> {
    let mut tags = Vec::new();
    let mut x = Vec::new();
    for i in 0..data.d() {
        if let Ok(c) = data.column(Var::g(i, 0)) {
            tags.push(Var::g(i, 0));
            x.extend_from_slice(c);
        }
    }
    if let Ok(c) = data.column(Var::r(0)) {
        tags.push(Var::r(0));
        x.extend_from_slice(c);
    }
    direct_credit_columns(&x, &tags, data.episodes(), rtg, data.d(), params)
}

/// Direct route on plain columns: `features` column-major n × len(tags), tags naming latents
/// (index < d) or the reward (any time index), one episode id per row, and the return-to-go.
///
/// # Errors
/// [`CausalError::Data`] on length mismatch, non-finite values, no latent feature, or a tag
/// that is an action / a latent ≥ d; as [`LassoLearner::fit_design`] otherwise.
pub fn direct_credit_columns(
    features: &[f64],
    tags: &[Var],
    episodes: &[u32],
    rtg: &[f64],
    d: usize,
    params: &LassoValidParams,
) -> Result<DirectCredit> {
    let n = episodes.len();
    if rtg.len() != n {
        return Err(CausalError::Data(format!(
            "return-to-go has {} values, expected n = {n}",
            rtg.len()
        )));
    }
    if let Some(r) = rtg.iter().position(|v| !v.is_finite()) {
        return Err(CausalError::Data(format!(
            "return-to-go row {r} is not finite ({})",
            rtg[r]
        )));
    }
    for t in tags {
        match t.node {
            Node::Latent(i) if i >= d => {
                return Err(CausalError::Data(format!(
                    "feature tag {t}: latent index >= d = {d}"
                )));
            }
            Node::Action(_) => {
                return Err(CausalError::Data(format!(
                    "feature tag {t}: the direct route regresses on (g_t, r_t) only"
                )));
            }
            _ => {}
        }
    }
    if !tags.iter().any(Var::is_latent) {
        return Err(CausalError::Data(
            "direct credit needs at least one latent feature g_i".into(),
        ));
    }
    let feats: Vec<Feature> = tags
        .iter()
        .map(|&var| Feature { var, level: None })
        .collect();
    let design = Design::from_columns(
        feats,
        features,
        vec!["R@1".to_string()],
        rtg,
        episodes.to_vec(),
    )?;
    let mut fit = LassoLearner::new(params.clone())
        .fit_design(&design)?
        .pop()
        .ok_or_else(|| CausalError::Numerical("no fit returned for the return-to-go".into()))?;
    let mut warnings = std::mem::take(&mut fit.warnings);
    let mut coef_g = vec![0.0; d];
    let mut score_g = vec![0.0; d];
    let mut latents = Vec::new();
    let (mut coef_r, mut reward) = (0.0, false);
    let mut seen = vec![false; d];
    for (j, t) in tags.iter().enumerate() {
        match t.node {
            Node::Latent(i) => {
                seen[i] = true;
                coef_g[i] = fit.coef[j];
                score_g[i] = fit.score[j];
                if fit.selected[j] {
                    latents.push(i);
                }
            }
            _ => {
                coef_r = fit.coef[j];
                reward = fit.selected[j];
            }
        }
    }
    latents.sort_unstable();
    latents.dedup();
    for (i, s) in seen.iter().enumerate() {
        if !s {
            warnings.push(format!("latent g{i} has no column: not in the credit mask"));
        }
    }
    fit.warnings.clone_from(&warnings);
    Ok(DirectCredit {
        latents,
        reward,
        coef_g,
        coef_r,
        intercept: fit.intercept,
        lambda: fit.lambda,
        score_g,
        fit,
        warnings,
    })
}

/// The multi-horizon direct route: one L1 regression per horizon k = 0..H−1 of the single
/// future reward r_{t+1+k} on (g_t, r_t), and the credit mask is the union of the supports.
///
/// Why: the return-to-go coefficients are Σ_k γ^k β_k with β_k = (A^k)ᵀ w_gr the horizon-k
/// coefficients, so a latent whose shortest path to r has length L enters the RTG only
/// through γ^L·β_L and is buried under the RTG's summed noise (docs/EXPERIMENTS.md). Each β_k
/// is estimated against one reward's noise, without the γ^k shrinkage; in the linear-Gaussian
/// model with exogenous actions ∪_{k<d} supp β_k = g^min up to exact cancellation (a path of
/// length L gives β_L ≠ 0 generically), [`population_horizon_coefficients`].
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
#[derive(Debug, Clone)]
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

/// Population coefficients of the horizon-k regressions of [`direct_credit_horizons`]:
/// E[r_{t+1+k} | g_t] = w_grᵀ A^k g_t, returned as the columns β_k = (A^k)ᵀ w_gr, k < H (same
/// model assumptions as [`population_rtg_coefficients`]). Σ_k γ^k β_k converges to that
/// function's result.
///
/// # Errors
/// [`CausalError::InvalidParam`] if A is not d × d with d = len(w_gr) or H = 0.
pub fn population_horizon_coefficients(
    a: &DMatrix<f64>,
    w_gr: &DVector<f64>,
    horizons: usize,
) -> Result<Vec<DVector<f64>>> {
    check_transition(a, w_gr)?;
    if horizons == 0 {
        return Err(CausalError::InvalidParam {
            name: "horizons",
            value: "0".into(),
            allowed: ">= 1".into(),
        });
    }
    let mut out = Vec::with_capacity(horizons);
    let mut beta = w_gr.clone();
    let at = a.transpose();
    for _ in 0..horizons {
        out.push(beta.clone());
        beta = &at * beta;
    }
    Ok(out)
}

/// Two-sided p-values of the OLS coefficients of `y` on an intercept and the `subset` of the
/// column-major n × p `features`, from the episode-clustered (cluster-robust, "sandwich")
/// covariance (Liang & Zeger 1986; CR1 small-sample factor G/(G−1)·(n−1)/(n−q)).
///
/// Why clustered: the residuals of a future-reward target are autocorrelated within an
/// episode (r_{t+1+k} and r_{t+2+k} share noise), which makes iid standard errors, and BIC,
/// too optimistic; whole episodes are independent, so clustering by episode is valid for any
/// within-episode dependence. Each run of equal consecutive `episodes` ids is one cluster, so
/// an episode's rows must be contiguous. Returns one p-value per entry of `subset`.
///
/// # Errors
/// [`CausalError::Data`] on length mismatch or fewer than 2 episodes;
/// [`CausalError::Numerical`] if the design restricted to `subset` is singular.
pub fn cluster_robust_pvalues(
    features: &[f64],
    p: usize,
    y: &[f64],
    episodes: &[u32],
    subset: &[usize],
) -> Result<Vec<f64>> {
    let n = y.len();
    if features.len() != n * p || episodes.len() != n || subset.iter().any(|&j| j >= p) {
        return Err(CausalError::Data(format!(
            "cluster_robust_pvalues: {} feature values for n = {n}, p = {p}; {} episode ids; subset {subset:?}",
            features.len(),
            episodes.len()
        )));
    }
    let q = subset.len() + 1;
    let row = |i: usize, buf: &mut Vec<f64>| {
        buf.clear();
        buf.push(1.0);
        buf.extend(subset.iter().map(|&j| features[j * n + i]));
    };
    let mut xtx = DMatrix::<f64>::zeros(q, q);
    let mut xty = DVector::<f64>::zeros(q);
    let mut buf = Vec::with_capacity(q);
    for (i, &yi) in y.iter().enumerate() {
        row(i, &mut buf);
        let v = DVector::from_column_slice(&buf);
        xtx.ger(1.0, &v, &v, 1.0);
        xty.axpy(yi, &v, 1.0);
    }
    let chol = xtx.clone().cholesky().ok_or_else(|| {
        CausalError::Numerical("cluster-robust test: the design is singular".into())
    })?;
    let beta = chol.solve(&xty);
    let inv = chol.inverse();
    let mut meat = DMatrix::<f64>::zeros(q, q);
    let mut score = DVector::<f64>::zeros(q);
    let mut groups = 0usize;
    for i in 0..n {
        if i > 0 && episodes[i] != episodes[i - 1] {
            meat.ger(1.0, &score, &score, 1.0);
            score.fill(0.0);
        }
        if i == 0 || episodes[i] != episodes[i - 1] {
            groups += 1;
        }
        row(i, &mut buf);
        let v = DVector::from_column_slice(&buf);
        let e = y[i] - v.dot(&beta);
        score.axpy(e, &v, 1.0);
    }
    meat.ger(1.0, &score, &score, 1.0);
    if groups < 2 || n <= q {
        return Err(CausalError::Data(format!(
            "cluster-robust test needs >= 2 episodes and n > {q} rows (got {groups} episodes, n = {n})"
        )));
    }
    let g = groups as f64;
    let factor = g / (g - 1.0) * (n as f64 - 1.0) / (n - q) as f64;
    let v = &inv * meat * &inv * factor;
    Ok((1..q)
        .map(|j| {
            let se = v[(j, j)].max(0.0).sqrt();
            if se == 0.0 {
                if beta[j] == 0.0 { 1.0 } else { 0.0 }
            } else {
                statrs::function::erf::erfc((beta[j] / se).abs() / std::f64::consts::SQRT_2)
            }
        })
        .collect())
}

/// Joint Wald p-values, one per latent position of `subset` (all entries of `subset` are the
/// design; p-values are returned for every entry), of H0: its coefficients in the OLS fits of
/// every target in `ys` on (1, subset) are all zero, with the episode-clustered covariance of
/// the stacked coefficients (Liang & Zeger 1986, CR1 factor); W ~ χ²_H under H0. Clusters
/// are runs of equal consecutive `episodes` ids (an episode's rows must be contiguous).
///
/// # Errors
/// As [`cluster_robust_pvalues`]; [`CausalError::Numerical`] if a latent's H × H clustered
/// covariance is singular (H ≥ number of episodes, or a constant target).
pub fn joint_cluster_pvalues(
    features: &[f64],
    p: usize,
    ys: &[Vec<f64>],
    episodes: &[u32],
    subset: &[usize],
) -> Result<Vec<f64>> {
    use statrs::distribution::{ChiSquared, ContinuousCDF};
    let n = episodes.len();
    let h = ys.len();
    if h == 0
        || features.len() != n * p
        || ys.iter().any(|y| y.len() != n)
        || subset.iter().any(|&j| j >= p)
    {
        return Err(CausalError::Data(format!(
            "joint_cluster_pvalues: {} feature values for n = {n}, p = {p}; {h} targets; subset {subset:?}",
            features.len()
        )));
    }
    let q = subset.len() + 1;
    let x = DMatrix::from_fn(n, q, |i, c| {
        if c == 0 {
            1.0
        } else {
            features[subset[c - 1] * n + i]
        }
    });
    let y = DMatrix::from_fn(n, h, |i, k| ys[k][i]);
    let xtx = x.tr_mul(&x);
    let chol = xtx.cholesky().ok_or_else(|| {
        CausalError::Numerical("joint clustered test: the design is singular".into())
    })?;
    let beta = chol.solve(&x.tr_mul(&y)); // q × h
    let resid = &y - &x * &beta; // n × h
    let inv = chol.inverse();
    // per-cluster influence Ψ_c = (XᵀX)⁻¹ X_cᵀ E_c (q × h); V_j = Σ_c Ψ_c[j,:]ᵀ Ψ_c[j,:]
    let mut v: Vec<DMatrix<f64>> = vec![DMatrix::zeros(h, h); q];
    let mut groups = 0usize;
    let mut start = 0;
    while start < n {
        let mut end = start + 1;
        while end < n && episodes[end] == episodes[start] {
            end += 1;
        }
        groups += 1;
        let s = x
            .rows(start, end - start)
            .tr_mul(&resid.rows(start, end - start));
        let psi = &inv * s;
        for (j, vj) in v.iter_mut().enumerate() {
            let row = psi.row(j);
            *vj += row.transpose() * row;
        }
        start = end;
    }
    if groups < 2 || n <= q {
        return Err(CausalError::Data(format!(
            "joint clustered test needs >= 2 episodes and n > {q} rows (got {groups} episodes, n = {n})"
        )));
    }
    let g = groups as f64;
    let factor = g / (g - 1.0) * (n as f64 - 1.0) / (n - q) as f64;
    let chi =
        ChiSquared::new(h as f64).map_err(|e| CausalError::Numerical(format!("χ²({h}): {e}")))?;
    (1..q)
        .map(|j| {
            let theta = beta.row(j).transpose();
            let vj = &v[j] * factor;
            let w = vj
                .cholesky()
                .map(|c| theta.dot(&c.solve(&theta)))
                .ok_or_else(|| {
                    CausalError::Numerical(format!(
                        "joint clustered test: singular {h}×{h} covariance for feature {}",
                        subset[j - 1]
                    ))
                })?;
            Ok(chi.sf(w.max(0.0)))
        })
        .collect()
}

/// Discounted return-to-go per row: `rtg[row] = Σ_{k≥0} γ^k rewards[row + 1 + k]` over the
/// later rows of the same episode (so the row whose time-0 reward is r_t gets R_{t+1}); the
/// last row of an episode gets 0 (truncation).
///
/// Rows of an episode must be contiguous and in time order.
///
/// # Errors
/// [`CausalError::InvalidParam`] (`gamma`) unless 0 ≤ γ ≤ 1; [`CausalError::Data`] on length
/// mismatch, non-finite rewards, or an episode whose rows are not contiguous.
///
/// ```
/// use adacred_causal::returns_to_go;
/// let r = returns_to_go(&[1.0, 2.0, 3.0, 5.0], &[0, 0, 0, 1], 0.5).unwrap();
/// assert_eq!(r, vec![2.0 + 0.5 * 3.0, 3.0, 0.0, 0.0]);
/// ```
pub fn returns_to_go(rewards: &[f64], episodes: &[u32], gamma: f64) -> Result<Vec<f64>> {
    if !(0.0..=1.0).contains(&gamma) {
        return Err(CausalError::InvalidParam {
            name: "gamma",
            value: gamma.to_string(),
            allowed: "0 <= gamma <= 1".into(),
        });
    }
    let n = rewards.len();
    if episodes.len() != n {
        return Err(CausalError::Data(format!(
            "{} rewards but {} episode ids",
            n,
            episodes.len()
        )));
    }
    if let Some(r) = rewards.iter().position(|v| !v.is_finite()) {
        return Err(CausalError::Data(format!("reward row {r} is not finite")));
    }
    let mut ended = std::collections::HashSet::new();
    for r in 1..n {
        if episodes[r] != episodes[r - 1] {
            ended.insert(episodes[r - 1]);
            if ended.contains(&episodes[r]) {
                return Err(CausalError::Data(format!(
                    "episode {} is not contiguous (reappears at row {r})",
                    episodes[r]
                )));
            }
        }
    }
    let mut out = vec![0.0; n];
    for r in (0..n.saturating_sub(1)).rev() {
        if episodes[r + 1] == episodes[r] {
            out[r] = rewards[r + 1] + gamma * out[r + 1];
        }
    }
    Ok(out)
}

fn spectral_radius(a: &DMatrix<f64>) -> f64 {
    a.complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// Population coefficients of the return-to-go regression in the linear-Gaussian model
/// g_t = A g_{t−1} + (zero-mean exogenous terms), r_t = w_grᵀ g_{t−1} + noise, no r→g edges:
///
/// ```text
/// E[R_{t+1} | g_t] = Σ_{k≥0} γ^k w_grᵀ A^k g_t = w_grᵀ (I − γA)⁻¹ g_t,
/// ```
///
/// returned as the d-vector (I − γA)⁻ᵀ w_gr (the coefficient of r_t is 0). Entry j is nonzero
/// only if g_j has a directed path to r, so the support is g^min up to exact cancellation.
///
/// # Errors
/// [`CausalError::InvalidParam`] if A is not d × d with d = len(w_gr), γ ∉ [0, 1], or
/// γ·ρ(A) ≥ 1 (the series diverges; ρ = spectral radius); [`CausalError::Numerical`] if
/// I − γA is singular.
///
/// ```
/// use nalgebra::{DMatrix, DVector};
/// use adacred_causal::population_rtg_coefficients;
/// // g1 -> g0 -> r, g2 autonomous: the coefficient of g2 is exactly 0
/// let a = DMatrix::from_row_slice(3, 3, &[0.5, 0.4, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.9]);
/// let w = DVector::from_vec(vec![1.0, 0.0, 0.0]);
/// let c = population_rtg_coefficients(&a, &w, 0.9).unwrap();
/// assert!((c[0] - 1.0 / 0.55).abs() < 1e-12 && c[1] > 0.0 && c[2] == 0.0);
/// ```
pub fn population_rtg_coefficients(
    a: &DMatrix<f64>,
    w_gr: &DVector<f64>,
    gamma: f64,
) -> Result<DVector<f64>> {
    let d = check_transition(a, w_gr)?;
    check_gamma(a, gamma)?;
    let m = DMatrix::identity(d, d) - a * gamma;
    m.transpose()
        .lu()
        .solve(w_gr)
        .ok_or_else(|| CausalError::Numerical("I − γA is singular".into()))
}

/// d = len(w_gr), after checking that A is d × d.
fn check_transition(a: &DMatrix<f64>, w_gr: &DVector<f64>) -> Result<usize> {
    let d = w_gr.len();
    if a.nrows() != d || a.ncols() != d {
        return Err(CausalError::InvalidParam {
            name: "A",
            value: format!("{}×{}", a.nrows(), a.ncols()),
            allowed: format!("{d}×{d} (d = len(w_gr))"),
        });
    }
    Ok(d)
}

fn check_gamma(a: &DMatrix<f64>, gamma: f64) -> Result<()> {
    if !(0.0..=1.0).contains(&gamma) {
        return Err(CausalError::InvalidParam {
            name: "gamma",
            value: gamma.to_string(),
            allowed: "0 <= gamma <= 1".into(),
        });
    }
    let rho = spectral_radius(a);
    if gamma * rho >= 1.0 {
        return Err(CausalError::InvalidParam {
            name: "gamma",
            value: gamma.to_string(),
            allowed: format!("gamma · spectral radius < 1 (spectral radius = {rho})"),
        });
    }
    Ok(())
}

/// The same with reward feedback r_{t−1} → g_t (weights `w_rg`): on the augmented state
/// z_t = (g_t, r_t), z_{t+1} = M z_t + noise with M = [[A, w_rg], [w_grᵀ, 0]], and
/// E[R_{t+1} | z_t] = e_rᵀ M (I − γM)⁻¹ z_t. Returns (coefficients of g_t, coefficient of r_t).
/// With `w_rg = 0` it equals [`population_rtg_coefficients`] and a zero r_t coefficient.
///
/// # Errors
/// As [`population_rtg_coefficients`], with the spectral condition on M.
pub fn population_rtg_coefficients_feedback(
    a: &DMatrix<f64>,
    w_gr: &DVector<f64>,
    w_rg: &DVector<f64>,
    gamma: f64,
) -> Result<(DVector<f64>, f64)> {
    let d = w_gr.len();
    if a.nrows() != d || a.ncols() != d || w_rg.len() != d {
        return Err(CausalError::InvalidParam {
            name: "A / w_rg",
            value: format!("A {}×{}, w_rg {}", a.nrows(), a.ncols(), w_rg.len()),
            allowed: format!("A {d}×{d} and w_rg of length {d} (d = len(w_gr))"),
        });
    }
    let mut m = DMatrix::zeros(d + 1, d + 1);
    m.view_mut((0, 0), (d, d)).copy_from(a);
    for i in 0..d {
        m[(i, d)] = w_rg[i];
        m[(d, i)] = w_gr[i];
    }
    check_gamma(&m, gamma)?;
    // row vector e_rᵀ M (I − γM)⁻¹  ⇔  solve (I − γM)ᵀ x = Mᵀ e_r
    let rhs = m.row(d).transpose();
    let lhs = (DMatrix::identity(d + 1, d + 1) - &m * gamma).transpose();
    let x = lhs
        .lu()
        .solve(&rhs)
        .ok_or_else(|| CausalError::Numerical("I − γM is singular".into()))?;
    Ok((x.rows(0, d).into_owned(), x[d]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feedback_form_reduces_to_plain_form() {
        let a = DMatrix::from_row_slice(2, 2, &[0.5, 0.3, 0.0, 0.6]);
        let w = DVector::from_vec(vec![1.0, 0.2]);
        let plain = population_rtg_coefficients(&a, &w, 0.8).unwrap();
        let (g, r) = population_rtg_coefficients_feedback(&a, &w, &DVector::zeros(2), 0.8).unwrap();
        assert!((&plain - g).norm() < 1e-12 && r.abs() < 1e-15);
        // series check: Σ γ^k wᵀ A^k
        let mut s = DVector::zeros(2);
        let mut ak = DMatrix::identity(2, 2);
        for k in 0..400 {
            s += (ak.transpose() * &w) * 0.8f64.powi(k);
            ak = &ak * &a;
        }
        assert!((s - plain).norm() < 1e-10);
    }

    /// 40 episodes × 50 rows: y = 0.5·x + AR(1) noise within an episode (ρ = 0.8), z
    /// independent of y. Returns (features [x | z] column-major, y, episode ids).
    fn clustered_data(seed: u64) -> (Vec<f64>, Vec<f64>, Vec<u32>) {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(seed);
        let (mut x, mut z, mut y, mut ep) = (vec![], vec![], vec![], vec![]);
        for e in 0..40u32 {
            let mut u = 0.0;
            for _ in 0..50 {
                let xi: f64 = StandardNormal.sample(&mut rng);
                let zi: f64 = StandardNormal.sample(&mut rng);
                let ei: f64 = StandardNormal.sample(&mut rng);
                u = 0.8 * u + ei;
                x.push(xi);
                z.push(zi);
                y.push(0.5 * xi + u);
                ep.push(e);
            }
        }
        x.extend(z);
        (x, y, ep)
    }

    #[test]
    fn clustered_tests_find_the_signal_and_spare_the_null() {
        // x's coefficient 0.5 has SE ≈ sd(u)/sqrt(n) ≈ 1.67/44.7 ≈ 0.037 (x is iid, so the
        // AR noise does not inflate it): z ≈ 13, p < 1e-20. z is null: with the fixed seed its
        // p-value is one draw of a (nearly) uniform variable; it must not be below 1e-3.
        let (f, y, ep) = clustered_data(5);
        let p = cluster_robust_pvalues(&f, 2, &y, &ep, &[0, 1]).unwrap();
        assert!(p[0] < 1e-20, "{p:?}");
        assert!(p[1] > 1e-3, "{p:?}");
        // the joint test over two targets (y, and the next row's y: x has no effect there)
        // still finds x and spares z
        let n = y.len();
        let y2: Vec<f64> = (0..n).map(|i| y[(i + 1) % n]).collect();
        let pj = joint_cluster_pvalues(&f, 2, &[y.clone(), y2.clone()], &ep, &[0, 1]).unwrap();
        assert!(pj[0] < 1e-20 && pj[1] > 1e-3, "{pj:?}");
        // perfectly collinear targets make the stacked covariance singular: a typed error
        let y3: Vec<f64> = y.iter().map(|v| v * 0.5).collect();
        assert!(joint_cluster_pvalues(&f, 2, &[y.clone(), y3], &ep, &[0, 1]).is_err());
        // mismatched lengths and bad indices are typed errors
        assert!(cluster_robust_pvalues(&f, 2, &y[..10], &ep, &[0]).is_err());
        assert!(cluster_robust_pvalues(&f, 2, &y, &ep, &[2]).is_err());
        assert!(joint_cluster_pvalues(&f, 2, &[], &ep, &[0]).is_err());
        // a single episode cannot be clustered
        let one = vec![0u32; ep.len()];
        assert!(cluster_robust_pvalues(&f, 2, &y, &one, &[0]).is_err());
    }

    #[test]
    fn rejects_divergent_series_and_bad_shapes() {
        let a = DMatrix::from_row_slice(1, 1, &[1.2]);
        let w = DVector::from_vec(vec![1.0]);
        let e = population_rtg_coefficients(&a, &w, 0.9).unwrap_err();
        assert!(e.to_string().contains("spectral radius"), "{e}");
        assert!(population_rtg_coefficients(&a, &DVector::zeros(2), 0.5).is_err());
        assert!(returns_to_go(&[1.0, 2.0, 3.0], &[0, 1, 0], 0.9).is_err());
        assert!(returns_to_go(&[1.0], &[0], 1.5).is_err());
    }
}
