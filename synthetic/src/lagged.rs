//! The lagged-sample view of a dataset for `adacred-causal` (docs/THEORY.md, Definitions, Theorem 2).

use std::ops::Range;
use std::path::{Path, PathBuf};

use adacred_causal::ci::covariance::{ColumnSource, CovAccumulator, Moments, block_rows};
use adacred_causal::{CausalError, LaggedData, Masks, Var, VarNames};

use crate::dataset::Dataset;
use crate::error::{Result, SynthError};
use crate::io::dir::{check_manifest_hashing, names};
use crate::io::schema::Schema;

/// The lagged view of a [`Dataset`] read on the fly, without the n × p copy of
/// [`Dataset::lagged`]: the same columns in the same order and the same row order, each value
/// looked up in the per-time-step storage. It implements [`ColumnSource`], so
/// [`adacred_causal::FisherZ::from_source`] builds a Fisher-z test bit-identical to
/// `FisherZ::new(&dataset.lagged()?)` while allocating only one index per transition and the
/// p × p covariance ("beyond the loaded data, FullCI needs O(p²)").
///
/// ```
/// use adacred_causal::{CiTest, FisherZ, Var};
/// use adacred_synthetic::{Generator, GeneratorConfig};
/// let mut cfg = GeneratorConfig::default();
/// cfg.episodes.n_episodes = 3;
/// let ds = Generator::new(&cfg).unwrap().generate().unwrap();
/// let on_the_fly = FisherZ::from_source(&ds.lagged_rows().unwrap()).unwrap();
/// let copied = FisherZ::new(&ds.lagged().unwrap()).unwrap();
/// assert_eq!(on_the_fly, copied); // same covariance, bit for bit
/// ```
#[derive(Debug, Clone)]
pub struct LaggedRows<'a> {
    ds: &'a Dataset,
    columns: Vec<Var>,
    /// Storage row of t-1 for each transition (t is the next row).
    prev: Vec<usize>,
}

/// Where a lagged-view column lives in the per-time-step storage.
enum Source {
    Latent(usize),
    Action(usize),
    Reward,
}

impl LaggedRows<'_> {
    /// Number of transitions (rows).
    pub fn n(&self) -> usize {
        self.prev.len()
    }
    /// Number of latents.
    pub fn d(&self) -> usize {
        self.ds.d()
    }
    /// Number of action dimensions.
    pub fn m(&self) -> usize {
        self.ds.m()
    }

    /// (storage, row offset 0 = t-1 / 1 = t) of column `j`, in the order of [`Dataset::lagged`].
    fn locate(&self, j: usize) -> (Source, usize) {
        let (d, m) = (self.ds.d(), self.ds.m());
        match j {
            j if j < d => (Source::Latent(j), 0),
            j if j < d + m => (Source::Action(j - d), 0),
            j if j == d + m => (Source::Reward, 0),
            j if j < 2 * d + m + 1 => (Source::Latent(j - d - m - 1), 1),
            _ => (Source::Reward, 1),
        }
    }

    /// The values of column `j` for the transitions in `rows`, in row order.
    fn values(&self, j: usize, rows: Range<usize>) -> impl Iterator<Item = f64> + '_ {
        let (src, off) = self.locate(j);
        let (d, m) = (self.ds.d(), self.ds.m());
        let (store, stride, k) = match src {
            Source::Latent(i) => (self.ds.latents(), d, i),
            Source::Action(k) => (self.ds.actions(), m, k),
            Source::Reward => (self.ds.rewards(), 1, 0),
        };
        self.prev[rows]
            .iter()
            .map(move |&r| store[(r + off) * stride + k])
    }
}

impl ColumnSource for LaggedRows<'_> {
    fn columns(&self) -> &[Var] {
        &self.columns
    }
    fn n_rows(&self) -> usize {
        self.prev.len()
    }
    fn column_sum(&self, j: usize) -> f64 {
        self.values(j, 0..self.n()).sum::<f64>()
    }
    fn column_is_constant(&self, j: usize) -> bool {
        let mut it = self.values(j, 0..self.n());
        match it.next() {
            None => true,
            Some(first) => it.all(|v| v == first),
        }
    }
    fn extend_centered(&self, j: usize, rows: Range<usize>, shift: f64, out: &mut Vec<f64>) {
        out.extend(self.values(j, rows).map(|x| x - shift));
    }
}

