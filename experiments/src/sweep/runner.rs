//! Running a sweep: cells in parallel (rayon), one JSONL line per finished cell, resumable and
//! shardable.
//!
//! Each finished cell is appended as one line `{"index":..,"key":..,"params":{..},"result":{..}}`
//! with a single `write_all` + flush under a lock, so a kill loses at most the cells in flight.
//! On (re)start the file is read, a torn last line is dropped, finished cells are skipped, and
//! at the end the file is rewritten atomically in cell order — so an interrupted-and-resumed
//! sweep and an uninterrupted one end with byte-identical files (results must be deterministic:
//! no timings inside `result`).
//!
//! Every line records the grid's hash and the shard that wrote it ([`SweepLine::grid`],
//! [`SweepLine::shard`]); resuming into a file written by another grid or shard is refused
//! with [`ExperimentsError::ResumeMismatch`] instead of mixing cells of two runs. A file written
//! before lines recorded them is resumed only if every line is a cell of this grid (same key,
//! same index) and of this shard; its lines are then stamped.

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

/// Checks that the finished lines of `out` were written by this grid and shard (see the module
/// docs) and stamps lines of older files that lack the record.
fn check_resume(
    out: &Path,
    grid: &Grid,
    shard: Option<Shard>,
    done: &mut BTreeMap<String, Value>,
) -> Result<()> {
    let hash = grid.hash();
    let shard_text = shard.map(|s| s.to_string());
    let show = |s: Option<&str>| s.map_or("none (the whole grid)".to_string(), str::to_string);
    let index: BTreeMap<String, usize> = grid.cells().iter().map(|c| (c.key(), c.index)).collect();
    let mismatch =
        |what: String, recorded: String, current: String| ExperimentsError::ResumeMismatch {
            file: out.into(),
            what,
            recorded,
            current,
        };
    for (key, line) in done.iter_mut() {
        let recorded_grid = line.get("grid").and_then(Value::as_str);
        let recorded_shard = line.get("shard").and_then(Value::as_str);
        match recorded_grid {
            Some(g) if g != hash => {
                return Err(mismatch(
                    "it was written by another grid".into(),
                    format!("grid {g}"),
                    format!("grid {hash} ({} cells)", index.len()),
                ));
            }
            Some(_) => {}
            None => {
                // a file from before lines recorded their grid: accept only cells of this grid
                let at = line.get("index").and_then(Value::as_u64);
                if index.get(key).map(|&i| i as u64) != at {
                    return Err(mismatch(
                        format!(
                            "its cell {key} (index {}) is not cell of this grid at that index                              (the file predates grid records and was written by another grid)",
                            at.map_or("?".into(), |i| i.to_string())
                        ),
                        "another grid".into(),
                        format!("grid {hash} ({} cells)", index.len()),
                    ));
                }
            }
        }
        if recorded_grid.is_some() && recorded_shard != shard_text.as_deref() {
            return Err(mismatch(
                "it was written by another shard".into(),
                format!("shard {}", show(recorded_shard)),
                format!("shard {}", show(shard_text.as_deref())),
            ));
        }
        if recorded_grid.is_none() {
            let in_shard =
                shard.is_none_or(|s| index.get(key).is_some_and(|&i| i % s.n == s.k - 1));
            if !in_shard {
                return Err(mismatch(
                    format!("its cell {key} is not in this shard"),
                    "another shard".into(),
                    format!("shard {}", show(shard_text.as_deref())),
                ));
            }
            if let Value::Object(o) = line {
                o.insert("grid".into(), Value::from(hash.clone()));
                if let Some(s) = &shard_text {
                    o.insert("shard".into(), Value::from(s.clone()));
                }
            }
        }
    }
    Ok(())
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
/// [`ExperimentsError::ResumeMismatch`] when `out` holds lines of another grid or shard (nothing
/// runs and the file is left as it is); I/O errors or the first cell error (finished cells stay
/// in the file).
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
    let mut done = read_results(out)?;
    check_resume(out, grid, shard, &mut done)?;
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
            grid: Some(grid.hash()),
            index: cell.index,
            key: cell.key(),
            params: cell.params.clone(),
            result,
            shard: shard.map(|s| s.to_string()),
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
/// once. The merged lines record the grid and no shard, so the merged file equals the file of
/// an unsharded run.
///
/// # Errors
/// Missing cells (listed), a cell in more than one file, cells not in the grid, or a line
/// written by another grid.
pub fn merge_shards(grid: &Grid, inputs: &[&Path], out: &Path) -> Result<usize> {
    let cells = grid.cells();
    let hash = grid.hash();
    let keys: BTreeMap<String, usize> = cells.iter().map(|c| (c.key(), c.index)).collect();
    let mut merged: BTreeMap<String, Value> = BTreeMap::new();
    for p in inputs {
        for (k, mut v) in read_results(p)? {
            if let Some(g) = v.get("grid").and_then(Value::as_str)
                && g != hash
            {
                return Err(merge_error(format!(
                    "{}: written by grid {g}, not by this grid {hash}: merge shards of one grid",
                    p.display()
                )));
            }
            if let Value::Object(o) = &mut v {
                o.insert("grid".into(), Value::from(hash.clone()));
                o.remove("shard");
            }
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
    fn resume_with_another_grid_or_shard_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("r.jsonl");
        run_sweep(&grid(), Some(Shard { k: 1, n: 2 }), &out, false, run).unwrap();
        let before = std::fs::read(&out).unwrap();
        // another grid: refused, nothing written
        let other = Grid::from_json_str(r#"{"x":[1,2,3,4,5],"y":["a","b"],"seeds":3}"#).unwrap();
        let e = run_sweep(&other, Some(Shard { k: 1, n: 2 }), &out, false, run).unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(e, ExperimentsError::ResumeMismatch { .. }),
            "{msg}"
        );
        assert!(
            msg.contains("another grid") && msg.contains("another --out"),
            "{msg}"
        );
        // another shard, or no shard, of the same grid: refused
        let e = run_sweep(&grid(), Some(Shard { k: 2, n: 2 }), &out, false, run).unwrap_err();
        assert!(
            e.to_string().contains("shard 1/2") && e.to_string().contains("shard 2/2"),
            "{e}"
        );
        let e = run_sweep(&grid(), None, &out, false, run).unwrap_err();
        assert!(e.to_string().contains("another shard"), "{e}");
        assert_eq!(
            std::fs::read(&out).unwrap(),
            before,
            "a refused resume writes nothing"
        );
        // the same grid and shard resumes (nothing left to run)
        let s = run_sweep(&grid(), Some(Shard { k: 1, n: 2 }), &out, false, run).unwrap();
        assert_eq!((s.skipped, s.ran), (12, 0));
    }

    #[test]
    fn old_files_without_records_resume_only_when_they_fit_the_grid() {
        let dir = tempfile::tempdir().unwrap();
        let full = dir.path().join("full.jsonl");
        run_sweep(&grid(), None, &full, false, run).unwrap();
        let reference = std::fs::read_to_string(&full).unwrap();
        assert!(
            reference
                .lines()
                .all(|l| l.starts_with(&format!("{{\"grid\":\"{}\"", grid().hash())))
        );
        // strip the records: a file of the earlier format, 10 of 24 cells done
        let old: Vec<String> = reference
            .lines()
            .take(10)
            .map(|l| {
                let mut v: Value = serde_json::from_str(l).unwrap();
                v.as_object_mut().unwrap().remove("grid");
                serde_json::to_string(&v).unwrap()
            })
            .collect();
        let part = dir.path().join("old.jsonl");
        std::fs::write(&part, old.join("\n") + "\n").unwrap();
        let s = run_sweep(&grid(), None, &part, false, run).unwrap();
        assert_eq!((s.skipped, s.ran), (10, 14));
        assert_eq!(
            std::fs::read_to_string(&part).unwrap(),
            reference,
            "old lines are stamped"
        );
        // an old file of another grid (indices do not match) is refused
        std::fs::write(&part, old.join("\n") + "\n").unwrap();
        // (x has 5 values: the old line of cell x=1, y=a, seed=1 is at index 8, here at 10)
        let other = Grid::from_json_str(r#"{"x":[1,2,3,4,5],"y":["a","b"],"seeds":3}"#).unwrap();
        let e = run_sweep(&other, None, &part, false, run).unwrap_err();
        assert!(matches!(e, ExperimentsError::ResumeMismatch { .. }), "{e}");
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
