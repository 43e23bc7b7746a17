//! λ selection along a path: BIC / EBIC (optionally on OLS refits of the supports), K-fold
//! cross-validation by episode, and the OLS helper shared with the adaptive Lasso and the
//! stability refit.

use nalgebra::DMatrix;

use crate::data::unit_hash;
use crate::error::{CausalError, Result};

/// OLS on the sub-Gram: solves G_SS b = c_S by Cholesky (faer's blocked factorization,
/// sequential: ~10× nalgebra's unblocked one at the |S| ≈ 400 supports of a d = 500 path).
/// `None` if G_SS is not positive definite or the solution is not finite.
pub(crate) fn ols(g: &DMatrix<f64>, c: &[f64], idx: &[usize]) -> Option<Vec<f64>> {
    let mut b: Vec<f64> = idx.iter().map(|&j| c[j]).collect();
    crate::lasso::path::spd_solve_sub(g.as_slice(), g.nrows(), idx, &mut b).then_some(b)
}

/// RSS/n of β on a Gram problem: yy − 2βᵀc + βᵀGβ (≥ 0).
pub(crate) fn rss_over_n(g: &DMatrix<f64>, c: &[f64], yy: f64, beta: &[f64]) -> f64 {
    let nz: Vec<usize> = (0..beta.len()).filter(|&j| beta[j] != 0.0).collect();
    let mut q = 0.0;
    for &a in &nz {
        for &b in &nz {
            q += beta[a] * beta[b] * g[(a, b)];
        }
    }
    let bc: f64 = nz.iter().map(|&j| beta[j] * c[j]).sum();
    (yy - 2.0 * bc + q).max(0.0)
}

/// ln C(p, k).
pub(crate) fn ln_binom(p: usize, k: usize) -> f64 {
    let k = k.min(p);
    (1..=k).map(|i| ((p - k + i) as f64 / i as f64).ln()).sum()
}

/// Information criterion n·ln(RSS/n) + df·ln n + 2γ·ln C(p, df) (γ = 0: BIC; Chen & Chen 2008).
/// RSS/n is floored at 1e-300·yy so an exact fit gives a finite value.
pub(crate) fn information_criterion(
    n: usize,
    rss_n: f64,
    yy: f64,
    df: usize,
    p: usize,
    gamma: f64,
) -> f64 {
    let nf = n as f64;
    nf * rss_n.max(1e-300 * yy.max(f64::MIN_POSITIVE)).ln()
        + df as f64 * nf.ln()
        + 2.0 * gamma * ln_binom(p, df)
}

/// Index of the smallest value (first on ties: the largest λ).
pub(crate) fn argmin(v: &[f64]) -> usize {
    let mut best = 0;
    for (k, &x) in v.iter().enumerate() {
        if x < v[best] {
            best = k;
        }
    }
    best
}

/// One-standard-error rule: the first (largest-λ) index whose error is within one SE of the
/// minimum (Hastie, Tibshirani & Friedman, ESL §7.10).
pub(crate) fn one_se(err: &[f64], se: &[f64]) -> usize {
    let b = argmin(err);
    let bound = err[b] + se[b];
    (0..err.len()).find(|&k| err[k] <= bound).unwrap_or(b)
}

/// Deals `keys` into `n_blocks` balanced blocks: keys sorted by a seeded SplitMix hash, then
/// assigned round-robin. Deterministic in (`seed`, keys). Returns the block of each key.
pub(crate) fn deal(keys: &[u64], n_blocks: usize, seed: u64) -> Vec<usize> {
    let mut order: Vec<usize> = (0..keys.len()).collect();
    order.sort_by(|&a, &b| {
        unit_hash(seed, keys[a])
            .total_cmp(&unit_hash(seed, keys[b]))
            .then(keys[a].cmp(&keys[b]))
    });
    let mut block = vec![0; keys.len()];
    for (pos, &i) in order.iter().enumerate() {
        block[i] = pos % n_blocks;
    }
    block
}

/// Fold (block) of every row when whole episodes are dealt into `k` blocks.
///
/// # Errors
/// [`CausalError::InvalidParam`] naming `field` if there are fewer than `k` distinct episodes.
pub(crate) fn blocks_by_episode(
    episodes: &[u32],
    k: usize,
    seed: u64,
    field: &'static str,
) -> Result<Vec<usize>> {
    let mut ids: Vec<u32> = episodes.to_vec();
    ids.sort_unstable();
    ids.dedup();
    if ids.len() < k {
        return Err(CausalError::InvalidParam {
            name: field,
            value: k.to_string(),
            allowed: format!(
                "at most the number of distinct episodes ({}): folds never split an episode",
                ids.len()
            ),
        });
    }
    let keys: Vec<u64> = ids.iter().map(|&i| i as u64).collect();
    let b = deal(&keys, k, seed);
    Ok(episodes
        .iter()
        .map(|e| b[ids.binary_search(e).expect("id present")])
        .collect())
}

/// Episode-level K-fold assignment used by cross-validation, exposed for inspection and tests:
/// the fold (0..k) of every row. Every episode lies in exactly one fold; the folds hold
/// ⌊E/k⌋ or ⌈E/k⌉ episodes each (E distinct episodes); deterministic in `seed`.
///
/// # Errors
/// [`CausalError::InvalidParam`] (`cv.folds`) if k < 2 or there are fewer than k episodes.
///
/// ```
/// use adacred_causal::lasso::episode_folds;
/// let ep = [0, 0, 1, 1, 2, 2, 3, 3];
/// let f = episode_folds(&ep, 2, 7).unwrap();
/// assert!(f.chunks(2).all(|c| c[0] == c[1])); // an episode stays in one fold
/// assert_eq!(f.iter().filter(|&&x| x == 0).count(), 4);
/// ```
pub fn episode_folds(episodes: &[u32], k: usize, seed: u64) -> Result<Vec<usize>> {
    if k < 2 {
        return Err(CausalError::InvalidParam {
            name: "cv.folds",
            value: k.to_string(),
            allowed: ">= 2".into(),
        });
    }
    blocks_by_episode(episodes, k, seed, "cv.folds")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_binom_matches_direct() {
        assert!((ln_binom(10, 3) - 120f64.ln()).abs() < 1e-12);
        assert_eq!(ln_binom(5, 0), 0.0);
        assert!((ln_binom(5, 5)).abs() < 1e-12);
    }

    #[test]
    fn one_se_picks_sparser_within_se() {
        let err = [5.0, 2.0, 1.1, 1.0, 1.05];
        let se = [0.2; 5];
        assert_eq!(argmin(&err), 3);
        assert_eq!(one_se(&err, &se), 2);
    }

    #[test]
    fn deal_is_balanced_and_seeded() {
        let keys: Vec<u64> = (0..103).collect();
        let b = deal(&keys, 10, 3);
        for k in 0..10 {
            let c = b.iter().filter(|&&x| x == k).count();
            assert!(c == 10 || c == 11);
        }
        assert_eq!(b, deal(&keys, 10, 3));
        assert_ne!(b, deal(&keys, 10, 4));
    }
}