impl Dataset {
    /// One row per transition t-1 → t (within episodes), columns in this order:
    /// g_0..g_{d-1}@-1, a_0..a_{m-1}@-1, r@-1 (the lagged slice L_{t-1}), then the targets
    /// g_0..g_{d-1}@0, r@0. Episode ids are kept per row for splits.
    ///
    /// # Complexity
    /// O(n·p) copies into column-major storage.
    ///
    /// # Errors
    /// [`adacred_causal::CausalError::Data`] (wrapped) if there is no transition at all.
    ///
    /// ```
    /// use adacred_causal::Var;
    /// use adacred_synthetic::{Generator, GeneratorConfig};
    /// let mut cfg = GeneratorConfig::default();
    /// cfg.episodes.n_episodes = 2;
    /// let ds = Generator::new(&cfg).unwrap().generate().unwrap();
    /// let x = ds.lagged().unwrap();
    /// assert_eq!(x.n(), ds.n_transitions());
    /// // row 0 is the transition 0 -> 1 of the first episode
    /// assert_eq!(x.column(Var::g(3, -1)).unwrap()[0], ds.episode(0).g(0)[3]);
    /// assert_eq!(x.column(Var::g(3, 0)).unwrap()[0], ds.episode(0).g(1)[3]);
    /// assert_eq!(x.column(Var::r(0)).unwrap()[0], ds.episode(0).r(1));
    /// ```
    pub fn lagged(&self) -> Result<LaggedData> {
        self.lagged_impl(false)
    }

    /// As [`Dataset::lagged`], plus the current actions a_0..a_{m-1}@0 as extra columns (for
    /// checking behavior-policy edges g_t → a_t, which the targets exclude).
    ///
    /// # Errors
    /// As [`Dataset::lagged`].
    pub fn lagged_with_actions(&self) -> Result<LaggedData> {
        self.lagged_impl(true)
    }

    /// Discounted returns-to-go aligned with the rows of [`Dataset::lagged`]: for the transition
    /// into slice t, R̂_t = Σ_{k>t} γ^{k−t−1} r_k (the return earned after slice t, the target of
    /// the direct credit route). Truncated at the episode end.
    ///
    /// # Errors
    /// `InvalidConfig` naming `gamma` unless 0 < γ ≤ 1.
    pub fn lagged_returns_to_go(&self, gamma: f64) -> Result<Vec<f64>> {
        if !(gamma > 0.0 && gamma <= 1.0) {
            return Err(crate::SynthError::config("gamma", gamma, "0 < gamma <= 1"));
        }
        let rtg = self.returns_to_go(gamma)?;
        let mut out = Vec::with_capacity(self.n_transitions());
        for e in self.episodes() {
            out.extend_from_slice(&rtg[e.start + 1..e.start + e.len]);
        }
        Ok(out)
    }

