//! Atomic file writes: write to a temporary file in the same directory, fsync it, rename it
//! onto the destination, fsync the directory (the usual POSIX recipe, e.g. `rename(2)` and
//! LWN "Ensuring data reaches disk"): a crash leaves either the old file or the complete new
//! one, never a truncated file.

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

    /// Flushes and fsyncs the temporary file, renames it onto the destination and fsyncs the
    /// directory, so the new name survives a crash too.
    ///
    /// # Errors
    /// [`SynthError::Io`].
    pub fn commit(mut self) -> Result<()> {
        let w = self.w.take().expect("not yet committed");
        let f = w
            .into_inner()
            .map_err(|e| SynthError::io(&self.dest, e.error()))?;
        f.sync_all().map_err(|e| SynthError::io(&self.tmp, e))?;
        drop(f);
        std::fs::rename(&self.tmp, &self.dest).map_err(|e| SynthError::io(&self.dest, e))?;
        sync_parent(&self.dest)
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

/// Fsyncs the directory holding `path` (a no-op where directories cannot be opened, e.g.
/// Windows).
fn sync_parent(path: &Path) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    match File::open(dir) {
        Ok(d) => d.sync_all().map_err(|e| SynthError::io(dir, e)),
        Err(_) if cfg!(not(unix)) => Ok(()),
        Err(e) => Err(SynthError::io(dir, e)),
    }
}

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, written and
/// fsynced, renamed onto `path`, then the directory fsynced. The one atomic writer of the
/// workspace (the model crate's checkpoint/JSON writers call it).
///
/// # Errors
/// [`SynthError::Io`] naming the path.
///
/// ```
/// let dir = std::env::temp_dir().join(format!("adacred-atomic-doc-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let p = dir.join("a.json");
/// adacred_synthetic::io::write_atomic(&p, b"{}").unwrap();
/// assert_eq!(std::fs::read(&p).unwrap(), b"{}");
/// assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1); // no temporary file left
/// std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes)?;
    f.commit()
}
