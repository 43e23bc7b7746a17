//! Dataset directories (see the module table in [`crate::io`]): writing (in memory or
//! streamed, byte-identical) and reading with validation.

use std::path::{Path, PathBuf};

use adacred_causal::Masks;
use serde::{Deserialize, Serialize};

use crate::config::GeneratorConfig;
use crate::dataset::{Dataset, EpisodeInfo, Observations, column_names};
use crate::error::{Result, SynthError};
use crate::generator::EpisodeKind;
use crate::io::atomic::{AtomicFile, write_atomic};
use crate::io::csv::{csv_header, csv_rows};
use crate::io::npy::{npy_header, npy_rows, read_npy_matrix};
use crate::observation::ObservationLayout;
use crate::weights::Weights;

/// File names inside a dataset directory.
pub mod names {
    /// Generator config.
    pub const CONFIG: &str = "config.json";
    /// True masks.
    pub const MASKS: &str = "masks.json";
    /// True weights.
    pub const WEIGHTS: &str = "weights.json";
    /// Trajectory CSV.
    pub const CSV: &str = "trajectories.csv";
    /// Trajectory NPY.
    pub const NPY: &str = "trajectories.npy";
    /// Column names of the NPY.
    pub const COLUMNS: &str = "trajectories.columns.json";
    /// Episode table.
    pub const EPISODES: &str = "episodes.json";
    /// Observations NPY.
    pub const OBS_NPY: &str = "observations.npy";
    /// Observation layout.
    pub const OBS_JSON: &str = "observations.json";
}

/// One entry of `episodes.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
struct EpisodeEntry {
    id: u32,
    t0: i64,
    len: usize,
    kind: EpisodeKind,
}

fn json_pretty<T: Serialize>(x: &T) -> Vec<u8> {
    let mut v = serde_json::to_vec_pretty(x).expect("serializable");
    v.push(b'\n');
    v
}

/// Streams trajectories (and observations) episode by episode into a directory; the files
/// appear atomically at [`TrajectoryWriter::finish`]. Memory: one episode's bytes.
#[derive(Debug)]
pub struct TrajectoryWriter {
    dir: PathBuf,
    d: usize,
    m: usize,
    discrete: bool,
    csv: AtomicFile,
    npy: AtomicFile,
    obs: Option<(AtomicFile, ObservationLayout)>,
    episodes: Vec<EpisodeEntry>,
    rows_expected: usize,
    rows: usize,
    buf: Vec<u8>,
}

