//! The crate's one error type.

use std::path::PathBuf;

/// Every fallible operation of `adacred-model` returns this error.
///
/// Variants carry the offending field, value, step or path so that the message alone says what
/// to fix.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A tensor operation failed inside candle.
    #[error("candle: {0}")]
    Candle(#[from] candle_core::Error),
    /// A configuration field is outside its allowed range.
    #[error("config field `{field}` = {value}: allowed {allowed}")]
    Config {
        /// Field name as written in the JSON config.
        field: &'static str,
        /// The offending value, formatted.
        value: String,
        /// The allowed range, in words.
        allowed: String,
    },
    /// The data cannot be used (wrong shapes, non-finite values, too short episodes, ...).
    #[error("data: {0}")]
    Data(String),
    /// A loss or gradient became NaN/Inf; training stopped and the last good checkpoint is kept.
    #[error("non-finite {what} at step {step} (last good checkpoint kept)")]
    NonFinite {
        /// The optimizer step (1-based) whose loss or gradient was not finite.
        step: usize,
        /// Which quantity (e.g. "loss", "gradient norm").
        what: String,
    },
    /// File-system error.
    #[error("io {path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A checkpoint or run directory is unreadable or does not match the model.
    #[error("checkpoint {path}: {why}")]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
    /// A run directory lacks a file that the reader needs.
    #[error("run directory {dir}: missing {file} ({why})")]
    RunIncomplete {
        /// The run directory.
        dir: PathBuf,
        /// The missing file's name.
        file: &'static str,
        /// Who writes that file.
        why: &'static str,
    },
    /// JSON (config, summary) serialization failed.
    #[error("json: {0}")]
    Json(#[from] serde_json::Error),
    /// The requested compute device is unavailable.
    #[error("device `{device}`: {why}")]
    Device {
        /// The device as requested.
        device: String,
        /// Why it is unavailable.
        why: String,
    },
    /// An error from the causal vocabulary (lagged data, masks).
    #[error(transparent)]
    Causal(#[from] adacred_causal::CausalError),
    /// An error from the synthetic generator or simulator (rollouts, dataset adapter).
    #[error(transparent)]
    Synthetic(#[from] adacred_synthetic::SynthError),
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, ModelError>;

impl ModelError {
    /// Shorthand for a [`ModelError::Config`] error.
    pub fn config(field: &'static str, value: impl ToString, allowed: impl Into<String>) -> Self {
        ModelError::Config {
            field,
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }

    /// Wraps an I/O error with its path.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        ModelError::Io {
            path: path.into(),
            source,
        }
    }
}
