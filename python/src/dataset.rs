//! `adacred.Dataset`, `adacred.generate`, `adacred.load`, `adacred.default_config`: the
//! generator and dataset I/O of `adacred-synthetic`, as `adacred generate` calls them
//! (`src/cli/generate.rs`).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use adacred_causal::g_min;
use adacred_synthetic::io::npy::npy_rows;
use adacred_synthetic::{
    Dataset as SynthDataset, Generator, GeneratorConfig, InitialState, Schema, StructureSource,
    TrajectoryFormat,
};
use anyhow::Context;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyDict;

use crate::convert::{as_path, from_json, masks_arg, masks_to_py, schema_arg, to_json};
use crate::errors::{bad, detached, guarded, raise};

/// Trajectories of a latent MDP with their truth when known: what `adacred generate` writes
/// into a dataset directory, held in memory.
///
/// Rows are per time step: row t of an episode holds (g_t, a_t, r_t) in paper indexing — the
/// transition from slice t-1 produces g_t and r_t, so r_t and g_t are siblings and (s_t, a_t,
/// r_t, s_{t+1}) of the usual RL tuple is (g_t, a_t, r_{t+1}, g_{t+1}).
///
/// Attributes: `trajectories` (numpy float64, rows × (2 + d + m + 1), the columns of
/// trajectories.csv), `columns`, `masks` (dict of numpy int arrays or None), `observations`
/// (numpy or None), `g_min` (list[int] or None), `d`, `m`, `n_rows`, `n_episodes`,
/// `n_transitions`, `var_names`, `config` (dict or None). Methods: `save(path)`,
/// `Dataset.from_array(array, columns=..., schema=...)`.
#[pyclass(frozen, module = "adacred")]
pub struct Dataset {
    pub inner: Arc<SynthDataset>,
    trajectories: PyOnceLock<Py<PyAny>>,
}

impl Dataset {
    pub fn new(ds: SynthDataset) -> Self {
        Dataset {
            inner: Arc::new(ds),
            trajectories: PyOnceLock::new(),
        }
    }
}

/// The trajectory table as `trajectories.npy` holds it, built by the NPY writer's own row
/// function (`io::npy::npy_rows`), so the values are the file's bit for bit.
fn trajectory_table(ds: &SynthDataset) -> (usize, usize, Vec<f64>) {
    let (d, m) = (ds.d(), ds.m());
    let cols = d + m + 3;
    let mut values = Vec::with_capacity(ds.n_rows() * cols);
    let mut buf = Vec::new();
    for e in ds.iter_episodes() {
        buf.clear();
        npy_rows(
            &mut buf,
            &e.info,
            e.latents(),
            e.actions(),
            e.rewards(),
            d,
            m,
        );
        values.extend(
            buf.chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))),
        );
    }
    (ds.n_rows(), cols, values)
}

/// A read-only 2-D float64 numpy array.
fn readonly_matrix(
    py: Python<'_>,
    rows: usize,
    cols: usize,
    values: Vec<f64>,
) -> PyResult<Py<PyAny>> {
    let a = Array2::from_shape_vec((rows, cols), values).map_err(raise)?;
    let arr = a.into_pyarray(py).into_any();
    arr.getattr("flags")?.setattr("writeable", false)?;
    Ok(arr.unbind())
}

#[pymethods]
impl Dataset {
    /// The trajectory table, numpy float64 of shape (rows, 2 + d + m + 1): the columns
    /// `episode, t, g0…, a0…, r` of trajectories.csv / trajectories.npy, equal bit for bit to
    /// what `adacred generate` writes for the same config and seed. Read-only (copy it to edit).
    #[getter]
    fn trajectories(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        guarded(|| {
            self.trajectories
                .get_or_try_init(py, || {
                    let ds = self.inner.clone();
                    let (rows, cols, values) = detached(py, move || Ok(trajectory_table(&ds)))?;
                    readonly_matrix(py, rows, cols, values)
                })
                .map(|a| a.clone_ref(py))
        })
    }

    /// Column names of `trajectories`: `["episode", "t", g…, a…, r]`, the variables by their
    /// display names (`g0…`, `a0…`, `r`, or the user's columns when read through a schema).
    #[getter]
    fn columns(&self) -> Vec<String> {
        let mut out = vec!["episode".to_string(), "t".to_string()];
        out.extend(self.inner.var_names().all().iter().map(|s| s.to_string()));
        out
    }

