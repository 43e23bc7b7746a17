//! Reading the user's own trajectories: a [`Schema`] says which columns of a CSV (or of an
//! NPY's `.columns.json`) are the episode id, the time, the latents, the actions and the reward.
//! Columns may come in any order; columns the schema does not name are ignored (and reported),
//! and the user's names become the dataset's [`VarNames`], so every output speaks them.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;

use adacred_causal::VarNames;
use serde::{Deserialize, Serialize};

use crate::dataset::Dataset;
use crate::error::{Result, SynthError};
use crate::io::rows::Assembler;

/// Which column holds what: `{"episode": COL?, "t": COL?, "g": [COL…], "a": [COL…], "r": COL}`.
///
/// `episode` absent → the whole file is one episode; `t` absent → row order (0, 1, … within each
/// episode); `a` may be empty or absent.
///
/// ```
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// use adacred_synthetic::{Dataset, Schema};
/// let dir = tempfile::tempdir()?;
/// let p = dir.path().join("shop.csv");
/// std::fs::write(&p, "day,profit,price,note,stock\n0,1.0,2.0,x,3.0\n1,1.5,2.5,y,3.5\n2,0.5,2.0,z,3.0\n")?;
/// let schema = Schema::from_flags(Some("price,stock"), None, Some("profit"), None, Some("day"))?.unwrap();
/// let load = Dataset::load_with_schema(&p, &schema)?;
/// assert_eq!(load.ignored, ["note"]);
/// assert_eq!((load.dataset.d(), load.dataset.m(), load.dataset.n_rows()), (2, 0, 3));
/// assert_eq!(load.dataset.var_names().all(), ["price", "stock", "profit"]);
/// assert_eq!(load.dataset.episode(0).g(1), [2.5, 3.5]);
/// # Ok(()) }
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Schema {
    /// Episode id column (integers; rows of an episode contiguous).
    #[serde(default)]
    pub episode: Option<String>,
    /// Time column (integers increasing by 1 within an episode).
    #[serde(default)]
    pub t: Option<String>,
    /// Latent columns, in the order that makes them g0, g1, ….
    pub g: Vec<String>,
    /// Action columns (a0, a1, …); may be empty.
    #[serde(default)]
    pub a: Vec<String>,
    /// Reward column.
    pub r: String,
}

/// A file read through a [`Schema`].
#[derive(Debug, Clone)]
pub struct SchemaLoad {
    /// The trajectories, with the schema's names as [`Dataset::var_names`].
    pub dataset: Dataset,
    /// Columns of the file the schema does not name (ignored), in file order.
    pub ignored: Vec<String>,
}

fn split_list(s: &str) -> Vec<String> {
    s.split(',')
        .map(|x| x.trim().to_string())
        .filter(|x| !x.is_empty())
        .collect()
}

impl Schema {
    /// Reads a schema JSON file (unknown keys refused, errors name the file, line and key).
    ///
    /// # Errors
    /// [`SynthError::Io`], [`SynthError::Format`].
    pub fn read(path: &Path) -> Result<Schema> {
        let text = std::fs::read_to_string(path).map_err(|e| SynthError::io(path, e))?;
        let s: Schema = crate::io::parse_json(path, &text)?;
        s.check().map_err(|e| SynthError::Format {
            file: path.to_path_buf(),
            line: 1,
            column: "-".into(),
            message: e.to_string(),
        })?;
        Ok(s)
    }

