//! Scoring an estimated lagged structure against the true masks (`adacred score`): TP, FP,
//! FN, precision, recall, F1 and SHD over the five lagged blocks (pooled and per block, by
//! [`compare_masks`]), g^min of the estimate against the true g^min, and the estimate's
//! entries outside the blocks.
//!
//! # Estimate formats ([`EstimateFormat`])
//!
//! | format | file | detected by |
//! |---|---|---|
//! | `masks` | the `masks.json` schema (unknown keys refused) | `.json` holding an object |
//! | `tigramite` | an NPY graph (N, N, τ_max + 1): strings (`<Un`, `>Un`, `\|Sn`) as `np.save("graph.npy", results["graph"])` writes, or 0/1 numbers (`f8 f4 i8 i4 i2 i1 u1 b1`, either byte order); C or Fortran order | `.npy`, or the NPY magic |
//! | `edges` | CSV with header `source,target,lag` and optional `p`, `val` columns (any order), as an export's `edges.csv` | `.csv`, or a first line starting `source` |
//! | `credit` | a credit set: a JSON list of latent indices or names, graded against g^min | `.json` holding a list |
//!
//! # Graph semantics
//!
//! `graph[i, j, τ]` is the link from variable i at t-τ to variable j at t (Tigramite's
//! layout). At lag 1 the marks `-->` and `o->` (LPCMCI's lagged link whose tail is not
//! determined; time fixes its direction) are edges i@t-1 → j@t; a numeric array's 1 is `-->`.
//! An edge goes into one of the five blocks (`g_to_g`, `a_to_g`, `r_to_g`, `g_to_r`,
//! `a_to_r`) when its target is a latent or the reward and it is not r → r. Everything else is
//! `extra`, listed with its mark and never counted in the SHD: edges into a_t, r → r, every
//! non-empty lag-0 entry (Tigramite writes both `-->` and `<--` of a contemporaneous link),
//! every entry at lag > 1, and lag-1 marks other than `-->` / `o->` (`<->`: a latent
//! confounder, not a causal edge). A masks estimate's policy edges (g_t → a_t) are `extra` at
//! lag 0. Strings other than `""` and three-character marks `<x-y>` (x ∈ `< o x + -`,
//! y ∈ `> o x + -`) are refused.
//!
//! # Variable names and order
//!
//! The truth's names are canonical (`g0…`, `a0…`, `r`) unless `truth_names` gives a JSON list of
//! N = d + m + 1 names in `[g…, a…, r]` order (an export's `var_names.json`); a name that is the
//! canonical name of another variable is refused (a list in another order). A name in an
//! estimate resolves to the variable with that name or that canonical name.
//!
//! Array estimates list their variables in `[g…, a…, r]` order unless `var_names` gives a
//! JSON list of N names (Tigramite's `var_names`), the estimate's variables in its array
//! order; each name must resolve, and together they must name every variable once. The
//! report then prints the estimate's own names. In an `edges.csv` the names are resolved
//! directly (`var_names` only sets the printed names).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Read as _;
use std::path::{Path, PathBuf};

use adacred_causal::recover::{Block, EdgeMatrix, compare_masks};
use adacred_causal::{Masks, Node, VarNames, g_min};
use serde::Serialize;

use crate::error::{ExperimentsError, Result};

mod npy;
use npy::{Entries, decode, parse_npy_header};

/// The format of an estimate file (see the module table).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimateFormat {
    /// The `masks.json` schema.
    Masks,
    /// A Tigramite graph array (strings or 0/1 numbers), NPY.
    Tigramite,
    /// An edge list CSV (`source,target,lag[,p,val]`).
    Edges,
    /// A credit set (latent indices or names), graded against g^min.
    Credit,
}

impl EstimateFormat {
    /// Every format, in the order of `--format`'s help.
    pub const ALL: [EstimateFormat; 4] = [
        EstimateFormat::Masks,
        EstimateFormat::Tigramite,
        EstimateFormat::Edges,
        EstimateFormat::Credit,
    ];

    /// The name used by `--format` and in reports.
    pub fn name(self) -> &'static str {
        match self {
            EstimateFormat::Masks => "masks",
            EstimateFormat::Tigramite => "tigramite",
            EstimateFormat::Edges => "edges",
            EstimateFormat::Credit => "credit",
        }
    }

    /// The format of `path`: by extension (`.npy`, `.csv`; `.json` by its first character,
    /// `{` masks, `[` credit), else by content (the NPY magic, `{` / `[`, a first line
    /// starting `source`).
    ///
    /// # Errors
    /// [`ExperimentsError::Input`] for a directory or an unrecognized file (naming the
    /// formats and `--format`); [`ExperimentsError::Io`] when it cannot be read.
    pub fn detect(path: &Path) -> Result<EstimateFormat> {
        let bad = |reason: String| input(path, reason);
        if path.is_dir() {
            return Err(bad(
                "is a directory: give one of its files (graph.npy, edges.csv, masks.json)".into(),
            ));
        }
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("npy") => return Ok(EstimateFormat::Tigramite),
            Some("csv") => return Ok(EstimateFormat::Edges),
            _ => {}
        }
        let mut head = Vec::new();
        std::fs::File::open(path)
            .and_then(|f| f.take(4096).read_to_end(&mut head))
            .map_err(ExperimentsError::io("reading", path))?;
        if head.starts_with(b"\x93NUMPY") {
            return Ok(EstimateFormat::Tigramite);
        }
        let text = String::from_utf8_lossy(&head);
        let text = adacred_synthetic::io::strip_bom(&text).trim_start();
        match text.chars().next() {
            Some('{') => return Ok(EstimateFormat::Masks),
            Some('[') => return Ok(EstimateFormat::Credit),
            _ => {}
        }
        if ext.as_deref() != Some("json") && text.starts_with("source") {
            return Ok(EstimateFormat::Edges);
        }
        Err(bad(format!(
            "cannot tell its format (a masks.json object, a credit list, an NPY graph or an \
             edges CSV): name it with --format ({})",
            EstimateFormat::ALL.map(EstimateFormat::name).join(", ")
        )))
    }
}

fn input(what: impl AsRef<Path>, reason: String) -> ExperimentsError {
    ExperimentsError::Input {
        what: what.as_ref().display().to_string(),
        reason,
    }
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(ExperimentsError::io("reading", path))
}

