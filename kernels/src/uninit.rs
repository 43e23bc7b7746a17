//! New output vectors filled in parallel without a zero fill first.
//!
//! candle's allocator-fresh buffers are the main memory traffic of a training step; a kernel
//! that writes every entry of its output anyway should not have them zeroed first. The one
//! unsafe step, `set_len` over capacity written through `MaybeUninit`, lives here, behind a
//! contract the callers state at each use.

use rayon::prelude::*;
use std::mem::MaybeUninit;

/// A new vector of `n` floats: `fill(i, chunk)` runs on the fixed chunks of `chunk` floats of
/// it (the last one shorter) in parallel, with the chunk index `i`; no zero fill.
///
/// # Safety
/// `fill` must write every element of the chunk it is given (the vector is read as initialized
/// afterwards).
pub(crate) unsafe fn new_par(
    n: usize,
    chunk: usize,
    fill: impl Fn(usize, &mut [MaybeUninit<f32>]) + Sync,
) -> Vec<f32> {
    let mut y: Vec<f32> = Vec::with_capacity(n);
    y.spare_capacity_mut()[..n]
        .par_chunks_mut(chunk.max(1))
        .enumerate()
        .for_each(|(i, c)| fill(i, c));
    // SAFETY: the chunks cover the first n floats of the capacity, and `fill` wrote every
    // element of each (the caller's contract).
    unsafe { y.set_len(n) };
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn new_par_hands_out_every_chunk_once_with_its_index() {
        // SAFETY: every element of every chunk is written.
        let y = unsafe {
            new_par(10, 4, |i, c| {
                for (k, v) in c.iter_mut().enumerate() {
                    v.write((i * 4 + k) as f32);
                }
            })
        };
        assert_eq!(y, (0..10).map(|v| v as f32).collect::<Vec<_>>());
        // SAFETY: no chunk at all.
        assert!(unsafe { new_par(0, 4, |_, _| ()) }.is_empty());
    }
}
