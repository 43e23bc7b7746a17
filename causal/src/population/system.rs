//! The augmented linear system x_t = A x_{t-1} + B u_{t-1} + e_t of a linear-Gaussian latent
//! MDP, and its stationary and lag-1 covariances (discrete Lyapunov equation, docs/THEORY.md, Theorem 2).

use nalgebra::DMatrix;

use crate::error::Result;
use crate::population::lyapunov::solve_discrete_lyapunov;
use crate::var::Var;

/// The augmented linear system x_t = A x_{t-1} + B u_{t-1} + e_t of a linear-Gaussian model,
/// with exogenous inputs u (Cov Σ_u, independent over t) and innovations e (Cov `noise`), so
/// that Q = B Σ_u Bᵀ + Cov(e) is the innovation covariance of x_t given x_{t-1}.
///
/// Two state layouts are in use:
/// - [`crate::LinearGaussianSem`]: x_t = (g_t, r_t), u = the exogenous actions;
/// - `adacred-synthetic`'s `Weights::augmented_system`: x_t = (g_t, a_t, r_t), the CSV column
///   order, with the behavior policy folded into A and Q (B has no columns, `noise` = Q).
///
/// Then the stationary Σ solves Σ = A Σ Aᵀ + Q and Cov(x_t, x_{t-1}) = A Σ.
///
/// ```
/// use nalgebra::DMatrix;
/// use adacred_causal::{Var, population::AugmentedSystem};
/// // AR(1) x_t = 0.5 x_{t-1} + e, Var(e) = 1: Var(x) = 4/3, Cov(x_t, x_{t-1}) = 2/3.
/// let q = DMatrix::from_element(1, 1, 1.0);
/// let sys = AugmentedSystem::autonomous(DMatrix::from_element(1, 1, 0.5), q, vec![Var::g(0, 0)]);
/// let (vars, c) = sys.lagged_covariance().unwrap();
/// assert_eq!(vars, vec![Var::g(0, -1), Var::g(0, 0)]);
/// assert!((c[(0, 0)] - 4.0 / 3.0).abs() < 1e-12 && (c[(1, 0)] - 2.0 / 3.0).abs() < 1e-12);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct AugmentedSystem {
    /// A, n × n.
    pub a: DMatrix<f64>,
    /// B, n × (number of exogenous inputs; 0 when the inputs are part of the state).
    pub b: DMatrix<f64>,
    /// Cov(e_t), n × n.
    pub noise: DMatrix<f64>,
    /// Q = B Σ_u Bᵀ + Cov(e_t), n × n, symmetric PSD.
    pub q: DMatrix<f64>,
    /// The state variables in order, tagged at time 0.
    pub variables: Vec<Var>,
}

impl AugmentedSystem {
    /// A system without exogenous inputs: x_t = A x_{t-1} + e_t, Cov(e_t) = Q.
    pub fn autonomous(a: DMatrix<f64>, q: DMatrix<f64>, variables: Vec<Var>) -> Self {
        let n = a.nrows();
        AugmentedSystem {
            a,
            b: DMatrix::zeros(n, 0),
            noise: q.clone(),
            q,
            variables,
        }
    }

    /// The stationary covariance Σ = A Σ Aᵀ + Q (doubling algorithm, Smith 1968).
    ///
    /// # Errors
    /// As [`solve_discrete_lyapunov`]: `InvalidParam` if ρ(A) ≥ 1 (the message gives ρ(A)).
    pub fn stationary_covariance(&self) -> Result<DMatrix<f64>> {
        solve_discrete_lyapunov(&self.a, &self.q)
    }

    /// Covariance of (x_{t-1}, x_t): the 2n × 2n matrix [[Σ, Σ Aᵀ], [A Σ, Σ]] with the
    /// variables of [`Self::variables`] at time −1 first, then at time 0.
    ///
    /// # Errors
    /// As [`Self::stationary_covariance`].
    pub fn lagged_covariance(&self) -> Result<(Vec<Var>, DMatrix<f64>)> {
        let s = self.stationary_covariance()?;
        let n = s.nrows();
        let cross = &self.a * &s; // Cov(x_t, x_{t-1})
        let mut c = DMatrix::zeros(2 * n, 2 * n);
        c.view_mut((0, 0), (n, n)).copy_from(&s);
        c.view_mut((n, n), (n, n)).copy_from(&s);
        c.view_mut((n, 0), (n, n)).copy_from(&cross);
        c.view_mut((0, n), (n, n)).copy_from(&cross.transpose());
        let vars = self
            .variables
            .iter()
            .map(|v| v.shifted(-1))
            .chain(self.variables.iter().copied())
            .collect();
        Ok((vars, c))
    }
}
