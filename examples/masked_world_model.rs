//! # Lesson 7 — the masked nonlinear world model (the paper's J_reg) on a nonlinear MDP
//!
//! **What it teaches.** The paper learns its masks by fitting a world model whose inputs pass
//! through binary gates with a sparsity penalty (J_reg, §3.1). Here every target Y ∈ {g_{i,t},
//! r_t} gets a small MLP whose inputs x_j ∈ L_{t-1} enter as z_ij · x_j; z_ij is a
//! binary-concrete gate on a learnable logit ℓ_ij, penalized by its expected count σ(ℓ_ij) (an L1
//! on 0/1 masks has no gradient). After training, σ(ℓ_ij) > 0.5 is an edge. On a nonlinear
//! additive MDP (each edge a tanh, sin or *even* function) the lesson compares the gates with the
//! truth edge by edge, next to FullCI with Fisher-z on the same data: the linear test misses
//! the even edges (erratum E6), the world model sees them.
//!
//! **A knob worth feeling.** The penalty λ_mask is a price per edge in units of standardized
//! MSE. A spurious input lowers the *training* MSE by overfitting, by an amount that shrinks as
//! the sample grows; so the right price depends on n. The crate's default 0.01 is tuned for
//! 20 000 transitions; with this lesson's 4 000, `--lambda-mask 0.01` keeps about eight
//! spurious gates open, 0.03 recovers the masks exactly, and 0.05 starts to close true ones.
//!
//! **Paper.** §3.1 (J_reg with L1-sparse masks; the masks c^{·→·} that define g^min); docs/THEORY.md
//! (E6), §6; the 20-seed study in docs/EXPERIMENTS.md (`examples/world_model_seeds.rs`, d = 8).
//!
//! **Run.** `cargo run --release --example masked_world_model [-- --seed 0 --lambda-mask 0.01]`
//! (about 3 s on 2 cores). The test runs the lesson at its defaults.

use std::time::Instant;

use adacred::causal::recover::{FullCiParams, compare_masks, full_ci};
use adacred::causal::{FisherZ, Masks, Var, g_min};
use adacred::model::{WorldModelConfig, fit_masked_world_model};
use adacred::synthetic::{EdgeFn, Generator, GeneratorConfig};
use clap::Parser;

#[derive(Parser)]
struct Args {
    /// First seed tried; the lesson uses the first seed from here whose graph has an even edge.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Optimizer steps of the world model.
    #[arg(long, default_value_t = 2000)]
    steps: usize,
    /// Episodes of 100 transitions.
    #[arg(long, default_value_t = 40)]
    episodes: usize,
    /// λ_mask, the penalty per expected edge (the crate's default 0.01 is tuned for 20 000
    /// transitions; this lesson has 4 000, see the module docs).
    #[arg(long, default_value_t = 0.03)]
    lambda_mask: f64,
    /// Hidden units per target MLP.
    #[arg(long, default_value_t = 16)]
    hidden: usize,
}

/// The knobs of the lesson (the CLI's, minus the seed).
#[derive(Clone, Copy)]
struct Settings {
    steps: usize,
    episodes: usize,
    lambda_mask: f64,
    hidden: usize,
}

impl Default for Settings {
    /// The CLI defaults.
    fn default() -> Self {
        Settings {
            steps: 2000,
            episodes: 40,
            lambda_mask: 0.03,
            hidden: 16,
        }
    }
}

/// A small nonlinear additive MDP: d = 4 latents (1 distractor), m = 1 action, nonlinear
/// reward, 40 episodes × 100 transitions.
fn config(seed: u64, episodes: usize) -> anyhow::Result<GeneratorConfig> {
    let mut v = serde_json::to_value(GeneratorConfig::default())?;
    v["seed"] = seed.into();
    v["structure"]["d"] = 4.into();
    v["structure"]["m"] = 1.into();
    v["structure"]["n_distractors"] = 1.into();
    v["mechanism"]["kind"] = "nonlinear_additive".into();
    v["reward"]["family"] = "nonlinear".into();
    v["episodes"]["n_episodes"] = episodes.into();
    Ok(serde_json::from_value(v)?)
}

/// One true (or learned) edge with what each method made of it.
struct EdgeRow {
    name: String,
    /// The mechanism of a true g → g / g → r edge (`None`: action edge, or not a true edge).
    function: Option<EdgeFn>,
    truth: bool,
    /// σ(ℓ) of the gate.
    score: f64,
    world_model: bool,
    fisher_z: bool,
}

