//! Conditional-independence tests behind one interface (docs/THEORY.md, Theorem 2).
//!
//! A [`CiTest`] answers "X ⟂ Y | Z?" for variables named by [`Var`]. Statistical tests are
//! built once from a [`crate::LaggedData`] (so a covariance / precision sufficient statistic is
//! computed once and serves every query); oracles are built from the truth (masks, weights).
//!
//! Rules every implementation obeys (checked by shared checkers in tests): the p-value lies in
//! [0, 1] and is never NaN; the result is symmetric in X and Y and invariant to the order of Z;
//! unknown variables, X = Y, or X/Y inside Z are a typed error naming the variable.

pub mod dsep_oracle;

pub use dsep_oracle::DsepOracle;

use serde::{Deserialize, Serialize};

pub mod checks;
pub mod covariance;
pub mod fisher_z;
pub mod g2;
pub mod kind;
pub(crate) mod partial_corr;
pub mod pop_oracle;
pub mod rcit;
pub mod student_t;

pub use fisher_z::FisherZ;
pub use g2::G2;
pub use kind::TestKind;
pub use partial_corr::PIVOT_TOL;
pub use pop_oracle::PopulationOracle;
pub use rcit::{Rcit, RcitParams};
pub use student_t::StudentT;

use crate::error::Result;
use crate::var::Var;

/// The outcome of one CI test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CiResult {
    /// Test statistic (e.g. Fisher z, t, G²); oracles report their decision as 0/1 or |ρ|.
    pub statistic: f64,
    /// p-value in [0, 1] (oracles: 0 = dependent, 1 = independent).
    pub p_value: f64,
    /// Effect size (partial correlation for linear tests; 0/1 for the d-separation oracle).
    pub effect: f64,
    /// Degrees of freedom of the null distribution (0 for oracles).
    pub dof: f64,
    /// Sample size used (0 for oracles).
    pub n: usize,
}

/// A conditional-independence test "X ⟂ Y | Z".
pub trait CiTest: Send + Sync {
    /// Short name (`fisher-z`, `student-t`, `g2`, `rcit`, `oracle-dsep`, `oracle-pop`).
    fn name(&self) -> &'static str;

    /// Tests X ⟂ Y | Z.
    ///
    /// # Errors
    /// Unknown variables, overlapping sets, or data that cannot support the test (named).
    fn test(&self, x: Var, y: Var, z: &[Var]) -> Result<CiResult>;

    /// Full-conditional tests of one target: for every `x` in `candidates`, tests
    /// `y ⟂ x | candidates \ {x}` (FullCI, corrected Theorem 2). Results are in candidate order.
    ///
    /// The default calls [`CiTest::test`] once per candidate; linear tests override it with one
    /// factorization for the whole target.
    ///
    /// # Errors
    /// As [`CiTest::test`].
    fn full_conditional(&self, y: Var, candidates: &[Var]) -> Result<Vec<CiResult>> {
        candidates
            .iter()
            .map(|&x| {
                let z: Vec<Var> = candidates.iter().copied().filter(|&c| c != x).collect();
                self.test(x, y, &z)
            })
            .collect()
    }

    /// [`CiTest::full_conditional`] of every target in `targets` over the same `candidates`
    /// (FullCI's lagged set is shared by all targets). Results are in target order, each in
    /// candidate order; the error, if any, is the first target's (in order) that has one.
    ///
    /// The default runs [`CiTest::full_conditional`] per target in parallel (rayon); linear
    /// tests override it with one factorization of the candidates for all targets.
    ///
    /// # Errors
    /// As [`CiTest::full_conditional`].
    fn full_conditional_all(
        &self,
        targets: &[Var],
        candidates: &[Var],
    ) -> Result<Vec<Vec<CiResult>>> {
        use rayon::prelude::*;
        let per: Vec<Result<Vec<CiResult>>> = targets
            .par_iter()
            .map(|&y| self.full_conditional(y, candidates))
            .collect();
        per.into_iter().collect()
    }
}
