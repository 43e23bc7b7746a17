//! End-to-end tests of `adacred sweep`, `adacred sweep merge` and `adacred plot` through the
//! built binary: kill-and-resume, shards, bad grids.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_adacred");

/// 2 sizes × 2 learners × 2 seeds = 8 tiny cells (d = 3).
const GRID: &str = r#"{"n": [500, 1000], "d": 3, "learner": ["fullci", "lasso"], "seeds": 2}"#;

fn setup() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("grid.json");
    std::fs::write(&grid, GRID).unwrap();
    (dir, grid)
}

fn sweep(grid: &Path, out: &Path, extra: &[&str]) {
    let st = Command::new(BIN)
        .args(["sweep", "--no-progress", "--grid"])
        .arg(grid)
        .arg("--out")
        .arg(out)
        .args(extra)
        .status()
        .unwrap();
    assert!(st.success(), "sweep {extra:?} failed");
}

fn line_count(p: &Path) -> usize {
    std::fs::read_to_string(p)
        .map(|s| s.matches('\n').count())
        .unwrap_or(0)
}

#[test]
fn killed_then_resumed_sweep_equals_uninterrupted() {
    let (dir, grid) = setup();
    let full = dir.path().join("full.jsonl");
    sweep(&grid, &full, &[]);
    let expected = std::fs::read(&full).unwrap();
    assert_eq!(line_count(&full), 8);

    // One thread and a 400 ms delay per cell: the 8 cells take ≥ 3 s, so killing right after the
    // first line lands leaves the sweep unfinished.
    let part = dir.path().join("part.jsonl");
    let mut child = Command::new(BIN)
        .args(["sweep", "--no-progress", "--cell-delay-ms", "400", "--grid"])
        .arg(&grid)
        .arg("--out")
        .arg(&part)
        .env("RAYON_NUM_THREADS", "1")
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut polls = 0;
    while line_count(&part) < 1 {
        assert!(polls < 6000, "no line after 60 s");
        assert!(child.try_wait().unwrap().is_none(), "sweep ended early");
        std::thread::sleep(std::time::Duration::from_millis(10));
        polls += 1;
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let done = line_count(&part);
    assert!((1..8).contains(&done), "killed mid-way: {done} lines");

    sweep(&grid, &part, &[]);
    assert_eq!(
        std::fs::read(&part).unwrap(),
        expected,
        "resumed ≠ uninterrupted"
    );
}

#[test]
fn merged_shards_equal_unsharded() {
    let (dir, grid) = setup();
    let full = dir.path().join("full.jsonl");
    sweep(&grid, &full, &[]);
    let mut shards = Vec::new();
    for k in 1..=3 {
        let s = dir.path().join(format!("shard{k}.jsonl"));
        sweep(&grid, &s, &["--shard", &format!("{k}/3")]);
        shards.push(s);
    }
    assert_eq!(shards.iter().map(|s| line_count(s)).sum::<usize>(), 8);
    let merged = dir.path().join("merged.jsonl");
    let st = Command::new(BIN)
        .args(["sweep", "merge", "--grid"])
        .arg(&grid)
        .arg("--out")
        .arg(&merged)
        .args(&shards)
        .status()
        .unwrap();
    assert!(st.success());
    assert_eq!(
        std::fs::read(&merged).unwrap(),
        std::fs::read(&full).unwrap()
    );

    // a missing shard is refused
    let out = Command::new(BIN)
        .args(["sweep", "merge", "--grid"])
        .arg(&grid)
        .arg("--out")
        .arg(dir.path().join("bad.jsonl"))
        .args(&shards[..2])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));

    // plot draws the curves of both methods
    let figs = dir.path().join("figs");
    let out = Command::new(BIN)
        .args(["plot", "--results"])
        .arg(&full)
        .arg("--out")
        .arg(&figs)
        .output()
        .unwrap();
    assert!(out.status.success());
    let svg = std::fs::read_to_string(figs.join("sample_complexity.svg")).unwrap();
    assert!(svg.contains("fullci/fisher-z") && svg.contains("lasso/bic"));
    // the cells record their confusion counts, so auto also draws type-I error and power
    let svg = std::fs::read_to_string(figs.join("type1_power.svg")).unwrap();
    assert!(svg.contains("type-I error") && svg.contains("lasso/bic"));
    assert!(figs.join("type1_power.png").exists());
    // a corrupted middle line: exit 2, naming the file and the line
    let text = std::fs::read_to_string(&full).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines[1] = "{not json";
    let bad = dir.path().join("bad_results.jsonl");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let out = Command::new(BIN)
        .args(["plot", "--results"])
        .arg(&bad)
        .arg("--out")
        .arg(&figs)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad_results.jsonl line 2"), "{err}");
}

