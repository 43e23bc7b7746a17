//! Exact Student-t partial-correlation test for small samples.
//!
//! Under Gaussian data and H0, t = ρ̂ √((n − |Z| − 2) / (1 − ρ̂²)) is exactly Student-t with
//! n − |Z| − 2 degrees of freedom (Anderson 2003, *An Introduction to Multivariate Statistical
//! Analysis*, Thm 4.3.2 with the partial correlation of §4.3.1); two-sided p via statrs'
//! regularized incomplete beta (`sf`). Same covariance engine as [`crate::FisherZ`].

use nalgebra::DMatrix;
use statrs::distribution::{ContinuousCDF, StudentsT};

use crate::ci::fisher_z::RHO_MAX;
use crate::ci::partial_corr::{CovEngine, check_n};
use crate::ci::{CiResult, CiTest};
use crate::data::LaggedData;
use crate::error::{CausalError, Result};
use crate::var::Var;

/// Student-t partial-correlation CI test (exact for Gaussian data at any n ≥ |Z| + 3).
///
/// ```
/// use adacred_causal::{CiTest, LaggedData, StudentT, Var};
/// let x = vec![0.1, -0.4, 1.2, 0.3, -0.8, 0.5];
/// let y = vec![0.3, -0.1, 0.9, 0.2, -1.1, 0.4];
/// let data = LaggedData::new(vec![Var::g(0, -1), Var::g(0, 0)], [x, y].concat(),
///     vec![0; 6], 1, 0, None).unwrap();
/// let r = StudentT::new(&data).unwrap().test(Var::g(0, -1), Var::g(0, 0), &[]).unwrap();
/// assert_eq!(r.dof, 4.0);
/// assert!(r.p_value < 0.01 && r.effect > 0.9);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct StudentT {
    engine: CovEngine,
    n: usize,
}

impl StudentT {
    /// Builds the test from lagged data (one covariance).
    ///
    /// # Errors
    /// [`CausalError::Data`] if n < 2.
    pub fn new(data: &LaggedData) -> Result<Self> {
        let (m, _) = crate::ci::covariance::scale_free_moments_of(data)?;
        Self::from_moments(data.columns().to_vec(), m)
    }

    /// Builds the test from the [`crate::ci::covariance::Moments`] of the columns `vars`, as
    /// [`crate::FisherZ::from_moments`].
    ///
    /// # Errors
    /// As [`crate::FisherZ::from_moments`].
    pub fn from_moments(vars: Vec<Var>, m: crate::ci::covariance::Moments) -> Result<Self> {
        let (engine, n) = CovEngine::from_moments(vars, m)?;
        Ok(StudentT { engine, n })
    }

    /// Builds the test from a covariance estimated from `n` samples.
    ///
    /// # Errors
    /// As [`crate::FisherZ::from_covariance`].
    pub fn from_covariance(vars: Vec<Var>, cov: DMatrix<f64>, n: usize) -> Result<Self> {
        if n < 2 {
            return Err(CausalError::InvalidParam {
                name: "n",
                value: n.to_string(),
                allowed: ">= 2".into(),
            });
        }
        Ok(StudentT {
            engine: CovEngine::new(vars, cov, None)?,
            n,
        })
    }

    /// Sample size.
    pub fn n(&self) -> usize {
        self.n
    }

    fn result(&self, r: f64, x: Var, y: Var, k: usize) -> Result<CiResult> {
        let dof = check_n("student-t", self.n, x, y, k, 2)?;
        let rc = r.clamp(-RHO_MAX, RHO_MAX);
        let t = rc * (dof / ((1.0 - rc) * (1.0 + rc))).sqrt();
        let dist = StudentsT::new(0.0, 1.0, dof)
            .map_err(|e| CausalError::Numerical(format!("student-t with {dof} dof: {e}")))?;
        let p = (2.0 * dist.sf(t.abs())).clamp(0.0, 1.0);
        Ok(CiResult {
            statistic: t,
            p_value: p,
            effect: r,
            dof,
            n: self.n,
        })
    }
}

impl CiTest for StudentT {
    fn name(&self) -> &'static str {
        "student-t"
    }

    /// `statistic` = t, `effect` = ρ̂, `dof` = n − |Z| − 2.
    fn test(&self, x: Var, y: Var, z: &[Var]) -> Result<CiResult> {
        let r = self
            .engine
            .checked_partial_corr("student-t", self.n, 2, x, y, z)?;
        self.result(r, x, y, z.len())
    }

    /// One factorization for the whole target.
    fn full_conditional(&self, y: Var, candidates: &[Var]) -> Result<Vec<CiResult>> {
        let rs = self
            .engine
            .checked_full_conditional("student-t", self.n, 2, y, candidates)?;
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
        let all = self.engine.checked_full_conditional_all(
            "student-t",
            self.n,
            2,
            targets,
            candidates,
        )?;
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
