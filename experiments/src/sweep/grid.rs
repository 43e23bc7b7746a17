//! Sweep grids: a JSON or TOML file of value lists whose cartesian product is the set of cells.
//!
//! Every key maps to a list of values (a scalar is a one-element list); `seeds` may also be a
//! count `N`, meaning seeds `0..N`. Cells are enumerated in a fixed order (keys sorted, last key
//! fastest), so a cell's index and key are stable across runs, machines and shards. A value
//! listed twice in one axis is refused (it would report more cells than it writes). The grid's
//! identity is [`Grid::hash`], which every results line records so that a resume with another
//! grid is refused.
//!
//! ```
//! use adacred_experiments::sweep::Grid;
//! let g = Grid::from_json_str(r#"{"n": [2000, 20000], "test": "fisher-z", "seeds": 3}"#).unwrap();
//! assert_eq!(g.cells().len(), 6);
//! assert_eq!(g.cells()[0].params["n"], serde_json::json!(2000));
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use crate::error::{ExperimentsError, Result};

/// A commented example grid in TOML that documents every key a cell understands, its allowed
/// values and default (printed by `adacred sweep --print-example-grid`); [`Grid::from_toml_str`]
/// parses it and every cell of it is valid.
///
/// ```
/// use adacred_experiments::sweep::{Grid, check_grid, grid::EXAMPLE_GRID_TOML};
/// let g = Grid::from_toml_str(EXAMPLE_GRID_TOML).unwrap();
/// assert_eq!(check_grid(&g).unwrap().len(), 60);
/// ```
pub const EXAMPLE_GRID_TOML: &str = include_str!("example_grid.toml");

fn invalid(reason: String) -> ExperimentsError {
    ExperimentsError::InvalidGrid { reason }
}

/// A parsed grid: parameter name → list of values.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    axes: BTreeMap<String, Vec<Value>>,
    /// The file it was read from ([`Grid::from_file`]), named in errors.
    file: Option<PathBuf>,
}

/// One point of the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// Position in the canonical enumeration.
    pub index: usize,
    /// Parameter values (always includes `seed` when the grid has `seeds`).
    pub params: Map<String, Value>,
}

impl Cell {
    /// Canonical key: the parameters as compact JSON with sorted keys.
    pub fn key(&self) -> String {
        serde_json::to_string(&self.params).expect("JSON values serialize")
    }
}

impl Grid {
    /// Parses a grid from a JSON object.
    ///
    /// # Errors
    /// Not an object, an empty list, or a bad `seeds` entry.
    pub fn from_json_str(s: &str) -> Result<Grid> {
        let v: Value = serde_json::from_str(s).map_err(|e| ExperimentsError::Syntax {
            what: "grid JSON".into(),
            source: Box::new(e),
        })?;
        Grid::from_value(v)
    }

    /// Parses a grid from TOML text (same keys as JSON).
    ///
    /// # Errors
    /// TOML syntax, or as [`Grid::from_json_str`].
    pub fn from_toml_str(s: &str) -> Result<Grid> {
        let t: toml::Table = toml::from_str(s).map_err(|e| ExperimentsError::Syntax {
            what: "grid TOML".into(),
            source: Box::new(e),
        })?;
        Grid::from_value(serde_json::to_value(t)?)
    }

    /// Reads a grid file; `.toml` files are TOML, everything else JSON.
    ///
    /// # Errors
    /// I/O or parse errors, naming the file.
    pub fn from_file(path: &Path) -> Result<Grid> {
        let text =
            std::fs::read_to_string(path).map_err(ExperimentsError::io("reading grid", path))?;
        let g = if path.extension().is_some_and(|e| e == "toml") {
            Grid::from_toml_str(&text)
        } else {
            Grid::from_json_str(&text)
        };
        let mut g = g.map_err(|e| ExperimentsError::GridFile {
            file: path.into(),
            source: Box::new(e),
        })?;
        g.file = Some(path.into());
        Ok(g)
    }

    /// The file the grid was read from, if any.
    pub fn file(&self) -> Option<&Path> {
        self.file.as_deref()
    }