/// The true masks of `--truth`: a masks file, or a dataset directory holding `masks.json`.
/// Returns the masks and the file they were read from.
///
/// # Errors
/// [`ExperimentsError::Input`] for a directory without `masks.json`; the parser's error
/// naming the file, line and field ([`ExperimentsError::Synth`]); I/O errors.
pub fn load_truth(path: &Path) -> Result<(Masks, PathBuf)> {
    let file = if path.is_dir() {
        let f = path.join("masks.json");
        if !f.is_file() {
            return Err(input(
                path,
                "no masks.json in this directory: give a masks file or a dataset directory \
                 written by `adacred generate`"
                    .into(),
            ));
        }
        f
    } else {
        path.to_path_buf()
    };
    let masks: Masks = adacred_synthetic::io::parse_json(&file, &read_text(&file)?)?;
    Ok((masks, file))
}

/// A JSON list of strings from `path` (names files).
fn read_name_list(path: &Path) -> Result<Vec<String>> {
    Ok(adacred_synthetic::io::parse_json(path, &read_text(path)?)?)
}

/// The truth's names from a JSON list of N = d + m + 1 names in `[g…, a…, r]` order (an
/// export's `var_names.json`).
///
/// # Errors
/// [`ExperimentsError::Input`] naming the file: a count other than N, an invalid or repeated
/// name, or a name that is the canonical name of another variable (a list in another order).
pub fn read_truth_names(path: &Path, d: usize, m: usize) -> Result<VarNames> {
    let list = read_name_list(path)?;
    let n = d + m + 1;
    if list.len() != n {
        return Err(input(
            path,
            format!(
                "{} names, but the truth has N = d + m + 1 = {n} variables (d = {d}, m = {m}); \
                 expected the names in [g…, a…, r] order",
                list.len()
            ),
        ));
    }
    let canonical = VarNames::canonical(d, m);
    for (k, name) in list.iter().enumerate() {
        let own = canonical.node_at(k).expect("k < N");
        if let Ok(other) = name.trim().parse::<Node>()
            && other != own
        {
            return Err(input(
                path,
                format!(
                    "name #{k} `{name}` stands at {own}'s place but is the canonical name of \
                     {other}: the list gives the names in [g…, a…, r] order (as an export's \
                     var_names.json does)"
                ),
            ));
        }
    }
    let mut it = list.into_iter();
    let g: Vec<String> = it.by_ref().take(d).collect();
    let a: Vec<String> = it.by_ref().take(m).collect();
    let r = it.next().expect("N = d + m + 1 names");
    VarNames::new(g, a, r).map_err(|e| input(path, e.to_string()))
}

/// The variables of an estimate's array axes: `nodes[i]` is variable i; `names` the names to
/// print (the estimate's own when it gave them).
#[derive(Debug, Clone, PartialEq)]
pub struct VarOrder {
    /// The variable at each array index.
    pub nodes: Vec<Node>,
    /// Printed names, in `[g…, a…, r]` order.
    pub names: VarNames,
}

impl VarOrder {
    /// `[g…, a…, r]` with the given names.
    pub fn canonical_order(names: &VarNames) -> Self {
        VarOrder {
            nodes: (0..names.len())
                .map(|i| names.node_at(i).expect("i < N"))
                .collect(),
            names: names.clone(),
        }
    }

    /// The order of a `--var-names` list: each name resolved against `truth` (its names or the
    /// canonical ones), every variable named once.
    ///
    /// # Errors
    /// [`ExperimentsError::Input`] naming `file`: a count other than N, an unknown name (the
    /// known ones listed), a variable named twice.
    pub fn from_list(file: &Path, list: &[String], truth: &VarNames) -> Result<Self> {
        let n = truth.len();
        if list.len() != n {
            return Err(input(
                file,
                format!(
                    "{} names, but the truth has N = d + m + 1 = {n} variables (d = {}, m = {})",
                    list.len(),
                    truth.d(),
                    truth.m()
                ),
            ));
        }
        let mut nodes = Vec::with_capacity(n);
        let mut by_node: BTreeMap<Node, &str> = BTreeMap::new();
        for (k, name) in list.iter().enumerate() {
            let node = truth
                .parse_node(name)
                .map_err(|e| input(file, format!("name #{k}: {e}")))?;
            if let Some(prev) = by_node.insert(node, name) {
                return Err(input(
                    file,
                    format!("`{prev}` and `{name}` both name {node}: every variable once"),
                ));
            }
            nodes.push(node);
        }
        let own = |node: Node| by_node[&node].trim().to_string();
        let names = VarNames::new(
            (0..truth.d()).map(|i| own(Node::Latent(i))).collect(),
            (0..truth.m()).map(|k| own(Node::Action(k))).collect(),
            own(Node::Reward),
        )
        .map_err(|e| input(file, e.to_string()))?;
        Ok(VarOrder { nodes, names })
    }
}

/// One entry of an estimate: `source` at t-`lag` → `target` at t, with its mark.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawEdge {
    /// The parent variable.
    pub source: Node,
    /// The child variable.
    pub target: Node,
    /// The lag τ (0 = same slice).
    pub lag: usize,
    /// The mark (`-->`, `o->`, `<->`, …).
    pub mark: String,
}

/// An estimate reduced to the five lagged blocks, and what lies outside them.
#[derive(Debug, Clone, PartialEq)]
pub struct LaggedEstimate {
    /// The estimated edges of the five blocks (`g_to_o` and policy empty).
    pub masks: Masks,
    /// Entries outside the blocks (see the module docs), in reading order.
    pub extra: Vec<RawEdge>,
}

impl LaggedEstimate {
    /// An empty estimate for d latents and m actions.
    ///
    /// # Errors
    /// As [`Masks::empty`] (d = 0).
    pub fn empty(d: usize, m: usize) -> Result<Self> {
        Ok(LaggedEstimate {
            masks: Masks::empty(d, m)?,
            extra: Vec::new(),
        })
    }

    /// Adds one entry: into the masks when it is a lag-1 `-->` / `o->` edge of a block, else to
    /// `extra`.
    pub fn add(&mut self, e: RawEdge) {
        let counted = e.lag == 1 && (e.mark == "-->" || e.mark == "o->");
        if counted && Block::of(e.target, e.source).is_some() {
            let m = &mut self.masks;
            let r = match (e.target, e.source) {
                (Node::Latent(i), Node::Latent(j)) => m.set_g_to_g(i, j, true),
                (Node::Latent(i), Node::Action(k)) => m.set_a_to_g(i, k, true),
                (Node::Latent(i), Node::Reward) => m.set_r_to_g(i, true),
                (Node::Reward, Node::Latent(j)) => m.set_g_to_r(j, true),
                (Node::Reward, Node::Action(k)) => m.set_a_to_r(k, true),
                _ => unreachable!("Block::of covers exactly these pairs"),
            };
            r.expect("nodes resolved within d, m");
        } else {
            self.extra.push(e);
        }
    }
}

