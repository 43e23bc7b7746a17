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

/// Other libraries' names for the tests offered here (matched case- and separator-insensitively):
/// causal-learn's `fisherz`, `gsq` (its G² test), `d_separation`, and `rcot` (the RCoT variant that
/// [`Rcit`] implements).
const ALIASES: &[(&str, TestKind)] = &[
    ("gsq", TestKind::G2),
    ("g-square", TestKind::G2),
    ("g-squared", TestKind::G2),
    ("d-separation", TestKind::OracleDsep),
    ("dsep", TestKind::OracleDsep),
    ("rcot", TestKind::Rcit),
];

/// Well-known tests that are not implemented, with the closest one that is.
const NOT_IMPLEMENTED: &[(&str, &str)] = &[
    (
        "kci",
        "kci is not implemented; did you mean rcit (randomized conditional independence test)?",
    ),
    (
        "fastkci",
        "fastkci is not implemented; did you mean rcit (randomized conditional independence test)?",
    ),
    (
        "chisq",
        "chisq (Pearson's χ²) is not implemented; did you mean g2 (the G² likelihood-ratio test, \
         asymptotically equivalent)?",
    ),
    (
        "mv_fisherz",
        "mv_fisherz (missing values) is not implemented; did you mean fisher-z (complete data)?",
    ),
    (
        "mc_fisherz",
        "mc_fisherz (missing values) is not implemented; did you mean fisher-z (complete data)?",
    ),
    (
        "parcorr",
        "parcorr is Tigramite's name; did you mean student-t (its analytic t test of the partial \
         correlation) or fisher-z?",
    ),
];

impl FromStr for TestKind {
    type Err = CausalError;
    /// Parses a test name: the names of [`TestKind::name`] in any case and with `-`, `_` or
    /// nothing between words (`fisher-z`, `Fisher_Z`, `fisherz`), plus causal-learn's `gsq`
    /// (= `g2`) and `d_separation` (= `oracle-dsep`) and `rcot` (= `rcit`).
    ///
    /// # Errors
    /// [`CausalError::UnknownName`] listing the names, with "kci is not implemented; did you
    /// mean rcit …?" for a known test this crate lacks, or "did you mean …?" for a typo.
    fn from_str(s: &str) -> Result<Self> {
        let names: Vec<(&'static str, TestKind)> =
            TestKind::ALL.iter().map(|k| (k.name(), *k)).collect();
        crate::suggest::lookup(s, &names, ALIASES, NOT_IMPLEMENTED, TestKind::name).map_err(
            |suggestion| {
                let allowed: Vec<&str> = TestKind::ALL.iter().map(|k| k.name()).collect();
                crate::suggest::UnknownName::error("test", s, allowed.join(", "), suggestion)
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(s: &str) -> String {
        s.parse::<TestKind>().unwrap_err().to_string()
    }

    #[test]
    fn causal_learn_names_and_other_spellings_are_accepted() {
        for (s, k) in [
            ("fisherz", TestKind::FisherZ),
            ("Fisher_Z", TestKind::FisherZ),
            ("FISHER-Z", TestKind::FisherZ),
            ("student_t", TestKind::StudentT),
            ("studentt", TestKind::StudentT),
            ("gsq", TestKind::G2),
            ("G2", TestKind::G2),
            ("d_separation", TestKind::OracleDsep),
            ("oracle_dsep", TestKind::OracleDsep),
            ("oracle_pop", TestKind::OraclePop),
            ("rcot", TestKind::Rcit),
            (" rcit ", TestKind::Rcit),
        ] {
            assert_eq!(s.parse::<TestKind>().unwrap(), k, "{s}");
        }
    }

    #[test]
    fn unknown_tests_suggest_the_closest_one() {
        let kci = err("kci");
        assert!(
            kci.contains(
                "kci is not implemented; did you mean rcit (randomized conditional independence test)?"
            ),
            "{kci}"
        );
        assert!(kci.contains("Allowed: fisher-z, student-t"), "{kci}");
        assert!(err("KCI").contains("did you mean rcit"));
        assert!(err("chisq").contains("did you mean g2"), "{}", err("chisq"));
        assert!(err("mv_fisherz").contains("did you mean fisher-z"));
        assert!(err("parcorr").contains("did you mean student-t"));
        // typos
        assert!(
            err("fisher").contains("did you mean fisher-z?"),
            "{}",
            err("fisher")
        );
        assert!(err("studnet-t").contains("did you mean student-t?"));
        assert!(err("gsqq").contains("did you mean g2?"), "{}", err("gsqq"));
        assert!(err("oracle-dsp").contains("did you mean oracle-dsep?"));
        // nothing close: the list alone
        let far = err("lasso");
        assert!(!far.contains("did you mean"), "{far}");
        assert!(far.contains("allowed fisher-z, student-t, g2, rcit, oracle-dsep, oracle-pop"));
    }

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