impl TrajectoryWriter {
    /// Opens the files for `rows` rows of d latents, m actions (and observations of `obs`).
    ///
    /// # Errors
    /// [`SynthError::Io`].
    pub fn new(
        dir: &Path,
        d: usize,
        m: usize,
        discrete: bool,
        rows: usize,
        obs: Option<ObservationLayout>,
    ) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|e| SynthError::io(dir, e))?;
        let mut csv = AtomicFile::create(&dir.join(names::CSV))?;
        csv.write_all(csv_header(d, m).as_bytes())?;
        let mut npy = AtomicFile::create(&dir.join(names::NPY))?;
        npy.write_all(&npy_header(rows, d + m + 3))?;
        let obs = match obs {
            None => None,
            Some(layout) => {
                let mut f = AtomicFile::create(&dir.join(names::OBS_NPY))?;
                f.write_all(&npy_header(rows, layout.dim))?;
                Some((f, layout))
            }
        };
        Ok(TrajectoryWriter {
            dir: dir.to_path_buf(),
            d,
            m,
            discrete,
            csv,
            npy,
            obs,
            episodes: Vec::new(),
            rows_expected: rows,
            rows: 0,
            buf: Vec::new(),
        })
    }

    /// Appends one episode.
    ///
    /// # Errors
    /// [`SynthError::Io`]; `InvalidArgument` if more rows arrive than announced or the
    /// observations are missing / present against the announcement.
    pub fn episode(
        &mut self,
        info: &EpisodeInfo,
        g: &[f64],
        a: &[f64],
        r: &[f64],
        o: Option<&[f64]>,
    ) -> Result<()> {
        if self.rows + r.len() > self.rows_expected {
            return Err(SynthError::InvalidArgument {
                name: "rows",
                value: (self.rows + r.len()).to_string(),
                allowed: format!("at most the announced {}", self.rows_expected),
            });
        }
        self.buf.clear();
        csv_rows(&mut self.buf, info, g, a, r, self.d, self.m, self.discrete);
        self.csv.write_all(&self.buf)?;
        self.buf.clear();
        npy_rows(&mut self.buf, info, g, a, r, self.d, self.m);
        self.npy.write_all(&self.buf)?;
        match (&mut self.obs, o) {
            (Some((f, _)), Some(o)) => {
                self.buf.clear();
                for x in o {
                    self.buf.extend_from_slice(&x.to_le_bytes());
                }
                f.write_all(&self.buf)?;
            }
            (None, None) => {}
            _ => {
                return Err(SynthError::InvalidArgument {
                    name: "observations",
                    value: "mismatch".into(),
                    allowed: "observations exactly when announced".into(),
                });
            }
        }
        self.rows += r.len();
        self.episodes.push(EpisodeEntry {
            id: info.id,
            t0: info.t0,
            len: info.len,
            kind: info.kind,
        });
        Ok(())
    }

    /// Writes the metadata (config, masks, weights when given; column names, episode table,
    /// observation layout) and commits every file.
    ///
    /// # Errors
    /// [`SynthError::Io`]; `InvalidArgument` if fewer rows were written than announced.
    pub fn finish(
        self,
        config: Option<&GeneratorConfig>,
        masks: Option<&Masks>,
        weights: Option<&Weights>,
    ) -> Result<()> {
        if self.rows != self.rows_expected {
            return Err(SynthError::InvalidArgument {
                name: "rows",
                value: self.rows.to_string(),
                allowed: format!("exactly the announced {}", self.rows_expected),
            });
        }
        let dir = &self.dir;
        if let Some(c) = config {
            write_atomic(&dir.join(names::CONFIG), &json_pretty(c))?;
        }
        if let Some(m) = masks {
            write_atomic(&dir.join(names::MASKS), &json_pretty(m))?;
        }
        if let Some(w) = weights {
            write_atomic(&dir.join(names::WEIGHTS), &json_pretty(w))?;
        }
        write_atomic(
            &dir.join(names::COLUMNS),
            &json_pretty(&column_names(self.d, self.m)),
        )?;
        write_atomic(&dir.join(names::EPISODES), &json_pretty(&self.episodes))?;
        if let Some((f, layout)) = self.obs {
            write_atomic(&dir.join(names::OBS_JSON), &json_pretty(&layout))?;
            f.commit()?;
        }
        self.npy.commit()?;
        self.csv.commit()
    }
}

impl Dataset {
    /// Writes the dataset directory (see [`crate::io`]); same dataset ⇒ byte-identical files.
    ///
    /// # Errors
    /// [`SynthError::Io`].
    pub fn write_dir(&self, dir: &Path) -> Result<()> {
        let obs = self.observations().map(|o| o.layout.clone());
        let mut w = TrajectoryWriter::new(
            dir,
            self.d(),
            self.m(),
            self.action_levels().is_some(),
            self.n_rows(),
            obs,
        )?;
        for e in self.iter_episodes() {
            w.episode(
                &e.info,
                e.latents(),
                e.actions(),
                e.rewards(),
                e.observations(),
            )?;
        }
        w.finish(self.config(), self.masks(), self.weights())
    }

