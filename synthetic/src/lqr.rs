//! The discounted linear-quadratic regulator: the discrete algebraic Riccati equation (DARE).
//!
//! Model g_{t+1} = A g_t + B a_t + ε, stage cost g_tᵀ Q g_t + a_tᵀ R a_t, discount γ.
//! With Ã = √γ A, B̃ = √γ B the value matrix P solves
//! P = Q + ÃᵀPÃ − ÃᵀPB̃ (R + B̃ᵀPB̃)⁻¹ B̃ᵀPÃ, and the optimal policy is a = −K g with
//! K = (R + B̃ᵀPB̃)⁻¹ B̃ᵀPÃ (Bertsekas, *Dynamic Programming and Optimal Control* I, §4.1).
//! Solved by the structure-preserving doubling algorithm (Chu, Fan, Lin & Wang 2004,
//! "Structure-preserving algorithms for periodic discrete-time algebraic Riccati equations"),
//! then polished by fixed-point Riccati steps until the residual is < 1e-9.

use nalgebra::DMatrix;

use crate::error::{Result, SynthError};
use crate::linalg::spectral_radius;

/// Required DARE residual: max |P − Ric(P)| / max(1, max |P|) < this.
pub const RICCATI_TOLERANCE: f64 = 1e-9;

/// A solved LQR problem.
#[derive(Debug, Clone, PartialEq)]
pub struct LqrSolution {
    /// K (m × d): the optimal policy is a = −K g.
    pub gain: DMatrix<f64>,
    /// The value matrix P (d × d, symmetric PSD): optimal cost-to-go gᵀPg (+ constant).
    pub p: DMatrix<f64>,
    /// Final relative residual of the Riccati equation.
    pub residual: f64,
    /// Doubling iterations used.
    pub iterations: usize,
    /// Spectral radius of the undiscounted closed loop A − BK.
    pub closed_loop_radius: f64,
}

fn inverse(m: DMatrix<f64>, what: &str) -> Result<DMatrix<f64>> {
    m.try_inverse()
        .ok_or_else(|| SynthError::Riccati(format!("{what} is singular")))
}

/// The right-hand side of the Riccati equation and the gain at P.
fn riccati_map(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    let btp = b.transpose() * p;
    let s = r + &btp * b;
    let k = inverse(s, "R + BᵀPB")? * (&btp * a);
    let next = q + a.transpose() * p * a - a.transpose() * p * b * &k;
    Ok(((&next + next.transpose()) * 0.5, k))
}

