//! λ-selection rules by name (`bic`, `ebic`, `cv`, `cv-min`, `stability`), as the CLI's
//! `--select`, `verify` and the examples choose them: one parser, one mapping to
//! [`Selection`].

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::hyperparams::{LassoParams, LassoValidParams, Selection, StabilityParams};
use crate::error::{CausalError, Result};

/// A named λ-selection rule; [`SelectionRule::selection`] fills in the project's settings.
///
/// | name | rule |
/// |---|---|
/// | `bic` | [`Selection::Bic`] |
/// | `ebic` | [`Selection::Ebic`] with γ = 0.5 (Chen & Chen 2008) |
/// | `cv` | 5-fold cross-validation by episode, one-SE rule |
/// | `cv-min` | 5-fold cross-validation by episode, CV minimum |
/// | `stability` | stability selection with [`StabilityParams::default`] |
///
/// ```
/// use adacred_causal::{Selection, SelectionRule};
/// let r: SelectionRule = "cv".parse().unwrap();
/// assert_eq!(r.selection(7), Selection::CrossValidation { folds: 5, seed: 7, one_se: true });
/// let e = "lars".parse::<SelectionRule>().unwrap_err();
/// assert!(e.to_string().contains("bic, ebic, cv, cv-min, stability"), "{e}");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SelectionRule {
    /// Bayesian information criterion.
    Bic,
    /// Extended BIC, γ = 0.5.
    Ebic,
    /// 5-fold CV by episode, one-SE rule.
    Cv,
    /// 5-fold CV by episode, CV minimum.
    CvMin,
    /// Stability selection (the default: best exact-g^min rate over 100 seeds of the default
    /// dataset, docs/EXPERIMENTS.md).
    #[default]
    Stability,
}

impl SelectionRule {
    /// Every rule, in CLI order.
    pub const ALL: [SelectionRule; 5] = [
        SelectionRule::Bic,
        SelectionRule::Ebic,
        SelectionRule::Cv,
        SelectionRule::CvMin,
        SelectionRule::Stability,
    ];

    /// The CLI / serde name.
    pub const fn name(self) -> &'static str {
        match self {
            SelectionRule::Bic => "bic",
            SelectionRule::Ebic => "ebic",
            SelectionRule::Cv => "cv",
            SelectionRule::CvMin => "cv-min",
            SelectionRule::Stability => "stability",
        }
    }

    /// The rule as a [`Selection`]; `seed` seeds the CV folds or the stability subsamples.
    pub fn selection(self, seed: u64) -> Selection {
        match self {
            SelectionRule::Bic => Selection::Bic,
            SelectionRule::Ebic => Selection::Ebic { gamma: 0.5 },
            SelectionRule::Cv | SelectionRule::CvMin => Selection::CrossValidation {
                folds: 5,
                seed,
                one_se: self == SelectionRule::Cv,
            },
            SelectionRule::Stability => Selection::Stability(StabilityParams {
                seed,
                ..StabilityParams::default()
            }),
        }
    }

    /// The default [`LassoParams`] with this rule, checked.
    ///
    /// # Errors
    /// As [`LassoParams::check`] (cannot fail for the built-in rules).
    pub fn params(self, seed: u64) -> Result<LassoValidParams> {
        LassoParams::new().selection(self.selection(seed)).check()
    }
}

impl fmt::Display for SelectionRule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for SelectionRule {
    type Err = CausalError;
    fn from_str(s: &str) -> Result<Self> {
        SelectionRule::ALL
            .iter()
            .copied()
            .find(|r| r.name() == s)
            .ok_or_else(|| CausalError::InvalidParam {
                name: "select",
                value: s.to_string(),
                allowed: SelectionRule::ALL
                    .iter()
                    .map(|r| r.name())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for r in SelectionRule::ALL {
            assert_eq!(r.name().parse::<SelectionRule>().unwrap(), r);
            assert!(r.params(3).is_ok());
            let j = serde_json::to_string(&r).unwrap();
            assert_eq!(j, format!("\"{}\"", r.name()));
        }
    }
}
