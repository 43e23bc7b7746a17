//! Fisher-z partial-correlation test from one covariance sufficient statistic.
//!
//! z = √(n − |Z| − 3) · atanh(ρ̂(X, Y | Z)), two-sided p = erfc(|z| / √2) under N(0, 1)
//! (Fisher 1921; the form of pcalg `gaussCItest`, causal-learn `fisherz`, Tigramite `ParCorr`
//! analytic). The covariance is computed once ([`crate::ci::covariance::sample_covariance`], the
//! estimator of [`LaggedData::covariance`] blocked and parallel); each query is one
//! small Cholesky of a correlation sub-matrix, [`CiTest::full_conditional`] is one
//! factorization per target, and [`CiTest::full_conditional_all`] one factorization of the
//! lagged set for every target (see `partial_corr`).

use nalgebra::DMatrix;
use statrs::function::erf::erfc;

use crate::ci::covariance::{ColumnSource, Moments};
use crate::ci::partial_corr::{CovEngine, check_n};
use crate::ci::{CiResult, CiTest};
use crate::data::LaggedData;
use crate::error::{CausalError, Result};
use crate::var::Var;

/// |ρ| is clamped to this before atanh, so |ρ| → 1 gives a finite statistic (≈ 18.7·√(n−|Z|−3))
/// and p = 0 instead of ∞ / NaN.
pub const RHO_MAX: f64 = 1.0 - f64::EPSILON;

/// Fisher-z CI test for (approximately) Gaussian data.
///
/// ```
/// use adacred_causal::{CiTest, FisherZ, LaggedData, Var};
/// // y = x + noise-free offset pattern; x and w unrelated.
/// let n = 50;
/// let x: Vec<f64> = (0..n).map(|i| ((i * 7) % 11) as f64).collect();
/// let w: Vec<f64> = (0..n).map(|i| ((i * 5) % 13) as f64).collect();
/// let y: Vec<f64> = x.iter().zip(&w).map(|(a, b)| a + 0.1 * b).collect();
/// let data = LaggedData::new(
///     vec![Var::g(0, -1), Var::g(1, -1), Var::g(0, 0)],
///     [x, w, y].concat(), vec![0; n], 2, 0, None,
/// ).unwrap();
/// let fz = FisherZ::new(&data).unwrap();
/// let r = fz.test(Var::g(0, -1), Var::g(0, 0), &[Var::g(1, -1)]).unwrap();
/// assert!(r.p_value < 1e-10 && r.effect > 0.99);
/// assert_eq!(r.dof, (n - 1 - 3) as f64);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct FisherZ {
    engine: CovEngine,
    n: usize,
}

impl FisherZ {
    /// Builds the test from lagged data: one covariance over all columns (O(n p²) gemm, blocked
    /// and parallel: [`crate::ci::covariance::sample_covariance`]).
    ///
    /// # Errors
    /// [`CausalError::Data`] if n < 2.
    pub fn new(data: &LaggedData) -> Result<Self> {
        Self::from_source(data)
    }

    /// Builds the test from any [`ColumnSource`] (same estimator and constant-column rule as
    /// [`FisherZ::new`], bit-identical for the same values): e.g. a dataset's lagged rows read on
    /// the fly, so only the p × p covariance is allocated beyond the data.
    ///
    /// # Errors
    /// [`CausalError::Data`] if n < 2.
    pub fn from_source<S: ColumnSource + ?Sized>(src: &S) -> Result<Self> {
        // columns of extreme scale (1e-200, 1e200) are rescaled by powers of two: correlations
        // are scale free, and the variances of such columns under- or overflow
        let (m, _) = crate::ci::covariance::scale_free_moments_of(src)?;
        Self::from_moments(src.columns().to_vec(), m)
    }