/// Whether `s` is a Tigramite link mark: three characters `<x-y>` with x ∈ `< o x + -` and
/// y ∈ `> o x + -`.
fn is_mark(s: &str) -> bool {
    let c: Vec<char> = s.chars().collect();
    c.len() == 3 && c[1] == '-' && "<ox+-".contains(c[0]) && ">ox+-".contains(c[2])
}

/// A masks.json estimate (its policy edges go to `extra` at lag 0).
///
/// # Errors
/// The parser's error (file, line, field; unknown keys refused); [`ExperimentsError::Input`]
/// when d or m differ from the truth's.
pub fn read_masks_estimate(path: &Path, truth: &Masks) -> Result<LaggedEstimate> {
    let est: Masks = adacred_synthetic::io::parse_json(path, &read_text(path)?)?;
    let (d, m) = (truth.d(), truth.m());
    if (est.d(), est.m()) != (d, m) {
        return Err(input(
            path,
            format!(
                "masks with d = {}, m = {}, but the truth has d = {d}, m = {m}",
                est.d(),
                est.m()
            ),
        ));
    }
    let mut out = LaggedEstimate::empty(d, m)?;
    let e = EdgeMatrix::from_masks(&est);
    for (r, target) in e.targets().into_iter().enumerate() {
        for (c, source) in e.candidates().into_iter().enumerate() {
            if e.values()[(r, c)] > 0.5 {
                out.add(RawEdge {
                    source: source.node,
                    target: target.node,
                    lag: 1,
                    mark: "-->".into(),
                });
            }
        }
    }
    if est.has_policy() {
        for k in 0..m {
            for j in 0..d {
                if est.policy(k, j) {
                    out.add(RawEdge {
                        source: Node::Latent(j),
                        target: Node::Action(k),
                        lag: 0,
                        mark: "-->".into(),
                    });
                }
            }
        }
    }
    Ok(out)
}

/// Reads a Tigramite graph array (see the module docs) with variables in `order`.
///
/// # Errors
/// [`ExperimentsError::Input`] naming the file: not NPY, an unknown dtype, a shape other than
/// (N, N, τ_max + 1) with τ_max ≥ 1 (both shapes named), a size that disagrees with the
/// header, an unknown mark, a number other than 0 / 1.
pub fn read_graph_npy(path: &Path, order: &VarOrder, truth_file: &Path) -> Result<LaggedEstimate> {
    let bad = |reason: String| input(path, reason);
    let mut f = std::fs::File::open(path).map_err(ExperimentsError::io("opening", path))?;
    let mut head = Vec::new();
    // the magic, the version and the header length come first; a header is at most 64 KiB in
    // version 1.0 and far less in practice
    (&mut f)
        .take(12)
        .read_to_end(&mut head)
        .map_err(ExperimentsError::io("reading", path))?;
    if !head.starts_with(b"\x93NUMPY") {
        return Err(bad(parse_npy_header(&head).expect_err("no magic")));
    }
    let hlen = match head.get(6) {
        Some(1) if head.len() >= 10 => 10 + u16::from_le_bytes([head[8], head[9]]) as usize,
        Some(2 | 3) if head.len() >= 12 => {
            12 + u32::from_le_bytes([head[8], head[9], head[10], head[11]]) as usize
        }
        _ => 12,
    };
    if hlen > (1 << 20) {
        return Err(bad(format!("NPY header of {hlen} bytes: at most 1 MiB")));
    }
    if hlen > head.len() {
        (&mut f)
            .take((hlen - head.len()) as u64)
            .read_to_end(&mut head)
            .map_err(ExperimentsError::io("reading", path))?;
    }
    let h = parse_npy_header(&head).map_err(&bad)?;
    let n = order.nodes.len();
    let (d, m) = (order.names.d(), order.names.m());
    let shape_text = format!(
        "({})",
        h.shape
            .iter()
            .map(usize::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    );
    let want = format!(
        "the truth {} has N = d + m + 1 = {n} variables (d = {d}, m = {m}): expected shape \
         ({n}, {n}, τ_max + 1)",
        truth_file.display()
    );
    if h.shape.len() != 3 || h.shape[0] != n || h.shape[1] != n {
        return Err(bad(format!("shape {shape_text}, but {want}")));
    }
    let tau1 = h.shape[2];
    if tau1 < 2 {
        return Err(bad(format!(
            "shape {shape_text} has no lag-1 layer (τ_max = 0): {want} with τ_max ≥ 1"
        )));
    }
    let count = n
        .checked_mul(n)
        .and_then(|x| x.checked_mul(tau1))
        .ok_or_else(|| bad(format!("shape {shape_text} is too large")))?;
    let need = count
        .checked_mul(h.dtype.item_size())
        .ok_or_else(|| bad(format!("shape {shape_text} is too large")))?;
    // compare with the file's size before reading: a header may claim any shape
    let file_len = f
        .metadata()
        .map_err(ExperimentsError::io("reading", path))?
        .len();
    let have = file_len.saturating_sub(h.data_at as u64);
    if have != need as u64 {
        return Err(bad(format!(
            "{}: the header's shape {shape_text} needs {need} bytes of data, the file has \
             {have} after its header",
            if have < need as u64 {
                "truncated"
            } else {
                "trailing bytes"
            },
        )));
    }
    let mut data = Vec::with_capacity(need);
    (&mut f)
        .take(need as u64)
        .read_to_end(&mut data)
        .map_err(ExperimentsError::io("reading", path))?;
    if data.len() != need {
        return Err(bad(format!(
            "the file shrank while being read ({} of {need} data bytes)",
            data.len()
        )));
    }
    let entries = decode(h.dtype, &data).map_err(&bad)?;
    // position of [i, j, k] in the file
    let pos = |i: usize, j: usize, k: usize| {
        if h.fortran {
            i + n * (j + n * k)
        } else {
            (i * n + j) * tau1 + k
        }
    };
    let mut out = LaggedEstimate::empty(d, m)?;
    for i in 0..n {
        for j in 0..n {
            for k in 0..tau1 {
                let p = pos(i, j, k);
                let mark = match &entries {
                    Entries::Marks(v) => {
                        let s = v[p].as_str();
                        if s.is_empty() {
                            continue;
                        }
                        if !is_mark(s) {
                            return Err(bad(format!(
                                "entry [{i}, {j}, {k}] = {s:?} is not a link mark: expected \"\" \
                                 or a Tigramite mark such as \"-->\", \"o->\", \"<->\""
                            )));
                        }
                        s.to_string()
                    }
                    Entries::Numbers(v) => {
                        let x = v[p];
                        if x == 0.0 {
                            continue;
                        }
                        if x != 1.0 {
                            return Err(bad(format!(
                                "entry [{i}, {j}, {k}] = {x}: a numeric graph holds 0 or 1 (an \
                                 adjacency array; a p_matrix or val_matrix is not a graph)"
                            )));
                        }
                        "-->".to_string()
                    }
                };
                out.add(RawEdge {
                    source: order.nodes[i],
                    target: order.nodes[j],
                    lag: k,
                    mark,
                });
            }
        }
    }
    Ok(out)
}

/// A CSV field without surrounding whitespace and double quotes.
fn field(s: &str) -> &str {
    let s = s.trim();
    s.strip_prefix('"')
        .and_then(|x| x.strip_suffix('"'))
        .unwrap_or(s)
}

/// Reads an edge list CSV: header `source,target,lag` plus optional `p`, `val` (any order);
/// one row per edge, names resolved against `names`; `p` / `val` may be empty.
///
/// # Errors
/// [`ExperimentsError::Input`] naming the file and line: an unknown, repeated or missing
/// column, a row with another number of fields, an unknown name, a lag that is not a
/// non-negative integer, a p / val that is not a number.
pub fn read_edges_csv(path: &Path, names: &VarNames) -> Result<LaggedEstimate> {
    let text = read_text(path)?;
    let text = adacred_synthetic::io::strip_bom(&text);
    let bad = |line: usize, reason: String| input(path, format!("line {line}: {reason}"));
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(k, l)| (k + 1, l))
        .filter(|(_, l)| !l.trim().is_empty());
    let (hline, header) = lines.next().ok_or_else(|| {
        input(
            path,
            "empty: expected a header source,target,lag[,p,val]".into(),
        )
    })?;
    const COLUMNS: [&str; 5] = ["source", "target", "lag", "p", "val"];
    let cols: Vec<&str> = header.split(',').map(field).collect();
    let mut at = [None; 5];
    for (c, name) in cols.iter().enumerate() {
        let k = COLUMNS.iter().position(|x| x == name).ok_or_else(|| {
            bad(
                hline,
                format!(
                    "unknown column `{name}` (allowed: {}; the header is source,target,lag[,p,val])",
                    COLUMNS.join(", ")
                ),
            )
        })?;
        if at[k].replace(c).is_some() {
            return Err(bad(hline, format!("column `{name}` appears twice")));
        }
    }
    for (k, name) in COLUMNS.iter().enumerate().take(3) {
        if at[k].is_none() {
            return Err(bad(hline, format!("no `{name}` column")));
        }
    }
    let (d, m) = (names.d(), names.m());
    let mut out = LaggedEstimate::empty(d, m)?;
    for (line, row) in lines {
        let f: Vec<&str> = row.split(',').map(field).collect();
        if f.len() != cols.len() {
            return Err(bad(
                line,
                format!("{} fields, the header has {}", f.len(), cols.len()),
            ));
        }
        let get = |k: usize| at[k].map(|c| f[c]);
        let node = |k: usize| {
            names
                .parse_node(get(k).expect("required column"))
                .map_err(|e| bad(line, format!("{}: {e}", COLUMNS[k])))
        };
        let (source, target) = (node(0)?, node(1)?);
        let lag_s = get(2).expect("required column");
        let lag: usize = lag_s
            .parse()
            .map_err(|_| bad(line, format!("lag `{lag_s}` is not a non-negative integer")))?;
        for k in [3, 4] {
            if let Some(s) = get(k).filter(|s| !s.is_empty()) {
                let ok = s.parse::<f64>().is_ok_and(f64::is_finite);
                if !ok {
                    return Err(bad(
                        line,
                        format!("{} `{s}` is not a finite number", COLUMNS[k]),
                    ));
                }
            }
        }
        out.add(RawEdge {
            source,
            target,
            lag,
            mark: "-->".into(),
        });
    }
    Ok(out)
}

