//! FullCI behind the common [`MaskLearner`] interface (corrected Theorem 2, docs/THEORY.md;
//! Tigramite's "FullCI"): builds the CI test on the data, runs [`full_ci`], and reports the
//! corrected p-values as edge scores.

use serde::{Deserialize, Serialize};

use super::fullci::{FullCiParams, Recovery, full_ci};
use crate::ci::TestKind;
use crate::data::LaggedData;
use crate::error::{CausalError, Result};
use crate::learn::{LearnedStructure, MaskLearner, ScoreKind, StructureBuilder, TargetSummary};

/// FullCI as a [`MaskLearner`]: the statistical CI test `test` built on the data (`seed` seeds
/// RCIT's random features) and the recovery settings `params`.
///
/// Scores are the corrected p-values ([`ScoreKind::PValue`], 1 where not tested); the masks are
/// the recovery's (edges with corrected p ≤ α, `g_to_o` all 1).
///
/// ```
/// use adacred_causal::{LaggedData, MaskLearner, TestKind, Var};
/// use adacred_causal::recover::{FullCiLearner, FullCiParams};
/// // d = 1, m = 0: g_t = g_{t-1} + small noise, r independent of it
/// let n = 200;
/// let g: Vec<f64> = (0..=n).map(|t| ((t * 37) % 101) as f64).collect();
/// let r: Vec<f64> = (0..=n).map(|t| ((t * 53) % 29) as f64).collect();
/// let mut cols = Vec::new();
/// cols.extend_from_slice(&g[..n]);
/// cols.extend_from_slice(&r[..n]);
/// cols.extend((0..n).map(|t| g[t] + 0.01 * r[t + 1]));
/// cols.extend_from_slice(&r[1..]);
/// let data = LaggedData::new(vec![Var::g(0, -1), Var::r(-1), Var::g(0, 0), Var::r(0)],
///     cols, vec![0; n], 1, 0, None).unwrap();
/// let learner = FullCiLearner { test: TestKind::FisherZ, params: FullCiParams::default(), seed: 0 };
/// let s = learner.learn(&data).unwrap();
/// assert!(s.masks.g_to_g(0, 0) && !s.masks.g_to_r(0));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FullCiLearner {
    /// The CI test (a statistical one: oracles need the truth, not data).
    pub test: TestKind,
    /// Level, correction, conditioning sets, preselection.
    pub params: FullCiParams,
    /// Seed of RCIT's random features.
    pub seed: u64,
}

impl Default for FullCiLearner {
    fn default() -> Self {
        FullCiLearner {
            test: TestKind::FisherZ,
            params: FullCiParams::default(),
            seed: 0,
        }
    }
}

impl FullCiLearner {
    /// The recovery itself (p-values, effects, statistics per edge).
    ///
    /// # Errors
    /// [`CausalError::InvalidParam`] for an oracle test; as [`TestKind::build`] and
    /// [`full_ci`] otherwise.
    pub fn recover(&self, data: &LaggedData) -> Result<Recovery> {
        if self.test.is_oracle() {
            return Err(CausalError::InvalidParam {
                name: "test",
                value: self.test.to_string(),
                allowed:
                    "a statistical test (fisher-z, student-t, g2, rcit): a learner reads data only"
                        .into(),
            });
        }
        let test = self.test.build(data, None, None, self.seed)?;
        full_ci(test.as_ref(), data.d(), data.m(), &self.params)
    }
}

impl MaskLearner for FullCiLearner {
    fn name(&self) -> &'static str {
        match self.test {
            TestKind::FisherZ => "fullci-fisher-z",
            TestKind::StudentT => "fullci-student-t",
            TestKind::G2 => "fullci-g2",
            TestKind::Rcit => "fullci-rcit",
            TestKind::OracleDsep => "fullci-oracle-dsep",
            TestKind::OraclePop => "fullci-oracle-pop",
        }
    }

    fn learn(&self, data: &LaggedData) -> Result<LearnedStructure> {
        let rec = self.recover(data)?;
        let (d, m) = (rec.masks.d(), rec.masks.m());
        let mut b = StructureBuilder::new(d, m, ScoreKind::PValue)?;
        let targets = rec.adjusted.targets();
        let candidates = rec.adjusted.candidates();
        for &y in &targets {
            let mut n_selected = 0;
            for &x in &candidates {
                let tested = rec.tested.get(y, x)? != 0.0;
                let p = if tested { rec.adjusted.get(y, x)? } else { 1.0 };
                let selected = tested && p <= self.params.alpha;
                n_selected += usize::from(selected);
                b.edge(x, y, selected, p)?;
            }
            b.target(TargetSummary {
                target: y,
                lambda: None,
                intercept: None,
                coefficients: Vec::new(),
                n_selected,
            });
        }
        let mut s = b.finish(self.name());
        s.masks = rec.masks;
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ci::FisherZ;
    use crate::population::{LinearGaussianSem, LinearGaussianSemData};
    use crate::var::Var;

    #[test]
    fn learner_reports_the_recovery() {
        // g0 → g1 → r, g0 autonomous, one exogenous action a0 → g0
        let sem = LinearGaussianSem::new(LinearGaussianSemData {
            g_to_g: vec![vec![0.5, 0.0], vec![0.6, 0.3]],
            a_to_g: vec![vec![0.7], vec![0.0]],
            r_to_g: vec![0.0, 0.0],
            g_to_r: vec![0.0, 0.8],
            a_to_r: vec![0.0],
            noise_g: vec![1.0, 1.0],
            noise_r: 0.5,
            action_cov: None,
        })
        .unwrap();
        let data = sem.sample_lagged(3000, 1).unwrap();
        let learner = FullCiLearner::default();
        let s = learner.learn(&data).unwrap();
        let rec = full_ci(
            &FisherZ::new(&data).unwrap(),
            2,
            1,
            &FullCiParams::default(),
        )
        .unwrap();
        assert_eq!(s.masks, rec.masks);
        assert_eq!(s.masks, sem.masks());
        assert_eq!(s.method, "fullci-fisher-z");
        assert_eq!(s.score_kind, ScoreKind::PValue);
        let p = rec.adjusted.get(Var::g(1, 0), Var::g(0, -1)).unwrap();
        assert_eq!(s.scores.g_to_g[1][0], p);
        assert_eq!(s.targets.len(), 3);
        // each target's summary counts its selected parents: g0 ← {g0, a0}, g1 ← {g0, g1}, r ← g1
        let counts: Vec<usize> = s.targets.iter().map(|t| t.n_selected).collect();
        assert_eq!(counts, vec![2, 2, 1]);
        let oracle = FullCiLearner {
            test: TestKind::OracleDsep,
            ..FullCiLearner::default()
        };
        assert!(matches!(
            oracle.learn(&data),
            Err(CausalError::InvalidParam { name: "test", .. })
        ));
    }
}