    /// Reads a dataset directory: `trajectories.csv` (or `trajectories.npy` when there is no
    /// CSV), plus whichever of `config.json`, `masks.json`, `weights.json`, `episodes.json`,
    /// `observations.*` exist; every file is validated and must agree with the others.
    ///
    /// # Errors
    /// [`SynthError::Io`], [`SynthError::Format`] naming the file (JSON errors carry serde's
    /// line), `InvalidArgument` for disagreeing files.
    pub fn read_dir(dir: &Path) -> Result<Dataset> {
        let read_json = |name: &str| -> Result<Option<String>> {
            let p = dir.join(name);
            match std::fs::read_to_string(&p) {
                Ok(s) => Ok(Some(s)),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
                Err(e) => Err(SynthError::io(&p, e)),
            }
        };
        let json_err = |name: &str, e: serde_json::Error| SynthError::Format {
            file: dir.join(name),
            line: e.line(),
            column: format!("{}", e.column()),
            message: e.to_string(),
        };
        let config: Option<GeneratorConfig> = match read_json(names::CONFIG)? {
            None => None,
            Some(s) => {
                let c: GeneratorConfig =
                    serde_json::from_str(&s).map_err(|e| json_err(names::CONFIG, e))?;
                c.validate()?;
                Some(c)
            }
        };
        let masks: Option<Masks> = read_json(names::MASKS)?
            .map(|s| serde_json::from_str(&s).map_err(|e| json_err(names::MASKS, e)))
            .transpose()?;
        let weights: Option<Weights> = read_json(names::WEIGHTS)?
            .map(|s| serde_json::from_str(&s).map_err(|e| json_err(names::WEIGHTS, e)))
            .transpose()?;
        let levels = weights
            .as_ref()
            .and_then(|w| w.action_levels)
            .or(config.as_ref().and_then(|c| match c.actions {
                crate::config::ActionSpec::Discrete { levels } => Some(levels),
                crate::config::ActionSpec::Continuous => None,
            }));
        let csv = dir.join(names::CSV);
        let base = if csv.exists() {
            Dataset::read_csv(&csv, levels)?
        } else {
            Dataset::read_npy(&dir.join(names::NPY), levels)?
        };
        let mut episodes = base.episodes().to_vec();
        if let Some(s) = read_json(names::EPISODES)? {
            let table: Vec<EpisodeEntry> =
                serde_json::from_str(&s).map_err(|e| json_err(names::EPISODES, e))?;
            if table.len() != episodes.len() {
                return Err(SynthError::Format {
                    file: dir.join(names::EPISODES),
                    line: 0,
                    column: "-".into(),
                    message: format!(
                        "{} episodes listed, the trajectories have {}",
                        table.len(),
                        episodes.len()
                    ),
                });
            }
            for (k, (e, t)) in episodes.iter_mut().zip(&table).enumerate() {
                if e.id != t.id || e.t0 != t.t0 || e.len != t.len {
                    return Err(SynthError::Format {
                        file: dir.join(names::EPISODES),
                        line: 0,
                        column: format!("entry {k}"),
                        message: format!(
                            "episode id {} t0 {} len {} disagrees with the trajectories \
                             (id {} t0 {} len {})",
                            t.id, t.t0, t.len, e.id, e.t0, e.len
                        ),
                    });
                }
                e.kind = t.kind;
            }
        }
        let observations = match read_json(names::OBS_JSON)? {
            None => None,
            Some(s) => {
                let layout: ObservationLayout =
                    serde_json::from_str(&s).map_err(|e| json_err(names::OBS_JSON, e))?;
                let p = dir.join(names::OBS_NPY);
                let (rows, cols, data) = read_npy_matrix(&p)?;
                if rows != base.n_rows() || cols != layout.dim {
                    return Err(SynthError::Format {
                        file: p,
                        line: 0,
                        column: "-".into(),
                        message: format!(
                            "shape ({rows}, {cols}); expected ({}, {})",
                            base.n_rows(),
                            layout.dim
                        ),
                    });
                }
                if let Some(i) = data.iter().position(|x| !x.is_finite()) {
                    return Err(SynthError::Format {
                        file: p,
                        line: i / cols + 1,
                        column: format!("#{}", i % cols),
                        message: format!("non-finite value {}", data[i]),
                    });
                }
                Some(Observations { layout, data })
            }
        };
        let (d, m) = (base.d(), base.m());
        let base_levels = base.action_levels();
        let (g, a, r) = base.into_rows();
        Dataset::from_parts(
            d,
            m,
            base_levels,
            g,
            a,
            r,
            episodes,
            observations,
            config,
            masks,
            weights,
        )
    }
}
