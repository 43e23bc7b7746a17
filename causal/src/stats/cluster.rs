//! Episode-clustered (cluster-robust, "sandwich") Wald inference for OLS coefficients: single
//! coefficients ([`cluster_robust_pvalues`]) and joint tests over several targets
//! ([`joint_cluster_pvalues`]), Liang & Zeger 1986 with the CR1 small-sample factor.

use nalgebra::{DMatrix, DVector};

use crate::error::{CausalError, Result};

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
    // XᵀX by gemm on a transposed view (nalgebra's `tr_mul` is one dot product per entry, and
    // its small-matrix path mis-indexes strided views: n ≤ 5 or q ≤ 5 take `tr_mul`)
    let xtx = if n <= 5 || q <= 5 {
        x.tr_mul(&x)
    } else {
        nalgebra::DMatrixView::from_slice_with_strides(x.as_slice(), q, n, n, 1) * &x
    };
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
