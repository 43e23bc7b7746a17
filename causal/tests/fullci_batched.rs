//! FullCI's one-factorization path (`CiTest::full_conditional_all`: one Cholesky of the lagged
//! set for every target) against one factorization per target (`CiTest::full_conditional`), for
//! Fisher-z, Student-t and the population oracle: the same p-values to 1e-10, the same masks,
//! the same degenerate-case handling; and the blocked, pairwise-merged covariance against the
//! two-pass textbook estimator.

use adacred_causal::ci::covariance::{CovAccumulator, block_rows, moments_of, sample_covariance};
use adacred_causal::ci::student_t::StudentT;
use adacred_causal::recover::{FullCiParams, full_ci};
use adacred_causal::{CiTest, FisherZ, LaggedData, PopulationOracle, Var};

mod common;

fn lagged_and_targets(d: usize, m: usize) -> (Vec<Var>, Vec<Var>) {
    let mut l: Vec<Var> = (0..d).map(|j| Var::g(j, -1)).collect();
    l.extend((0..m).map(|k| Var::a(k, -1)));
    l.push(Var::r(-1));
    let mut t: Vec<Var> = (0..d).map(|i| Var::g(i, 0)).collect();
    t.push(Var::r(0));
    (l, t)
}

/// |Δp| between the batched and per-target paths; p-values are smooth in ρ (|dp/dρ| ≤
/// √(2/π)·√(n−k−3)/(1−ρ²)), and ρ differs by rounding only (~1e-15 relative at these
/// condition numbers), so 1e-10 leaves five orders of magnitude.
fn max_p_gap(test: &dyn CiTest, d: usize, m: usize) -> f64 {
    let (l, t) = lagged_and_targets(d, m);
    let all = test.full_conditional_all(&t, &l).unwrap();
    assert_eq!(all.len(), t.len());
    let mut gap = 0.0f64;
    for (res, &y) in all.iter().zip(&t) {
        let one = test.full_conditional(y, &l).unwrap();
        assert_eq!(res.len(), one.len());
        for (a, b) in res.iter().zip(&one) {
            gap = gap.max((a.p_value - b.p_value).abs());
            assert!((a.effect - b.effect).abs() < 1e-10, "{y}: {a:?} vs {b:?}");
            assert_eq!(a.dof, b.dof);
        }
    }
    gap
}

#[test]
fn batched_full_conditional_equals_per_target_on_random_sems() {
    for seed in 0..12u64 {
        let (d, m) = (3 + (seed as usize % 9), seed as usize % 3);
        let sem = common::random_sem(d, m, 0.3, seed);
        let data = sem.sample_lagged(4000, seed + 100).unwrap();
        let fz = FisherZ::new(&data).unwrap();
        let st = StudentT::new(&data).unwrap();
        assert!(max_p_gap(&fz, d, m) < 1e-10, "seed {seed} fisher-z");
        assert!(max_p_gap(&st, d, m) < 1e-10, "seed {seed} student-t");
        let pop = PopulationOracle::new(&sem).unwrap();
        let (l, t) = lagged_and_targets(d, m);
        let all = pop.full_conditional_all(&t, &l).unwrap();
        for (res, &y) in all.iter().zip(&t) {
            let one = pop.full_conditional(y, &l).unwrap();
            for (a, b) in res.iter().zip(&one) {
                assert!((a.effect - b.effect).abs() < 1e-10, "oracle {y}");
                assert_eq!(a.p_value, b.p_value, "oracle decision {y}");
            }
        }
        // full_ci takes the batched path: its raw p-values are the per-target ones
        let rec = full_ci(&fz, d, m, &FullCiParams::default()).unwrap();
        assert_eq!(rec.n_tests, t.len() * l.len());
        for &y in &t {
            let one = fz.full_conditional(y, &l).unwrap();
            for (&x, r) in l.iter().zip(&one) {
                let got = rec.p_values.get(y, x).unwrap();
                assert!((got - r.p_value).abs() < 1e-10, "seed {seed} {x} -> {y}");
            }
        }
    }
}

