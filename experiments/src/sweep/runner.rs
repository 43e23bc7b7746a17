//! Running a sweep: cells in parallel (rayon), one JSONL line per finished cell, resumable and
//! shardable.
//!
//! Each finished cell is appended as one line `{"index":..,"key":..,"params":{..},"result":{..}}`
//! with a single `write_all` + flush under a lock, so a kill loses at most the cells in flight.
//! On (re)start the file is read, a torn last line is dropped, finished cells are skipped, and
//! at the end the file is rewritten atomically in cell order — so an interrupted-and-resumed
//! sweep and an uninterrupted one end with byte-identical files (results must be deterministic:
//! no timings inside `result`).

use std::collections::BTreeMap;
use std::fs::OpenOptions;
use std::io::Write;
use std::path::Path;
use std::sync::Mutex;

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;
use serde_json::Value;

use super::grid::{Cell, Grid, Shard};
use super::result::SweepLine;
use crate::atomic_write;
use crate::error::{ExperimentsError, Result};

/// Reads the finished lines of a results file: key → line. A torn final line (no trailing
/// newline or invalid JSON) is ignored; a torn line elsewhere is an error.
///
/// # Errors
/// I/O errors, or a malformed line that is not the last one.
pub fn read_results(path: &Path) -> Result<BTreeMap<String, Value>> {
    let mut out = BTreeMap::new();
    if !path.exists() {
        return Ok(out);
    }
    let text = std::fs::read_to_string(path).map_err(ExperimentsError::io("reading", path))?;
    let complete = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        let last = i + 1 == lines.len();
        match serde_json::from_str::<Value>(line) {
            Ok(v) if v.get("key").and_then(Value::as_str).is_some() && (!last || complete) => {
                let key = v["key"].as_str().expect("checked").to_string();
                out.insert(key, v);
            }
            _ if last => {} // torn last line from an interrupted run
            Err(e) => return Err(bad_line(path, i + 1, format!("is not valid JSON: {e}"))),
            Ok(_) => return Err(bad_line(path, i + 1, "has no \"key\"".into())),
        }
    }
    Ok(out)
}

fn bad_line(file: &Path, line: usize, reason: String) -> ExperimentsError {
    ExperimentsError::ResultsLine {
        file: file.into(),
        line,
        reason,
    }
}

fn merge_error(reason: String) -> ExperimentsError {
    ExperimentsError::Merge { reason }
}

fn write_sorted(path: &Path, lines: &BTreeMap<String, Value>) -> Result<()> {
    let mut sorted: Vec<&Value> = lines.values().collect();
    sorted.sort_by_key(|v| v["index"].as_u64().unwrap_or(u64::MAX));
    let mut buf = String::new();
    for v in sorted {
        buf.push_str(&serde_json::to_string(v)?);
        buf.push('\n');
    }
    atomic_write(path, buf.as_bytes())
}

/// Summary of one sweep invocation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SweepSummary {
    /// Cells in this shard.
    pub cells: usize,
    /// Cells already finished before this run.
    pub skipped: usize,
    /// Cells run now.
    pub ran: usize,
}

/// Runs every unfinished cell of `grid` (restricted to `shard`) with `run`, appending one
/// [`SweepLine`] per cell to `out` (its `result` is what `run` returned, e.g. a
/// [`super::CellResult`]). `run` must be deterministic in the cell's parameters.
///
/// # Errors
/// I/O errors or the first cell error (finished cells stay in the file).
pub fn run_sweep<F, R>(
    grid: &Grid,
    shard: Option<Shard>,
    out: &Path,
    progress: bool,
    run: F,
) -> Result<SweepSummary>
where
    F: Fn(&Cell) -> Result<R> + Sync,
    R: Serialize,
{
    let done = read_results(out)?;
    // Drop a torn tail before appending.
    write_sorted(out, &done)?;
    let cells: Vec<Cell> = grid
        .cells()
        .into_iter()
        .filter(|c| shard.is_none_or(|s| s.contains(c)))
        .collect();
    let todo: Vec<&Cell> = cells
        .iter()
        .filter(|c| !done.contains_key(&c.key()))
        .collect();
    let file = OpenOptions::new()
        .append(true)
        .create(true)
        .open(out)
        .map_err(ExperimentsError::io("opening", out))?;
    let file = Mutex::new(file);
    let bar = if progress {
        ProgressBar::new(todo.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} cells  elapsed {elapsed}  eta {eta}")
            .expect("valid template"),
    );
    todo.par_iter().try_for_each(|cell| -> Result<()> {
        let result = run(cell).map_err(|e| ExperimentsError::Cell {
            index: cell.index,
            key: cell.key(),
            source: Box::new(e),
        })?;
        let line = SweepLine {
            index: cell.index,
            key: cell.key(),
            params: cell.params.clone(),
            result,
        };
        let mut s = serde_json::to_string(&line)?;
        s.push('\n');
        let mut f = file.lock().expect("no panics while holding the lock");
        f.write_all(s.as_bytes())
            .and_then(|()| f.flush())
            .map_err(ExperimentsError::io("appending to", out))?;
        bar.inc(1);
        Ok(())
    })?;
    bar.finish_and_clear();
    drop(file);
    let all = read_results(out)?;
    write_sorted(out, &all)?;
    Ok(SweepSummary {
        cells: cells.len(),
        skipped: cells.len() - todo.len(),
        ran: todo.len(),
    })
}

