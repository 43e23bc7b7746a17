//! `adacred generate` through the built binary, as a user breaks it: a non-empty --out is
//! refused unless --force (which replaces only adacred's files, so no stale observations
//! survive); a config file in TOML or JSON, with errors that name the file and its own line;
//! SIGKILL at any moment leaves a directory readers take as the old dataset, the new one, or
//! refuse, and a later run cleans the dead process's temporary files.

mod common;

use std::path::Path;
use std::process::Command;

use adacred::synthetic::Dataset;
use common::{BIN, adacred, text};

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

#[test]
fn a_non_empty_out_is_refused_and_force_replaces_only_owned_files() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ds");
    let first = adacred(&[
        "generate",
        "--seed",
        "1",
        "--episodes",
        "3",
        "--horizon",
        "10",
        "--observation",
        "patches",
        "--out",
        p(&out),
    ]);
    assert!(first.status.success(), "{}", text(&first));
    assert!(out.join("observations.npy").exists());
    std::fs::write(out.join("notes.txt"), b"mine").unwrap();
    // without --force: exit 2, nothing changed
    let config_before = std::fs::read(out.join("config.json")).unwrap();
    let refused = adacred(&[
        "generate",
        "--seed",
        "2",
        "--episodes",
        "3",
        "--horizon",
        "10",
        "--out",
        p(&out),
    ]);
    assert_eq!(refused.status.code(), Some(2), "{}", text(&refused));
    assert!(text(&refused).contains("--force"), "{}", text(&refused));
    assert_eq!(
        std::fs::read(out.join("config.json")).unwrap(),
        config_before
    );
    // with --force: the old observations are gone, the user's file is kept and mentioned
    let forced = adacred(&[
        "generate",
        "--seed",
        "2",
        "--episodes",
        "3",
        "--horizon",
        "10",
        "--out",
        p(&out),
        "--force",
    ]);
    assert!(forced.status.success(), "{}", text(&forced));
    assert!(text(&forced).contains("notes.txt"), "{}", text(&forced));
    assert!(!out.join("observations.npy").exists());
    assert!(!out.join("observations.json").exists());
    assert_eq!(std::fs::read(out.join("notes.txt")).unwrap(), b"mine");
    let cfg = std::fs::read_to_string(out.join("config.json")).unwrap();
    assert!(cfg.contains("\"seed\": 2"), "{cfg}");
}

#[test]
fn config_files_in_toml_and_json_report_their_own_lines() {
    let tmp = tempfile::tempdir().unwrap();
    let toml = tmp.path().join("c.toml");
    std::fs::write(
        &toml,
        "seed = 4\n\n[episodes]\nn_episodes = 3\nhorizon = 10\n",
    )
    .unwrap();
    let out = tmp.path().join("a");
    let ok = adacred(&["generate", "--config", p(&toml), "--out", p(&out)]);
    assert!(ok.status.success(), "{}", text(&ok));
    let cfg = std::fs::read_to_string(out.join("config.json")).unwrap();
    assert!(
        cfg.contains("\"seed\": 4") && cfg.contains("\"horizon\": 10"),
        "{cfg}"
    );
    // an unknown key on line 4 of the TOML: the file, the key and line 4
    std::fs::write(&toml, "seed = 4\n\n[episodes]\nn_episodez = 3\n").unwrap();
    let bad = adacred(&[
        "generate",
        "--config",
        p(&toml),
        "--out",
        p(&tmp.path().join("b")),
    ]);
    assert_eq!(bad.status.code(), Some(2));
    let msg = text(&bad);
    assert!(
        msg.contains("c.toml") && msg.contains("n_episodez") && msg.contains("line 4"),
        "{msg}"
    );
    assert!(!msg.contains("config.json"), "{msg}");
    // TOML nan is refused by the range check, naming the field and the file
    std::fs::write(&toml, "[noise]\nlatent_scale = nan\n").unwrap();
    let nan = adacred(&[
        "generate",
        "--config",
        p(&toml),
        "--out",
        p(&tmp.path().join("c")),
    ]);
    assert_eq!(nan.status.code(), Some(2));
    let msg = text(&nan);
    assert!(
        msg.contains("c.toml") && msg.contains("noise.latent_scale"),
        "{msg}"
    );
    // a JSON config with a BOM is read; its validation error names the file
    let json = tmp.path().join("c.json");
    std::fs::write(
        &json,
        "\u{feff}{\"actions\": {\"discrete\": {\"levels\": 3}}}",
    )
    .unwrap();
    let e = adacred(&[
        "generate",
        "--config",
        p(&json),
        "--m",
        "2",
        "--out",
        p(&tmp.path().join("d")),
    ]);
    assert_eq!(e.status.code(), Some(2), "{}", text(&e));
    assert!(text(&e).contains("c.json"), "{}", text(&e));
}

