//! End-to-end tests of the reliability fixes through the built binary: a typo in masks.json is
//! refused; `verify` on small data reports the stages it cannot compute and still writes the
//! report; `learn-masks` on one episode names `--folds`, which then works; `truth` refuses a
//! size known to take minutes and names `--force` (and runs a d = 300 chain); the G² error
//! suggests a flag.

mod common;

use std::path::Path;

use serde_json::Value;

use common::adacred as run;
use common::text;

fn generate(dir: &Path, episodes: &str, horizon: &str) {
    let o = run(&[
        "generate",
        "--seed",
        "1",
        "--episodes",
        episodes,
        "--horizon",
        horizon,
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
}

/// A chain g_{d-1} → … → g0 → r with one action feeding g0 and a policy reading g0.
fn chain_masks(d: usize, policy_key: &str) -> String {
    let gg: Vec<Vec<u8>> = (0..d)
        .map(|i| (0..d).map(|j| u8::from(j == i + 1)).collect())
        .collect();
    let unit = |i: usize| -> Vec<u8> { (0..d).map(|j| u8::from(j == i)).collect() };
    serde_json::json!({
        "g_to_g": gg,
        "a_to_g": (0..d).map(|i| vec![u8::from(i == 0)]).collect::<Vec<_>>(),
        "r_to_g": vec![0; d],
        "g_to_r": unit(0),
        "a_to_r": [0],
        "g_to_o": vec![1; d],
        policy_key: [unit(0)],
    })
    .to_string()
}

#[test]
fn a_typo_in_masks_json_exits_2_naming_the_key() {
    let tmp = tempfile::tempdir().unwrap();
    let good = tmp.path().join("good.json");
    std::fs::write(&good, chain_masks(3, "policy")).unwrap();
    let o = run(&["truth", "--masks", good.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("do(a)"),
        "the policy is read: {}",
        text(&o)
    );
    let typo = tmp.path().join("typo.json");
    std::fs::write(&typo, chain_masks(3, "polcy")).unwrap();
    let o = run(&["truth", "--masks", typo.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("`polcy`") && text(&o).contains("typo.json"),
        "{}",
        text(&o)
    );
}

#[test]
fn verify_on_small_data_reports_what_it_cannot_compute_and_writes_the_report() {
    let tmp = tempfile::tempdir().unwrap();
    let (data, out) = (tmp.path().join("small"), tmp.path().join("report"));
    // 3 episodes: fewer than the 5 cross-validation folds the Lasso stage needs (the direct
    // route's horizon bound makes 10 short episodes enough for every other stage)
    generate(&data, "3", "20");
    let o = run(&[
        "verify",
        "--data",
        data.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    // not every check could be established: exit 1 (a check failed or was not computable),
    // not 2 (bad input), and the report is there
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("not computable") && t.contains("more episodes"),
        "{t}"
    );
    let rep: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let nc: Vec<&Value> = rep["checks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["verdict"] == "not_computable")
        .collect();
    assert!(!nc.is_empty(), "{}", rep["checks"]);
    assert_eq!(rep["summary"]["not_computable"], nc.len());
    assert_eq!(rep["summary"]["exit_code"], 1);
    // the stages after the one that could not be computed still ran
    assert!(rep["errata"].as_array().is_some_and(|e| e.len() == 6));
    assert!(out.join("report.md").exists());
}

#[test]
fn learn_masks_on_one_episode_names_folds_and_folds_works() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("one");
    generate(&data, "1", "2000");
    let o = run(&["learn-masks", "--data", data.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("--folds") && text(&o).contains("1 episode"),
        "{}",
        text(&o)
    );
    let o = run(&[
        "learn-masks",
        "--data",
        data.to_str().unwrap(),
        "--folds",
        "40",
        "--json",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["masks"]["g_to_g"].is_array());
    // a bad N names the flag and the range
    let o = run(&[
        "learn-masks",
        "--data",
        data.to_str().unwrap(),
        "--folds",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).contains("--folds 1") && text(&o).contains("2 ..="),
        "{}",
        text(&o)
    );
}

/// d latents, the first d - distractors a chain into g0 → r with every edge among them, the
/// rest distractors with every latent as a parent: sweeps over a dense graph.
fn dense_masks(d: usize, distractors: usize) -> String {
    let minimal = d - distractors;
    let gg: Vec<Vec<u8>> = (0..d)
        .map(|i| {
            (0..d)
                .map(|j| u8::from(i >= minimal || j < minimal))
                .collect()
        })
        .collect();
    serde_json::json!({
        "g_to_g": gg,
        "a_to_g": vec![vec![0]; d],
        "r_to_g": vec![0; d],
        "g_to_r": (0..d).map(|i| u8::from(i == 0)).collect::<Vec<_>>(),
        "a_to_r": [0],
        "g_to_o": vec![1; d],
    })
    .to_string()
}

#[test]
fn truth_refuses_a_prohibitive_size_with_the_estimate_and_the_flag() {
    let tmp = tempfile::tempdir().unwrap();
    // 200 distractors, each one sweep over a graph of 1605 slices × 120 000 edges
    let big = tmp.path().join("dense400.json");
    std::fs::write(&big, dense_masks(400, 200)).unwrap();
    let o = run(&["truth", "--masks", big.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let t = text(&o);
    assert!(t.contains("estimated") && t.contains("--force"), "{t}");
    // a d = 300 chain (refused before the sweeps) and a small one run without the flag, and
    // every check holds
    for d in [5, 300] {
        let chain = tmp.path().join(format!("chain{d}.json"));
        std::fs::write(&chain, chain_masks(d, "policy")).unwrap();
        let o = run(&["truth", "--masks", chain.to_str().unwrap()]);
        assert!(o.status.success(), "{}", text(&o));
        let out = String::from_utf8_lossy(&o.stdout);
        assert_eq!(out.matches("): HOLDS").count(), 3, "{out}");
        assert!(
            out.contains(&format!("g{} reaches r at k = {d}:", d - 1)),
            "{out}"
        );
    }
}

#[test]
fn g2_on_continuous_data_suggests_a_flag_not_a_rust_api() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("d");
    generate(&data, "20", "50");
    let o = run(&[
        "ci-test",
        "--data",
        data.to_str().unwrap(),
        "--x",
        "g1@-1",
        "--y",
        "g0@0",
        "--test",
        "g2",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let t = text(&o);
    assert!(t.contains("--test fisher-z") && !t.contains("G2::"), "{t}");
}
