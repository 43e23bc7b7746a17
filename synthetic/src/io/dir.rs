//! Dataset directories (see the module table in [`crate::io`]): writing (in memory or
//! streamed, byte-identical) and reading with validation.

use std::path::{Path, PathBuf};

use adacred_causal::Masks;
use serde::{Deserialize, Serialize};

use crate::config::GeneratorConfig;
use crate::dataset::{Dataset, EpisodeInfo, Observations, column_names};
use crate::error::{Result, SynthError};
use crate::generator::EpisodeKind;
use crate::io::atomic::{
    AtomicFile, FileDigest, process_alive, remove_stale_temps, temp_owner, write_atomic,
};
use crate::io::csv::{csv_header, csv_rows};
use crate::io::fault::{self, FaultKind};
use crate::io::npy::{npy_header, npy_rows, read_npy_matrix};
use crate::io::parse_json;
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
    /// Sizes and SHA-256 of every file, written last ([`super::Manifest`]).
    pub const MANIFEST: &str = "manifest.json";
}

/// One entry of `episodes.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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

/// The `format` tag of a dataset `manifest.json`.
pub const MANIFEST_FORMAT: &str = "adacred-dataset/1";

/// `manifest.json`: written last by every dataset write, so a directory is either complete
/// (every listed file has the recorded size and SHA-256) or visibly not. While a write commits
/// its files the manifest says `"complete": false`; a reader refuses such a directory instead
/// of mixing files of two datasets. Directories without a manifest (hand-made, or written by
/// older versions) are read as they are.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Always [`MANIFEST_FORMAT`].
    pub format: String,
    /// `false` from the first step of a commit until its last.
    pub complete: bool,
    /// The process committing the files, while `complete` is false.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub writer_pid: Option<u32>,
    /// Every file of the dataset, in commit order.
    pub files: Vec<ManifestEntry>,
}

/// One file of a [`Manifest`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestEntry {
    /// File name inside the directory.
    pub name: String,
    /// Length in bytes.
    pub bytes: u64,
    /// Lower-case hex SHA-256 (as `sha256sum` prints it).
    pub sha256: String,
}

/// Every file name a dataset write owns: the only files `--force` may replace or remove.
pub const OWNED_FILES: [&str; 10] = [
    names::CONFIG,
    names::MASKS,
    names::WEIGHTS,
    names::CSV,
    names::NPY,
    names::COLUMNS,
    names::EPISODES,
    names::OBS_NPY,
    names::OBS_JSON,
    names::MANIFEST,
];

/// Makes `dir` ready to receive a dataset: creates it if missing, removes temporary files left
/// by dead processes, and refuses a directory another process is writing into. Unless `force`,
/// the directory must then be empty; with `force`, the dataset files in it are replaced at the
/// commit and other files are kept (their names are returned, so a caller can say so).
///
/// # Errors
/// [`SynthError::OutputNotEmpty`] (names what is there), [`SynthError::Io`].
pub fn prepare_out_dir(dir: &Path, force: bool) -> Result<Vec<String>> {
    if dir.exists() && !dir.is_dir() {
        return Err(SynthError::io(dir, "exists and is not a directory"));
    }
    std::fs::create_dir_all(dir).map_err(|e| SynthError::io(dir, e))?;
    remove_stale_temps(dir)?;
    let mut owned = Vec::new();
    let mut foreign = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| SynthError::io(dir, e))? {
        let name = e
            .map_err(|e| SynthError::io(dir, e))?
            .file_name()
            .to_string_lossy()
            .into_owned();
        if let Some(pid) = temp_owner(&name)
            && pid != std::process::id()
        {
            return Err(SynthError::io(
                dir,
                format!(
                    "process {pid} is writing into this directory ({name}); wait for it or choose another directory"
                ),
            ));
        }
        if OWNED_FILES.contains(&name.as_str()) {
            owned.push(name);
        } else {
            foreign.push(name);
        }
    }
    if !force && (!owned.is_empty() || !foreign.is_empty()) {
        let mut all: Vec<_> = owned.iter().chain(&foreign).cloned().collect();
        all.sort();
        let shown = if all.len() > 4 {
            format!("{}, … ({} entries)", all[..4].join(", "), all.len())
        } else {
            all.join(", ")
        };
        return Err(SynthError::OutputNotEmpty {
            dir: dir.to_path_buf(),
            found: shown,
        });
    }
    foreign.sort();
    Ok(foreign)
}

