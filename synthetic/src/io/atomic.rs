//! Atomic file writes: write to a temporary file in the same directory, then rename.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{Result, SynthError};

/// A file that appears at its destination only when [`AtomicFile::commit`] succeeds; dropped
/// uncommitted, the temporary file is removed.
#[derive(Debug)]
pub struct AtomicFile {
    dest: PathBuf,
    tmp: PathBuf,
    w: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Creates `.<name>.tmp-<pid>` next to `dest`.
    ///
    /// # Errors
    /// [`SynthError::Io`] naming the path.
    pub fn create(dest: &Path) -> Result<Self> {
        let name = dest
            .file_name()
            .ok_or_else(|| SynthError::io(dest, "not a file path"))?
            .to_string_lossy()
            .into_owned();
        let tmp = dest.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
        let f = File::create(&tmp).map_err(|e| SynthError::io(&tmp, e))?;
        Ok(AtomicFile {
            dest: dest.to_path_buf(),
            tmp,
            w: Some(BufWriter::with_capacity(1 << 20, f)),
        })
    }

    /// The buffered writer.
    pub fn writer(&mut self) -> &mut BufWriter<File> {
        self.w.as_mut().expect("writer present until commit")
    }

    /// The destination path.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Writes bytes, mapping errors to [`SynthError::Io`] on the destination.
    ///
    /// # Errors
    /// [`SynthError::Io`].
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<()> {
        let dest = self.dest.clone();
        self.writer()
            .write_all(bytes)
            .map_err(|e| SynthError::io(dest, e))
    }

    /// Flushes and renames the temporary file onto the destination.
    ///
    /// # Errors
    /// [`SynthError::Io`].
    pub fn commit(mut self) -> Result<()> {
        let w = self.w.take().expect("not yet committed");
        let f = w
            .into_inner()
            .map_err(|e| SynthError::io(&self.dest, e.error()))?;
        drop(f);
        std::fs::rename(&self.tmp, &self.dest).map_err(|e| SynthError::io(&self.dest, e))
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.w.is_some() {
            self.w = None;
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `bytes` to `path` atomically.
///
/// # Errors
/// [`SynthError::Io`].
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes)?;
    f.commit()
}
