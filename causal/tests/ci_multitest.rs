//! Multiple-testing control against values of R's `p.adjust` (worked by hand below) and the
//! order/monotonicity properties every correction must have.

use adacred_causal::{Correction, adjust_p_values, multitest};
use proptest::prelude::*;

fn close(a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() < 1e-12, "{a:?} vs {b:?}");
    }
}

/// p = (0.01, 0.02, 0.03, 0.04, 0.05), n = 5, by hand (= R's p.adjust):
/// bonferroni 5p = 0.05 0.10 0.15 0.20 0.25;
/// holm cummax of (5, 4, 3, 2, 1)·p = 0.05 0.08 0.09 0.09 0.09;
/// BH cummin from the top of 5/i·p_(i) = 0.05 at every rank;
/// BY = BH · (1 + 1/2 + 1/3 + 1/4 + 1/5) = 0.05 · 137/60.
#[test]
fn r_p_adjust_equal_spacing() {
    let p = [0.01, 0.02, 0.03, 0.04, 0.05];
    let a = |c| adjust_p_values(&p, c).unwrap();
    close(&a(Correction::None), &p);
    close(&a(Correction::Bonferroni), &[0.05, 0.10, 0.15, 0.20, 0.25]);
    close(&a(Correction::Holm), &[0.05, 0.08, 0.09, 0.09, 0.09]);
    close(&a(Correction::Bh), &[0.05; 5]);
    close(&a(Correction::By), &[0.05 * 137.0 / 60.0; 5]);
}

/// The Benjamini–Hochberg (1995) style example, given out of order (n = 10):
/// sorted p = .001 .008 .039 .041 .042 .060 .074 .205 .212 .216.
/// BH: 10/i·p_(i) = .01 .04 .13 .1025 .084 .1 .10571 .25625 .23556 .216, cummin from the top →
///     .01 .04 .084 .084 .084 .1 .105714 .216 .216 .216.
/// Holm: (11 − i)·p_(i) = .01 .072 .312 .287 .252 .3 .296 .615 .424 .216, cummax →
///     .01 .072 .312 .312 .312 .312 .312 .615 .615 .615.
#[test]
fn r_p_adjust_unsorted_example() {
    let sorted = [
        0.001, 0.008, 0.039, 0.041, 0.042, 0.060, 0.074, 0.205, 0.212, 0.216,
    ];
    let perm = [7, 2, 9, 0, 4, 8, 1, 6, 3, 5];
    let p: Vec<f64> = perm.iter().map(|&i| sorted[i]).collect();
    let bh = [
        0.01,
        0.04,
        0.084,
        0.084,
        0.084,
        0.1,
        0.074 * 10.0 / 7.0,
        0.216,
        0.216,
        0.216,
    ];
    let holm = [
        0.01, 0.072, 0.312, 0.312, 0.312, 0.312, 0.312, 0.615, 0.615, 0.615,
    ];
    let want = |v: &[f64]| perm.iter().map(|&i| v[i]).collect::<Vec<_>>();
    close(&adjust_p_values(&p, Correction::Bh).unwrap(), &want(&bh));
    close(
        &adjust_p_values(&p, Correction::Holm).unwrap(),
        &want(&holm),
    );
    let r = multitest(&p, Correction::Bh, 0.05).unwrap();
    assert_eq!(r.rejected.iter().filter(|&&b| b).count(), 2);
    let r = multitest(&p, Correction::None, 0.05).unwrap();
    assert_eq!(r.rejected.iter().filter(|&&b| b).count(), 5);
}

#[test]
fn edge_cases_and_errors() {
    for c in Correction::ALL {
        assert!(adjust_p_values(&[], c).unwrap().is_empty());
        close(&adjust_p_values(&[0.3], c).unwrap(), &[0.3]);
        let e = adjust_p_values(&[0.1, f64::NAN], c).unwrap_err();
        assert!(e.to_string().contains("entry 1"), "{e}");
        assert!(adjust_p_values(&[1.5], c).is_err());
        assert!(multitest(&[0.1], c, 0.0).is_err());
        assert!(multitest(&[0.1], c, 1.0).is_err());
    }
    // Ties get equal adjusted values.
    let a = adjust_p_values(&[0.02, 0.01, 0.02], Correction::Holm).unwrap();
    assert_eq!(a[0], a[2]);
}

fn p_vec() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(
        prop_oneof![0.0..=1.0f64, 0.0..0.01f64, Just(0.0), Just(1.0)],
        0..40,
    )
}

proptest! {
    // fixed seed: the same 256 cases on every run (no regression files either)
    #![proptest_config(ProptestConfig {
        cases: 256,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x00AD_ACED),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn corrections_are_ordered_monotone_and_equivariant(p in p_vec(), rot in 0usize..40) {
        let get = |c| adjust_p_values(&p, c).unwrap();
        let (none, bonf, holm, bh, by) = (
            get(Correction::None), get(Correction::Bonferroni), get(Correction::Holm),
            get(Correction::Bh), get(Correction::By),
        );
        let q: f64 = (1..=p.len()).map(|j| 1.0 / j as f64).sum();
        for i in 0..p.len() {
            // In [0, 1], never below the raw p-value, and ordered by strength of control.
            for a in [&bonf, &holm, &bh, &by] {
                prop_assert!((0.0..=1.0).contains(&a[i]));
                prop_assert!(a[i] >= none[i] - 1e-15);
            }
            prop_assert!(holm[i] <= bonf[i] + 1e-15);
            prop_assert!(bh[i] <= holm[i] + 1e-15);
            prop_assert!(by[i] >= bh[i] - 1e-15);
            prop_assert!(by[i] <= (bh[i] * q).min(1.0) + 1e-12);
            // Monotone in the raw p-value.
            for j in 0..p.len() {
                if p[i] <= p[j] {
                    for a in [&bonf, &holm, &bh, &by] {
                        prop_assert!(a[i] <= a[j] + 1e-15);
                    }
                }
            }
        }
        // Permutation-equivariant (a rotation of the input rotates the output).
        if !p.is_empty() {
            let k = rot % p.len();
            let mut pr = p.clone();
            pr.rotate_left(k);
            for c in Correction::ALL {
                let mut a = adjust_p_values(&p, c).unwrap();
                a.rotate_left(k);
                prop_assert_eq!(a, adjust_p_values(&pr, c).unwrap());
            }
        }
        // Rejection sets are nested in α and in strength of control.
        let rej = |c, alpha| multitest(&p, c, alpha).unwrap().rejected;
        for i in 0..p.len() {
            prop_assert!(!rej(Correction::Bh, 0.01)[i] || rej(Correction::Bh, 0.05)[i]);
            prop_assert!(!rej(Correction::Holm, 0.05)[i] || rej(Correction::Bh, 0.05)[i]);
            prop_assert!(!rej(Correction::By, 0.05)[i] || rej(Correction::Bh, 0.05)[i]);
        }
    }
}
