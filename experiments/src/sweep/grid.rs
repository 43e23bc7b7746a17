//! Sweep grids: a JSON or TOML file of value lists whose cartesian product is the set of cells.
//!
//! Every key maps to a list of values (a scalar is a one-element list); `seeds` may also be a
//! count `N`, meaning seeds `0..N`. Cells are enumerated in a fixed order (keys sorted, last key
//! fastest), so a cell's index and key are stable across runs, machines and shards.
//!
//! ```
//! use adacred_experiments::sweep::Grid;
//! let g = Grid::from_json_str(r#"{"n": [2000, 20000], "test": "fisher-z", "seeds": 3}"#).unwrap();
//! assert_eq!(g.cells().len(), 6);
//! assert_eq!(g.cells()[0].params["n"], serde_json::json!(2000));
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, bail};
use serde_json::{Map, Value};

/// A parsed grid: parameter name → list of values.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    axes: BTreeMap<String, Vec<Value>>,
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
        let v: Value = serde_json::from_str(s).context("grid JSON")?;
        Grid::from_value(v)
    }

    /// Parses a grid from TOML text (same keys as JSON).
    ///
    /// # Errors
    /// TOML syntax, or as [`Grid::from_json_str`].
    pub fn from_toml_str(s: &str) -> Result<Grid> {
        let t: toml::Table = toml::from_str(s).context("grid TOML")?;
        Grid::from_value(serde_json::to_value(t)?)
    }

    /// Reads a grid file; `.toml` files are TOML, everything else JSON.
    ///
    /// # Errors
    /// I/O or parse errors, naming the file.
    pub fn from_file(path: &Path) -> Result<Grid> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading grid {}", path.display()))?;
        let g = if path.extension().is_some_and(|e| e == "toml") {
            Grid::from_toml_str(&text)
        } else {
            Grid::from_json_str(&text)
        };
        g.with_context(|| format!("grid file {}", path.display()))
    }

    fn from_value(v: Value) -> Result<Grid> {
        let Value::Object(obj) = v else {
            bail!("a grid must be an object of parameter lists")
        };
        let mut axes = BTreeMap::new();
        for (k, v) in obj {
            let list = match (k.as_str(), v) {
                ("seeds", Value::Number(n)) => {
                    let Some(n) = n.as_u64().filter(|&n| n >= 1) else {
                        bail!("`seeds` = {n}: must be a count >= 1 or a list of seeds")
                    };
                    (0..n).map(Value::from).collect()
                }
                (_, Value::Array(a)) => a,
                (_, other) => vec![other],
            };
            if list.is_empty() {
                bail!("grid parameter `{k}` has an empty list");
            }
            let name = if k == "seeds" { "seed".to_string() } else { k };
            if axes.insert(name.clone(), list).is_some() {
                bail!("grid parameter `{name}` given twice (`seed` and `seeds`?)");
            }
        }
        if axes.is_empty() {
            bail!("the grid has no parameters");
        }
        Ok(Grid { axes })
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
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Shard> {
        let (k, n) = s
            .split_once('/')
            .with_context(|| format!("--shard `{s}`: expected k/N, e.g. 2/8"))?;
        let (k, n): (usize, usize) = (
            k.trim()
                .parse()
                .with_context(|| format!("--shard `{s}`: k is not a number"))?,
            n.trim()
                .parse()
                .with_context(|| format!("--shard `{s}`: N is not a number"))?,
        );
        if n == 0 || k == 0 || k > n {
            bail!("--shard `{s}`: need 1 <= k <= N");
        }
        Ok(Shard { k, n })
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
