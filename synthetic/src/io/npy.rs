//! `trajectories.npy` (and `observations.npy`): NPY format 1.0, dtype `<f8`, C order, shape
//! (rows, columns). The writer streams rows after a header that states the final shape; the
//! reader uses `npyz` and validates like the CSV reader.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use crate::dataset::{Dataset, EpisodeInfo};
use crate::error::{Result, SynthError};
use crate::io::rows::{Assembler, parse_header};

/// The NPY 1.0 header for a `<f8` C-order array of shape (rows, cols), padded so the data
/// start at a multiple of 64 bytes (NEP 1 / numpy `format.py`).
pub fn npy_header(rows: usize, cols: usize) -> Vec<u8> {
    let dict = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    let unpadded = 10 + dict.len() + 1;
    let pad = (64 - unpadded % 64) % 64;
    let hlen = dict.len() + pad + 1;
    let mut out = Vec::with_capacity(10 + hlen);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(hlen as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.extend(std::iter::repeat_n(b' ', pad));
    out.push(b'\n');
    out
}

/// Appends the rows of one episode as little-endian f64: episode, t, g.., a.., r.
pub fn npy_rows(
    out: &mut Vec<u8>,
    info: &EpisodeInfo,
    g: &[f64],
    a: &[f64],
    r: &[f64],
    d: usize,
    m: usize,
) {
    for t in 0..r.len() {
        out.extend_from_slice(&(info.id as f64).to_le_bytes());
        out.extend_from_slice(&((info.t0 + t as i64) as f64).to_le_bytes());
        for &x in &g[t * d..(t + 1) * d] {
            out.extend_from_slice(&x.to_le_bytes());
        }
        for &x in &a[t * m..(t + 1) * m] {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out.extend_from_slice(&r[t].to_le_bytes());
    }
}

/// Reads a 2-D `<f8` C-order NPY file: (rows, cols, data).
///
/// # Errors
/// [`SynthError::Io`] / [`SynthError::Format`] (line 0 = header).
pub fn read_npy_matrix(path: &Path) -> Result<(usize, usize, Vec<f64>)> {
    let layout = npy_layout(path)?;
    let mut data = Vec::with_capacity(layout.0 * layout.1);
    scan_npy_values(path, layout, None, |chunk| {
        data.extend_from_slice(chunk);
        Ok(())
    })?;
    Ok((layout.0, layout.1, data))
}

/// Validates the header of a 2-D `<f8` C-order NPY file against its length: (rows, cols,
/// header bytes).
///
/// # Errors
/// [`SynthError::Io`] / [`SynthError::Format`] (line 0 = header).
pub(crate) fn npy_layout(path: &Path) -> Result<(usize, usize, u64)> {
    let f = File::open(path).map_err(|e| SynthError::io(path, e))?;
    let fmt = |message: String| SynthError::Format {
        file: path.to_path_buf(),
        line: 0,
        column: "-".into(),
        message,
    };
    let (header, file_len) = header_len(path)?;
    if file_len < 10 || !file_has_magic(path)? {
        return Err(fmt(
            "not an NPY file (no \\x93NUMPY magic at the start; numpy.save writes one)".into(),
        ));
    }
    if header == 0 || file_len < header {
        return Err(fmt(format!(
            "truncated header: the NPY header needs {} bytes, the file has {file_len}",
            header.max(10)
        )));
    }
    let npy = npyz::NpyFile::new(BufReader::new(f)).map_err(|e| fmt(format!("not NPY: {e}")))?;
    let shape = npy.shape().to_vec();
    if shape.len() != 2 {
        return Err(fmt(format!("shape {shape:?}: expected a 2-D array")));
    }
    if npy.order() != npyz::Order::C {
        return Err(fmt("Fortran order: expected C order".into()));
    }
    let descr = npy.dtype().descr();
    if descr != "'<f8'" {
        return Err(fmt(format!(
            "dtype {descr}: expected '<f8' (little-endian float64; numpy: a.astype('<f8'))"
        )));
    }
    let (rows, cols) = (shape[0] as usize, shape[1] as usize);
    let want = (rows as u64)
        .checked_mul(cols as u64)
        .and_then(|n| n.checked_mul(8))
        .ok_or_else(|| fmt(format!("shape ({rows}, {cols}) is too large")))?;
    let have = file_len.saturating_sub(header);
    if have != want {
        return Err(fmt(format!(
            "{} the header's shape ({rows}, {cols}) needs {want} bytes of data, the file has \
             {have} after its header",
            if have < want {
                "truncated (a write cut short?):"
            } else {
                "trailing bytes:"
            }
        )));
    }
    Ok((rows, cols, header))
}

/// Streams the values of an NPY file validated by [`npy_layout`] (its `layout`) in row-major
/// chunks of whole 8-byte values (at most 8 MB each) to `each`; `hash`, when given, sees every byte
/// of the file. The reads run ahead on their own thread (and bypass the page cache for files
/// of a gigabyte or more: [`crate::io::chunks`]); on a little-endian host with the data at a
/// multiple of 8 bytes (numpy pads headers to 64) the values are handed on in place.
///
/// # Errors
/// [`SynthError::Io`] (also for a file that shrank while being read); errors of `each`.
pub(crate) fn scan_npy_values(
    path: &Path,
    layout: (usize, usize, u64),
    hash: Option<&mut sha2::Sha256>,
    each: impl FnMut(&[f64]) -> Result<()>,
) -> Result<()> {
    let len = layout.2 + (layout.0 * layout.1 * 8) as u64;
    let direct = len >= crate::io::chunks::DIRECT_MIN_BYTES;
    scan_npy_values_with(
        path,
        layout,
        hash,
        direct,
        crate::io::chunks::CHUNK_BYTES,
        each,
    )
}

/// [`scan_npy_values`] with the `O_DIRECT` choice and the chunk size (a multiple of 4096)
/// given: what the tests use to exercise both read paths on small files.
pub(crate) fn scan_npy_values_with(
    path: &Path,
    (rows, cols, header): (usize, usize, u64),
    hash: Option<&mut sha2::Sha256>,
    direct: bool,
    chunk_bytes: usize,
    mut each: impl FnMut(&[f64]) -> Result<()>,
) -> Result<()> {
    let end = header + (rows * cols * 8) as u64;
    if cfg!(target_endian = "little") && header.is_multiple_of(8) {
        return crate::io::chunks::scan_chunks(path, end, direct, chunk_bytes, hash, |c| {
            // the data bytes of this chunk, [header, end) ∩ [pos, pos + filled)
            let from = c.pos.max(header);
            let to = (c.pos + c.filled as u64).min(end);
            if from >= to {
                return Ok(());
            }
            let lo = ((from - c.pos) / 8) as usize;
            let hi = ((to - c.pos) / 8) as usize;
            each(c.values(lo, hi))
        });
    }
    // a header of odd length (or a big-endian host): values are decoded from the bytes
    let mut carry: Vec<u8> = Vec::with_capacity(8);
    let mut vals = Vec::with_capacity(chunk_bytes / 8 + 1);
    crate::io::chunks::scan_chunks(path, end, direct, chunk_bytes, hash, |c| {
        let bytes = c.bytes();
        let skip = header.saturating_sub(c.pos).min(bytes.len() as u64) as usize;
        let mut rest = &bytes[skip..];
        vals.clear();
        if !carry.is_empty() {
            let take = (8 - carry.len()).min(rest.len());
            carry.extend_from_slice(&rest[..take]);
            rest = &rest[take..];
            if carry.len() == 8 {
                vals.push(f64::from_le_bytes(carry[..].try_into().expect("8 bytes")));
                carry.clear();
            }
        }
        let whole = rest.len() / 8 * 8;
        vals.extend(
            rest[..whole]
                .chunks_exact(8)
                .map(|b| f64::from_le_bytes(b.try_into().expect("8-byte chunk"))),
        );
        carry.extend_from_slice(&rest[whole..]);
        if vals.is_empty() {
            return Ok(());
        }
        each(&vals)
    })
}

/// Reads a trajectories NPY row by row: validates the header, the shape against the column
/// names and every row (as [`Dataset::read_npy`]) and calls `each` with the assembler and the row's d + m + 3
/// values after validation; `store` and `hash` as for the CSV scanner.
///
/// # Errors
/// [`SynthError::Io`], [`SynthError::Format`]; errors of `each`.
pub(crate) fn scan_npy(
    path: &Path,
    action_levels: Option<usize>,
    store: bool,
    hash: Option<&mut sha2::Sha256>,
    mut each: impl FnMut(&Assembler, &[f64]) -> Result<()>,
) -> Result<Assembler> {
    let cols_path = path.with_extension("columns.json");
    let text = std::fs::read_to_string(&cols_path).map_err(|e| SynthError::io(&cols_path, e))?;
    let names: Vec<String> =
        serde_json::from_str(crate::io::strip_bom(&text)).map_err(|e| SynthError::Format {
            file: cols_path.clone(),
            line: e.line(),
            column: "-".into(),
            message: format!("expected a JSON array of column names: {e}"),
        })?;
    let (d, m) = parse_header(&cols_path, &names)?;
    let layout = npy_layout(path)?;
    let (rows, cols, _) = layout;
    if cols != d + m + 3 {
        return Err(SynthError::Format {
            file: path.to_path_buf(),
            line: 0,
            column: "-".into(),
            message: format!(
                "{cols} columns, but {} names in {}",
                d + m + 3,
                cols_path.display()
            ),
        });
    }
    if rows == 0 {
        return Err(SynthError::Format {
            file: path.to_path_buf(),
            line: 0,
            column: "-".into(),
            message: "no rows".into(),
        });
    }
    let mut asm = if store {
        let mut a = Assembler::new(path, d, m, action_levels);
        a.reserve(rows);
        a
    } else {
        Assembler::validating(path, d, m, action_levels)
    };
    scan_npy_rows(path, layout, hash, |line, row| {
        asm.push(line, row)?;
        each(&asm, row)
    })?;
    Ok(asm)
}

/// [`scan_npy_values`] row by row: `each(line, row)` for every whole row (line = 1-based row
/// number); a row split across two chunks is carried over.
///
/// # Errors
/// As [`scan_npy_values`]; errors of `each`.
pub(crate) fn scan_npy_rows(
    path: &Path,
    layout: (usize, usize, u64),
    hash: Option<&mut sha2::Sha256>,
    mut each: impl FnMut(usize, &[f64]) -> Result<()>,
) -> Result<()> {
    let cols = layout.1;
    let mut row = Vec::with_capacity(cols);
    let mut line = 0;
    scan_npy_values(path, layout, hash, |chunk| {
        let mut rest = chunk;
        while !rest.is_empty() {
            let take = (cols - row.len()).min(rest.len());
            row.extend_from_slice(&rest[..take]);
            rest = &rest[take..];
            if row.len() == cols {
                line += 1;
                each(line, &row)?;
                row.clear();
            }
        }
        Ok(())
    })
}

/// Whether the file starts with the NPY magic `\x93NUMPY`.
fn file_has_magic(path: &Path) -> Result<bool> {
    use std::io::Read;
    let mut b = [0u8; 6];
    let mut f = File::open(path).map_err(|e| SynthError::io(path, e))?;
    Ok(f.read_exact(&mut b).is_ok() && &b == b"\x93NUMPY")
}

/// (header length, file length) of an NPY file: magic, version, header size (2 bytes in
/// format 1.0, 4 in 2.0 / 3.0), header text (NEP 1).
fn header_len(path: &Path) -> Result<(u64, u64)> {
    use std::io::Read;
    let mut f = File::open(path).map_err(|e| SynthError::io(path, e))?;
    let file_len = f.metadata().map_err(|e| SynthError::io(path, e))?.len();
    let mut b = [0u8; 12];
    let n = f.read(&mut b).map_err(|e| SynthError::io(path, e))?;
    let header = match b[6] {
        1 if n >= 10 => 10 + u16::from_le_bytes([b[8], b[9]]) as u64,
        2 | 3 if n >= 12 => 12 + u32::from_le_bytes([b[8], b[9], b[10], b[11]]) as u64,
        _ => 0,
    };
    Ok((header, file_len))
}

impl Dataset {
    /// Writes the trajectory table as NPY (episode, t, g.., a.., r columns) to any writer.
    ///
    /// # Errors
    /// [`SynthError::Io`] (path `<writer>`).
    pub fn write_npy_to(&self, w: &mut impl std::io::Write) -> Result<()> {
        let io = |e: std::io::Error| SynthError::io("<writer>", e);
        w.write_all(&npy_header(self.n_rows(), self.d() + self.m() + 3))
            .map_err(io)?;
        let mut buf = Vec::with_capacity(1 << 16);
        for e in self.iter_episodes() {
            buf.clear();
            npy_rows(
                &mut buf,
                &e.info,
                e.latents(),
                e.actions(),
                e.rewards(),
                self.d(),
                self.m(),
            );
            w.write_all(&buf).map_err(io)?;
        }
        Ok(())
    }

    /// Reads `trajectories.npy` with its column-name file (`<stem>.columns.json`, a JSON array
    /// of the names `episode, t, g0.., a0.., r`), validating like [`Dataset::read_csv`]
    /// (rows reported 1-based).
    ///
    /// # Errors
    /// [`SynthError::Io`], [`SynthError::Format`].
    pub fn read_npy(path: &Path, action_levels: Option<usize>) -> Result<Dataset> {
        scan_npy(path, action_levels, true, None, |_, _| Ok(()))?.into_dataset(action_levels)
    }
}
