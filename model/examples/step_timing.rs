//! Lesson / measurement aid: wall-clock and CPU time of one AdaCred training step and of
//! inference with 100% vs 50% spatial tokens (also as alternating pairs, `inference_paired`),
//! at the benchmark shapes (batch 64, K = 10, 12 spatial tokens, D = 64, 2 + 2 layers). CPU time (from /proc/self/stat) is robust to a
//! loaded machine; compare it with `scripts/torch_reference.py --cpu-time` at 1 thread.
//!
//! `RAYON_NUM_THREADS=1 cargo run --release -p adacred-model --example step_timing -- --iters 10`

use std::time::Instant;

use adacred_model::candle_core::Device;
use adacred_model::toy::toy_trajectories;
use adacred_model::{AdamW, AdamWConfig, CreditMode, DataShape, Model, ModelConfig, losses};
use clap::Parser;
use rand::SeedableRng;

/// mimalloc, as the `adacred` CLI runs (an example binary chooses its allocator; no library
/// does), with freed pages kept (`adacred_kernels::alloc::keep_freed_pages`, first in `main`).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser, Debug)]
struct Args {
    /// Timed iterations per case.
    #[arg(long, default_value_t = 10)]
    iters: usize,
    /// Seed of the toy data and the model.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Also split the stage-2 step into forward + losses, backward and optimizer (wall).
    #[arg(long)]
    breakdown: bool,
    /// Time only the cases whose name contains this (e.g. `stage2`, `inference`), for perf.
    #[arg(long)]
    only: Option<String>,
}

/// utime + stime of this process in seconds (clock ticks of 10 ms).
fn cpu_seconds() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = s.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let tick = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}

fn main() -> anyhow::Result<()> {
    adacred_kernels::alloc::keep_freed_pages();
    let args = Args::parse();
    // on a rayon worker, as `train` runs (see `adacred_kernels::on_pool`)
    adacred_kernels::on_pool(|| run_all(args))
}

fn run_all(args: Args) -> anyhow::Result<()> {
    let data = toy_trajectories(6, 4, 8, 3, false, 20, 60, args.seed)?;
    let mut cfg = ModelConfig::default();
    cfg.credit.spatial_keep = 0.5;
    cfg.credit.temporal_keep = 1.0;
    let shape = DataShape {
        n_patches: data.n_patches(),
        patch_dim: data.patch_dim(),
        action_space: data.action_space(),
    };
    let (model, ps) = Model::build(&cfg, shape, args.seed, &Device::Cpu)?;
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(args.seed);
    let w = data.sample_windows(64, 10, &mut rng)?;
    let batch = data.batch(&w, 10, 1.0, 0.01, &Device::Cpu)?;
    let mut opt = AdamW::new(ps.trainable(&[]), AdamWConfig::default())?;
    if args.breakdown {
        let (mut f, mut b, mut o) = (0.0, 0.0, 0.0);
        for it in 0..=args.iters {
            let t0 = Instant::now();
            let out = model.forward(&batch, CreditMode::Gumbel { tau: 1.0 }, Some(&mut rng))?;
            let l = losses(&out, &batch, &cfg)?;
            let t1 = Instant::now();
            let grads = l.total.backward()?;
            let t2 = Instant::now();
            opt.step(&grads, 1e-4)?;
            let t3 = Instant::now();
            if it > 0 {
                f += (t1 - t0).as_secs_f64();
                b += (t2 - t1).as_secs_f64();
                o += (t3 - t2).as_secs_f64();
            }
        }
        let n = args.iters as f64 / 1e3;
        println!(
            "stage 2 breakdown (wall ms): forward+losses {:.1}, backward {:.1}, optimizer {:.1}",
            f / n,
            b / n,
            o / n
        );
    }
    for case in [
        "train_step_stage2",
        "train_step_stage1",
        "inference_keep100",
        "inference_keep50_drop",
    ] {
        if args.only.as_deref().is_some_and(|o| !case.contains(o)) {
            continue;
        }
        let mut run = || -> anyhow::Result<()> {
            match case {
                "inference_keep100" => {
                    model.forward(&batch, CreditMode::Off, None)?;
                }
                "inference_keep50_drop" => {
                    model.forward(&batch, CreditMode::TopK { drop: true }, None)?;
                }
                _ => {
                    let mode = if case.ends_with('2') {
                        CreditMode::Gumbel { tau: 1.0 }
                    } else {
                        CreditMode::Off
                    };
                    let out = model.forward(&batch, mode, Some(&mut rng))?;
                    let l = losses(&out, &batch, &cfg)?;
                    opt.step(&l.total.backward()?, 1e-4)?;
                }
            }
            Ok(())
        };
        run()?; // warm-up
        let (t, c) = (Instant::now(), cpu_seconds());
        let mut each = Vec::with_capacity(args.iters);
        for _ in 0..args.iters {
            let t0 = Instant::now();
            run()?;
            each.push(t0.elapsed().as_secs_f64());
        }
        each.sort_by(f64::total_cmp);
        let n = args.iters as f64;
        println!(
            "{case}: wall {:.1} ms mean, {:.1} ms median, {:.1} ms min; cpu {:.1} ms per iteration",
            1e3 * t.elapsed().as_secs_f64() / n,
            1e3 * each[each.len() / 2],
            1e3 * each[0],
            1e3 * (cpu_seconds() - c) / n
        );
    }
    if args
        .only
        .as_deref()
        .is_none_or(|o| "inference_paired".contains(o))
    {
        // paired design: the two inference cases alternate, so a slow spell of the machine
        // hits both; the speed-up is the median of the per-pair ratios
        let mut ratios = Vec::with_capacity(args.iters);
        for _ in 0..args.iters {
            let t0 = Instant::now();
            model.forward(&batch, CreditMode::Off, None)?;
            let t1 = Instant::now();
            model.forward(&batch, CreditMode::TopK { drop: true }, None)?;
            let t2 = Instant::now();
            ratios.push((t1 - t0).as_secs_f64() / (t2 - t1).as_secs_f64());
        }
        ratios.sort_by(f64::total_cmp);
        println!(
            "inference_paired: speed-up 100 % / 50 % drop, median of {} alternating pairs {:.2}x \
             (quartiles {:.2}–{:.2})",
            args.iters,
            ratios[ratios.len() / 2],
            ratios[ratios.len() / 4],
            ratios[3 * ratios.len() / 4]
        );
    }
    Ok(())
}
