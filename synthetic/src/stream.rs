//! Streaming generation: episodes go straight to disk, so memory stays constant (one batch of
//! 4 episodes per thread) however many rows are generated. The files are byte-identical to
//! `generate()?.write_dir(dir)` for the same config.

use std::path::Path;

use rayon::prelude::*;

use crate::dataset::EpisodeInfo;
use crate::error::Result;
use crate::generator::Generator;
use crate::io::dir::{TrajectoryFormat, TrajectoryWriter};

/// One episode's rows, reused from batch to batch.
struct EpisodeBuffers {
    g: Vec<f64>,
    a: Vec<f64>,
    r: Vec<f64>,
    o: Vec<f64>,
}

impl Generator {
    /// Generates every episode in order and writes the dataset directory as it goes.
    /// Returns the number of rows written.
    ///
    /// # Errors
    /// [`crate::SynthError::Io`].
    ///
    /// ```
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// use adacred_synthetic::{Dataset, Generator, GeneratorConfig};
    /// let mut cfg = GeneratorConfig::default();
    /// cfg.episodes.n_episodes = 4;
    /// let generator = Generator::new(&cfg)?;
    /// let dir = tempfile::tempdir()?;
    /// assert_eq!(generator.stream_to_dir(dir.path())?, 4 * 101);
    /// let back = Dataset::read_dir(dir.path())?;
    /// assert_eq!(back, generator.generate()?);
    /// # Ok(()) }
    /// ```
    pub fn stream_to_dir(&self, dir: &Path) -> Result<usize> {
        self.stream_to_dir_with(dir, |_, _| {})
    }

    /// [`Generator::stream_to_dir`], calling `progress(episodes_done, episodes_total)` after
    /// every episode (e.g. to print progress of a long run).
    ///
    /// # Errors
    /// [`crate::SynthError::Io`].
    pub fn stream_to_dir_with(
        &self,
        dir: &Path,
        progress: impl FnMut(usize, usize),
    ) -> Result<usize> {
        self.stream_to_dir_as(dir, TrajectoryFormat::Both, progress)
    }

    /// [`Generator::stream_to_dir_with`] writing only the trajectory files of `format` (e.g.
    /// NPY alone for a large d, where the CSV would be 2.5× its size).
    ///
    /// # Errors
    /// [`crate::SynthError::Io`].
    pub fn stream_to_dir_as(
        &self,
        dir: &Path,
        format: TrajectoryFormat,
        mut progress: impl FnMut(usize, usize),
    ) -> Result<usize> {
        let ep = &self.config().episodes;
        let (n, t) = (ep.n_episodes, ep.horizon);
        let (d, m) = (self.d(), self.m());
        let obs = &self.weights().observation;
        let stored = obs.is_stored();
        let od = obs.dim();
        let mut w = TrajectoryWriter::with_format(
            dir,
            d,
            m,
            self.weights().action_levels.is_some(),
            n * t,
            stored.then(|| obs.layout()),
            format,
        )?;
        // episodes run in parallel in batches (independent RNG streams, so the bytes do not
        // depend on the thread count) and are written in order; memory: one batch
        let batch = (rayon::current_num_threads() * 4).clamp(1, n.max(1));
        let mut slots: Vec<EpisodeBuffers> = (0..batch)
            .map(|_| EpisodeBuffers {
                g: vec![0.0; t * d],
                a: vec![0.0; t * m],
                r: vec![0.0; t],
                o: vec![0.0; if stored { t * od } else { 0 }],
            })
            .collect();
        for first in (0..n).step_by(batch) {
            let len = batch.min(n - first);
            slots[..len].par_iter_mut().enumerate().for_each(|(k, s)| {
                self.run_episode(
                    first + k,
                    &mut s.g,
                    &mut s.a,
                    &mut s.r,
                    stored.then_some(s.o.as_mut_slice()),
                );
            });
            for (k, s) in slots[..len].iter().enumerate() {
                let e = first + k;
                let info = EpisodeInfo {
                    id: e as u32,
                    start: e * t,
                    len: t,
                    t0: 0,
                    kind: self.episode_kinds()[e],
                };
                w.episode(&info, &s.g, &s.a, &s.r, stored.then_some(s.o.as_slice()))?;
                progress(e + 1, n);
            }
        }
        w.finish(
            Some(self.config()),
            Some(self.masks()),
            Some(self.weights()),
        )?;
        Ok(n * t)
    }
}
