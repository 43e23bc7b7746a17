//! Large sequential reads for the NPY scanner: a read-ahead thread fills 4096-byte aligned
//! chunks (and hashes them) while the caller consumes the previous one, so reading, hashing
//! and the caller's work overlap. Files of at least [`DIRECT_MIN_BYTES`] are opened with
//! `O_DIRECT` on Linux: an 8 GB trajectories file read once is not copied through the page
//! cache (whose page fills cost CPU the covariance needs). Where the file system refuses
//! `O_DIRECT` the reads fall back to buffered ones, with the same bytes. The price: a large
//! file the page cache already holds is read from disk again; the read-ahead overlaps that
//! with the caller's work, which at d = 1000 consumes the 8 GB in about 50 s (160 MB/s, a
//! quarter of the project VM's disk).

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use crate::error::{Result, SynthError};

/// Files this large are read with `O_DIRECT` (Linux): on the cold 8 GB d = 1000 file the page
/// cache's fills cost 6.0–7.6 s of system time against 0.4–1.7 s direct, and the run 63–64 s
/// against 50–56 s (docs/BENCHMARKS.md, "Cost growth past d = 50").
pub(crate) const DIRECT_MIN_BYTES: u64 = 1 << 30;

/// The alignment `O_DIRECT` asks of the buffer, the file offset and the length of each read.
const ALIGN: usize = 4096;

/// Bytes per chunk (a multiple of [`ALIGN`]).
pub(crate) const CHUNK_BYTES: usize = 8 << 20;

/// Chunks in flight: one being filled, one queued, one with the caller.
const IN_FLIGHT: usize = 3;

/// One chunk: f64 storage with a window aligned to [`ALIGN`] bytes, so the same bytes are
/// read as a `u8` slice and handed on as `f64` values without a copy.
pub(crate) struct Chunk {
    store: Vec<f64>,
    /// Start of the aligned window, in values.
    off: usize,
    /// Window length, in values.
    len: usize,
    /// File offset of the window's first byte.
    pub(crate) pos: u64,
    /// Bytes of the window that hold file data.
    pub(crate) filled: usize,
}

impl Chunk {
    fn new(bytes: usize) -> Self {
        let len = bytes / 8;
        let store = vec![0.0f64; len + ALIGN / 8];
        // in elements; `usize::MAX` (allowed by the docs, never seen) disables O_DIRECT below
        let off = store.as_ptr().align_offset(ALIGN).min(ALIGN / 8);
        Chunk {
            store,
            off,
            len,
            pos: 0,
            filled: 0,
        }
    }

    fn aligned(&self) -> bool {
        (self.store[self.off..].as_ptr() as usize).is_multiple_of(ALIGN)
    }

    fn bytes_mut(&mut self) -> &mut [u8] {
        bytemuck::cast_slice_mut(&mut self.store[self.off..self.off + self.len])
    }

    /// The filled bytes.
    pub(crate) fn bytes(&self) -> &[u8] {
        &bytemuck::cast_slice(&self.store[self.off..self.off + self.len])[..self.filled]
    }

    /// The window's values `lo..hi` (value indices from the window's start; the file bytes
    /// read as native `f64`, which is `<f8` on a little-endian host).
    pub(crate) fn values(&self, lo: usize, hi: usize) -> &[f64] {
        &self.store[self.off + lo..self.off + hi]
    }
}

/// The open file and whether its reads bypass the page cache.
struct Source {
    file: File,
    direct: bool,
}

impl Source {
    fn open(path: &Path, direct: bool) -> std::io::Result<Source> {
        #[cfg(target_os = "linux")]
        if direct {
            use std::os::unix::fs::OpenOptionsExt;
            if let Ok(file) = std::fs::OpenOptions::new()
                .read(true)
                .custom_flags(libc::O_DIRECT)
                .open(path)
            {
                return Ok(Source { file, direct: true });
            }
        }
        let _ = direct;
        Ok(Source {
            file: File::open(path)?,
            direct: false,
        })
    }

