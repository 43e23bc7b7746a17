//! Lesson: the masked nonlinear world model (the paper's J_reg, §3.1) on the generator's
//! nonlinear additive latent MDP — does it recover the masks, and g^min?
//!
//! Each seed: d = 8 latents, m = 2 actions, per-edge tanh / sin / even functions, nonlinear
//! reward, 200 episodes × 101 rows = 20 000 transitions. The learned masks are read off the
//! gates (σ(ℓ) > 0.5) and compared with the truth; FullCI with Fisher-z runs on the same data as
//! the linear peer (it cannot see even effects: erratum E6).
//!
//! Run: `cargo run --release --example world_model_seeds -- --seeds 20`

use std::time::Instant;

use adacred::causal::FisherZ;
use adacred::causal::recover::{FullCiParams, compare_masks, full_ci};
use adacred::model::{WorldModelConfig, fit_masked_world_model};
use adacred::synthetic::{Generator, GeneratorConfig};
use clap::Parser;

#[derive(Parser)]
struct Args {
    /// Number of seeds (0..N).
    #[arg(long, default_value_t = 20)]
    seeds: u64,
}

/// The nonlinear additive variant of the embedded default, with d = 8.
fn config(seed: u64) -> anyhow::Result<GeneratorConfig> {
    let mut v = serde_json::to_value(GeneratorConfig::default())?;
    v["seed"] = seed.into();
    v["structure"]["d"] = 8.into();
    v["structure"]["n_distractors"] = 2.into();
    v["mechanism"]["kind"] = "nonlinear_additive".into();
    v["reward"]["family"] = "nonlinear".into();
    Ok(serde_json::from_value(v)?)
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    println!(
        "| seed | world model exact masks | world model g^min | seconds | FullCI Fisher-z exact | FullCI g^min |"
    );
    println!("|---|---|---|---|---|---|");
    let (mut wm_exact, mut wm_gmin, mut fz_exact, mut fz_gmin, mut secs_total) = (0, 0, 0, 0, 0.0);
    for seed in 0..args.seeds {
        let generator = Generator::new(&config(seed)?)?;
        let data = generator.generate()?.lagged()?;
        let truth = generator.masks();
        let t0 = Instant::now();
        let fit = fit_masked_world_model(
            &data,
            &WorldModelConfig {
                seed,
                ..WorldModelConfig::default()
            },
        )?;
        let secs = t0.elapsed().as_secs_f64();
        secs_total += secs;
        let wm = compare_masks(truth, &fit.to_masks(data.d(), data.m())?)?;
        let fz = compare_masks(
            truth,
            &full_ci(
                &FisherZ::new(&data)?,
                data.d(),
                data.m(),
                &FullCiParams::default(),
            )?
            .masks,
        )?;
        wm_exact += wm.exact as u32;
        wm_gmin += wm.g_min_exact as u32;
        fz_exact += fz.exact as u32;
        fz_gmin += fz.g_min_exact as u32;
        println!(
            "| {seed} | {} (SHD {}) | {} | {secs:.1} | {} (SHD {}) | {} |",
            wm.exact, wm.shd, wm.g_min_exact, fz.exact, fz.shd, fz.g_min_exact
        );
    }
    let n = args.seeds;
    println!(
        "\nworld model: exact masks {wm_exact}/{n}, exact g^min {wm_gmin}/{n}, mean {:.1} s per seed; \
         FullCI Fisher-z: exact masks {fz_exact}/{n}, exact g^min {fz_gmin}/{n}",
        secs_total / n as f64
    );
    Ok(())
}