/// Solves the discounted DARE for (A, B, Q, R, γ) (see the module docs).
///
/// # Errors
/// [`SynthError::InvalidArgument`] for inconsistent shapes, non-finite entries, a discount
/// outside (0, 1] or R not positive definite; [`SynthError::Riccati`] if the iteration does not
/// reach residual < [`RICCATI_TOLERANCE`] (e.g. an unstabilizable pair).
///
/// ```
/// use nalgebra::DMatrix;
/// use adacred_synthetic::solve_dare;
/// // scalar: g' = 0.9 g + a, cost g² + a²
/// let one = |x: f64| DMatrix::from_element(1, 1, x);
/// let s = solve_dare(&one(0.9), &one(1.0), &one(1.0), &one(1.0), 1.0).unwrap();
/// // P solves P = 1 + 0.81 P − 0.81 P²/(1+P)
/// let p = s.p[(0, 0)];
/// assert!((p - (1.0 + 0.81 * p - 0.81 * p * p / (1.0 + p))).abs() < 1e-9);
/// assert!(s.closed_loop_radius < 0.9);
/// ```
pub fn solve_dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    discount: f64,
) -> Result<LqrSolution> {
    let (d, m) = (a.nrows(), b.ncols());
    let bad = |name: &'static str, value: String, allowed: &str| SynthError::InvalidArgument {
        name,
        value,
        allowed: allowed.into(),
    };
    if a.ncols() != d || b.nrows() != d || q.shape() != (d, d) || r.shape() != (m, m) || m == 0 {
        return Err(bad(
            "shapes",
            format!(
                "A {:?}, B {:?}, Q {:?}, R {:?}",
                a.shape(),
                b.shape(),
                q.shape(),
                r.shape()
            ),
            "A d×d, B d×m (m ≥ 1), Q d×d, R m×m",
        ));
    }
    if [a, b, q, r]
        .iter()
        .any(|x| x.iter().any(|v| !v.is_finite()))
    {
        return Err(bad("matrices", "non-finite entry".into(), "finite entries"));
    }
    if !(discount > 0.0 && discount <= 1.0) {
        return Err(bad("discount", discount.to_string(), "(0, 1]"));
    }
    if r.clone().cholesky().is_none() {
        return Err(bad(
            "R",
            format!("{r}"),
            "a symmetric positive-definite control cost (every action dimension must be costed)",
        ));
    }
    let sg = discount.sqrt();
    let at = a * sg;
    let bt = b * sg;
    let rinv = inverse(r.clone(), "R")?;
    let eye = DMatrix::<f64>::identity(d, d);
    let mut ak = at.clone();
    let mut gk = &bt * &rinv * bt.transpose();
    let mut hk = q.clone();
    let mut iterations = 0;
    let mut converged = false;
    for it in 1..=100 {
        iterations = it;
        let w = inverse(&eye + &gk * &hk, "I + G H (doubling)")?;
        let aw = &ak * &w;
        let a_next = &aw * &ak;
        let g_next = &gk + &aw * &gk * ak.transpose();
        let h_next = &hk + ak.transpose() * &hk * &w * &ak;
        let change = (&h_next - &hk).amax();
        let scale = h_next.amax().max(1.0);
        ak = a_next;
        gk = (&g_next + g_next.transpose()) * 0.5;
        hk = (&h_next + h_next.transpose()) * 0.5;
        if !hk.iter().all(|x| x.is_finite()) {
            return Err(SynthError::Riccati(
                "doubling iteration diverged (is (A, B) stabilizable?)".into(),
            ));
        }
        if change <= 1e-15 * scale {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(SynthError::Riccati(format!(
            "doubling iteration did not converge in {iterations} steps"
        )));
    }
    // polish with fixed-point steps (each contracts the error by ρ(closed loop)²)
    let mut p = hk;
    let mut residual = f64::INFINITY;
    for _ in 0..50 {
        let (next, _) = riccati_map(&at, &bt, q, r, &p)?;
        residual = (&next - &p).amax() / p.amax().max(1.0);
        p = next;
        if residual < RICCATI_TOLERANCE * 1e-3 {
            break;
        }
    }
    let (check, k) = riccati_map(&at, &bt, q, r, &p)?;
    residual = residual.min((&check - &p).amax() / p.amax().max(1.0));
    if residual.is_nan() || residual >= RICCATI_TOLERANCE {
        return Err(SynthError::Riccati(format!(
            "residual {residual:e} did not fall below {RICCATI_TOLERANCE:e}"
        )));
    }
    let closed_loop_radius = spectral_radius(&(a - b * &k))?;
    Ok(LqrSolution {
        gain: k,
        p,
        residual,
        iterations,
        closed_loop_radius,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stabilizes_an_unstable_plant_and_rejects_bad_input() {
        // unstable open loop (ρ = 1.2), controllable
        let a = DMatrix::from_row_slice(2, 2, &[1.2, 0.5, 0.0, 0.9]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::identity(2, 2);
        let r = DMatrix::from_element(1, 1, 0.5);
        let s = solve_dare(&a, &b, &q, &r, 1.0).unwrap();
        assert!(s.residual < RICCATI_TOLERANCE);
        assert!(s.closed_loop_radius < 1.0, "{}", s.closed_loop_radius);
        // residual recomputed independently
        let (next, _) = riccati_map(&a, &b, &q, &r, &s.p).unwrap();
        assert!((&next - &s.p).amax() / s.p.amax() < RICCATI_TOLERANCE);
        // uncontrollable unstable mode: no stabilizing solution
        let b0 = DMatrix::from_row_slice(2, 1, &[0.0, 0.0]);
        assert!(matches!(
            solve_dare(&a, &b0, &q, &r, 1.0),
            Err(SynthError::Riccati(_))
        ));
        let r0 = DMatrix::from_element(1, 1, 0.0);
        assert!(matches!(
            solve_dare(&a, &b, &q, &r0, 1.0),
            Err(SynthError::InvalidArgument { name: "R", .. })
        ));
        assert!(solve_dare(&a, &b, &q, &r, 1.5).is_err());
    }
}
