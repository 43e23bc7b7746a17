//! mimalloc tuning for the binaries that choose mimalloc as their global allocator (the
//! `adacred` CLI, the model benchmarks); this crate never sets a global allocator. Behind the
//! `mimalloc` feature.
//!
//! Why: candle's CPU backend allocates a new buffer for every tensor op. glibc's malloc serves
//! large buffers with mmap and returns them to the OS on free, so every training step
//! page-faults and zeroes fresh pages: about 30% of a step (perf, docs/BENCHMARKS.md). mimalloc
//! keeps freed pages in its heaps and reuses them, if told not to purge them (below).

use std::sync::Once;

/// `mi_option_purge_delay` in mimalloc's `mi_option_e` (`include/mimalloc.h`, both v2 and v3;
/// `libmimalloc-sys` does not name it).
const MI_OPTION_PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

/// Tells mimalloc to keep freed pages instead of purging them back to the OS (its purge delay
/// set to −1 = never), unless `MIMALLOC_PURGE_DELAY` is set in the environment, which then
/// wins. Runs once per process; call it at the start of `main` of a binary whose global
/// allocator is mimalloc (`mi_option_set`, not `mi_option_set_default`: the latter is ignored
/// once mimalloc has read the option, which it may do at the first free).
///
/// Why: by default mimalloc v3 returns pages idle for 1 s, and a training step's buffers
/// (≈ 2 MB each, transparent huge pages) come back page-faulted and kernel-zeroed: 27.9 k page
/// faults and 11% of the CPU time of `step_timing --iters 20` at 2 threads, 351 faults without
/// purging. Peak RSS is unchanged (the pages are the ones the peak step needs anyway).
///
/// ```
/// adacred_kernels::alloc::keep_freed_pages();
/// if std::env::var_os("MIMALLOC_PURGE_DELAY").is_none() {
///     assert_eq!(adacred_kernels::alloc::purge_delay(), -1);
/// }
/// ```
pub fn keep_freed_pages() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if std::env::var_os("MIMALLOC_PURGE_DELAY").is_some() {
            return;
        }
        // SAFETY: `mi_option_set` only stores an integer option value; any option index and
        // value are accepted by mimalloc.
        unsafe { libmimalloc_sys::mi_option_set(MI_OPTION_PURGE_DELAY, -1) }
    });
}

/// mimalloc's current purge delay in milliseconds (−1: never purge).
pub fn purge_delay() -> i64 {
    // SAFETY: reading an option value has no preconditions.
    let v = unsafe { libmimalloc_sys::mi_option_get(MI_OPTION_PURGE_DELAY) };
    // `c_long`: i64 on 64-bit Unix, i32 on Windows
    #[allow(clippy::useless_conversion)]
    i64::from(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn purge_delay_is_never_after_keep_freed_pages() {
        keep_freed_pages();
        let v = purge_delay();
        // Unless the environment overrides it, the option reads back as never (−1); with
        // MIMALLOC_PURGE_DELAY set to a number, as that number (mimalloc reads the variable).
        match std::env::var("MIMALLOC_PURGE_DELAY") {
            Err(_) => assert_eq!(v, -1),
            Ok(e) => {
                if let Ok(want) = e.trim().parse::<i64>() {
                    assert_eq!(v, want);
                }
            }
        }
    }
}