/// Merges shard result files into `out`, checking that every cell of `grid` is present exactly
/// once (duplicates with identical content are tolerated only across the same key and value).
///
/// # Errors
/// Missing cells (listed), conflicting duplicates, or cells not in the grid.
pub fn merge_shards(grid: &Grid, inputs: &[&Path], out: &Path) -> Result<usize> {
    let cells = grid.cells();
    let keys: BTreeMap<String, usize> = cells.iter().map(|c| (c.key(), c.index)).collect();
    let mut merged: BTreeMap<String, Value> = BTreeMap::new();
    for p in inputs {
        for (k, v) in read_results(p)? {
            if !keys.contains_key(&k) {
                return Err(merge_error(format!(
                    "{}: cell {k} is not in the grid",
                    p.display()
                )));
            }
            if let Some(prev) = merged.get(&k) {
                return Err(merge_error(if prev != &v {
                    format!(
                        "cell {k} appears twice with different results ({})",
                        p.display()
                    )
                } else {
                    format!(
                        "cell {k} appears in more than one shard file ({})",
                        p.display()
                    )
                }));
            }
            merged.insert(k, v);
        }
    }
    let missing: Vec<usize> = cells
        .iter()
        .filter(|c| !merged.contains_key(&c.key()))
        .map(|c| c.index)
        .collect();
    if !missing.is_empty() {
        return Err(merge_error(format!(
            "{} of {} cells missing after merge, e.g. cell indices {:?}",
            missing.len(),
            cells.len(),
            &missing[..missing.len().min(10)]
        )));
    }
    write_sorted(out, &merged)?;
    Ok(merged.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn grid() -> Grid {
        Grid::from_json_str(r#"{"x":[1,2,3,4],"y":["a","b"],"seeds":3}"#).unwrap()
    }

    // A deterministic stand-in for a real experiment: the result depends only on the params.
    fn run(cell: &Cell) -> Result<Value> {
        let x = cell.params["x"].as_i64().unwrap();
        let s = cell.params["seed"].as_i64().unwrap();
        Ok(json!({"score": x * 10 + s, "tag": cell.params["y"]}))
    }

    #[test]
    fn resume_after_torn_write_equals_uninterrupted() {
        let dir = tempfile::tempdir().unwrap();
        let full = dir.path().join("full.jsonl");
        let s = run_sweep(&grid(), None, &full, false, run).unwrap();
        assert_eq!((s.cells, s.skipped, s.ran), (24, 0, 24));
        let reference = std::fs::read(&full).unwrap();

        // Simulate a kill: keep 10 complete lines and half of the 11th.
        let text = String::from_utf8(reference.clone()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let mut torn = lines[..10].join("\n");
        torn.push('\n');
        torn.push_str(&lines[10][..lines[10].len() / 2]);
        let part = dir.path().join("part.jsonl");
        std::fs::write(&part, torn).unwrap();
        let s = run_sweep(&grid(), None, &part, false, run).unwrap();
        assert_eq!((s.skipped, s.ran), (10, 14));
        assert_eq!(std::fs::read(&part).unwrap(), reference);
        // A second resume runs nothing.
        let s = run_sweep(&grid(), None, &part, false, run).unwrap();
        assert_eq!(s.ran, 0);
    }

    #[test]
    fn merged_shards_equal_unsharded() {
        let dir = tempfile::tempdir().unwrap();
        let full = dir.path().join("full.jsonl");
        run_sweep(&grid(), None, &full, false, run).unwrap();
        let mut paths = Vec::new();
        for k in 1..=3 {
            let p = dir.path().join(format!("s{k}.jsonl"));
            run_sweep(&grid(), Some(Shard { k, n: 3 }), &p, false, run).unwrap();
            paths.push(p);
        }
        let merged = dir.path().join("merged.jsonl");
        let refs: Vec<&Path> = paths.iter().map(|p| p.as_path()).collect();
        assert_eq!(merge_shards(&grid(), &refs, &merged).unwrap(), 24);
        assert_eq!(
            std::fs::read(&merged).unwrap(),
            std::fs::read(&full).unwrap()
        );
        // Missing shard and duplicated shard are both errors.
        assert!(
            merge_shards(&grid(), &refs[..2], &merged)
                .unwrap_err()
                .to_string()
                .contains("missing")
        );
        let dup = [refs[0], refs[0], refs[1], refs[2]];
        assert!(merge_shards(&grid(), &dup, &merged).is_err());
    }

    #[test]
    fn corrupt_middle_line_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.jsonl");
        std::fs::write(
            &p,
            "{\"key\":\"a\",\"index\":0}\nnot json\n{\"key\":\"b\",\"index\":1}\n",
        )
        .unwrap();
        assert!(read_results(&p).unwrap_err().to_string().contains("line 2"));
    }
}
