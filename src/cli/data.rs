//! The flags every trajectory-reading subcommand shares: `--schema FILE` or the column flags
//! `--g`, `--a`, `--r`, `--episode`, `--t`, for the user's own CSV / NPY (any column order, any
//! names; the names are carried into every output).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;

use adacred_synthetic::{Dataset, LaggedMoments, Schema};

/// Column flags of the user's own trajectories.
#[derive(Debug, Clone, Default, Args)]
pub struct SchemaArgs {
    /// Read a trajectories file with the user's own columns: JSON
    /// `{"episode": COL?, "t": COL?, "g": [COL…], "a": [COL…], "r": COL}` (episode absent →
    /// one episode; t absent → row order; a may be empty; other columns are ignored).
    #[arg(long, value_name = "FILE", help_heading = "Own data")]
    pub schema: Option<PathBuf>,
    /// Latent columns (comma list, in the order g0, g1, …): the same as the schema's "g".
    #[arg(long, value_name = "COLS", help_heading = "Own data")]
    pub g: Option<String>,
    /// Action columns (comma list; may be omitted).
    #[arg(long, value_name = "COLS", help_heading = "Own data")]
    pub a: Option<String>,
    /// Reward column.
    #[arg(long, value_name = "COL", help_heading = "Own data")]
    pub r: Option<String>,
    /// Episode id column (absent: the file is one episode).
    #[arg(long, value_name = "COL", help_heading = "Own data")]
    pub episode: Option<String>,
    /// Time column (absent: row order within each episode).
    #[arg(long, value_name = "COL", help_heading = "Own data")]
    pub t: Option<String>,
}

impl SchemaArgs {
    /// The schema of `--schema` or of the column flags (`None`: canonical columns).
    ///
    /// # Errors
    /// Both forms given, a bad schema file, flags without `--g` / `--r`.
    pub fn schema(&self) -> Result<Option<Schema>> {
        let flags = Schema::from_flags(
            self.g.as_deref(),
            self.a.as_deref(),
            self.r.as_deref(),
            self.episode.as_deref(),
            self.t.as_deref(),
        )?;
        match (&self.schema, flags) {
            (Some(_), Some(_)) => anyhow::bail!(
                "--schema and the column flags (--g, --a, --r, --episode, --t) are two forms of \
                 the same thing: give one"
            ),
            (Some(file), None) => Ok(Some(Schema::read(file)?)),
            (None, flags) => Ok(flags),
        }
    }

    /// Loads `path` through the schema (a note on stderr lists the ignored columns), or as a
    /// dataset directory / canonical trajectories file without one.
    ///
    /// # Errors
    /// Every reading / validation error, naming the file, line and column.
    pub fn load(&self, path: &Path) -> Result<Dataset> {
        match self.schema()? {
            None => Ok(Dataset::load(path)?),
            Some(schema) => self.load_with(path, &schema),
        }
    }

    /// [`load_with`], the error naming the `--schema` file when the schema came from one.
    ///
    /// # Errors
    /// As [`Dataset::load_with_schema`].
    pub fn load_with(&self, path: &Path, schema: &Schema) -> Result<Dataset> {
        self.naming_schema_file(load_with(path, schema))
    }

    /// [`LaggedMoments::read_with_schema`] (the lagged covariance streamed from the user's
    /// file) with the note about ignored columns on stderr, the error naming the `--schema`
    /// file when the schema came from one.
    ///
    /// # Errors
    /// As [`LaggedMoments::read_with_schema`].
    pub fn stream_with(
        &self,
        path: &Path,
        schema: &Schema,
        progress: &(dyn Fn(u64, Option<u64>) + Sync),
    ) -> Result<LaggedMoments> {
        let lm = self.naming_schema_file(
            LaggedMoments::read_with_schema(path, schema, progress)
                .with_context(|| format!("data {} read through a schema", path.display())),
        )?;
        note_ignored(&lm.ignored);
        Ok(lm)
    }

    /// `r` with the `--schema` file named in its error, when the schema came from one.
    fn naming_schema_file<T>(&self, r: Result<T>) -> Result<T> {
        match &self.schema {
            Some(file) => r.with_context(|| format!("schema {}", file.display())),
            None => r,
        }
    }
}

/// The note on stderr about the columns a schema did not name.
fn note_ignored(ignored: &[String]) {
    if !ignored.is_empty() {
        eprintln!(
            "note: {} column(s) not named by the schema, ignored: {}",
            ignored.len(),
            ignored.join(", ")
        );
    }
}

/// [`Dataset::load_with_schema`] with the note about ignored columns on stderr.
///
/// # Errors
/// As [`Dataset::load_with_schema`].
pub fn load_with(path: &Path, schema: &Schema) -> Result<Dataset> {
    let load = Dataset::load_with_schema(path, schema)
        .with_context(|| format!("data {} read through a schema", path.display()))?;
    note_ignored(&load.ignored);
    Ok(load.dataset)
}
