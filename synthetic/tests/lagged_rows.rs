//! `Dataset::lagged_rows` (the lagged view read on the fly, no n × p copy) must give exactly
//! what the materialized `Dataset::lagged` gives: the same columns and n, a bit-identical
//! covariance and Fisher-z test, the same FullCI recovery, the same constant-column handling and
//! the same error when there is no transition. `adacred recover --test fisher-z` relies on it.

use adacred_causal::ci::covariance::{covariance_of, sample_covariance};
use adacred_causal::recover::{FullCiParams, full_ci};
use adacred_causal::{CiTest, ColumnSource, FisherZ, Var};
use adacred_synthetic::{
    Dataset, EpisodeInfo, EpisodeKind, Generator, GeneratorConfig, StructureSource, StructureSpec,
};

/// d = 6, m = 2, 100 episodes of 101 steps: 10 000 transitions, so the blocked covariance
/// (8192-row blocks) sums two blocks and episode boundaries fall inside blocks.
fn generated() -> Dataset {
    let mut cfg = GeneratorConfig {
        seed: 5,
        ..GeneratorConfig::default()
    };
    cfg.structure = StructureSource::Sampled(StructureSpec {
        d: 6,
        m: 2,
        n_distractors: 1,
        n_reward_parents: 2,
        n_r_to_g: 1,
        density_gg: 0.2,
        ..Default::default()
    });
    cfg.mechanism.spectral_radius = Some(0.7);
    cfg.mechanism.weight_range = [0.3, 0.6];
    cfg.reward.weight_range = [0.2, 0.4];
    cfg.episodes.n_episodes = 100;
    cfg.episodes.horizon = 101;
    Generator::new(&cfg).unwrap().generate().unwrap()
}

#[test]
fn on_the_fly_view_equals_the_materialized_one() {
    let ds = generated();
    let lagged = ds.lagged().unwrap();
    let rows = ds.lagged_rows().unwrap();
    assert_eq!(rows.n(), 10_000);
    assert_eq!((rows.n(), rows.d(), rows.m()), (lagged.n(), 6, 2));
    assert_eq!(ColumnSource::columns(&rows), lagged.columns());
    for j in 0..lagged.p() {
        assert_eq!(rows.column_sum(j), lagged.column_sum(j), "column {j}");
    }
    // bit-identical, not approximately equal: same values summed in the same order
    assert_eq!(
        covariance_of(&rows).unwrap(),
        sample_covariance(&lagged).unwrap()
    );
    let a = FisherZ::from_source(&rows).unwrap();
    let b = FisherZ::new(&lagged).unwrap();
    assert_eq!(a, b);
    let params = FullCiParams::default();
    assert_eq!(
        full_ci(&a, 6, 2, &params).unwrap(),
        full_ci(&b, 6, 2, &params).unwrap()
    );
    // one spot value of the view: the last transition of episode 3 (rows 99 → 100)
    let e = ds.episode(3);
    let y = a.test(Var::g(0, -1), Var::g(1, 0), &[Var::r(-1)]).unwrap();
    assert!(y.p_value.is_finite());
    let mut buf = Vec::new();
    rows.extend_centered(
        lagged.index_of(Var::g(2, 0)).unwrap(),
        399..400,
        0.0,
        &mut buf,
    );
    assert_eq!(buf, vec![e.g(100)[2]]);
}

/// Hand-built dataset: two episodes of 3 steps and one of a single step (no transition), a
/// constant action column a0.
fn tiny(g: Vec<f64>, lens: &[usize]) -> Dataset {
    let rows = lens.iter().sum::<usize>();
    let mut episodes = Vec::new();
    let mut start = 0;
    for (id, &len) in lens.iter().enumerate() {
        episodes.push(EpisodeInfo {
            id: id as u32,
            start,
            len,
            t0: 0,
            kind: EpisodeKind::Unknown,
        });
        start += len;
    }
    let a: Vec<f64> = (0..rows).flat_map(|t| [1.5, t as f64 * 0.5]).collect();
    let r: Vec<f64> = (0..rows).map(|t| ((t * 7) % 5) as f64).collect();
    Dataset::from_parts(1, 2, None, g, a, r, episodes, None, None, None, None).unwrap()
}

