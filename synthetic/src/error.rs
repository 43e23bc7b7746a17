//! The crate's one error type.

use std::path::PathBuf;

use adacred_causal::CausalError;

/// Every fallible operation of `adacred-synthetic` returns this error.
///
/// Variants carry the offending field, value, file, row or column, so that the message alone
/// says what to fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SynthError {
    /// A configuration field is outside its allowed range.
    #[error("config field `{field}` = {value}: allowed {allowed}")]
    InvalidConfig {
        /// Dotted field path as written in `config.json` (e.g. `structure.n_distractors`).
        field: String,
        /// The offending value, formatted.
        value: String,
        /// The allowed range, in words.
        allowed: String,
    },
    /// The structure sampler cannot produce what was asked for.
    #[error("structure sampler cannot satisfy the request: {0}")]
    ImpossibleStructure(String),
    /// The dynamics (or their Lipschitz bound, for nonlinear mechanisms) are not stable.
    #[error("unstable dynamics: {what} has spectral radius {radius:.6} (must be < 1); {hint}")]
    Unstable {
        /// Which matrix was checked.
        what: String,
        /// Its spectral radius.
        radius: f64,
        /// What to change.
        hint: String,
    },
    /// The discrete algebraic Riccati equation did not converge to the required residual.
    #[error("LQR Riccati equation: {0}")]
    Riccati(String),
    /// The operation does not exist for this configuration (e.g. LQR with linear reward).
    #[error("not applicable: {0}")]
    NotApplicable(String),
    /// A runtime argument (an action, a fraction, ...) is outside its allowed range.
    #[error("argument `{name}` = {value}: allowed {allowed}")]
    InvalidArgument {
        /// Argument name.
        name: &'static str,
        /// The offending value, formatted.
        value: String,
        /// The allowed range, in words.
        allowed: String,
    },
    /// A data file is malformed: the first problem found, with its place.
    #[error("{}", format_location(file, *line, column, message))]
    Format {
        /// The file.
        file: PathBuf,
        /// 1-based line (CSV: the header is line 1) or row (NPY: 1-based data row; 0 = header).
        line: usize,
        /// Column name (and index), or `-` when the whole row or file is concerned.
        column: String,
        /// What is wrong.
        message: String,
    },
    /// Reading or writing a file failed.
    #[error("I/O on {}: {message}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The operating-system message.
        message: String,
    },
    /// An error found in a file the user gave (a config, a masks file): the file, then the
    /// error.
    #[error("{}: {error}", file.display())]
    InFile {
        /// The file.
        file: PathBuf,
        /// What is wrong in it.
        error: Box<SynthError>,
    },
    /// An output directory already holds files and replacing them was not asked for.
    #[error(
        "{} is not empty ({found}); pass --force to replace the dataset files in it (only files \
         adacred writes are replaced or removed), or choose another directory",
        dir.display()
    )]
    OutputNotEmpty {
        /// The directory.
        dir: PathBuf,
        /// What is in it (the first names).
        found: String,
    },
    /// A dataset directory whose last write did not finish (see `io::dir::Manifest`).
    #[error("{}: incomplete dataset: {message}", dir.display())]
    Incomplete {
        /// The directory.
        dir: PathBuf,
        /// What was found and what to do.
        message: String,
    },
    /// A numerical procedure failed (eigenvalues, factorization).
    #[error("numerical: {0}")]
    Numerical(String),
    /// An error of the causal vocabulary (masks validation, lagged data construction).
    #[error(transparent)]
    Causal(#[from] CausalError),
}

impl SynthError {
    /// Shorthand for [`SynthError::InvalidConfig`].
    pub fn config(
        field: impl Into<String>,
        value: impl ToString,
        allowed: impl Into<String>,
    ) -> Self {
        SynthError::InvalidConfig {
            field: field.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }

    /// Shorthand for [`SynthError::Io`].
    pub fn io(path: impl Into<PathBuf>, e: impl std::fmt::Display) -> Self {
        SynthError::Io {
            path: path.into(),
            message: e.to_string(),
        }
    }
}

/// `file: line L, column C: message`, leaving out what is not known (line 0 = the whole file
/// or its header, column `-` = the whole row).
fn format_location(file: &std::path::Path, line: usize, column: &str, message: &str) -> String {
    match (line, column) {
        (0, "-" | "0" | "") => format!("{}: {message}", file.display()),
        (0, c) => format!("{}: {c}: {message}", file.display()),
        (l, "-" | "") => format!("{}: line {l}: {message}", file.display()),
        (l, c) => format!("{}: line {l}, column {c}: {message}", file.display()),
    }
}

/// Convenience alias.
pub type Result<T> = std::result::Result<T, SynthError>;