/// What the lesson computed.
struct Summary {
    seed: u64,
    n: usize,
    rows: Vec<EdgeRow>,
    world_model_shd: usize,
    world_model_g_min: Vec<usize>,
    fisher_z_shd: usize,
    g_min: Vec<usize>,
    seconds: f64,
}

/// Every lagged candidate edge of d latents and m actions: (name, target row, input column,
/// truth, function), with the fit's target/input order g_0..g_{d-1}, r and g, a, r.
fn candidate_edges(
    truth: &Masks,
    generator: &Generator,
) -> Vec<(String, Var, Var, bool, Option<EdgeFn>)> {
    let (d, m) = (truth.d(), truth.m());
    let w = generator.weights();
    let mut out = Vec::new();
    for i in 0..=d {
        let child = if i < d { Var::g(i, 0) } else { Var::r(0) };
        let cname = if i < d { format!("g{i}") } else { "r".into() };
        for j in 0..d {
            let (t, f) = if i < d {
                let t = truth.g_to_g(i, j);
                (t, w.g_to_g_fn.as_ref().map(|f| f[i][j]).filter(|_| t))
            } else {
                let t = truth.g_to_r(j);
                (t, w.g_to_r_fn.as_ref().map(|f| f[j]).filter(|_| t))
            };
            out.push((format!("g{j}→{cname}"), child, Var::g(j, -1), t, f));
        }
        for k in 0..m {
            let t = if i < d {
                truth.a_to_g(i, k)
            } else {
                truth.a_to_r(k)
            };
            out.push((format!("a{k}→{cname}"), child, Var::a(k, -1), t, None));
        }
        if i < d {
            out.push((
                format!("r→{cname}"),
                child,
                Var::r(-1),
                truth.r_to_g(i),
                None,
            ));
        }
    }
    out
}

/// Whether `parent → child` (lagged view: parent at -1, child at 0) is an edge of `m`.
fn edge_in(m: &Masks, child: Var, parent: Var) -> bool {
    use adacred::causal::Node::{Action, Latent, Reward};
    match (child.node, parent.node) {
        (Latent(i), Latent(j)) => m.g_to_g(i, j),
        (Latent(i), Action(k)) => m.a_to_g(i, k),
        (Latent(i), Reward) => m.r_to_g(i),
        (Reward, Latent(j)) => m.g_to_r(j),
        (Reward, Action(k)) => m.a_to_r(k),
        _ => false,
    }
}

fn has_even_edge(generator: &Generator) -> bool {
    let w = generator.weights();
    let m = generator.masks();
    let d = m.d();
    (0..d).any(|i| {
        (0..d).any(|j| {
            i != j
                && m.g_to_g(i, j)
                && w.g_to_g_fn
                    .as_ref()
                    .is_some_and(|f| f[i][j] == EdgeFn::Even)
        }) || (m.g_to_r(i) && w.g_to_r_fn.as_ref().is_some_and(|f| f[i] == EdgeFn::Even))
    })
}

