//! # Lesson 5 — three "relevant" sets: compact ⊋ g^min ⊋ what the optimal policy reads (E5, E3)
//!
//! **What it teaches.** Three different questions have three different answers:
//! - *compact set* (paper §3.1, from AdaRL): latents that are rendered, reward parents, or parents
//!   of another latent. A purely structural, one-step notion.
//! - *g^min*: latents with a directed path to the reward — exactly what is needed to **predict**
//!   future reward (corrected Theorem 1). A latent feeding only non-reward latents is compact
//!   but not in g^min (erratum E5).
//! - *what the optimal policy reads*: on a linear-quadratic problem the optimal action is
//!   a = −K g, and the latents it reads are the nonzero columns of the LQR gain K. An
//!   autonomous reward latent (no action can influence it, and its cost is additive) predicts
//!   reward, so it is in g^min, yet K ignores it (erratum E3): g^min is minimal for prediction,
//!   not for control.
//!
//! **Paper.** §3.1 "Causal Graph Pruning" (compact g^c_t) and Theorem 1 ("only these latent state
//! components are necessary to maximize the expected future rewards"), App. B.1 "Minimality and
//! Sufficiency"; docs/THEORY.md E3, E5; docs/THEORY.md.
//!
//! **Run.** `cargo run --release --example minimal_vs_compact` (milliseconds).

use adacred::causal::{Masks, Theorem1Config, compact_set, default_horizon, g_min, theorem1_with};
use adacred::synthetic::lq::{E3_DISCOUNT, autonomous, e3_model, gain_support};
use adacred::synthetic::{Generator, GeneratorConfig};

/// The lesson's structure: d = 4 latents, m = 1 action.
///
/// ```text
/// g0: self-loop, a0 → g0, g0 → r     (reward latent the action can steer)
/// g1: self-loop, g1 → r               (autonomous reward latent)
/// g2: g2 → g3                         (feeds a non-reward latent: compact, not minimal)
/// g3: nothing                         (irrelevant)
/// a0 → r; rendered (c_go = 1): g0, g1 only
/// ```
/// With `coupled`, g1 also feeds g0 (g1 → g0), so steering g0 needs to know g1.
fn masks(coupled: bool) -> anyhow::Result<Masks> {
    let mut m = Masks::empty(4, 1)?;
    m.set_g_to_g(0, 0, true)?;
    m.set_a_to_g(0, 0, true)?;
    m.set_g_to_r(0, true)?;
    m.set_g_to_g(1, 1, true)?;
    m.set_g_to_r(1, true)?;
    m.set_g_to_g(3, 2, true)?; // row = child g3, column = parent g2
    m.set_a_to_r(0, true)?;
    for (i, rendered) in [(0, true), (1, true), (2, false), (3, false)] {
        m.set_g_to_o(i, rendered)?;
    }
    m.set_g_to_g(0, 1, coupled)?; // g1 → g0
    Ok(m)
}

/// What the lesson computed.
struct Summary {
    compact: Vec<usize>,
    g_min: Vec<usize>,
    /// Latents with nonzero LQR gain columns, and the gain row (m = 1).
    lqr_reads: Vec<usize>,
    gain: Vec<f64>,
    autonomous: Vec<bool>,
    /// Corrected Theorem 1 holds (so g2, g3 are d-separated from all future reward given S_t,
    /// and g0, g1 each reach some r_{t+k}).
    theorem1_holds: bool,
    /// The necessity witness of g1: it predicts reward.
    g1_witness: String,
    /// The LQR support when g1 → g0 is added.
    coupled_reads: Vec<usize>,
    /// The embedded default MDP (every latent rendered): |compact|, |g^min|, d.
    default_sizes: (usize, usize, usize),
}