    /// Fills `buf[..want]` from file offset `pos` (the file's position); fewer bytes only at
    /// the end of the file. A direct read the file system refuses, or a short one that would
    /// leave the next offset unaligned, reopens the file buffered at the same offset.
    fn fill(
        &mut self,
        path: &Path,
        buf: &mut [u8],
        want: usize,
        pos: u64,
    ) -> std::io::Result<usize> {
        let mut filled = 0;
        while filled < want {
            let end = if self.direct {
                // O_DIRECT lengths are whole blocks; the last read may pass the end of file
                (want.next_multiple_of(ALIGN)).min(buf.len())
            } else {
                want
            };
            match self.file.read(&mut buf[filled..end]) {
                Ok(0) => break,
                Ok(k) => {
                    filled += k;
                    if self.direct && filled < want && !filled.is_multiple_of(ALIGN) {
                        self.buffered(path, pos + filled as u64)?;
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) if self.direct && e.kind() == std::io::ErrorKind::InvalidInput => {
                    self.buffered(path, pos + filled as u64)?;
                }
                Err(e) => return Err(e),
            }
        }
        Ok(filled.min(want))
    }

    fn buffered(&mut self, path: &Path, at: u64) -> std::io::Result<()> {
        let mut file = File::open(path)?;
        file.seek(SeekFrom::Start(at))?;
        *self = Source {
            file,
            direct: false,
        };
        Ok(())
    }
}

/// Reads bytes `0..len` of `path` in chunks of `chunk_bytes` (a multiple of 4096) on a
/// read-ahead thread, which also feeds `hash` every byte in order, and hands each chunk to
/// `each` in file order. `direct` asks for `O_DIRECT` (see the module docs).
///
/// # Errors
/// [`SynthError::Io`] (also for a file shorter than `len`: it shrank while being read);
/// errors of `each`, which stop the reads.
pub(crate) fn scan_chunks(
    path: &Path,
    len: u64,
    direct: bool,
    chunk_bytes: usize,
    hash: Option<&mut sha2::Sha256>,
    mut each: impl FnMut(&Chunk) -> Result<()>,
) -> Result<()> {
    use std::sync::mpsc::{channel, sync_channel};
    debug_assert!(chunk_bytes > 0 && chunk_bytes.is_multiple_of(ALIGN));
    // a small file gets one buffer of its own size, not 8 MB
    let chunk_bytes = chunk_bytes
        .min(usize::try_from(len).map_or(chunk_bytes, |l| l.next_multiple_of(ALIGN).max(ALIGN)));
    let mut source = Source::open(path, direct).map_err(|e| SynthError::io(path, e))?;
    let (full_tx, full_rx) = sync_channel::<Result<Chunk>>(1);
    let (back_tx, back_rx) = channel::<Chunk>();
    std::thread::scope(|scope| {
        // owned here, so an early return drops them and a blocked reader wakes and ends
        let (full_rx, back_tx) = (full_rx, back_tx);
        scope.spawn(move || {
            use sha2::Digest;
            let mut hash = hash;
            let mut made = 0;
            let mut pos = 0u64;
            while pos < len {
                let mut c = match back_rx.try_recv() {
                    Ok(c) => c,
                    Err(_) if made < IN_FLIGHT => {
                        made += 1;
                        let c = Chunk::new(chunk_bytes);
                        if source.direct
                            && !c.aligned()
                            && let Err(e) = source.buffered(path, pos)
                        {
                            let _ = full_tx.send(Err(SynthError::io(path, e)));
                            return;
                        }
                        c
                    }
                    Err(_) => match back_rx.recv() {
                        Ok(c) => c,
                        // the caller stopped (an error of `each`)
                        Err(_) => return,
                    },
                };
                let want = (len - pos).min(chunk_bytes as u64) as usize;
                let got = match source.fill(path, c.bytes_mut(), want, pos) {
                    Ok(n) if n == want => n,
                    Ok(n) => {
                        let _ = full_tx.send(Err(SynthError::io(
                            path,
                            format!(
                                "the file ended at byte {}, short of the {len} bytes its \
                                 header's shape needs (it shrank while being read?)",
                                pos + n as u64
                            ),
                        )));
                        return;
                    }
                    Err(e) => {
                        let _ = full_tx.send(Err(SynthError::io(path, e)));
                        return;
                    }
                };
                c.pos = pos;
                c.filled = got;
                if let Some(h) = hash.as_deref_mut() {
                    h.update(c.bytes());
                }
                pos += got as u64;
                if full_tx.send(Ok(c)).is_err() {
                    return;
                }
            }
        });
        for c in full_rx.iter() {
            let c = c?;
            each(&c)?;
            // the reader may have finished: a chunk it never takes back is just dropped
            let _ = back_tx.send(c);
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::npy::{npy_header, scan_npy_values_with};
    use sha2::Digest;

    /// A file of `prefix` then `values` as `<f8`: the bytes and the values.
    fn file_with(prefix: &[u8], values: &[f64]) -> (tempfile::NamedTempFile, Vec<u8>) {
        let mut bytes = prefix.to_vec();
        for v in values {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        let f = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(f.path(), &bytes).unwrap();
        (f, bytes)
    }

    /// Every value once, in order, and the hash of every byte, for both read paths, chunk
    /// sizes below, at and above the file, and data starting inside the first chunk.
    #[test]
    fn both_read_paths_hand_on_every_value_in_order_and_hash_every_byte() {
        // 3 rows × 1500 columns: 36 000 data bytes, chunks of 4096 split rows and values
        let (rows, cols) = (3, 1500);
        let values: Vec<f64> = (0..rows * cols).map(|i| i as f64 * 0.5 - 7.25).collect();
        let header = npy_header(rows, cols);
        let (f, bytes) = file_with(&header, &values);
        let want_hash = sha2::Sha256::digest(&bytes);
        for direct in [false, true] {
            for chunk in [ALIGN, 3 * ALIGN, 16 * ALIGN] {
                let mut seen = Vec::new();
                let mut calls = 0;
                let mut h = sha2::Sha256::default();
                let layout = (rows, cols, header.len() as u64);
                scan_npy_values_with(f.path(), layout, Some(&mut h), direct, chunk, |v| {
                    calls += 1;
                    seen.extend_from_slice(v);
                    Ok(())
                })
                .unwrap();
                assert_eq!(seen, values, "direct {direct}, chunk {chunk}");
                assert_eq!(h.finalize(), want_hash, "direct {direct}, chunk {chunk}");
                assert_eq!(calls, bytes.len().div_ceil(chunk), "one call per chunk");
            }
        }
    }

    /// A header whose length is not a multiple of 8 (numpy never writes one): values that
    /// straddle two chunks are decoded whole.
    #[test]
    fn an_odd_header_is_decoded_across_chunk_boundaries() {
        let values: Vec<f64> = (0..2000).map(|i| (i as f64).sqrt()).collect();
        let (f, _) = file_with(&[7u8; 13], &values);
        for direct in [false, true] {
            let mut seen = Vec::new();
            scan_npy_values_with(f.path(), (1000, 2, 13), None, direct, ALIGN, |v| {
                seen.extend_from_slice(v);
                Ok(())
            })
            .unwrap();
            assert_eq!(seen, values, "direct {direct}");
        }
    }

    /// A file shorter than its layout says is an I/O error naming where it ended.
    #[test]
    fn a_file_that_ends_early_is_an_error_naming_the_offset() {
        let (f, bytes) = file_with(&[0u8; 64], &[1.0; 100]);
        for direct in [false, true] {
            let err = scan_npy_values_with(f.path(), (200, 1, 64), None, direct, ALIGN, |_| Ok(()))
                .unwrap_err()
                .to_string();
            assert!(
                err.contains(&format!("ended at byte {}", bytes.len())) && err.contains("shrank"),
                "{err}"
            );
        }
    }

    /// An error of the consumer stops the reads (no deadlock on the full queue) and is the
    /// one returned.
    #[test]
    fn an_error_of_the_consumer_stops_the_reader_and_is_returned() {
        let (f, _) = file_with(&[0u8; 64], &vec![2.0; 40_000]);
        for direct in [false, true] {
            let mut calls = 0;
            let err = scan_npy_values_with(f.path(), (40_000, 1, 64), None, direct, ALIGN, |_| {
                calls += 1;
                if calls == 2 {
                    Err(SynthError::io("<consumer>", "stop here"))
                } else {
                    Ok(())
                }
            })
            .unwrap_err();
            assert!(err.to_string().contains("stop here"), "{err}");
            assert_eq!(calls, 2);
        }
    }
}