/// Which trajectory files a dataset write produces. Readers ([`Dataset::read_dir`]) take the
/// CSV when it is there and the NPY otherwise, so a directory with either one is complete.
///
/// ```
/// use adacred_synthetic::io::dir::TrajectoryFormat;
/// assert_eq!(TrajectoryFormat::default(), TrajectoryFormat::Both);
/// assert_eq!("npy".parse::<TrajectoryFormat>().unwrap(), TrajectoryFormat::Npy);
/// assert!("parquet".parse::<TrajectoryFormat>().is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrajectoryFormat {
    /// `trajectories.csv` only (text, ≈ 2.5× the NPY's size at d ≥ 50).
    Csv,
    /// `trajectories.npy` + `trajectories.columns.json` only (8 bytes a value).
    Npy,
    /// Both (the default).
    #[default]
    Both,
}

impl TrajectoryFormat {
    /// Whether `trajectories.csv` is written.
    pub fn csv(self) -> bool {
        matches!(self, TrajectoryFormat::Csv | TrajectoryFormat::Both)
    }
    /// Whether `trajectories.npy` (and its `.columns.json`) is written.
    pub fn npy(self) -> bool {
        matches!(self, TrajectoryFormat::Npy | TrajectoryFormat::Both)
    }
}

impl std::str::FromStr for TrajectoryFormat {
    type Err = SynthError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "csv" => Ok(TrajectoryFormat::Csv),
            "npy" => Ok(TrajectoryFormat::Npy),
            "both" => Ok(TrajectoryFormat::Both),
            _ => Err(SynthError::InvalidArgument {
                name: "format",
                value: s.into(),
                allowed: "csv, npy or both".into(),
            }),
        }
    }
}