    /// The lagged view of [`Dataset::lagged`] without copying it: see [`LaggedRows`].
    ///
    /// # Complexity
    /// O(n) (one storage index per transition).
    ///
    /// # Errors
    /// As [`Dataset::lagged`]: [`CausalError::Data`] (wrapped) if there is no transition.
    pub fn lagged_rows(&self) -> Result<LaggedRows<'_>> {
        let columns = lagged_columns(self.d(), self.m());
        let mut prev = Vec::with_capacity(self.n_transitions());
        for e in self.episodes() {
            prev.extend((1..e.len).map(|t| e.start + t - 1));
        }
        if prev.is_empty() {
            return Err(CausalError::Data("no transitions (n = 0)".into()).into());
        }
        Ok(LaggedRows {
            ds: self,
            columns,
            prev,
        })
    }

    fn lagged_impl(&self, current_actions: bool) -> Result<LaggedData> {
        let (d, m) = (self.d(), self.m());
        let mut columns = lagged_columns(d, m);
        if current_actions {
            columns.extend((0..m).map(|k| Var::a(k, 0)));
        }
        let n = self.n_transitions();
        let p = columns.len();
        let mut data = vec![0.0; n * p];
        let mut episode = Vec::with_capacity(n);
        let (g, a, r) = (self.latents(), self.actions(), self.rewards());
        let mut row = 0;
        for e in self.episodes() {
            for t in 1..e.len {
                let (prev, cur) = (e.start + t - 1, e.start + t);
                let mut j = 0;
                let mut put = |v: f64| {
                    data[j * n + row] = v;
                    j += 1;
                };
                for i in 0..d {
                    put(g[prev * d + i]);
                }
                for k in 0..m {
                    put(a[prev * m + k]);
                }
                put(r[prev]);
                for i in 0..d {
                    put(g[cur * d + i]);
                }
                put(r[cur]);
                if current_actions {
                    for k in 0..m {
                        put(a[cur * m + k]);
                    }
                }
                episode.push(e.id);
                row += 1;
            }
        }
        Ok(LaggedData::new(
            columns,
            data,
            episode,
            d,
            m,
            self.action_levels(),
        )?)
    }
}

/// The moments of the lagged view of a trajectories file (or a dataset directory's
/// trajectories), computed while the file streams past: memory holds a few blocks of rows and
/// the p × p covariance, never the data, so a covariance-based test (Fisher-z, Student-t) runs
/// on files larger than RAM (corrected Theorem 2 needs nothing else).
#[derive(Debug, Clone)]
pub struct LaggedMoments {
    /// Columns in the order of [`Dataset::lagged`]: g@-1, a@-1, r@-1, g@0, r@0.
    pub columns: Vec<Var>,
    /// Moments of those columns over all transitions, of the blocks FullCI reads
    /// ([`CovAccumulator::targets_from`]: not the covariances between two targets), equal to
    /// rounding to [`adacred_causal::ci::covariance::scale_free_moments_of`] of the loaded
    /// dataset's [`Dataset::lagged_rows`], and bit-identical for the CSV and the NPY.
    pub moments: Moments,
    /// Number of latents.
    pub d: usize,
    /// Number of action dimensions.
    pub m: usize,
    /// Number of episodes.
    pub episodes: usize,
    /// The true masks, when `masks.json` is in the dataset directory.
    pub masks: Option<Masks>,
    /// The trajectories file that was read.
    pub file: PathBuf,
    /// The variables' names: canonical (`g0…`, `a0…`, `r`), or the user's read through a
    /// [`Schema`] ([`LaggedMoments::read_with_schema`]).
    pub names: VarNames,
    /// The file's columns the schema did not name (none for a canonical file).
    pub ignored: Vec<String>,
}

/// The lagged columns for d latents and m actions ([`Dataset::lagged`] order).
fn lagged_columns(d: usize, m: usize) -> Vec<Var> {
    let mut columns: Vec<Var> = (0..d).map(|i| Var::g(i, -1)).collect();
    columns.extend((0..m).map(|k| Var::a(k, -1)));
    columns.push(Var::r(-1));
    columns.extend((0..d).map(|i| Var::g(i, 0)));
    columns.push(Var::r(0));
    columns
}

/// Turns validated per-time-step rows (episode, t, g.., a.., r) into blocks of lagged rows.
struct LaggedBlocks {
    d: usize,
    m: usize,
    p: usize,
    rows: usize,
    prev: Vec<f64>,
    prev_episode: Option<f64>,
    block: Vec<f64>,
    fill: usize,
}

impl LaggedBlocks {
    fn new(d: usize, m: usize) -> Self {
        let p = 2 * d + m + 2;
        let rows = block_rows(p);
        LaggedBlocks {
            d,
            m,
            p,
            rows,
            prev: Vec::with_capacity(d + m + 1),
            prev_episode: None,
            block: vec![0.0; rows * p],
            fill: 0,
        }
    }

