//! # Lesson 3 — identifiability (Theorem 2) and the three oracles; erratum E4
//!
//! **What it teaches.** One question — "is X → Y an edge?", asked as the CI query
//! Y ⟂ X | L_{t-1} \ {X} (FullCI, corrected Theorem 2) — answered three ways:
//! 1. the **graphical oracle**: d-separation in the DBN unrolled from the true masks;
//! 2. the **population oracle**: exact partial correlations of the linear-Gaussian SEM, from its
//!    stationary covariance (discrete Lyapunov equation Σ = A Σ Aᵀ + Q);
//! 3. the **finite-sample test**: Fisher-z on simulated data, with Holm's correction.
//!
//! Theory says 1 and 2 agree whenever the SEM is *faithful* (every true edge has a nonzero
//! full-conditional partial correlation), and that 3 agrees with them once n is large enough.
//! How large is predicted by the **faithfulness margin** (the smallest such |partial
//! correlation|): the lesson computes the predicted n, shows Fisher-z disagreeing well below it
//! and agreeing above it. The partial regression coefficients of the population equal the
//! structural weights (the identifiability condition made concrete).
//!
//! Erratum E4: with the conditioning sets as the paper prints them (r_{t-1} omitted) a reward →
//! state edge creates a *spurious* g → g edge; all three oracles report the same spurious edge,
//! so this is a flaw of the statement, not of a test.
//!
//! **Paper.** App. B.2 (Theorem 2 and its conditioning sets); docs/THEORY.md (corrected Theorem 2,
//! E4) and §5 (three oracles); docs/THEORY.md (E4 entry).
//!
//! **Run.** `cargo run --release --example identifiability_oracles [-- --seed 1]` (a second).

use std::collections::BTreeSet;

use adacred::causal::recover::{Conditioning, FullCiParams, full_ci};
use adacred::causal::{
    CiTest, Correction, DsepOracle, FisherZ, LinearGaussianSem, LinearGaussianSemData, Masks,
    PopulationOracle, Var,
};
use clap::Parser;