/// `--spectral-radius` reaches config.json (`mechanism.spectral_radius`) and the weights: the
/// g→g block's radius (no r→g edge in the default sampler, so the augmented system's radius is
/// that block's) equals the target; `none` writes null (kept weights; this small structure's
/// draw is stable); a value outside (0, 1) is refused naming the flag.
#[test]
fn spectral_radius_flag_is_written_to_config_json_and_reaches_the_weights() {
    let tmp = tempfile::tempdir().unwrap();
    for (rho, expected) in [("0.95", Some(0.95)), ("0.3", Some(0.3)), ("none", None)] {
        let out = tmp.path().join(format!("ds_{rho}"));
        let o = adacred(&[
            "generate",
            "--seed",
            "4",
            "--d",
            "3",
            "--distractors",
            "1",
            "--reward-parents",
            "1",
            "--episodes",
            "2",
            "--horizon",
            "10",
            "--spectral-radius",
            rho,
            "--out",
            p(&out),
        ]);
        assert!(o.status.success(), "{}", text(&o));
        let cfg: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("config.json")).unwrap())
                .unwrap();
        assert_eq!(
            cfg["mechanism"]["spectral_radius"].as_f64(),
            expected,
            "{rho}: {}",
            cfg["mechanism"]
        );
        if let Some(target) = expected {
            let ds = Dataset::load(&out).unwrap();
            let sem = ds.weights().unwrap().to_sem().unwrap();
            assert!(
                (sem.spectral_radius() - target).abs() < 1e-9,
                "{rho}: radius {}",
                sem.spectral_radius()
            );
        }
    }
    for bad in ["1.0", "0", "1.2", "abc"] {
        let o = adacred(&[
            "generate",
            "--spectral-radius",
            bad,
            "--out",
            p(&tmp.path().join("bad")),
        ]);
        assert_eq!(o.status.code(), Some(2), "{bad}: {}", text(&o));
        assert!(
            text(&o).contains("--spectral-radius"),
            "{bad}: {}",
            text(&o)
        );
        assert!(!tmp.path().join("bad").exists(), "{bad}");
    }
}