fn lesson() -> anyhow::Result<Summary> {
    let m = masks(false)?;
    let compact = compact_set(&m);
    let gm = g_min(&m);

    // The sets' meaning as d-separation facts: Theorem 1 on the unrolled DBN checks that every
    // latent outside g^min is d-separated from r_{t+1..H} given S_t, and gives for every g^min
    // latent an active path to some r_{t+k} given the rest of S_t.
    let h = default_horizon(&m);
    let t1 = theorem1_with(&m, &Theorem1Config::new(h))?;
    let g1_witness = t1
        .necessity
        .iter()
        .find(|c| c.latent == 1)
        .and_then(|c| c.witness_text.clone())
        .unwrap_or_default();

    // The optimal policy. `e3_model` builds the LQ problem of the structure: A = W_gg (0.5 on
    // self-loops, 0.4 elsewhere), B = W_ag (1), stage cost gᵀ diag(c_gr) g + aᵀa, discount 0.95;
    // the discounted Riccati equation gives K. g1's cost is additive and no action reaches it,
    // so whatever the agent does, g1 contributes the same expected cost: K ignores it.
    let k = e3_model(&m)?.gain(E3_DISCOUNT)?;
    let lqr_reads = gain_support(&k);
    let gain: Vec<f64> = k.row(0).iter().copied().collect();

    // Couple g1 into g0: now g1 tells the agent where g0 is heading, and K reads it.
    let kc = e3_model(&masks(true)?)?.gain(E3_DISCOUNT)?;

    // The embedded default renders every latent, so its compact set is everything: "compact"
    // is informative only when c_go is sparse.
    let def = Generator::new(&GeneratorConfig::default())?;
    let dm = def.masks();
    Ok(Summary {
        autonomous: autonomous(&m),
        compact,
        g_min: gm,
        lqr_reads,
        gain,
        theorem1_holds: t1.holds(),
        g1_witness,
        coupled_reads: gain_support(&kc),
        default_sizes: (compact_set(dm).len(), g_min(dm).len(), dm.d()),
    })
}

fn set(v: &[usize]) -> String {
    let s: Vec<String> = v.iter().map(|i| format!("g{i}")).collect();
    format!("{{{}}}", s.join(", "))
}

fn main() -> anyhow::Result<()> {
    let s = lesson()?;
    println!("structure: g0 ↺, a0 → g0, g0 → r | g1 ↺, g1 → r | g2 → g3 | a0 → r; rendered g0, g1");
    println!(
        "  compact set (rendered, reward parent, or parent of another latent) = {}",
        set(&s.compact)
    );
    println!(
        "  g^min (directed path to r: predicts reward)                       = {}",
        set(&s.g_min)
    );
    println!(
        "  read by the optimal LQR policy a = −K g                           = {}",
        set(&s.lqr_reads)
    );
    println!(
        "  K = [{}]",
        s.gain
            .iter()
            .map(|x| format!("{x:+.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let auto: Vec<usize> = (0..s.autonomous.len())
        .filter(|&i| s.autonomous[i])
        .collect();
    println!(
        "  autonomous latents (no action reaches their component): {}",
        set(&auto)
    );
    println!(
        "\nTheorem 1 (corrected) on this graph: {} — g2 and g3 are d-separated from every future\n\
         reward given S_t; g1 is needed to predict it: {}",
        if s.theorem1_holds { "holds" } else { "FAILS" },
        s.g1_witness
    );
    println!(
        "E5: g2 is compact (it feeds g3) but not in g^min. E3: g1 is in g^min but the optimal\n\
         policy does not read it. Adding g1 → g0 makes the policy read {}.",
        set(&s.coupled_reads)
    );
    let (c, g, d) = s.default_sizes;
    println!("\nembedded default MDP (all {d} latents rendered): |compact| = {c}, |g^min| = {g}");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strictly_nested_sets_and_the_coupled_variant() {
        let s = lesson().unwrap();
        assert_eq!(s.compact, vec![0, 1, 2]);
        assert_eq!(s.g_min, vec![0, 1]);
        assert_eq!(s.lqr_reads, vec![0]);
        // the unread column is exactly 0 (no action reaches g1: the Riccati solution decouples)
        assert_eq!(s.gain[1], 0.0);
        assert!(s.gain[0] > 0.0);
        assert_eq!(s.autonomous, vec![false, true, true, true]);
        assert!(s.theorem1_holds);
        assert!(s.g1_witness.starts_with("g1@") && s.g1_witness.contains("r@"));
        assert_eq!(s.coupled_reads, vec![0, 1]);
        // default: compact = everything (all rendered), g^min = 7 of 10
        assert_eq!(s.default_sizes, (10, 7, 10));
    }
}
