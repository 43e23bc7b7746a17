//! Same config + seed ⇒ byte-identical files; different seeds differ; streaming, in-memory and
//! any thread count give the same bytes.
// Tests start from the default config and change one field at a time, for readability.
#![allow(clippy::field_reassign_with_default)]

use std::collections::BTreeMap;
use std::path::Path;

use adacred_synthetic::{
    Generator, GeneratorConfig, ObservationSpec, PolicySpec, TrajectoryFormat,
};

fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect()
}

fn small(seed: u64) -> GeneratorConfig {
    let mut cfg = GeneratorConfig::default();
    cfg.seed = seed;
    cfg.episodes.n_episodes = 20;
    cfg.episodes.horizon = 30;
    cfg.observation = ObservationSpec::Patches {
        patch_dim: 3,
        noise_scale: 0.1,
        distractor_patches: 2,
    };
    cfg
}

#[test]
fn same_seed_same_bytes_different_seed_different_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b, c, s) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("c"),
        tmp.path().join("s"),
    );
    Generator::new(&small(3))
        .unwrap()
        .generate()
        .unwrap()
        .write_dir(&a)
        .unwrap();
    Generator::new(&small(3))
        .unwrap()
        .generate()
        .unwrap()
        .write_dir(&b)
        .unwrap();
    Generator::new(&small(4))
        .unwrap()
        .generate()
        .unwrap()
        .write_dir(&c)
        .unwrap();
    Generator::new(&small(3))
        .unwrap()
        .stream_to_dir(&s)
        .unwrap();
    let (fa, fb, fc, fs) = (files(&a), files(&b), files(&c), files(&s));
    let expected = [
        "config.json",
        "episodes.json",
        "manifest.json",
        "masks.json",
        "observations.json",
        "observations.npy",
        "trajectories.columns.json",
        "trajectories.csv",
        "trajectories.npy",
        "weights.json",
    ];
    assert_eq!(fa.keys().map(String::as_str).collect::<Vec<_>>(), expected);
    assert_eq!(fa, fb, "same config + seed must give identical bytes");
    assert_eq!(fa, fs, "streaming must give the in-memory bytes");
    for name in [
        "trajectories.csv",
        "trajectories.npy",
        "weights.json",
        "observations.npy",
        "manifest.json",
    ] {
        assert_ne!(fa[name], fc[name], "{name} must change with the seed");
    }
}

#[test]
fn thread_count_does_not_change_the_data() {
    let mut cfg = small(9);
    cfg.policy = PolicySpec::Exogenous {
        distribution: adacred_synthetic::ActionDistribution::Uniform,
        scale: 2.0,
    };
    let generator = Generator::new(&cfg).unwrap();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| generator.generate().unwrap());
    let three = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap()
        .install(|| generator.generate().unwrap());
    assert_eq!(one, three);
}

#[test]
fn streaming_in_batches_gives_the_same_bytes_for_any_thread_count_and_format() {
    let mut cfg = small(11);
    cfg.episodes.n_episodes = 37; // not a multiple of any batch size
    let generator = Generator::new(&cfg).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let run = |threads: usize, name: &str, format: TrajectoryFormat| {
        let dir = tmp.path().join(name);
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| generator.stream_to_dir_as(&dir, format, |_, _| {}).unwrap());
        files(&dir)
    };
    let one = run(1, "one", TrajectoryFormat::Both);
    let three = run(3, "three", TrajectoryFormat::Both);
    assert_eq!(one, three);
    let npy = run(3, "npy", TrajectoryFormat::Npy);
    assert!(!npy.contains_key("trajectories.csv"));
    for (name, bytes) in &npy {
        if name != "manifest.json" {
            assert_eq!(bytes, &one[name], "{name}");
        }
    }
    let csv = run(2, "csv", TrajectoryFormat::Csv);
    assert!(
        !csv.contains_key("trajectories.npy") && !csv.contains_key("trajectories.columns.json")
    );
    assert_eq!(csv["trajectories.csv"], one["trajectories.csv"]);
    let back = adacred_synthetic::Dataset::read_dir(&tmp.path().join("csv")).unwrap();
    assert_eq!(back, generator.generate().unwrap());
}
