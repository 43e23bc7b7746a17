//! **Corrected Theorem 2** (paper §3.1 Theorem 2, App. B.2; docs/THEORY.md): with g observed, no
//! same-slice edges among g_t and r_t, Markov and faithful, X → Y is an edge iff
//! Y ⟂̸ X | L_{t-1} \ {X}, L_{t-1} = (g_{t-1}, a_{t-1}, r_{t-1}) (FullCI).
//!
//! - With the d-separation oracle (faithful by construction), FullCI recovers every block of
//!   every generated structure exactly — also with behavior-policy edges, since every path into
//!   a target from the past ends in a conditioned parent in L_{t-1}.
//! - With the population oracle of a generic linear-Gaussian SEM, the full-conditional partial
//!   correlations are nonzero exactly on the true edges, and the partial regression
//!   coefficients on L_{t-1} equal the structural weights.

use adacred_causal::recover::{FullCiParams, compare_masks, full_ci};
use adacred_causal::{Correction, DsepOracle, PopulationOracle};
use adacred_proofs_tests::strategies::{Actions, MaskSpace, SemCase, config, masks, sems};
use proptest::prelude::*;
use proptest::test_runner::TestRunner;

fn fail(e: impl std::fmt::Display) -> TestCaseError {
    TestCaseError::fail(e.to_string())
}

fn oracle_params() -> FullCiParams {
    FullCiParams {
        correction: Correction::None,
        ..Default::default()
    }
}

#[test]
fn fullci_with_the_dsep_oracle_recovers_every_block() {
    for actions in [Actions::Exogenous, Actions::ReadsAny] {
        let mut runner = TestRunner::new(config(128));
        runner
            .run(&masks(MaskSpace::default().actions(actions)), |s| {
                let oracle = DsepOracle::new(&s).map_err(fail)?;
                let rec = full_ci(&oracle, s.d(), s.m(), &oracle_params()).map_err(fail)?;
                let m = compare_masks(&s, &rec.masks).map_err(fail)?;
                prop_assert!(m.exact, "shd {}: estimate\n{}", m.shd, rec.masks);
                prop_assert!(m.g_min_exact);
                Ok(())
            })
            .unwrap_or_else(|e| panic!("{e}"));
    }
}

/// Relative tolerance for "equal" population quantities: Lyapunov residual 1e-10 and a
/// Cholesky of a well-conditioned covariance leave errors ~1e-12.
const TOL: f64 = 1e-8;

#[test]
fn population_partial_correlations_vanish_exactly_off_the_edges() {
    let mut runner = TestRunner::new(config(128));
    runner
        .run(&sems(MaskSpace::default()), |c: SemCase| {
            let pop = c.sem.population().map_err(fail)?;
            for y in c.sem.target_variables() {
                for (x, rho) in pop.full_conditional(y).map_err(fail)? {
                    let edge = pop.is_edge(x, y);
                    if edge {
                        prop_assert!(rho.abs() > TOL, "edge {x} → {y} has ρ = {rho:e}");
                    } else {
                        prop_assert!(rho.abs() <= TOL, "non-edge {x} → {y} has ρ = {rho:e}");
                    }
                }
                let beta = pop.regression_coefficients(y).map_err(fail)?;
                let w = c.sem.structural_weights(y).map_err(fail)?;
                for ((xb, b), (xw, wv)) in beta.iter().zip(&w) {
                    prop_assert_eq!(xb, xw);
                    prop_assert!(
                        (b - wv).abs() <= TOL * (1.0 + wv.abs()),
                        "{xb} → {y}: β = {b}, w = {wv}"
                    );
                }
            }
            // and FullCI on the population oracle is exact
            let oracle = PopulationOracle::new(&c.sem).map_err(fail)?;
            let rec = full_ci(&oracle, c.sem.d(), c.sem.m(), &oracle_params()).map_err(fail)?;
            let m = compare_masks(&c.structure, &rec.masks).map_err(fail)?;
            prop_assert!(m.exact, "population FullCI shd {}", m.shd);
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}
