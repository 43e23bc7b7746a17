//! End-to-end tests of `adacred verify` through the built binary: the default passes and its
//! report has every section; same seed ⇒ same report (timings aside); `--data` of the default's
//! saved directory reproduces the default's checks; a directory without masks.json skips the
//! checks that need the truth; corrupted data and bad configs exit with code 2 naming the file
//! and the field.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_adacred");

fn verify(args: &[&str], out: &Path) -> Output {
    Command::new(BIN)
        .arg("verify")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

fn report(dir: &Path) -> Value {
    let text = std::fs::read_to_string(dir.join("report.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// The report without the parts that may differ between runs on the same data: `timings`
/// (wall clock) and `input` (where the data came from).
fn without(mut r: Value, keys: &[&str]) -> Value {
    for k in keys {
        r.as_object_mut().unwrap().remove(*k);
    }
    r
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Width and height of a PNG file (its IHDR chunk).
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert!(b.len() > 24 && &b[12..16] == b"IHDR", "{}", path.display());
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

/// Width and height of an SVG document written by plotters (`<svg width="W" height="H" …`).
fn svg_size(svg: &str) -> (u32, u32) {
    let attr = |name: &str| -> u32 {
        let at = svg.find(&format!("{name}=\"")).unwrap() + name.len() + 2;
        let end = at + svg[at..].find('"').unwrap();
        svg[at..end].parse().unwrap()
    };
    (attr("width"), attr("height"))
}

#[test]
fn default_passes_writes_every_section_and_saved_data_reproduces_it() {
    let tmp = tempfile::tempdir().unwrap();
    let (r1, r2, r3, data) = (
        tmp.path().join("r1"),
        tmp.path().join("r2"),
        tmp.path().join("r3"),
        tmp.path().join("data"),
    );
    let o = verify(&["--save-data", data.to_str().unwrap()], &r1);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let rep = report(&r1);
    let keys: Vec<&str> = rep
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    let mut expected = adacred::experiments::report::REPORT_SECTIONS.to_vec();
    expected.sort_unstable();
    let mut got = keys.clone();
    got.sort_unstable();
    assert_eq!(got, expected);
    for section in [
        "truth",
        "dataset",
        "fullci",
        "lasso",
        "world_model",
        "credit",
        "errata",
    ] {
        assert!(
            rep[section].is_object() || rep[section].is_array(),
            "{section}"
        );
    }
    // every stage has a timing; every check passes; the summary agrees
    let stages: Vec<&str> = rep["timings"]["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    for (key, _) in adacred::experiments::verify::STAGES {
        assert!(stages.contains(key), "no timing for {key}");
    }
    let checks = rep["checks"].as_array().unwrap();
    assert!(checks.len() >= 11, "{checks:?}");
    assert!(checks.iter().all(|c| c["verdict"] == "pass"), "{checks:?}");
    assert_eq!(rep["summary"]["failed"], 0);
    assert_eq!(rep["summary"]["exit_code"], 0);
    assert_eq!(rep["errata"].as_array().unwrap().len(), 6);
    // truth and recovery agree with the printed text
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains(&format!("{} of {} checks hold", checks.len(), checks.len())));
    assert_eq!(rep["truth"]["g_min"], rep["fullci"]["g_min"]);
    // the figures exist, are SVG with a PNG of the same size next to each, and report.md
    // links them
    let md = std::fs::read_to_string(r1.join("report.md")).unwrap();
    let listed: Vec<&str> = rep["figures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    for f in &listed {
        let f = *f;
        let bytes = std::fs::read(r1.join(f)).unwrap();
        if let Some(stem) = f.strip_suffix(".svg") {
            let body = String::from_utf8(bytes).unwrap();
            assert!(body.starts_with("<svg"), "{f}");
            let png = format!("{stem}.png");
            assert!(
                listed.contains(&png.as_str()),
                "{f} has no PNG in {listed:?}"
            );
            assert_eq!(png_size(&r1.join(&png)), svg_size(&body), "{png} vs {f}");
        } else if f.ends_with(".png") {
            assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{f}");
            let svg = f.replace(".png", ".svg");
            assert!(listed.contains(&svg.as_str()), "{f} without its SVG");
        } else {
            assert!(String::from_utf8(bytes).unwrap().contains("digraph"), "{f}");
        }
        assert!(
            md.contains(&format!("({f})")),
            "report.md does not link {f}"
        );
    }
    for f in [
        "masks_fullci.svg",
        "masks_lasso.svg",
        "masks_world_model.svg",
        "fullci_pvalues.svg",
        "credit.svg",
        "e1_witness.svg",
        "e1_witness.dot",
    ] {
        assert!(r1.join(f).exists(), "{f}");
        if let Some(stem) = f.strip_suffix(".svg") {
            assert!(r1.join(format!("{stem}.png")).exists(), "{stem}.png");
        }
    }

    // same seed ⇒ the same report except the timings
    let o = verify(&[], &r3);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(
        without(report(&r3), &["timings"]),
        without(rep.clone(), &["timings"])
    );

    // the saved directory reproduces the default's checks and every stage's data
    let o = verify(&["--data", data.to_str().unwrap()], &r2);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let from_dir = report(&r2);
    assert_eq!(from_dir["input"]["source"]["kind"], "data");
    assert_eq!(from_dir["input"]["seed"], rep["input"]["seed"]);
    assert_eq!(
        without(from_dir, &["timings", "input"]),
        without(rep, &["timings", "input"])
    );
}

/// A small dataset directory (20 episodes × 30 rows).
fn small_dir(root: &Path, name: &str) -> std::path::PathBuf {
    let dir = root.join(name);
    let st = Command::new(BIN)
        .args([
            "generate",
            "--seed",
            "1",
            "--episodes",
            "20",
            "--horizon",
            "30",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", text(&st));
    dir
}

#[test]
fn corrupted_data_exits_2_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("report");

    // truncated in the middle of a row
    let dir = small_dir(tmp.path(), "truncated");
    let csv = dir.join("trajectories.csv");
    let full = std::fs::read(&csv).unwrap();
    std::fs::write(&csv, &full[..full.len() * 2 / 3]).unwrap();
    let o = verify(&["--data", dir.to_str().unwrap()], &out);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("trajectories.csv"), "{}", text(&o));

    // garbage masks.json
    let dir = small_dir(tmp.path(), "garbage");
    std::fs::write(dir.join("masks.json"), "{ not json").unwrap();
    let o = verify(&["--data", dir.to_str().unwrap()], &out);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("masks.json"), "{}", text(&o));

    // valid masks.json of the wrong size
    let dir = small_dir(tmp.path(), "wrong_size");
    std::fs::write(
        dir.join("masks.json"),
        r#"{"g_to_g": [[1]], "a_to_g": [[0, 0]], "r_to_g": [0], "g_to_r": [1], "a_to_r": [0, 0], "g_to_o": [1]}"#,
    )
    .unwrap();
    let o = verify(&["--data", dir.to_str().unwrap()], &out);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("masks.json"), "{}", text(&o));

    // an out-of-range config.json
    let dir = small_dir(tmp.path(), "bad_config");
    let cfg = std::fs::read_to_string(dir.join("config.json")).unwrap();
    let bad = cfg.replace("\"n_episodes\": 20", "\"n_episodes\": 0");
    assert_ne!(bad, cfg);
    std::fs::write(dir.join("config.json"), bad).unwrap();
    let o = verify(&["--data", dir.to_str().unwrap()], &out);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("config.json") && text(&o).contains("episodes.n_episodes"));

    // a directory that does not exist
    let o = verify(&["--data", tmp.path().join("nope").to_str().unwrap()], &out);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("nope"));
    // nothing was reported for bad input
    assert!(!out.join("report.json").exists());
}