    /// The schema of the CLI flags `--g`, `--a`, `--r`, `--episode`, `--t` (comma lists):
    /// `None` when no flag is given.
    ///
    /// # Errors
    /// [`SynthError::InvalidArgument`] when some flags are given but `--g` or `--r` is
    /// missing, or a column is named twice.
    pub fn from_flags(
        g: Option<&str>,
        a: Option<&str>,
        r: Option<&str>,
        episode: Option<&str>,
        t: Option<&str>,
    ) -> Result<Option<Schema>> {
        if [g, a, r, episode, t].iter().all(Option::is_none) {
            return Ok(None);
        }
        let missing = |flag: &'static str| SynthError::InvalidArgument {
            name: flag,
            value: "missing".into(),
            allowed: "--g and --r name the latent and reward columns whenever a column flag \
                      (--g, --a, --r, --episode, --t) is given"
                .into(),
        };
        let g = split_list(g.ok_or_else(|| missing("--g"))?);
        let r = r.ok_or_else(|| missing("--r"))?.trim().to_string();
        let s = Schema {
            episode: episode.map(|x| x.trim().to_string()),
            t: t.map(|x| x.trim().to_string()),
            g,
            a: a.map(split_list).unwrap_or_default(),
            r,
        };
        s.check()?;
        Ok(Some(s))
    }

    /// The display names this schema gives (latents, actions, reward).
    ///
    /// # Errors
    /// [`SynthError::Causal`] when a name cannot be a variable name.
    pub fn var_names(&self) -> Result<VarNames> {
        Ok(VarNames::new(
            self.g.clone(),
            self.a.clone(),
            self.r.clone(),
        )?)
    }

    /// At least one latent, every column named once, names usable as variable names.
    fn check(&self) -> Result<()> {
        if self.g.is_empty() {
            return Err(SynthError::InvalidArgument {
                name: "g",
                value: "[]".into(),
                allowed: "at least one latent column".into(),
            });
        }
        let mut all: Vec<&str> = self.g.iter().chain(&self.a).map(String::as_str).collect();
        all.push(&self.r);
        all.extend(self.episode.as_deref());
        all.extend(self.t.as_deref());
        for (k, c) in all.iter().enumerate() {
            if all[..k].contains(c) {
                return Err(SynthError::InvalidArgument {
                    name: "schema",
                    value: format!("column `{c}` named twice"),
                    allowed: "each column in one role".into(),
                });
            }
        }
        self.var_names()?;
        Ok(())
    }

    /// The file column of each role, checked against `header`.
    fn resolve(&self, file: &Path, header: &[String]) -> Result<Resolved> {
        for (k, h) in header.iter().enumerate() {
            if let Some(j) = header[..k].iter().position(|x| x == h)
                && self.names_column(h)
            {
                return Err(header_error(
                    file,
                    format!("column `{h}` appears twice in the header (#{j} and #{k})"),
                ));
            }
        }
        let find = |role: &str, c: &str| -> Result<usize> {
            header.iter().position(|h| h == c).ok_or_else(|| {
                header_error(
                    file,
                    format!(
                        "the schema's {role} column `{c}` is not in the header (columns: {})",
                        header.join(", ")
                    ),
                )
            })
        };
        let episode = self
            .episode
            .as_deref()
            .map(|c| find("episode", c))
            .transpose()?;
        let t = self.t.as_deref().map(|c| find("t", c)).transpose()?;
        let mut cols = Vec::with_capacity(self.g.len() + self.a.len() + 1);
        for c in &self.g {
            cols.push(find("g", c)?);
        }
        for c in &self.a {
            cols.push(find("a", c)?);
        }
        cols.push(find("r", &self.r)?);
        let ignored = header
            .iter()
            .filter(|h| !self.names_column(h))
            .cloned()
            .collect();
        Ok(Resolved {
            episode,
            t,
            cols,
            ignored,
        })
    }

    fn names_column(&self, h: &str) -> bool {
        self.g.iter().chain(&self.a).any(|c| c == h)
            || self.r == h
            || self.episode.as_deref() == Some(h)
            || self.t.as_deref() == Some(h)
    }

    /// Labels of the canonical columns for error messages: the user's column names.
    fn labels(&self, res: &Resolved) -> Vec<String> {
        let mut out = vec![
            match (&self.episode, res.episode) {
                (Some(c), Some(j)) => format!("{c} (#{j})"),
                _ => "episode (none: one episode)".into(),
            },
            match (&self.t, res.t) {
                (Some(c), Some(j)) => format!("{c} (#{j})"),
                _ => "t (none: row order)".into(),
            },
        ];
        for (c, &j) in self.g.iter().chain(&self.a).chain([&self.r]).zip(&res.cols) {
            out.push(format!("{c} (#{j})"));
        }
        out
    }
}

