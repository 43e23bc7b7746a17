//! The population oracle as a CI test: exact partial correlations of a linear-Gaussian SEM
//! against a threshold (docs/THEORY.md, Theorem 2: the population oracle), so a pipeline can be run on the truth.

use crate::ci::partial_corr::CovEngine;
use crate::ci::{CiResult, CiTest};
use crate::error::{CausalError, Result};
use crate::population::{LinearGaussianSem, PopulationCovariance, WindowCovariance};
use crate::var::Var;

/// Default threshold on |ρ|: exact zeros come out of the Lyapunov solve and the Cholesky at
/// ~1e-15; 1e-9 leaves six orders of magnitude on both sides.
pub const DEFAULT_POP_THRESHOLD: f64 = 1e-9;

/// CI oracle from the exact population covariance: p = 0 (dependent) if |ρ(X, Y | Z)| >
/// threshold, else 1; `effect` = ρ, `statistic` = |ρ|, `dof` = 0, `n` = 0.
///
/// ```
/// use adacred_causal::{CiTest, LinearGaussianSem, LinearGaussianSemData, PopulationOracle, Var};
/// let sem = LinearGaussianSem::new(LinearGaussianSemData {
///     g_to_g: vec![vec![0.5, 0.0], vec![0.6, 0.0]], a_to_g: vec![vec![]; 2],
///     r_to_g: vec![0.0, 0.0], g_to_r: vec![0.0, 1.0], a_to_r: vec![],
///     noise_g: vec![1.0, 1.0], noise_r: 1.0, action_cov: None,
/// }).unwrap();
/// let oracle = PopulationOracle::new(&sem).unwrap();
/// // g0@-1 -> g1@0 -> ... : r@0 depends on g1@-1 only; g0@-1 is screened off by g1@-1.
/// let r = oracle.test(Var::g(0, -1), Var::r(0), &[Var::g(1, -1)]).unwrap();
/// assert_eq!(r.p_value, 1.0);
/// assert_eq!(oracle.test(Var::g(0, -1), Var::r(0), &[]).unwrap().p_value, 0.0);
/// ```
///
/// Built on the two-slice joint (variables at time -1 / 0, like [`crate::LaggedData`]) by
/// [`PopulationOracle::new`], or on a window of slices 0..=H with absolute times (like the
/// unrolled DBN) by [`PopulationOracle::from_window`].
#[derive(Debug, Clone, PartialEq)]
pub struct PopulationOracle {
    engine: CovEngine,
    pop: Option<PopulationCovariance>,
    threshold: f64,
}

impl PopulationOracle {
    /// The oracle of `sem` with [`DEFAULT_POP_THRESHOLD`].
    ///
    /// # Errors
    /// Propagates [`LinearGaussianSem::population`].
    pub fn new(sem: &LinearGaussianSem) -> Result<Self> {
        Ok(Self::from_population(sem.population()?))
    }

    /// The oracle of an assembled two-slice population covariance.
    pub fn from_population(pop: PopulationCovariance) -> Self {
        PopulationOracle {
            engine: pop.engine().clone(),
            pop: Some(pop),
            threshold: DEFAULT_POP_THRESHOLD,
        }
    }

    /// The oracle of a window covariance (variables at absolute times 0..=H).
    pub fn from_window(window: &WindowCovariance) -> Self {
        PopulationOracle {
            engine: window.engine().clone(),
            pop: None,
            threshold: DEFAULT_POP_THRESHOLD,
        }
    }

    /// Sets the threshold on |ρ| (a fixed effect-size cut: the oracle then answers "is the
    /// partial correlation larger than `threshold`").
    ///
    /// # Errors
    /// `InvalidParam` unless 0 ≤ threshold < 1.
    pub fn with_threshold(mut self, threshold: f64) -> Result<Self> {
        if !(0.0..1.0).contains(&threshold) {
            return Err(CausalError::InvalidParam {
                name: "threshold",
                value: threshold.to_string(),
                allowed: "0 <= threshold < 1".into(),
            });
        }
        self.threshold = threshold;
        Ok(self)
    }

    /// The threshold on |ρ|.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    /// The two-slice population covariance (`None` for a window oracle).
    pub fn population(&self) -> Option<&PopulationCovariance> {
        self.pop.as_ref()
    }

    fn result(&self, r: f64) -> CiResult {
        CiResult {
            statistic: r.abs(),
            p_value: if r.abs() > self.threshold { 0.0 } else { 1.0 },
            effect: r,
            dof: 0.0,
            n: 0,
        }
    }
}

impl CiTest for PopulationOracle {
    fn name(&self) -> &'static str {
        "oracle-pop"
    }

    fn test(&self, x: Var, y: Var, z: &[Var]) -> Result<CiResult> {
        Ok(self.result(self.engine.partial_corr(x, y, z)?))
    }

    /// One factorization for the whole target (as Fisher-z).
    fn full_conditional(&self, y: Var, candidates: &[Var]) -> Result<Vec<CiResult>> {
        crate::ci::checks::check_full_conditional_query(y, candidates)?;
        let rs = self.engine.full_conditional(y, candidates)?;
        Ok(rs.into_iter().map(|r| self.result(r)).collect())
    }

    /// One factorization for every target (as Fisher-z).
    fn full_conditional_all(
        &self,
        targets: &[Var],
        candidates: &[Var],
    ) -> Result<Vec<Vec<CiResult>>> {
        let all = self.engine.full_conditional_all(targets, candidates)?;
        Ok(all
            .into_iter()
            .map(|rs| rs.into_iter().map(|r| self.result(r)).collect())
            .collect())
    }
}
