//! The jobs the `adacred` CLI and the Python binding both run: one copy of the glue between
//! their arguments and the library calls, so the two give the same numbers, the same JSON and
//! the same refusals.
//!
//! - [`recover`]: `adacred recover` / `adacred.recover` (FullCI, corrected Theorem 2) and
//!   `adacred ci-test` / `adacred.ci_test`: the FullCI settings, the CI test of a kind on a
//!   dataset or on streamed moments, the `--json` objects.
//! - [`learn`]: `adacred learn-masks` / `adacred.learn_masks`: the learner, the resampling
//!   units, the credit routes and the `--json` object.
//!
//! Errors name the argument the way the caller spells it ([`ArgStyle`]): `--folds 40` on the
//! command line, `folds=40` in Python.

pub mod learn;
pub mod recover;

use std::fmt::Display;

/// How the caller spells an argument in an error message: the CLI's flags or the Python
/// binding's keyword arguments.
///
/// ```
/// use adacred_experiments::jobs::ArgStyle;
/// assert_eq!(ArgStyle::Cli.set("folds", 40), "--folds 40");
/// assert_eq!(ArgStyle::Python.set("folds", 40), "folds=40");
/// assert_eq!(ArgStyle::Cli.set_str("test", "g2"), "--test g2");
/// assert_eq!(ArgStyle::Python.set_str("test", "g2"), "test=\"g2\"");
/// assert_eq!(ArgStyle::Cli.name("confirm_alpha"), "--confirm-alpha");
/// assert_eq!(ArgStyle::Python.command("learn-masks"), "learn_masks");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArgStyle {
    /// The `adacred` CLI: `--folds 40`, `--test g2`, `learn-masks`.
    Cli,
    /// The Python binding: `folds=40`, `test="g2"`, `learn_masks`.
    Python,
}

impl ArgStyle {
    /// The argument `arg` (written in Python's snake_case): `--confirm-alpha` or
    /// `confirm_alpha`.
    pub fn name(self, arg: &str) -> String {
        match self {
            ArgStyle::Cli => format!("--{}", arg.replace('_', "-")),
            ArgStyle::Python => arg.to_string(),
        }
    }

    /// The argument set to a number or placeholder: `--folds 40` or `folds=40`.
    pub fn set(self, arg: &str, value: impl Display) -> String {
        match self {
            ArgStyle::Cli => format!("{} {value}", self.name(arg)),
            ArgStyle::Python => format!("{arg}={value}"),
        }
    }

    /// The argument set to a string: `--test g2` or `test="g2"`.
    pub fn set_str(self, arg: &str, value: impl Display) -> String {
        match self {
            ArgStyle::Cli => self.set(arg, value),
            ArgStyle::Python => format!("{arg}=\"{value}\""),
        }
    }

    /// The command (written in the CLI's kebab-case): `learn-masks` or `learn_masks`.
    pub fn command(self, name: &str) -> String {
        match self {
            ArgStyle::Cli => name.to_string(),
            ArgStyle::Python => name.replace('-', "_"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn styles_spell_arguments_as_their_callers_do() {
        assert_eq!(ArgStyle::Cli.name("discretize"), "--discretize");
        assert_eq!(ArgStyle::Python.name("discretize"), "discretize");
        assert_eq!(ArgStyle::Cli.set("folds", "N"), "--folds N");
        assert_eq!(
            ArgStyle::Python.set("confirm_alpha", 0.5),
            "confirm_alpha=0.5"
        );
        assert_eq!(
            ArgStyle::Python.set_str("method", "masked-mlp"),
            "method=\"masked-mlp\""
        );
        assert_eq!(ArgStyle::Cli.command("learn-masks"), "learn-masks");
    }
}
