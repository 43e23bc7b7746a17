//! The multi-horizon direct credit route: one L1 regression per horizon of r_{t+1+k} on
//! (g_t, r_t), screened by episode-clustered (joint) Wald tests with Holm.

use serde::{Deserialize, Serialize};

use nalgebra::DMatrix;

use super::routes::{DirectCredit, SetMetrics, direct_from_fit, returns_to_go};
use crate::data::LaggedData;
use crate::error::{CausalError, Result};
use crate::lasso::Feature;
use crate::lasso::design::{BlockStats, column_stats};
use crate::lasso::{FitContext, LassoLearner, LassoValidParams};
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
/// [`super::direct_credit_columns`] otherwise.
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
    let d = data.d();
    let after = rows_after(episodes);
    // usable rows of horizon k: after[i] ≥ k + 1 (the row t + 1 + k is in the same episode)
    let usable = |k: usize| after.iter().filter(|&&s| s > k).count();
    let fitted = (0..horizons).take_while(|&k| usable(k) >= 2).count();
    let mut warnings: Vec<String> = (fitted..horizons)
        .map(|k| {
            format!(
                "horizon {k}: {} usable rows (episodes too short); skipped",
                usable(k)
            )
        })
        .collect();
    let fits = fit_horizons(&cols, &tags, r0, episodes, &after, fitted, d, params)?;
    let mut per_horizon: Vec<(usize, DirectCredit)> = fits.into_iter().enumerate().collect();
    let mut union = Vec::new();
    let mut tests: Vec<HorizonTest> = Vec::new();
    let mut joint_support = vec![false; tags.len()];
    for (k, fit) in &per_horizon {
        let k = *k;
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
            let rows: Vec<usize> = (0..n).filter(|&i| after[i] > k).collect();
            let x = gather(&cols, &subset, &rows);
            let y: Vec<f64> = rows.iter().map(|&i| r0[i + 1 + k]).collect();
            let ep: Vec<u32> = rows.iter().map(|&i| episodes[i]).collect();
            let all: Vec<usize> = (0..subset.len()).collect();
            let pv = cluster_robust_pvalues(&x, subset.len(), &y, &ep, &all)?;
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
    }
    if let HorizonScreen::JointCluster { .. } = screen {
        // common rows: usable at every fitted horizon (episodes are contiguous)
        let hmax = per_horizon.last().map_or(0, |(k, _)| *k);
        let rows: Vec<usize> = (0..n).filter(|&i| after[i] > hmax).collect();
        let subset: Vec<usize> = (0..tags.len())
            .filter(|&j| joint_support[j] && tags[j].is_latent())
            .collect();
        if !subset.is_empty() && rows.len() > subset.len() + 1 {
            // the refit keeps every latent any horizon selected, plus r_t; only those columns
            // are copied (the test reads nothing else)
            let mut design: Vec<usize> = subset.clone();
            design.push(tags.len() - 1);
            let x = gather(&cols, &design, &rows);
            let ys: Vec<Vec<f64>> = per_horizon
                .iter()
                .map(|(k, _)| rows.iter().map(|&i| r0[i + 1 + k]).collect())
                .collect();
            let ep: Vec<u32> = rows.iter().map(|&i| episodes[i]).collect();
            let all: Vec<usize> = (0..design.len()).collect();
            let pv = joint_cluster_pvalues(&x, design.len(), &ys, &ep, &all)?;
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
    per_horizon.shrink_to_fit();
    warnings.shrink_to_fit();
    Ok(HorizonCredit {
        latents: union,
        per_horizon,
        tests,
        warnings,
    })
}

/// Rows after each row in its episode (episodes contiguous): `after[i]` = #{j > i : same
/// episode}, so row i has a target r_{t+1+k} exactly when k < `after[i]`.
fn rows_after(episodes: &[u32]) -> Vec<usize> {
    let n = episodes.len();
    let mut after = vec![0; n];
    for i in (0..n.saturating_sub(1)).rev() {
        if episodes[i + 1] == episodes[i] {
            after[i] = after[i + 1] + 1;
        }
    }
    after
}

/// Column-major copy of the columns `which` of `cols` at `rows`.
fn gather(cols: &[&[f64]], which: &[usize], rows: &[usize]) -> Vec<f64> {
    let mut x = Vec::with_capacity(rows.len() * which.len());
    for &j in which {
        x.extend(rows.iter().map(|&i| cols[j][i]));
    }
    x
}

/// Per-block statistics of the features (g_t, r_t) over the rows of the current horizon,
/// carried from horizon k + 1 down to k: the rows of horizon k are those of k + 1 plus the rows
/// with exactly k + 1 rows after them, so only those are added.
struct FeatureBlocks {
    /// Block of every row (`usize::MAX`: not a row of the horizon).
    block_of: Vec<usize>,
    n_blocks: usize,
    stats: Vec<BlockStats>,
}

impl FeatureBlocks {
    /// Statistics of `rows` grouped by `block_of`.
    fn of_rows(
        cols: &[&[f64]],
        shift: &[f64],
        n: usize,
        rows: &[usize],
        block_of: &[usize],
        n_blocks: usize,
    ) -> Vec<BlockStats> {
        let mut by_block: Vec<Vec<usize>> = vec![Vec::new(); n_blocks];
        for &i in rows {
            by_block[block_of[i]].push(i);
        }
        by_block
            .iter()
            .map(|r| column_stats(cols, shift, cols.len(), n, Some(r)))
            .collect()
    }
}

/// The Lasso fit of every horizon k < `fitted` (target r_{t+1+k} on the rows with
/// `after[i] > k`), from one pass over the data for the feature Gram.
///
/// The features and the centering shift are the same at every horizon, and the rows of
/// horizon k are those of horizon k + 1 plus the rows with exactly k + 1 rows after them
/// (nested sets). So the horizons are processed from the last down, and each block's
/// feature cross products are updated by the added rows only: O(n p²) in all instead of
/// O(n p²) per horizon. A horizon's target cross products Xᵀy are O(n p). The block plan (CV
/// folds, stability blocks) is recomputed per horizon from the episodes of its rows exactly as
/// [`LassoLearner::fit_design`] would; when it differs from the previous horizon's on a common
/// row (episodes of different lengths drop out, which re-deals the folds), the block statistics
/// are rebuilt from the horizon's rows. Each fit is then the selection rule on moments
/// (λ path with warm starts along λ, coordinate descent in covariance form, Friedman, Hastie &
/// Tibshirani 2010), as `fit_design` on a copy of the horizon's rows would compute it.
#[allow(clippy::too_many_arguments)]
fn fit_horizons(
    cols: &[&[f64]],
    tags: &[Var],
    r0: &[f64],
    episodes: &[u32],
    after: &[usize],
    fitted: usize,
    d: usize,
    params: &LassoValidParams,
) -> Result<Vec<DirectCredit>> {
    let n = episodes.len();
    let p = cols.len();
    let learner = LassoLearner::new(params.clone());
    // centering shift as `Design` takes it: the mean of the first ≤ 4096 rows; the targets
    // (the reward at later times) share the reward column's shift
    let k0 = n.min(4096);
    let mut shift: Vec<f64> = cols
        .iter()
        .map(|c| c[..k0].iter().sum::<f64>() / k0 as f64)
        .collect();
    let ty = shift[p - 1];
    shift.push(ty);
    let features: Vec<Feature> = tags
        .iter()
        .map(|&var| Feature { var, level: None })
        .collect();
    let targets = vec!["R@1".to_string()];
    let ctx = FitContext {
        features: &features,
        targets: &targets,
        shift: &shift,
    };
    let mut out: Vec<Option<DirectCredit>> = (0..fitted).map(|_| None).collect();
    let mut acc: Option<FeatureBlocks> = None;
    for k in (0..fitted).rev() {
        let rows: Vec<usize> = (0..n).filter(|&i| after[i] > k).collect();
        let ep: Vec<u32> = rows.iter().map(|&i| episodes[i]).collect();
        let plan = learner.block_plan(&ep)?;
        let mut block_of = vec![usize::MAX; n];
        for (pos, &i) in rows.iter().enumerate() {
            block_of[i] = plan.row_block[pos];
        }
        let fb = match acc.take() {
            Some(mut a)
                if a.n_blocks == plan.n_blocks
                    && a.block_of
                        .iter()
                        .zip(&block_of)
                        .all(|(&o, &b)| o == usize::MAX || o == b) =>
            {
                let added: Vec<usize> = (0..n).filter(|&i| after[i] == k + 1).collect();
                let more =
                    FeatureBlocks::of_rows(cols, &shift[..p], n, &added, &block_of, plan.n_blocks);
                for (s, m) in a.stats.iter_mut().zip(more) {
                    s.n += m.n;
                    for (x, y) in s.sum.iter_mut().zip(&m.sum) {
                        *x += y;
                    }
                    s.cross += &m.cross;
                }
                a.block_of = block_of;
                a
            }
            _ => FeatureBlocks {
                stats: FeatureBlocks::of_rows(
                    cols,
                    &shift[..p],
                    n,
                    &rows,
                    &block_of,
                    plan.n_blocks,
                ),
                block_of,
                n_blocks: plan.n_blocks,
            },
        };
        let stats = with_target(cols, &shift, r0, k, &rows, &plan.row_block, &fb.stats);
        let prep = learner.prepared_from_blocks(&shift, &stats, &plan);
        let mut fit = learner.fit_target(&ctx, &prep, 0)?;
        let common = learner.collinearity_warnings(&features, &prep.full)?;
        fit.warnings.splice(0..0, common);
        out[k] = Some(direct_from_fit(fit, tags, d));
        acc = Some(fb);
    }
    Ok(out.into_iter().flatten().collect())
}

/// Block statistics over the features and the target y_i = r0[i + 1 + k] (shifted by the last
/// entry of `shift`): the feature part is `feat`, the target sums and cross products are one
/// O(rows · p) pass.
fn with_target(
    cols: &[&[f64]],
    shift: &[f64],
    r0: &[f64],
    k: usize,
    rows: &[usize],
    row_block: &[usize],
    feat: &[BlockStats],
) -> Vec<BlockStats> {
    use rayon::prelude::*;
    let p = cols.len();
    let nb = feat.len();
    let ty = shift[p];
    // rows grouped by block (each group in row order): independent running sums per block
    let mut by_block: Vec<Vec<usize>> = vec![Vec::new(); nb];
    for (pos, &i) in rows.iter().enumerate() {
        by_block[row_block[pos]].push(i);
    }
    let y: Vec<Vec<f64>> = by_block
        .iter()
        .map(|r| r.iter().map(|&i| r0[i + 1 + k] - ty).collect())
        .collect();
    let sy: Vec<f64> = y.iter().map(|v| v.iter().sum()).collect();
    let syy: Vec<f64> = y.iter().map(|v| v.iter().map(|a| a * a).sum()).collect();
    // xy[j][b] = Σ_{rows of block b} (x_j − shift_j)·(y − shift_y), each block in row order
    let xy: Vec<Vec<f64>> = (0..p)
        .into_par_iter()
        .map(|j| {
            let (c, mu) = (cols[j], shift[j]);
            by_block
                .iter()
                .zip(&y)
                .map(|(r, yb)| r.iter().zip(yb).map(|(&i, v)| (c[i] - mu) * v).sum())
                .collect()
        })
        .collect();
    feat.iter()
        .enumerate()
        .map(|(b, f)| {
            let mut cross = DMatrix::zeros(p + 1, p + 1);
            cross.view_mut((0, 0), (p, p)).copy_from(&f.cross);
            for j in 0..p {
                cross[(j, p)] = xy[j][b];
                cross[(p, j)] = xy[j][b];
            }
            cross[(p, p)] = syy[b];
            let mut sum = f.sum.clone();
            sum.push(sy[b]);
            BlockStats { n: f.n, sum, cross }
        })
        .collect()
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

/// The horizon bound of the multi-horizon route read off learned masks: H = min(d, L̂ + 2),
/// where L̂ is the longest shortest directed g→g path from a latent of g^min(`masks`) to a
/// latent with a g→r edge (L̂ = 0 when every latent of g^min is a reward parent, or when
/// g^min is empty).
///
/// Why it suffices (Theorem 1 / docs/THEORY.md, the linear-Gaussian DBN g_{t+1} = A g_t + …,
/// r_{t+1} = w_grᵀ g_t + …): the horizon-k coefficient of g_{i,t} on r_{t+1+k} is
/// β_{k,i} = ((Aᵀ)^k w_gr)_i, which is nonzero only if some walk of exactly k g→g edges leads
/// from i to a reward parent; so a latent first enters at k = L_i, its shortest path length,
/// and β_{L_i,i} ≠ 0 generically. Every latent of g^min therefore has signal at some horizon
/// k ≤ L* = max_i L_i, and no horizon beyond L* can add a latent outside what horizons
/// 0..=L* already reach: H = L* + 1 horizons recover ∪_k supp β_k. The bound uses the learned
/// masks' L̂ in place of the unknown L*, plus one horizon (k = L̂ + 1) of margin, where a
/// latent one missed edge beyond the learned structure would first appear. It never reads the
/// truth. It also keeps the common rows of the joint test (usable at every fitted horizon)
/// many: with H = d, horizons past the episode length leave almost none.
///
/// ```
/// use adacred_causal::Masks;
/// use adacred_causal::credit::horizon_bound;
/// // g2 → g1 → g0 → r: L̂ = 2, so H = 4 (capped by d = 6)
/// let mut m = Masks::empty(6, 0).unwrap();
/// m.set_g_to_r(0, true).unwrap();
/// m.set_g_to_g(0, 1, true).unwrap();
/// m.set_g_to_g(1, 2, true).unwrap();
/// assert_eq!(horizon_bound(&m), 4);
/// assert_eq!(horizon_bound(&Masks::empty(6, 0).unwrap()), 2);
/// ```
pub fn horizon_bound(masks: &Masks) -> usize {
    let d = masks.d();
    // breadth-first from the reward parents backwards along g→g edges (child l, parent j)
    let mut dist = vec![usize::MAX; d];
    let mut queue: std::collections::VecDeque<usize> =
        (0..d).filter(|&i| masks.g_to_r(i)).collect();
    for &i in &queue {
        dist[i] = 0;
    }
    while let Some(l) = queue.pop_front() {
        for j in 0..d {
            if masks.g_to_g(l, j) && dist[j] == usize::MAX {
                dist[j] = dist[l] + 1;
                queue.push_back(j);
            }
        }
    }
    let longest = dist.iter().filter(|&&x| x != usize::MAX).max().copied();
    (longest.unwrap_or(0) + 2).min(default_horizons(d))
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
