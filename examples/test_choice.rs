//! # Lesson 4 — the CI test is part of the claim (erratum E6)
//!
//! **What it teaches.** Theorem 2 says the masks are identifiable from *conditional
//! independences*. Which test decides "dependent" matters: Fisher-z sees only partial
//! *correlation*, i.e. the linear part of a dependence. An even mechanism g1_t = g0_{t-1}² + ε
//! with symmetric g0 has zero correlation (E[g0 · g0²] = E[g0³] = 0), so Fisher-z calls the edge
//! absent at any n, while a nonlinear test — RCIT (random Fourier features) or G² on binned data —
//! finds it. The lesson runs FullCI three times on the same data and compares edge by edge, and
//! shows *why* with two plain correlations: corr(g0, g1) ≈ 0 but corr(g0², g1) ≈ 1.
//!
//! **Paper.** App. B.2 ("identifiable by observing conditional dependencies in the data");
//! docs/THEORY.md E6; docs/THEORY.md (E6 entry, and `adacred errata` for its minimal witness).
//!
//! **Run.** `cargo run --release --example test_choice [-- --n 2000 --seed 0]` (about a second).

use std::collections::BTreeSet;

use adacred::causal::recover::{FullCiParams, full_ci};
use adacred::causal::{CiTest, FisherZ, G2, LaggedData, Rcit, RcitParams, Var};
use clap::Parser;
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

#[derive(Parser)]
struct Args {
    /// Transitions.
    #[arg(long, default_value_t = 2000)]
    n: usize,
    /// Seed of the noise (and of RCIT's random features).
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// The true edges of the lesson's model (parent→child).
const TRUTH: [&str; 4] = ["g0→g1", "g0→g2", "g1→r", "g2→r"];

/// One stationary trajectory of the model (d = 3, no actions):
///
/// ```text
/// g0_t = ε                                (i.i.d. N(0, 1): symmetric, so E[g0³] = 0)
/// g1_t = g0_{t-1}² − 1 + 0.5 ε            (even in g0: zero linear projection)
/// g2_t = 0.8 g0_{t-1} + 0.5 ε             (linear: any test sees it)
/// r_t  = 0.5 g1_{t-1} + 0.5 g2_{t-1} + ε
/// ```
///
/// Columns g0, g1, g2, r at time -1 then at time 0 (the lagged view), column-major.
fn data(n: usize, seed: u64) -> anyhow::Result<LaggedData> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut z = move || -> f64 { StandardNormal.sample(&mut rng) };
    let step = |s: [f64; 4], z: &mut dyn FnMut() -> f64| -> [f64; 4] {
        [
            z(),
            s[0] * s[0] - 1.0 + 0.5 * z(),
            0.8 * s[0] + 0.5 * z(),
            0.5 * s[1] + 0.5 * s[2] + z(),
        ]
    };
    // burn-in of 50 steps: the chain forgets its start after 2 steps, 50 is ample
    let mut s = [0.0; 4];
    for _ in 0..50 {
        s = step(s, &mut z);
    }
    let mut cols = vec![0.0; 8 * n];
    for t in 0..n {
        let next = step(s, &mut z);
        for c in 0..4 {
            cols[c * n + t] = s[c];
            cols[(4 + c) * n + t] = next[c];
        }
        s = next;
    }
    let vars = [-1, 0]
        .into_iter()
        .flat_map(|t| [Var::g(0, t), Var::g(1, t), Var::g(2, t), Var::r(t)])
        .collect();
    Ok(LaggedData::new(vars, cols, vec![0; n], 3, 0, None)?)
}

/// The lagged edges of recovered masks, as `parent→child` strings.
fn edges(m: &adacred::causal::Masks) -> BTreeSet<String> {
    let mut e = BTreeSet::new();
    for i in 0..m.d() {
        for j in 0..m.d() {
            if m.g_to_g(i, j) {
                e.insert(format!("g{j}→g{i}"));
            }
        }
        if m.g_to_r(i) {
            e.insert(format!("g{i}→r"));
        }
        if m.r_to_g(i) {
            e.insert(format!("r→g{i}"));
        }
    }
    e
}

/// FullCI with one test.
struct Run {
    test: &'static str,
    edges: BTreeSet<String>,
    missed: Vec<String>,
    extra: Vec<String>,
    /// p-value of the even edge's test g1_t ⟂ g0_{t-1} | rest of L_{t-1}.
    p_even: f64,
}

/// What the lesson computed.
struct Summary {
    n: usize,
    /// corr(g0_{t-1}, g1_t) and corr(g0_{t-1}², g1_t) in the sample.
    corr_linear: f64,
    corr_square: f64,
    runs: Vec<Run>,
}

fn corr(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    sab / (saa * sbb).sqrt()
}

