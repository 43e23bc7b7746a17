//! Experiment sweeps: grids (JSON/TOML), resumable parallel runs appending JSONL, shards for job
//! arrays, and merging.

pub mod cell;
pub mod grid;
pub mod runner;

pub use cell::{CellSpec, check_grid, run_cell};
pub use grid::{Cell, Grid, Shard};
pub use runner::{SweepSummary, merge_shards, read_results, run_sweep};
