//! The crate's one error type.

use std::path::PathBuf;

/// Every fallible operation of `adacred-model` returns this error.
///
/// Variants carry the offending field, value, step or path so that the message alone says what
/// to fix.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A tensor operation failed inside candle. (The message is in the display; no `source()`,
    /// so `{:#}` printing of the chain shows it once.)
    #[error("candle: {0}")]
    Candle(candle_core::Error),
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
    /// A loss, gradient or output became NaN/Inf (raised by the optimizer, the world model and
    /// rollouts; [`train`](crate::train()) reports it as [`ModelError::Diverged`], which says
    /// what is on disk).
    #[error("non-finite {what} at step {step}")]
    NonFinite {
        /// The optimizer step (1-based) whose loss or gradient was not finite.
        step: usize,
        /// Which quantity (e.g. "loss", "gradient norm").
        what: String,
    },
    /// Training stopped at a non-finite loss or gradient; says which checkpoint, if any, is on
    /// disk (nothing of the diverged step is written).
    #[error("non-finite {what} at step {step}: training stopped; {}", on_disk(.checkpoint, .kept))]
    Diverged {
        /// The optimizer step (1-based) whose loss or gradient was not finite.
        step: usize,
        /// Which quantity (e.g. "loss", "gradient norm").
        what: String,
        /// The run's checkpoint file.
        checkpoint: PathBuf,
        /// The step the checkpoint on disk holds (`None`: there is none).
        kept: Option<usize>,
    },
    /// File-system error. (The OS error is in the display and not a `source()`, so printing
    /// the chain shows it once.)
    #[error("io {}: {error}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A run config file is not valid JSON for the [`RunConfig`](crate::RunConfig) schema
    /// (syntax, a mistyped value, an unknown key).
    #[error("config file {} line {line} column {column}: {message}", path.display())]
    ConfigSyntax {
        /// The file.
        path: PathBuf,
        /// 1-based line of the error.
        line: usize,
        /// 1-based column of the error.
        column: usize,
        /// The parser's message (names the unknown key and the keys allowed there).
        message: String,
    },
    /// An error about the content of a file (a config field out of range in a config file).
    #[error("{}: {error}", path.display())]
    InFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        error: Box<ModelError>,
    },
    /// A run would need more memory than the machine has available (checked before anything is
    /// allocated, [`RunConfig::check_memory`](crate::RunConfig::check_memory)).
    #[error(
        "{config}: the run needs about {} (parameters + gradients + AdamW moments + checkpoint \
         buffers {}, activations of one batch {}), more than the {} available \
         ({source_of_available}); reduce model.spatial_dim / model.temporal_dim / model.layers / \
         model.context_len or train.batch_size",
        human_bytes(.estimate),
        human_bytes(.state),
        human_bytes(.activations),
        human_bytes(.available)
    )]
    OutOfMemory {
        /// The config: its file, or a description of an in-memory config.
        config: String,
        /// Estimated bytes in total ([`MemoryEstimate::total`](crate::MemoryEstimate::total)).
        estimate: u64,
        /// Of which parameters, gradients, optimizer moments and checkpoint buffers.
        state: u64,
        /// Of which activations of one batch (forward and backward).
        activations: u64,
        /// Bytes available.
        available: u64,
        /// Where `available` was read (`/proc/meminfo MemAvailable`, a cgroup limit).
        source_of_available: String,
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
    /// JSON (config, summary) serialization failed. (No `source()`: the message is in the
    /// display.)
    #[error("json: {0}")]
    Json(serde_json::Error),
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

impl From<candle_core::Error> for ModelError {
    fn from(e: candle_core::Error) -> Self {
        ModelError::Candle(e)
    }
}

impl From<serde_json::Error> for ModelError {
    fn from(e: serde_json::Error) -> Self {
        ModelError::Json(e)
    }
}

/// What [`ModelError::Diverged`] says is on disk.
fn on_disk(checkpoint: &std::path::Path, kept: &Option<usize>) -> String {
    match kept {
        Some(s) => format!(
            "{} holds step {s} (a rerun resumes there and, being deterministic, meets the same \
             step again: change the config, e.g. lower train.optim.lr)",
            checkpoint.display()
        ),
        None => format!(
            "no checkpoint was written yet ({} does not exist; train.checkpoint_every = 0 writes \
             one only at the end): a rerun starts from scratch and, being deterministic, meets \
             the same step again: change the config, e.g. lower train.optim.lr",
            checkpoint.display()
        ),
    }
}

/// `n` bytes in binary units (`1.5 GiB`).
pub(crate) fn human_bytes(n: &u64) -> String {
    let n = *n;
    const UNITS: [&str; 7] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = n as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{n} B")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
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
    pub fn io(path: impl Into<PathBuf>, error: std::io::Error) -> Self {
        ModelError::Io {
            path: path.into(),
            error,
        }
    }

    /// This error as being about file `path` ([`ModelError::InFile`]); a
    /// [`ModelError::OutOfMemory`] names `path` as its config instead; a
    /// [`ModelError::ConfigSyntax`] or an error already naming a file is returned as is.
    pub fn in_file(self, path: impl Into<PathBuf>) -> Self {
        match self {
            ModelError::OutOfMemory {
                config: _,
                estimate,
                state,
                activations,
                available,
                source_of_available,
            } => ModelError::OutOfMemory {
                config: path.into().display().to_string(),
                estimate,
                state,
                activations,
                available,
                source_of_available,
            },
            e @ (ModelError::ConfigSyntax { .. }
            | ModelError::InFile { .. }
            | ModelError::Io { .. }
            | ModelError::Checkpoint { .. }
            | ModelError::RunIncomplete { .. }) => e,
            e => ModelError::InFile {
                path: path.into(),
                error: Box::new(e),
            },
        }
    }
}
