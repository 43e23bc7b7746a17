//! FullCI recovery (corrected Theorem 2) against the population oracle and Fisher-z on samples,
//! and the paper-form conditioning sets of erratum E4.

use adacred_causal::recover::{Conditioning, FullCiParams, Pc1Params, compare_masks, full_ci};
use adacred_causal::{
    Correction, FisherZ, LinearGaussianSem, LinearGaussianSemData, PopulationOracle,
};

mod common;

/// A random generic SEM (`common::random_sem`, density 0.3); without `reward_feedback` the
/// r→g weights are zeroed, which keeps the system stable (it removes a feedback loop).
fn random_sem(seed: u64, d: usize, m: usize, reward_feedback: bool) -> LinearGaussianSem {
    let sem = common::random_sem(d, m, 0.3, seed);
    if reward_feedback {
        return sem;
    }
    let mut data = sem.to_data();
    data.r_to_g = vec![0.0; d];
    LinearGaussianSem::new(data).expect("removing r->g edges keeps the system stable")
}

#[test]
fn population_oracle_fullci_recovers_random_masks_exactly() {
    for seed in 0..30 {
        let (d, m) = (2 + (seed as usize % 6), seed as usize % 3);
        let sem = random_sem(seed, d, m, seed % 2 == 0);
        let oracle = PopulationOracle::new(&sem).unwrap();
        let rec = full_ci(
            &oracle,
            d,
            m,
            &FullCiParams {
                correction: Correction::None,
                ..Default::default()
            },
        )
        .unwrap();
        let metrics = compare_masks(&sem.masks(), &rec.masks).unwrap();
        assert!(
            metrics.exact,
            "seed {seed}: shd {} \ntruth\n{}\nestimate\n{}",
            metrics.shd,
            sem.masks(),
            rec.masks
        );
        assert!(metrics.g_min_exact);
        // with PC1 preselection the oracle still recovers exactly (faithful oracle ⇒ no true
        // parent is removed, every non-parent is removed given the true parents)
        let pre = FullCiParams {
            preselect: Some(Pc1Params::default()),
            correction: Correction::None,
            ..Default::default()
        };
        let rec2 = full_ci(&oracle, d, m, &pre).unwrap();
        assert_eq!(
            rec2.masks, rec.masks,
            "seed {seed}: preselection changed the result"
        );
    }
}

#[test]
fn fisher_z_fullci_recovers_from_20k_samples() {
    // d = 6, m = 2; weights ≥ 0.4 in magnitude give a faithfulness margin well above 0.05, and
    // at n = 20k the Fisher z of a 0.05 partial correlation is ≈ 0.05·√20000 ≈ 7, far beyond the
    // Holm threshold for ~60 tests (z ≈ 3.6 at α = 0.05).
    let sem = random_sem(42, 6, 2, false);
    let margin = sem
        .population()
        .unwrap()
        .faithfulness_margin()
        .unwrap()
        .expect("has edges");
    assert!(margin.margin > 0.05, "margin {}", margin.margin);
    let data = sem.sample_lagged(20_000, 7).unwrap();
    let fz = FisherZ::new(&data).unwrap();
    let rec = full_ci(&fz, 6, 2, &FullCiParams::default()).unwrap();
    let metrics = compare_masks(&sem.masks(), &rec.masks).unwrap();
    assert!(
        metrics.exact,
        "shd {}\ntruth\n{}\nestimate\n{}",
        metrics.shd,
        sem.masks(),
        rec.masks
    );
    assert_eq!(rec.n, 20_000);
    assert_eq!(rec.n_tests, 7 * 9);
    // every adjusted p-value is at least the raw one
    for (a, p) in rec
        .adjusted
        .values()
        .iter()
        .zip(rec.p_values.values().iter())
    {
        assert!(a >= p && (0.0..=1.0).contains(a));
    }
}

#[test]
fn paper_form_adds_spurious_edges_only_with_reward_feedback() {
    // E4 pattern: c_rg[0] = 1, c_gr[1] = 1, self-loop on g1, no g1 -> g0 edge. Omitting r_{t-1}
    // opens g_{0,t} <- r_{t-1} <- g_{1,t-2} -> g_{1,t-1}: a spurious g1 -> g0 edge.
    let data = LinearGaussianSemData {
        g_to_g: vec![vec![0.5, 0.0], vec![0.0, 0.6]],
        a_to_g: vec![vec![], vec![]],
        r_to_g: vec![0.5, 0.0],
        g_to_r: vec![0.0, 0.7],
        a_to_r: vec![],
        noise_g: vec![1.0, 1.0],
        noise_r: 1.0,
        action_cov: None,
    };
    let sem = LinearGaussianSem::new(data.clone()).unwrap();
    let oracle = PopulationOracle::new(&sem).unwrap();
    let params = FullCiParams {
        conditioning: Conditioning::PaperForm,
        correction: Correction::None,
        ..Default::default()
    };
    let rec = full_ci(&oracle, 2, 0, &params).unwrap();
    assert!(
        rec.masks.g_to_g(0, 1),
        "paper form should report the spurious g1 -> g0 edge"
    );
    assert!(!sem.masks().g_to_g(0, 1));
    let full = full_ci(
        &oracle,
        2,
        0,
        &FullCiParams {
            correction: Correction::None,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(!full.masks.g_to_g(0, 1), "the corrected sets do not");
    assert!(compare_masks(&sem.masks(), &full.masks).unwrap().exact);
    // without reward feedback, the paper form is exact on the blocks it tests
    for seed in 0..20 {
        let sem = random_sem(100 + seed, 4, 1, false);
        let oracle = PopulationOracle::new(&sem).unwrap();
        let rec = full_ci(&oracle, 4, 1, &params).unwrap();
        assert!(
            compare_masks(&sem.masks(), &rec.masks).unwrap().exact,
            "seed {seed}"
        );
    }
}

#[test]
fn deterministic_across_thread_counts() {
    let sem = random_sem(5, 8, 2, true);
    let data = sem.sample_lagged(5_000, 1).unwrap();
    let fz = FisherZ::new(&data).unwrap();
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| full_ci(&fz, 8, 2, &FullCiParams::default()).unwrap())
    };
    let (a, b) = (run(1), run(3));
    assert_eq!(a.p_values, b.p_values);
    assert_eq!(a.masks, b.masks);
}

#[test]
fn invalid_params_are_typed_errors() {
    let sem = random_sem(1, 3, 0, false);
    let oracle = PopulationOracle::new(&sem).unwrap();
    for alpha in [0.0, 1.0, f64::NAN, -0.1] {
        let e = full_ci(
            &oracle,
            3,
            0,
            &FullCiParams {
                alpha,
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("alpha"), "{e}");
    }
    let bad = FullCiParams {
        preselect: Some(Pc1Params {
            alpha_pc: 0.0,
            max_conds_dim: None,
        }),
        ..Default::default()
    };
    assert!(
        full_ci(&oracle, 3, 0, &bad)
            .unwrap_err()
            .to_string()
            .contains("alpha_pc")
    );
    // asking for more latents than the oracle knows names the variable
    let e = full_ci(&oracle, 4, 0, &FullCiParams::default()).unwrap_err();
    assert!(e.to_string().contains("g3"), "{e}");
}
