//! Rank and collinearity decisions do not depend on the units of a column: one latent's
//! columns multiplied by 1e-200 and another's by 1e200 give the same FullCI masks (Fisher-z and
//! Student-t) as the unscaled data. Before the covariance rescaled such columns, the variance
//! of the 1e-200 column underflowed to 0 ("g1 is a linear combination of {g0}") and the
//! 1e200 one overflowed.

mod common;

use adacred_causal::recover::{FullCiParams, full_ci};
use adacred_causal::{CiTest, FisherZ, LaggedData, Node, StudentT, Var};

/// The same data with every column of latent `i` (times −1 and 0) multiplied by `factor`.
fn scale_latent(x: &LaggedData, scales: &[(usize, f64)]) -> LaggedData {
    let n = x.n();
    let mut data = x.raw().to_vec();
    for (j, v) in x.columns().iter().enumerate() {
        if let Node::Latent(i) = v.node
            && let Some(&(_, f)) = scales.iter().find(|(k, _)| *k == i)
        {
            for a in &mut data[j * n..(j + 1) * n] {
                *a *= f;
            }
        }
    }
    LaggedData::new(
        x.columns().to_vec(),
        data,
        x.episodes().to_vec(),
        x.d(),
        x.m(),
        x.action_levels(),
    )
    .unwrap()
}

fn data() -> LaggedData {
    let sem = common::random_sem(4, 1, 0.4, 11);
    sem.sample_lagged(3000, 5).unwrap()
}

#[test]
fn fullci_masks_do_not_depend_on_the_units_of_a_column() {
    let x = data();
    let scaled = scale_latent(&x, &[(0, 1e-200), (1, 1e200)]);
    assert!(scaled.raw().iter().all(|v| v.is_finite()));
    let p = FullCiParams::default();
    let base = full_ci(&FisherZ::new(&x).unwrap(), x.d(), x.m(), &p).unwrap();
    let fz = FisherZ::new(&scaled).unwrap();
    let rec = full_ci(&fz, x.d(), x.m(), &p).unwrap();
    assert_eq!(rec.masks, base.masks, "Fisher-z on rescaled columns");
    for (a, b) in rec
        .p_values
        .values()
        .iter()
        .zip(base.p_values.values().iter())
    {
        assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{a} vs {b}");
    }
    let st = StudentT::new(&scaled).unwrap();
    let base_t = full_ci(&StudentT::new(&x).unwrap(), x.d(), x.m(), &p).unwrap();
    assert_eq!(
        full_ci(&st, x.d(), x.m(), &p).unwrap().masks,
        base_t.masks,
        "Student-t on rescaled columns"
    );
    // one query touching both extreme columns is the unscaled one
    let (g0, g1) = (Var::g(0, -1), Var::g(1, 0));
    let a = fz.test(g0, g1, &[Var::r(-1)]).unwrap().p_value;
    let b = FisherZ::new(&x)
        .unwrap()
        .test(g0, g1, &[Var::r(-1)])
        .unwrap()
        .p_value;
    assert!((a - b).abs() <= 1e-9, "{a} vs {b}");
}

#[test]
fn an_exactly_constant_column_is_still_constant_and_ordinary_data_unchanged() {
    let x = data();
    // ordinary scale: the sufficient statistic is the sample covariance, bit for bit
    let fz = FisherZ::new(&x).unwrap();
    assert_eq!(fz.covariance(), &x.covariance().unwrap());
    // a tiny but constant column is constant, not rescaled into a variable
    let n = x.n();
    let mut data = x.raw().to_vec();
    let j = x.index_of(Var::g(2, -1)).unwrap();
    data[j * n..(j + 1) * n].fill(1e-250);
    let c = LaggedData::new(
        x.columns().to_vec(),
        data,
        x.episodes().to_vec(),
        x.d(),
        x.m(),
        None,
    )
    .unwrap();
    let e = FisherZ::new(&c)
        .unwrap()
        .test(Var::g(2, -1), Var::g(0, 0), &[])
        .unwrap_err();
    assert!(e.to_string().contains("constant"), "{e}");
}

/// The Lasso learner as well: its design rescales a column of extreme magnitude by a power of
/// two (exact), and the standardized problem does not see it, so the masks are identical
/// (before, the 1e-200 column had variance 0 and was dropped as constant).
#[test]
fn lasso_masks_do_not_depend_on_the_units_of_a_column() {
    use adacred_causal::{LassoLearner, LassoParams, MaskLearner, Selection};
    let x = data();
    let scaled = scale_latent(&x, &[(0, 1e-200), (1, 1e200)]);
    let learner = LassoLearner::new(
        LassoParams::new()
            .selection(Selection::Bic)
            .check()
            .unwrap(),
    );
    let base = learner.learn(&x).unwrap();
    let rec = learner.learn(&scaled).unwrap();
    assert_eq!(rec.masks, base.masks);
    // the unscaled data really do have edges of the rescaled latents to lose
    assert!((0..x.d()).any(|i| base.masks.g_to_g(i, 0) || base.masks.g_to_g(i, 1)));
}
