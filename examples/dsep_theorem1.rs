//! # Lesson 2 — d-separation, Theorem 1, and erratum E1 (reward feedback)
//!
//! **What it teaches.**
//! 1. The three local patterns of d-separation (Pearl 1988): a chain and a fork are blocked by
//!    conditioning on their middle node, a collider is *opened* by it. Each query is answered by
//!    the three independent implementations of the crate (Bayes ball, moralization, brute-force
//!    path enumeration), which must agree.
//! 2. Theorem 1 as a graph statement on the DBN unrolled over time: every latent outside g^min is
//!    d-separated from future reward given the sufficient set; every latent in g^min is not.
//! 3. Erratum E1: the paper conditions on g^min_t alone. With a reward → state edge into g^min
//!    that fails, and the crate finds the *witness*, an active path, which we check against the
//!    definition node by node. The corrected set S_t = g^min_t ∪ {r_t} blocks it.
//!
//! **Paper.** §3.1 Theorem 1 and App. B.1 (display "g_{i,t} ⟂ r_{t+k} | g^min_t, R_{t+1} for all
//! k > 0"); docs/THEORY.md (corrected Theorem 1, E1); docs/THEORY.md (E1 entry).
//!
//! **Run.** `cargo run --release --example dsep_theorem1` (milliseconds; no data, pure graphs).
//! `adacred truth --masks FILE` and `adacred dsep` answer the same questions for any masks file.

use adacred::causal::dsep::{Method, d_separated_with};
use adacred::causal::graph::{Dag, Unrolled};
use adacred::causal::{
    Masks, Theorem1Config, Var, default_horizon, g_min, sufficient_set, theorem1_with,
};

/// One d-separation query answered by all three implementations.
struct Query {
    label: String,
    separated: bool,
    /// The three methods (Bayes ball, moral graph, path enumeration) gave the same answer.
    methods_agree: bool,
}

/// What the lesson computed.
struct Summary {
    /// The six chain / fork / collider queries (without and with the middle node).
    patterns: Vec<Query>,
    /// g^min and whether S_t contains r_t, on the E1 structure.
    g_min: Vec<usize>,
    s_t_has_reward: bool,
    /// Paper form on E1: holds?, and the first violation's witness (absolute times).
    paper_holds: bool,
    witness: Vec<Var>,
    witness_text: String,
    /// The witness passed the independent active-path check (Pearl's definition).
    witness_checked: bool,
    /// The same query with r_t added to the conditioning set: separated?
    repaired: bool,
    /// Corrected Theorem 1 (sufficiency and necessity) holds on E1.
    corrected_holds: bool,
    /// Every method agrees on the witness query and on the repaired query.
    methods_agree_on_e1: bool,
    /// Without the r → g0 edge the paper's form holds (the erratum needs reward feedback).
    paper_holds_without_feedback: bool,
}

/// Answers X ⟂ Y | Z with every implementation; the reported answer is Bayes ball's.
fn ask<G: adacred::causal::dsep::DsepGraph>(
    g: &G,
    label: &str,
    x: &[G::Node],
    y: &[G::Node],
    z: &[G::Node],
) -> anyhow::Result<Query> {
    let answers: Vec<bool> = Method::ALL
        .iter()
        .map(|&m| d_separated_with(g, m, x, y, z).map(|r| r.separated))
        .collect::<Result<_, _>>()?;
    Ok(Query {
        label: label.to_string(),
        separated: answers[0],
        methods_agree: answers.iter().all(|&a| a == answers[0]),
    })
}

/// The minimal E1 structure of docs/THEORY.md: d = 2, no actions; g0 → r, r → g0 (reward feedback
/// into g^min) and g0 → g1 (g1 is a non-minimal latent: it never reaches r).
fn e1_masks(feedback: bool) -> anyhow::Result<Masks> {
    let mut m = Masks::empty(2, 0)?;
    m.set_g_to_r(0, true)?;
    m.set_g_to_g(1, 0, true)?; // row = child g1, column = parent g0
    m.set_r_to_g(0, feedback)?;
    for i in 0..2 {
        m.set_g_to_o(i, true)?;
    }
    Ok(m)
}