    /// The variables' display names in `[g…, a…, r]` order (Tigramite's `var_names`).
    #[getter]
    fn var_names(&self) -> Vec<String> {
        self.inner
            .var_names()
            .all()
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    /// The true masks (dict of numpy int64 arrays, masks.json names: g_to_g, a_to_g, r_to_g,
    /// g_to_r, a_to_r, g_to_o, and policy when there is one), or None for data without truth.
    #[getter]
    fn masks<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        guarded(|| self.inner.masks().map(|m| masks_to_py(py, m)).transpose())
    }

    /// The stored observations (patches or linear mixing), numpy float64 (rows, dim), or None
    /// (identity observations are not stored).
    #[getter]
    fn observations(&self, py: Python<'_>) -> PyResult<Option<Py<PyAny>>> {
        guarded(|| {
            self.inner
                .observations()
                .map(|o| {
                    let dim = o.layout.dim;
                    readonly_matrix(py, o.data.len() / dim.max(1), dim, o.data.clone())
                })
                .transpose()
        })
    }

    /// g^min of the true masks (latents with a directed path to r), or None without truth.
    #[getter]
    fn g_min(&self) -> Option<Vec<usize>> {
        self.inner.masks().map(g_min)
    }

    /// Number of latents d.
    #[getter]
    fn d(&self) -> usize {
        self.inner.d()
    }

    /// Number of action dimensions m (1 for discrete actions).
    #[getter]
    fn m(&self) -> usize {
        self.inner.m()
    }

    /// K for discrete actions with K levels, else None.
    #[getter]
    fn action_levels(&self) -> Option<usize> {
        self.inner.action_levels()
    }

    /// Total rows (time steps).
    #[getter]
    fn n_rows(&self) -> usize {
        self.inner.n_rows()
    }

    /// Number of episodes.
    #[getter]
    fn n_episodes(&self) -> usize {
        self.inner.n_episodes()
    }

    /// Number of transitions t-1 -> t (rows of the lagged view FullCI reads).
    #[getter]
    fn n_transitions(&self) -> usize {
        self.inner.n_transitions()
    }

    /// The generator config as a dict (config.json), or None for data without one.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        guarded(|| {
            self.inner
                .config()
                .map(|c| {
                    let v: serde_json::Value =
                        serde_json::from_str(&c.to_json_pretty()).map_err(raise)?;
                    from_json(py, &v)
                })
                .transpose()
        })
    }

    /// Writes the dataset directory `adacred generate --out path` writes (config.json,
    /// masks.json, weights.json, trajectories.csv / .npy, episodes.json, manifest.json …),
    /// atomically. `format`: "csv", "npy" or "both". `force=True` replaces a dataset in a
    /// non-empty directory (only files adacred writes are replaced or removed). Returns the
    /// names of other files kept in the directory.
    #[pyo3(signature = (path, format = "both", force = false))]
    fn save(
        &self,
        py: Python<'_>,
        path: &Bound<'_, PyAny>,
        format: &str,
        force: bool,
    ) -> PyResult<Vec<String>> {
        guarded(|| {
            let out =
                as_path(path)?.ok_or_else(|| bad("save: path must be a str or os.PathLike"))?;
            let format = match format {
                "csv" => TrajectoryFormat::Csv,
                "npy" => TrajectoryFormat::Npy,
                "both" => TrajectoryFormat::Both,
                other => {
                    return Err(bad(format!(
                        "save: format `{other}`: allowed csv, npy, both"
                    )));
                }
            };
            let ds = self.inner.clone();
            detached(py, move || {
                let kept = adacred_synthetic::io::dir::prepare_out_dir(&out, force)?;
                ds.write_dir_as(&out, format)?;
                Ok(kept)
            })
        })
    }

    /// A dataset from a numpy array (or anything `numpy.asarray` takes, e.g. a pandas
    /// DataFrame, whose column names are used when `columns` is None).
    ///
    /// `columns`: one name per array column. Without `schema` they must be the canonical
    /// `episode, t, g0…, a0…, r`; with `schema` (a dict `{"episode": COL?, "t": COL?, "g":
    /// [COL…], "a": [COL…], "r": COL}` or a schema JSON path) any order and names, the user's
    /// names kept as `var_names` (episode absent: one episode; t absent: row order). Rows are
    /// validated as a trajectories file's are; errors name the row and column.
    #[staticmethod]
    #[pyo3(signature = (array, columns = None, schema = None))]
    fn from_array(
        py: Python<'_>,
        array: &Bound<'_, PyAny>,
        columns: Option<Vec<String>>,
        schema: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Dataset> {
        guarded(|| {
            let schema = schema.map(schema_arg).transpose()?;
            dataset_from_array(py, array, columns, schema)
        })
    }

    fn __len__(&self) -> usize {
        self.inner.n_rows()
    }

    fn __repr__(&self) -> String {
        let ds = &self.inner;
        format!(
            "adacred.Dataset(d={}, m={}, episodes={}, rows={}, truth={})",
            ds.d(),
            ds.m(),
            ds.n_episodes(),
            ds.n_rows(),
            if ds.masks().is_some() { "yes" } else { "no" }
        )
    }
}

