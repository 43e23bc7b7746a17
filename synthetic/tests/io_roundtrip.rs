//! CSV / NPY round trips are lossless; external CSVs (any float formatting) load without truth.
// Tests start from the default config and change one field at a time, for readability.
#![allow(clippy::field_reassign_with_default)]

use adacred_synthetic::{
    ActionSpec, Dataset, Generator, GeneratorConfig, NoiseFamily, ObservationSpec, StructureSource,
    StructureSpec,
};

fn dataset(cfg: &GeneratorConfig) -> Dataset {
    Generator::new(cfg).unwrap().generate().unwrap()
}

#[test]
fn csv_and_npy_round_trip_bit_exactly() {
    let mut cfg = GeneratorConfig::default();
    cfg.episodes.n_episodes = 15;
    cfg.noise.family = NoiseFamily::StudentT { dof: 3.5 }; // heavy tails: extreme values
    cfg.noise.latent_scale = 1e-3; // many digits, small exponents
    let ds = dataset(&cfg);
    let tmp = tempfile::tempdir().unwrap();
    ds.write_dir(tmp.path()).unwrap();
    let from_dir = Dataset::read_dir(tmp.path()).unwrap();
    assert_eq!(from_dir, ds);
    let csv = Dataset::read_csv(&tmp.path().join("trajectories.csv"), None).unwrap();
    let npy = Dataset::read_npy(&tmp.path().join("trajectories.npy"), None).unwrap();
    let bare = ds.clone().without_truth();
    // kinds are not in the bare CSV/NPY; compare values and episode structure
    for other in [&csv, &npy] {
        assert_eq!(other.latents(), bare.latents());
        assert_eq!(other.actions(), bare.actions());
        assert_eq!(other.rewards(), bare.rewards());
        assert_eq!(other.n_episodes(), bare.n_episodes());
        for (e, f) in other.episodes().iter().zip(bare.episodes()) {
            assert_eq!((e.id, e.start, e.len, e.t0), (f.id, f.start, f.len, f.t0));
        }
    }
    // bit-exactness, including signs of zero
    assert!(
        csv.latents()
            .iter()
            .zip(ds.latents())
            .all(|(a, b)| a.to_bits() == b.to_bits())
    );
}

#[test]
fn discrete_actions_and_patch_observations_round_trip() {
    let mut cfg = GeneratorConfig::default();
    cfg.structure = StructureSource::Sampled(StructureSpec {
        m: 1,
        ..Default::default()
    });
    cfg.actions = ActionSpec::Discrete { levels: 4 };
    cfg.observation = ObservationSpec::Patches {
        patch_dim: 5,
        noise_scale: 0.05,
        distractor_patches: 3,
    };
    cfg.episodes.n_episodes = 8;
    let ds = dataset(&cfg);
    assert!(
        ds.actions()
            .iter()
            .all(|&a| a.fract() == 0.0 && (0.0..4.0).contains(&a))
    );
    for level in 0..4 {
        assert!(ds.actions().contains(&(level as f64)));
    }
    let obs = ds.observations().unwrap();
    assert_eq!(obs.layout.dim, (10 + 3) * 5);
    let tmp = tempfile::tempdir().unwrap();
    ds.write_dir(tmp.path()).unwrap();
    let csv = std::fs::read_to_string(tmp.path().join("trajectories.csv")).unwrap();
    assert!(csv.starts_with("episode,t,g0,g1,g2,g3,g4,g5,g6,g7,g8,g9,a0,r\n"));
    assert_eq!(Dataset::read_dir(tmp.path()).unwrap(), ds);
    // a bad level code in a discrete dataset is reported
    let bad = csv.clone();
    let line2 = bad.lines().nth(2).unwrap().to_string();
    let mut fields: Vec<&str> = line2.split(',').collect();
    fields[12] = "7";
    let broken = bad.replacen(&line2, &fields.join(","), 1);
    std::fs::write(tmp.path().join("trajectories.csv"), broken).unwrap();
    // the manifest would refuse the edited file first; without it the CSV itself is checked
    // (and it is the file read once the NPY, which a directory reads first, is gone)
    std::fs::remove_file(tmp.path().join("manifest.json")).unwrap();
    std::fs::remove_file(tmp.path().join("trajectories.npy")).unwrap();
    let e = Dataset::read_dir(tmp.path()).unwrap_err().to_string();
    assert!(e.contains("line 3") && e.contains("a0 (#12)"), "{e}");
}