    /// Builds the test from the [`Moments`] of the columns `vars` (e.g. accumulated while
    /// streaming a trajectories file through [`crate::ci::covariance::CovAccumulator`], with
    /// the second, rescaled pass where [`Moments::extreme_scales`] asks for one): the same test
    /// [`FisherZ::from_source`] builds from the same values, bit for bit.
    ///
    /// # Errors
    /// [`CausalError::InvalidParam`] if `vars` does not match the moments or repeats a variable;
    /// [`CausalError::Data`] if n < 2.
    pub fn from_moments(vars: Vec<Var>, m: Moments) -> Result<Self> {
        let (engine, n) = CovEngine::from_moments(vars, m)?;
        Ok(FisherZ { engine, n })
    }

    /// Builds the test from a covariance matrix (rows/columns tagged by `vars`) estimated from
    /// `n` samples; zero-variance entries mark constant columns.
    ///
    /// # Errors
    /// [`CausalError::InvalidParam`] if the matrix is not p × p, not finite, not symmetric, has
    /// a negative variance, `vars` repeat, or n < 2.
    pub fn from_covariance(vars: Vec<Var>, cov: DMatrix<f64>, n: usize) -> Result<Self> {
        if n < 2 {
            return Err(CausalError::InvalidParam {
                name: "n",
                value: n.to_string(),
                allowed: ">= 2".into(),
            });
        }
        Ok(FisherZ {
            engine: CovEngine::new(vars, cov, None)?,
            n,
        })
    }

    /// Sample size.
    pub fn n(&self) -> usize {
        self.n
    }
    /// The variables, in covariance order.
    pub fn variables(&self) -> &[Var] {
        self.engine.vars()
    }
    /// The covariance sufficient statistic (of the columns rescaled by powers of two where
    /// their variance would under- or overflow, [`crate::ci::covariance::scale_free_covariance_of`];
    /// the sample covariance itself for data of ordinary scale).
    pub fn covariance(&self) -> &DMatrix<f64> {
        self.engine.cov()
    }
    /// The sample partial correlation ρ̂(X, Y | Z).
    ///
    /// # Errors
    /// As [`CiTest::test`].
    pub fn partial_correlation(&self, x: Var, y: Var, z: &[Var]) -> Result<f64> {
        self.engine.partial_corr(x, y, z)
    }

    fn result(&self, r: f64, x: Var, y: Var, k: usize) -> Result<CiResult> {
        let dof = check_n("fisher-z", self.n, x, y, k, 3)?;
        let zs = dof.sqrt() * r.clamp(-RHO_MAX, RHO_MAX).atanh();
        let p = erfc(zs.abs() / std::f64::consts::SQRT_2).clamp(0.0, 1.0);
        Ok(CiResult {
            statistic: zs,
            p_value: p,
            effect: r,
            dof,
            n: self.n,
        })
    }
}

impl CiTest for FisherZ {
    fn name(&self) -> &'static str {
        "fisher-z"
    }

    /// `statistic` = signed z, `effect` = ρ̂, `dof` = n − |Z| − 3 (the effective sample size).
    fn test(&self, x: Var, y: Var, z: &[Var]) -> Result<CiResult> {
        let r = self
            .engine
            .checked_partial_corr("fisher-z", self.n, 3, x, y, z)?;
        self.result(r, x, y, z.len())
    }

    /// One Cholesky of the correlation matrix of (candidates, y) for the whole target.
    fn full_conditional(&self, y: Var, candidates: &[Var]) -> Result<Vec<CiResult>> {
        let rs = self
            .engine
            .checked_full_conditional("fisher-z", self.n, 3, y, candidates)?;
        let k = candidates.len() - 1;
        rs.iter()
            .zip(candidates)
            .map(|(&r, &x)| self.result(r, x, y, k))
            .collect()
    }

    /// One Cholesky of the candidates' correlation matrix for every target.
    fn full_conditional_all(
        &self,
        targets: &[Var],
        candidates: &[Var],
    ) -> Result<Vec<Vec<CiResult>>> {
        let all = self
            .engine
            .checked_full_conditional_all("fisher-z", self.n, 3, targets, candidates)?;
        let k = candidates.len() - 1;
        all.iter()
            .zip(targets)
            .map(|(rs, &y)| {
                rs.iter()
                    .zip(candidates)
                    .map(|(&r, &x)| self.result(r, x, y, k))
                    .collect()
            })
            .collect()
    }
}