#[test]
fn constant_columns_and_empty_views_behave_the_same() {
    let ds = tiny(vec![0.3, 1.1, -0.4, 2.0, 0.7, 0.1, 5.0], &[3, 1, 3]);
    let lagged = ds.lagged().unwrap();
    let rows = ds.lagged_rows().unwrap();
    assert_eq!(rows.n(), 4);
    let a0 = lagged.index_of(Var::a(0, -1)).unwrap();
    assert!(rows.column_is_constant(a0) && lagged.column_is_constant(a0));
    assert!(!rows.column_is_constant(0));
    let (a, b) = (
        FisherZ::from_source(&rows).unwrap(),
        FisherZ::new(&lagged).unwrap(),
    );
    assert_eq!(a, b);
    // a test involving the constant column fails the same way on both
    let q = (Var::a(0, -1), Var::g(0, 0), [Var::r(-1)]);
    assert_eq!(
        a.test(q.0, q.1, &q.2).unwrap_err().to_string(),
        b.test(q.0, q.1, &q.2).unwrap_err().to_string()
    );

    let none = tiny(vec![0.3, 1.1], &[1, 1]);
    assert_eq!(
        none.lagged_rows().unwrap_err().to_string(),
        none.lagged().unwrap_err().to_string()
    );
}

/// `LaggedMoments::read` streams a file through the covariance: the same moments, bit for bit,
/// as the loaded dataset's lagged rows, from a directory (NPY preferred, CSV when it is the
/// only one), a bare NPY and a bare CSV; the truth comes along from a directory.
#[test]
fn streamed_moments_equal_the_loaded_ones_for_every_file_form() {
    use adacred_causal::ci::covariance::scale_free_moments_of;
    use adacred_synthetic::{LaggedMoments, TrajectoryFormat};
    let ds = generated();
    let (want, _) = scale_free_moments_of(&ds.lagged_rows().unwrap()).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let both = tmp.path().join("both");
    ds.write_dir(&both).unwrap();
    let csv_only = tmp.path().join("csv");
    ds.write_dir_as(&csv_only, TrajectoryFormat::Csv).unwrap();
    let first = LaggedMoments::read(&both).unwrap();
    assert_same_blocks(&first.moments, &want, 6 + 2 + 1);
    for path in [
        both.clone(),
        csv_only.clone(),
        both.join("trajectories.npy"),
        both.join("trajectories.csv"),
    ] {
        let got = LaggedMoments::read(&path).unwrap();
        // every form gives the same bits (same values, same blocks)
        assert_eq!(got.moments, first.moments, "{}", path.display());
        assert_eq!((got.d, got.m, got.n(), got.episodes), (6, 2, 10_000, 100));
        assert_eq!(got.columns, ds.lagged().unwrap().columns());
        assert_eq!(got.masks.is_some(), path.is_dir(), "{}", path.display());
    }
    assert_eq!(
        LaggedMoments::read(&both).unwrap().masks.as_ref(),
        ds.masks()
    );
    // FullCI on the streamed moments is the loaded dataset's FullCI
    let streamed = LaggedMoments::read(&both).unwrap();
    let a = FisherZ::from_moments(streamed.columns.clone(), streamed.moments).unwrap();
    let b = FisherZ::new(&ds.lagged().unwrap()).unwrap();
    let params = FullCiParams::default();
    let (ra, rb) = (
        full_ci(&a, 6, 2, &params).unwrap(),
        full_ci(&b, 6, 2, &params).unwrap(),
    );
    assert_eq!(ra.masks, rb.masks);
    for (x, y) in ra.p_values.values().iter().zip(rb.p_values.values().iter()) {
        assert!((x - y).abs() < 1e-10, "{x} vs {y}");
    }
    // a query with two current-slice variables needs the skipped block: refused, named
    let err = a
        .test(Var::g(0, 0), Var::g(1, 0), &[])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("g0@0") && err.contains("g1@0") && err.contains("not computed"),
        "{err}"
    );
    assert!(b.test(Var::g(0, 0), Var::g(1, 0), &[]).is_ok());
}

/// The streamed moments (lagged block, targets × lagged, target variances) against the full
/// loaded ones: the same estimator on the same blocks, summed by different gemm calls, so equal
/// to rounding (1e-12 relative to the variances, which are O(1) here).
fn assert_same_blocks(
    got: &adacred_causal::ci::covariance::Moments,
    want: &adacred_causal::ci::covariance::Moments,
    q: usize,
) {
    assert_eq!(got.targets_from, Some(q));
    assert_eq!((got.n, &got.constant), (want.n, &want.constant));
    let p = want.mean.len();
    for i in 0..p {
        assert!((got.mean[i] - want.mean[i]).abs() < 1e-12);
        for j in 0..p {
            let (a, b) = (got.cov[(i, j)], want.cov[(i, j)]);
            if i >= q && j >= q && i != j {
                assert_eq!(a, 0.0, "({i}, {j}) is not computed");
            } else {
                assert!(
                    (a - b).abs() < 1e-12 * (1.0 + b.abs()),
                    "({i}, {j}): {a} vs {b}"
                );
            }
        }
    }
}

