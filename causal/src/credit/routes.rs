//! The structural and direct credit routes, the discounted return-to-go they regress on, and
//! [`SetMetrics`] (paper §3.1, Theorem 1 corrected in docs/THEORY.md).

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

/// The structural credit mask: g^min of the (learned) masks (docs/THEORY.md).
pub fn structural_credit(masks: &Masks) -> Vec<usize> {
    g_min(masks)
}

/// The direct credit route's result (serialized without the full Lasso fit).
#[derive(Debug, Clone, Serialize)]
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
    #[serde(skip)]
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
    let mut x: Vec<&[f64]> = Vec::new();
    for i in 0..data.d() {
        if let Ok(c) = data.column(Var::g(i, 0)) {
            tags.push(Var::g(i, 0));
            x.push(c);
        }
    }
    if let Ok(c) = data.column(Var::r(0)) {
        tags.push(Var::r(0));
        x.push(c);
    }
    direct_credit_slices(x, &tags, data.episodes(), rtg, data.d(), params)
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
    if features.len() != n * tags.len() {
        return Err(CausalError::Data(format!(
            "features have {} values, expected n × tags = {n} × {}",
            features.len(),
            tags.len()
        )));
    }
    let cols: Vec<&[f64]> = if n == 0 {
        vec![&[][..]; tags.len()]
    } else {
        features.chunks(n).collect()
    };
    direct_credit_slices(cols, tags, episodes, rtg, d, params)
}

/// [`direct_credit_columns`] with one slice per feature column (nothing is copied).
fn direct_credit_slices(
    cols: Vec<&[f64]>,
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
    let design = Design::from_column_slices(
        feats,
        cols,
        vec!["R@1".to_string()],
        vec![rtg],
        episodes.to_vec(),
    )?;
    let fit = LassoLearner::new(params.clone())
        .fit_design(&design)?
        .pop()
        .ok_or_else(|| CausalError::Numerical("no fit returned for the return-to-go".into()))?;
    Ok(direct_from_fit(fit, tags, d))
}

/// The credit mask of one fitted regression on (g_t, r_t) features named by `tags`: the
/// selected latents, their coefficients and scores, the coefficient of r_t.
pub(crate) fn direct_from_fit(mut fit: TargetFit, tags: &[Var], d: usize) -> DirectCredit {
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
    DirectCredit {
        latents,
        reward,
        coef_g,
        coef_r,
        intercept: fit.intercept,
        lambda: fit.lambda,
        score_g,
        fit,
        warnings,
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn returns_to_go_rejects_bad_input() {
        assert!(returns_to_go(&[1.0, 2.0, 3.0], &[0, 1, 0], 0.9).is_err());
        assert!(returns_to_go(&[1.0], &[0], 1.5).is_err());
        assert!(returns_to_go(&[1.0, f64::NAN], &[0, 0], 0.5).is_err());
        assert!(returns_to_go(&[1.0, 2.0], &[0], 0.5).is_err());
    }
}
