//! Dataset I/O (docs/THEORY.md, Definitions "Files"): a dataset directory holds
//!
//! | file | content |
//! |---|---|
//! | `config.json` | the [`crate::GeneratorConfig`] (seed included) |
//! | `masks.json` | the true [`adacred_causal::Masks`] |
//! | `weights.json` | the true [`crate::Weights`] |
//! | `trajectories.csv` | header `episode,t,g0..,a0..,r`, floats in shortest round-trip form |
//! | `trajectories.npy` | the same table as a little-endian f64 array (rows × (d+m+3)) |
//! | `trajectories.columns.json` | the column names of the NPY array |
//! | `episodes.json` | id, first t, length and kind of every episode |
//! | `observations.npy` / `observations.json` | rendered observations and their layout (when stored) |
//!
//! | `manifest.json` | size and SHA-256 of every file above, written last ([`dir::Manifest`]) |
//!
//! One of the two trajectory files may be left out ([`dir::TrajectoryFormat`], `adacred
//! generate --format csv|npy|both`; the NPY's `.columns.json` goes with it): readers take the
//! CSV when it is there, the NPY otherwise.
//!
//! Every file is written atomically (temp file + rename), and the directory as a whole: a
//! write marks `manifest.json` incomplete, renames its files into place, then writes the
//! complete manifest, so a reader sees the old dataset or the new one, or refuses an
//! interrupted write; never a mix. Readers validate everything and report the file, line/row
//! and column of the first problem. A UTF-8 byte-order mark at the start of a text file is
//! accepted.

pub mod atomic;
pub(crate) mod chunks;
pub mod csv;
pub mod dir;
#[doc(hidden)]
pub mod fault;
pub mod load;
pub mod npy;
pub(crate) mod rows;
pub mod schema;

pub use atomic::{AtomicFile, FileDigest, remove_stale_temps, write_atomic};
pub use rows::MAX_MAGNITUDE;

/// `s` without a leading UTF-8 byte-order mark (as some Windows editors and Excel write).
pub fn strip_bom(s: &str) -> &str {
    s.strip_prefix('\u{feff}').unwrap_or(s)
}

/// Parses JSON text of `file` into `T`: errors are [`crate::SynthError::Format`] with the
/// file, serde's line and column, and the path of the offending field (`structure.d`,
/// `g_to_r[2]`), which serde's own message omits for type errors.
///
/// # Errors
/// [`crate::SynthError::Format`].
pub fn parse_json<T: serde::de::DeserializeOwned>(
    file: &std::path::Path,
    text: &str,
) -> crate::Result<T> {
    let text = strip_bom(text);
    let format = |line: usize, column: usize, message: String| crate::SynthError::Format {
        file: file.to_path_buf(),
        line,
        column: column.to_string(),
        message,
    };
    let de = &mut serde_json::Deserializer::from_str(text);
    let value: T = serde_path_to_error::deserialize(&mut *de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let message = if path == "." {
            inner.to_string()
        } else {
            format!("field `{path}`: {inner}")
        };
        format(inner.line(), inner.column(), message)
    })?;
    de.end()
        .map_err(|e| format(e.line(), e.column(), e.to_string()))?;
    Ok(value)
}

/// Parses TOML text of `file` into `T`, as [`parse_json`] does JSON (line and column from the
/// TOML parser's span, in the user's file).
///
/// # Errors
/// [`crate::SynthError::Format`].
pub fn parse_toml<T: serde::de::DeserializeOwned>(
    file: &std::path::Path,
    text: &str,
) -> crate::Result<T> {
    let text = strip_bom(text);
    let format = |e: &toml::de::Error, message: String| {
        let (line, column) = e
            .span()
            .map(|s| line_column(text, s.start))
            .unwrap_or((0, 0));
        crate::SynthError::Format {
            file: file.to_path_buf(),
            line,
            column: column.to_string(),
            message,
        }
    };
    let de =
        toml::de::Deserializer::parse(text).map_err(|e| format(&e, e.message().to_string()))?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let message = if path == "." {
            inner.message().to_string()
        } else {
            format!("field `{path}`: {}", inner.message())
        };
        format(&inner, message)
    })
}

/// 1-based (line, column) of byte offset `at` in `text`.
fn line_column(text: &str, at: usize) -> (usize, usize) {
    let before = &text[..at.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}