    fn from_value(v: Value) -> Result<Grid> {
        let Value::Object(obj) = v else {
            return Err(invalid(
                "a grid must be an object of parameter lists".into(),
            ));
        };
        let mut axes = BTreeMap::new();
        for (k, v) in obj {
            let list = match (k.as_str(), v) {
                ("seeds", Value::Number(n)) => {
                    let Some(n) = n.as_u64().filter(|&n| n >= 1) else {
                        return Err(invalid(format!(
                            "`seeds` = {n}: must be a count >= 1 or a list of seeds"
                        )));
                    };
                    (0..n).map(Value::from).collect()
                }
                (_, Value::Array(a)) => a,
                (_, other) => vec![other],
            };
            if list.is_empty() {
                return Err(invalid(format!("grid parameter `{k}` has an empty list")));
            }
            if let Some((i, v)) = list
                .iter()
                .enumerate()
                .find(|(i, v)| list[..*i].contains(v))
            {
                let first = list[..i].iter().position(|w| w == v).unwrap_or(0);
                return Err(invalid(format!(
                    "grid parameter `{k}` lists the value {v} twice (positions {first} and {i}): \
                     every value of an axis must be distinct (remove the duplicate)"
                )));
            }
            let name = if k == "seeds" { "seed".to_string() } else { k };
            if axes.insert(name.clone(), list).is_some() {
                return Err(invalid(format!(
                    "grid parameter `{name}` given twice (`seed` and `seeds`?)"
                )));
            }
        }
        if axes.is_empty() {
            return Err(invalid("the grid has no parameters".into()));
        }
        Ok(Grid { axes, file: None })
    }

    /// The canonical form of the grid: the axes as compact JSON with sorted keys (`seeds = N`
    /// expanded to the list `seed = [0, …, N−1]`), so two files that define the same cells in
    /// the same order (JSON or TOML, any key order or layout) have the same canonical form.
    pub fn canonical(&self) -> String {
        serde_json::to_string(&self.axes).expect("JSON values serialize")
    }

    /// The grid's identity: the 64-bit FNV-1a hash of [`Grid::canonical`] as 16 hex digits
    /// (stable across runs, machines and versions; recorded in every results line).
    pub fn hash(&self) -> String {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in self.canonical().bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        format!("{h:016x}")
    }

    /// The axes (parameter name → values).
    pub fn axes(&self) -> &BTreeMap<String, Vec<Value>> {
        &self.axes
    }

    /// All cells in canonical order.
    pub fn cells(&self) -> Vec<Cell> {
        let names: Vec<&String> = self.axes.keys().collect();
        let sizes: Vec<usize> = self.axes.values().map(Vec::len).collect();
        let total: usize = sizes.iter().product();
        (0..total)
            .map(|index| {
                let mut rem = index;
                let mut params = Map::new();
                for a in (0..names.len()).rev() {
                    let v = &self.axes[names[a]][rem % sizes[a]];
                    rem /= sizes[a];
                    params.insert(names[a].clone(), v.clone());
                }
                Cell { index, params }
            })
            .collect()
    }
}

/// A shard `k/N` (1-based k): the cells whose index ≡ k − 1 (mod N).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based shard number.
    pub k: usize,
    /// Number of shards.
    pub n: usize,
}

impl std::str::FromStr for Shard {
    type Err = ExperimentsError;
    fn from_str(s: &str) -> Result<Shard> {
        let bad = |reason: String| ExperimentsError::Shard {
            value: s.to_string(),
            reason,
        };
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| bad("expected k/N, e.g. 2/8".into()))?;
        let number = |x: &str, what: &str| {
            x.trim()
                .parse::<usize>()
                .map_err(|e| bad(format!("{what} is not a number: {e}")))
        };
        let (k, n) = (number(k, "k")?, number(n, "N")?);
        if n == 0 || k == 0 || k > n {
            return Err(bad("need 1 <= k <= N".into()));
        }
        Ok(Shard { k, n })
    }
}

