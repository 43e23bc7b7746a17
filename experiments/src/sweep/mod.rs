//! Experiment sweeps: grids (JSON/TOML), typed cells ([`CellSpec`] → [`CellResult`]),
//! resumable parallel runs appending JSONL ([`SweepLine`]), shards for job arrays, and merging.

pub mod cell;
pub mod grid;
pub mod result;
pub mod runner;

pub use cell::{CellSpec, Learner, Mechanism, Noise, check_grid, run_cell};
pub use grid::{Cell, EXAMPLE_GRID_TOML, Grid, Shard};
pub use result::{CellResult, Counts, SweepLine};
pub use runner::{SweepSummary, merge_shards, read_results, run_sweep};
