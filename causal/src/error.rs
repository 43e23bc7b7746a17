//! The crate's one error type.

use crate::var::Var;

/// Every fallible operation of `adacred-causal` returns this error.
///
/// Variants carry the offending field, index, value or variable so that a message alone
/// says what to fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CausalError {
    /// A mask block has the wrong shape.
    #[error("mask field `{field}`: expected {expected}, found {found}")]
    MaskShape {
        /// JSON field name (`g_to_g`, `a_to_g`, ...).
        field: &'static str,
        /// What the shape should be, in words (e.g. "3 rows").
        expected: String,
        /// What was found.
        found: String,
    },
    /// A mask entry is not 0 or 1.
    #[error("mask field `{field}` entry {index:?} = {value}: entries must be 0 or 1")]
    MaskEntry {
        /// JSON field name.
        field: &'static str,
        /// (row, column); vectors use column 0.
        index: (usize, usize),
        /// The offending value.
        value: i64,
    },
    /// A parameter is outside its allowed range.
    #[error("parameter `{name}` = {value}: allowed {allowed}")]
    InvalidParam {
        /// Parameter name as the user writes it.
        name: &'static str,
        /// The offending value, formatted.
        value: String,
        /// The allowed range, in words.
        allowed: String,
    },
    /// A name (CI test, multiple-testing correction, …) that is none of the accepted ones, with
    /// a suggestion when one is close or a known name from another library is not implemented
    /// here (`kci`: did you mean `rcit`?). Boxed: the details are larger than the other variants.
    #[error("{0}")]
    UnknownName(Box<crate::suggest::UnknownName>),
    /// A variable does not exist in the graph or data it was asked about.
    #[error("unknown variable {var}: {why}")]
    UnknownVariable {
        /// The variable.
        var: Var,
        /// Why it is unknown (e.g. "latent index 7 >= d = 5").
        why: String,
    },
    /// Sets in a CI / d-separation query overlap or are empty.
    #[error("invalid query: {0}")]
    InvalidQuery(String),
    /// The data cannot support the requested computation.
    #[error("data: {0}")]
    Data(String),
    /// A numerical procedure failed (singular matrix, no convergence, ...).
    #[error("numerical: {0}")]
    Numerical(String),
    /// A computation whose estimated cost is beyond its limit (refused before it starts).
    #[error(
        "{what}: estimated up to {estimate:.1e} graph visits, over the limit of {limit:.1e}; {hint}"
    )]
    TooExpensive {
        /// What would run, with the time estimate
        /// (`the 3 Theorem 1 checks on d = 300 latents over horizon 1204 (up to ≈ 260 s)`).
        what: String,
        /// The estimated work (an upper bound).
        estimate: u64,
        /// The limit.
        limit: u64,
        /// How to proceed (a smaller horizon, or the flag that overrides the limit).
        hint: &'static str,
    },
    /// Parsing a variable or a file failed.
    #[error("parse: {0}")]
    Parse(String),
    /// Two computations that must agree did not (a bug in adacred, never a property of the
    /// input): e.g. a d-separation sweep reported a connection without an active path.
    #[error("internal consistency check failed: {0}")]
    Internal(String),
}

/// Convenience alias.
pub type Result<T> = std::result::Result<T, CausalError>;