impl std::fmt::Display for Shard {
    /// `k/N`, as `--shard` takes it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

impl Shard {
    /// Whether the cell belongs to this shard.
    pub fn contains(&self, cell: &Cell) -> bool {
        cell.index % self.n == self.k - 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The example grid parses, every one of its cells is valid, and its comments name every
    /// key a cell understands and every allowed name of the named keys.
    #[test]
    fn the_example_grid_parses_and_documents_every_key_and_value() {
        use crate::sweep::cell::{CELL_KEYS, check_grid};
        let g = Grid::from_toml_str(EXAMPLE_GRID_TOML).unwrap();
        let specs = check_grid(&g).unwrap();
        assert_eq!(specs.len(), 3 * 2 * 10);
        assert!(
            specs
                .iter()
                .any(|s| s.learner == crate::sweep::Learner::Lasso)
        );
        for key in CELL_KEYS
            .iter()
            .map(|k| if *k == "seed" { "seeds" } else { k })
        {
            assert!(
                EXAMPLE_GRID_TOML.contains(&format!("\n# {key}")),
                "no comment for `{key}`"
            );
        }
        let names = crate::sweep::cell::named_values();
        for n in names.iter().chain(
            adacred_causal::TestKind::ALL
                .iter()
                .map(|k| k.name())
                .collect::<Vec<_>>()
                .iter(),
        ) {
            assert!(EXAMPLE_GRID_TOML.contains(n), "`{n}` not documented");
        }
        for c in adacred_causal::Correction::ALL {
            assert!(EXAMPLE_GRID_TOML.contains(c.name()), "`{c}` not documented");
        }
    }

    #[test]
    fn toml_and_json_give_the_same_cells() {
        let j = Grid::from_json_str(r#"{"n":[10,20],"method":["a","b","c"],"seeds":2}"#).unwrap();
        let t = Grid::from_toml_str("n = [10, 20]\nmethod = [\"a\", \"b\", \"c\"]\nseeds = 2\n")
            .unwrap();
        assert_eq!(j, t);
        let cells = j.cells();
        assert_eq!(cells.len(), 12);
        let keys: std::collections::BTreeSet<String> = cells.iter().map(Cell::key).collect();
        assert_eq!(keys.len(), 12, "keys are unique");
        assert!(Grid::from_json_str(r#"{"n":[]}"#).is_err());
        assert!(Grid::from_json_str(r#"{"seeds":0}"#).is_err());
        assert!(Grid::from_json_str("[1]").is_err());
    }

    #[test]
    fn duplicate_axis_values_are_refused_naming_axis_and_value() {
        let e = Grid::from_json_str(r#"{"n": 500, "seeds": [1, 1, 2]}"#).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("`seeds`") && msg.contains("value 1 twice"),
            "{msg}"
        );
        let e = Grid::from_toml_str("learner = [\"lasso\", \"fullci\", \"lasso\"]\n").unwrap_err();
        assert!(e.to_string().contains("\"lasso\" twice"), "{e}");
        // distinct values are fine, and the count form never repeats
        assert_eq!(
            Grid::from_json_str(r#"{"seeds": [1, 2]}"#)
                .unwrap()
                .cells()
                .len(),
            2
        );
    }

    #[test]
    fn the_hash_names_the_cells_not_the_layout() {
        let j = Grid::from_json_str(r#"{"n":[10,20],"seeds":2}"#).unwrap();
        let t = Grid::from_toml_str("seeds = [0, 1]\nn = [10, 20]\n").unwrap();
        assert_eq!(j.hash(), t.hash());
        assert_eq!(j.hash().len(), 16);
        let other = Grid::from_json_str(r#"{"n":[10,20],"seeds":3}"#).unwrap();
        assert_ne!(j.hash(), other.hash());
        let reordered = Grid::from_json_str(r#"{"n":[20,10],"seeds":2}"#).unwrap();
        assert_ne!(
            j.hash(),
            reordered.hash(),
            "another order gives other cell indices"
        );
    }

    #[test]
    fn shards_partition_the_cells() {
        let g = Grid::from_json_str(r#"{"x":[1,2,3,4,5],"seeds":2}"#).unwrap();
        let cells = g.cells();
        let mut seen = vec![0; cells.len()];
        for k in 1..=3 {
            let s: Shard = format!("{k}/3").parse().unwrap();
            for c in cells.iter().filter(|c| s.contains(c)) {
                seen[c.index] += 1;
            }
        }
        assert!(seen.iter().all(|&x| x == 1));
        assert!(
            "0/3".parse::<Shard>().is_err()
                && "4/3".parse::<Shard>().is_err()
                && "x".parse::<Shard>().is_err()
        );
    }
}