#[test]
fn a_prohibitive_size_is_refused_with_its_estimate() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("big");
    // one eigenvalues-only QR of the 6001 × 6001 matrix, ≈ 2.2e12 flops (d = 3000, 2.7e11, is
    // no longer refused: the setup no longer does two full Schur forms)
    let o = adacred(&[
        "generate",
        "--d",
        "6000",
        "--episodes",
        "2",
        "--horizon",
        "5",
        "--out",
        p(&out),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let msg = text(&o);
    assert!(
        msg.contains("flops") && msg.contains("--no-cost-limit"),
        "{msg}"
    );
    assert!(!out.exists(), "refused before anything is written");
}

#[test]
fn format_npy_or_csv_alone_reads_back_as_the_same_dataset() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |fmt: &str, dir: &Path, extra: &[&str]| {
        let mut argv = vec![
            "generate",
            "--seed",
            "5",
            "--episodes",
            "4",
            "--horizon",
            "12",
            "--format",
            fmt,
            "--out",
            p(dir),
        ];
        argv.extend_from_slice(extra);
        let o = adacred(&argv);
        assert!(o.status.success(), "{}", text(&o));
    };
    let (both, npy, csv) = (
        tmp.path().join("both"),
        tmp.path().join("npy"),
        tmp.path().join("csv"),
    );
    run("both", &both, &[]);
    run("npy", &npy, &["--stream"]);
    run("csv", &csv, &[]);
    assert!(both.join("trajectories.csv").exists() && both.join("trajectories.npy").exists());
    assert!(!npy.join("trajectories.csv").exists());
    assert!(
        npy.join("trajectories.npy").exists() && npy.join("trajectories.columns.json").exists()
    );
    assert!(
        !csv.join("trajectories.npy").exists() && !csv.join("trajectories.columns.json").exists()
    );
    // the files both formats share are byte-identical (streamed or not)
    for name in ["config.json", "masks.json", "weights.json", "episodes.json"] {
        let b = std::fs::read(both.join(name)).unwrap();
        assert_eq!(b, std::fs::read(npy.join(name)).unwrap(), "{name}");
        assert_eq!(b, std::fs::read(csv.join(name)).unwrap(), "{name}");
    }
    assert_eq!(
        std::fs::read(both.join("trajectories.npy")).unwrap(),
        std::fs::read(npy.join("trajectories.npy")).unwrap()
    );
    // every directory passes its manifest check and reads back as the same dataset
    let d0 = Dataset::read_dir(&both).unwrap();
    assert_eq!(Dataset::read_dir(&npy).unwrap(), d0);
    assert_eq!(Dataset::read_dir(&csv).unwrap(), d0);
    // --force from both to npy removes the stale CSV (the manifest would refuse it)
    run("npy", &both, &["--force"]);
    assert!(!both.join("trajectories.csv").exists());
    assert_eq!(Dataset::read_dir(&both).unwrap(), d0);
    // an unknown format is a usage error
    let o = adacred(&[
        "generate",
        "--format",
        "parquet",
        "--out",
        p(&tmp.path().join("x")),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
}

#[cfg(unix)]
#[test]
fn sigkill_at_any_moment_never_leaves_a_mix_and_the_next_run_cleans_up() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ds");
    let base = [
        "--episodes",
        "400",
        "--horizon",
        "101",
        "--d",
        "30",
        "--distractors",
        "5",
    ];
    let mut old_args = vec!["generate", "--seed", "1", "--out", p(&out)];
    old_args.extend(base);
    assert!(adacred(&old_args).status.success());
    // reference copies of the two datasets, to tell a whole dataset from a mix
    let new_ref = tmp.path().join("new_ref");
    let mut ref_args = vec!["generate", "--seed", "2", "--out", p(&new_ref)];
    ref_args.extend(base);
    assert!(adacred(&ref_args).status.success());
    let files = |dir: &Path| -> Vec<(String, Vec<u8>)> {
        let mut v: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap())
            .filter(|e| !e.file_name().to_string_lossy().contains(".tmp-"))
            .map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                (name, std::fs::read(e.path()).unwrap())
            })
            .collect();
        v.sort();
        v
    };
    let (old_files, new_files) = (files(&out), files(&new_ref));
    assert_ne!(old_files, new_files);
    // kill the rewrite after increasing delays: whatever the moment, a reader sees the old
    // dataset (seed 1), the new one (seed 2), or a refusal; never files of both
    for delay_ms in [5u64, 40, 120, 250, 400, 700] {
        let mut new_args = vec!["generate", "--seed", "2", "--force", "--out", p(&out)];
        new_args.extend(base);
        let mut child = Command::new(BIN)
            .args(&new_args)
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        let _ = child.kill();
        let _ = child.wait();
        let rec = adacred(&["recover", "--data", p(&out)]);
        let msg = text(&rec);
        if rec.status.success() {
            // what was graded is one whole dataset, file for file
            let now = files(&out);
            assert!(
                now == old_files || now == new_files,
                "delay {delay_ms} ms: recover read a directory that is neither dataset"
            );
        } else {
            assert!(msg.contains("incomplete"), "delay {delay_ms} ms: {msg}");
        }
        // restore the old dataset; the rerun removes the killed process's temporary files
        let mut again = old_args.clone();
        again.push("--force");
        let o = adacred(&again);
        assert!(o.status.success(), "{}", text(&o));
        let temps: Vec<_> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".tmp-"))
            .collect();
        assert!(temps.is_empty(), "{temps:?}");
    }
}
