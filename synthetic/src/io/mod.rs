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
//! Every file is written atomically (temp file + rename). Readers validate everything and
//! report the file, line/row and column of the first problem.

pub mod atomic;
pub mod csv;
pub mod dir;
pub mod load;
pub mod npy;
mod rows;

pub use atomic::{AtomicFile, write_atomic};