/// Resolves credit items (latent indices or names) to sorted latent indices.
fn credit_items(
    what: &dyn Fn(String) -> ExperimentsError,
    items: impl Iterator<Item = std::result::Result<String, String>>,
    names: &VarNames,
) -> Result<Vec<usize>> {
    let d = names.d();
    let mut out: Vec<usize> = Vec::new();
    for item in items {
        let item = item.map_err(what)?;
        let i = if let Ok(i) = item.parse::<i64>() {
            if i < 0 || i as usize >= d {
                return Err(what(format!(
                    "credit index {i} is out of range: the truth has d = {d} latents (0..={})",
                    d - 1
                )));
            }
            i as usize
        } else {
            match names.parse_node(&item).map_err(|e| what(e.to_string()))? {
                Node::Latent(i) => i,
                other => {
                    return Err(what(format!(
                        "`{item}` is {other}, not a latent: a credit set lists latents (it is \
                         graded against g^min)"
                    )));
                }
            }
        };
        if out.contains(&i) {
            return Err(what(format!(
                "latent {} listed twice",
                names.node(Node::Latent(i))
            )));
        }
        out.push(i);
    }
    out.sort_unstable();
    Ok(out)
}

/// A credit set typed on the command line: `"1,3,4"` (indices) or names; empty = ∅.
///
/// # Errors
/// [`ExperimentsError::Input`] (`--estimate-credit`): an index out of range, an unknown name,
/// a non-latent, a repeated latent.
pub fn parse_credit(list: &str, names: &VarNames) -> Result<Vec<usize>> {
    let what = |reason: String| input("--estimate-credit", reason);
    credit_items(
        &what,
        list.split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| Ok(s.to_string())),
        names,
    )
}

/// A credit set file: a JSON list of latent indices or names.
///
/// # Errors
/// The parser's error (file, line); [`ExperimentsError::Input`] naming the file as
/// [`parse_credit`].
pub fn read_credit_file(path: &Path, names: &VarNames) -> Result<Vec<usize>> {
    let items: Vec<serde_json::Value> = adacred_synthetic::io::parse_json(path, &read_text(path)?)?;
    let what = |reason: String| input(path, reason);
    credit_items(
        &what,
        items.into_iter().enumerate().map(|(k, v)| match v {
            serde_json::Value::Number(n) => Ok(n.to_string()),
            serde_json::Value::String(s) => Ok(s),
            other => Err(format!(
                "item {k} = {other}: expected a latent index or name"
            )),
        }),
        names,
    )
}

