//! **An oracle for Theorem 1 that shares no code with the checker** (docs/THEORY.md, claims
//! table). On generated masks, a time-homogeneous linear SEM over the DBN unrolled over
//! 0..=H with a parentless first slice is built here (`adacred_proofs_tests::exact`: its own
//! graph from the masks, weights and variances uniform in F_p, p = 2⁶¹ − 1), and
//! "ρ(x, y | Z) = 0" is decided exactly as det Σ[{x} ∪ Z, {y} ∪ Z] = 0. For generic weights a
//! partial correlation vanishes iff x ⟂_d y | Z (Markov property + faithfulness of linear
//! SEMs; a false zero has probability < 5·10⁻¹⁴ per query by Schwartz–Zippel — the module
//! docs of `exact` give the bound). The properties:
//!
//! 1. *Random queries*: the vanishing pattern equals the answer of Bayes-ball and of the
//!    moral-graph method on the crate's unrolled graph (with and without behavior-policy
//!    edges); every d-connected Bayes-ball answer carries a witness that is an active path by
//!    the definition (checked on the graph built here). A d-connected answer without a witness
//!    fails the property.
//! 2. *The exact Theorem 1 queries* — sufficiency (every j ∉ g^min, every k ≤ H − t, with and
//!    without a_t..a_{t+k-1}) and necessity (every i ∈ g^min, the smallest k) — in the
//!    corrected and the paper's form (E1), at the default horizon: the report of `theorem1`
//!    (the sweeps) equals the oracle entry by entry, and so does the moral-graph method at the
//!    full generated size (d ≤ 8, H = 4(d + 1)).
//! 3. *The crate's window covariance* (`WindowCovariance`, `WindowStart::Roots`, floating
//!    point) on generic real SEMs has the oracle's zero pattern on the same queries, with the
//!    tolerance stated at [`FLOAT_ZERO`].
//!
//! Coverage counters (asserted at the end): non-minimal latents present, r_t ∈ S_t, policy
//! edges, separated and connected answers of each family, paper-form violations.

use adacred_causal::graph::Unrolled;
use adacred_causal::population::{WindowCovariance, WindowStart};
use adacred_causal::{
    ActionConditioning, Method, Node, Theorem1Config, Theorem1Report, Var, default_horizon,
    g_min_mask, paper_form_theorem1, theorem1, theorem1_with,
};
use adacred_proofs_tests::coverage::Coverage;
use adacred_proofs_tests::exact::{FieldSem, WindowGraph};
use adacred_proofs_tests::strategies::{
    Actions, Feedback, MaskSpace, SemCase, Structure, config, masks, sems,
};
use proptest::prelude::*;
use proptest::test_runner::TestRunner;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

fn fail(e: impl std::fmt::Display) -> TestCaseError {
    TestCaseError::fail(e.to_string())
}

/// One d-separation question, answered by the field oracle, Bayes-ball (with its witness
/// checked) and the moral graph; returns "d-connected". Any disagreement fails the case.
fn answer(
    sem: &FieldSem,
    u: &Unrolled,
    x: Var,
    y: Var,
    z: &[Var],
    cov: &Coverage,
    family: (&'static str, &'static str),
) -> Result<bool, TestCaseError> {
    let connected = !sem.vanishes_vars(x, y, z);
    let bb = u.d_separated(&[x], &[y], z).map_err(fail)?;
    let moral = u
        .d_separated_with(Method::Moral, &[x], &[y], z)
        .map_err(fail)?;
    prop_assert_eq!(
        !bb.separated,
        connected,
        "Bayes-ball vs the field oracle: {} ⟂ {} | {:?}",
        x,
        y,
        z
    );
    prop_assert_eq!(
        !moral.separated,
        connected,
        "moral graph vs the field oracle: {} ⟂ {} | {:?}",
        x,
        y,
        z
    );
    if connected {
        // a d-connected answer must come with a witness: an active path by the definition
        let Some(w) = bb.witness else {
            return Err(fail(format!("{x} not ⟂ {y} | {z:?} without a witness")));
        };
        let g = sem.graph();
        g.is_active_path(&g.indices(&w), &g.indices(z))
            .map_err(|e| fail(format!("witness {}: {e}", u.format_path(&w))))?;
        prop_assert!(w[0] == x && *w.last().expect("non-empty") == y);
        cov.hit(family.1);
    } else {
        prop_assert!(bb.witness.is_none());
        cov.hit(family.0);
    }
    Ok(connected)
}

