//! Streaming generation: episodes go straight to disk, so memory stays constant (one episode)
//! however many rows are generated. The files are byte-identical to
//! `generate()?.write_dir(dir)` for the same config.

use std::path::Path;

use crate::dataset::EpisodeInfo;
use crate::error::Result;
use crate::generator::Generator;
use crate::io::dir::TrajectoryWriter;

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
        mut progress: impl FnMut(usize, usize),
    ) -> Result<usize> {
        let ep = &self.config().episodes;
        let (n, t) = (ep.n_episodes, ep.horizon);
        let (d, m) = (self.d(), self.m());
        let obs = &self.weights().observation;
        let stored = obs.is_stored();
        let od = obs.dim();
        let mut w = TrajectoryWriter::new(
            dir,
            d,
            m,
            self.weights().action_levels.is_some(),
            n * t,
            stored.then(|| obs.layout()),
        )?;
        let mut g = vec![0.0; t * d];
        let mut a = vec![0.0; t * m];
        let mut r = vec![0.0; t];
        let mut o = vec![0.0; if stored { t * od } else { 0 }];
        for e in 0..n {
            self.run_episode(
                e,
                &mut g,
                &mut a,
                &mut r,
                stored.then_some(o.as_mut_slice()),
            );
            let info = EpisodeInfo {
                id: e as u32,
                start: e * t,
                len: t,
                t0: 0,
                kind: self.episode_kinds()[e],
            };
            w.episode(&info, &g, &a, &r, stored.then_some(o.as_slice()))?;
            progress(e + 1, n);
        }
        w.finish(
            Some(self.config()),
            Some(self.masks()),
            Some(self.weights()),
        )?;
        Ok(n * t)
    }
}
