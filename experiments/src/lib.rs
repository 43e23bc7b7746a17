//! # adacred-experiments
//!
//! The application layer of adacred, built on the library crates: the stages of
//! `adacred verify` ([`verify`]) and its report directory ([`report`]), experiment sweeps
//! ([`sweep`]), figures ([`plot`]) and the live errata catalogue ([`errata`]). Every fallible
//! function returns [`ExperimentsError`] ([`error`]).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod errata;
pub mod error;
pub mod export;
pub mod jobs;
pub mod model_run;
pub mod plot;
pub mod report;
pub mod score;
pub mod sweep;
pub mod verify;

use std::path::Path;

pub use error::{ExperimentsError, Result};

/// Writes `bytes` to `path` atomically, with the workspace's one atomic writer
/// ([`adacred_synthetic::io::write_atomic`]: a temporary file in the same directory, then
/// rename).
///
/// # Errors
/// I/O errors, naming the path ([`ExperimentsError::Synth`]).
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<()> {
    Ok(adacred_synthetic::io::write_atomic(path, bytes)?)
}
