//! Training-step and inference benchmarks of the AdaCred transformer:
//! batch 64, K = 10, 12 spatial tokens (10 patches + action + reward), D = 64,
//! 2 spatial + 2 temporal layers. Run with 2 threads, as the PyTorch reference:
//! `RAYON_NUM_THREADS=2 cargo bench -p adacred-model --bench train_step`
//! (peer: `scripts/torch_reference.py`, same shapes, `torch.set_num_threads(2)`), and the fused
//! ops one at a time against the composed candle ops (`-- fused_ops`).

use adacred_kernels::on_pool;
use adacred_model::candle_core::Device;
use adacred_model::toy::toy_trajectories;
use adacred_model::{
    AdamW, AdamWConfig, CREDIT_PREFIX, CreditMode, DataShape, Model, ModelConfig, losses,
};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

/// mimalloc, as the `adacred` CLI runs (a bench binary chooses its allocator; no library does),
/// with freed pages kept (`adacred_kernels::alloc::keep_freed_pages`, called first in `bench`).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn setup(
    spatial_keep: f64,
) -> (
    Model,
    adacred_model::ParamStore,
    ModelConfig,
    adacred_model::WindowBatch,
) {
    let data = toy_trajectories(6, 4, 8, 3, false, 20, 60, 1).unwrap();
    let mut cfg = ModelConfig::default(); // D 64, 4 heads, 2 layers, K 10
    cfg.credit.spatial_keep = spatial_keep;
    cfg.credit.temporal_keep = 1.0;
    let shape = DataShape {
        n_patches: data.n_patches(),
        patch_dim: data.patch_dim(),
        action_space: data.action_space(),
    };
    let (model, ps) = Model::build(&cfg, shape, 0, &Device::Cpu).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let w = data.sample_windows(64, 10, &mut rng).unwrap();
    let batch = data.batch(&w, 10, 1.0, 0.01, &Device::Cpu).unwrap();
    (model, ps, cfg, batch)
}

