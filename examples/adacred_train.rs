//! Lesson: train a tiny AdaCred transformer on a patch-observation mixture dataset (random /
//! medium / expert-LQR episodes), score it by rollouts and read its spatial credit against g^min.
//!
//! `cargo run --release --example adacred_train` (well under a minute on 2 cores). The model and
//! training are deliberately tiny, so the credit here is a demonstration of the pipeline, not
//! a result; docs/EXPERIMENTS.md holds the measured ablations.

use adacred_causal::g_min;
use adacred_model::{
    RolloutConfig, RunConfig, TrajectoryData, auroc, credit_analysis, evaluate_run, load_run,
    patch_latents, train,
};
use adacred_synthetic::{
    Generator, GeneratorConfig, ObservationSpec, PolicySpec, RewardFamily, StructureSource,
    StructureSpec,
};

fn main() -> anyhow::Result<()> {
    // 1. A linear-quadratic latent MDP: 6 latents, 2 of them distractors (no path to reward),
    //    rendered as one 4-dim patch each plus 2 pure-noise patches.
    let mut g = GeneratorConfig {
        seed: 3,
        structure: StructureSource::Sampled(StructureSpec {
            d: 6,
            m: 2,
            n_distractors: 2,
            density_ar: 1.0,
            density_ag: 0.5,
            ..Default::default()
        }),
        policy: PolicySpec::Mixture {
            random: 0.3,
            medium: 0.3,
            expert: 0.4,
            random_scale: 1.0,
            noise_scale: 0.1,
            medium_gain: 0.5,
        },
        observation: ObservationSpec::Patches {
            patch_dim: 4,
            noise_scale: 0.1,
            distractor_patches: 2,
        },
        ..Default::default()
    };
    g.reward.family = RewardFamily::Quadratic;
    g.episodes.n_episodes = 60;
    g.episodes.horizon = 40;
    let ds = Generator::new(&g)?.generate()?;
    let gmin = g_min(ds.masks().expect("generated data carries its truth"));
    let latents = patch_latents(&ds)?;
    let data = TrajectoryData::from_dataset(&ds)?;
    let (train_data, held) = data.split(0.8, 0)?;

    // 2. A tiny model: stage 1 (action loss) then stage 2 (crediting, 75% S / 75% T).
    let mut rc = RunConfig::default();
    rc.model.spatial_dim = 32;
    rc.model.temporal_dim = 32;
    rc.model.layers = 1;
    rc.model.context_len = 5;
    rc.train.stage1_steps = 120;
    rc.train.stage2_steps = 120;
    rc.train.batch_size = 32;
    rc.train.progress = false;
    rc.train.checkpoint_every = 0;
    let out = std::env::temp_dir().join("adacred_train_example");
    let _ = std::fs::remove_dir_all(&out);
    let summary = train(&rc, &train_data, &out)?;
    println!(
        "trained {} steps in {:.1} s: action loss {:.3}, keep S {:.2} / T {:.2}",
        summary.steps,
        summary.seconds,
        summary.final_action_loss,
        summary.spatial_keep,
        summary.temporal_keep
    );

    // 3. Rollouts in the simulator, conditioned on the expert return.
    let run = load_run(&out)?;
    let ev = evaluate_run(
        &run,
        &g,
        &RolloutConfig {
            episodes: 8,
            ..Default::default()
        },
    )?;
    println!(
        "normalized score {:.1} ± {:.1} (random {:.1}, expert {:.1})",
        ev.mean_score, ev.std_score, ev.random_return, ev.expert_return
    );

    // 4. Credit vs g^min on the held-out episodes.
    let cr = credit_analysis(&run, &held, 1, 64)?;
    println!("patch  latent      in g^min  keep rate  keep prob");
    for (j, l) in latents.iter().enumerate() {
        let (name, inmin) = match l {
            Some(i) => (format!("g{i}"), if gmin.contains(i) { "yes" } else { "no" }),
            None => ("distractor".into(), "no"),
        };
        println!(
            "{j:>5}  {name:<11} {inmin:<9} {:>9.3}  {:>9.3}",
            cr.spatial_keep_rate[j], cr.spatial_keep_prob[j]
        );
    }
    let (s, lab): (Vec<f64>, Vec<bool>) = cr
        .spatial_keep_prob
        .iter()
        .zip(&latents)
        .filter_map(|(s, l)| l.map(|i| (*s, gmin.contains(&i))))
        .unzip();
    match auroc(&s, &lab) {
        Some(a) => println!("AUROC (keep prob, g^min vs other latents) = {a:.3}"),
        None => println!("AUROC undefined (one class empty)"),
    }
    Ok(())
}
