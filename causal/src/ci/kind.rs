//! Choosing a CI test by name (`fisher-z`, `student-t`, `g2`, `rcit`, `oracle-dsep`,
//! `oracle-pop`), as the CLI, `verify` and sweeps do.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::{CiTest, DsepOracle, FisherZ, G2, PopulationOracle, Rcit, RcitParams, StudentT};
use crate::data::LaggedData;
use crate::error::{CausalError, Result};
use crate::masks::Masks;
use crate::population::LinearGaussianSem;

/// The CI tests offered behind the [`CiTest`] interface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TestKind {
    /// Fisher-z partial correlation (linear, large n).
    #[default]
    FisherZ,
    /// Exact Student-t partial correlation test (linear, small n).
    StudentT,
    /// G² likelihood-ratio test for discrete variables.
    G2,
    /// Randomized conditional correlation test (nonlinear, random Fourier features).
    Rcit,
    /// d-separation on the true DBN (needs the true masks).
    OracleDsep,
    /// Exact population partial correlations (needs linear-Gaussian weights).
    OraclePop,
}

impl TestKind {
    /// Every kind, in CLI order.
    pub const ALL: [TestKind; 6] = [
        TestKind::FisherZ,
        TestKind::StudentT,
        TestKind::G2,
        TestKind::Rcit,
        TestKind::OracleDsep,
        TestKind::OraclePop,
    ];

    /// The CLI / serde name.
    pub const fn name(self) -> &'static str {
        match self {
            TestKind::FisherZ => "fisher-z",
            TestKind::StudentT => "student-t",
            TestKind::G2 => "g2",
            TestKind::Rcit => "rcit",
            TestKind::OracleDsep => "oracle-dsep",
            TestKind::OraclePop => "oracle-pop",
        }
    }

    /// Whether the test answers from the truth rather than from data.
    pub const fn is_oracle(self) -> bool {
        matches!(self, TestKind::OracleDsep | TestKind::OraclePop)
    }

    /// Builds the test. Statistical tests use `data`; `oracle-dsep` needs `masks`, `oracle-pop`
    /// needs `sem`. `seed` seeds RCIT's random features.
    ///
    /// # Errors
    /// [`CausalError::InvalidParam`] naming what is missing for an oracle, or the test's own
    /// construction error.
    pub fn build(
        self,
        data: &LaggedData,
        masks: Option<&Masks>,
        sem: Option<&LinearGaussianSem>,
        seed: u64,
    ) -> Result<Box<dyn CiTest>> {
        Ok(match self {
            TestKind::FisherZ => Box::new(FisherZ::new(data)?),
            TestKind::StudentT => Box::new(StudentT::new(data)?),
            TestKind::G2 => Box::new(G2::new(data)?),
            TestKind::Rcit => Box::new(Rcit::new(
                data,
                RcitParams {
                    seed,
                    ..RcitParams::default()
                },
            )?),
            TestKind::OracleDsep => {
                let m = masks.ok_or_else(|| CausalError::InvalidParam {
                    name: "test",
                    value: "oracle-dsep".into(),
                    allowed: "a dataset with its true masks (masks.json)".into(),
                })?;
                Box::new(DsepOracle::new(m)?)
            }
            TestKind::OraclePop => {
                let s = sem.ok_or_else(|| CausalError::InvalidParam {
                    name: "test",
                    value: "oracle-pop".into(),
                    allowed: "a linear-Gaussian dataset with its weights (weights.json)".into(),
                })?;
                Box::new(PopulationOracle::new(s)?)
            }
        })
    }
}

impl fmt::Display for TestKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TestKind {
    type Err = CausalError;
    fn from_str(s: &str) -> Result<Self> {
        TestKind::ALL
            .iter()
            .copied()
            .find(|k| k.name() == s)
            .ok_or_else(|| CausalError::InvalidParam {
                name: "test",
                value: s.to_string(),
                allowed: TestKind::ALL
                    .iter()
                    .map(|k| k.name())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_oracles_need_truth() {
        for k in TestKind::ALL {
            assert_eq!(k.name().parse::<TestKind>().unwrap(), k);
        }
        assert!(
            "fisher"
                .parse::<TestKind>()
                .unwrap_err()
                .to_string()
                .contains("fisher-z")
        );
        let data = LaggedData::new(
            vec![crate::Var::g(0, -1), crate::Var::g(0, 0)],
            (0..40).map(|i| ((i * 7) % 13) as f64).collect(),
            vec![0; 20],
            1,
            0,
            None,
        )
        .unwrap();
        let e = TestKind::OracleDsep
            .build(&data, None, None, 0)
            .err()
            .unwrap();
        assert!(e.to_string().contains("masks"), "{e}");
        assert!(TestKind::OraclePop.build(&data, None, None, 0).is_err());
        assert_eq!(
            TestKind::FisherZ
                .build(&data, None, None, 0)
                .unwrap()
                .name(),
            "fisher-z"
        );
    }
}
