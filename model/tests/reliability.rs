//! Reliability of the run directory and the run config: rerunning a finished run is a no-op,
//! a summary that does not describe its checkpoint is detected and repaired, the run config
//! refuses unknown keys and sizes out of range, the memory estimate refuses runs that cannot fit,
//! divergence says what is on disk, and files get the umask's permissions.

use std::path::Path;

use adacred_model::toy::{tiny_patch_mixture, tiny_run_config};
use adacred_model::{
    ActionSpace, DataShape, ModelError, RunConfig, RunFile, TrainAction, TrajectoryData, load_run,
    read_summary, train_on_dataset, train_with_action,
};
use adacred_synthetic::{Dataset, Generator};

fn tiny_dataset() -> Dataset {
    Generator::new(&tiny_patch_mixture().config())
        .unwrap()
        .generate()
        .unwrap()
}

fn tiny_data() -> TrajectoryData {
    TrajectoryData::from_dataset(&tiny_dataset()).unwrap()
}

/// The bytes of every file of `dir`, by name.
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    files.sort();
    files
}

#[test]
fn rerunning_a_finished_run_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let ds = tiny_dataset();
    let rc = tiny_run_config();
    let first = train_on_dataset(&rc, &ds, None, 0.25, &dir).unwrap();
    assert_eq!(first.action, TrainAction::Trained { from: 0, to: 8 });
    assert!(first.summary.final_loss.is_finite());
    let before = snapshot(&dir);

    let again = train_on_dataset(&rc, &ds, None, 0.25, &dir).unwrap();
    assert_eq!(again.action, TrainAction::UpToDate { step: 8 });
    assert_eq!(
        again.summary, first.summary,
        "the summary on disk is returned"
    );
    assert_eq!(snapshot(&dir), before, "no file of the run changed");
    // the summary on disk reads back and describes the checkpoint and model next to it
    assert_eq!(read_summary(&dir).unwrap(), first.summary);

    // the same for a call that stopped early (train.stop_after): a rerun with the same stop
    let tmp2 = tempfile::tempdir().unwrap();
    let mut rc2 = rc.clone();
    rc2.train.stop_after = 5;
    let data = tiny_data();
    let (s1, a1) = train_with_action(&rc2, &data, tmp2.path()).unwrap();
    assert_eq!((s1.steps, a1), (5, TrainAction::Trained { from: 0, to: 5 }));
    assert_eq!(s1.model_sha256, None);
    let before = snapshot(tmp2.path());
    let (s2, a2) = train_with_action(&rc2, &data, tmp2.path()).unwrap();
    assert_eq!((s2, a2), (s1, TrainAction::UpToDate { step: 5 }));
    assert_eq!(snapshot(tmp2.path()), before);
    // and finishing it trains the remaining steps
    let (s3, a3) = train_with_action(&rc, &data, tmp2.path()).unwrap();
    assert_eq!(a3, TrainAction::Trained { from: 5, to: 8 });
    assert_eq!((s3.steps, s3.resumed_from), (8, Some(5)));
    assert!(s3.model_sha256.is_some());
    assert_eq!(read_summary(tmp2.path()).unwrap(), s3);
}