/// A dataset from an array-like and its column names, through
/// [`SynthDataset::from_table`] (the schema mapping of `--schema`, or canonical columns).
fn dataset_from_array(
    py: Python<'_>,
    array: &Bound<'_, PyAny>,
    columns: Option<Vec<String>>,
    schema: Option<Schema>,
) -> PyResult<Dataset> {
    let columns = match columns {
        Some(c) => c,
        None if array.hasattr("columns")? && array.hasattr("to_numpy")? => {
            let cols = array.getattr("columns")?;
            let mut out = Vec::new();
            for c in cols.try_iter()? {
                out.push(c?.str()?.extract::<String>()?);
            }
            out
        }
        None => {
            return Err(bad(
                "an array needs columns=[...]: one name per column (canonical \"episode\", \
                 \"t\", \"g0\", …, \"a0\", …, \"r\", or any names with schema=)",
            ));
        }
    };
    let np = py.import("numpy")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    let arr = np
        .call_method("ascontiguousarray", (array,), Some(&kwargs))
        .map_err(|e| {
            bad(format!(
                "array: not convertible to a float64 numpy array: {e}"
            ))
        })?;
    let ndim: usize = arr.getattr("ndim")?.extract()?;
    if ndim != 2 {
        return Err(bad(format!(
            "array: expected a 2-D table (rows × columns), got {ndim} dimension(s)"
        )));
    }
    let arr: PyReadonlyArray2<'_, f64> = arr.extract()?;
    let shape = arr.shape().to_vec();
    if shape[1] != columns.len() {
        return Err(bad(format!(
            "columns: {} names for an array of {} columns",
            columns.len(),
            shape[1]
        )));
    }
    let values: Vec<f64> = arr.as_slice().map_err(raise)?.to_vec();
    let ds = detached(py, move || {
        Ok(SynthDataset::from_table("array", &columns, &values, schema.as_ref())?.dataset)
    })?;
    Ok(Dataset::new(ds))
}

/// The dataset a data argument names: a `Dataset`, a path (dataset directory or trajectories
/// CSV / NPY, with `schema` for the user's own columns), or an array-like with `columns`.
pub fn data_arg(
    py: Python<'_>,
    data: &Bound<'_, PyAny>,
    columns: Option<Vec<String>>,
    schema: Option<&Bound<'_, PyAny>>,
) -> PyResult<Arc<SynthDataset>> {
    if let Ok(ds) = data.cast::<Dataset>() {
        if columns.is_some() || schema.is_some() {
            return Err(bad(
                "columns= and schema= describe an array or a file; a Dataset already has its columns",
            ));
        }
        return Ok(ds.get().inner.clone());
    }
    let schema = schema.map(schema_arg).transpose()?;
    if let Some(path) = as_path(data)? {
        if columns.is_some() {
            return Err(bad(
                "columns= names an array's columns; a file has its header (use schema= to map it)",
            ));
        }
        return Ok(Arc::new(load_path(py, path, schema)?));
    }
    Ok(dataset_from_array(py, data, columns, schema)?.inner)
}

/// Loads a path as the CLI's `--data` (with `--schema`) does.
fn load_path(py: Python<'_>, path: PathBuf, schema: Option<Schema>) -> PyResult<SynthDataset> {
    detached(py, move || match schema {
        None => Ok(SynthDataset::load(&path)?),
        Some(s) => load_through_schema(&path, &s),
    })
}

/// [`SynthDataset::load_with_schema`]'s dataset, the error naming the file read.
pub(crate) fn load_through_schema(path: &Path, schema: &Schema) -> anyhow::Result<SynthDataset> {
    Ok(SynthDataset::load_with_schema(path, schema)
        .with_context(|| format!("data {} read through a schema", path.display()))?
        .dataset)
}