fn lesson(n: usize, seed: u64) -> anyhow::Result<Summary> {
    let x = data(n, seed)?;
    let truth: BTreeSet<String> = TRUTH.iter().map(|s| s.to_string()).collect();

    // Why Fisher-z fails: the dependence is all in the square.
    let g0 = x.col(0); // g0@-1
    let g1 = x.col(5); // g1@0
    let sq: Vec<f64> = g0.iter().map(|v| v * v).collect();
    let (corr_linear, corr_square) = (corr(g0, g1), corr(&sq, g1));

    // Three tests behind the same CiTest interface; FullCI does not care which.
    //  - Fisher-z: partial correlation from one covariance matrix (linear);
    //  - RCIT: random Fourier features of X, Y and Z, then a test of the residual
    //    cross-covariance (Strobl, Zhang & Visweswaran 2019) — sees any smooth dependence;
    //  - G²: likelihood-ratio test of a contingency table after binning every column into 3
    //    equal-frequency levels (an even function moves mass between the outer and middle bins).
    let tests: Vec<Box<dyn CiTest>> = vec![
        Box::new(FisherZ::new(&x)?),
        Box::new(Rcit::new(
            &x,
            RcitParams {
                seed,
                ..RcitParams::default()
            },
        )?),
        Box::new(G2::discretized(&x, 3)?),
    ];
    let params = FullCiParams::default(); // corrected sets, α = 0.05, Holm
    let mut runs = Vec::new();
    for test in &tests {
        let rec = full_ci(test.as_ref(), 3, 0, &params)?;
        let found = edges(&rec.masks);
        runs.push(Run {
            test: rec.test,
            missed: truth.difference(&found).cloned().collect(),
            extra: found.difference(&truth).cloned().collect(),
            p_even: rec.p_values.get(Var::g(1, 0), Var::g(0, -1))?,
            edges: found,
        });
    }
    Ok(Summary {
        n: x.n(),
        corr_linear,
        corr_square,
        runs,
    })
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let s = lesson(args.n, args.seed)?;
    println!(
        "model: g1 = g0² − 1 + ε (even), g2 = 0.8 g0 + ε, r = 0.5 g1 + 0.5 g2 + ε; n = {}",
        s.n
    );
    println!(
        "sample corr(g0_(t-1), g1_t) = {:+.3}   corr(g0_(t-1)², g1_t) = {:+.3}",
        s.corr_linear, s.corr_square
    );
    println!("true edges: {}", TRUTH.join(", "));
    println!("\n| test | edges found | missed | extra | p(g0→g1) |");
    println!("|---|---|---|---|---|");
    let join = |v: &[String]| {
        if v.is_empty() {
            "—".to_string()
        } else {
            v.join(", ")
        }
    };
    for r in &s.runs {
        println!(
            "| {} | {} | {} | {} | {:.2e} |",
            r.test,
            r.edges.iter().cloned().collect::<Vec<_>>().join(", "),
            join(&r.missed),
            join(&r.extra),
            r.p_even
        );
    }
    println!(
        "\nFisher-z misses the even edge at every n (its population partial correlation is 0);\n\
         the nonlinear tests find it. Identifiability holds; a linear test does not realize it.\n\
         G² pays for its binning: conditioning on a 3-level version of Z only partly conditions\n\
         on Z, so residual dependence can show up as extra edges (seed 0 at n = 2000 has two)."
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fisher_z_misses_the_even_edge_and_nonlinear_tests_find_it() {
        let s = lesson(2000, 0).unwrap();
        // the population correlation is 0; the sample one has s.e. ≈ 1/√n ≈ 0.022, so < 0.1
        // is > 4 s.e. of slack; corr(g0², g1) = 2/√(2 + 0.25) ≈ 0.94 in the population
        assert!(s.corr_linear.abs() < 0.1, "{}", s.corr_linear);
        assert!(s.corr_square > 0.85, "{}", s.corr_square);
        let by = |name: &str| s.runs.iter().find(|r| r.test == name).unwrap();
        let (fz, rcit, g2) = (by("fisher-z"), by("rcit"), by("g2"));
        // Fisher-z: exactly the even edge missed (the linear ones are strong: |ρ| > 0.3)
        assert_eq!(fz.missed, vec!["g0→g1".to_string()]);
        assert!(fz.p_even > 0.05, "{}", fz.p_even);
        // RCIT and G² find it (p ≪ α/|family|) and miss nothing
        for r in [rcit, g2] {
            assert!(r.missed.is_empty(), "{}: missed {:?}", r.test, r.missed);
            assert!(r.p_even < 1e-6, "{}: p = {}", r.test, r.p_even);
        }
        // Holm at family-wise 0.05 over 16 tests: no false edge for the calibrated tests
        // (Fisher-z and RCIT; G² with 3 bins is only approximately calibrated: not asserted)
        assert!(
            fz.extra.is_empty() && rcit.extra.is_empty(),
            "{:?} {:?}",
            fz.extra,
            rcit.extra
        );
    }
}