#[test]
fn a_summary_of_another_checkpoint_is_detected_and_repaired() {
    let data = tiny_data();
    let rc = tiny_run_config();
    // the summary of a call that stopped at step 4, kept aside
    let early = tempfile::tempdir().unwrap();
    let mut rc4 = rc.clone();
    rc4.train.stop_after = 4;
    train_with_action(&rc4, &data, early.path()).unwrap();
    let stale = std::fs::read(RunFile::Summary.path(early.path())).unwrap();

    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (full, _) = train_with_action(&rc, &data, dir).unwrap();
    let model = std::fs::read(RunFile::Model.path(dir)).unwrap();
    // a kill after the final checkpoint, before the model and the summary: the step-4 summary
    // is still there and no final model
    std::fs::write(RunFile::Summary.path(dir), &stale).unwrap();
    std::fs::remove_file(RunFile::Model.path(dir)).unwrap();

    let e = read_summary(dir).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, ModelError::Checkpoint { .. }), "{msg}");
    assert!(
        msg.contains("summary.json") && msg.contains("SHA-256") && msg.contains("step 4"),
        "{msg}"
    );

    let (fixed, action) = train_with_action(&rc, &data, dir).unwrap();
    assert!(
        matches!(action, TrainAction::Repaired { step: 8, .. }),
        "{action:?}"
    );
    // the values of the run, from the checkpoint and metrics.jsonl: what the kill lost
    assert_eq!(fixed.steps, 8);
    assert_eq!(fixed.final_loss, full.final_loss);
    assert_eq!(fixed.final_action_loss, full.final_action_loss);
    assert_eq!(fixed.spatial_keep, full.spatial_keep);
    assert_eq!(fixed.temporal_keep, full.temporal_keep);
    assert_eq!(fixed.checkpoint_sha256, full.checkpoint_sha256);
    assert_eq!(fixed.model_sha256, full.model_sha256);
    assert_eq!(
        std::fs::read(RunFile::Model.path(dir)).unwrap(),
        model,
        "the final model is the checkpoint's parameters, bit for bit"
    );
    assert_eq!(read_summary(dir).unwrap(), fixed);
    // and now a rerun is a no-op
    let before = snapshot(dir);
    let (_, action) = train_with_action(&rc, &data, dir).unwrap();
    assert_eq!(action, TrainAction::UpToDate { step: 8 });
    assert_eq!(snapshot(dir), before);

    // a summary that cannot be parsed (the NaN → null of older versions) is repaired too
    let mut v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(RunFile::Summary.path(dir)).unwrap()).unwrap();
    v["final_loss"] = serde_json::Value::Null;
    std::fs::write(RunFile::Summary.path(dir), v.to_string()).unwrap();
    assert!(read_summary(dir).is_err());
    let (again, action) = train_with_action(&rc, &data, dir).unwrap();
    assert!(matches!(action, TrainAction::Repaired { .. }), "{action:?}");
    assert_eq!(again.final_loss, full.final_loss);
}

#[test]
fn a_run_directory_refuses_another_split() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let ds = tiny_dataset();
    let rc = tiny_run_config();
    train_on_dataset(&rc, &ds, None, 0.25, &dir).unwrap();
    let before = snapshot(&dir);
    let e = train_on_dataset(&rc, &ds, None, 0.5, &dir).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("run_data.json") && msg.contains("holdout 0.25"),
        "{msg}"
    );
    assert_eq!(snapshot(&dir), before, "the refused call wrote nothing");
}

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn the_run_config_refuses_unknown_keys_naming_file_key_and_position() {
    let tmp = tempfile::tempdir().unwrap();
    let cases = [
        ("{\"model\": {\"layerz\": 3}}", "layerz", 1),
        ("{\n  \"trian\": {}\n}", "trian", 2),
        ("{\"model\": {\"credit\": {\"alpah\": 1}}}", "alpah", 1),
        (
            "{\"train\": {\"optim\": {\"learning_rate\": 1}}}",
            "learning_rate",
            1,
        ),
        ("{\"train\": {\n\"sed\": 1}}", "sed", 2),
    ];
    for (i, (text, key, line)) in cases.into_iter().enumerate() {
        let p = write(tmp.path(), &format!("c{i}.json"), text);
        let e = RunConfig::from_file(&p).unwrap_err();
        let msg = e.to_string();
        match &e {
            ModelError::ConfigSyntax { path, line: l, .. } => {
                assert_eq!(path, &p);
                assert_eq!(*l, line, "{msg}");
            }
            other => panic!("expected ConfigSyntax, got {other}"),
        }
        assert!(msg.contains(&format!("`{key}`")), "{msg}");
        assert!(
            msg.contains(&format!("c{i}.json line {line} column")),
            "{msg}"
        );
    }
    // known keys parse, missing ones default
    let p = write(tmp.path(), "ok.json", "{\"model\": {\"layers\": 3}}");
    let c = RunConfig::from_file(&p).unwrap();
    assert_eq!(c.model.layers, 3);
    assert_eq!(c.train, RunConfig::default().train);
    // the printed default config reads back
    let p = write(
        tmp.path(),
        "def.json",
        &serde_json::to_string_pretty(&RunConfig::default()).unwrap(),
    );
    assert_eq!(RunConfig::from_file(&p).unwrap(), RunConfig::default());
}