#[test]
fn batched_path_handles_a_target_that_is_a_function_of_the_lagged_set() {
    // y = 2·x0 − x1 exactly: ρ(y, x0 | x1) = ±1, decided by the per-target path in both
    let n = 200;
    let x0: Vec<f64> = (0..n).map(|i| ((i * 7) % 13) as f64).collect();
    let x1: Vec<f64> = (0..n).map(|i| ((i * 5) % 11) as f64).collect();
    let y: Vec<f64> = x0.iter().zip(&x1).map(|(a, b)| 2.0 * a - b).collect();
    let z: Vec<f64> = (0..n)
        .map(|i| ((i * 3) % 17) as f64 + 0.5 * x0[i])
        .collect();
    let data = common::lagged(
        vec![
            (Var::g(0, -1), x0),
            (Var::g(1, -1), x1),
            (Var::g(0, 0), y),
            (Var::g(1, 0), z),
        ],
        2,
        0,
    );
    let fz = FisherZ::new(&data).unwrap();
    let l = [Var::g(0, -1), Var::g(1, -1)];
    let t = [Var::g(0, 0), Var::g(1, 0)];
    let all = fz.full_conditional_all(&t, &l).unwrap();
    // the degenerate target takes the per-target path: identical results
    assert_eq!(all[0], fz.full_conditional(t[0], &l).unwrap());
    // the other one is computed from the shared factorization: equal up to rounding
    for (a, b) in all[1].iter().zip(&fz.full_conditional(t[1], &l).unwrap()) {
        assert!((a.p_value - b.p_value).abs() < 1e-10 && (a.effect - b.effect).abs() < 1e-12);
    }
    assert!((all[0][0].effect.abs() - 1.0).abs() < 1e-9, "{:?}", all[0]);
}

#[test]
fn batched_errors_are_the_first_targets() {
    let n = 100;
    let a: Vec<f64> = (0..n).map(|i| (i % 7) as f64).collect();
    let b: Vec<f64> = (0..n).map(|i| (i % 5) as f64).collect();
    let sum: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x + y).collect();
    let c: Vec<f64> = vec![3.0; n];
    let data = common::lagged(
        vec![
            (Var::g(0, -1), a.clone()),
            (Var::g(1, -1), b),
            (Var::g(2, -1), sum),
            (Var::g(0, 0), a),
            (Var::g(1, 0), c),
        ],
        3,
        0,
    );
    let fz = FisherZ::new(&data).unwrap();
    let l = [Var::g(0, -1), Var::g(1, -1), Var::g(2, -1)];
    // collinear lagged set: the same error as the per-target path gives
    let batched = fz.full_conditional_all(&[Var::g(0, 0)], &l).unwrap_err();
    let single = fz.full_conditional(Var::g(0, 0), &l).unwrap_err();
    assert_eq!(batched.to_string(), single.to_string());
    assert!(batched.to_string().contains("g2@-1"), "{batched}");
    // a constant target is named
    let l2 = [Var::g(0, -1), Var::g(1, -1)];
    let err = fz
        .full_conditional_all(&[Var::g(0, 0), Var::g(1, 0)], &l2)
        .unwrap_err();
    assert!(
        err.to_string().contains("g1@0") && err.to_string().contains("constant"),
        "{err}"
    );
    // a target among the candidates is refused
    let err = fz.full_conditional_all(&[Var::g(0, -1)], &l2).unwrap_err();
    assert!(err.to_string().contains("g0@-1"), "{err}");
}

/// The textbook two-pass covariance (exact means, then Σ (x − μ)(y − μ) / (n − 1)).
fn two_pass(data: &LaggedData) -> Vec<f64> {
    let (n, p) = (data.n(), data.p());
    let mu: Vec<f64> = (0..p)
        .map(|j| data.col(j).iter().sum::<f64>() / n as f64)
        .collect();
    let mut c = vec![0.0; p * p];
    for i in 0..p {
        for j in 0..p {
            let s: f64 = (0..n)
                .map(|r| (data.col(i)[r] - mu[i]) * (data.col(j)[r] - mu[j]))
                .sum();
            c[i * p + j] = s / (n - 1) as f64;
        }
    }
    c
}

