//! Atomic file writes: write to a temporary file in the same directory, fsync it, rename it
//! onto the destination, fsync the directory (the usual POSIX recipe, e.g. `rename(2)` and
//! LWN "Ensuring data reaches disk"): a crash leaves either the old file or the complete new
//! one, never a truncated file.
//!
//! Temporary files are named `.<name>.tmp-<pid>`. They are created like any other file (mode
//! 0666 minus the umask, so 0644 under umask 022); an uncommitted or failed write removes its
//! own, and [`remove_stale_temps`] removes those a killed process left behind.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use crate::error::{Result, SynthError};

/// Size and SHA-256 of a written file (what `manifest.json` records).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileDigest {
    /// Length in bytes.
    pub bytes: u64,
    /// Lower-case hex SHA-256 of the content (as `sha256sum` prints it).
    pub sha256: String,
}

impl FileDigest {
    /// The digest of a byte string.
    pub fn of(bytes: &[u8]) -> Self {
        FileDigest {
            bytes: bytes.len() as u64,
            sha256: hex(&Sha256::digest(bytes)),
        }
    }

    /// The digest of a file on disk, streamed (constant memory).
    ///
    /// # Errors
    /// [`SynthError::Io`] naming the path.
    pub fn of_file(path: &Path) -> Result<Self> {
        let mut f = File::open(path).map_err(|e| SynthError::io(path, e))?;
        let mut h = Sha256::new();
        let bytes = std::io::copy(&mut f, &mut h).map_err(|e| SynthError::io(path, e))?;
        Ok(FileDigest {
            bytes,
            sha256: hex(&h.finalize()),
        })
    }
}

/// Lower-case hex of a finished SHA-256 (as `sha256sum` prints it).
pub(crate) fn sha256_hex(h: Sha256) -> String {
    hex(&h.finalize())
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// The temporary name `.<name>.tmp-<pid>` next to `dest`.
fn temp_path(dest: &Path) -> Result<PathBuf> {
    let name = dest
        .file_name()
        .ok_or_else(|| SynthError::io(dest, "not a file path"))?
        .to_string_lossy()
        .into_owned();
    Ok(dest.with_file_name(format!(".{name}.tmp-{}", std::process::id())))
}

/// The process id in a temporary name `.<name>.tmp-<pid>`, if `file_name` is one.
pub fn temp_owner(file_name: &str) -> Option<u32> {
    let rest = file_name.strip_prefix('.')?;
    let (_, pid) = rest.rsplit_once(".tmp-")?;
    pid.parse().ok()
}

/// Whether process `pid` is alive. On Linux this reads `/proc`; where that is not available,
/// every process counts as alive (nothing is removed that might still be written).
pub fn process_alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    let proc = Path::new("/proc");
    if !proc.join("self").exists() {
        return true;
    }
    proc.join(pid.to_string()).exists()
}