#[test]
fn streamed_reads_refuse_what_the_loader_refuses() {
    use adacred_synthetic::LaggedMoments;
    let ds = generated();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("ds");
    ds.write_dir(&dir).unwrap();
    // one value changed in place (same size): only the streamed hash can see it
    let npy = dir.join("trajectories.npy");
    let mut bytes = std::fs::read(&npy).unwrap();
    let at = bytes.len() - 9;
    bytes[at] ^= 0x01;
    std::fs::write(&npy, &bytes).unwrap();
    let err = LaggedMoments::read(&dir).unwrap_err().to_string();
    assert!(
        err.contains("SHA-256") && err.contains("trajectories.npy"),
        "{err}"
    );
    let loaded = Dataset::read_dir(&dir).unwrap_err().to_string();
    assert!(
        loaded.contains("SHA-256"),
        "the loader refuses it too: {loaded}"
    );
    // a bad row: the loader's message, line and column
    let csv = tmp.path().join("bad.csv");
    std::fs::write(
        &csv,
        "episode,t,g0,a0,r\n0,0,1.5,0,0\n0,1,2.0e-1,1,3\n0,3,1,1,1\n",
    )
    .unwrap();
    assert_eq!(
        LaggedMoments::read(&csv).unwrap_err().to_string(),
        Dataset::load(&csv).unwrap_err().to_string()
    );
    let nan = tmp.path().join("nan.csv");
    std::fs::write(&nan, "episode,t,g0,a0,r\n0,0,1.5,0,0\n0,1,NaN,1,3\n").unwrap();
    assert_eq!(
        LaggedMoments::read(&nan).unwrap_err().to_string(),
        Dataset::load(&nan).unwrap_err().to_string()
    );
    // a single transition is too few for a covariance; a missing path is named
    let one = tmp.path().join("one.csv");
    std::fs::write(&one, "episode,t,g0,a0,r\n0,0,1.5,0,0\n0,1,2,1,3\n").unwrap();
    assert!(
        LaggedMoments::read(&one)
            .unwrap_err()
            .to_string()
            .contains("at least 2")
    );
    let missing = tmp.path().join("nope.npy");
    assert!(
        LaggedMoments::read(&missing)
            .unwrap_err()
            .to_string()
            .contains("nope.npy")
    );
    let txt = tmp.path().join("x.txt");
    std::fs::write(&txt, "hello").unwrap();
    assert!(
        LaggedMoments::read(&txt)
            .unwrap_err()
            .to_string()
            .contains(".npy")
    );
}

/// A column of values ~1e-200 (its variance underflows): the streamed read takes the second,
/// rescaled pass and gives the loader's moments.
#[test]
fn streamed_extreme_scale_column_takes_the_rescaled_pass() {
    use adacred_causal::ci::covariance::scale_free_moments_of;
    use adacred_synthetic::LaggedMoments;
    let g: Vec<f64> = (0..40).map(|t| ((t * 7) % 11) as f64 * 1e-200).collect();
    let ds = tiny(g, &[20, 20]);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("tiny");
    ds.write_dir(&dir).unwrap();
    let got = LaggedMoments::read(&dir).unwrap();
    let (want, scale) = scale_free_moments_of(&ds.lagged_rows().unwrap()).unwrap();
    assert!(
        scale.iter().any(|&s| s != 1.0),
        "the case must need rescaling"
    );
    assert_same_blocks(&got.moments, &want, 1 + 2 + 1);
    assert!(
        got.moments.cov[(0, 0)] > 1e-3,
        "{}",
        got.moments.cov[(0, 0)]
    );
}

