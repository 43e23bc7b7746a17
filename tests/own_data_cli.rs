//! The user's own trajectories: columns in any order with their own names, read through
//! `--schema FILE` or the column flags, recovered exactly as the canonical file is, with the
//! user's names in the text tables and in JSON `var_names`.

mod common;

use std::path::Path;

use common::{adacred, text};

/// Writes `dir/own.csv`: the canonical trajectories of `data` with every column renamed
/// (`g{i}` → `lvl_{i}`, `a{k}` → `act_{k}`, r → profit, episode → store, t → day), the column
/// order reversed, and an extra text column `note` the schema does not name.
fn write_own_csv(data: &Path, dir: &Path) -> (usize, usize) {
    let canon = std::fs::read_to_string(data.join("trajectories.csv")).unwrap();
    let mut lines = canon.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rename = |c: &str| -> String {
        match c {
            "episode" => "store".into(),
            "t" => "day".into(),
            "r" => "profit".into(),
            g if g.starts_with('g') => format!("lvl_{}", &g[1..]),
            a => format!("act_{}", &a[1..]),
        }
    };
    let mut out: Vec<String> = header.iter().rev().map(|c| rename(c)).collect();
    out.push("note".into());
    let mut text = out.join(",") + "\n";
    for l in lines {
        let mut f: Vec<&str> = l.split(',').rev().collect();
        f.push("free text");
        text += &(f.join(",") + "\n");
    }
    std::fs::write(dir.join("own.csv"), text).unwrap();
    let d = header.iter().filter(|c| c.starts_with('g')).count();
    let m = header.iter().filter(|c| c.starts_with('a')).count();
    let list = |p: &str, n: usize| -> Vec<String> { (0..n).map(|i| format!("{p}{i}")).collect() };
    let schema = serde_json::json!({
        "episode": "store", "t": "day", "g": list("lvl_", d), "a": list("act_", m), "r": "profit"
    });
    std::fs::write(dir.join("schema.json"), schema.to_string()).unwrap();
    (d, m)
}