struct Resolved {
    episode: Option<usize>,
    t: Option<usize>,
    /// File columns of g…, a…, r.
    cols: Vec<usize>,
    ignored: Vec<String>,
}

fn header_error(file: &Path, message: String) -> SynthError {
    SynthError::Format {
        file: file.to_path_buf(),
        line: 1,
        column: "header".into(),
        message,
    }
}

/// Builds the canonical row `[episode, t, g…, a…, r]` of one file row.
struct RowMapper {
    episode: Option<usize>,
    t: Option<usize>,
    cols: Vec<usize>,
    /// (current episode id, next t) when t comes from row order.
    counter: Option<(f64, f64)>,
}

impl RowMapper {
    fn new(res: &Resolved) -> Self {
        RowMapper {
            episode: res.episode,
            t: res.t,
            cols: res.cols.clone(),
            counter: None,
        }
    }

    /// `get(j)` parses file column j; fills `out` (d + m + 3 values).
    fn map(
        &mut self,
        out: &mut [f64],
        mut get: impl FnMut(usize, usize) -> Result<f64>,
    ) -> Result<()> {
        out[0] = match self.episode {
            Some(j) => get(j, 0)?,
            None => 0.0,
        };
        out[1] = match self.t {
            Some(j) => get(j, 1)?,
            None => {
                let t = match self.counter {
                    Some((ep, next)) if ep == out[0] => next,
                    _ => 0.0,
                };
                self.counter = Some((out[0], t + 1.0));
                t
            }
        };
        for (k, &j) in self.cols.iter().enumerate() {
            out[2 + k] = get(j, 2 + k)?;
        }
        Ok(())
    }
}

impl Dataset {
    /// Reads the user's trajectories through `schema`: a CSV file (header = column names) or an
    /// NPY file with its `<stem>.columns.json`. Every row is validated as by
    /// [`Dataset::read_csv`] (integral, contiguous episodes; t increasing by 1; finite values),
    /// errors naming the user's column. Actions are continuous; no truth is attached.
    ///
    /// # Errors
    /// [`SynthError::Io`]; [`SynthError::Format`] naming the file, line and column (a schema
    /// column missing from the header, a duplicate header name, a bad value);
    /// [`SynthError::InvalidArgument`] for a dataset directory (its columns are canonical).
    pub fn load_with_schema(path: &Path, schema: &Schema) -> Result<SchemaLoad> {
        let (asm, ignored) = scan_schema(path, schema, true, |_, _| Ok(()))?;
        let dataset = asm
            .into_dataset(None)?
            .with_var_names(schema.var_names()?)?;
        Ok(SchemaLoad { dataset, ignored })
    }
}

/// Reads the user's file through `schema` row by row, validating each row as
/// [`Dataset::load_with_schema`] does, and calls `each` with the assembler and the canonical
/// row `[episode, t, g…, a…, r]` after validation; the assembler keeps the rows only with
/// `store` (the streamed covariance keeps none). Also returns the ignored columns.
///
/// # Errors
/// As [`Dataset::load_with_schema`]; errors of `each`.
pub(crate) fn scan_schema(
    path: &Path,
    schema: &Schema,
    store: bool,
    each: impl FnMut(&Assembler, &[f64]) -> Result<()>,
) -> Result<(Assembler, Vec<String>)> {
    schema.check()?;
    if path.is_dir() {
        return Err(SynthError::InvalidArgument {
            name: "--schema",
            value: path.display().to_string(),
            allowed: "a trajectories .csv or .npy file (a dataset directory from `adacred \
                      generate` has canonical columns: read it without a schema)"
                .into(),
        });
    }
    if !path.exists() {
        return Err(SynthError::io(path, "no such file or directory"));
    }
    let names = schema.var_names()?;
    let (d, m) = (names.d(), names.m());
    let assembler = |labels: Vec<String>| {
        let a = if store {
            Assembler::new(path, d, m, None)
        } else {
            Assembler::validating(path, d, m, None)
        };
        a.with_labels(labels)
    };
    match path.extension().and_then(|e| e.to_str()) {
        Some("npy") => scan_npy_schema(path, schema, d, m, assembler, each),
        _ => scan_csv_schema(path, schema, d, m, assembler, each),
    }
}