/// A file waiting in a [`TrajectoryWriter`]'s commit.
enum Pending {
    Bytes(&'static str, Vec<u8>),
    File(&'static str, AtomicFile),
}

/// Streams trajectories (and observations) episode by episode into a directory; the files
/// appear at [`TrajectoryWriter::finish`], which commits the directory as a whole (see
/// [`Manifest`]). Memory: one episode's bytes.
#[derive(Debug)]
pub struct TrajectoryWriter {
    dir: PathBuf,
    d: usize,
    m: usize,
    discrete: bool,
    csv: Option<AtomicFile>,
    npy: Option<AtomicFile>,
    obs: Option<(AtomicFile, ObservationLayout)>,
    episodes: Vec<EpisodeEntry>,
    rows_expected: usize,
    rows: usize,
    buf: Vec<u8>,
}

impl TrajectoryWriter {
    /// Opens the files for `rows` rows of d latents, m actions (and observations of `obs`),
    /// as hidden temporary files: until [`TrajectoryWriter::finish`] the directory still holds
    /// whatever dataset it held. Temporary files of dead processes are removed first.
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
        Self::with_format(dir, d, m, discrete, rows, obs, TrajectoryFormat::Both)
    }

    /// [`TrajectoryWriter::new`] writing only the trajectory files of `format`.
    ///
    /// # Errors
    /// [`SynthError::Io`].
    pub fn with_format(
        dir: &Path,
        d: usize,
        m: usize,
        discrete: bool,
        rows: usize,
        obs: Option<ObservationLayout>,
        format: TrajectoryFormat,
    ) -> Result<Self> {
        std::fs::create_dir_all(dir).map_err(|e| SynthError::io(dir, e))?;
        remove_stale_temps(dir)?;
        let csv = if format.csv() {
            let mut f = AtomicFile::create(&dir.join(names::CSV))?;
            f.write_all(csv_header(d, m).as_bytes())?;
            Some(f)
        } else {
            None
        };
        let npy = if format.npy() {
            let mut f = AtomicFile::create(&dir.join(names::NPY))?;
            f.write_all(&npy_header(rows, d + m + 3))?;
            Some(f)
        } else {
            None
        };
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
        if let Some(csv) = &mut self.csv {
            self.buf.clear();
            csv_rows(&mut self.buf, info, g, a, r, self.d, self.m, self.discrete);
            csv.write_all(&self.buf)?;
        }
        if let Some(npy) = &mut self.npy {
            self.buf.clear();
            npy_rows(&mut self.buf, info, g, a, r, self.d, self.m);
            npy.write_all(&self.buf)?;
        }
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
    /// observation layout) and commits the directory as a whole:
    ///
    /// 1. `manifest.json` is replaced by one saying `"complete": false`;
    /// 2. dataset files of a previous write that this one does not replace are removed
    ///    (e.g. the observations of an earlier dataset);
    /// 3. every file is renamed into place (each atomically);
    /// 4. `manifest.json` is replaced by the complete one, with sizes and SHA-256.
    ///
    /// A kill or an error at any step leaves a directory that readers either read as the old
    /// dataset (before 1) or the new one (after 4), or refuse as incomplete (in between). On an
    /// error the temporary files are removed.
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
        let dir = self.dir.clone();
        let mut pending = Vec::new();
        if let Some(c) = config {
            pending.push(Pending::Bytes(names::CONFIG, json_pretty(c)));
        }
        if let Some(m) = masks {
            pending.push(Pending::Bytes(names::MASKS, json_pretty(m)));
        }
        if let Some(w) = weights {
            pending.push(Pending::Bytes(names::WEIGHTS, json_pretty(w)));
        }
        if self.npy.is_some() {
            pending.push(Pending::Bytes(
                names::COLUMNS,
                json_pretty(&column_names(self.d, self.m)),
            ));
        }
        pending.push(Pending::Bytes(names::EPISODES, json_pretty(&self.episodes)));
        if let Some((f, layout)) = self.obs {
            pending.push(Pending::Bytes(names::OBS_JSON, json_pretty(&layout)));
            pending.push(Pending::File(names::OBS_NPY, f));
        }
        if let Some(f) = self.npy {
            pending.push(Pending::File(names::NPY, f));
        }
        if let Some(f) = self.csv {
            pending.push(Pending::File(names::CSV, f));
        }
        commit_dir(&dir, pending)
    }
}

/// The fault point of commit step `k` (see [`crate::io::fault`]); on a simulated crash the
/// pending files are abandoned, as a kill would leave them.
fn step(dir: &Path, k: usize, pending: &mut Vec<Pending>) -> Result<()> {
    match fault::point() {
        None => Ok(()),
        Some(kind) => {
            if kind == FaultKind::Crash {
                for p in pending.drain(..) {
                    if let Pending::File(_, f) = p {
                        f.abandon();
                    }
                }
            }
            Err(SynthError::io(
                dir,
                format!("injected fault ({kind:?}) at commit step {k}"),
            ))
        }
    }
}

/// Steps 1–4 of [`TrajectoryWriter::finish`].
fn commit_dir(dir: &Path, mut pending: Vec<Pending>) -> Result<()> {
    let manifest_path = dir.join(names::MANIFEST);
    let mut k = 0;
    step(dir, k, &mut pending)?;
    let writing = Manifest {
        format: MANIFEST_FORMAT.into(),
        complete: false,
        writer_pid: Some(std::process::id()),
        files: Vec::new(),
    };
    write_atomic(&manifest_path, &json_pretty(&writing))?;
    let new_names: Vec<&str> = pending
        .iter()
        .map(|p| match p {
            Pending::Bytes(n, _) | Pending::File(n, _) => *n,
        })
        .collect();
    for name in OWNED_FILES {
        let p = dir.join(name);
        if name != names::MANIFEST && !new_names.contains(&name) && p.exists() {
            k += 1;
            step(dir, k, &mut pending)?;
            std::fs::remove_file(&p).map_err(|e| SynthError::io(&p, e))?;
        }
    }
    let mut files = Vec::with_capacity(pending.len());
    while !pending.is_empty() {
        k += 1;
        step(dir, k, &mut pending)?;
        let (name, digest) = match pending.remove(0) {
            Pending::Bytes(name, bytes) => {
                write_atomic(&dir.join(name), &bytes)?;
                (name, FileDigest::of(&bytes))
            }
            Pending::File(name, f) => (name, f.commit()?),
        };
        files.push(ManifestEntry {
            name: name.into(),
            bytes: digest.bytes,
            sha256: digest.sha256,
        });
    }
    k += 1;
    step(dir, k, &mut pending)?;
    let done = Manifest {
        format: MANIFEST_FORMAT.into(),
        complete: true,
        writer_pid: None,
        files,
    };
    write_atomic(&manifest_path, &json_pretty(&done))
}

/// Checks `dir/manifest.json` against the files: `Ok(None)` when there is no manifest,
/// `Ok(Some(m))` when every listed file that is present has its recorded size and SHA-256 and
/// no unlisted dataset file is present. A listed file may have been deleted (say masks.json,
/// to treat the data as without truth): what remains still comes from one write.
///
/// # Errors
/// [`SynthError::Incomplete`] for an interrupted write (or one in progress) and for a dataset
/// file the manifest does not list;
/// [`SynthError::Format`] for a malformed manifest or a file whose size / hash differs.
pub fn check_manifest(dir: &Path) -> Result<Option<Manifest>> {
    check_manifest_hashing(dir, &[])
}

/// [`check_manifest`] without hashing the files named in `unhashed` (their size is still
/// checked): for a reader that hashes a large file while it streams it and compares the digest
/// with the manifest's entry at the end (`crate::lagged::LaggedMoments::read`).
///
/// # Errors
/// As [`check_manifest`].
pub fn check_manifest_hashing(dir: &Path, unhashed: &[&str]) -> Result<Option<Manifest>> {
    let path = dir.join(names::MANIFEST);
    let text = match std::fs::read_to_string(&path) {
        Ok(s) => s,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(SynthError::io(&path, e)),
    };
    let fmt = |line: usize, column: String, message: String| SynthError::Format {
        file: path.clone(),
        line,
        column,
        message,
    };
    let man: Manifest = parse_json(&path, &text)?;
    if man.format != MANIFEST_FORMAT {
        return Err(fmt(
            0,
            "format".into(),
            format!("`{}`: expected `{MANIFEST_FORMAT}`", man.format),
        ));
    }
    if !man.complete {
        let who = match man.writer_pid {
            Some(pid) if pid != std::process::id() && process_alive(pid) => {
                format!("process {pid} is writing it now; wait for it to finish")
            }
            Some(pid) => format!(
                "the write by process {pid} was interrupted before it finished, so the files \
                 may mix two datasets; write it again (`adacred generate --force --out {}`)",
                dir.display()
            ),
            None => "the write was interrupted before it finished".into(),
        };
        return Err(SynthError::Incomplete {
            dir: dir.to_path_buf(),
            message: who,
        });
    }
    for e in &man.files {
        if !OWNED_FILES.contains(&e.name.as_str()) || e.name == names::MANIFEST {
            return Err(fmt(
                0,
                "files".into(),
                format!("lists `{}`, which is not a dataset file", e.name),
            ));
        }
        let p = dir.join(&e.name);
        // a listed file the user deleted (e.g. masks.json, to read the data without its
        // truth) cannot mix two writes: every file still there is checked below
        let meta = match std::fs::metadata(&p) {
            Ok(m) => m,
            Err(err) if err.kind() == std::io::ErrorKind::NotFound => continue,
            Err(err) => return Err(SynthError::io(&p, err)),
        };
        let changed = |what: String| SynthError::Format {
            file: p.clone(),
            line: 0,
            column: "-".into(),
            message: format!(
                "{what} differs from manifest.json: the file changed after the dataset was \
                 written. Write the dataset again, or delete manifest.json to read the files \
                 as they are"
            ),
        };
        if meta.len() != e.bytes {
            return Err(changed(format!(
                "size {} bytes (recorded {})",
                meta.len(),
                e.bytes
            )));
        }
        if !unhashed.contains(&e.name.as_str()) && FileDigest::of_file(&p)?.sha256 != e.sha256 {
            return Err(changed("SHA-256".into()));
        }
    }
    for name in OWNED_FILES {
        if name != names::MANIFEST
            && !man.files.iter().any(|e| e.name == name)
            && dir.join(name).exists()
        {
            return Err(SynthError::Incomplete {
                dir: dir.to_path_buf(),
                message: format!(
                    "{name} is not part of the dataset manifest.json describes (left by another \
                     write?); remove it or write the dataset again"
                ),
            });
        }
    }
    Ok(Some(man))
}

impl Dataset {
    /// Writes the dataset directory (see [`crate::io`]); same dataset ⇒ byte-identical files.
    ///
    /// # Errors
    /// [`SynthError::Io`].
    pub fn write_dir(&self, dir: &Path) -> Result<()> {
        self.write_dir_as(dir, TrajectoryFormat::Both)
    }

