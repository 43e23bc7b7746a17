//! Helpers of the unit tests: deterministic data, the levels this CPU runs, error bounds.

use crate::dispatch::{Isa, Level};

/// `n` values in [−0.5, 0.5) from a 64-bit LCG (Knuth's MMIX constants) seeded with `seed`.
pub(crate) fn lcg(seed: u64, n: usize) -> Vec<f32> {
    let mut x = seed;
    (0..n)
        .map(|_| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 40) as f32 / (1u64 << 24) as f32) - 0.5
        })
        .collect()
}

/// Every level this CPU runs, lowest first; prints which are skipped.
pub(crate) fn levels() -> Vec<Isa> {
    let mut out = Vec::new();
    for l in Level::ALL {
        match Isa::new(l) {
            Some(isa) => out.push(isa),
            None => eprintln!("note: level {l} not available on this CPU, not tested"),
        }
    }
    out
}

/// γₙ = n·u/(1 − n·u) with u = 2⁻²⁴ (f32): a sum or dot product of n terms in any order
/// lies within γₙ·Σ|terms| of the exact value (Higham, *Accuracy and Stability of Numerical
/// Algorithms*, 2nd ed., §3.1).
pub(crate) fn gamma(n: usize) -> f64 {
    let nu = n as f64 * f64::powi(2.0, -24);
    nu / (1.0 - nu)
}