#[derive(Parser)]
struct Args {
    /// Seed of the simulated trajectories.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// The lesson's SEM: d = 3 latents, m = 1 action.
///
/// ```text
/// g0_t = 0.6 g0_{t-1} + 0.8 a_{t-1} + ε        (g0 → r: in g^min)
/// g1_t = 0.5 g1_{t-1} + 0.7 r_{t-1} + ε        (reward feedback r → g1)
/// g2_t = 0.5 g2_{t-1} + 0.04 g1_{t-1} + ε      (a weak edge g1 → g2: small margin)
/// r_t  = 0.8 g0_{t-1} + 0.5 a_{t-1} + ε
/// ```
fn sem() -> anyhow::Result<LinearGaussianSem> {
    Ok(LinearGaussianSem::new(LinearGaussianSemData {
        g_to_g: vec![
            vec![0.6, 0.0, 0.0],
            vec![0.0, 0.5, 0.0],
            vec![0.0, 0.04, 0.5],
        ],
        a_to_g: vec![vec![0.8], vec![0.0], vec![0.0]],
        r_to_g: vec![0.0, 0.7, 0.0],
        g_to_r: vec![0.8, 0.0, 0.0],
        a_to_r: vec![0.5],
        noise_g: vec![1.0, 1.0, 1.0],
        noise_r: 1.0,
        action_cov: None,
    })?)
}

/// The edges of the lagged blocks (g_to_o and policy excluded: lagged data do not identify
/// them), as `parent→child` strings.
fn edges(m: &Masks) -> BTreeSet<String> {
    let mut e = BTreeSet::new();
    for i in 0..m.d() {
        for j in 0..m.d() {
            if m.g_to_g(i, j) {
                e.insert(format!("g{j}→g{i}"));
            }
        }
        for k in 0..m.m() {
            if m.a_to_g(i, k) {
                e.insert(format!("a{k}→g{i}"));
            }
        }
        if m.r_to_g(i) {
            e.insert(format!("r→g{i}"));
        }
        if m.g_to_r(i) {
            e.insert(format!("g{i}→r"));
        }
    }
    for k in 0..m.m() {
        if m.a_to_r(k) {
            e.insert(format!("a{k}→r"));
        }
    }
    e
}

/// The edges a recovery got wrong: (missed, extra).
fn diff(truth: &BTreeSet<String>, est: &BTreeSet<String>) -> (Vec<String>, Vec<String>) {
    (
        truth.difference(est).cloned().collect(),
        est.difference(truth).cloned().collect(),
    )
}

/// One finite-sample run of Fisher-z FullCI.
struct SampleRun {
    n: usize,
    missed: Vec<String>,
    extra: Vec<String>,
}

/// What the lesson computed.
struct Summary {
    truth: BTreeSet<String>,
    /// FullCI (corrected sets) with each oracle: the edges found.
    dsep_edges: BTreeSet<String>,
    pop_edges: BTreeSet<String>,
    /// max over targets and lagged X of |population regression coefficient − structural weight|.
    coefficient_error: f64,
    /// The faithfulness margin and its weakest edge.
    margin: f64,
    weakest: String,
    /// Sample size at which Fisher-z (Bonferroni level over the family, power 0.99) detects the
    /// weakest edge.
    n_predicted: usize,
    /// Fisher-z well below and above the predicted size.
    small: SampleRun,
    large: SampleRun,
    /// Paper-form sets (E4): the extra edges each oracle reports.
    paper_extra_dsep: Vec<String>,
    paper_extra_pop: Vec<String>,
    paper_extra_fisher: Vec<String>,
    /// The d-separation witness of each spurious edge, and the oracle's time offset t (the
    /// lagged view's time 0 is slice t of the unrolled DBN).
    paper_witnesses: Vec<String>,
    offset: i64,
}

fn lesson(seed: u64) -> anyhow::Result<Summary> {
    let sem = sem()?;
    let masks = sem.masks();
    let (d, m) = (sem.d(), sem.m());
    let truth = edges(&masks);
    let full = FullCiParams::default(); // corrected sets, α = 0.05, Holm

    // Oracle 1: d-separation on the unrolled DBN. It answers from the graph alone, so it is
    // exactly Theorem 2's claim "edge ⟺ dependence given L_{t-1} \ {X}" (Markov + faithful).
    let dsep = DsepOracle::new(&masks)?;
    let dsep_edges = edges(&full_ci(&dsep, d, m, &full)?.masks);

    // Oracle 2: the exact population covariance. Partial correlation is 0 (up to 1e-15)
    // exactly off the edges; the oracle calls |ρ| > 1e-9 dependent.
    let pop = PopulationOracle::new(&sem)?;
    let pop_edges = edges(&full_ci(&pop, d, m, &full)?.masks);

    // The identifiability condition, concretely: regressing each target on all of L_{t-1}
    // returns the structural weights, so "nonzero coefficient" = "edge" as long as the lagged
    // covariance is nonsingular.
    let population = sem.population()?;
    let mut coefficient_error: f64 = 0.0;
    for y in sem.target_variables() {
        let fitted = population.regression_coefficients(y)?;
        let structural = sem.structural_weights(y)?;
        for ((_, b), (_, w)) in fitted.iter().zip(&structural) {
            coefficient_error = coefficient_error.max((b - w).abs());
        }
    }

    // The faithfulness margin predicts the sample size Fisher-z needs. Holm at family-wise
    // 0.05 is never stricter than Bonferroni, so use the Bonferroni level 0.05 / #tests.
    let fm = population
        .faithfulness_margin()?
        .ok_or_else(|| anyhow::anyhow!("the SEM has edges"))?;
    let n_tests = (d + 1) * (d + m + 1);
    let n_predicted = fm.fisher_z_sample_size(full.alpha / n_tests as f64, 0.99)?;

    // Oracle 3: Fisher-z on samples, at 1/40 of the predicted size and at twice it. At n/40 the
    // weak edge's expected z is √40 ≈ 6.3 times smaller than the size that gives power 0.99:
    // about 0.9 against a threshold near 3, so it is found with probability ≈ 2%.
    let run = |n: usize| -> anyhow::Result<SampleRun> {
        let data = sem.sample_lagged(n, seed)?;
        let est = edges(&full_ci(&FisherZ::new(&data)?, d, m, &full)?.masks);
        let (missed, extra) = diff(&truth, &est);
        Ok(SampleRun { n, missed, extra })
    };
    let small = run((n_predicted / 40).max(100))?;
    let large = run(2 * n_predicted)?;

    // E4: the paper's printed sets (typos fixed): r_{t-1} is neither tested nor conditioned
    // on. The r → g1 edge then makes g0_{t-1} (through its own past g0_{t-2} → r_{t-1} → g1_t)
    // look like a parent of g1. Without correction, so each oracle's answer is shown as is.
    let paper = FullCiParams {
        conditioning: Conditioning::PaperForm,
        correction: Correction::None,
        alpha: 0.01,
        ..FullCiParams::default()
    };
    let paper_extra = |test: &dyn CiTest| -> anyhow::Result<Vec<String>> {
        let est = edges(&full_ci(test, d, m, &paper)?.masks);
        Ok(est.difference(&truth).cloned().collect())
    };
    // Why the graphical oracle reports each spurious g_j → g_i: its active path given the
    // paper's set g_{t-1} \ {g_j} ∪ a_{t-1}, in absolute times of the unrolled DBN.
    let paper_masks = full_ci(&dsep, d, m, &paper)?.masks;
    let mut paper_witnesses = Vec::new();
    for i in 0..d {
        for j in 0..d {
            if paper_masks.g_to_g(i, j) && !masks.g_to_g(i, j) {
                let given: Vec<Var> = (0..d)
                    .filter(|&l| l != j)
                    .map(|l| Var::g(l, -1))
                    .chain((0..m).map(|k| Var::a(k, -1)))
                    .collect();
                let res = dsep.query(&[Var::g(j, -1)], &[Var::g(i, 0)], &given)?;
                let path = res
                    .witness
                    .ok_or_else(|| anyhow::anyhow!("a reported edge has an active path"))?;
                let abs: Vec<Var> = path.iter().map(|v| v.shifted(dsep.offset())).collect();
                paper_witnesses.push(format!("g{j}→g{i}: {}", dsep.graph().format_path(&abs)));
            }
        }
    }
    let big = sem.sample_lagged(2 * n_predicted, seed)?;
    Ok(Summary {
        paper_extra_dsep: paper_extra(&dsep)?,
        paper_extra_pop: paper_extra(&pop)?,
        paper_extra_fisher: paper_extra(&FisherZ::new(&big)?)?,
        paper_witnesses,
        offset: dsep.offset(),
        truth,
        dsep_edges,
        pop_edges,
        coefficient_error,
        margin: fm.margin,
        weakest: format!("{} → {}", fm.parent, fm.child),
        n_predicted,
        small,
        large,
    })
}

fn list(v: &[String]) -> String {
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let s = lesson(args.seed)?;
    let set = |e: &BTreeSet<String>| e.iter().cloned().collect::<Vec<_>>().join(", ");
    println!("true edges ({}): {}", s.truth.len(), set(&s.truth));
    println!("\n== Theorem 2 (FullCI, corrected sets) with the two oracles ==");
    println!(
        "  d-separation oracle: {} ({})",
        set(&s.dsep_edges),
        if s.dsep_edges == s.truth {
            "= truth"
        } else {
            "≠ truth"
        }
    );
    println!(
        "  population oracle:   {} ({})",
        set(&s.pop_edges),
        if s.pop_edges == s.truth {
            "= truth"
        } else {
            "≠ truth"
        }
    );
    println!(
        "  population regression coefficients vs structural weights: max |difference| = {:.1e}",
        s.coefficient_error
    );
    println!("\n== the finite-sample test and the faithfulness margin ==");
    println!(
        "  margin = {:.4} on the weakest edge {}; Fisher-z needs n ≈ {} (Bonferroni level, power 0.99)",
        s.margin, s.weakest, s.n_predicted
    );
    for (what, r) in [("below", &s.small), ("above", &s.large)] {
        println!(
            "  n = {:>6} ({what}): missed {}; extra {}",
            r.n,
            list(&r.missed),
            list(&r.extra)
        );
    }
    println!("\n== E4: the paper's conditioning sets (r_(t-1) omitted), α = 0.01 uncorrected ==");
    println!(
        "  spurious edges — d-separation: {}; population: {}; Fisher-z (n = {}): {}",
        list(&s.paper_extra_dsep),
        list(&s.paper_extra_pop),
        s.large.n,
        list(&s.paper_extra_fisher)
    );
    for w in &s.paper_witnesses {
        println!("  why {w}   (t = {})", s.offset);
    }
    println!(
        "  every spurious edge enters g1, the latent with r → g1, and runs through r_(t-1), which the\n  \
         paper's set leaves out; conditioning on it (the FullCI set) closes the path. Fisher-z at\n  \
         n = {} sees the strong one; the other is a product of several small weights.",
        s.large.n
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn oracles_agree_fisher_z_converges_and_paper_sets_add_g0_to_g1() {
        let s = lesson(0).unwrap();
        assert_eq!(s.truth.len(), 8);
        // faithful SEM: both oracles recover the truth exactly
        assert_eq!(s.dsep_edges, s.truth);
        assert_eq!(s.pop_edges, s.truth);
        // Σ_LL⁻¹ Σ_LY from a Lyapunov solve: exact up to rounding (~1e-15 · condition number)
        assert!(s.coefficient_error < 1e-9, "{}", s.coefficient_error);
        // the weak 0.1 edge sets the margin
        assert_eq!(s.weakest, "g1@-1 → g2@0");
        assert!(s.margin > 0.0 && s.margin < 0.15, "{}", s.margin);
        // at n/40 the weak edge has power ≈ 2% (see `lesson`): missed at this seed
        assert!(
            s.small.missed.contains(&"g1→g2".to_string()),
            "{:?}",
            s.small.missed
        );
        // above the predicted size (power 0.99 per edge, FWER ≤ 0.05) this seed is exact
        assert!(s.large.missed.is_empty() && s.large.extra.is_empty());
        // E4: the oracles agree on the spurious edges, all of them into g1 (c_rg[1] = 1)
        assert_eq!(s.paper_extra_dsep, ["g0→g1", "g2→g1"]);
        assert_eq!(s.paper_extra_pop, s.paper_extra_dsep);
        // Fisher-z finds the strong one (n = 2 · predicted) and nothing the oracles do not have
        assert!(s.paper_extra_fisher.contains(&"g0→g1".to_string()));
        assert!(
            s.paper_extra_fisher
                .iter()
                .all(|e| s.paper_extra_dsep.contains(e))
        );
        // each witness ends through the omitted r_(t-1) into g1_t
        let tail = format!("→ r@{} → g1@{}", s.offset - 1, s.offset);
        assert_eq!(s.paper_witnesses.len(), 2);
        assert!(
            s.paper_witnesses.iter().all(|w| w.ends_with(&tail)),
            "{:?}",
            s.paper_witnesses
        );
    }
}