fn json_of(args: &[&str]) -> serde_json::Value {
    let o = adacred(args);
    assert!(o.status.success(), "{}", text(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn own_columns_in_any_order_are_recovered_as_the_canonical_file_with_their_names() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("ex1");
    let o = adacred(&["generate", "--seed", "1", "--out", data.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let (d, m) = write_own_csv(&data, tmp.path());
    let own = tmp.path().join("own.csv");
    let schema = tmp.path().join("schema.json");
    let canon = json_of(&["recover", "--data", data.to_str().unwrap(), "--json"]);
    let by_file = json_of(&[
        "recover",
        "--data",
        own.to_str().unwrap(),
        "--schema",
        schema.to_str().unwrap(),
        "--json",
    ]);
    let g: Vec<String> = (0..d).map(|i| format!("lvl_{i}")).collect();
    let a: Vec<String> = (0..m).map(|k| format!("act_{k}")).collect();
    let by_flags = json_of(&[
        "recover",
        "--data",
        own.to_str().unwrap(),
        "--g",
        &g.join(","),
        "--a",
        &a.join(","),
        "--r",
        "profit",
        "--episode",
        "store",
        "--t",
        "day",
        "--json",
    ]);
    // the same masks and p-values as the canonical file: only names and order differ
    for est in [&by_file, &by_flags] {
        assert_eq!(est["masks"], canon["masks"]);
        // both stream the same rows in the same order through the blocked covariance: the
        // same bits
        assert_eq!(est["p_values"], canon["p_values"]);
        let names: Vec<String> = serde_json::from_value(est["var_names"].clone()).unwrap();
        let want: Vec<String> = g
            .iter()
            .chain(&a)
            .cloned()
            .chain(["profit".into()])
            .collect();
        assert_eq!(names, want);
    }
    let canon_names: Vec<String> = serde_json::from_value(canon["var_names"].clone()).unwrap();
    assert_eq!(canon_names[0], "g0");
    // the text table speaks the user's names, the ignored column is reported
    let o = adacred(&[
        "recover",
        "--data",
        own.to_str().unwrap(),
        "--schema",
        schema.to_str().unwrap(),
    ]);
    let out = text(&o);
    assert!(o.status.success(), "{out}");
    assert!(
        out.contains("lvl_0@t-1") && out.contains("profit@t"),
        "{out}"
    );
    assert!(out.contains("ignored: note"), "{out}");
    assert!(!out.contains("g0@t"), "{out}");
}

#[test]
fn ci_test_and_learn_masks_take_the_users_names() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("ex1");
    assert!(
        adacred(&["generate", "--seed", "1", "--out", data.to_str().unwrap()])
            .status
            .success()
    );
    write_own_csv(&data, tmp.path());
    let own = tmp.path().join("own.csv");
    let schema = tmp.path().join("schema.json");
    let (own, schema) = (own.to_str().unwrap(), schema.to_str().unwrap());
    // the user's name and the canonical name give the same test
    let named = json_of(&[
        "ci-test", "--data", own, "--schema", schema, "--x", "lvl_1@-1", "--y", "lvl_0@0",
        "--given", "lvl_0@-1", "--json",
    ]);
    let canon = json_of(&[
        "ci-test",
        "--data",
        data.to_str().unwrap(),
        "--x",
        "g1@-1",
        "--y",
        "g0@0",
        "--given",
        "g0@-1",
        "--json",
    ]);
    assert_eq!(named["result"], canon["result"]);
    assert_eq!(named["x"], "lvl_1@-1");
    let p = named["result"]["p_value"].as_f64().unwrap();
    assert_eq!(named["dependent"].as_bool().unwrap(), p < 0.05);
    assert_eq!(named["alpha"].as_f64().unwrap(), 0.05);
    // the text form prints the decision at --alpha
    let o = adacred(&[
        "ci-test", "--data", own, "--schema", schema, "--x", "lvl_1@-1", "--y", "lvl_0@0",
        "--alpha", "0.01",
    ]);
    let out = text(&o);
    assert!(out.contains("decision at alpha = 0.01"), "{out}");
    // an unknown name lists the known ones
    let o = adacred(&[
        "ci-test", "--data", own, "--schema", schema, "--x", "price@-1", "--y", "lvl_0@0",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("`price`") && text(&o).contains("lvl_0"),
        "{}",
        text(&o)
    );
    // learn-masks carries the names into its JSON
    let j = json_of(&[
        "learn-masks",
        "--data",
        own,
        "--schema",
        schema,
        "--select",
        "bic",
        "--json",
    ]);
    assert_eq!(j["var_names"][0], "lvl_0");
    let canon = json_of(&[
        "learn-masks",
        "--data",
        data.to_str().unwrap(),
        "--select",
        "bic",
        "--json",
    ]);
    assert_eq!(j["masks"], canon["masks"]);
}

#[test]
fn a_bad_schema_is_an_error_naming_the_column() {
    let tmp = tempfile::tempdir().unwrap();
    let csv = tmp.path().join("x.csv");
    std::fs::write(&csv, "x,y,z\n1,2,3\n2,3,4\n3,4,5\n4,5,6\n").unwrap();
    let c = csv.to_str().unwrap();
    // a schema column missing from the header
    let o = adacred(&["recover", "--data", c, "--g", "x,w", "--r", "z"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("`w`") && text(&o).contains("x, y, z"),
        "{}",
        text(&o)
    );
    // a column in two roles
    let o = adacred(&["recover", "--data", c, "--g", "x,y", "--r", "y"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("`y`"), "{}", text(&o));
    // flags without --r
    let o = adacred(&["recover", "--data", c, "--g", "x"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("--r"), "{}", text(&o));
    // unknown key in the schema file
    let s = tmp.path().join("s.json");
    std::fs::write(&s, r#"{"g": ["x"], "reward": "z"}"#).unwrap();
    let o = adacred(&["recover", "--data", c, "--schema", s.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).contains("reward") && text(&o).contains("s.json"),
        "{}",
        text(&o)
    );
    // both forms at once
    let o = adacred(&[
        "recover",
        "--data",
        c,
        "--schema",
        s.to_str().unwrap(),
        "--g",
        "x",
        "--r",
        "z",
    ]);
    assert_eq!(o.status.code(), Some(2));
    // a non-number in a named column names the user's column and the line
    std::fs::write(&csv, "x,y,z\n1,2,3\n2,oops,4\n").unwrap();
    let o = adacred(&["recover", "--data", c, "--g", "x,y", "--r", "z"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).contains("y (#1)") && text(&o).contains("line 3"),
        "{}",
        text(&o)
    );
}

#[test]
fn verify_runs_on_own_columns_without_a_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("ex1");
    assert!(
        adacred(&["generate", "--seed", "1", "--out", data.to_str().unwrap()])
            .status
            .success()
    );
    write_own_csv(&data, tmp.path());
    let out = tmp.path().join("report");
    let o = adacred(&[
        "verify",
        "--data",
        tmp.path().join("own.csv").to_str().unwrap(),
        "--schema",
        tmp.path().join("schema.json").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let t = text(&o);
    // no truth: the checks that need it are skipped, nothing fails
    assert_eq!(o.status.code(), Some(0), "{t}");
    assert!(t.contains("lvl_0@t-1"), "{t}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["input"]["var_names"][0], "lvl_0");
    // the figures speak the user's names too
    let svg = std::fs::read_to_string(out.join("masks_fullci.svg")).unwrap();
    assert!(
        svg.contains("lvl_0@t-1") && svg.contains("profit@t"),
        "masks figure"
    );
    assert!(
        !svg.contains("g0@t-1"),
        "no canonical name left in the masks figure"
    );
    let svg = std::fs::read_to_string(out.join("credit.svg")).unwrap();
    assert!(svg.contains(">\nlvl_0\n<"), "credit figure's x axis");
}