    /// Adds one row; says when the block is full ([`LaggedBlocks::take`] it then).
    fn row(&mut self, v: &[f64]) -> Option<()> {
        let (d, m, p) = (self.d, self.m, self.p);
        let cur = &v[2..];
        let mut out = None;
        if self.prev_episode == Some(v[0]) {
            let at = self.fill * p;
            let dst = &mut self.block[at..at + p];
            dst[..d + m + 1].copy_from_slice(&self.prev);
            dst[d + m + 1..d + m + 1 + d].copy_from_slice(&cur[..d]);
            dst[p - 1] = cur[d + m];
            self.fill += 1;
            if self.fill == self.rows {
                out = Some(());
            }
        }
        self.prev.clear();
        self.prev.extend_from_slice(cur);
        self.prev_episode = Some(v[0]);
        out
    }

    /// The block filled so far (row-major, `fill` rows), if any rows are in it; a spare buffer
    /// from `spare` (blocks already reduced) takes its place when one is there.
    fn take(&mut self, spare: Option<Vec<f64>>) -> Option<(Vec<f64>, usize)> {
        let len = self.fill;
        if len == 0 {
            return None;
        }
        let full = self.rows * self.p;
        let next = match spare {
            Some(b) if b.len() == full => b,
            _ => vec![0.0; full],
        };
        let mut block = std::mem::replace(&mut self.block, next);
        block.truncate(len * self.p);
        self.fill = 0;
        Some((block, len))
    }
}

impl LaggedMoments {
    /// Streams `path` — a dataset directory (its `trajectories.npy`, else its
    /// `trajectories.csv`, checked against `manifest.json`, with `masks.json` as the truth when
    /// present), a trajectories `.npy` (with its `.columns.json`) or a `.csv` — validating every
    /// row as the loaders do, and accumulates the covariance of the lagged rows. A reader
    /// thread parses while the blocks of the previous batch are reduced in parallel. A column
    /// of extreme scale (variance outside [1.2e-271, 8.5e270]) costs a second pass
    /// ([`Moments::extreme_scales`]).
    ///
    /// # Errors
    /// Every error of [`Dataset::load`] for the same path (file, line, column); a trajectories
    /// file whose SHA-256 differs from the manifest's; [`SynthError::Causal`] with fewer than 2
    /// transitions.
    ///
    /// # Complexity
    /// O(n·p²/2) flops, O(threads · 32 MB + p²) memory, one pass over the file.
    ///
    /// ```
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// use adacred_causal::ci::covariance::scale_free_moments_of;
    /// use adacred_synthetic::{Dataset, Generator, GeneratorConfig, LaggedMoments};
    /// let mut cfg = GeneratorConfig::default();
    /// cfg.episodes.n_episodes = 3;
    /// let ds = Generator::new(&cfg)?.generate()?;
    /// let dir = tempfile::tempdir()?;
    /// ds.write_dir(dir.path())?;
    /// let streamed = LaggedMoments::read(dir.path())?;
    /// let (loaded, _) = scale_free_moments_of(&ds.lagged_rows()?)?;
    /// // g1@-1 with g0@0: one of the blocks FullCI reads, equal to rounding
    /// let (i, j) = (1, ds.d() + ds.m() + 1);
    /// assert!((streamed.moments.cov[(i, j)] - loaded.cov[(i, j)]).abs() < 1e-12);
    /// assert_eq!(streamed.moments.targets_from, Some(ds.d() + ds.m() + 1));
    /// assert_eq!(streamed.masks.as_ref(), ds.masks());
    /// # Ok(()) }
    /// ```
    pub fn read(path: &Path) -> Result<LaggedMoments> {
        LaggedMoments::read_with_progress(path, &|_, _| {})
    }

