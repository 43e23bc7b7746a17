//! Bounded fuzzing of every parser a user can feed, in the test suite (the open-ended runs are
//! the cargo-fuzz targets under `fuzz/`). Inputs: arbitrary bytes, and valid files mutated by
//! byte flips, deletions, insertions, truncation, duplicated lines and extreme numbers.
//! Asserted for every input: no panic, and either a value or an error whose message names the
//! file it came from (a typed error, not a crash). A watchdog turns a hang into a failure.
//!
//! Seeds are fixed (proptest `RngSeed::Fixed`), so a failure reproduces; the case counts keep
//! the whole file under a minute on 2 cores.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

use adacred::causal::Masks;
use adacred::synthetic::{Dataset, Generator, GeneratorConfig};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};

/// The valid files every mutation starts from.
struct Bases {
    _tmp: tempfile::TempDir,
    dir: PathBuf,
    csv: Vec<u8>,
    npy: Vec<u8>,
    masks: Vec<u8>,
    config_json: Vec<u8>,
    config_toml: Vec<u8>,
}

fn bases() -> Bases {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("ds");
    let mut cfg = GeneratorConfig::default();
    cfg.episodes.n_episodes = 2;
    cfg.episodes.horizon = 6;
    Generator::new(&cfg)
        .unwrap()
        .generate()
        .unwrap()
        .write_dir(&dir)
        .unwrap();
    let read = |n: &str| std::fs::read(dir.join(n)).unwrap();
    Bases {
        csv: read("trajectories.csv"),
        npy: read("trajectories.npy"),
        masks: read("masks.json"),
        config_json: read("config.json"),
        config_toml:
            b"seed = 3\n\n[episodes]\nn_episodes = 2\nhorizon = 6\n\n[noise]\nlatent_scale = 0.5\n"
                .to_vec(),
        dir,
        _tmp: tmp,
    }
}

/// One edit of a valid file.
#[derive(Debug, Clone)]
enum Edit {
    Flip(usize, u8),
    Delete(usize, usize),
    Insert(usize, Vec<u8>),
    Truncate(usize),
    DuplicateLine(usize),
    Number(usize, &'static str),
}

fn edit() -> impl Strategy<Value = Edit> {
    let tokens = prop::sample::select(vec![
        "1e308",
        "-1e308",
        "nan",
        "inf",
        "-0",
        "1e-320",
        "18446744073709551616",
        "4294967296",
        "-1",
        "0",
        "\"\"",
        "null",
        "[]",
        "{}",
        ",",
        "\u{feff}",
        "\"x\":1,",
        "\r\n",
    ]);
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Flip(i, b)),
        (any::<usize>(), 1usize..16).prop_map(|(i, n)| Edit::Delete(i, n)),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 1..8))
            .prop_map(|(i, b)| Edit::Insert(i, b)),
        any::<usize>().prop_map(Edit::Truncate),
        any::<usize>().prop_map(Edit::DuplicateLine),
        (any::<usize>(), tokens).prop_map(|(i, t)| Edit::Number(i, t)),
    ]
}

fn apply(base: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut v = base.to_vec();
    for e in edits {
        let n = v.len().max(1);
        match e {
            Edit::Flip(i, b) => {
                if !v.is_empty() {
                    let k = i % v.len();
                    v[k] ^= b | 1;
                }
            }
            Edit::Delete(i, len) => {
                let k = i % n;
                let end = (k + len).min(v.len());
                if k < end {
                    v.drain(k..end);
                }
            }
            Edit::Insert(i, b) => {
                let k = i % (v.len() + 1);
                v.splice(k..k, b.iter().copied());
            }
            Edit::Truncate(i) => v.truncate(i % n),
            Edit::DuplicateLine(i) => {
                let starts: Vec<usize> = std::iter::once(0)
                    .chain(
                        v.iter()
                            .enumerate()
                            .filter(|(_, b)| **b == b'\n')
                            .map(|(k, _)| k + 1),
                    )
                    .filter(|&k| k < v.len())
                    .collect();
                if let Some(&s) = starts.get(i % starts.len().max(1)) {
                    let e = v[s..]
                        .iter()
                        .position(|&b| b == b'\n')
                        .map_or(v.len(), |p| s + p + 1);
                    let line = v[s..e].to_vec();
                    v.splice(e..e, line);
                }
            }
            Edit::Number(i, tok) => {
                // replace the number (or token) at a position by an extreme one
                let k = i % n;
                let is_num = |b: u8| b.is_ascii_digit() || b == b'.' || b == b'-' || b == b'e';
                let mut s = k.min(v.len());
                while s > 0 && is_num(v[s - 1]) {
                    s -= 1;
                }
                let mut e = s;
                while e < v.len() && is_num(v[e]) {
                    e += 1;
                }
                v.splice(s..e, tok.bytes());
            }
        }
    }
    v
}