#[test]
fn every_size_of_the_run_config_is_bounded() {
    let tmp = tempfile::tempdir().unwrap();
    // (JSON, field named, allowed range named)
    let cases = [
        (
            r#"{"model":{"spatial_dim":100000000}}"#,
            "model.spatial_dim",
            "1..=4096",
        ),
        (
            r#"{"model":{"temporal_dim":8192,"temporal_heads":4}}"#,
            "model.temporal_dim",
            "1..=4096",
        ),
        (
            r#"{"model":{"spatial_heads":128}}"#,
            "model.spatial_heads",
            "1..=64",
        ),
        (
            r#"{"model":{"temporal_heads":0}}"#,
            "model.temporal_heads",
            "1..=64",
        ),
        (r#"{"model":{"layers":1000}}"#, "model.layers", "1..=48"),
        (
            r#"{"model":{"mlp_ratio":1000}}"#,
            "model.mlp_ratio",
            "1..=16",
        ),
        (
            r#"{"model":{"context_len":100000}}"#,
            "model.context_len",
            "1..=1024",
        ),
        (
            r#"{"train":{"batch_size":10000000}}"#,
            "train.batch_size",
            "1..=65536",
        ),
        (
            r#"{"train":{"stage1_steps":100000000}}"#,
            "train.stage1_steps",
            "0..=10000000",
        ),
        (
            r#"{"train":{"stage1_steps":6000000,"stage2_steps":6000000}}"#,
            "train.stage1_steps",
            "1..=10000000",
        ),
        (
            r#"{"train":{"warmup_steps":100000000}}"#,
            "train.warmup_steps",
            "0..=10000000",
        ),
        (
            r#"{"train":{"checkpoint_every":100000000}}"#,
            "train.checkpoint_every",
            "0..=10000000",
        ),
        (
            r#"{"train":{"log_every":0}}"#,
            "train.log_every",
            "1..=10000000",
        ),
        (
            r#"{"train":{"stop_after":100000000}}"#,
            "train.stop_after",
            "0..=10000000",
        ),
        (r#"{"train":{"optim":{"lr":-1}}}"#, "train.optim.lr", "> 0"),
    ];
    for (i, (text, field, allowed)) in cases.into_iter().enumerate() {
        let p = write(tmp.path(), &format!("s{i}.json"), text);
        let e = RunConfig::from_file(&p).unwrap_err();
        let msg = e.to_string();
        let ModelError::InFile { path, error } = &e else {
            panic!("expected InFile, got {msg}")
        };
        assert_eq!(path, &p);
        assert!(
            matches!(**error, ModelError::Config { field: f, .. } if f == field),
            "{msg}"
        );
        assert!(msg.contains(&format!("s{i}.json")), "{msg}");
        assert!(msg.contains(allowed), "{msg} lacks {allowed}");
    }
    // the data side: data_shape.json of a run directory
    let shape = DataShape {
        n_patches: 1_000_000,
        patch_dim: 3,
        action_space: ActionSpace::Continuous { dim: 2 },
    };
    let e = shape.check().unwrap_err().to_string();
    assert!(
        e.contains("data_shape.n_patches") && e.contains("1..=4096"),
        "{e}"
    );
}

#[test]
fn the_memory_estimate_is_plausible_and_refuses_what_cannot_fit() {
    let shape = DataShape {
        n_patches: 12,
        patch_dim: 3,
        action_space: ActionSpace::Continuous { dim: 2 },
    };
    let def = RunConfig::default();
    let est = def.memory_estimate(&shape);
    // the default model has ~10^5 weights; one batch of 64 × 10 steps a few MiB of activations
    assert!((10_000..10_000_000).contains(&est.parameters), "{est:?}");
    assert!(est.total() > 1 << 20 && est.total() < 1 << 30, "{est:?}");
    // it grows with the batch and the width
    let mut big = def.clone();
    big.train.batch_size *= 4;
    assert!(big.memory_estimate(&shape).activations > 3 * est.activations);
    big.model.spatial_dim *= 4;
    big.model.temporal_dim *= 4;
    assert!(big.memory_estimate(&shape).parameters > 10 * est.parameters);
    assert!(def.check_memory(&shape, "the default").is_ok());

    // every size at its bound: petabytes, refused wherever the memory can be read
    let mut huge = RunConfig::default();
    huge.model.spatial_dim = 4096;
    huge.model.temporal_dim = 4096;
    huge.model.spatial_heads = 64;
    huge.model.temporal_heads = 64;
    huge.model.layers = 48;
    huge.model.mlp_ratio = 16;
    huge.model.context_len = 1024;
    huge.train.batch_size = 65_536;
    huge.check().unwrap();
    let est = huge.memory_estimate(&shape);
    assert!(est.total() > 1 << 50, "{est:?}");
    if adacred_model::available_memory().is_some() {
        let e = huge.check_memory(&shape, "huge.json").unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, ModelError::OutOfMemory { .. }), "{msg}");
        assert!(
            msg.contains("huge.json") && msg.contains("needs about") && msg.contains("available"),
            "{msg}"
        );
        // and `train` refuses it before writing anything
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("run");
        let e = adacred_model::train(&huge, &tiny_data(), &out).unwrap_err();
        assert!(matches!(e, ModelError::OutOfMemory { .. }), "{e}");
        assert!(!out.exists(), "nothing written");
    }
}