    /// [`LaggedMoments::read`], calling `progress(rows_read, total_rows)` after every block
    /// of rows (`total_rows` is known for an NPY, `None` for a CSV; a second pass over data
    /// with extreme scales counts again from 0).
    ///
    /// # Errors
    /// As [`LaggedMoments::read`].
    pub fn read_with_progress(
        path: &Path,
        progress: &(dyn Fn(u64, Option<u64>) + Sync),
    ) -> Result<LaggedMoments> {
        let (file, expected, masks) = if path.is_dir() {
            let npy = path.join(names::NPY);
            let csv = path.join(names::CSV);
            let file = if npy.exists() {
                npy
            } else if csv.exists() {
                csv
            } else {
                // the loader's message for a directory without trajectories
                return Err(Dataset::read_dir(path)
                    .err()
                    .unwrap_or_else(|| SynthError::io(path, "not a dataset directory")));
            };
            let name = file
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or_default()
                .to_string();
            // the file read is hashed as it streams; its twin in the other format is not read
            let manifest = check_manifest_hashing(path, &[names::CSV, names::NPY])?;
            let expected = manifest.and_then(|m| {
                m.files
                    .into_iter()
                    .find(|e| e.name == name)
                    .map(|e| e.sha256)
            });
            let masks_path = path.join(names::MASKS);
            let masks: Option<Masks> = match std::fs::read_to_string(&masks_path) {
                Ok(s) => Some(crate::io::parse_json(&masks_path, &s)?),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
                Err(e) => return Err(SynthError::io(&masks_path, e)),
            };
            (file, expected, masks)
        } else {
            if !path.exists() {
                return Err(SynthError::io(path, "no such file or directory"));
            }
            (path.to_path_buf(), None, None)
        };
        let source = match file.extension().and_then(|e| e.to_str()) {
            Some("csv") => FileSource::Csv,
            Some("npy") => FileSource::Npy,
            _ => {
                return Err(SynthError::config(
                    "data",
                    file.display(),
                    "a dataset directory, a .csv or a .npy trajectories file",
                ));
            }
        };
        let first = two_passes(&file, source, expected.is_some(), progress);
        if let Some(want) = &expected {
            let streamed = match &first {
                Ok(pass) => pass.digest.clone(),
                _ => None,
            };
            crate::io::dir::check_digest(&file, streamed, want)?;
        }
        let Pass {
            moments,
            d,
            m,
            episodes,
            ..
        } = first?;
        if let Some(t) = &masks
            && (t.d() != d || t.m() != m)
        {
            return Err(SynthError::Format {
                file: path.join(names::MASKS),
                line: 0,
                column: "-".into(),
                message: format!(
                    "masks for d = {}, m = {}, but the trajectories have d = {d}, m = {m}",
                    t.d(),
                    t.m()
                ),
            });
        }
        Ok(LaggedMoments {
            columns: lagged_columns(d, m),
            moments,
            d,
            m,
            episodes,
            masks,
            file,
            names: VarNames::canonical(d, m),
            ignored: Vec::new(),
        })
    }

    /// Streams the user's trajectories file (a `.csv` with a header, or a `.npy` with its
    /// `<stem>.columns.json`) through `schema`, as [`Dataset::load_with_schema`] reads it —
    /// every row validated, errors naming the user's column — and accumulates the covariance
    /// of the lagged rows as [`LaggedMoments::read`] does: memory holds blocks of rows, never
    /// the file. The user's names are kept ([`LaggedMoments::names`]); no truth is attached.
    /// `progress` as for [`LaggedMoments::read_with_progress`].
    ///
    /// # Errors
    /// As [`Dataset::load_with_schema`]; [`SynthError::Causal`] with fewer than 2 transitions.
    ///
    /// ```
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// use adacred_synthetic::{LaggedMoments, Schema};
    /// let dir = tempfile::tempdir()?;
    /// let file = dir.path().join("shop.csv");
    /// std::fs::write(&file, "day,price,profit\n0,1.0,2.0\n1,1.5,2.5\n2,0.5,2.0\n3,1.2,1.0\n")?;
    /// let schema = Schema::from_flags(Some("price"), None, Some("profit"), None, None)?.unwrap();
    /// let lm = LaggedMoments::read_with_schema(&file, &schema, &|_, _| {})?;
    /// assert_eq!((lm.n(), lm.d, lm.m), (3, 1, 0));
    /// assert_eq!(lm.names.all(), ["price", "profit"]);
    /// assert_eq!(lm.ignored, ["day"]);
    /// # Ok(()) }
    /// ```
    pub fn read_with_schema(
        path: &Path,
        schema: &Schema,
        progress: &(dyn Fn(u64, Option<u64>) + Sync),
    ) -> Result<LaggedMoments> {
        let pass = two_passes(path, FileSource::Schema(schema), false, progress)?;
        let (d, m) = (pass.d, pass.m);
        Ok(LaggedMoments {
            columns: lagged_columns(d, m),
            moments: pass.moments,
            d,
            m,
            episodes: pass.episodes,
            masks: None,
            file: path.to_path_buf(),
            names: schema.var_names()?,
            ignored: pass.ignored,
        })
    }

