//! # adacred-kernels
//!
//! Fused CPU kernels for the adacred transformer, as candle custom ops with their own backward
//! pass: the linear layer ([`linear`], [`linear_gelu`]), [`layer_norm`], [`gelu_erf`], the
//! multi-head policy-attention core ([`attention`]), a whole pre-LN transformer [`block`],
//! token scaling for pooling ([`scale_tokens`]) and an inference-only token gather
//! ([`take_tokens`]).
//!
//! ## Why this crate exists
//!
//! candle's CPU backend runs every elementwise op as its own pass with a fresh buffer, and its
//! autograd builds the backward of a composed op out of many more, each gradient contribution
//! costing a zero-filled buffer plus an add (layer norm ≈ 10 ops forward, ≈ 25 backward; the
//! policy softmax ≈ 15 forward over `[B, h, n, n]`; the per-head matmuls are thousands of
//! 12 × 16 gemm calls). Each kernel here is one op forward and one backward. Doing that takes
//! `unsafe` code (uninitialized output buffers, the gemm crate's raw-pointer API, AVX-512
//! intrinsics, calls of target-feature builds), and this is the only crate of the workspace
//! that has any: every other crate is `#![forbid(unsafe_code)]`. Each `unsafe` block states
//! its contract in a `SAFETY` comment, and every shape is checked before one is entered.
//!
//! The math is exactly that of composed candle ops (`candle_nn::ops::layer_norm_slow`,
//! `Tensor::gelu_erf` (here with a < 5e-7 erf), matmul + bias, `broadcast_mul`, the DynamicViT
//! policy softmax); `tests/levels.rs` here and `model/tests/fused.rs` check values and every
//! input's gradient against them. The kernels serve f32 tensors on the CPU ([`fusable`]); other
//! devices run the composed ops.
//!
//! ## Determinism
//!
//! Results are bit-identical for any number of threads: work is split into fixed blocks of
//! rows (never by thread count), and partial sums are reduced in block order
//! (`model/tests/fused.rs`, `fused_kernels_are_bit_identical_across_thread_counts`). Across
//! levels, the elementwise, layer-norm, attention and token kernels compute the same IEEE
//! operations in the same order (reductions in 8 fixed lanes, no contraction into FMA), so
//! they are bit-identical too; the matrix products are not (the gemm of each level has its own
//! inner order and uses FMA where it has one) and agree within the rounding bound stated in
//! `tests/levels.rs`.
//!
//! ## Dispatch
//!
//! Each kernel is built for three [`Level`]s: [`Level::Scalar`] (portable Rust, a blocked
//! scalar gemm), [`Level::Avx2`] (AVX2 + FMA builds, the gemm crate) and [`Level::Avx512`]
//! (AVX-512 builds, the register-tile gemm). By default the highest level the CPU runs
//! ([`best_level`]) is used. To force one:
//!
//! - set `ADACRED_KERNEL_LEVEL=scalar|avx2|avx512` ([`LEVEL_ENV`], read once per process); an
//!   unknown name or a level the CPU lacks falls back to [`best_level`] with one line on
//!   stderr (no panic), and [`env_level`] returns the error;
//! - or call [`set_level`] (overrides the variable; an unavailable level is an error).
//!
//! An op captures the level when it is created, so its backward runs at the same level.
//!
//! ```
//! use adacred_kernels::{Level, available_levels, level};
//! let levels = available_levels();
//! assert!(levels.contains(&Level::Scalar) && levels.contains(&level()));
//! ```
//!
//! ## Features
//!
//! `mimalloc`: the [`alloc`] module, a safe wrapper of mimalloc's option call for the binaries
//! that choose mimalloc as their global allocator. No crate but a binary sets one.
#![warn(missing_docs)]
#![deny(unsafe_op_in_unsafe_fn)]

#[cfg(feature = "mimalloc")]
pub mod alloc;
mod attention;
#[cfg(target_arch = "x86_64")]
mod avx512;
mod block;
mod dispatch;
mod gelu;
mod gemm;
mod lanes;
mod layer_norm;
mod linear;
mod math;
mod op;
#[cfg(test)]
mod test_util;
mod tokens;
mod uninit;

pub use attention::{POLICY_EXP_CAP, attention};
pub use block::{BlockWeights, block};
pub use dispatch::{
    LEVEL_ENV, Level, LevelError, available_levels, best_level, env_level, level, set_level,
};
pub use gelu::gelu_erf;
pub use layer_norm::layer_norm;
pub use linear::{linear, linear_gelu};
pub use tokens::{NO_TOKEN, scale_tokens, take_tokens};

use candle_core::{DType, Tensor};

/// Rows per parallel work item (fixed, so the reduction order never depends on threads).
const ROW_CHUNK: usize = 64;
/// Elements per parallel work item of the elementwise kernels.
const ELEM_CHUNK: usize = 16 * 1024;

/// Whether the fused kernels serve `t`: f32 on the CPU.
///
/// ```
/// use candle_core::{DType, Device, Tensor};
/// assert!(adacred_kernels::fusable(&Tensor::zeros(2, DType::F32, &Device::Cpu).unwrap()));
/// assert!(!adacred_kernels::fusable(&Tensor::zeros(2, DType::F64, &Device::Cpu).unwrap()));
/// ```
pub fn fusable(t: &Tensor) -> bool {
    t.device().is_cpu() && t.dtype() == DType::F32
}

/// Runs `f` on a worker thread of the current rayon pool (inline if already on one).
///
/// A parallel loop started from a thread outside the pool is injected into it while the caller
/// sleeps until it is done: two thread hand-offs for every fused op. Running a whole forward
/// pass or training step on a worker makes each op's parallel loop an in-pool fork instead
/// (at 2 threads: inference 56–62 → 38–40 ms per batch in `step_timing`).
///
/// ```
/// let on_worker = adacred_kernels::on_pool(|| rayon::current_thread_index().is_some());
/// assert!(on_worker);
/// ```
pub fn on_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    if rayon::current_thread_index().is_some() {
        return f();
    }
    rayon::join(f, || ()).0
}