impl Dataset {
    /// Builds a dataset from a table held in memory (a numpy array and its column names, as
    /// the Python package passes them): `data` row-major with `header.len()` values per row.
    /// With a `schema` the columns map as in [`Dataset::load_with_schema`] (any order, the
    /// user's names kept, unnamed columns ignored and returned); without one the header must be
    /// the canonical `episode, t, g0.., a0.., r` of a trajectories file. Every row is validated
    /// as a file row is (integral, contiguous episodes; t increasing by 1; finite values).
    /// Actions are continuous; no truth is attached.
    ///
    /// Errors name `source`: a column problem as `<source> columns`, a value as
    /// `<source>: line <k>` with k the 1-based row.
    ///
    /// # Errors
    /// [`SynthError::Format`] (a header that is not canonical, a schema column missing from
    /// it or named twice, a bad value, no rows, `data.len()` not a multiple of the width);
    /// [`SynthError::InvalidArgument`] / [`SynthError::Causal`] for a bad schema.
    ///
    /// ```
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// use adacred_synthetic::{Dataset, Schema};
    /// let header: Vec<String> = ["day", "profit", "price"].map(String::from).into();
    /// let data = [0.0, 1.0, 2.0, 1.0, 1.5, 2.5, 2.0, 0.5, 2.0];
    /// let schema = Schema::from_flags(Some("price"), None, Some("profit"), None, Some("day"))?.unwrap();
    /// let load = Dataset::from_table("array", &header, &data, Some(&schema))?;
    /// assert_eq!(load.dataset.var_names().all(), ["price", "profit"]);
    /// assert_eq!(load.dataset.rewards(), [1.0, 1.5, 0.5]);
    /// // canonical columns need no schema
    /// let header: Vec<String> = ["episode", "t", "g0", "r"].map(String::from).into();
    /// let ds = Dataset::from_table("array", &header, &[0.0, 0.0, 1.0, 2.0, 0.0, 1.0, 3.0, 4.0], None)?;
    /// assert_eq!((ds.dataset.d(), ds.dataset.m(), ds.dataset.n_transitions()), (1, 0, 1));
    /// # Ok(()) }
    /// ```
    pub fn from_table(
        source: &str,
        header: &[String],
        data: &[f64],
        schema: Option<&Schema>,
    ) -> Result<SchemaLoad> {
        let file = Path::new(source);
        let columns_file = std::path::PathBuf::from(format!("{source} columns"));
        // header problems concern the column names, not a row: line 0
        let at_header = |e: SynthError| match e {
            SynthError::Format {
                column, message, ..
            } => SynthError::Format {
                file: columns_file.clone(),
                line: 0,
                column,
                message,
            },
            e => e,
        };
        let cols = header.len();
        if cols == 0 || !data.len().is_multiple_of(cols) {
            return Err(SynthError::Format {
                file: file.to_path_buf(),
                line: 0,
                column: "-".into(),
                message: format!(
                    "{} values do not fill rows of {cols} columns (one name per column)",
                    data.len()
                ),
            });
        }
        let rows = data.len() / cols;
        let (mut asm, names, ignored, mut mapper) = match schema {
            Some(schema) => {
                schema.check()?;
                let names = schema.var_names()?;
                let res = schema.resolve(&columns_file, header).map_err(at_header)?;
                let asm = Assembler::new(file, names.d(), names.m(), None)
                    .with_labels(schema.labels(&res));
                let mapper = RowMapper::new(&res);
                (asm, names, res.ignored, Some(mapper))
            }
            None => {
                let (d, m) =
                    crate::io::rows::parse_header(&columns_file, header).map_err(at_header)?;
                (
                    Assembler::new(file, d, m, None),
                    VarNames::canonical(d, m),
                    vec![],
                    None,
                )
            }
        };
        let (d, m) = (names.d(), names.m());
        asm.reserve(rows);
        let mut values = vec![0.0; d + m + 3];
        for i in 0..rows {
            let row = &data[i * cols..(i + 1) * cols];
            match mapper.as_mut() {
                Some(mapper) => {
                    mapper.map(&mut values, |j, _| Ok(row[j]))?;
                    asm.push(i + 1, &values)?;
                }
                None => asm.push(i + 1, row)?,
            }
        }
        if rows == 0 {
            return Err(SynthError::Format {
                file: file.to_path_buf(),
                line: 0,
                column: "-".into(),
                message: "no data rows".into(),
            });
        }
        let dataset = asm.into_dataset(None)?.with_var_names(names)?;
        Ok(SchemaLoad { dataset, ignored })
    }
}