#[test]
fn unknown_grid_key_exits_2_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("grid.json");
    std::fs::write(
        &grid,
        r#"{"n": 500, "d": 3, "colour": ["red"], "seeds": 1}"#,
    )
    .unwrap();
    let out = Command::new(BIN)
        .args(["sweep", "--no-progress", "--grid"])
        .arg(&grid)
        .arg("--out")
        .arg(dir.path().join("r.jsonl"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("`colour`") && err.contains("grid.json"),
        "{err}"
    );
    assert_eq!(line_count(&dir.path().join("r.jsonl")), 0, "nothing ran");
}

#[test]
fn resume_with_another_grid_or_shard_exits_2_and_leaves_the_file() {
    let (dir, grid) = setup();
    let out = dir.path().join("r.jsonl");
    sweep(&grid, &out, &["--shard", "1/2"]);
    let before = std::fs::read(&out).unwrap();
    let run = |grid: &Path, extra: &[&str]| {
        Command::new(BIN)
            .args(["sweep", "--no-progress", "--grid"])
            .arg(grid)
            .arg("--out")
            .arg(&out)
            .args(extra)
            .output()
            .unwrap()
    };
    // the same grid with another shard
    let o = run(&grid, &["--shard", "2/2"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("shard 1/2") && err.contains("another --out"),
        "{err}"
    );
    // another grid (one more seed), same shard
    let other = dir.path().join("other.json");
    std::fs::write(&other, GRID.replace("\"seeds\": 2", "\"seeds\": 3")).unwrap();
    let o = run(&other, &["--shard", "1/2"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("another grid"), "{err}");
    assert_eq!(std::fs::read(&out).unwrap(), before, "nothing mixed in");
}

#[test]
fn duplicate_seed_exits_2_naming_axis_and_value() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("grid.toml");
    std::fs::write(&grid, "n = 500\nd = 3\nseeds = [1, 1, 2]\n").unwrap();
    let out = Command::new(BIN)
        .args(["sweep", "--no-progress", "--grid"])
        .arg(&grid)
        .arg("--out")
        .arg(dir.path().join("r.jsonl"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("grid.toml") && err.contains("`seeds`") && err.contains("value 1 twice"),
        "{err}"
    );
}

/// `sweep --print-example-grid` prints a commented TOML grid that the grid parser and the
/// cell checks accept, and `sweep` itself runs it (one cheap cell of it, via a subset made by
/// editing the printed text).
#[test]
fn the_printed_example_grid_is_a_grid_sweep_accepts() {
    let o = Command::new(BIN)
        .args(["sweep", "--print-example-grid"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(text.starts_with('#'), "commented: {text}");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("grid.toml");
    std::fs::write(&file, &text).unwrap();
    let grid = adacred::experiments::sweep::Grid::from_file(&file).unwrap();
    let specs = adacred::experiments::sweep::check_grid(&grid).unwrap();
    assert_eq!(specs.len(), 60);
    // the same text with smaller values runs through `adacred sweep`
    let small = text
        .replace("n = [2000, 5000, 20000]", "n = 500")
        .replace("d = 10\n", "d = 3\n")
        .replace("seeds = 10", "seeds = 1");
    assert_ne!(small, text);
    let small_file = dir.path().join("small.toml");
    std::fs::write(&small_file, small).unwrap();
    let out = dir.path().join("results.jsonl");
    sweep(&small_file, &out, &[]);
    assert_eq!(line_count(&out), 2, "fullci and lasso");
    // it cannot be combined with a run
    let o = Command::new(BIN)
        .args(["sweep", "--print-example-grid", "--grid"])
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}