/// The user's own columns streamed through a schema: the file's columns renamed, reordered and
/// padded with an unnamed one give the canonical file's moments bit for bit, as a CSV and as an
/// NPY with its columns file; the user's names are kept and the unnamed column reported; a bad
/// value names the user's column as the loader does; the file is streamed, so the rescaled
/// second pass works too.
#[test]
fn streamed_schema_reads_give_the_canonical_moments_under_the_users_names() {
    use adacred_synthetic::{LaggedMoments, Schema};
    let ds = generated();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("ds");
    ds.write_dir(&dir).unwrap();
    let canon = LaggedMoments::read(&dir).unwrap();
    // own columns: reversed order, renamed, plus a column the schema does not name
    let text = std::fs::read_to_string(dir.join("trajectories.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rename = |c: &str| match c {
        "episode" => "shop".to_string(),
        "t" => "day".to_string(),
        "r" => "profit".to_string(),
        c => format!("my_{c}"),
    };
    let mut own_header: Vec<String> = header.iter().rev().map(|c| rename(c)).collect();
    own_header.push("extra".into());
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for l in lines {
        let mut v: Vec<f64> = l.split(',').rev().map(|x| x.parse().unwrap()).collect();
        v.push(-1.0);
        rows.push(v);
    }
    let csv = tmp.path().join("own.csv");
    let mut out = own_header.join(",") + "\n";
    for r in &rows {
        let f: Vec<String> = r.iter().map(|x| format!("{x:?}")).collect();
        out += &(f.join(",") + "\n");
    }
    std::fs::write(&csv, out).unwrap();
    let npy = tmp.path().join("own.npy");
    let flat: Vec<f64> = rows.concat();
    let mut bytes = adacred_synthetic::io::npy::npy_header(rows.len(), own_header.len());
    bytes.extend(flat.iter().flat_map(|x| x.to_le_bytes()));
    std::fs::write(&npy, bytes).unwrap();
    std::fs::write(
        tmp.path().join("own.columns.json"),
        serde_json::to_string(&own_header).unwrap(),
    )
    .unwrap();
    let g: Vec<String> = (0..6).map(|i| format!("my_g{i}")).collect();
    let a: Vec<String> = (0..2).map(|k| format!("my_a{k}")).collect();
    let schema = Schema {
        episode: Some("shop".into()),
        t: Some("day".into()),
        g: g.clone(),
        a: a.clone(),
        r: "profit".into(),
    };
    for path in [&csv, &npy] {
        let got = LaggedMoments::read_with_schema(path, &schema, &|_, _| {}).unwrap();
        assert_eq!(got.moments, canon.moments, "{}", path.display());
        assert_eq!((got.d, got.m, got.episodes), (6, 2, 100));
        assert_eq!(got.columns, canon.columns);
        assert!(got.masks.is_none());
        assert_eq!(got.ignored, ["extra"]);
        let want: Vec<String> = g
            .iter()
            .chain(&a)
            .cloned()
            .chain(["profit".into()])
            .collect();
        assert_eq!(got.names.all(), want);
    }
    // a bad value: the loader's message, naming the user's column and the line
    let bad = tmp.path().join("bad.csv");
    std::fs::write(&bad, "x,y,z\n1,2,3\n2,oops,4\n").unwrap();
    let s = Schema::from_flags(Some("x,y"), None, Some("z"), None, None)
        .unwrap()
        .unwrap();
    let streamed = LaggedMoments::read_with_schema(&bad, &s, &|_, _| {})
        .unwrap_err()
        .to_string();
    assert_eq!(
        streamed,
        Dataset::load_with_schema(&bad, &s).unwrap_err().to_string()
    );
    assert!(
        streamed.contains("y (#1)") && streamed.contains("line 3"),
        "{streamed}"
    );
    // a directory has canonical columns: refused with the loader's message
    assert_eq!(
        LaggedMoments::read_with_schema(&dir, &schema, &|_, _| {})
            .unwrap_err()
            .to_string(),
        Dataset::load_with_schema(&dir, &schema)
            .unwrap_err()
            .to_string()
    );
    // values ~1e-200 take the rescaled second pass, as a canonical file does
    let tiny_csv = tmp.path().join("tiny.csv");
    let mut out = "x,r\n".to_string();
    for t in 0..40 {
        out += &format!("{:e},{}\n", ((t * 7) % 11) as f64 * 1e-200, t % 3);
    }
    std::fs::write(&tiny_csv, out).unwrap();
    let s = Schema::from_flags(Some("x"), None, Some("r"), None, None)
        .unwrap()
        .unwrap();
    let got = LaggedMoments::read_with_schema(&tiny_csv, &s, &|_, _| {}).unwrap();
    assert_eq!(got.n(), 39);
    assert!(
        got.moments.cov[(0, 0)] > 1e-3,
        "{}",
        got.moments.cov[(0, 0)]
    );
}