/// Loads a dataset: a directory written by `adacred generate` (or `Dataset.save`; the truth
/// comes along), or a trajectories .csv / .npy file with canonical columns, or — with `schema`
/// (a dict `{"episode": COL?, "t": COL?, "g": [COL…], "a": [COL…], "r": COL}` or a schema
/// JSON path) — the user's own CSV / NPY with any columns, as `adacred recover --data FILE
/// --schema S` reads it. Every row is validated; errors name the file, line and column.
#[pyfunction]
#[pyo3(signature = (path, schema = None))]
pub fn load(
    py: Python<'_>,
    path: &Bound<'_, PyAny>,
    schema: Option<&Bound<'_, PyAny>>,
) -> PyResult<Dataset> {
    guarded(|| {
        let p = as_path(path)?.ok_or_else(|| bad("load: path must be a str or os.PathLike"))?;
        let schema = schema.map(schema_arg).transpose()?;
        Ok(Dataset::new(load_path(py, p, schema)?))
    })
}

/// The embedded default generator config (what `adacred generate --print-default-config`
/// prints), as a dict: edit it and pass it as `generate(config=...)`.
#[pyfunction]
pub fn default_config(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    guarded(|| {
        let v: serde_json::Value =
            serde_json::from_str(&GeneratorConfig::default().to_json_pretty()).map_err(raise)?;
        from_json(py, &v)
    })
}

/// The keyword overrides of `generate`, named as the CLI's flags.
const OVERRIDES: [&str; 12] = [
    "d",
    "m",
    "distractors",
    "reward_parents",
    "density_gg",
    "r_to_g",
    "policy_edges",
    "episodes",
    "horizon",
    "burn_in",
    "noise_scale",
    "stationary",
];

/// Dense setup work refused without `no_cost_limit=True`: the CLI's limit
/// (`adacred generate`, `MAX_DENSE_FLOPS`: about 5 minutes of dense linear algebra).
const MAX_DENSE_FLOPS: f64 = 1e12;

/// The config `generate`'s arguments describe, as `adacred generate`'s `build_config` does:
/// the file / dict or the default, then the seed, the masks and the overrides.
fn build_config(
    config: Option<&Bound<'_, PyAny>>,
    seed: Option<u64>,
    masks: Option<&Bound<'_, PyAny>>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<GeneratorConfig> {
    let mut cfg = match config {
        None => GeneratorConfig::default(),
        Some(c) if c.is_instance_of::<PyDict>() => {
            let v = to_json(c, "config")?;
            GeneratorConfig::from_json(&v.to_string()).map_err(|e| bad(format!("config: {e}")))?
        }
        Some(c) => match as_path(c)? {
            Some(p) => GeneratorConfig::from_file(&p).map_err(raise)?,
            None => {
                return Err(bad(format!(
                    "config: expected a dict (see default_config()) or a config file path; got {}",
                    c.get_type().name()?
                )));
            }
        },
    };
    if let Some(s) = seed {
        cfg.seed = s;
    }
    if let Some(m) = masks {
        cfg.structure = match as_path(m)? {
            Some(path) if !m.is_instance_of::<PyDict>() => StructureSource::File { path },
            _ => StructureSource::Explicit {
                masks: masks_arg(m, "masks")?,
            },
        };
    }
    let Some(kw) = overrides else {
        cfg.validate().map_err(raise)?;
        return Ok(cfg);
    };
    for (k, v) in kw.iter() {
        let key: String = k.extract::<String>()?;
        if !OVERRIDES.contains(&key.as_str()) {
            return Err(bad(format!(
                "generate: unknown argument `{key}`; the overrides are {} (anything else: \
                 config=dict, see default_config())",
                OVERRIDES.join(", ")
            )));
        }
        let _ = v;
    }
    let get_usize = |k: &str| -> PyResult<Option<usize>> {
        kw.get_item(k)?
            .map(|v| {
                v.extract::<usize>()
                    .map_err(|_| bad(format!("generate: {k} = {v}: expected an integer >= 0")))
            })
            .transpose()
    };
    let get_f64 = |k: &str| -> PyResult<Option<f64>> {
        kw.get_item(k)?
            .map(|v| {
                v.extract::<f64>()
                    .map_err(|_| bad(format!("generate: {k} = {v}: expected a number")))
            })
            .transpose()
    };
    let sampler = [
        "d",
        "m",
        "distractors",
        "reward_parents",
        "density_gg",
        "r_to_g",
        "policy_edges",
    ];
    let mut sampler_given = false;
    for k in sampler {
        sampler_given |= kw.get_item(k)?.is_some();
    }
    match &mut cfg.structure {
        StructureSource::Sampled(s) => {
            if let Some(x) = get_usize("d")? {
                s.d = x;
            }
            if let Some(x) = get_usize("m")? {
                s.m = x;
            }
            if let Some(x) = get_usize("distractors")? {
                s.n_distractors = x;
            }
            if let Some(x) = get_usize("reward_parents")? {
                s.n_reward_parents = x;
            }
            if let Some(x) = get_f64("density_gg")? {
                s.density_gg = x;
            }
            if let Some(x) = get_usize("r_to_g")? {
                s.n_r_to_g = x;
            }
            if let Some(x) = get_usize("policy_edges")? {
                s.n_policy_edges = x;
            }
        }
        _ if sampler_given => {
            return Err(bad(
                "generate: d/m/distractors/reward_parents/density_gg/r_to_g/policy_edges need a \
                 sampled structure, not explicit masks",
            ));
        }
        _ => {}
    }
    if let Some(x) = get_f64("noise_scale")? {
        cfg.noise.latent_scale = x;
    }
    if let Some(x) = get_usize("episodes")? {
        cfg.episodes.n_episodes = x;
    }
    if let Some(x) = get_usize("horizon")? {
        cfg.episodes.horizon = x;
    }
    if let Some(x) = get_usize("burn_in")? {
        cfg.episodes.burn_in = x;
    }
    if let Some(v) = kw.get_item("stationary")?
        && v.is_truthy()?
    {
        cfg.episodes.initial = InitialState::Stationary;
    }
    cfg.validate().map_err(raise)?;
    Ok(cfg)
}

