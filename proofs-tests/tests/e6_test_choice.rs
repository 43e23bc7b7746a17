//! **Erratum E6 — the CI test is part of the claim** (App. B.2: identifiable "by observing
//! conditional dependencies in the data"). On g_{1,t} = g_{0,t-1}² + 0.5ε, g_0 ~ N(0, 1) i.i.d.
//! (`adacred_synthetic::e6_data`), the edge g0 → g1 has zero population partial correlation
//! (E[g_0³] = 0): Fisher-z is not consistent for it, RCIT is.
//!
//! Fisher-z's rejection rate does not go to 1: √n·r̂ → N(0, τ²) with
//! τ² = E[x²y²] / (E[x²] E[y²]) for y = x² − 1 + 0.5ε: E[x²y²] = E[x⁶ − 2x⁴ + x²] + 0.25 = 10.25,
//! E[y²] = 2 + 0.25, so τ² = 4.556 and the limiting rejection rate at α = 0.05 is
//! P(|N(0, 1)| > 1.96/τ) = 0.359 for every n. RCIT's rejection rate → 1.

use adacred_causal::{CiTest, FisherZ, Rcit, RcitParams, Var};
use adacred_synthetic::e6_data;
use statrs::distribution::{ContinuousCDF, Normal};

const TRIALS: u64 = 150;

fn rates(n: usize) -> (f64, f64) {
    let (x, y) = (Var::g(0, -1), Var::g(1, 0));
    let z = [Var::g(1, -1), Var::r(-1)];
    let (mut fz, mut rc) = (0u32, 0u32);
    for seed in 0..TRIALS {
        let data = e6_data(n, 1000 + seed).unwrap();
        let pf = FisherZ::new(&data).unwrap().test(x, y, &z).unwrap().p_value;
        let params = RcitParams {
            seed,
            ..Default::default()
        };
        let pr = Rcit::new(&data, params)
            .unwrap()
            .test(x, y, &z)
            .unwrap()
            .p_value;
        fz += (pf <= 0.05) as u32;
        rc += (pr <= 0.05) as u32;
    }
    (fz as f64 / TRIALS as f64, rc as f64 / TRIALS as f64)
}

#[test]
fn fisher_z_misses_the_quadratic_edge_and_rcit_finds_it() {
    let tau = (10.25f64 / 2.25).sqrt();
    let limit = 2.0 * (1.0 - Normal::standard().cdf(1.959964 / tau));
    assert!((limit - 0.359).abs() < 0.002, "{limit}");
    // binomial sd at p = 0.36, 150 trials: 0.039; 4 sd = 0.157
    let tol = 4.0 * (limit * (1.0 - limit) / TRIALS as f64).sqrt();
    for n in [500, 4000] {
        let (fz, rc) = rates(n);
        println!("E6 n = {n}: Fisher-z rejects {fz:.3} (limit {limit:.3}), RCIT rejects {rc:.3}");
        assert!(
            (fz - limit).abs() <= tol,
            "n = {n}: Fisher-z rate {fz} vs limit {limit}"
        );
        // RCIT: at least 97% at both sizes (a miss rate ≥ 3% would fail with prob. < 1e-3)
        assert!(rc >= 0.97, "n = {n}: RCIT rate {rc}");
    }
}

// The catalogue entry itself (`adacred_experiments::errata::e6`) is checked in
// experiments/tests/errata_catalogue.rs: this crate depends on causal and synthetic only.
