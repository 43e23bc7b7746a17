//! The dataset directory is committed as a whole: a failure (I/O error or kill) injected at
//! every step of `TrajectoryWriter::finish` leaves a directory that `Dataset::read_dir` reads as
//! the old dataset or the new one, or refuses as incomplete; never a mix. Also: stale dataset
//! files of an earlier write are removed, and an edited file is detected.

use std::path::Path;

use adacred_synthetic::io::fault::{self, FaultKind};
use adacred_synthetic::{Dataset, Generator, GeneratorConfig, ObservationSpec, SynthError};

fn dataset(seed: u64, patches: bool) -> Dataset {
    let mut cfg = GeneratorConfig {
        seed,
        ..GeneratorConfig::default()
    };
    cfg.episodes.n_episodes = 3;
    cfg.episodes.horizon = 12;
    if patches {
        cfg.observation = ObservationSpec::Patches {
            patch_dim: 4,
            noise_scale: 0.1,
            distractor_patches: 1,
        };
    }
    Generator::new(&cfg).unwrap().generate().unwrap()
}

fn temp_files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect();
    v.sort();
    v
}

/// What a reader sees: the old dataset, the new one, or a refusal naming the interruption.
#[derive(Debug, PartialEq)]
enum Seen {
    Old,
    New,
    Refused,
}

fn seen(dir: &Path, old: &Dataset, new: &Dataset) -> Seen {
    match Dataset::read_dir(dir) {
        Ok(ds) if &ds == old => Seen::Old,
        Ok(ds) if &ds == new => Seen::New,
        Ok(_) => panic!("read_dir returned a mix of the two datasets"),
        Err(SynthError::Incomplete { .. }) => Seen::Refused,
        Err(e) => panic!("unexpected error instead of old / new / incomplete: {e}"),
    }
}

#[test]
fn a_fault_at_every_commit_step_never_shows_a_mix() {
    // old: seed 1 with patch observations; new: seed 2 without, so the commit also has to
    // remove the old observations (the removal steps are faulted too)
    let old = dataset(1, true);
    let new = dataset(2, false);
    for kind in [FaultKind::Error, FaultKind::Crash] {
        let mut faulted_steps = 0;
        for k in 0.. {
            let tmp = tempfile::tempdir().unwrap();
            let dir = tmp.path();
            old.write_dir(dir).unwrap();
            assert_eq!(seen(dir, &old, &new), Seen::Old);
            fault::arm(k, kind);
            let result = new.write_dir(dir);
            let passed = fault::disarm();
            if result.is_ok() {
                // every step was passed without the armed one being reached: all faulted
                assert!(passed <= k, "step {k} armed, {passed} passed, yet no error");
                assert_eq!(seen(dir, &old, &new), Seen::New);
                assert!(temp_files(dir).is_empty());
                break;
            }
            faulted_steps += 1;
            let err = result.unwrap_err().to_string();
            assert!(err.contains(&format!("commit step {k}")), "{err}");
            let s = seen(dir, &old, &new);
            // step 0 fails before anything changed: the old dataset is intact
            if k == 0 {
                assert_eq!(s, Seen::Old, "{kind:?} at step 0");
            } else {
                assert_eq!(s, Seen::Refused, "{kind:?} at step {k}");
            }
            match kind {
                // error paths remove their own temporary files
                FaultKind::Error => assert!(temp_files(dir).is_empty(), "{:?}", temp_files(dir)),
                // a kill leaves the not-yet-committed temporaries behind
                FaultKind::Crash => {}
            }
            // a rerun repairs the directory
            new.write_dir(dir).unwrap();
            assert_eq!(seen(dir, &old, &new), Seen::New);
            assert!(temp_files(dir).is_empty(), "{:?}", temp_files(dir));
        }
        // manifest, 2 removals, 6 files, final manifest: at least 10 faulted steps
        assert!(faulted_steps >= 10, "{kind:?}: only {faulted_steps} steps");
    }
}

#[test]
fn regenerating_removes_the_files_of_the_previous_dataset() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    dataset(1, true).write_dir(dir).unwrap();
    assert!(dir.join("observations.npy").exists());
    let new = dataset(2, false);
    new.write_dir(dir).unwrap();
    assert!(!dir.join("observations.npy").exists());
    assert!(!dir.join("observations.json").exists());
    let back = Dataset::read_dir(dir).unwrap();
    assert!(back.observations().is_none());
    assert_eq!(back, new);
}

#[test]
fn a_changed_or_stale_file_is_detected_through_the_manifest() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let ds = dataset(3, false);
    // a directory with both formats reads (and hashes) the NPY: an edited value is caught
    ds.write_dir(dir).unwrap();
    let npy = dir.join("trajectories.npy");
    let mut bytes = std::fs::read(&npy).unwrap();
    let at = bytes.len() - 3;
    bytes[at] ^= 0x10;
    std::fs::write(&npy, &bytes).unwrap();
    let err = Dataset::read_dir(dir).unwrap_err().to_string();
    assert!(
        err.contains("trajectories.npy") && err.contains("SHA-256") && err.contains("manifest"),
        "{err}"
    );
    // a CSV-only directory: an edited trajectories.csv (same size: one digit changed)
    std::fs::remove_dir_all(dir).unwrap();
    ds.write_dir_as(dir, adacred_synthetic::TrajectoryFormat::Csv)
        .unwrap();
    let p = dir.join("trajectories.csv");
    let mut text = std::fs::read(&p).unwrap();
    let i = text
        .iter()
        .rposition(|&b| b.is_ascii_digit() && b != b'9')
        .unwrap();
    text[i] += 1;
    std::fs::write(&p, &text).unwrap();
    let err = Dataset::read_dir(dir).unwrap_err().to_string();
    assert!(
        err.contains("trajectories.csv") && err.contains("SHA-256") && err.contains("manifest"),
        "{err}"
    );
    // deleting the manifest accepts the files as they are
    std::fs::remove_file(dir.join("manifest.json")).unwrap();
    assert!(Dataset::read_dir(dir).is_ok());
    // a dataset file the manifest does not list
    ds.write_dir(dir).unwrap();
    std::fs::write(dir.join("observations.json"), b"{}").unwrap();
    let err = Dataset::read_dir(dir).unwrap_err();
    assert!(
        matches!(&err, SynthError::Incomplete { message, .. } if message.contains("observations.json")),
        "{err}"
    );
}

#[test]
fn deleting_a_listed_truth_file_reads_the_rest_without_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    dataset(4, false).write_dir(dir).unwrap();
    std::fs::remove_file(dir.join("masks.json")).unwrap();
    let back = Dataset::read_dir(dir).unwrap();
    assert!(back.masks().is_none());
    assert!(back.config().is_some());
}
