//! Lesson: the masked nonlinear world model (paper J_reg) recovers the causal masks of a
//! nonlinear additive latent MDP, and the g^min of the learned masks equals the true g^min.
//!
//! `cargo run --release -p adacred-model --example world_model_recovery -- --seeds 20`
//! (target: d = 8, 20k transitions, exact masks in ≥ 16/20 seeds, g^min in ≥ 18/20,
//! ≤ 60 s per seed on 2 cores).

use std::time::Instant;

use adacred_causal::{Node, g_min};
use adacred_model::toy::nonlinear_additive;
use adacred_model::{WorldModelConfig, fit_masked_world_model};
use clap::Parser;

#[derive(Parser, Debug)]
struct Args {
    /// Number of seeds (0..seeds).
    #[arg(long, default_value_t = 20)]
    seeds: u64,
    /// Latents.
    #[arg(long, default_value_t = 8)]
    d: usize,
    /// Action dimensions.
    #[arg(long, default_value_t = 2)]
    m: usize,
    /// Episodes (each 501 steps = 500 transitions).
    #[arg(long, default_value_t = 40)]
    episodes: usize,
    /// Optional world-model config JSON (fields of `WorldModelConfig`).
    #[arg(long)]
    config: Option<String>,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let base: WorldModelConfig = match &args.config {
        Some(s) => serde_json::from_str(s)?,
        None => WorldModelConfig::default(),
    };
    let (mut exact, mut gmin_exact, mut total_s) = (0, 0, 0.0);
    for seed in 0..args.seeds {
        let sim = nonlinear_additive(args.d, args.m, args.episodes, 501, seed)?;
        let (truth, data) = (sim.masks.clone(), sim.data.clone());
        let weakest = sim.edge_share.iter().cloned().fold(
            (adacred_causal::Var::r(0), adacred_causal::Var::r(0), 1.0),
            |a, b| {
                if b.2 < a.2 { b } else { a }
            },
        );
        let t0 = Instant::now();
        let fit = fit_masked_world_model(
            &data,
            &WorldModelConfig {
                seed,
                ..base.clone()
            },
        )?;
        let secs = t0.elapsed().as_secs_f64();
        total_s += secs;
        let learned = fit.to_masks(args.d, args.m)?;
        // r_{t-1} -> r_t is never a true edge here: count it as an error if selected
        let rr = fit
            .targets
            .iter()
            .zip(&fit.edges)
            .filter(|(t, _)| t.node == Node::Reward)
            .any(|(_, row)| {
                fit.inputs
                    .iter()
                    .zip(row)
                    .any(|(x, e)| *e && x.node == Node::Reward)
            });
        let mut learned_cmp = learned.clone();
        for i in 0..args.d {
            learned_cmp.set_g_to_o(i, truth.g_to_o(i))?;
        }
        let ok = learned_cmp == truth && !rr;
        let gm_ok = g_min(&learned) == g_min(&truth);
        exact += ok as usize;
        gmin_exact += gm_ok as usize;
        // edge-level errors for the report
        let (mut fp, mut fneg) = (0, 0);
        for (ti, t) in fit.targets.iter().enumerate() {
            for (xi, x) in fit.inputs.iter().enumerate() {
                let true_edge = match (t.node, x.node) {
                    (Node::Latent(i), Node::Latent(j)) => truth.g_to_g(i, j),
                    (Node::Latent(i), Node::Action(k)) => truth.a_to_g(i, k),
                    (Node::Latent(i), Node::Reward) => truth.r_to_g(i),
                    (Node::Reward, Node::Latent(j)) => truth.g_to_r(j),
                    (Node::Reward, Node::Action(k)) => truth.a_to_r(k),
                    _ => false,
                };
                match (true_edge, fit.edges[ti][xi]) {
                    (false, true) => {
                        fp += 1;
                        println!("   spurious {x} -> {t} score {:.3}", fit.scores[ti][xi]);
                    }
                    (true, false) => {
                        fneg += 1;
                        let share = sim
                            .edge_share
                            .iter()
                            .find(|e| e.0 == *x && e.1 == *t)
                            .map_or(f64::NAN, |e| e.2);
                        println!(
                            "   missed   {x} -> {t} score {:.3} signal share {share:.3}",
                            fit.scores[ti][xi]
                        );
                    }
                    _ => {}
                }
            }
        }
        let min_true = fit
            .targets
            .iter()
            .enumerate()
            .flat_map(|(ti, _)| fit.scores[ti].iter().copied().zip(fit.edges[ti].iter()))
            .filter(|(_, e)| **e)
            .map(|(s, _)| s)
            .fold(1.0, f64::min);
        println!(
            "seed {seed:2}: masks {} g^min {} (fp {fp}, fn {fneg}, edges {}, min kept score {min_true:.3}, weakest edge {}->{} share {:.3}) {secs:.1}s",
            if ok { "exact" } else { "WRONG" },
            if gm_ok { "exact" } else { "WRONG" },
            truth.n_edges(),
            weakest.0,
            weakest.1,
            weakest.2,
        );
    }
    println!(
        "exact masks {exact}/{} ; exact g^min {gmin_exact}/{} ; mean {:.1}s per seed",
        args.seeds,
        args.seeds,
        total_s / args.seeds as f64
    );
    Ok(())
}
