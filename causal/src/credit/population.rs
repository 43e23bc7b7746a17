//! Population coefficients of the direct credit route's regressions in the linear-Gaussian
//! model: the return-to-go (with and without reward feedback) and the single horizons.

use nalgebra::{DMatrix, DVector};

use crate::error::{CausalError, Result};
use crate::population::spectral_radius;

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
    let rho = spectral_radius(a)?;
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

/// Population coefficients of the horizon-k regressions of
/// [`direct_credit_horizons`](super::direct_credit_horizons): E[r_{t+1+k} | g_t] = w_grᵀ A^k g_t, returned as the columns β_k = (A^k)ᵀ w_gr, k < H (same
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

    #[test]
    fn rejects_divergent_series_and_bad_shapes() {
        let a = DMatrix::from_row_slice(1, 1, &[1.2]);
        let w = DVector::from_vec(vec![1.0]);
        let e = population_rtg_coefficients(&a, &w, 0.9).unwrap_err();
        assert!(e.to_string().contains("spectral radius"), "{e}");
        assert!(population_rtg_coefficients(&a, &DVector::zeros(2), 0.5).is_err());
    }
}