/// Removes the temporary files (`.<name>.tmp-<pid>`) in `dir` whose writing process is dead,
/// e.g. left by a SIGKILL; returns the removed paths. A missing directory is not an error.
///
/// # Errors
/// [`SynthError::Io`] if the directory cannot be listed or a stale file cannot be removed.
pub fn remove_stale_temps(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(SynthError::io(dir, e)),
    };
    let mut removed = Vec::new();
    for e in entries {
        let e = e.map_err(|e| SynthError::io(dir, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(pid) = temp_owner(&name)
            && !process_alive(pid)
            && e.file_type().is_ok_and(|t| t.is_file())
        {
            let p = e.path();
            std::fs::remove_file(&p).map_err(|err| SynthError::io(&p, err))?;
            removed.push(p);
        }
    }
    removed.sort();
    Ok(removed)
}

/// A file that appears at its destination only when [`AtomicFile::commit`] succeeds; dropped
/// uncommitted (or failing to commit), the temporary file is removed. It hashes what it is
/// given, so the commit returns the file's [`FileDigest`] without reading it back.
#[derive(Debug)]
pub struct AtomicFile {
    dest: PathBuf,
    tmp: PathBuf,
    w: Option<BufWriter<File>>,
    hash: Sha256,
    bytes: u64,
}

impl AtomicFile {
    /// Creates `.<name>.tmp-<pid>` next to `dest`.
    ///
    /// # Errors
    /// [`SynthError::Io`] naming the path.
    pub fn create(dest: &Path) -> Result<Self> {
        let tmp = temp_path(dest)?;
        let f = File::create(&tmp).map_err(|e| SynthError::io(&tmp, e))?;
        Ok(AtomicFile {
            dest: dest.to_path_buf(),
            tmp,
            w: Some(BufWriter::with_capacity(1 << 20, f)),
            hash: Sha256::new(),
            bytes: 0,
        })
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
        let w = self.w.as_mut().expect("writer present until commit");
        w.write_all(bytes)
            .map_err(|e| SynthError::io(&self.dest, e))?;
        self.hash.update(bytes);
        self.bytes += bytes.len() as u64;
        Ok(())
    }

    /// Flushes and fsyncs the temporary file, renames it onto the destination and fsyncs the
    /// directory, so the new name survives a crash too. On failure the temporary file is
    /// removed.
    ///
    /// # Errors
    /// [`SynthError::Io`].
    pub fn commit(mut self) -> Result<FileDigest> {
        let w = self.w.take().expect("not yet committed");
        let tmp = self.tmp.clone();
        let result = (|| {
            let f = w
                .into_inner()
                .map_err(|e| SynthError::io(&self.dest, e.error()))?;
            f.sync_all().map_err(|e| SynthError::io(&tmp, e))?;
            drop(f);
            std::fs::rename(&tmp, &self.dest).map_err(|e| SynthError::io(&self.dest, e))?;
            sync_parent(&self.dest)
        })();
        if result.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        result?;
        Ok(FileDigest {
            bytes: self.bytes,
            sha256: hex(&std::mem::take(&mut self.hash).finalize()),
        })
    }

    /// Drops the writer without removing the temporary file: what a killed process leaves
    /// behind (used by the fault-injection hook to simulate a crash).
    pub(crate) fn abandon(mut self) {
        self.w = None;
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
pub(crate) fn sync_parent(path: &Path) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    sync_dir(dir)
}

/// Fsyncs a directory (a no-op where directories cannot be opened).
pub(crate) fn sync_dir(dir: &Path) -> Result<()> {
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
    f.commit().map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temp_names_parse_and_dead_owners_are_cleaned() {
        assert_eq!(temp_owner(".trajectories.csv.tmp-1234"), Some(1234));
        assert_eq!(temp_owner("trajectories.csv"), None);
        assert_eq!(temp_owner(".x.tmp-abc"), None);
        let dir = tempfile::tempdir().unwrap();
        // a pid far above pid_max (2^22) cannot be alive
        let dead = dir.path().join(".trajectories.csv.tmp-4000000000");
        let mine = dir
            .path()
            .join(format!(".config.json.tmp-{}", std::process::id()));
        std::fs::write(&dead, b"x").unwrap();
        std::fs::write(&mine, b"x").unwrap();
        let removed = remove_stale_temps(dir.path()).unwrap();
        if Path::new("/proc/self").exists() {
            assert_eq!(removed, vec![dead.clone()]);
            assert!(!dead.exists());
        }
        assert!(mine.exists(), "a live writer's temp file is kept");
    }

    #[test]
    fn digest_of_bytes_and_of_file_agree_and_commit_reports_it() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.bin");
        let mut f = AtomicFile::create(&p).unwrap();
        f.write_all(b"hello ").unwrap();
        f.write_all(b"world").unwrap();
        let d = f.commit().unwrap();
        assert_eq!(d, FileDigest::of(b"hello world"));
        assert_eq!(d, FileDigest::of_file(&p).unwrap());
        // sha256("hello world"), as sha256sum prints it
        assert_eq!(
            d.sha256,
            "b94d27b9934d3e08a52e52d7da7dabfac484efe37a5380ee9088f7ace2efcde9"
        );
    }

    #[test]
    fn a_failed_commit_leaves_no_temp_file() {
        let dir = tempfile::tempdir().unwrap();
        // the destination is a non-empty directory: rename(2) fails
        let dest = dir.path().join("busy");
        std::fs::create_dir(&dest).unwrap();
        std::fs::write(dest.join("x"), b"x").unwrap();
        let mut f = AtomicFile::create(&dest).unwrap();
        f.write_all(b"data").unwrap();
        assert!(f.commit().is_err());
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("busy")]);
    }

    #[cfg(unix)]
    #[test]
    fn files_are_created_with_the_umask_mode() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.json");
        write_atomic(&p, b"{}").unwrap();
        let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
        // a normal File::create gives the same mode (0666 minus the process umask)
        let q = dir.path().join("plain");
        File::create(&q).unwrap();
        let plain = std::fs::metadata(&q).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, plain);
    }
}
