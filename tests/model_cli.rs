//! End to end: `adacred generate` → `train` → `eval` → `credit --json` on a tiny patch dataset;
//! rerunning `train` on a finished run, bad run configs (unknown keys, sizes, memory), file
//! permissions, and `plot` of training logs (extreme values, a missing file).

use std::path::Path;
use std::process::{Command, Output};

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

/// Runs the binary, returning its output whatever the exit status.
fn adacred_output(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_adacred"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

/// Runs the binary expecting a user error: exit status 2, no panic, the message printed once;
/// returns stderr.
fn adacred_fails(args: &[&str], dir: &Path) -> String {
    let out = adacred_output(args, dir);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "adacred {args:?}: {err}");
    assert!(
        !err.contains("panicked") && !err.contains("backtrace"),
        "{err}"
    );
    assert_eq!(err.matches("error:").count(), 1, "one error line: {err}");
    err
}

/// A tiny patch dataset in `dir/data` and the tiny run config in `dir/model.json`.
fn tiny_setup(dir: &Path) {
    let g = tiny_patch_mixture().config();
    std::fs::write(dir.join("gen.json"), serde_json::to_string(&g).unwrap()).unwrap();
    adacred(&["generate", "--config", "gen.json", "--out", "data"], dir);
    let rc = tiny_run_config();
    std::fs::write(dir.join("model.json"), serde_json::to_string(&rc).unwrap()).unwrap();
}

const TRAIN: [&str; 7] = [
    "train",
    "--data",
    "data",
    "--config",
    "model.json",
    "--out",
    "run",
];

/// Rerunning `train` on a finished run changes nothing (it used to rewrite summary.json with
/// `final_loss: null` and keep rates 1) and says so.
#[test]
fn train_on_a_finished_run_is_a_no_op() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    tiny_setup(dir);
    let first: serde_json::Value = serde_json::from_str(&adacred(&TRAIN, dir)).unwrap();
    assert!(first["final_loss"].as_f64().unwrap().is_finite());
    let run = dir.join("run");
    let files = |d: &Path| -> Vec<(String, Vec<u8>)> {
        let mut v: Vec<_> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                (
                    e.file_name().to_string_lossy().into_owned(),
                    std::fs::read(e.path()).unwrap(),
                )
            })
            .collect();
        v.sort();
        v
    };
    let before = files(&run);
    let out = adacred_output(&TRAIN, dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("nothing to do"), "{err}");
    assert_eq!(
        files(&run),
        before,
        "summary.json and every other file unchanged"
    );
    let again: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(again, first, "prints the summary on disk");
}

/// Run configs that used to train with defaults (unknown keys), abort with exit 134 (sizes), or
/// ask for more memory than there is: exit 2 with the file named, nothing written.
#[test]
fn bad_run_configs_are_user_errors_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    tiny_setup(dir);
    let cases = [
        (
            "{\"model\": {\"layerz\": 3}}",
            vec!["`layerz`", "line 1 column"],
        ),
        (
            "{\n  \"trian\": {\"seed\": 1}\n}",
            vec!["`trian`", "line 2 column"],
        ),
        (
            "{\"model\": {\"spatial_dim\": 100000000}}",
            vec!["model.spatial_dim", "100000000", "1..=4096"],
        ),
        (
            "{\"train\": {\"batch_size\": 100000000}}",
            vec!["train.batch_size", "1..=65536"],
        ),
    ];
    for (i, (text, needles)) in cases.iter().enumerate() {
        let name = format!("bad{i}.json");
        std::fs::write(dir.join(&name), text).unwrap();
        let out = format!("run{i}");
        let err = adacred_fails(
            &["train", "--data", "data", "--config", &name, "--out", &out],
            dir,
        );
        assert!(err.contains(&name), "{err}");
        for n in needles {
            assert!(err.contains(n), "{err} lacks {n}");
        }
        assert!(!dir.join(&out).exists(), "{out} created");
    }
    // every size at its bound: valid, but petabytes of memory
    if adacred_model::available_memory().is_some() {
        let huge = r#"{"model": {"spatial_dim": 4096, "temporal_dim": 4096, "spatial_heads": 64,
            "temporal_heads": 64, "layers": 48, "mlp_ratio": 16, "context_len": 1024},
            "train": {"batch_size": 65536, "progress": false}}"#;
        std::fs::write(dir.join("huge.json"), huge).unwrap();
        let err = adacred_fails(
            &[
                "train",
                "--data",
                "data",
                "--config",
                "huge.json",
                "--out",
                "big",
            ],
            dir,
        );
        for n in ["huge.json", "needs about", "available"] {
            assert!(err.contains(n), "{err} lacks {n}");
        }
        assert!(!dir.join("big").exists());
    }
}

/// Checkpoints were created 0600 by candle's writer; every file of a run and of a figure gets
/// the permissions of any new file (0666 minus the umask).
#[cfg(unix)]
#[test]
fn run_and_figure_files_respect_the_umask() {
    use std::os::unix::fs::PermissionsExt;
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    tiny_setup(dir);
    adacred(&TRAIN, dir);
    adacred(&["plot", "--results", "run", "--out", "fig"], dir);
    // the mode a new file of this process (and so of the child it starts) gets
    std::fs::write(dir.join("probe"), b"").unwrap();
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    let want = mode(&dir.join("probe"));
    for f in [
        "run/checkpoint.safetensors",
        "run/model.safetensors",
        "run/summary.json",
        "fig/training.svg",
        "fig/training.png",
    ] {
        assert_eq!(mode(&dir.join(f)), want, "{f}: {:o}", mode(&dir.join(f)));
    }
}

