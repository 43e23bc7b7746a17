//! `trajectories.csv`: header `episode,t,g0..g{d-1},a0..a{m-1},r`; one row per (episode, t).
//!
//! Floats are written in shortest round-trip form (ryu), so reading gives back the identical
//! f64; discrete action codes and the episode / t columns are written as integers. The reader
//! accepts any float formatting (`1`, `1.0`, `1e0`, `1.000000000000000000e+00` from
//! `numpy.savetxt`), CRLF line ends, blank lines and a UTF-8 byte-order mark.

use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::path::Path;

use crate::dataset::{Dataset, EpisodeInfo, column_names};
use crate::error::{Result, SynthError};
use crate::io::rows::{Assembler, parse_header};

/// The header line (with newline).
pub fn csv_header(d: usize, m: usize) -> String {
    let mut s = column_names(d, m).join(",");
    s.push('\n');
    s
}

/// Appends the rows of one episode (`g`: T×d, `a`: T×m, `r`: T) to `out`.
#[allow(clippy::too_many_arguments)]
pub fn csv_rows(
    out: &mut Vec<u8>,
    info: &EpisodeInfo,
    g: &[f64],
    a: &[f64],
    r: &[f64],
    d: usize,
    m: usize,
    discrete: bool,
) {
    let mut fb = ryu::Buffer::new();
    let mut ib = itoa::Buffer::new();
    let id = ib.format(info.id).to_owned();
    for t in 0..r.len() {
        out.extend_from_slice(id.as_bytes());
        out.push(b',');
        out.extend_from_slice(ib.format(info.t0 + t as i64).as_bytes());
        for &x in &g[t * d..(t + 1) * d] {
            out.push(b',');
            out.extend_from_slice(fb.format_finite(x).as_bytes());
        }
        for &x in &a[t * m..(t + 1) * m] {
            out.push(b',');
            if discrete {
                out.extend_from_slice(ib.format(x as i64).as_bytes());
            } else {
                out.extend_from_slice(fb.format_finite(x).as_bytes());
            }
        }
        out.push(b',');
        out.extend_from_slice(fb.format_finite(r[t]).as_bytes());
        out.push(b'\n');
    }
}

impl Dataset {
    /// Writes the trajectories as CSV to any writer.
    ///
    /// # Errors
    /// [`SynthError::Io`] (path `<writer>`).
    pub fn write_csv_to(&self, w: &mut impl Write) -> Result<()> {
        let io = |e: std::io::Error| SynthError::io("<writer>", e);
        w.write_all(csv_header(self.d(), self.m()).as_bytes())
            .map_err(io)?;
        let mut buf = Vec::with_capacity(1 << 16);
        for e in self.iter_episodes() {
            buf.clear();
            csv_rows(
                &mut buf,
                &e.info,
                e.latents(),
                e.actions(),
                e.rewards(),
                self.d(),
                self.m(),
                self.action_levels().is_some(),
            );
            w.write_all(&buf).map_err(io)?;
        }
        Ok(())
    }

    /// Reads a trajectory CSV alone (no truth): the header fixes d and m; `action_levels =
    /// Some(K)` declares discrete actions (codes validated), `None` continuous.
    ///
    /// # Errors
    /// [`SynthError::Io`] if the file cannot be read; [`SynthError::Format`] with the file, the
    /// 1-based line and the column of the first problem: a wrong header, a row with the wrong
    /// number of fields, a value that is not a number or not finite, a non-integral episode id
    /// or t, t not increasing by 1 within an episode, an episode whose rows are not contiguous,
    /// an invalid discrete action code, or no data row at all.
    ///
    /// ```
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// use adacred_synthetic::Dataset;
    /// let dir = tempfile::tempdir()?;
    /// let p = dir.path().join("x.csv");
    /// std::fs::write(&p, "episode,t,g0,a0,r\n0,0,1.5,0,0\n0,1,2.0e-1,1,3\n0,3,1,1,1\n")?;
    /// let err = Dataset::read_csv(&p, None).unwrap_err().to_string();
    /// assert!(err.contains("line 4") && err.contains("t (#1)"), "{err}");
    /// # Ok(()) }
    /// ```
    pub fn read_csv(path: &Path, action_levels: Option<usize>) -> Result<Dataset> {
        let asm = scan_csv(path, action_levels, true, None, |_, _| Ok(()))?;
        asm.into_dataset(action_levels)
    }
}

/// Reads a trajectories CSV row by row: validates the header and every row (as
/// [`Dataset::read_csv`]) and calls `each` with the assembler and the row's d + m + 3 values after validation. The
/// returned assembler holds the values when `store` (else only the episodes); `hash`, when
/// given, sees every byte of the file.
///
/// # Errors
/// [`SynthError::Io`], [`SynthError::Format`] naming the line and column; errors of `each`.
pub(crate) fn scan_csv(
    path: &Path,
    action_levels: Option<usize>,
    store: bool,
    mut hash: Option<&mut sha2::Sha256>,
    mut each: impl FnMut(&Assembler, &[f64]) -> Result<()>,
) -> Result<Assembler> {
    use sha2::Digest;
    let f = File::open(path).map_err(|e| SynthError::io(path, e))?;
    let mut rd = BufReader::with_capacity(1 << 20, f);
    let mut line = String::new();
    let fmt = |line: usize, column: &str, message: String| SynthError::Format {
        file: path.to_path_buf(),
        line,
        column: column.into(),
        message,
    };
    let n = rd
        .read_line(&mut line)
        .map_err(|e| SynthError::io(path, e))?;
    if n == 0 {
        return Err(fmt(1, "-", "empty file: expected a header".into()));
    }
    if let Some(h) = hash.as_deref_mut() {
        h.update(line.as_bytes());
    }
    let names: Vec<String> = crate::io::strip_bom(&line)
        .trim_end_matches(['\n', '\r'])
        .split(',')
        .map(|s| s.trim().trim_matches('"').to_string())
        .collect();
    let (d, m) = parse_header(path, &names)?;
    let p = d + m + 3;
    let mut asm = if store {
        let mut a = Assembler::new(path, d, m, action_levels);
        if let Ok(meta) = std::fs::metadata(path) {
            // ~ (p · 20 bytes) per row: reserve close to the final size, never more than 2×
            a.reserve((meta.len() as usize / (p * 20)).max(16));
        }
        a
    } else {
        Assembler::validating(path, d, m, action_levels)
    };
    let mut values = vec![0.0; p];
    let mut lineno = 1;
    loop {
        line.clear();
        let n = rd
            .read_line(&mut line)
            .map_err(|e| SynthError::io(path, e))?;
        if n == 0 {
            break;
        }
        if let Some(h) = hash.as_deref_mut() {
            h.update(line.as_bytes());
        }
        lineno += 1;
        let s = line.trim_end_matches(['\n', '\r']);
        if s.trim().is_empty() {
            continue;
        }
        let mut count = 0;
        for (j, field) in s.split(',').enumerate() {
            if j >= p {
                count = j + 1;
                continue;
            }
            let field = field.trim();
            values[j] = field
                .parse::<f64>()
                .map_err(|_| asm.error(lineno, Some(j), format!("`{field}` is not a number")))?;
            count = j + 1;
        }
        if count != p {
            return Err(asm.error(
                lineno,
                None,
                format!("row has {count} fields, the header has {p}"),
            ));
        }
        asm.push(lineno, &values)?;
        each(&asm, &values)?;
    }
    if asm.rows() == 0 {
        return Err(fmt(lineno, "-", "no data rows after the header".into()));
    }
    Ok(asm)
}