#[test]
fn bad_config_exits_2_naming_the_field() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("report");
    let cases = [
        (
            "range.json",
            r#"{"episodes": {"horizon": 1}}"#,
            "episodes.horizon",
        ),
        ("unknown.json", r#"{"sede": 3}"#, "sede"),
        (
            "range.toml",
            "[episodes]\nhorizon = 1\n",
            "episodes.horizon",
        ),
        ("syntax.toml", "[episodes\n", "syntax.toml"),
    ];
    for (name, body, field) in cases {
        let p = tmp.path().join(name);
        std::fs::write(&p, body).unwrap();
        let o = verify(&["--config", p.to_str().unwrap()], &out);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", text(&o));
        assert!(text(&o).contains(field), "{name}: {}", text(&o));
        assert!(text(&o).contains(name), "{name}: {}", text(&o));
    }
    // --data and --config exclude each other
    let p = tmp.path().join("range.json");
    let o = verify(
        &[
            "--config",
            p.to_str().unwrap(),
            "--data",
            tmp.path().to_str().unwrap(),
        ],
        &out,
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("cannot be used with"), "{}", text(&o));
}

#[test]
fn data_without_truth_skips_the_checks_that_need_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = small_dir(tmp.path(), "no_truth");
    for f in ["masks.json", "weights.json"] {
        std::fs::remove_file(dir.join(f)).unwrap();
    }
    let out = tmp.path().join("report");
    let o = verify(&["--data", dir.to_str().unwrap()], &out);
    // skipped checks do not fail the run; the errata checks need no truth and hold
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let rep = report(&out);
    assert!(rep["truth"].is_null());
    let verdict = |id: &str| {
        rep["checks"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["id"] == id)
            .map(|c| c["verdict"].as_str().unwrap().to_string())
            .unwrap_or_else(|| panic!("no check {id}"))
    };
    for id in [
        "theorem1",
        "fullci_exact",
        "fullci_g_min",
        "credit_structural_lasso",
        "credit_direct",
    ] {
        assert_eq!(verdict(id), "skipped", "{id}");
    }
    for e in 1..=6 {
        assert_eq!(verdict(&format!("errata_E{e}")), "pass");
    }
    assert_eq!(rep["summary"]["skipped"], 5);
    // recovered masks are still drawn, without a truth to colour them against
    let svg = std::fs::read_to_string(out.join("masks_fullci.svg")).unwrap();
    assert!(svg.contains("no truth"));
    assert!(String::from_utf8_lossy(&o.stdout).contains("5 skipped: no truth"));
}