/// Arbitrary bytes, or a mutated valid file (3 in 4 cases).
fn input(base: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        1 => prop::collection::vec(any::<u8>(), 0..512),
        3 => prop::collection::vec(edit(), 1..6).prop_map(move |e| apply(&base, &e)),
    ]
}

fn runner(cases: u32, seed: u64) -> TestRunner {
    TestRunner::new(Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..Config::default()
    })
}

/// Runs `body` on a worker thread; a run that has not finished after `secs` is a hang
/// (the bodies take well under a second; the limit only catches non-termination).
fn watchdog(name: &str, secs: u64, body: impl FnOnce() + Send + 'static) {
    let (tx, rx) = mpsc::channel();
    let h = std::thread::spawn(move || {
        body();
        let _ = tx.send(());
    });
    match rx.recv_timeout(Duration::from_secs(secs)) {
        Ok(()) => h.join().unwrap(),
        Err(mpsc::RecvTimeoutError::Disconnected) => {
            if let Err(p) = h.join() {
                std::panic::resume_unwind(p)
            }
        }
        Err(mpsc::RecvTimeoutError::Timeout) => panic!("{name}: no answer after {secs} s (hang)"),
    }
}

/// An error must say which file it is about.
fn names_file(msg: &str, file: &Path) -> Result<(), TestCaseError> {
    let name = file.file_name().unwrap().to_string_lossy();
    prop_assert!(
        msg.contains(name.as_ref()),
        "error does not name {name}: {msg}"
    );
    Ok(())
}

fn fuzz_file(
    label: &'static str,
    base: Vec<u8>,
    cases: u32,
    seed: u64,
    setup: impl Fn(&Path) + Send + Sync + 'static,
    file_name: &'static str,
    parse: impl Fn(&Path) -> Result<(), String> + Send + Sync + 'static,
) {
    watchdog(label, 120, move || {
        let tmp = tempfile::tempdir().unwrap();
        setup(tmp.path());
        let file = tmp.path().join(file_name);
        runner(cases, seed)
            .run(&input(base), |bytes| {
                std::fs::write(&file, &bytes).unwrap();
                match parse(&file) {
                    Ok(()) => Ok(()),
                    Err(msg) => names_file(&msg, &file),
                }
            })
            .unwrap();
    });
}

#[test]
fn trajectory_csv() {
    let b = bases();
    fuzz_file(
        "csv",
        b.csv,
        3000,
        1,
        |_| {},
        "t.csv",
        |p| {
            Dataset::read_csv(p, None)
                .map(|_| ())
                .map_err(|e| e.to_string())
        },
    );
}

#[test]
fn trajectory_npy() {
    let b = bases();
    let cols = std::fs::read(b.dir.join("trajectories.columns.json")).unwrap();
    fuzz_file(
        "npy",
        b.npy,
        3000,
        2,
        move |d| std::fs::write(d.join("t.columns.json"), &cols).unwrap(),
        "t.npy",
        |p| {
            Dataset::read_npy(p, None)
                .map(|_| ())
                .map_err(|e| e.to_string())
        },
    );
}

#[test]
fn masks_file_inside_a_dataset_directory() {
    let b = bases();
    let dir = b.dir.clone();
    // the dataset directory without its manifest (which would refuse every edit first)
    fuzz_file(
        "masks",
        b.masks,
        2000,
        3,
        move |d| {
            for n in [
                "trajectories.csv",
                "trajectories.columns.json",
                "config.json",
            ] {
                std::fs::copy(dir.join(n), d.join(n)).unwrap();
            }
        },
        "masks.json",
        |p| {
            Dataset::read_dir(p.parent().unwrap())
                .map(|_| ())
                .map_err(|e| e.to_string())
        },
    );
}

#[test]
fn masks_json_text() {
    let b = bases();
    watchdog("masks text", 60, move || {
        runner(5000, 4)
            .run(&input(b.masks), |bytes| {
                let s = String::from_utf8_lossy(&bytes);
                if let Err(e) = Masks::from_json(&s) {
                    prop_assert!(!e.to_string().is_empty());
                }
                Ok(())
            })
            .unwrap();
    });
}

#[test]
fn generator_config_json_and_toml() {
    let b = bases();
    fuzz_file(
        "config json",
        b.config_json,
        2000,
        5,
        |_| {},
        "c.json",
        |p| {
            GeneratorConfig::from_file(p)
                .map(|_| ())
                .map_err(|e| e.to_string())
        },
    );
    fuzz_file(
        "config toml",
        b.config_toml,
        2000,
        6,
        |_| {},
        "c.toml",
        |p| {
            GeneratorConfig::from_file(p)
                .map(|_| ())
                .map_err(|e| e.to_string())
        },
    );
}