/// A metrics log with losses of ±f64::MAX (and a flat, single-valued keep rate) used to hang
/// `plot` in the axis tick search; now it draws.
#[test]
fn plot_draws_extreme_finite_losses() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let rec = |step: usize, loss: f64, action: f64| {
        serde_json::json!({"step": step, "stage": 1, "loss": loss, "action_loss": action,
            "eff_loss": 0.0, "spatial_keep": 1.0, "temporal_keep": 1.0, "lr": 1e-3,
            "grad_norm": 1.0, "elapsed_s": 0.0})
        .to_string()
    };
    let logs = [
        vec![rec(1, f64::MAX, -f64::MAX), rec(2, 1.0, 1.0)],
        vec![rec(1, -f64::MAX, -f64::MAX)],
        vec![rec(1, 5e-324, 0.0), rec(2, 1e-310, 5e-324)],
        vec![rec(1, 1e300, 1e300), rec(2, 1e300, 1e300)],
        vec![rec(1, -3.0, -3.0), rec(2, -2.0, -2.5)],
    ];
    for (i, lines) in logs.iter().enumerate() {
        let name = format!("m{i}.jsonl");
        std::fs::write(dir.join(&name), lines.join("\n") + "\n").unwrap();
        let out = format!("fig{i}");
        let printed = adacred(&["plot", "--results", &name, "--out", &out], dir);
        assert!(printed.contains("training:"), "{printed}");
        let svg = std::fs::read_to_string(dir.join(&out).join("training.svg")).unwrap();
        assert!(svg.contains("training loss"), "{name}");
        assert!(!svg.contains("NaN"), "{name}");
        assert!(dir.join(&out).join("training.png").exists());
    }
}

/// `plot` on a missing file printed its error twice (the I/O error was both in the message and
/// its source).
#[test]
fn plot_of_a_missing_file_prints_the_error_once() {
    let tmp = tempfile::tempdir().unwrap();
    let err = adacred_fails(
        &["plot", "--results", "none.jsonl", "--out", "fig"],
        tmp.path(),
    );
    assert!(err.contains("none.jsonl"), "{err}");
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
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
    let credit: RunConfig = serde_json::from_str(&adacred(
        &["train", "--print-default-config", "--preset", "credit"],
        dir,
    ))
    .unwrap();
    assert_eq!(credit, RunConfig::preset(adacred_model::Preset::Credit));
    assert!(credit.model.credit.reward_horizons > 0);
    // a preset and a config file are two answers to one question
    let e = adacred_fails(
        &[
            "train", "--data", "data", "--preset", "credit", "--config", "x.json", "--out", "r",
        ],
        dir,
    );
    assert!(e.contains("--preset") && e.contains("--config"), "{e}");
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
    // the credit mask: the latents whose held-out hard keep rate is above 0.5
    let hard: Vec<f64> = cr["spatial_hard_keep_rate"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(hard.len(), latents.len());
    let want: Vec<u64> = latents
        .iter()
        .zip(&hard)
        .filter(|(l, h)| !l.is_null() && **h > 0.5)
        .map(|(l, _)| l.as_u64().unwrap())
        .collect();
    let mask: Vec<u64> = cr["credit_mask"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(mask, want);
    let gmin_idx: Vec<u64> = cr["g_min"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(cr["g_min_exact"].as_bool().unwrap(), mask == gmin_idx);
    // the text form names g^min in the set notation of `truth` and `verify`
    let gmin: Vec<String> = cr["g_min"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| format!("g{}", i.as_u64().unwrap()))
        .collect();
    let text = adacred(&["credit", "--run", "run"], dir);
    assert!(
        text.contains(&format!("g^min = {{{}}}\n", gmin.join(", "))),
        "{text}"
    );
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
        assert!(
            f.path(&dir.join("rep/model-run-credit")).exists(),
            "{f} missing from the verify credit run"
        );
    }
    // the credit preset's run is a complete run too, with its reward heads in its config
    let cc: serde_json::Value = serde_json::from_str(&adacred(
        &["credit", "--run", "rep/model-run-credit", "--json"],
        dir,
    ))
    .unwrap();
    // verify checks that the credit preset keeps exactly g^min on its companion instance (its
    // exit status says so); `credit --json` on the kept run reads the same mask back
    assert_eq!(cc["g_min_exact"], serde_json::json!(true), "{cc}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("rep/report.json")).unwrap())
            .unwrap();
    let check = report["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["id"] == "model_credit_preset_keeps_g_min")
        .unwrap_or_else(|| panic!("no credit check in {report}"));
    assert_eq!(check["verdict"], "pass", "{check}");
    let crc: RunConfig = serde_json::from_str(
        &std::fs::read_to_string(dir.join("rep/model-run-credit/config.json")).unwrap(),
    )
    .unwrap();
    assert!(crc.model.credit.reward_horizons > 0);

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