/// Checks a Theorem 1 report query by query against the oracle.
fn check_report(
    s: &Structure,
    rep: &Theorem1Report,
    sem: &FieldSem,
    u: &Unrolled,
    cov: &Coverage,
) -> Result<(), TestCaseError> {
    let gm = g_min_mask(s);
    let t = rep.t as i64;
    let kmax = rep.horizon - rep.t;
    let cond = &rep.conditioning;
    for j in (0..s.d()).filter(|&j| !gm[j]) {
        for k in 1..=kmax {
            let (x, y) = (Var::g(j, t), Var::r(t + k as i64));
            let variants: &[ActionConditioning] = if s.m() == 0 {
                &[ActionConditioning::None]
            } else {
                &[ActionConditioning::None, ActionConditioning::All]
            };
            for &v in variants {
                let mut given = cond.clone();
                if v == ActionConditioning::All {
                    for tt in t..t + k as i64 {
                        given.extend((0..s.m()).map(|l| Var::a(l, tt)));
                    }
                }
                let connected = answer(
                    sem,
                    u,
                    x,
                    y,
                    &given,
                    cov,
                    ("sufficiency separated", "sufficiency connected"),
                )?;
                let reported = rep
                    .sufficiency_violations
                    .iter()
                    .find(|e| e.latent == j && e.k == k && e.actions == v);
                prop_assert_eq!(
                    reported.is_some(),
                    connected,
                    "report vs oracle for g{}@{} vs r@{} ({:?})",
                    j,
                    t,
                    t + k as i64,
                    v
                );
                if let Some(e) = reported {
                    prop_assert_eq!(&e.given, &given);
                    let g = sem.graph();
                    g.is_active_path(&g.indices(&e.witness), &g.indices(&given))
                        .map_err(|err| fail(format!("{}: {err}", e.witness_text)))?;
                }
            }
        }
    }
    prop_assert_eq!(rep.necessity.len(), gm.iter().filter(|&&b| b).count());
    for c in &rep.necessity {
        let x = Var::g(c.latent, t);
        let given: Vec<Var> = cond.iter().copied().filter(|&v| v != x).collect();
        prop_assert_eq!(&c.given, &given);
        let mut smallest = None;
        for k in 1..=kmax {
            if answer(
                sem,
                u,
                x,
                Var::r(t + k as i64),
                &given,
                cov,
                ("necessity separated", "necessity connected"),
            )? {
                smallest = Some(k);
                break;
            }
        }
        prop_assert_eq!(c.k, smallest, "necessity of g{}", c.latent);
        prop_assert_eq!(c.witness.is_some(), smallest.is_some());
        if smallest.is_some_and(|k| k > 1) {
            cov.hit("necessity smallest k > 1");
        }
    }
    Ok(())
}