#[test]
fn run_config_json() {
    let base = serde_json::to_vec_pretty(&adacred::model::RunConfig::default()).unwrap();
    fuzz_file(
        "run config",
        base,
        2000,
        7,
        |_| {},
        "run.json",
        |p| {
            adacred::model::RunConfig::from_file(p)
                .map(|_| ())
                .map_err(|e| e.to_string())
        },
    );
}

#[test]
fn sweep_grid_toml_and_json() {
    let toml = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/sweep_grid.toml"
    ))
    .unwrap();
    let json = br#"{"n": [2000, 5000], "d": 10, "mechanism": "linear", "noise": "gaussian",
        "test": "fisher-z", "alpha": 0.05, "correction": "holm", "learner": ["fullci", "lasso"],
        "seeds": 3}"#
        .to_vec();
    let parse = |p: &Path| {
        adacred::experiments::sweep::Grid::from_file(p)
            .map(|_| ())
            .map_err(|e| format!("{e:#}"))
    };
    fuzz_file("grid toml", toml, 1500, 8, |_| {}, "grid.toml", parse);
    fuzz_file("grid json", json, 1500, 9, |_| {}, "grid.json", parse);
}

/// The user's own columns (renamed, reordered, one text column) read through a schema.
#[test]
fn own_columns_through_a_schema() {
    use adacred::synthetic::Schema;
    let b = bases();
    let canon = String::from_utf8(b.csv).unwrap();
    let mut lines = canon.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let own_header: Vec<String> = header.iter().rev().map(|c| format!("my_{c}")).collect();
    let mut text = own_header.join(",") + ",note\n";
    for l in lines {
        let f: Vec<&str> = l.split(',').rev().collect();
        text += &(f.join(",") + ",x\n");
    }
    let g: Vec<String> = header
        .iter()
        .filter(|c| c.starts_with('g'))
        .map(|c| format!("my_{c}"))
        .collect();
    let a: Vec<String> = header
        .iter()
        .filter(|c| c.starts_with('a'))
        .map(|c| format!("my_{c}"))
        .collect();
    let schema = Schema {
        episode: Some("my_episode".into()),
        t: Some("my_t".into()),
        g,
        a,
        r: "my_r".into(),
    };
    fuzz_file(
        "own csv",
        text.into_bytes(),
        2000,
        11,
        |_| {},
        "own.csv",
        move |p| {
            Dataset::load_with_schema(p, &schema)
                .map(|_| ())
                .map_err(|e| e.to_string())
        },
    );
}

/// The `--schema` JSON file.
#[test]
fn schema_json() {
    use adacred::synthetic::Schema;
    let base =
        br#"{"episode": "ep", "t": "day", "g": ["price", "stock"], "a": ["order"], "r": "profit"}"#;
    fuzz_file(
        "schema",
        base.to_vec(),
        2000,
        12,
        |_| {},
        "schema.json",
        |p| Schema::read(p).map(|_| ()).map_err(|e| e.to_string()),
    );
}

/// `score --estimate edges.csv`: an edge list as `recover --export` writes it, mutated.
#[test]
fn score_edges_csv() {
    use adacred::causal::VarNames;
    let base = b"source,target,lag,p,val\ng0,g1,1,0.001,0.5\na0,r,1,1e-300,-0.25\nr,g2,1,,\n";
    fuzz_file(
        "edges csv",
        base.to_vec(),
        2000,
        13,
        |_| {},
        "edges.csv",
        |p| {
            adacred::experiments::score::read_edges_csv(p, &VarNames::canonical(3, 1))
                .map(|_| ())
                .map_err(|e| e.to_string())
        },
    );
}

/// `score --estimate graph.npy`: a Tigramite `<U3` graph as `recover --export` writes it,
/// mutated.
#[test]
fn score_graph_npy() {
    use adacred::causal::{Masks, VarNames};
    use adacred::experiments::export::{ExportInput, write_export};
    use adacred::experiments::score::{VarOrder, read_graph_npy};
    let tmp = tempfile::tempdir().unwrap();
    let mut masks = Masks::empty(2, 1).unwrap();
    masks.set_g_to_r(0, true).unwrap();
    masks.set_g_to_g(1, 0, true).unwrap();
    let names = VarNames::canonical(2, 1);
    write_export(tmp.path(), &ExportInput::masks(&names, &masks)).unwrap();
    let base = std::fs::read(tmp.path().join("graph.npy")).unwrap();
    fuzz_file(
        "graph npy",
        base,
        2000,
        14,
        |_| {},
        "graph.npy",
        move |p| {
            let order = VarOrder::canonical_order(&VarNames::canonical(2, 1));
            read_graph_npy(p, &order, Path::new("masks.json"))
                .map(|_| ())
                .map_err(|e| e.to_string())
        },
    );
}
