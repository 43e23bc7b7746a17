//! Dataset I/O (DESIGN §3 "Files"): a dataset directory holds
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
//! Every file is written atomically (temp file + rename), and the directory as a whole: a
//! write marks `manifest.json` incomplete, renames its files into place, then writes the
//! complete manifest, so a reader sees the old dataset or the new one, or refuses an
//! interrupted write; never a mix. Readers validate everything and report the file, line/row
//! and column of the first problem. A UTF-8 byte-order mark at the start of a text file is
//! accepted.

pub mod atomic;
pub mod csv;
pub mod dir;
#[doc(hidden)]
pub mod fault;
pub mod load;
pub mod npy;
mod rows;

pub use atomic::{AtomicFile, FileDigest, remove_stale_temps, write_atomic};
pub use rows::MAX_MAGNITUDE;

/// `s` without a leading UTF-8 byte-order mark (as some Windows editors and Excel write).
pub fn strip_bom(s: &str) -> &str {
    s.strip_prefix('\u{feff}').unwrap_or(s)
}