    /// Number of transitions (lagged rows).
    pub fn n(&self) -> usize {
        self.moments.n
    }
}

/// How a trajectories file is read: canonical columns, or the user's through a schema.
#[derive(Clone, Copy)]
enum FileSource<'a> {
    Csv,
    Npy,
    Schema(&'a Schema),
}

/// What one pass over a trajectories file found.
struct Pass {
    moments: Moments,
    d: usize,
    m: usize,
    episodes: usize,
    /// SHA-256 of the file, when asked for.
    digest: Option<String>,
    /// Columns a schema did not name.
    ignored: Vec<String>,
}

/// The covariance of a file's lagged rows in one pass, and in a second one when a column's
/// scale is extreme ([`Moments::extreme_scales`]); the digest is the first pass's.
fn two_passes(
    file: &Path,
    source: FileSource<'_>,
    hash: bool,
    progress: &(dyn Fn(u64, Option<u64>) + Sync),
) -> Result<Pass> {
    // FullCI reads each target's covariance with the lagged slice, never two targets'
    let lagged_only = |p: usize, targets: usize| CovAccumulator::new(p).targets_from(p - targets);
    // an NPY's row count is in its header; a CSV's is known only at the end
    let total = if file.extension().is_some_and(|e| e == "npy") {
        crate::io::npy::npy_layout(file)
            .ok()
            .map(|(rows, ..)| rows as u64)
    } else {
        None
    };
    let mut pass = stream_pass(file, source, |p, t| Ok(lagged_only(p, t)), hash, &|rows| {
        progress(rows, total)
    })?;
    if let Some(scale) = pass.moments.extreme_scales() {
        let again = stream_pass(
            file,
            source,
            |p, t| Ok(lagged_only(p, t).scaled(scale.clone())?),
            false,
            &|rows| progress(rows, total),
        )?;
        // `scaled` records the magnitudes of the values as given, as the first pass did
        pass.moments = again.moments;
    }
    Ok(pass)
}