fn theorem1_against_the_field_oracle(space: MaskSpace, cases: u32, cov: &Coverage) {
    let strat = (masks(space), any::<u64>(), any::<u64>());
    let mut runner = TestRunner::new(config(cases));
    runner
        .run(&strat, |(s, wseed, qseed)| {
            cov.case();
            let h = default_horizon(&s);
            let sem = FieldSem::new(WindowGraph::new(&s, h, true), wseed);
            let u = Unrolled::new(&s, h).map_err(fail)?;
            let gm = g_min_mask(&s);
            cov.hit_if("non-minimal latent present", gm.iter().any(|&b| !b));
            cov.hit_if(
                "policy edges",
                (0..s.m()).any(|k| (0..s.d()).any(|j| s.policy(k, j))),
            );
            let rep = theorem1(&s, h).map_err(fail)?;
            cov.hit_if(
                "r_t in S_t",
                rep.conditioning.iter().any(|v| v.node == Node::Reward),
            );
            check_report(&s, &rep, &sem, &u, cov)?;
            let paper = paper_form_theorem1(&s, h).map_err(fail)?;
            cov.hit_if("paper form fails", !paper.sufficiency_holds());
            check_report(&s, &paper, &sem, &u, cov)?;
            // the E1 lemma's query: a non-minimal g_{j,t} against r_t given g^min_t
            let t = rep.t as i64;
            for j in (0..s.d()).filter(|&j| !gm[j]) {
                answer(
                    &sem,
                    &u,
                    Var::g(j, t),
                    Var::r(t),
                    &paper.conditioning,
                    cov,
                    ("lemma separated", "lemma connected"),
                )?;
            }
            // random queries over the whole window
            let vars: Vec<Var> = u.vars().collect();
            let mut rng = ChaCha8Rng::seed_from_u64(qseed);
            for _ in 0..8 {
                let x = vars[rng.random_range(0..vars.len())];
                let y = vars[rng.random_range(0..vars.len())];
                if x == y {
                    continue;
                }
                let nz = rng.random_range(0..=5usize);
                let mut z: Vec<Var> = Vec::new();
                for _ in 0..nz {
                    let c = vars[rng.random_range(0..vars.len())];
                    if c != x && c != y && !z.contains(&c) {
                        z.push(c);
                    }
                }
                answer(
                    &sem,
                    &u,
                    x,
                    y,
                    &z,
                    cov,
                    ("random separated", "random connected"),
                )?;
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn theorem1_reports_match_the_field_oracle_with_exogenous_actions() {
    let cov = Coverage::new("theorem 1 vs field oracle, exogenous");
    theorem1_against_the_field_oracle(MaskSpace::default(), 192, &cov);
    theorem1_against_the_field_oracle(MaskSpace::default().feedback(Feedback::IntoGMin), 128, &cov);
    // fractions of the cases: about half the rates of the default seed (160 cases: 92 with a
    // non-minimal latent, 107 with r_t ∈ S_t, 45 paper-form failures, 75/92 lemma answers)
    cov.require(&[
        ("non-minimal latent present", 0.3),
        ("r_t in S_t", 0.3),
        ("paper form fails", 0.12),
        ("sufficiency separated", 10.0),
        ("sufficiency connected", 1.0),
        ("necessity separated", 1.0),
        ("necessity connected", 2.0),
        ("necessity smallest k > 1", 1.0),
        ("lemma separated", 0.2),
        ("lemma connected", 0.25),
        ("random separated", 1.0),
        ("random connected", 2.0),
    ]);
}

#[test]
fn theorem1_reports_match_the_field_oracle_with_behavior_policies() {
    let cov = Coverage::new("theorem 1 vs field oracle, behavior policies");
    theorem1_against_the_field_oracle(MaskSpace::default().actions(Actions::ReadsGMin), 128, &cov);
    theorem1_against_the_field_oracle(MaskSpace::default().actions(Actions::ReadsAny), 128, &cov);
    // default seed, 128 cases: 82 with policy edges, 54 with r_t ∈ S_t
    cov.require(&[
        ("non-minimal latent present", 0.3),
        ("policy edges", 0.3),
        ("r_t in S_t", 0.2),
        ("paper form fails", 0.1),
        ("sufficiency separated", 10.0),
        ("sufficiency connected", 3.0),
        ("necessity separated", 1.0),
        ("necessity connected", 2.0),
        ("lemma separated", 0.2),
        ("lemma connected", 0.25),
        ("random separated", 1.0),
        ("random connected", 2.0),
    ]);
}

#[test]
fn theorem1_reports_at_twice_the_horizon_match_the_field_oracle() {
    // the horizon-invariance property (theorem1.rs) compares reports with each other; here the
    // long report itself is checked against the oracle, on the window 0..=2H at t = H/2
    let cov = Coverage::new("theorem 1 at 2H vs field oracle");
    let space = MaskSpace::default().d(1..=6).feedback(Feedback::IntoGMin);
    let strat = (masks(space), any::<u64>());
    let mut runner = TestRunner::new(config(48));
    runner
        .run(&strat, |(s, wseed)| {
            cov.case();
            let h = default_horizon(&s);
            let sem = FieldSem::new(WindowGraph::new(&s, 2 * h, true), wseed);
            let u = Unrolled::new(&s, 2 * h).map_err(fail)?;
            for cfg in [
                Theorem1Config::new(2 * h).at(h / 2),
                Theorem1Config::new(2 * h).at(h / 2).paper_form(),
            ] {
                let rep = theorem1_with(&s, &cfg).map_err(fail)?;
                cov.hit_if("violations", !rep.sufficiency_holds());
                check_report(&s, &rep, &sem, &u, &cov)?;
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    cov.require(&[
        ("violations", 0.2),
        ("sufficiency separated", 10.0),
        ("sufficiency connected", 1.0),
        ("necessity connected", 1.0),
    ]);
}

/// |ρ| at or below this counts as zero in floating point: 45 ε (ε = 2.2·10⁻¹⁶). The window
/// covariance is exact up to rounding (Cov(s_t) by the recursion S_t = A S_{t-1} Aᵀ + Q,
/// partial correlations from a Cholesky of a covariance with entries O(1) and a condition
/// number of order 10 here), so a true zero comes out at a few ε: the largest over the
/// default seed's 3090 separated answers is 4.0·10⁻¹⁶, and the property requires every one
/// to be below the bound. A d-connected partial correlation can be smaller than rounding when
/// its only open paths run through a collider's descendant many slices away (each slice
/// multiplies by a weight ≤ 0.3): such answers are counted ("connected below rounding") and
/// may be at most 1 in 200 of the connected ones (the default seed has 0 of 1910 below
/// 10⁻¹⁴; the smallest is 3.6·10⁻¹⁴, the next 8·10⁻⁹).
const FLOAT_ZERO: f64 = 1e-14;

#[test]
fn the_window_covariance_has_the_field_oracles_zero_pattern() {
    let cov = Coverage::new("window covariance vs field oracle");
    let space = MaskSpace::default().d(1..=4);
    let strat = (sems(space), any::<u64>(), any::<u64>());
    let mut runner = TestRunner::new(config(192));
    runner
        .run(&strat, |(c, wseed, qseed): (SemCase, u64, u64)| {
            cov.case();
            let h = default_horizon(&c.structure).min(12);
            let field = FieldSem::new(WindowGraph::new(&c.structure, h, false), wseed);
            let win = WindowCovariance::new(&c.sem, h, WindowStart::Roots).map_err(fail)?;
            let vars: Vec<Var> = win.variables().to_vec();
            let mut rng = ChaCha8Rng::seed_from_u64(qseed);
            let t = (h / 2) as i64;
            let gm = g_min_mask(&c.structure);
            let s_t: Vec<Var> = (0..c.sem.d())
                .filter(|&i| gm[i])
                .map(|i| Var::g(i, t))
                .chain(std::iter::once(Var::r(t)))
                .collect();
            let mut queries: Vec<(Var, Var, Vec<Var>)> = Vec::new();
            // Theorem 1 shaped queries: every latent at t against every later reward given S_t
            for i in 0..c.sem.d() {
                for k in 1..=(h as i64 - t) {
                    let z: Vec<Var> = s_t.iter().copied().filter(|&v| v != Var::g(i, t)).collect();
                    queries.push((Var::g(i, t), Var::r(t + k), z));
                }
            }
            for _ in 0..12 {
                let x = vars[rng.random_range(0..vars.len())];
                let y = vars[rng.random_range(0..vars.len())];
                if x == y {
                    continue;
                }
                let z: Vec<Var> = (0..rng.random_range(0..=4usize))
                    .map(|_| vars[rng.random_range(0..vars.len())])
                    .filter(|&v| v != x && v != y)
                    .collect::<std::collections::BTreeSet<Var>>()
                    .into_iter()
                    .collect();
                queries.push((x, y, z));
            }
            for (x, y, z) in &queries {
                let zero = field.vanishes_vars(*x, *y, z);
                let rho = win.partial_correlation(*x, *y, z).map_err(fail)?;
                if zero {
                    cov.hit("separated");
                    prop_assert!(
                        rho.abs() <= FLOAT_ZERO,
                        "{x} ⟂ {y} | {z:?} in the field oracle but ρ = {rho:e}"
                    );
                } else {
                    cov.hit("connected");
                    if rho.abs() <= FLOAT_ZERO {
                        cov.hit("connected below rounding");
                        println!("{x} not ⟂ {y} | {z:?} in the field oracle, ρ = {rho:e}");
                    }
                }
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    // default seed: 16 separated and 10 connected answers per case
    cov.require(&[("separated", 6.0), ("connected", 4.0)]);
    cov.at_most("connected below rounding", cov.get("connected") / 200);
}