fn scan_csv_schema(
    path: &Path,
    schema: &Schema,
    d: usize,
    m: usize,
    assembler: impl FnOnce(Vec<String>) -> Assembler,
    mut each: impl FnMut(&Assembler, &[f64]) -> Result<()>,
) -> Result<(Assembler, Vec<String>)> {
    let f = File::open(path).map_err(|e| SynthError::io(path, e))?;
    let mut rd = BufReader::with_capacity(1 << 20, f);
    let mut line = String::new();
    let n = rd
        .read_line(&mut line)
        .map_err(|e| SynthError::io(path, e))?;
    if n == 0 {
        return Err(header_error(path, "empty file: expected a header".into()));
    }
    let header: Vec<String> = crate::io::strip_bom(&line)
        .trim_end_matches(['\n', '\r'])
        .split(',')
        .map(|s| s.trim().trim_matches('"').to_string())
        .collect();
    let res = schema.resolve(path, &header)?;
    let mut asm = assembler(schema.labels(&res));
    let mut mapper = RowMapper::new(&res);
    let mut values = vec![0.0; d + m + 3];
    let mut lineno = 1;
    let mut owned = String::new();
    loop {
        owned.clear();
        let n = rd
            .read_line(&mut owned)
            .map_err(|e| SynthError::io(path, e))?;
        if n == 0 {
            break;
        }
        lineno += 1;
        let s = owned.trim_end_matches(['\n', '\r']);
        if s.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = s.split(',').collect();
        if fields.len() != header.len() {
            return Err(asm.error(
                lineno,
                None,
                format!(
                    "row has {} fields, the header has {}",
                    fields.len(),
                    header.len()
                ),
            ));
        }
        mapper.map(&mut values, |j, canon| {
            let field = fields[j].trim().trim_matches('"');
            field
                .parse::<f64>()
                .map_err(|_| asm.error(lineno, Some(canon), format!("`{field}` is not a number")))
        })?;
        asm.push(lineno, &values)?;
        each(&asm, &values)?;
    }
    if asm.rows() == 0 {
        return Err(SynthError::Format {
            file: path.to_path_buf(),
            line: lineno,
            column: "-".into(),
            message: "no data rows after the header".into(),
        });
    }
    Ok((asm, res.ignored))
}

