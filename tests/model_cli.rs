//! End to end: `adacred generate` → `train` → `eval` → `credit --json` on a tiny patch dataset.

use std::path::Path;
use std::process::Command;

use adacred_model::RunConfig;
use adacred_model::toy::{tiny_patch_mixture, tiny_run_config};

fn adacred(args: &[&str], dir: &Path) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_adacred"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "adacred {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn train_eval_credit_round_trip() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let g = tiny_patch_mixture().config();
    std::fs::write(dir.join("gen.json"), serde_json::to_string(&g).unwrap()).unwrap();
    adacred(&["generate", "--config", "gen.json", "--out", "data"], dir);

    // the printed default config parses back to the default
    let def: RunConfig =
        serde_json::from_str(&adacred(&["train", "--print-default-config"], dir)).unwrap();
    assert_eq!(def, RunConfig::default());
    let rc = tiny_run_config();
    std::fs::write(dir.join("model.json"), serde_json::to_string(&rc).unwrap()).unwrap();
    adacred(
        &[
            "train",
            "--data",
            "data",
            "--config",
            "model.json",
            "--out",
            "run",
        ],
        dir,
    );
    assert!(dir.join("run/generator_config.json").exists());

    let ev: serde_json::Value = serde_json::from_str(&adacred(
        &[
            "eval",
            "--run",
            "run",
            "--episodes",
            "2",
            "--seed",
            "3",
            "--json",
        ],
        dir,
    ))
    .unwrap();
    assert_eq!(ev["scores"].as_array().unwrap().len(), 2);
    assert!(ev["mean_score"].as_f64().unwrap().is_finite());
    let ev2: serde_json::Value = serde_json::from_str(&adacred(
        &[
            "eval",
            "--run",
            "run",
            "--episodes",
            "2",
            "--seed",
            "3",
            "--json",
        ],
        dir,
    ))
    .unwrap();
    assert_eq!(ev, ev2, "evaluation is deterministic for a seed");

    let cr: serde_json::Value =
        serde_json::from_str(&adacred(&["credit", "--run", "run", "--json"], dir)).unwrap();
    let latents = cr["patch_latents"].as_array().unwrap();
    let spatial = cr["spatial_keep_rate"].as_array().unwrap();
    assert_eq!(spatial.len(), latents.len());
    // latent patches first (increasing), then the two distractors
    assert!(latents[latents.len() - 2..].iter().all(|l| l.is_null()));
    assert!(
        spatial
            .iter()
            .all(|v| (0.0..=1.0).contains(&v.as_f64().unwrap()))
    );
    assert_eq!(cr["temporal_keep_rate"].as_array().unwrap().len(), 4);
    let a = cr["auroc_g_min"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&a));
}

/// `verify --with-model` keeps its run in `<out>/model-run` "for `adacred eval` / `credit`":
/// both accept it as written (its dataset is regenerated from the recorded generator config).
#[test]
fn verify_with_model_run_feeds_eval_and_credit() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    adacred(&["verify", "--with-model", "--out", "rep"], dir);
    let run = dir.join("rep/model-run");
    for f in adacred_model::RunFile::ALL {
        assert!(f.path(&run).exists(), "{f} missing from the verify run");
    }

    let cr: serde_json::Value = serde_json::from_str(&adacred(
        &["credit", "--run", "rep/model-run", "--json"],
        dir,
    ))
    .unwrap();
    // the companion MDP: 6 latents (one patch each, in latent order) then 2 noise patches
    let latents = cr["patch_latents"].as_array().unwrap();
    let expect: Vec<serde_json::Value> = (0..6)
        .map(|i| serde_json::json!(i))
        .chain([serde_json::Value::Null, serde_json::Value::Null])
        .collect();
    assert_eq!(latents, &expect);
    let spatial = cr["spatial_keep_rate"].as_array().unwrap();
    assert_eq!(spatial.len(), 8);
    let rates: Vec<f64> = spatial.iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(rates.iter().all(|v| (0.0..=1.0).contains(v)), "{rates:?}");
    // trained to keep 75% of the spatial tokens
    let mean = rates.iter().sum::<f64>() / rates.len() as f64;
    assert!((mean - 0.75).abs() <= 0.15, "mean spatial keep {mean}");
    assert_eq!(cr["temporal_keep_rate"].as_array().unwrap().len(), 10);
    assert!(!cr["g_min"].as_array().unwrap().is_empty());
    assert!((0.0..=1.0).contains(&cr["auroc_g_min"].as_f64().unwrap()));
    assert!(cr["n_windows"].as_u64().unwrap() > 0);

    let ev: serde_json::Value = serde_json::from_str(&adacred(
        &[
            "eval",
            "--run",
            "rep/model-run",
            "--episodes",
            "2",
            "--json",
        ],
        dir,
    ))
    .unwrap();
    assert_eq!(ev["scores"].as_array().unwrap().len(), 2);
    assert!(ev["mean_score"].as_f64().unwrap().is_finite());
    // verify's own check: the policy beats the random one
    assert!(ev["mean_return"].as_f64().unwrap() > ev["random_return"].as_f64().unwrap());
}