#[test]
fn merged_block_covariance_equals_the_two_pass_estimator() {
    // 20 000 rows × 9 columns: three blocks of 8192, the last partial; a large common offset
    // (1e6) is what a one-pass raw-moment formula loses digits to, and what the per-block
    // centring plus the pairwise update keeps.
    let sem = common::random_sem(3, 1, 0.4, 7);
    let raw = sem.sample_lagged(20_000, 3).unwrap();
    let shifted: Vec<(Var, Vec<f64>)> = raw
        .columns()
        .iter()
        .enumerate()
        .map(|(j, &v)| (v, raw.col(j).iter().map(|x| x + 1e6).collect()))
        .collect();
    let data = common::lagged(shifted, 3, 1);
    assert!(data.n() > 2 * block_rows(data.p()));
    let want = two_pass(&data);
    let got = sample_covariance(&data).unwrap();
    let p = data.p();
    for i in 0..p {
        for j in 0..p {
            let (a, b) = (got[(i, j)], want[i * p + j]);
            // both are backward stable to ~n·ε relative to the variances (≈ 1): 1e-9 absolute
            assert!((a - b).abs() < 1e-9, "({i}, {j}): {a} vs {b}");
        }
    }
    // the accumulator fed by hand with the same partition gives the same bits
    let rows = block_rows(p);
    let mut acc = CovAccumulator::new(p);
    for r0 in (0..data.n()).step_by(rows) {
        let len = rows.min(data.n() - r0);
        let mut block = Vec::with_capacity(len * p);
        for j in 0..p {
            block.extend_from_slice(&data.col(j)[r0..r0 + len]);
        }
        acc.push(block, len).unwrap();
    }
    let m = acc.finish().unwrap();
    assert_eq!(m, moments_of(&data).unwrap());
    assert_eq!(m.cov, got);
    // a block of the wrong shape is a typed error
    let mut bad = CovAccumulator::new(p);
    assert!(bad.push(vec![0.0; 5], 1).is_err());
    assert!(CovAccumulator::new(p).finish().is_err());
}

#[test]
fn covariance_does_not_depend_on_the_thread_count() {
    let sem = common::random_sem(4, 1, 0.4, 9);
    let data = sem.sample_lagged(30_000, 4).unwrap();
    let base = sample_covariance(&data).unwrap();
    for threads in [1, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let c = pool.install(|| sample_covariance(&data).unwrap());
        assert_eq!(c, base, "{threads} threads");
    }
}

#[test]
fn target_blocks_match_the_two_pass_estimator_in_both_layouts() {
    // targets_from(q): the lagged block, targets × lagged and the targets' variances (taken in
    // the centring pass) against the textbook estimator, for column- and row-major blocks of the
    // same partition; the entries between two targets are not computed (0)
    let sem = common::random_sem(3, 1, 0.4, 11);
    let data = sem.sample_lagged(20_000, 3).unwrap();
    let (n, p) = (data.n(), data.p());
    let q = p - 3;
    let want = two_pass(&data);
    let rows = block_rows(p);
    let (mut cols, mut rowm) = (
        CovAccumulator::new(p).targets_from(q),
        CovAccumulator::new(p).targets_from(q),
    );
    for r0 in (0..n).step_by(rows) {
        let len = rows.min(n - r0);
        let mut block = Vec::with_capacity(len * p);
        for j in 0..p {
            block.extend_from_slice(&data.col(j)[r0..r0 + len]);
        }
        cols.push(block, len).unwrap();
        let mut block = Vec::with_capacity(len * p);
        for r in r0..r0 + len {
            block.extend((0..p).map(|j| data.col(j)[r]));
        }
        rowm.push_rows(block, len).unwrap();
    }
    let (a, b) = (cols.finish().unwrap(), rowm.finish().unwrap());
    assert_eq!(a.targets_from, Some(q));
    for m in [&a, &b] {
        for i in 0..p {
            for j in 0..p {
                let got = m.cov[(i, j)];
                if i >= q && j >= q && i != j {
                    assert_eq!(got, 0.0, "({i}, {j}) between two targets");
                } else {
                    // backward stable to ~n·ε relative to the variances (≈ 1): 1e-9 absolute
                    assert!((got - want[i * p + j]).abs() < 1e-9, "({i}, {j})");
                }
            }
        }
    }
    // the targets' variances add the same centred values in the same order in both layouts
    for j in q..p {
        assert_eq!(a.cov[(j, j)], b.cov[(j, j)], "variance of column {j}");
    }
}