fn lesson() -> anyhow::Result<Summary> {
    // --- Part 1: the three patterns on three-node DAGs (nodes 0, 1, 2; edges parent → child).
    let chain = Dag::new(3, &[(0, 1), (1, 2)])?; // 0 → 1 → 2
    let fork = Dag::new(3, &[(1, 0), (1, 2)])?; // 0 ← 1 → 2
    let collider = Dag::new(3, &[(0, 1), (2, 1)])?; // 0 → 1 ← 2
    let mut patterns = Vec::new();
    for (name, g) in [("chain", &chain), ("fork", &fork), ("collider", &collider)] {
        patterns.push(ask(
            g,
            &format!("{name:<8} 0 ⟂ 2 | {{}} "),
            &[0],
            &[2],
            &[],
        )?);
        patterns.push(ask(
            g,
            &format!("{name:<8} 0 ⟂ 2 | {{1}}"),
            &[0],
            &[2],
            &[1],
        )?);
    }

    // --- Part 2: Theorem 1 on the E1 structure, unrolled over slices 0..=H.
    let masks = e1_masks(true)?;
    let h = default_horizon(&masks);
    let gm = g_min(&masks);
    let s = sufficient_set(&masks);

    // The paper's form: condition on g^min_t only. The check queries, for every j ∉ g^min and
    // k = 1..=H-t, g_{j,t} ⟂ r_{t+k} | g^min_t, and returns an active path for each failure.
    let paper = theorem1_with(&masks, &Theorem1Config::new(h).paper_form())?;
    let v = paper
        .sufficiency_violations
        .first()
        .ok_or_else(|| anyhow::anyhow!("the paper form should fail on E1"))?;
    let u = Unrolled::new(&masks, h)?;
    // Re-check the witness against the definition, independently of the search that found it:
    // every collider on it must be in Z (or have a descendant in Z), every other node outside Z.
    let witness_checked = u.check_active_path(&v.witness, &v.given).is_ok();

    // The repair: add r_t (the corrected S_t). On the witness r_t is a *non-collider*
    // (g0_{t-1} → r_t → g0_{t+1}), so conditioning on it blocks the path.
    let t = paper.t as i64;
    let mut repaired_given = v.given.clone();
    repaired_given.push(Var::r(t));
    let q_open = ask(&u, "witness query", &[v.x], &[v.y], &v.given)?;
    let q_fixed = ask(&u, "repaired query", &[v.x], &[v.y], &repaired_given)?;

    // The corrected theorem, both directions, on the same graph.
    let corrected = theorem1_with(&masks, &Theorem1Config::new(h))?;

    // --- Part 3: without reward feedback the paper's form is fine.
    let plain = e1_masks(false)?;
    let plain_paper = theorem1_with(
        &plain,
        &Theorem1Config::new(default_horizon(&plain)).paper_form(),
    )?;

    Ok(Summary {
        patterns,
        g_min: gm,
        s_t_has_reward: s.reward,
        paper_holds: paper.holds(),
        witness: v.witness.clone(),
        witness_text: v.witness_text.clone(),
        witness_checked,
        repaired: q_fixed.separated,
        corrected_holds: corrected.holds(),
        methods_agree_on_e1: q_open.methods_agree && q_fixed.methods_agree && !q_open.separated,
        paper_holds_without_feedback: plain_paper.holds(),
    })
}

fn main() -> anyhow::Result<()> {
    let s = lesson()?;
    println!("== Part 1: chain, fork, collider (three implementations each) ==");
    for q in &s.patterns {
        println!(
            "  {}: {:<10} (methods agree: {})",
            q.label,
            if q.separated {
                "separated"
            } else {
                "connected"
            },
            q.methods_agree
        );
    }
    println!("  → conditioning on the middle node blocks a chain and a fork but opens a collider.");

    println!("\n== Part 2: Theorem 1 on the E1 structure (g0 → r, r → g0, g0 → g1) ==");
    println!(
        "  g^min = {:?} (latents with a directed path to r); S_t = g^min_t{}",
        s.g_min,
        if s.s_t_has_reward { " ∪ {r_t}" } else { "" }
    );
    println!(
        "  paper form (given g^min_t only): {}",
        if s.paper_holds { "holds" } else { "FAILS" }
    );
    println!(
        "  witness (an active path, {} edges): {}",
        s.witness.len() - 1,
        s.witness_text
    );
    println!(
        "  checked against Pearl's definition: {}",
        if s.witness_checked { "yes" } else { "NO" }
    );
    println!(
        "  why it is open: g0 at t-1 is a fork (not conditioned on), r_t is a chain node outside\n  \
         the conditioning set, g0 at t+1 is a chain node outside it; no collider on the path."
    );
    println!(
        "  the same query given g^min_t ∪ {{r_t}}: {}",
        if s.repaired {
            "separated — r_t blocks the chain"
        } else {
            "still connected"
        }
    );
    println!(
        "  corrected Theorem 1 (S_t, sufficiency and necessity): {}",
        if s.corrected_holds { "holds" } else { "FAILS" }
    );
    println!(
        "  three implementations agree on both queries: {}",
        s.methods_agree_on_e1
    );
    println!("\n== Part 3: the same structure without r → g0 ==");
    println!(
        "  paper form: {} — the erratum needs reward feedback into g^min",
        if s.paper_holds_without_feedback {
            "holds"
        } else {
            "fails"
        }
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_e1_witness_and_repair() {
        let s = lesson().unwrap();
        // chain and fork: connected, then separated; collider: separated, then connected
        let sep: Vec<bool> = s.patterns.iter().map(|q| q.separated).collect();
        assert_eq!(sep, [false, true, false, true, true, false]);
        assert!(s.patterns.iter().all(|q| q.methods_agree));
        // E1: g^min = {g0}, S_t needs r_t
        assert_eq!(s.g_min, vec![0]);
        assert!(s.s_t_has_reward);
        assert!(!s.paper_holds);
        // docs/THEORY.md's path g1_t ← g0_{t-1} → r_t → g0_{t+1} → r_{t+2}
        let t = s.witness[0].time;
        assert_eq!(
            s.witness,
            vec![
                Var::g(1, t),
                Var::g(0, t - 1),
                Var::r(t),
                Var::g(0, t + 1),
                Var::r(t + 2)
            ]
        );
        assert!(s.witness_text.contains('←') && s.witness_text.contains('→'));
        assert!(s.witness_checked && s.repaired && s.corrected_holds);
        assert!(s.methods_agree_on_e1);
        assert!(s.paper_holds_without_feedback);
    }
}