fn scan_npy_schema(
    path: &Path,
    schema: &Schema,
    d: usize,
    m: usize,
    assembler: impl FnOnce(Vec<String>) -> Assembler,
    mut each: impl FnMut(&Assembler, &[f64]) -> Result<()>,
) -> Result<(Assembler, Vec<String>)> {
    let cols_path = path.with_extension("columns.json");
    let text = std::fs::read_to_string(&cols_path).map_err(|e| SynthError::io(&cols_path, e))?;
    let header: Vec<String> = crate::io::parse_json(&cols_path, &text)?;
    let layout = crate::io::npy::npy_layout(path)?;
    let (rows, cols, _) = layout;
    if cols != header.len() {
        return Err(SynthError::Format {
            file: cols_path.clone(),
            line: 1,
            column: "-".into(),
            message: format!(
                "{} names, but {} has {cols} columns",
                header.len(),
                path.display()
            ),
        });
    }
    let res = schema.resolve(&cols_path, &header)?;
    if rows == 0 {
        return Err(SynthError::Format {
            file: path.to_path_buf(),
            line: 0,
            column: "-".into(),
            message: "no data rows".into(),
        });
    }
    let mut asm = assembler(schema.labels(&res));
    let mut mapper = RowMapper::new(&res);
    let mut values = vec![0.0; d + m + 3];
    crate::io::npy::scan_npy_rows(path, layout, None, |line, row| {
        mapper.map(&mut values, |j, _| Ok(row[j]))?;
        asm.push(line, &values)?;
        each(&asm, &values)
    })?;
    Ok((asm, res.ignored))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn columns_in_any_order_give_the_canonical_dataset() {
        let dir = tempfile::tempdir().unwrap();
        let canon = write(
            dir.path(),
            "c.csv",
            "episode,t,g0,g1,a0,r\n0,0,1,2,3,4\n0,1,5,6,7,8\n1,0,9,10,11,12\n1,1,13,14,15,16\n",
        );
        let own = write(
            dir.path(),
            "o.csv",
            "rew,junk,step,act,ep,y,x\n4,a,0,3,0,2,1\n8,b,1,7,0,6,5\n12,c,0,11,1,10,9\n16,d,1,15,1,14,13\n",
        );
        let schema = Schema {
            episode: Some("ep".into()),
            t: Some("step".into()),
            g: vec!["x".into(), "y".into()],
            a: vec!["act".into()],
            r: "rew".into(),
        };
        let load = Dataset::load_with_schema(&own, &schema).unwrap();
        let want = Dataset::read_csv(&canon, None).unwrap();
        assert_eq!(load.ignored, ["junk"]);
        assert_eq!(load.dataset.latents(), want.latents());
        assert_eq!(load.dataset.actions(), want.actions());
        assert_eq!(load.dataset.rewards(), want.rewards());
        assert_eq!(load.dataset.episodes(), want.episodes());
        assert_eq!(load.dataset.var_names().all(), ["x", "y", "act", "rew"]);
    }

    #[test]
    fn a_missing_or_bad_column_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(dir.path(), "o.csv", "x,y\n1,2\n3,oops\n");
        let s = Schema::from_flags(Some("x"), None, Some("z"), None, None)
            .unwrap()
            .unwrap();
        let e = Dataset::load_with_schema(&p, &s).unwrap_err().to_string();
        assert!(e.contains("`z`") && e.contains("x, y"), "{e}");
        let s = Schema::from_flags(Some("x"), None, Some("y"), None, None)
            .unwrap()
            .unwrap();
        let e = Dataset::load_with_schema(&p, &s).unwrap_err().to_string();
        assert!(
            e.contains("line 3") && e.contains("y (#1)") && e.contains("oops"),
            "{e}"
        );
        // flags without --r, a column in two roles
        assert!(Schema::from_flags(Some("x"), None, None, None, None).is_err());
        assert!(Schema::from_flags(Some("x,y"), None, Some("y"), None, None).is_err());
        assert!(
            Schema::from_flags(None, None, None, None, None)
                .unwrap()
                .is_none()
        );
    }

    #[test]
    fn row_order_times_restart_per_episode() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(
            dir.path(),
            "o.csv",
            "e,x,r\n3,1,0\n3,2,0\n7,3,0\n7,4,0\n7,5,0\n",
        );
        let s = Schema::from_flags(Some("x"), None, Some("r"), Some("e"), None)
            .unwrap()
            .unwrap();
        let ds = Dataset::load_with_schema(&p, &s).unwrap().dataset;
        let eps: Vec<(u32, usize, i64)> =
            ds.episodes().iter().map(|e| (e.id, e.len, e.t0)).collect();
        assert_eq!(eps, [(3, 2, 0), (7, 3, 0)]);
    }

    #[test]
    fn a_table_in_memory_equals_the_same_file() {
        let dir = tempfile::tempdir().unwrap();
        let text = "rew,junk,step,act,ep,y,x\n4,0,0,3,0,2,1\n8,0,1,7,0,6,5\n12,0,0,11,1,10,9\n16,0,1,15,1,14,13\n";
        let own = write(dir.path(), "o.csv", text);
        let schema = Schema {
            episode: Some("ep".into()),
            t: Some("step".into()),
            g: vec!["x".into(), "y".into()],
            a: vec!["act".into()],
            r: "rew".into(),
        };
        let header: Vec<String> = text
            .lines()
            .next()
            .unwrap()
            .split(',')
            .map(String::from)
            .collect();
        let data: Vec<f64> = text
            .lines()
            .skip(1)
            .flat_map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap()))
            .collect();
        let file = Dataset::load_with_schema(&own, &schema).unwrap();
        let table = Dataset::from_table("array", &header, &data, Some(&schema)).unwrap();
        assert_eq!(table.ignored, ["junk"]);
        assert_eq!(table.dataset.latents(), file.dataset.latents());
        assert_eq!(table.dataset.actions(), file.dataset.actions());
        assert_eq!(table.dataset.rewards(), file.dataset.rewards());
        assert_eq!(table.dataset.episodes(), file.dataset.episodes());
        assert_eq!(table.dataset.var_names(), file.dataset.var_names());
        // the canonical layout without a schema: the values of the canonical file
        let canon = write(
            dir.path(),
            "c.csv",
            "episode,t,g0,g1,a0,r\n0,0,1,2,3,4\n0,1,5,6,7,8\n1,0,9,10,11,12\n1,1,13,14,15,16\n",
        );
        let header: Vec<String> = ["episode", "t", "g0", "g1", "a0", "r"]
            .map(String::from)
            .into();
        let data: Vec<f64> = (0..4)
            .flat_map(|k| {
                let b = 4.0 * k as f64;
                [
                    (k / 2) as f64,
                    (k % 2) as f64,
                    b + 1.0,
                    b + 2.0,
                    b + 3.0,
                    b + 4.0,
                ]
            })
            .collect();
        let table = Dataset::from_table("array", &header, &data, None).unwrap();
        let want = Dataset::read_csv(&canon, None).unwrap();
        assert!(table.ignored.is_empty());
        assert_eq!(table.dataset.latents(), want.latents());
        assert_eq!(table.dataset.rewards(), want.rewards());
        assert_eq!(table.dataset.episodes(), want.episodes());
        assert!(table.dataset.var_names().is_canonical());
    }

    #[test]
    fn a_bad_table_names_the_column_and_row() {
        let header: Vec<String> = ["x", "y"].map(String::from).into();
        let s = Schema::from_flags(Some("x"), None, Some("z"), None, None)
            .unwrap()
            .unwrap();
        let e = Dataset::from_table("array", &header, &[1.0, 2.0], Some(&s))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("array columns: header:") && e.contains("`z`"),
            "{e}"
        );
        let s = Schema::from_flags(Some("x"), None, Some("y"), None, None)
            .unwrap()
            .unwrap();
        let e = Dataset::from_table("array", &header, &[1.0, 2.0, 3.0, f64::NAN], Some(&s))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("array: line 2, column y (#1)") && e.contains("non-finite"),
            "{e}"
        );
        let e = Dataset::from_table("array", &header, &[1.0, 2.0, 3.0], Some(&s))
            .unwrap_err()
            .to_string();
        assert!(e.contains("3 values") && e.contains("2 columns"), "{e}");
        let e = Dataset::from_table("array", &header, &[1.0, 2.0], None)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("array columns:") && e.contains("episode"),
            "{e}"
        );
        let e = Dataset::from_table("array", &header, &[], Some(&s))
            .unwrap_err()
            .to_string();
        assert!(e.contains("no data rows"), "{e}");
    }

    #[test]
    fn the_schema_file_refuses_unknown_keys() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(
            dir.path(),
            "s.json",
            r#"{"g": ["x"], "r": "y", "reward": "z"}"#,
        );
        let e = Schema::read(&p).unwrap_err().to_string();
        assert!(e.contains("reward") && e.contains("s.json"), "{e}");
    }
}
