//! One entry point for every dataset form the CLI accepts: a dataset directory, a
//! trajectories CSV, or a trajectories NPY (with its `.columns.json`).

use std::path::Path;

use crate::dataset::Dataset;
use crate::error::{Result, SynthError};

impl Dataset {
    /// Loads `path`: a directory is read with [`Dataset::read_dir`] (truth included when its
    /// JSON files are there), a `.csv` file with [`Dataset::read_csv`], a `.npy` file with
    /// [`Dataset::read_npy`] (continuous actions for bare files).
    ///
    /// # Errors
    /// [`SynthError::Io`] if the path does not exist, `InvalidArgument`-style errors for an
    /// unknown extension, and every validation error of the readers (naming file, row, column).
    pub fn load(path: &Path) -> Result<Dataset> {
        if path.is_dir() {
            return Dataset::read_dir(path);
        }
        if !path.exists() {
            return Err(SynthError::io(path, "no such file or directory"));
        }
        match path.extension().and_then(|e| e.to_str()) {
            Some("csv") => Dataset::read_csv(path, None),
            Some("npy") => Dataset::read_npy(path, None),
            _ => Err(SynthError::config(
                "data",
                path.display(),
                "a dataset directory, a .csv or a .npy trajectories file",
            )),
        }
    }
}
