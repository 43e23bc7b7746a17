//! Small dense linear-algebra helpers: spectral radius (dense, and by strongly connected
//! components for large sparse matrices), the discrete Lyapunov equation, and a PSD square
//! root for drawing correlated Gaussians.

use nalgebra::{DMatrix, SymmetricEigen};

use crate::error::{Result, SynthError};

/// Spectral radius max |λ| of a square matrix: the one implementation,
/// [`adacred_causal::population::spectral_radius`] (real Schur form, Gelfand fallback).
pub use adacred_causal::population::spectral_radius;

pub use crate::radius::{DENSE_SCHUR_MAX, component_spectral_radius};

/// Solves the discrete Lyapunov equation Σ = A Σ Aᵀ + Q for stable A (doubling / Smith 1968;
/// delegates to [`adacred_causal::population::solve_discrete_lyapunov`], which checks the
/// residual).
///
/// # Errors
/// [`SynthError::Unstable`] if ρ(A) ≥ 1; [`SynthError::Causal`] if the solver fails.
pub fn lyapunov(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let rho = spectral_radius(a)?;
    if rho >= 1.0 {
        return Err(SynthError::Unstable {
            what: "augmented transition matrix A".into(),
            radius: rho,
            hint: "the stationary covariance exists only for stable dynamics".into(),
        });
    }
    Ok(adacred_causal::population::solve_discrete_lyapunov(a, q)?)
}

/// A factor L with L Lᵀ = S for a symmetric positive semidefinite S (eigen-decomposition; tiny
/// negative eigenvalues from rounding are clamped to 0).
pub fn psd_sqrt(s: &DMatrix<f64>) -> DMatrix<f64> {
    let eig = SymmetricEigen::new(s.clone());
    let mut v = eig.eigenvectors;
    for (j, &l) in eig.eigenvalues.iter().enumerate() {
        let f = l.max(0.0).sqrt();
        v.column_mut(j).scale_mut(f);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radius_and_lyapunov_on_known_cases() {
        // rotation by 90° scaled by 0.5: eigenvalues ±0.5i
        let a = DMatrix::from_row_slice(2, 2, &[0.0, -0.5, 0.5, 0.0]);
        assert!((spectral_radius(&a).unwrap() - 0.5).abs() < 1e-12);
        // scalar AR(1): σ² = q / (1 − a²)
        let a1 = DMatrix::from_element(1, 1, 0.6);
        let q1 = DMatrix::from_element(1, 1, 2.0);
        let s = lyapunov(&a1, &q1).unwrap();
        assert!((s[(0, 0)] - 2.0 / (1.0 - 0.36)).abs() < 1e-12);
        // general: residual of the equation
        let a = DMatrix::from_row_slice(3, 3, &[0.5, 0.2, 0.0, -0.3, 0.4, 0.1, 0.0, 0.6, -0.2]);
        let q = DMatrix::from_row_slice(3, 3, &[1.0, 0.2, 0.0, 0.2, 1.0, 0.0, 0.0, 0.0, 0.5]);
        let s = lyapunov(&a, &q).unwrap();
        let res = (&a * &s * a.transpose() + &q - &s).amax();
        assert!(res < 1e-12, "{res}");
        let l = psd_sqrt(&s);
        assert!((&l * l.transpose() - &s).amax() < 1e-12);
        assert!(lyapunov(&DMatrix::from_element(1, 1, 1.0), &q1).is_err());
    }
}
