//! The discrete Lyapunov equation Σ = A Σ Aᵀ + Q by the doubling algorithm.
//!
//! Σ = Σ_{k≥0} A^k Q (A^k)ᵀ; doubling (Smith 1968; Anderson & Moore, *Optimal Filtering* §6.2)
//! computes X_{j+1} = X_j + A_j X_j A_jᵀ, A_{j+1} = A_j², so X_j holds the first 2^j terms and
//! converges quadratically when the spectral radius ρ(A) < 1. The residual
//! ‖Σ − AΣAᵀ − Q‖_F / ‖Σ‖_F is checked after convergence.

use nalgebra::{DMatrix, Schur};

use crate::error::{CausalError, Result};

/// Maximum doubling steps (2^80 series terms: enough for any ρ(A) < 1 − 1e-20).
const MAX_DOUBLINGS: usize = 80;

/// Relative residual the solution must reach.
pub const LYAPUNOV_RESIDUAL_TOL: f64 = 1e-10;

/// Spectral radius max |λ_i(A)| from the real Schur form.
///
/// # Errors
/// `InvalidParam` if `a` is not square or not finite; `Numerical` if the Schur iteration does
/// not converge.
///
/// ```
/// use nalgebra::DMatrix;
/// use adacred_causal::population::spectral_radius;
/// // rotation by 90° scaled by 0.5: eigenvalues ±0.5i.
/// let a = DMatrix::from_row_slice(2, 2, &[0.0, -0.5, 0.5, 0.0]);
/// assert!((spectral_radius(&a).unwrap() - 0.5).abs() < 1e-12);
/// ```
pub fn spectral_radius(a: &DMatrix<f64>) -> Result<f64> {
    check_square("A", a)?;
    if a.nrows() == 0 {
        return Ok(0.0);
    }
    // The Schur iteration can stall on defective matrices (e.g. a nilpotent block); then fall
    // back to Gelfand's formula ρ(A) = lim ‖A^k‖^{1/k}, with k = 2^j by repeated squaring
    // (normalized each step; exact 0 for nilpotent A).
    match Schur::try_new(a.clone(), f64::EPSILON, 10_000) {
        Some(schur) => Ok(schur
            .complex_eigenvalues()
            .iter()
            .map(|c| c.norm())
            .fold(0.0, f64::max)),
        None => Ok(gelfand_radius(a)),
    }
}

/// ρ(A) by Gelfand's formula over k = 2^j, j ≤ 60; relative error ~ log(cond)/2^60.
fn gelfand_radius(a: &DMatrix<f64>) -> f64 {
    let mut b = a.clone();
    let mut log_scale = 0.0f64; // log of the factor divided out of b, per unit exponent
    let mut k = 1.0f64;
    for _ in 0..60 {
        let nrm = b.norm();
        if nrm == 0.0 {
            return 0.0;
        }
        b /= nrm;
        log_scale += nrm.ln() / k;
        b = &b * &b;
        k *= 2.0;
    }
    let nrm = b.norm();
    if nrm == 0.0 {
        0.0
    } else {
        (log_scale + nrm.ln() / k).exp()
    }
}

fn check_square(name: &'static str, a: &DMatrix<f64>) -> Result<()> {
    if a.nrows() != a.ncols() {
        return Err(CausalError::InvalidParam {
            name,
            value: format!("{} × {}", a.nrows(), a.ncols()),
            allowed: "a square matrix".into(),
        });
    }
    if let Some(v) = a.iter().find(|v| !v.is_finite()) {
        return Err(CausalError::InvalidParam {
            name,
            value: format!("entry {v}"),
            allowed: "finite entries".into(),
        });
    }
    Ok(())
}