fn lesson(first_seed: u64, set: Settings) -> anyhow::Result<Summary> {
    // Pick the first seed whose graph has an even (non-self-loop) edge: that is where the two
    // methods must differ. The search is deterministic, so the lesson is too.
    let (seed, generator) = (first_seed..first_seed + 100)
        .find_map(|s| {
            let g = Generator::new(&config(s, set.episodes).ok()?).ok()?;
            has_even_edge(&g).then_some((s, g))
        })
        .ok_or_else(|| anyhow::anyhow!("no seed with an even edge in 100 tries"))?;
    let truth = generator.masks();
    let data = generator.generate()?.lagged()?;

    // The world model. Smaller than the defaults (hidden 32, 2000 steps) because the problem
    // is: 4 targets × 6 inputs. `pretrain_fraction` trains the MLPs with random input dropout
    // before the gates compete, so a parent is not displaced early by a correlated proxy.
    let wm_config = WorldModelConfig {
        hidden: set.hidden,
        steps: set.steps,
        lambda_mask: set.lambda_mask,
        batch_size: 512,
        seed,
        ..WorldModelConfig::default()
    };
    let t0 = Instant::now();
    let fit = fit_masked_world_model(&data, &wm_config)?;
    let seconds = t0.elapsed().as_secs_f64();
    let wm_masks = fit.to_masks(data.d(), data.m())?;

    // The linear peer on the same data.
    let fz = full_ci(
        &FisherZ::new(&data)?,
        data.d(),
        data.m(),
        &FullCiParams::default(),
    )?;

    let mut rows = Vec::new();
    for (name, child, parent, t, f) in candidate_edges(truth, &generator) {
        let i = fit.targets.iter().position(|v| *v == child);
        let j = fit.inputs.iter().position(|v| *v == parent);
        let (Some(i), Some(j)) = (i, j) else { continue };
        rows.push(EdgeRow {
            name,
            function: f,
            truth: t,
            score: fit.scores[i][j],
            world_model: fit.edges[i][j],
            fisher_z: edge_in(&fz.masks, child, parent),
        });
    }
    Ok(Summary {
        seed,
        n: data.n(),
        rows,
        world_model_shd: compare_masks(truth, &wm_masks)?.shd,
        world_model_g_min: g_min(&wm_masks),
        fisher_z_shd: compare_masks(truth, &fz.masks)?.shd,
        g_min: g_min(truth),
        seconds,
    })
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let set = Settings {
        steps: args.steps,
        episodes: args.episodes,
        lambda_mask: args.lambda_mask,
        hidden: args.hidden,
    };
    let s = lesson(args.seed, set)?;
    println!(
        "nonlinear additive MDP, seed {}: d = 4, m = 1, {} transitions; world model trained in {:.1} s",
        s.seed, s.n, s.seconds
    );
    println!("\n| edge | true | mechanism | gate σ(ℓ) | world model | FullCI Fisher-z |");
    println!("|---|---|---|---|---|---|");
    let mark = |b: bool| if b { "✓" } else { "·" };
    for r in &s.rows {
        // print the true edges and every mistake; skip the correct non-edges
        if r.truth || r.world_model || r.fisher_z {
            println!(
                "| {} | {} | {} | {:.3} | {} | {} |",
                r.name,
                mark(r.truth),
                r.function
                    .map_or("—".to_string(), |f| format!("{f:?}").to_lowercase()),
                r.score,
                mark(r.world_model),
                mark(r.fisher_z)
            );
        }
    }
    let max_off = s
        .rows
        .iter()
        .filter(|r| !r.truth)
        .map(|r| r.score)
        .fold(0.0, f64::max);
    println!("\nlargest gate on a non-edge: {max_off:.3} (threshold 0.5)");
    println!(
        "SHD: world model {}, Fisher-z {}; g^min true {:?}, from the world model {:?}",
        s.world_model_shd, s.fisher_z_shd, s.g_min, s.world_model_g_min
    );
    println!(
        "Fisher-z misses edges whose mechanism is even (x²/(1+|x|)) when the parent is symmetric:\n\
         their linear projection is ~0. λ_mask = {} for {} transitions (try 0.01 and 0.05).",
        set.lambda_mask, s.n
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lesson at its defaults (a few seconds in release). Asserted: the seed search found
    /// an even edge; Fisher-z misses at least one even edge (zero linear projection, E6); the
    /// world model finds every even edge Fisher-z missed, recovers every mask exactly at this
    /// seed, and so recovers g^min.
    #[test]
    fn world_model_sees_the_even_edges_fisher_z_misses() {
        let s = lesson(0, Settings::default()).unwrap();
        let even: Vec<&EdgeRow> = s
            .rows
            .iter()
            .filter(|r| r.function == Some(EdgeFn::Even))
            .collect();
        assert!(!even.is_empty());
        let missed_by_fz: Vec<&&EdgeRow> = even.iter().filter(|r| !r.fisher_z).collect();
        assert!(!missed_by_fz.is_empty(), "Fisher-z found every even edge");
        for r in missed_by_fz {
            assert!(r.world_model, "{} (σ = {:.3})", r.name, r.score);
        }
        assert!(s.fisher_z_shd > 0);
        assert_eq!(s.world_model_shd, 0);
        assert_eq!(s.world_model_g_min, s.g_min);
        // the gates are decisive, not borderline: every gate at least 0.3 from the threshold
        assert!(
            s.rows.iter().all(|r| (r.score - 0.5).abs() > 0.3),
            "a borderline gate"
        );
    }
}