// ---------------------------------------------------------------------------------------------
// The report.

/// Counts and scores of one block (or all blocks pooled).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BlockReport {
    /// True positives.
    pub tp: usize,
    /// False positives (edges the truth lacks).
    pub fp: usize,
    /// False negatives (edges the estimate misses).
    #[serde(rename = "fn")]
    pub fn_: usize,
    /// True negatives.
    pub tn: usize,
    /// tp / (tp + fp), 1 when nothing was predicted.
    pub precision: f64,
    /// tp / (tp + fn), 1 when there is nothing to find.
    pub recall: f64,
    /// Harmonic mean of precision and recall.
    pub f1: f64,
    /// fp + fn.
    pub shd: usize,
}

impl From<adacred_causal::recover::Confusion> for BlockReport {
    fn from(c: adacred_causal::recover::Confusion) -> Self {
        BlockReport {
            tp: c.tp,
            fp: c.fp,
            fn_: c.fn_,
            tn: c.tn,
            precision: c.precision(),
            recall: c.recall(),
            f1: c.f1(),
            shd: c.errors(),
        }
    }
}

/// A lagged edge, by printed names.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct EdgeItem {
    /// Parent name (at t-lag).
    pub source: String,
    /// Child name (at t).
    pub target: String,
    /// The lag.
    pub lag: usize,
}

/// An entry outside the five blocks, by printed names.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ExtraItem {
    /// Parent name (at t-lag).
    pub source: String,
    /// Child name (at t).
    pub target: String,
    /// The lag.
    pub lag: usize,
    /// The mark as written (`-->` for numeric arrays, CSV rows and masks).
    pub mark: String,
}

/// What `adacred score` reports (`--json` prints it; the keys are stable).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScoreReport {
    /// True positives, pooled over the five blocks (over latents for a credit set).
    pub tp: usize,
    /// False positives.
    pub fp: usize,
    /// False negatives.
    #[serde(rename = "fn")]
    pub fn_: usize,
    /// Precision.
    pub precision: f64,
    /// Recall.
    pub recall: f64,
    /// F1.
    pub f1: f64,
    /// Structural Hamming distance: fp + fn (orientation is fixed by time); for a credit set
    /// the size of the symmetric difference with g^min.
    pub shd: usize,
    /// Per block, keyed by `masks.json` field name (empty for a credit set).
    pub blocks: BTreeMap<String, BlockReport>,
    /// g^min of the estimate (for a credit set: the set), latent indices.
    pub g_min_estimate: Vec<usize>,
    /// The true g^min, latent indices.
    pub g_min_true: Vec<usize>,
    /// Whether the two agree.
    pub g_min_exact: bool,
    /// The estimate's entries outside the five blocks (not counted).
    pub extra: Vec<ExtraItem>,
    /// True negatives, pooled.
    pub tn: usize,
    /// Every block equal (and, for a credit set, the set equal to g^min).
    pub exact: bool,
    /// Edges of the truth the estimate misses.
    pub missing: Vec<EdgeItem>,
    /// Edges of the estimate the truth lacks.
    pub added: Vec<EdgeItem>,
    /// Latents of the true g^min not in the estimate's.
    pub g_min_missing: Vec<String>,
    /// Latents of the estimate's g^min not in the true one.
    pub g_min_added: Vec<String>,
    /// The estimate's format.
    pub format: EstimateFormat,
    /// The estimate (file, or `--estimate-credit`).
    pub estimate: String,
    /// The truth's masks file.
    pub truth: String,
    /// Number of latents.
    pub d: usize,
    /// Number of action dimensions.
    pub m: usize,
    /// The printed names, in `[g…, a…, r]` order.
    pub names: Vec<String>,
}

/// `NAME@t-lag` (`NAME@t` at lag 0), as [`VarNames::lagged_label`] writes it.
fn at(name: &str, lag: usize) -> String {
    if lag == 0 {
        format!("{name}@t")
    } else {
        format!("{name}@t-{lag}")
    }
}

/// Scores a lagged estimate against the true masks; `names` are the printed names.
///
/// # Errors
/// [`ExperimentsError::Causal`] when the dimensions differ (as [`compare_masks`]).
///
/// ```
/// use adacred_causal::{Masks, Node, VarNames};
/// use adacred_experiments::score::{EstimateFormat, LaggedEstimate, RawEdge, score_lagged};
/// let mut truth = Masks::empty(2, 0).unwrap();
/// truth.set_g_to_r(0, true).unwrap();
/// let mut est = LaggedEstimate::empty(2, 0).unwrap();
/// // g1@t-1 → r@t (wrong parent) and a lag-0 link (extra)
/// est.add(RawEdge { source: Node::Latent(1), target: Node::Reward, lag: 1, mark: "-->".into() });
/// est.add(RawEdge { source: Node::Latent(0), target: Node::Latent(1), lag: 0, mark: "-->".into() });
/// let names = VarNames::canonical(2, 0);
/// let r = score_lagged(&truth, &est, &names, EstimateFormat::Tigramite).unwrap();
/// assert_eq!((r.tp, r.fp, r.fn_, r.shd), (0, 1, 1, 2));
/// assert_eq!((r.g_min_true.clone(), r.g_min_estimate.clone()), (vec![0], vec![1]));
/// assert_eq!(r.extra.len(), 1);
/// ```
pub fn score_lagged(
    truth: &Masks,
    est: &LaggedEstimate,
    names: &VarNames,
    format: EstimateFormat,
) -> Result<ScoreReport> {
    let metrics = compare_masks(truth, &est.masks)?;
    let (t, e) = (
        EdgeMatrix::from_masks(truth),
        EdgeMatrix::from_masks(&est.masks),
    );
    let (mut missing, mut added) = (Vec::new(), Vec::new());
    for (r, target) in t.targets().into_iter().enumerate() {
        for (c, source) in t.candidates().into_iter().enumerate() {
            let item = || EdgeItem {
                source: names.node(source.node).to_string(),
                target: names.node(target.node).to_string(),
                lag: 1,
            };
            match (t.values()[(r, c)] > 0.5, e.values()[(r, c)] > 0.5) {
                (true, false) => missing.push(item()),
                (false, true) => added.push(item()),
                _ => {}
            }
        }
    }
    let extra = est
        .extra
        .iter()
        .map(|x| ExtraItem {
            source: names.node(x.source).to_string(),
            target: names.node(x.target).to_string(),
            lag: x.lag,
            mark: x.mark.clone(),
        })
        .collect();
    let overall = BlockReport::from(metrics.overall.confusion);
    let blocks = metrics
        .per_block
        .iter()
        .map(|(k, b)| (k.clone(), BlockReport::from(b.confusion)))
        .collect();
    Ok(finish(
        overall,
        blocks,
        metrics.g_min_estimated,
        metrics.g_min_true,
        metrics.exact,
        extra,
        missing,
        added,
        names,
        format,
    ))
}

