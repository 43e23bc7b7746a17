//! The examples in the help of `dsep`, `truth`, `generate`, `sweep`, `train`, `eval`, `credit`,
//! `plot` and `errata` work outside the repository: every file an example reads is one an
//! earlier example of the same help wrote (`--out DIR`, `> FILE`), nothing points into the
//! repository's own files (`examples/…`, `configs/…`), and the cheap ones run as printed in an
//! empty directory.

mod common;

use std::process::Command;

use common::{BIN, adacred, text};

/// The subcommands whose help examples are checked.
const SUBCOMMANDS: [&str; 9] = [
    "dsep", "truth", "generate", "sweep", "train", "eval", "credit", "plot", "errata",
];

/// Flags whose value is a file or directory the command reads.
const READS: [&str; 7] = [
    "--masks",
    "--data",
    "--config",
    "--grid",
    "--results",
    "--run",
    "--queries",
];

/// Flags whose value is a file or directory the command writes.
const WRITES: [&str; 2] = ["--out", "--save-data"];

/// The example command lines of `adacred SUB --help` (the indented lines starting `adacred`).
fn examples(sub: &str) -> Vec<String> {
    let o = adacred(&[sub, "--help"]);
    assert!(o.status.success(), "{}", text(&o));
    String::from_utf8(o.stdout)
        .unwrap()
        .lines()
        .filter(|l| l.starts_with("  adacred ") || l.starts_with("  echo "))
        .map(|l| l.trim().to_string())
        .collect()
}

/// Whether `path` is `made` or inside it.
fn within(path: &str, made: &str) -> bool {
    let made = made.trim_end_matches('/');
    path == made || path.starts_with(&format!("{made}/"))
}

#[test]
fn every_example_reads_only_what_an_earlier_example_wrote() {
    for sub in SUBCOMMANDS {
        let lines = examples(sub);
        assert!(!lines.is_empty(), "`adacred {sub} --help` has no example");
        let mut made: Vec<String> = Vec::new();
        for line in &lines {
            let tokens: Vec<&str> = line.split_whitespace().collect();
            for (i, t) in tokens.iter().enumerate() {
                assert!(
                    !t.starts_with("examples/")
                        && !t.starts_with("configs/")
                        && !t.starts_with('/'),
                    "`adacred {sub} --help`: `{line}` points into the repository ({t})"
                );
                let Some(value) = tokens.get(i + 1) else {
                    continue;
                };
                if WRITES.contains(t) || *t == ">" {
                    made.push(value.to_string());
                } else if READS.contains(t) {
                    assert!(
                        made.iter().any(|m| within(value, m)),
                        "`adacred {sub} --help`: `{line}` reads {value}, which no earlier \
                         example writes (written: {made:?})"
                    );
                }
            }
        }
    }
}

/// Runs one example line with `sh` in `dir`, the built binary standing for `adacred`.
fn run_line(line: &str, dir: &std::path::Path) -> std::process::Output {
    let cmd = line.replace("adacred ", &format!("{BIN} "));
    Command::new("sh")
        .args(["-c", &cmd])
        .current_dir(dir)
        .output()
        .unwrap()
}

/// The examples of `dsep`, `truth` and `errata` and the first of `sweep` run as printed in an
/// empty directory; `dsep` answers `separated` or `connected via PATH`.
#[test]
fn the_cheap_examples_run_in_an_empty_directory() {
    for sub in ["dsep", "truth", "errata"] {
        let dir = tempfile::tempdir().unwrap();
        for line in examples(sub) {
            let o = run_line(&line, dir.path());
            assert!(o.status.success(), "`{line}`: {}", text(&o));
            if line.contains("adacred dsep") {
                let out = String::from_utf8(o.stdout).unwrap();
                for answer in out.lines() {
                    assert!(
                        answer.ends_with(": separated")
                            || answer.contains(": connected via ")
                            || answer.starts_with("{\"separated\":"),
                        "`{line}`: {answer}"
                    );
                    assert!(!answer.contains("connected") || !answer.contains('⟂'));
                }
            }
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let first = &examples("sweep")[0];
    assert!(first.contains("--print-example-grid"), "{first}");
    let o = run_line(first, dir.path());
    assert!(o.status.success(), "`{first}`: {}", text(&o));
    let grid = adacred::experiments::sweep::Grid::from_file(&dir.path().join("grid.toml")).unwrap();
    adacred::experiments::sweep::check_grid(&grid).unwrap();
}

/// `dsep --help` explains the absolute-time notation and how it differs from `ci-test`'s.
#[test]
fn dsep_help_explains_absolute_times() {
    let o = adacred(&["dsep", "--help"]);
    let help = String::from_utf8(o.stdout).unwrap();
    assert!(help.contains("g3@4"), "{help}");
    assert!(help.contains("absolute time"), "{help}");
    assert!(help.contains("0..=H"), "{help}");
    assert!(help.contains("g0@-1") && help.contains("ci-test"), "{help}");
}