/// One pass over a trajectories file.
fn stream_pass(
    file: &Path,
    source: FileSource<'_>,
    make: impl Fn(usize, usize) -> Result<CovAccumulator>,
    hash: bool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Pass> {
    use std::sync::mpsc::sync_channel;
    // blocks travel with the number of target columns (d + 1) of their layout; one queued block
    // per thread is enough to start the next batch as soon as one is reduced (the accumulator
    // flushes one block per thread), and every block in flight is a buffer of fresh pages
    let (tx, rx) = sync_channel::<(Vec<f64>, usize, usize)>(rayon::current_num_threads());
    // reduced blocks' buffers go back to the reader, so pages are not allocated (and zeroed)
    // per block
    let (spare_tx, spare_rx) = std::sync::mpsc::channel::<Vec<f64>>();
    std::thread::scope(|scope| {
        type Read = (usize, usize, usize, Option<String>, Vec<String>);
        let reader = scope.spawn(move || -> Result<Read> {
            let mut hasher = hash.then(sha2::Sha256::default);
            let mut blocks: Option<LaggedBlocks> = None;
            let mut each = |asm: &crate::io::rows::Assembler, v: &[f64]| -> Result<()> {
                let b = blocks.get_or_insert_with(|| {
                    let (d, m) = asm.dims();
                    LaggedBlocks::new(d, m)
                });
                if b.row(v).is_some() {
                    progress(asm.rows() as u64);
                    let (full, len) = b.take(spare_rx.try_recv().ok()).expect("a full block");
                    tx.send((full, len, b.d + 1)).map_err(|_| {
                        SynthError::io(file, "the covariance stopped reading (an earlier error)")
                    })?;
                }
                Ok(())
            };
            let (asm, ignored) = match source {
                FileSource::Csv => (
                    crate::io::csv::scan_csv(file, None, false, hasher.as_mut(), &mut each)?,
                    Vec::new(),
                ),
                FileSource::Npy => (
                    crate::io::npy::scan_npy(file, None, false, hasher.as_mut(), &mut each)?,
                    Vec::new(),
                ),
                // a user's file has no manifest to check a digest against
                FileSource::Schema(schema) => {
                    crate::io::schema::scan_schema(file, schema, false, &mut each)?
                }
            };
            let (d, m) = asm.dims();
            if let Some((last, len)) = blocks.as_mut().and_then(|b| b.take(None)) {
                tx.send((last, len, d + 1)).map_err(|_| {
                    SynthError::io(file, "the covariance stopped reading (an earlier error)")
                })?;
            }
            drop(tx);
            Ok((
                d,
                m,
                asm.episodes().len(),
                hasher.map(crate::io::atomic::sha256_hex),
                ignored,
            ))
        });
        let mut acc: Option<CovAccumulator> = None;
        let mut failed: Option<SynthError> = None;
        for (block, len, targets) in rx.iter() {
            if acc.is_none() {
                match make(block.len() / len, targets) {
                    Ok(a) => acc = Some(a),
                    Err(e) => {
                        failed = Some(e);
                        break;
                    }
                }
            }
            if let Some(a) = acc.as_mut() {
                if let Err(e) = a.push_rows(block, len) {
                    failed = Some(e.into());
                    break;
                }
                while let Some(b) = a.spare_block() {
                    // the reader may have finished: a spare it never takes is just dropped
                    let _ = spare_tx.send(b);
                }
            }
        }
        // after an error above the reader must not wait on a full channel that nobody drains:
        // with the receiver gone its next send fails and ends it with an error
        drop(rx);
        let read = reader
            .join()
            .map_err(|_| SynthError::io(file, "the reader thread panicked"))?;
        if let Some(e) = failed {
            return Err(e);
        }
        let (d, m, episodes, digest, ignored) = read?;
        let acc = match acc {
            Some(a) => a,
            None => make(2 * d + m + 2, d + 1)?,
        };
        // too few transitions is a property of this file: name it
        let moments = acc.finish().map_err(|e| SynthError::InFile {
            file: file.to_path_buf(),
            error: Box::new(e.into()),
        })?;
        Ok(Pass {
            moments,
            d,
            m,
            episodes,
            digest,
            ignored,
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::dir::TrajectoryFormat;
    use crate::{Generator, GeneratorConfig};

    #[test]
    fn a_reducer_that_fails_ends_the_pass_with_its_error() {
        // 300 episodes × 101 steps: 30 000 lagged rows, four 8192-row blocks, more than one
        // reducing thread's channel (2 blocks) and the reader's own block hold. A reader whose
        // blocks nobody takes would wait on the full channel for ever; with the receiver
        // dropped its send fails and the pass returns the reducer's error
        let mut cfg = GeneratorConfig::default();
        cfg.episodes.n_episodes = 300;
        cfg.episodes.horizon = 101;
        let ds = Generator::new(&cfg).unwrap().generate().unwrap();
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("d");
        ds.write_dir_as(&dir, TrajectoryFormat::Npy).unwrap();
        let file = dir.join(names::NPY);
        let p = 2 * ds.d() + ds.m() + 2;
        assert_eq!(ds.n_transitions(), 30_000);
        assert!(
            ds.n_transitions() > 3 * block_rows(p),
            "more blocks than the channel and the reader hold"
        );
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let err = pool
            .install(|| {
                stream_pass(
                    &file,
                    FileSource::Npy,
                    |_, _| Err(SynthError::io("reducer", "refused")),
                    false,
                    &|_| {},
                )
            })
            .err()
            .expect("the failing reducer's error");
        assert!(err.to_string().contains("refused"), "{err}");
    }
}