/// Solves Σ = A Σ Aᵀ + Q for the stationary covariance of s_t = A s_{t-1} + e_t, Cov(e) = Q.
///
/// # Errors
/// `InvalidParam` if the shapes disagree, an entry is not finite, Q is not symmetric, or
/// ρ(A) ≥ 1 (no stationary covariance; the message gives ρ(A)); `Numerical` if doubling does
/// not converge or the residual exceeds [`LYAPUNOV_RESIDUAL_TOL`] (both give the residual).
///
/// # Complexity
/// O(p³ log(1 / (1 − ρ(A)))).
///
/// ```
/// use nalgebra::DMatrix;
/// use adacred_causal::population::solve_discrete_lyapunov;
/// // AR(1) x_t = 0.5 x_{t-1} + e, Var(e) = 1: Var(x) = 1 / (1 − 0.25).
/// let s = solve_discrete_lyapunov(&DMatrix::from_element(1, 1, 0.5),
///                                 &DMatrix::from_element(1, 1, 1.0)).unwrap();
/// assert!((s[(0, 0)] - 4.0 / 3.0).abs() < 1e-14);
/// ```
pub fn solve_discrete_lyapunov(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    check_square("A", a)?;
    check_square("Q", q)?;
    if a.nrows() != q.nrows() {
        return Err(CausalError::InvalidParam {
            name: "Q",
            value: format!("{} × {}", q.nrows(), q.ncols()),
            allowed: format!("{0} × {0} (the size of A)", a.nrows()),
        });
    }
    if (q - q.transpose()).amax() > 1e-12 * (1.0 + q.amax()) {
        return Err(CausalError::InvalidParam {
            name: "Q",
            value: "an asymmetric matrix".into(),
            allowed: "a symmetric matrix".into(),
        });
    }
    let rho = spectral_radius(a)?;
    if rho >= 1.0 {
        return Err(CausalError::InvalidParam {
            name: "spectral radius of A",
            value: format!("{rho:.6}"),
            allowed: "< 1 (stable dynamics; otherwise no stationary covariance exists)".into(),
        });
    }
    let mut x = q.clone();
    let mut ak = a.clone();
    let mut converged = false;
    for _ in 0..MAX_DOUBLINGS {
        let inc = &ak * &x * ak.transpose();
        let (inc_norm, x_norm) = (inc.norm(), x.norm());
        x += inc;
        if inc_norm <= f64::EPSILON * x_norm {
            converged = true;
            break;
        }
        ak = &ak * &ak;
        if !ak.iter().all(|v| v.is_finite()) {
            break;
        }
    }
    let x = 0.5 * (&x + x.transpose());
    let residual = (&x - a * &x * a.transpose() - q).norm() / x.norm().max(f64::MIN_POSITIVE);
    if !converged || residual.is_nan() || residual > LYAPUNOV_RESIDUAL_TOL {
        return Err(CausalError::Numerical(format!(
            "discrete Lyapunov equation: doubling {} (relative residual {residual:.1e}, \
             spectral radius {rho:.6})",
            if converged {
                "converged with a large residual"
            } else {
                "did not converge"
            }
        )));
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nilpotent_matrices_have_radius_zero() {
        // g_to_g [[0,0],[-0.9,0]] with g_to_r [0, 0.9]: the augmented A is nilpotent; the
        // Schur iteration stalls at machine-epsilon tolerance on it.
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 0.0, 0.0, -0.9, 0.0, 0.0, 0.0, 0.9, 0.0]);
        assert!(spectral_radius(&a).unwrap() < 1e-6);
        let q = DMatrix::identity(3, 3);
        let s = solve_discrete_lyapunov(&a, &q).unwrap();
        assert!((&a * &s * a.transpose() + &q - &s).amax() < 1e-10);
    }

    #[test]
    fn matches_vectorized_solution() {
        // vec(Σ) = (I − A⊗A)⁻¹ vec(Q) on a 3×3 example with a complex pair.
        let a = DMatrix::from_row_slice(3, 3, &[0.5, -0.4, 0.1, 0.4, 0.5, 0.0, 0.2, 0.0, -0.7]);
        let q = DMatrix::from_row_slice(3, 3, &[1.0, 0.2, 0.0, 0.2, 2.0, 0.1, 0.0, 0.1, 0.5]);
        let s = solve_discrete_lyapunov(&a, &q).unwrap();
        let kron = a.kronecker(&a);
        let lhs = DMatrix::<f64>::identity(9, 9) - kron;
        let v = lhs
            .lu()
            .solve(&DMatrix::from_column_slice(9, 1, q.as_slice()))
            .unwrap();
        for (x, y) in s.iter().zip(v.iter()) {
            assert!((x - y).abs() < 1e-12, "{x} vs {y}");
        }
    }

    #[test]
    fn unstable_and_bad_shapes_are_errors() {
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.5]);
        let q = DMatrix::<f64>::identity(2, 2);
        let e = solve_discrete_lyapunov(&a, &q).unwrap_err();
        assert!(e.to_string().contains("spectral radius"), "{e}");
        let a3 = DMatrix::<f64>::identity(3, 3) * 0.5;
        assert!(solve_discrete_lyapunov(&a3, &q).is_err());
        assert!(solve_discrete_lyapunov(&DMatrix::zeros(2, 3), &q).is_err());
        let mut qa = q.clone();
        qa[(0, 1)] = 0.5;
        assert!(solve_discrete_lyapunov(&(a3.clone() * 0.0), &DMatrix::identity(3, 3)).is_ok());
        assert!(solve_discrete_lyapunov(&(q.clone() * 0.3), &qa).is_err());
        // Near the stability boundary doubling still converges.
        let s = solve_discrete_lyapunov(
            &DMatrix::from_element(1, 1, 0.9999),
            &DMatrix::from_element(1, 1, 1.0),
        )
        .unwrap();
        assert!((s[(0, 0)] * (1.0 - 0.9999f64.powi(2)) - 1.0).abs() < 1e-8);
    }
}
