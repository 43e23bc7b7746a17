//! # adacred-experiments
//!
//! The application layer of adacred, built on the library crates: the stages of
//! `adacred verify` ([`verify`]) and its report directory ([`report`]), experiment sweeps
//! ([`sweep`]), figures ([`plot`]) and the live errata catalogue ([`errata`]).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod errata;
pub mod plot;
pub mod report;
pub mod sweep;
pub mod verify;

use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, fsync, rename.
///
/// # Errors
/// I/O errors, naming the path.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    use anyhow::Context;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let mut tmp = tempfile::NamedTempFile::new_in(dir)
        .with_context(|| format!("creating a temp file in {}", dir.display()))?;
    tmp.write_all(bytes)
        .with_context(|| format!("writing {}", path.display()))?;
    tmp.as_file().sync_all()?;
    tmp.persist(path)
        .with_context(|| format!("renaming into {}", path.display()))?;
    Ok(())
}
