//! E6: Fisher-z misses the quadratic edge of [`adacred_synthetic::e6_data`], RCIT finds it.

use adacred_causal::{CiTest, DsepOracle, FisherZ, Masks, Rcit, RcitParams, Var};
use adacred_synthetic::quadratic::{E6_SEED, e6_data};
use serde_json::json;

use super::{Erratum, recheck};
use crate::error::Result;

/// Level at which E6 calls an edge found / missed.
pub const E6_ALPHA: f64 = 0.01;
/// Sample sizes the E6 search tries, smallest first.
pub const E6_SIZES: [usize; 5] = [250, 500, 1000, 2000, 4000];

const E6_PAPER: &str = "App. B.2 (\"identifiable by observing conditional dependencies in the data\"): identifiability is stated without saying which conditional-independence test realizes it.";
const E6_CORRECTED: &str = "Identifiability is a population statement about conditional independence; a linear test (Fisher-z) only sees partial correlation and misses effects with zero linear projection (g_i = g_j² + ε); a nonlinear CI test (RCIT/KCI-style) finds them. The test is part of the claim.";
const E6_PROPERTY: &str =
    "proofs-tests/tests/e6_test_choice.rs::fisher_z_misses_the_quadratic_edge_and_rcit_finds_it";

/// E6: Fisher-z misses the quadratic edge g0 → g1 of [`e6_data`] and RCIT finds it, at the
/// smallest size in [`E6_SIZES`] where that happens.
///
/// # Errors
/// If no size shows it or a re-check fails.
pub fn e6() -> Result<Erratum> {
    let mut masks = Masks::empty(2, 0)?;
    masks.set_g_to_g(1, 0, true)?;
    masks.set_g_to_r(1, true)?;
    let (x, y) = (Var::g(0, -1), Var::g(1, 0));
    let given = vec![Var::g(1, -1), Var::r(-1)];
    let run = |n: usize| -> Result<(f64, f64, f64)> {
        let data = e6_data(n, E6_SEED)?;
        let fz = FisherZ::new(&data)?.test(x, y, &given)?;
        let rc = Rcit::new(&data, RcitParams::default())?.test(x, y, &given)?;
        Ok((fz.p_value, fz.effect, rc.p_value))
    };
    let mut searched = 0;
    let mut found = None;
    for n in E6_SIZES {
        searched += 1;
        let (pf, rho, pr) = run(n)?;
        if pf > E6_ALPHA && pr < E6_ALPHA {
            found = Some((n, pf, rho, pr));
            break;
        }
    }
    let (n, pf, rho, pr) = found.ok_or_else(|| recheck("E6", "no sample size shows the miss"))?;
    if run(n)? != (pf, rho, pr) {
        return Err(recheck("E6", "p-values are not reproducible"));
    }
    // the edge is real in the graph: adjacent in the unrolled DBN
    let oracle = DsepOracle::new(&masks)?;
    let off = oracle.offset();
    let u = oracle.graph();
    let abs = |v: &[Var]| -> Vec<Var> { v.iter().map(|w| w.shifted(off)).collect() };
    let path = abs(&[x, y]);
    let given_abs = abs(&given);
    u.check_active_path(&path, &given_abs)?;
    let mut numbers = serde_json::Map::new();
    numbers.insert("n".into(), json!(n));
    numbers.insert("seed".into(), json!(E6_SEED));
    numbers.insert("alpha".into(), json!(E6_ALPHA));
    numbers.insert("fisher_z_p".into(), json!(pf));
    numbers.insert("fisher_z_partial_correlation".into(), json!(rho));
    numbers.insert("rcit_p".into(), json!(pr));
    numbers.insert("lagged_query".into(), json!([x.to_string(), y.to_string()]));
    Ok(Erratum {
        id: "E6",
        title: "the CI test is part of the identifiability claim",
        paper: E6_PAPER,
        corrected: E6_CORRECTED,
        property: E6_PROPERTY,
        explanation: format!(
            "g1_t = g0_(t-1)² + 0.5ε: E[g0³] = 0, so the partial correlation is 0 in the population; \
             at n = {n} (seed {E6_SEED}) Fisher-z gives p = {pf:.3} > {E6_ALPHA} (edge missed) while \
             RCIT gives p = {pr:.2e} < {E6_ALPHA} (edge found); the d-separation oracle has the edge"
        ),
        horizon: u.horizon(),
        x: vec![path[0]],
        y: vec![path[1]],
        given: given_abs,
        separated: false,
        path_text: u.format_path(&path),
        path,
        searched,
        checked: true,
        numbers,
        masks,
    })
}