/// What `numpy.savetxt(f, arr, delimiter=",", header=..., comments="")` writes with its
/// default `%.18e` format, plus other spellings: the reader takes any float form.
#[test]
fn external_numpy_style_csv_loads_without_truth() {
    let text = "episode,t,g0,g1,a0,r\n\
        0.000000000000000000e+00,0.000000000000000000e+00,1.500000000000000000e+00,-2.5e-1,3,0\n\
        0.000000000000000000e+00,1.000000000000000000e+00,1E0,.5,-0.0,4.25\r\n\
        \n\
        7,5,2,3,4,5\n\
        7,6,2.0,3.00,4,5.5\n";
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("ext.csv");
    std::fs::write(&p, text).unwrap();
    let ds = Dataset::read_csv(&p, None).unwrap();
    assert!(ds.masks().is_none() && ds.config().is_none());
    assert_eq!((ds.d(), ds.m(), ds.n_rows(), ds.n_episodes()), (2, 1, 4, 2));
    assert_eq!(ds.episode(1).info.id, 7);
    assert_eq!(ds.episode(1).info.t0, 5);
    assert_eq!(ds.episode(0).g(1), &[1.0, 0.5]);
    let x = ds.lagged().unwrap();
    assert_eq!(x.n(), 2);
    assert_eq!(x.episodes(), &[0, 7]);
    assert_eq!(x.column(adacred_causal::Var::r(0)).unwrap(), &[4.25, 5.5]);
}

/// A UTF-8 byte-order mark (Excel's "CSV UTF-8") is accepted; a value whose square overflows
/// is refused with the file, the line and the column, before any statistic turns it into inf.
#[test]
fn bom_is_accepted_and_overflowing_values_are_refused_at_the_reader() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("bom.csv");
    std::fs::write(&p, "\u{feff}episode,t,g0,a0,r\n0,0,1,0,0\n0,1,2,1,3\n").unwrap();
    let ds = Dataset::read_csv(&p, None).unwrap();
    assert_eq!((ds.d(), ds.m(), ds.n_rows()), (1, 1, 2));
    let p = tmp.path().join("huge.csv");
    std::fs::write(&p, "episode,t,g0,a0,r\n0,0,1,0,0\n0,1,1e308,1,3\n").unwrap();
    let e = Dataset::read_csv(&p, None).unwrap_err().to_string();
    assert!(
        e.contains("huge.csv")
            && e.contains("line 3")
            && e.contains("g0")
            && e.contains("overflow"),
        "{e}"
    );
    // the largest allowed magnitude itself is accepted
    std::fs::write(
        &p,
        format!(
            "episode,t,g0,a0,r\n0,0,1,0,0\n0,1,{:e},1,3\n",
            adacred_synthetic::io::MAX_MAGNITUDE
        ),
    )
    .unwrap();
    assert!(Dataset::read_csv(&p, None).is_ok());
}

/// Found by tests/fuzz_parsers.rs: a header whose columns after `t` all start with `g` made the
/// action count underflow (a panic); it is a header error naming the file.
#[test]
fn a_header_of_only_g_columns_is_an_error_not_a_panic() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("g.csv");
    std::fs::write(&p, "episode,t,g0,g1,g2\n0,0,1,2,3\n").unwrap();
    let e = Dataset::read_csv(&p, None).unwrap_err().to_string();
    assert!(e.contains("g.csv") && e.contains("line 1"), "{e}");
}