    /// [`Dataset::write_dir`] with only the trajectory files of `format` (the other files are
    /// the same); the directory reads back as the same dataset.
    ///
    /// # Errors
    /// [`SynthError::Io`].
    ///
    /// ```
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// use adacred_synthetic::io::dir::TrajectoryFormat;
    /// use adacred_synthetic::{Dataset, Generator, GeneratorConfig};
    /// let mut cfg = GeneratorConfig::default();
    /// cfg.episodes.n_episodes = 2;
    /// let ds = Generator::new(&cfg)?.generate()?;
    /// let dir = tempfile::tempdir()?;
    /// ds.write_dir_as(dir.path(), TrajectoryFormat::Npy)?;
    /// assert!(!dir.path().join("trajectories.csv").exists());
    /// assert_eq!(Dataset::read_dir(dir.path())?, ds);
    /// # Ok(()) }
    /// ```
    pub fn write_dir_as(&self, dir: &Path, format: TrajectoryFormat) -> Result<()> {
        let obs = self.observations().map(|o| o.layout.clone());
        let mut w = TrajectoryWriter::with_format(
            dir,
            self.d(),
            self.m(),
            self.action_levels().is_some(),
            self.n_rows(),
            obs,
            format,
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

    /// Reads a dataset directory: `trajectories.npy` (or `trajectories.csv` when there is no
    /// NPY), plus whichever of `config.json`, `masks.json`, `weights.json`, `episodes.json`,
    /// `observations.*` exist; every file is validated and must agree with the others. When
    /// the directory has a `manifest.json`, it is checked first ([`check_manifest`]): an
    /// interrupted write is refused, never read as a mix of two datasets. The trajectories file
    /// is hashed while it is read (one pass) and compared with the manifest at the end; its
    /// twin in the other format, which is not read, is checked by size only.
    ///
    /// # Errors
    /// [`SynthError::Io`], [`SynthError::Incomplete`], [`SynthError::Format`] naming the file
    /// (JSON errors carry serde's line) — also for files that disagree with each other (the
    /// dimensions of config, masks and weights against the trajectories).
    pub fn read_dir(dir: &Path) -> Result<Dataset> {
        if !dir.is_dir() {
            return Err(SynthError::io(dir, "not a directory"));
        }
        // the trajectories file is hashed while it is read (below), and its twin in the other
        // format is not read at all: neither is hashed here (sizes still are)
        let manifest = check_manifest_hashing(dir, &[names::CSV, names::NPY])?;
        let csv = dir.join(names::CSV);
        let npy = dir.join(names::NPY);
        if !csv.exists() && !npy.exists() {
            return Err(SynthError::io(
                dir,
                format!(
                    "not a dataset directory: neither {} nor {} is there (write one with \
                     `adacred generate --out {}`, or pass a trajectories .csv / .npy file)",
                    names::CSV,
                    names::NPY,
                    dir.display()
                ),
            ));
        }
        let read_json = |name: &str| -> Result<Option<String>> {
            let p = dir.join(name);
            match std::fs::read_to_string(&p) {
                // parse_json strips a byte-order mark
                Ok(s) => Ok(Some(s)),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
                Err(e) => Err(SynthError::io(&p, e)),
            }
        };
        let in_file = |name: &str, e: SynthError| SynthError::InFile {
            file: dir.join(name),
            error: Box::new(e),
        };
        let config: Option<GeneratorConfig> = match read_json(names::CONFIG)? {
            None => None,
            Some(s) => {
                let c: GeneratorConfig = parse_json(&dir.join(names::CONFIG), &s)?;
                c.validate().map_err(|e| in_file(names::CONFIG, e))?;
                Some(c)
            }
        };
        let masks: Option<Masks> = read_json(names::MASKS)?
            .map(|s| parse_json(&dir.join(names::MASKS), &s))
            .transpose()?;
        let weights: Option<Weights> = read_json(names::WEIGHTS)?
            .map(|s| parse_json(&dir.join(names::WEIGHTS), &s))
            .transpose()?;
        let levels = weights
            .as_ref()
            .and_then(|w| w.action_levels)
            .or(config.as_ref().and_then(|c| match c.actions {
                crate::config::ActionSpec::Discrete { levels } => Some(levels),
                crate::config::ActionSpec::Continuous => None,
            }));
        // the NPY when there is one (8 bytes a value, no float parsing), else the CSV: the same
        // values either way (the CSV holds shortest round-trip decimals)
        let data_file = if npy.exists() { names::NPY } else { names::CSV };
        let recorded = manifest
            .as_ref()
            .and_then(|m| m.files.iter().find(|e| e.name == data_file))
            .map(|e| e.sha256.clone());
        let base = read_trajectories_checked(&dir.join(data_file), levels, recorded.as_deref())?;
        let disagree = |name: &str, what: String| SynthError::Format {
            file: dir.join(name),
            line: 0,
            column: "-".into(),
            message: format!(
                "{what}, but {data_file} has d = {}, m = {}",
                base.d(),
                base.m()
            ),
        };
        if let Some(c) = &config
            && let Some((d, m)) = c.dims()
            && (d, m) != (base.d(), base.m())
        {
            return Err(disagree(
                names::CONFIG,
                format!("describes d = {d}, m = {m}"),
            ));
        }
        if let Some(mk) = &masks
            && (mk.d(), mk.m()) != (base.d(), base.m())
        {
            return Err(disagree(
                names::MASKS,
                format!("masks of d = {}, m = {}", mk.d(), mk.m()),
            ));
        }
        if let Some(w) = &weights
            && (w.d, w.m) != (base.d(), base.m())
        {
            return Err(disagree(
                names::WEIGHTS,
                format!("weights of d = {}, m = {}", w.d, w.m),
            ));
        }
        let mut episodes = base.episodes().to_vec();
        if let Some(s) = read_json(names::EPISODES)? {
            let table: Vec<EpisodeEntry> = parse_json(&dir.join(names::EPISODES), &s)?;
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
                let layout: ObservationLayout = parse_json(&dir.join(names::OBS_JSON), &s)?;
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

/// Reads a trajectories file, hashing it on the way when the manifest recorded its SHA-256: a
/// differing digest is the manifest's "changed after the dataset was written" error, also when
/// the changed bytes made a row unreadable (the digest decides which error is reported).
fn read_trajectories_checked(
    path: &Path,
    levels: Option<usize>,
    recorded: Option<&str>,
) -> Result<Dataset> {
    let csv = path.extension().and_then(|e| e.to_str()) == Some("csv");
    let mut hasher = recorded.map(|_| sha2::Sha256::default());
    let scanned = if csv {
        crate::io::csv::scan_csv(path, levels, true, hasher.as_mut(), |_, _| Ok(()))
    } else {
        crate::io::npy::scan_npy(path, levels, true, hasher.as_mut(), |_, _| Ok(()))
    };
    let Some(want) = recorded else {
        return scanned?.into_dataset(levels);
    };
    let streamed = match (&scanned, hasher) {
        (Ok(_), Some(h)) => Some(crate::io::atomic::sha256_hex(h)),
        _ => None,
    };
    check_digest(path, streamed, want)?;
    scanned?.into_dataset(levels)
}

/// Compares a trajectories file's SHA-256 with the manifest's: `streamed` is the digest taken
/// while reading it, `None` when the read stopped early (then the whole file is hashed, so an
/// edit is told from a bad row and reported as the manifest's "changed after written").
///
/// # Errors
/// [`changed_since_written`] for a differing digest; [`SynthError::Io`] rehashing.
pub(crate) fn check_digest(path: &Path, streamed: Option<String>, want: &str) -> Result<()> {
    let digest = match streamed {
        Some(d) => d,
        None => FileDigest::of_file(path)?.sha256,
    };
    if digest != want {
        return Err(changed_since_written(path));
    }
    Ok(())
}

/// The error for a dataset file whose SHA-256 differs from the manifest's.
pub(crate) fn changed_since_written(path: &Path) -> SynthError {
    SynthError::Format {
        file: path.to_path_buf(),
        line: 0,
        column: "-".into(),
        message: "SHA-256 differs from manifest.json: the file changed after the dataset was \
                  written. Write the dataset again, or delete manifest.json to read the files \
                  as they are"
            .into(),
    }
}