/// Generates a synthetic latent-MDP dataset with known masks, in memory: the same arrays
/// `adacred generate` writes for the same config and seed, bit for bit.
///
/// - `seed`: master seed (overrides the config's).
/// - `config`: a dict in the config.json schema (start from `default_config()`) or a config
///   file path (JSON, or TOML for .toml); default: the embedded default (d = 10, m = 2).
/// - `masks`: explicit masks (a dict in the masks.json schema or a masks.json path) instead of
///   the structure sampler.
/// - `**overrides`, named as the CLI's flags: `d`, `m`, `distractors`, `reward_parents`,
///   `density_gg`, `r_to_g`, `policy_edges` (the structure sampler), `episodes`, `horizon`,
///   `burn_in`, `noise_scale`, `stationary` (bool).
/// - `no_cost_limit`: run even when the setup's dense linear algebra is estimated above 1e12
///   flops (as `--no-cost-limit`).
///
/// Example: `ds = adacred.generate(seed=1, d=20, distractors=5, episodes=500)`.
#[pyfunction]
#[pyo3(signature = (seed = None, config = None, masks = None, no_cost_limit = false, **overrides))]
pub fn generate(
    py: Python<'_>,
    seed: Option<u64>,
    config: Option<&Bound<'_, PyAny>>,
    masks: Option<&Bound<'_, PyAny>>,
    no_cost_limit: bool,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<Dataset> {
    guarded(|| {
        let cfg = build_config(config, seed, masks, overrides)?;
        let ds = detached(py, move || {
            if !no_cost_limit
                && let Some(flops) = resolved_flops(&cfg)?
                && flops > MAX_DENSE_FLOPS
            {
                anyhow::bail!(
                    "the generator's setup needs up to ≈ {flops:.1e} flops of dense linear \
                     algebra (eigenvalues of the transition matrix, Riccati / Lyapunov \
                     equations); the limit is {MAX_DENSE_FLOPS:.0e}. Lower d, or pass \
                     no_cost_limit=True to run it anyway"
                );
            }
            Ok(Generator::new(&cfg)?.generate()?)
        })?;
        Ok(Dataset::new(ds))
    })
}

/// [`GeneratorConfig::dense_flops`] with a masks file read (its d decides the cost).
fn resolved_flops(cfg: &GeneratorConfig) -> anyhow::Result<Option<f64>> {
    Ok(match &cfg.structure {
        StructureSource::File { path } => {
            let masks = crate::convert::read_masks_file(path)?;
            let mut c = cfg.clone();
            c.structure = StructureSource::Explicit { masks };
            c.dense_flops()
        }
        _ => cfg.dense_flops(),
    })
}