/// Scores a credit set (latent indices) against the true g^min.
///
/// ```
/// use adacred_causal::{Masks, VarNames};
/// use adacred_experiments::score::score_credit;
/// let mut truth = Masks::empty(3, 0).unwrap();
/// truth.set_g_to_r(0, true).unwrap();
/// truth.set_g_to_g(0, 1, true).unwrap(); // g1 → g0 → r: g^min = {g0, g1}
/// let r = score_credit(&truth, &[1, 2], &VarNames::canonical(3, 0));
/// assert_eq!((r.tp, r.fp, r.fn_, r.shd, r.g_min_exact), (1, 1, 1, 2, false));
/// ```
pub fn score_credit(truth: &Masks, credit: &[usize], names: &VarNames) -> ScoreReport {
    let gt = g_min(truth);
    let mut c = adacred_causal::recover::Confusion::default();
    for i in 0..truth.d() {
        c.add(gt.contains(&i), credit.contains(&i));
    }
    let mut est = credit.to_vec();
    est.sort_unstable();
    est.dedup();
    let exact = est == gt;
    finish(
        c.into(),
        BTreeMap::new(),
        est,
        gt,
        exact,
        Vec::new(),
        Vec::new(),
        Vec::new(),
        names,
        EstimateFormat::Credit,
    )
}

#[allow(clippy::too_many_arguments)]
fn finish(
    overall: BlockReport,
    blocks: BTreeMap<String, BlockReport>,
    g_min_estimate: Vec<usize>,
    g_min_true: Vec<usize>,
    exact: bool,
    extra: Vec<ExtraItem>,
    missing: Vec<EdgeItem>,
    added: Vec<EdgeItem>,
    names: &VarNames,
    format: EstimateFormat,
) -> ScoreReport {
    let latent = |i: &usize| names.node(Node::Latent(*i)).to_string();
    ScoreReport {
        tp: overall.tp,
        fp: overall.fp,
        fn_: overall.fn_,
        precision: overall.precision,
        recall: overall.recall,
        f1: overall.f1,
        shd: overall.shd,
        blocks,
        g_min_exact: g_min_estimate == g_min_true,
        g_min_missing: g_min_true
            .iter()
            .filter(|i| !g_min_estimate.contains(i))
            .map(latent)
            .collect(),
        g_min_added: g_min_estimate
            .iter()
            .filter(|i| !g_min_true.contains(i))
            .map(latent)
            .collect(),
        g_min_estimate,
        g_min_true,
        extra,
        tn: overall.tn,
        exact,
        missing,
        added,
        format,
        estimate: String::new(),
        truth: String::new(),
        d: names.d(),
        m: names.m(),
        names: names.all().into_iter().map(String::from).collect(),
    }
}

/// What to score: the arguments of `adacred score`.
#[derive(Debug, Clone, Copy, Default)]
pub struct ScoreRequest<'a> {
    /// A masks file or a dataset directory holding `masks.json`.
    pub truth: Option<&'a Path>,
    /// The estimate file (absent when `credit` is given).
    pub estimate: Option<&'a Path>,
    /// Its format; `None`: [`EstimateFormat::detect`].
    pub format: Option<EstimateFormat>,
    /// A credit set typed on the command line (`"1,3,4"`).
    pub credit: Option<&'a str>,
    /// The estimate's variable names in its array order (JSON list).
    pub var_names: Option<&'a Path>,
    /// The truth's names in `[g…, a…, r]` order (JSON list, an export's `var_names.json`).
    pub truth_names: Option<&'a Path>,
}

/// Reads the truth and the estimate of `req` and scores them (see the module docs).
///
/// # Errors
/// [`ExperimentsError::Input`] for an unusable input (naming it), the parsers' errors, I/O
/// errors.
pub fn score(req: &ScoreRequest<'_>) -> Result<ScoreReport> {
    let truth_path = req.truth.ok_or_else(|| {
        input(
            "--truth",
            "missing: a masks file or a dataset directory".into(),
        )
    })?;
    let (truth, truth_file) = load_truth(truth_path)?;
    let (d, m) = (truth.d(), truth.m());
    let names = match req.truth_names {
        Some(p) => read_truth_names(p, d, m)?,
        None => VarNames::canonical(d, m),
    };
    let order = match req.var_names {
        Some(p) => VarOrder::from_list(p, &read_name_list(p)?, &names)?,
        None => VarOrder::canonical_order(&names),
    };
    let (format, what) = match (req.credit, req.estimate) {
        (Some(_), Some(e)) => {
            return Err(input(
                e,
                "give either an estimate file or --estimate-credit, not both".into(),
            ));
        }
        (Some(_), None) => {
            if let Some(f) = req.format.filter(|&f| f != EstimateFormat::Credit) {
                return Err(input(
                    "--estimate-credit",
                    format!("is a credit set, but --format {} was given", f.name()),
                ));
            }
            (EstimateFormat::Credit, "--estimate-credit".to_string())
        }
        (None, Some(e)) => (
            match req.format {
                Some(f) => f,
                None => EstimateFormat::detect(e)?,
            },
            e.display().to_string(),
        ),
        (None, None) => {
            return Err(input(
                "--estimate",
                "missing: an estimate file or --estimate-credit".into(),
            ));
        }
    };
    let hint = |e: ExperimentsError| -> ExperimentsError {
        let ExperimentsError::Input { what, reason } = e else {
            return e;
        };
        if reason.contains("is not a variable of this dataset") && req.truth_names.is_none() {
            ExperimentsError::Input {
                what,
                reason: format!(
                    "{reason}; the dataset's own names are given by --truth-names FILE (a JSON \
                     list in [g…, a…, r] order, such as an export's var_names.json)"
                ),
            }
        } else {
            ExperimentsError::Input { what, reason }
        }
    };
    let mut report = match (format, req.estimate) {
        (EstimateFormat::Credit, None) => score_credit(
            &truth,
            &parse_credit(req.credit.unwrap_or(""), &names).map_err(hint)?,
            &order.names,
        ),
        (EstimateFormat::Credit, Some(e)) => score_credit(
            &truth,
            &read_credit_file(e, &names).map_err(hint)?,
            &order.names,
        ),
        (f, Some(e)) => {
            let est = match f {
                EstimateFormat::Masks => read_masks_estimate(e, &truth)?,
                EstimateFormat::Tigramite => read_graph_npy(e, &order, &truth_file)?,
                EstimateFormat::Edges => read_edges_csv(e, &names).map_err(hint)?,
                EstimateFormat::Credit => unreachable!("matched above"),
            };
            score_lagged(&truth, &est, &order.names, f)?
        }
        (_, None) => unreachable!("an estimate file unless credit"),
    };
    report.truth = truth_file.display().to_string();
    report.estimate = what;
    Ok(report)
}