fn peak_rss_mib() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn bench(c: &mut Criterion) {
    adacred_kernels::alloc::keep_freed_pages();
    let mut g = c.benchmark_group("adacred_b64_k10_d64");
    g.sample_size(20);
    for (name, mode, frozen) in [
        ("train_step_stage1", CreditMode::Off, vec![CREDIT_PREFIX]),
        ("train_step_stage2", CreditMode::Gumbel { tau: 1.0 }, vec![]),
    ] {
        let (model, ps, cfg, batch) = setup(0.75);
        let mut opt = AdamW::new(ps.trainable(&frozen), AdamWConfig::default()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        g.bench_function(name, |b| {
            // on a rayon worker, as `train` runs the step (see `adacred_kernels::on_pool`)
            b.iter(|| {
                on_pool(|| {
                    let out = model.forward(&batch, mode, Some(&mut rng)).unwrap();
                    let l = losses(&out, &batch, &cfg).unwrap();
                    let grads = l.total.backward().unwrap();
                    opt.step(&grads, 1e-4).unwrap();
                })
            })
        });
    }
    let (model, _ps, _cfg, batch) = setup(0.5);
    // the whole timing loop on a rayon worker, as rollouts run (`evaluate_run`): started from
    // the bench thread, every forward pass would also pay a hand-off into the pool
    for (name, mode) in [
        ("inference_keep100", CreditMode::Off),
        ("inference_keep50_drop", CreditMode::TopK { drop: true }),
        ("inference_keep50_mask", CreditMode::TopK { drop: false }),
    ] {
        g.bench_function(name, |b| {
            on_pool(|| b.iter(|| model.forward(&batch, mode, None).unwrap()))
        });
    }
    g.finish();
    if let Some(m) = peak_rss_mib() {
        eprintln!("peak RSS (VmHWM) of the benchmark process: {m:.0} MiB");
    }
}

/// The fused ops one at a time at the spatial-block shapes of the step above (B·K = 640 steps ×
/// 12 tokens, D = 64, 4 heads, MLP 256), next to the composed candle ops they replace.
fn bench_ops(c: &mut Criterion) {
    use adacred_model::attention_composed;
    use adacred_model::candle_core::{DType, Tensor, Var};
    adacred_kernels::alloc::keep_freed_pages();
    let dev = Device::Cpu;
    let randn = |shape: &[usize]| Tensor::randn(0f32, 1.0, shape, &dev).unwrap();
    let x = randn(&[640, 12, 64]);
    let qkv = Var::from_tensor(&randn(&[640, 12, 192])).unwrap();
    let keep = Tensor::ones((640, 12), DType::F32, &dev).unwrap();
    let w1 = (randn(&[64, 256]) * 0.05).unwrap();
    let b1 = Tensor::zeros(256, DType::F32, &dev).unwrap();
    let g = Tensor::ones(64, DType::F32, &dev).unwrap();
    let b = Tensor::zeros(64, DType::F32, &dev).unwrap();
    let h = randn(&[640, 12, 256]);
    let mut grp = c.benchmark_group("fused_ops_spatial");
    grp.sample_size(20);
    grp.bench_function("attention_fused", |bn| {
        bn.iter(|| on_pool(|| adacred_kernels::attention(&qkv, 4, false, Some(&keep)).unwrap()))
    });
    grp.bench_function("attention_composed", |bn| {
        bn.iter(|| on_pool(|| attention_composed(&qkv, 4, false, Some(&keep)).unwrap()))
    });
    grp.bench_function("attention_fused_fwd_bwd", |bn| {
        bn.iter(|| {
            on_pool(|| {
                let y = adacred_kernels::attention(&qkv, 4, false, Some(&keep)).unwrap();
                y.sum_all().unwrap().backward().unwrap()
            })
        })
    });
    grp.bench_function("attention_composed_fwd_bwd", |bn| {
        bn.iter(|| {
            on_pool(|| {
                let y = attention_composed(&qkv, 4, false, Some(&keep)).unwrap();
                y.sum_all().unwrap().backward().unwrap()
            })
        })
    });
    grp.bench_function("linear_gelu_fused", |bn| {
        bn.iter(|| on_pool(|| adacred_kernels::linear_gelu(&x, &w1, &b1).unwrap()))
    });
    // x·W + b with its backward (dx, dW, db): the AVX-512 tile gemm where the CPU has it
    // against candle's matmul (the gemm crate's AVX2 kernel)
    let w1v = Var::from_tensor(&w1).unwrap();
    let b1v = Var::from_tensor(&b1).unwrap();
    let xg = Var::from_tensor(&x).unwrap();
    grp.bench_function("linear_fused_fwd_bwd", |bn| {
        bn.iter(|| {
            on_pool(|| {
                let y = adacred_kernels::linear(&xg, &w1v, &b1v).unwrap();
                y.sum_all().unwrap().backward().unwrap()
            })
        })
    });
    grp.bench_function("linear_composed_fwd_bwd", |bn| {
        bn.iter(|| {
            on_pool(|| {
                let y = xg
                    .broadcast_matmul(&w1v)
                    .unwrap()
                    .broadcast_add(&b1v)
                    .unwrap();
                y.sum_all().unwrap().backward().unwrap()
            })
        })
    });
    grp.bench_function("gelu_fused", |bn| {
        bn.iter(|| on_pool(|| adacred_kernels::gelu_erf(&h).unwrap()))
    });
    grp.bench_function("gelu_composed", |bn| {
        bn.iter(|| on_pool(|| h.gelu_erf().unwrap()))
    });
    let xv = Var::from_tensor(&x).unwrap();
    grp.bench_function("layer_norm_fused_fwd_bwd", |bn| {
        bn.iter(|| {
            on_pool(|| {
                let y = adacred_kernels::layer_norm(&xv, &g, &b, 1e-5).unwrap();
                y.sum_all().unwrap().backward().unwrap()
            })
        })
    });
    grp.bench_function("layer_norm_composed_fwd_bwd", |bn| {
        bn.iter(|| {
            on_pool(|| {
                let y = adacred_model::candle_nn::ops::layer_norm_slow(&xv, &g, &b, 1e-5).unwrap();
                y.sum_all().unwrap().backward().unwrap()
            })
        })
    });
    grp.bench_function("layer_norm_fused", |bn| {
        bn.iter(|| on_pool(|| adacred_kernels::layer_norm(&x, &g, &b, 1e-5).unwrap()))
    });
    grp.bench_function("layer_norm_composed", |bn| {
        bn.iter(|| {
            on_pool(|| adacred_model::candle_nn::ops::layer_norm_slow(&x, &g, &b, 1e-5).unwrap())
        })
    });
    grp.finish();
}

criterion_group!(benches, bench, bench_ops);
criterion_main!(benches);
