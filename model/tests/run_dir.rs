//! The run directory schema (`RunFile`): a run written by `train_on_dataset` reads back whole
//! with `read_run`, the dataset record regenerates the exact held-out episodes, and an
//! incomplete directory fails with an error that names the missing file.

use std::path::Path;

use adacred_model::toy::{tiny_patch_mixture, tiny_run_config};
use adacred_model::{
    ModelError, RunData, RunFile, TrajectoryData, load_run, read_run, train_on_dataset,
    write_dataset_files,
};
use adacred_synthetic::Generator;

fn same_episodes(a: &TrajectoryData, b: &TrajectoryData) -> bool {
    a.episodes().len() == b.episodes().len()
        && a.episodes().iter().zip(b.episodes()).all(|(x, y)| {
            x.rewards == y.rewards && x.actions == y.actions && x.observations == y.observations
        })
}

fn expect_missing(dir: &Path, err: ModelError, file: RunFile) {
    let msg = err.to_string();
    match err {
        ModelError::RunIncomplete {
            dir: d, file: f, ..
        } => {
            assert_eq!(d, dir);
            assert_eq!(f, file.name());
        }
        e => panic!("expected RunIncomplete for {file}, got {e}"),
    }
    assert!(msg.contains(file.name()), "{msg}");
}

#[test]
fn a_dataset_run_is_complete_and_reads_back() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let gcfg = tiny_patch_mixture().config();
    let ds = Generator::new(&gcfg).unwrap().generate().unwrap();
    let mut rc = tiny_run_config();
    rc.train.seed = 5;
    let run = train_on_dataset(&rc, &ds, None, 0.25, &dir).unwrap();
    assert_eq!(run.summary.steps, 8);
    for f in RunFile::ALL {
        assert!(f.path(&dir).exists(), "{f} missing");
    }

    let saved = read_run(&dir).unwrap();
    assert_eq!(saved.model.config, rc);
    assert_eq!(saved.generator, gcfg);
    assert_eq!(saved.data, run.run_data);
    assert_eq!(saved.data.data, None);
    assert_eq!((saved.data.holdout, saved.data.split_seed), (0.25, 5));
    assert_eq!(saved.data.patch_latents.len(), saved.model.shape.n_patches);
    assert_eq!(saved.data.g_min, ds.masks().map(adacred_causal::g_min));
    // regenerating from generator_config.json gives back exactly the held-out episodes
    let held = run.held_out.unwrap();
    assert!(same_episodes(&saved.analysis_data().unwrap(), &held));
    // and the two halves partition the dataset
    let all = TrajectoryData::from_dataset(&ds).unwrap();
    let (train_part, _) = saved.data.split(all.clone()).unwrap();
    assert_eq!(
        train_part.episodes().len() + held.episodes().len(),
        all.episodes().len()
    );
}

#[test]
fn run_data_round_trips_and_rejects_unknown_fields() {
    let tmp = tempfile::tempdir().unwrap();
    let gcfg = tiny_patch_mixture().config();
    let ds = Generator::new(&gcfg).unwrap().generate().unwrap();
    let rd = RunData::from_dataset(&ds, Some("/data/mix".into()), 0.2, 3).unwrap();
    write_dataset_files(tmp.path(), &rd, &gcfg).unwrap();
    let s = std::fs::read_to_string(RunFile::RunData.path(tmp.path())).unwrap();
    assert_eq!(serde_json::from_str::<RunData>(&s).unwrap(), rd);
    let mut v: serde_json::Value = serde_json::from_str(&s).unwrap();
    v["extra"] = serde_json::json!(1);
    assert!(serde_json::from_value::<RunData>(v).is_err());
    // a holdout outside [0, 1) is a config error naming the field
    let e = RunData::from_dataset(&ds, None, 1.0, 3).unwrap_err();
    assert!(e.to_string().contains("holdout"), "{e}");
}

#[test]
fn an_incomplete_run_names_the_missing_file() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // nothing at all: the model side's first file
    expect_missing(dir, load_run(dir).unwrap_err(), RunFile::Config);

    // a run trained on bare trajectories has the model side only
    let ds = Generator::new(&tiny_patch_mixture().config())
        .unwrap()
        .generate()
        .unwrap();
    let data = TrajectoryData::from_dataset(&ds).unwrap();
    adacred_model::train(&tiny_run_config(), &data, dir).unwrap();
    assert!(load_run(dir).is_ok());
    expect_missing(dir, read_run(dir).unwrap_err(), RunFile::RunData);

    let rd = RunData::from_dataset(&ds, None, 0.0, 0).unwrap();
    write_dataset_files(dir, &rd, ds.config().unwrap()).unwrap();
    assert!(read_run(dir).is_ok());
    std::fs::remove_file(RunFile::GeneratorConfig.path(dir)).unwrap();
    expect_missing(dir, read_run(dir).unwrap_err(), RunFile::GeneratorConfig);

    // without weights the error names the final weights file
    std::fs::remove_file(RunFile::Model.path(dir)).unwrap();
    assert!(load_run(dir).is_ok(), "falls back to the checkpoint");
    std::fs::remove_file(RunFile::Checkpoint.path(dir)).unwrap();
    expect_missing(dir, load_run(dir).unwrap_err(), RunFile::Model);
}