fn fmt_set(names: &[String]) -> String {
    format!("{{{}}}", names.join(", "))
}

/// The report as a readable table (what `adacred score` prints without `--json`).
pub fn render_text(r: &ScoreReport) -> String {
    let names = VarNames {
        g: r.names[..r.d].to_vec(),
        a: r.names[r.d..r.d + r.m].to_vec(),
        r: r.names[r.d + r.m].clone(),
    };
    let latents = |v: &[usize]| -> Vec<String> {
        v.iter()
            .map(|&i| names.node(Node::Latent(i)).to_string())
            .collect()
    };
    let mut s = String::new();
    let _ = writeln!(s, "truth     {} (d = {}, m = {})", r.truth, r.d, r.m);
    let _ = writeln!(s, "estimate  {} ({})", r.estimate, r.format.name());
    let _ = writeln!(s, "variables {}", r.names.join(", "));
    s.push('\n');
    let row = |s: &mut String, name: &str, b: &BlockReport| {
        let _ = writeln!(
            s,
            "{name:<8} {:>5} {:>5} {:>5} {:>5} {:>9.3} {:>7.3} {:>6.3} {:>5}",
            b.tp, b.fp, b.fn_, b.tn, b.precision, b.recall, b.f1, b.shd
        );
    };
    let _ = writeln!(
        s,
        "{:<8} {:>5} {:>5} {:>5} {:>5} {:>9} {:>7} {:>6} {:>5}",
        if r.format == EstimateFormat::Credit {
            "set"
        } else {
            "block"
        },
        "tp",
        "fp",
        "fn",
        "tn",
        "precision",
        "recall",
        "f1",
        "shd"
    );
    // in masks.json order
    for block in Block::ALL {
        if let Some(b) = r.blocks.get(block.name()) {
            row(&mut s, block.name(), b);
        }
    }
    let all = BlockReport {
        tp: r.tp,
        fp: r.fp,
        fn_: r.fn_,
        tn: r.tn,
        precision: r.precision,
        recall: r.recall,
        f1: r.f1,
        shd: r.shd,
    };
    row(
        &mut s,
        if r.format == EstimateFormat::Credit {
            "latents"
        } else {
            "all"
        },
        &all,
    );
    s.push('\n');
    let edge_list = |v: &[EdgeItem]| -> String {
        v.iter()
            .map(|e| format!("{} → {}", at(&e.source, e.lag), at(&e.target, 0)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if r.format != EstimateFormat::Credit {
        let none = |x: String| if x.is_empty() { "none".into() } else { x };
        let _ = writeln!(s, "missing   {}", none(edge_list(&r.missing)));
        let _ = writeln!(s, "added     {}", none(edge_list(&r.added)));
    }
    let _ = writeln!(
        s,
        "g^min     {} {}, true {}: {}",
        if r.format == EstimateFormat::Credit {
            "credit set"
        } else {
            "estimate"
        },
        fmt_set(&latents(&r.g_min_estimate)),
        fmt_set(&latents(&r.g_min_true)),
        if r.g_min_exact {
            "exact".to_string()
        } else {
            let mut parts = Vec::new();
            if !r.g_min_missing.is_empty() {
                parts.push(format!("missing {}", fmt_set(&r.g_min_missing)));
            }
            if !r.g_min_added.is_empty() {
                parts.push(format!("added {}", fmt_set(&r.g_min_added)));
            }
            parts.join(", ")
        }
    );
    if !r.extra.is_empty() {
        let _ = writeln!(
            s,
            "extra     {} entr{} outside the five lagged blocks (not counted):",
            r.extra.len(),
            if r.extra.len() == 1 { "y" } else { "ies" }
        );
        for x in &r.extra {
            let _ = writeln!(
                s,
                "          {} {} {}  (lag {})",
                at(&x.source, x.lag),
                x.mark,
                at(&x.target, 0),
                x.lag
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `<U3` C-order graph with the given (i, j, k, mark) entries.
    fn u3(n: usize, tau1: usize, marks: &[(usize, usize, usize, &str)]) -> Vec<u8> {
        let mut out = crate::export::npy_header("<U3", &[n, n, tau1]);
        let mut cells = vec![""; n * n * tau1];
        for &(i, j, k, s) in marks {
            cells[(i * n + j) * tau1 + k] = s;
        }
        for c in cells {
            let mut ch = c.chars();
            for _ in 0..3 {
                out.extend_from_slice(&ch.next().map_or(0, u32::from).to_le_bytes());
            }
        }
        out
    }

    fn truth() -> Masks {
        let mut m = Masks::empty(2, 1).unwrap();
        m.set_g_to_r(0, true).unwrap();
        m.set_g_to_g(0, 1, true).unwrap();
        m.set_a_to_g(1, 0, true).unwrap();
        m
    }

    #[test]
    fn marks_go_to_blocks_or_extra() {
        assert!(is_mark("-->") && is_mark("o->") && is_mark("<->") && is_mark("x-x"));
        assert!(!is_mark("->") && !is_mark("abc") && !is_mark("-- >"));
        let mut e = LaggedEstimate::empty(2, 1).unwrap();
        let edge = |s, t, lag, mark: &str| RawEdge {
            source: s,
            target: t,
            lag,
            mark: mark.into(),
        };
        e.add(edge(Node::Latent(0), Node::Reward, 1, "-->"));
        e.add(edge(Node::Latent(1), Node::Latent(0), 1, "o->"));
        e.add(edge(Node::Latent(1), Node::Latent(0), 1, "<->"));
        e.add(edge(Node::Latent(0), Node::Action(0), 1, "-->"));
        e.add(edge(Node::Reward, Node::Reward, 1, "-->"));
        e.add(edge(Node::Latent(0), Node::Latent(1), 0, "-->"));
        e.add(edge(Node::Action(0), Node::Latent(1), 2, "-->"));
        assert!(e.masks.g_to_r(0) && e.masks.g_to_g(0, 1));
        assert_eq!(e.masks.n_edges(), 2);
        assert_eq!(e.extra.len(), 5);
    }

    #[test]
    fn a_graph_file_is_read_with_its_variable_order() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("g.npy");
        // order [r, a0, g1, g0]: g0@t-1 → r@t is [3, 0, 1]; g1@t-1 → g0@t is [2, 3, 1]
        std::fs::write(
            &p,
            u3(
                4,
                2,
                &[(3, 0, 1, "-->"), (2, 3, 1, "-->"), (1, 2, 0, "-->")],
            ),
        )
        .unwrap();
        let names = VarNames::canonical(2, 1);
        let list: Vec<String> = ["r", "a0", "g1", "g0"].map(String::from).to_vec();
        let order = VarOrder::from_list(Path::new("n.json"), &list, &names).unwrap();
        let est = read_graph_npy(&p, &order, Path::new("masks.json")).unwrap();
        let r = score_lagged(&truth(), &est, &order.names, EstimateFormat::Tigramite).unwrap();
        assert_eq!((r.tp, r.fp, r.fn_), (2, 0, 1), "{r:?}");
        assert_eq!(r.missing[0].source, "a0");
        assert_eq!(
            r.extra,
            [ExtraItem {
                source: "a0".into(),
                target: "g1".into(),
                lag: 0,
                mark: "-->".into()
            }]
        );
        // positional, the same file reads other edges
        let est = read_graph_npy(&p, &VarOrder::canonical_order(&names), Path::new("m")).unwrap();
        assert!(est.masks.r_to_g(0) && est.masks.a_to_r(0));
        // wrong N names both shapes and the truth file
        let e = read_graph_npy(
            &p,
            &VarOrder::canonical_order(&VarNames::canonical(3, 1)),
            Path::new("t/masks.json"),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("g.npy")
                && e.contains("(4, 4, 2)")
                && e.contains("(5, 5, τ_max + 1)")
                && e.contains("t/masks.json"),
            "{e}"
        );
        std::fs::write(&p, u3(4, 2, &[(0, 1, 1, "->")])).unwrap();
        let e = read_graph_npy(&p, &order, Path::new("m"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("[0, 1, 1]") && e.contains("\"->\""), "{e}");
        let mut cut = u3(4, 2, &[]);
        cut.pop();
        std::fs::write(&p, cut).unwrap();
        let e = read_graph_npy(&p, &order, Path::new("m"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("truncated"), "{e}");
    }

    /// Bounded mutation fuzzing (fixed seed): damaged graph files give errors, never panics
    /// or huge allocations.
    #[test]
    fn mutated_graph_files_are_refused_without_panicking() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("g.npy");
        let names = VarNames::canonical(2, 1);
        let order = VarOrder::canonical_order(&names);
        let good = u3(4, 2, &[(0, 3, 1, "-->"), (1, 0, 1, "o->")]);
        let mut numeric = crate::export::npy_header("|u1", &[4, 4, 2]);
        numeric.extend(std::iter::repeat_n(0u8, 32));
        // a header that claims a huge last axis: refused by size, not allocated
        let huge = crate::export::npy_header("<U3", &[4, 4, 1 << 40]);
        std::fs::write(&p, &huge).unwrap();
        assert!(read_graph_npy(&p, &order, Path::new("m")).is_err());
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let (mut ok, mut refused) = (0, 0);
        for round in 0..600 {
            let mut b = if round % 2 == 0 {
                good.clone()
            } else {
                numeric.clone()
            };
            match next() % 3 {
                0 => {
                    let at = (next() % b.len() as u64) as usize;
                    b[at] = next() as u8;
                }
                1 => b.truncate((next() % b.len() as u64) as usize),
                _ => {
                    // damage the header text
                    let at = 10 + (next() % 50) as usize;
                    b[at] = b"{}(),:' 0TF9"[(next() % 12) as usize];
                }
            }
            std::fs::write(&p, &b).unwrap();
            match read_graph_npy(&p, &order, Path::new("m")) {
                Ok(_) => ok += 1,
                Err(e) => {
                    assert!(e.to_string().contains("g.npy"), "{e}");
                    refused += 1;
                }
            }
        }
        assert!(ok > 0 && refused > 0, "{ok} read, {refused} refused");
    }

    #[test]
    fn names_lists_are_checked() {
        let names = VarNames::canonical(2, 1);
        let f = Path::new("v.json");
        let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        assert!(VarOrder::from_list(f, &s(&["g0", "g1", "a0"]), &names).is_err());
        let e = VarOrder::from_list(f, &s(&["g0", "g0", "a0", "r"]), &names).unwrap_err();
        assert!(e.to_string().contains("both name g0"), "{e}");
        let e = VarOrder::from_list(f, &s(&["g0", "x", "a0", "r"]), &names).unwrap_err();
        assert!(
            e.to_string().contains("`x`") && e.to_string().contains("v.json"),
            "{e}"
        );
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("var_names.json");
        std::fs::write(&p, r#"["price", "stock", "order", "profit"]"#).unwrap();
        let n = read_truth_names(&p, 2, 1).unwrap();
        assert_eq!(n.node(Node::Action(0)), "order");
        std::fs::write(&p, r#"["r", "g0", "g1", "a0"]"#).unwrap();
        let e = read_truth_names(&p, 2, 1).unwrap_err().to_string();
        assert!(e.contains("canonical name of r"), "{e}");
        assert!(read_truth_names(&p, 3, 1).is_err());
    }

    #[test]
    fn credit_sets_resolve_indices_and_names() {
        let names = VarNames::canonical(3, 1);
        assert_eq!(parse_credit("2, 0", &names).unwrap(), [0, 2]);
        assert_eq!(parse_credit("g1,0", &names).unwrap(), [0, 1]);
        assert!(parse_credit("", &names).unwrap().is_empty());
        let e = parse_credit("1,3", &names).unwrap_err().to_string();
        assert!(
            e.contains("--estimate-credit") && e.contains("index 3") && e.contains("d = 3"),
            "{e}"
        );
        assert!(
            parse_credit("a0", &names)
                .unwrap_err()
                .to_string()
                .contains("not a latent")
        );
        assert!(parse_credit("-1", &names).is_err());
        assert!(
            parse_credit("1,g1", &names)
                .unwrap_err()
                .to_string()
                .contains("twice")
        );
    }
}