#[test]
fn unknown_keys_in_run_directory_files_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    adacred_model::train(&tiny_run_config(), &tiny_data(), dir).unwrap();
    assert!(load_run(dir).is_ok());
    for (file, key) in [
        (RunFile::DataShape, "n_patchez"),
        (RunFile::Config, "layerz"),
    ] {
        let path = file.path(dir);
        let orig = std::fs::read_to_string(&path).unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&orig).unwrap();
        v[key] = serde_json::json!(1);
        std::fs::write(&path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
        let msg = load_run(dir).unwrap_err().to_string();
        assert!(
            msg.contains(file.name()) && msg.contains(key) && msg.contains("line"),
            "{msg}"
        );
        std::fs::write(&path, orig).unwrap();
    }
    // a config.json edited to an absurd size fails with the field, not an abort
    let path = RunFile::Config.path(dir);
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    v["model"]["spatial_dim"] = serde_json::json!(100_000_000);
    std::fs::write(&path, v.to_string()).unwrap();
    let msg = load_run(dir).unwrap_err().to_string();
    assert!(
        msg.contains("config.json") && msg.contains("model.spatial_dim"),
        "{msg}"
    );
    // summary.json refuses unknown keys too
    let path = RunFile::Summary.path(dir);
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    v["stepz"] = serde_json::json!(1);
    std::fs::write(&path, v.to_string()).unwrap();
    let msg = read_summary(dir).unwrap_err().to_string();
    assert!(
        msg.contains("summary.json") && msg.contains("stepz"),
        "{msg}"
    );
}

#[test]
fn divergence_says_what_is_on_disk() {
    let data = tiny_data();
    let mut rc = tiny_run_config();
    // an absurd learning rate: the weights explode after one step, the loss is not finite
    rc.train.optim.lr = 1e30;
    rc.train.checkpoint_every = 0;
    let tmp = tempfile::tempdir().unwrap();
    let e = adacred_model::train(&rc, &data, tmp.path()).unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(e, ModelError::Diverged { kept: None, .. }),
        "{msg}"
    );
    assert!(!RunFile::Checkpoint.path(tmp.path()).exists());
    assert!(msg.contains("no checkpoint was written yet"), "{msg}");
    assert!(!msg.contains("kept)"), "{msg}");

    // with a checkpoint at step 1 (a sane first call), the error names it
    let tmp = tempfile::tempdir().unwrap();
    let mut first = tiny_run_config();
    first.train.stop_after = 1;
    adacred_model::train(&first, &data, tmp.path()).unwrap();
    let e = adacred_model::train(&rc, &data, tmp.path()).unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(e, ModelError::Diverged { kept: Some(1), .. }),
        "{msg}"
    );
    assert!(msg.contains("checkpoint.safetensors holds step 1"), "{msg}");
}

/// The permission bits a file created by this process gets (0666 minus the umask).
#[cfg(unix)]
fn normal_mode(dir: &Path) -> u32 {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join("probe");
    std::fs::write(&p, b"").unwrap();
    let m = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
    std::fs::remove_file(&p).unwrap();
    m
}

#[cfg(unix)]
#[test]
fn run_files_get_the_permissions_of_any_new_file() {
    use std::os::unix::fs::PermissionsExt;
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    adacred_model::train(&tiny_run_config(), &tiny_data(), dir).unwrap();
    let want = normal_mode(dir);
    for f in [
        RunFile::Checkpoint,
        RunFile::Model,
        RunFile::Summary,
        RunFile::Config,
        RunFile::Metrics,
    ] {
        let m = std::fs::metadata(f.path(dir)).unwrap().permissions().mode() & 0o777;
        assert_eq!(m, want, "{f}: mode {m:o}, a new file gets {want:o}");
    }
    // no temporary file is left behind
    let names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains("tmp")), "{names:?}");
}
