//! The global allocator of every binary that links `adacred-model` (the CLI, examples,
//! benchmarks), when the default `mimalloc` feature is on.
//!
//! Why: candle's CPU backend allocates a new buffer for every tensor op. glibc's malloc
//! serves large buffers with mmap and returns them to the OS on free, so every training step
//! page-faults and zeroes fresh pages: about 30% of a step (perf, docs/BENCHMARKS.md).
//! mimalloc keeps freed pages in its heaps and reuses them. Turn the feature off
//! (`--no-default-features`) to get the system allocator back, for example to link a
//! different global allocator.

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;
