//! Exports of a lagged structure (recovered or true) in the formats other tools read:
//! Tigramite's `graph` / `p_matrix` / `val_matrix` arrays, the variable names, an edge list,
//! Graphviz DOT and GraphML.
//!
//! | file | content |
//! |---|---|
//! | `graph.npy` | `<U3` array (N, N, 2) as Tigramite's `results["graph"]`: `graph[i, j, 1] = "-->"` when variable i at t-1 is a parent of j at t, `""` otherwise; lag 0 empty |
//! | `p_matrix.npy` | `<f8` (N, N, 2): raw p-value of each tested lag-1 entry, 1 elsewhere |
//! | `val_matrix.npy` | `<f8` (N, N, 2): effect (partial correlation) of each tested lag-1 entry, 0 elsewhere |
//! | `var_names.json` | the N names, a JSON array in Tigramite's variable order `[g…, a…, r]` |
//! | `edges.csv` | `source,target,lag,p,val`: one row per edge (lag 1); p / val empty when not available |
//! | `graph.dot` | Graphviz digraph on the nodes `"NAME@t-1"` and `"NAME@t"` |
//! | `graph.graphml` | GraphML (networkx `read_graphml`): nodes `NAME@t-1` / `NAME@t`, directed edges with `lag`, `p`, `val` |
//!
//! N = d + m + 1. Variable i of the arrays is `names.all()[i]`. The targets are g and r only:
//! actions at t have no parents in the masks, and the behavior policy (a same-slice edge) is not
//! identified from lagged data, so it is not exported. The NPY files are format 1.0, C order,
//! the header padded to a multiple of 64 bytes (NEP 1, numpy `lib/format.py`); floats in the
//! text files are in shortest round-trip form.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use adacred_causal::recover::{EdgeMatrix, Recovery};
use adacred_causal::{CausalError, Masks, Node, Var, VarNames};

use crate::error::{ExperimentsError, Result};

/// The files [`write_export`] writes, in the order it writes them.
pub const EXPORT_FILES: [&str; 7] = [
    "graph.npy",
    "p_matrix.npy",
    "val_matrix.npy",
    "var_names.json",
    "edges.csv",
    "graph.dot",
    "graph.graphml",
];

/// What [`write_export`] writes: the structure, its names and, when known, per-entry values in
/// the [`EdgeMatrix`] layout (rows = targets `g…@0, r@0`, columns = candidates
/// `g…@-1, a…@-1, r@-1`).
///
/// - `p_values`: raw p-values; `None` (a learner without tests, or the truth) writes
///   `p_matrix` = 1 everywhere and leaves `p` empty in `edges.csv` and GraphML.
/// - `effects`: effect sizes (partial correlations); `None` writes `val_matrix` = 0 and leaves
///   `val` empty.
/// - `tested`: 1 where a test was run; entries with 0 are written as untested (p = 1,
///   val = 0, empty in the edge lists). `None`: every entry of `p_values` / `effects` is used.
#[derive(Debug, Clone, Copy)]
pub struct ExportInput<'a> {
    /// The variable names (d latents, m actions, the reward), as they appear in every file.
    pub names: &'a VarNames,
    /// The structure: one edge per set entry of the five lagged blocks.
    pub masks: &'a Masks,
    /// Raw p-values per entry, if any.
    pub p_values: Option<&'a EdgeMatrix>,
    /// Effects per entry, if any.
    pub effects: Option<&'a EdgeMatrix>,
    /// Which entries were tested, if known.
    pub tested: Option<&'a EdgeMatrix>,
}

impl<'a> ExportInput<'a> {
    /// The structure alone (no p-values, no effects), e.g. the true masks.
    pub fn masks(names: &'a VarNames, masks: &'a Masks) -> Self {
        ExportInput {
            names,
            masks,
            p_values: None,
            effects: None,
            tested: None,
        }
    }

    /// A FullCI recovery: its masks, raw p-values, effects and tested entries.
    pub fn recovery(names: &'a VarNames, rec: &'a Recovery) -> Self {
        ExportInput {
            names,
            masks: &rec.masks,
            p_values: Some(&rec.p_values),
            effects: Some(&rec.effects),
            tested: Some(&rec.tested),
        }
    }
}

/// The lag-1 layer of an export: N × N entries indexed `[source * N + target]`.
struct Layer {
    n: usize,
    edge: Vec<bool>,
    p: Vec<Option<f64>>,
    val: Vec<Option<f64>>,
}

fn invalid(name: &'static str, value: String, allowed: &str) -> ExperimentsError {
    ExperimentsError::Causal(CausalError::InvalidParam {
        name,
        value,
        allowed: allowed.to_string(),
    })
}

/// The row of target `j` (index in `[g…, a…, r]`) in the [`EdgeMatrix`] layout; `None` for an
/// action (never a lagged target).
fn target_row(names: &VarNames, j: usize) -> Option<usize> {
    match names.node_at(j)? {
        Node::Latent(i) => Some(i),
        Node::Action(_) => None,
        Node::Reward => Some(names.d()),
    }
}

fn lag1_label(names: &VarNames, i: usize, j: usize) -> String {
    let node = |k: usize| names.node_at(k).expect("k < N");
    format!(
        "{} → {}",
        names.lagged_label(Var {
            node: node(i),
            time: -1
        }),
        names.lagged_label(Var {
            node: node(j),
            time: 0
        })
    )
}

fn layer(input: &ExportInput<'_>) -> Result<Layer> {
    let (names, masks) = (input.names, input.masks);
    let (d, m) = (masks.d(), masks.m());
    if (names.d(), names.m()) != (d, m) {
        return Err(invalid(
            "export names",
            format!("d = {}, m = {}", names.d(), names.m()),
            &format!("the masks' dimensions d = {d}, m = {m}"),
        ));
    }
    for (what, e) in [
        ("export p_values", input.p_values),
        ("export effects", input.effects),
        ("export tested", input.tested),
    ] {
        if let Some(e) = e
            && (e.d(), e.m()) != (d, m)
        {
            return Err(invalid(
                what,
                format!("d = {}, m = {}", e.d(), e.m()),
                &format!("the masks' dimensions d = {d}, m = {m}"),
            ));
        }
    }
    let truth = EdgeMatrix::from_masks(masks);
    let n = names.len();
    let mut out = Layer {
        n,
        edge: vec![false; n * n],
        p: vec![None; n * n],
        val: vec![None; n * n],
    };
    for j in 0..n {
        let Some(row) = target_row(names, j) else {
            continue;
        };
        for i in 0..n {
            // EdgeMatrix columns are in the [g…, a…, r] order of the names
            let at = i * n + j;
            out.edge[at] = truth.values()[(row, i)] > 0.5;
            let tested = input.tested.is_none_or(|t| t.values()[(row, i)] > 0.5);
            if !tested {
                continue;
            }
            if let Some(p) = input.p_values {
                let x = p.values()[(row, i)];
                if !(0.0..=1.0).contains(&x) {
                    return Err(invalid(
                        "export p_values",
                        format!("{x} at {}", lag1_label(names, i, j)),
                        "a p-value in [0, 1]",
                    ));
                }
                out.p[at] = Some(x);
            }
            if let Some(e) = input.effects {
                let x = e.values()[(row, i)];
                if !x.is_finite() {
                    return Err(invalid(
                        "export effects",
                        format!("{x} at {}", lag1_label(names, i, j)),
                        "a finite effect",
                    ));
                }
                out.val[at] = Some(x);
            }
        }
    }
    Ok(out)
}

/// The NPY 1.0 header of a C-order array of dtype `descr` and `shape`, padded with spaces and
/// a final newline so the data start at a multiple of 64 bytes (NEP 1).
pub(crate) fn npy_header(descr: &str, shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
    let shape = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    let unpadded = 10 + dict.len() + 1;
    let pad = (64 - unpadded % 64) % 64;
    let hlen = dict.len() + pad + 1;
    let mut out = Vec::with_capacity(10 + hlen);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(hlen as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.extend(std::iter::repeat_n(b' ', pad));
    out.push(b'\n');
    out
}

/// `graph.npy`: `<U3` (N, N, 2), each element 3 UCS-4 little-endian code units, NUL padded.
fn graph_npy(l: &Layer) -> Vec<u8> {
    let n = l.n;
    let mut out = npy_header("<U3", &[n, n, 2]);
    for at in 0..n * n {
        // lag 0: empty
        out.extend_from_slice(&[0u8; 12]);
        let mark: &str = if l.edge[at] { "-->" } else { "" };
        let mut chars = mark.chars();
        for _ in 0..3 {
            let c = chars.next().map_or(0, u32::from);
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    out
}

/// A `<f8` (N, N, 2) array: `lag0` at lag 0, the lag-1 entry (or `default`) at lag 1.
fn float_npy(l: &Layer, values: &[Option<f64>], default: f64) -> Vec<u8> {
    let n = l.n;
    let mut out = npy_header("<f8", &[n, n, 2]);
    for v in values {
        out.extend_from_slice(&default.to_le_bytes());
        out.extend_from_slice(&v.unwrap_or(default).to_le_bytes());
    }
    out
}

/// Shortest round-trip text of a finite float (`0.1`, `1e-20`, `1.0`).
fn float_text(x: f64) -> String {
    format!("{x:?}")
}

fn opt_text(x: Option<f64>) -> String {
    x.map(float_text).unwrap_or_default()
}

/// The edges of the layer as (source index, target index), source-major (as numpy's
/// `argwhere(graph[:, :, 1] == "-->")` lists them).
fn edges(l: &Layer) -> impl Iterator<Item = (usize, usize)> + '_ {
    (0..l.n * l.n)
        .filter(|&at| l.edge[at])
        .map(|at| (at / l.n, at % l.n))
}

fn edges_csv(l: &Layer, all: &[&str]) -> String {
    let mut s = String::from("source,target,lag,p,val\n");
    for (i, j) in edges(l) {
        let at = i * l.n + j;
        let _ = writeln!(
            s,
            "{},{},1,{},{}",
            all[i],
            all[j],
            opt_text(l.p[at]),
            opt_text(l.val[at])
        );
    }
    s
}

/// A DOT double-quoted ID (names never hold quotes, but backslashes are escaped too).
fn dot_id(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

fn graph_dot(l: &Layer, all: &[&str]) -> String {
    let mut s = String::from(
        "// lagged structure: NAME@t-1 -> NAME@t, one edge per mask entry (written by adacred)\n\
         digraph lagged {\n  rankdir=LR;\n",
    );
    for (cluster, label, suffix) in [("prev", "t-1", "@t-1"), ("now", "t", "@t")] {
        let _ = writeln!(s, "  subgraph cluster_{cluster} {{\n    label=\"{label}\";");
        for name in all {
            let _ = writeln!(s, "    {};", dot_id(&format!("{name}{suffix}")));
        }
        s.push_str("  }\n");
    }
    for (i, j) in edges(l) {
        let at = i * l.n + j;
        let mut attrs = vec!["lag=1".to_string()];
        if let Some(p) = l.p[at] {
            attrs.push(format!("p=\"{}\"", float_text(p)));
        }
        if let Some(v) = l.val[at] {
            attrs.push(format!("val=\"{}\"", float_text(v)));
        }
        let _ = writeln!(
            s,
            "  {} -> {} [{}];",
            dot_id(&format!("{}@t-1", all[i])),
            dot_id(&format!("{}@t", all[j])),
            attrs.join(", ")
        );
    }
    s.push_str("}\n");
    s
}

/// Text escaped for an XML attribute value or element content.
fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// GraphML 1.0 (graphml.graphdrawing.org): node ids `NAME@t-1` / `NAME@t` with `variable` and
/// `time` data, directed edges with `lag`, `p`, `val` data (p / val left out when unknown).
fn graph_graphml(l: &Layer, all: &[&str]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
         <graphml xmlns=\"http://graphml.graphdrawing.org/xmlns\" \
         xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" \
         xsi:schemaLocation=\"http://graphml.graphdrawing.org/xmlns \
         http://graphml.graphdrawing.org/xmlns/1.0/graphml.xsd\">\n\
         \x20 <key id=\"variable\" for=\"node\" attr.name=\"variable\" attr.type=\"string\"/>\n\
         \x20 <key id=\"time\" for=\"node\" attr.name=\"time\" attr.type=\"int\"/>\n\
         \x20 <key id=\"lag\" for=\"edge\" attr.name=\"lag\" attr.type=\"int\"/>\n\
         \x20 <key id=\"p\" for=\"edge\" attr.name=\"p\" attr.type=\"double\"/>\n\
         \x20 <key id=\"val\" for=\"edge\" attr.name=\"val\" attr.type=\"double\"/>\n\
         \x20 <graph id=\"lagged\" edgedefault=\"directed\">\n",
    );
    for (time, suffix) in [(-1, "@t-1"), (0, "@t")] {
        for name in all {
            let _ = writeln!(
                s,
                "    <node id=\"{}\">\n      <data key=\"variable\">{}</data>\n      \
                 <data key=\"time\">{time}</data>\n    </node>",
                xml_escape(&format!("{name}{suffix}")),
                xml_escape(name)
            );
        }
    }
    for (i, j) in edges(l) {
        let at = i * l.n + j;
        let _ = writeln!(
            s,
            "    <edge source=\"{}\" target=\"{}\">\n      <data key=\"lag\">1</data>",
            xml_escape(&format!("{}@t-1", all[i])),
            xml_escape(&format!("{}@t", all[j]))
        );
        if let Some(p) = l.p[at] {
            let _ = writeln!(s, "      <data key=\"p\">{}</data>", float_text(p));
        }
        if let Some(v) = l.val[at] {
            let _ = writeln!(s, "      <data key=\"val\">{}</data>", float_text(v));
        }
        s.push_str("    </edge>\n");
    }
    s.push_str("  </graph>\n</graphml>\n");
    s
}

/// Writes the export files ([`EXPORT_FILES`], see the module table) into `dir`, creating it
/// if missing; each file is written atomically ([`crate::atomic_write`]). Files of the same
/// names are replaced; other files in `dir` are left alone.
///
/// Returns the paths written, in [`EXPORT_FILES`] order.
///
/// # Errors
/// [`ExperimentsError::Causal`] (`InvalidParam`) when the names or an [`EdgeMatrix`] do not
/// have the masks' dimensions, or a p-value is outside [0, 1] / an effect is not finite (the
/// entry is named); [`ExperimentsError::Io`] / [`ExperimentsError::Synth`] for the directory
/// and the writes.
///
/// ```
/// use adacred_causal::{Masks, VarNames};
/// use adacred_experiments::export::{ExportInput, write_export};
/// let mut masks = Masks::empty(2, 1).unwrap();
/// masks.set_g_to_r(0, true).unwrap();
/// let names = VarNames::canonical(2, 1);
/// let dir = tempfile::tempdir().unwrap();
/// let files = write_export(dir.path(), &ExportInput::masks(&names, &masks)).unwrap();
/// assert_eq!(files.len(), 7);
/// let csv = std::fs::read_to_string(dir.path().join("edges.csv")).unwrap();
/// assert_eq!(csv, "source,target,lag,p,val\ng0,r,1,,\n");
/// ```
pub fn write_export(dir: &Path, input: &ExportInput<'_>) -> Result<Vec<PathBuf>> {
    let l = layer(input)?;
    let all = input.names.all();
    let mut names_json = serde_json::to_string_pretty(&all)?;
    names_json.push('\n');
    let contents: [Vec<u8>; 7] = [
        graph_npy(&l),
        float_npy(&l, &l.p, 1.0),
        float_npy(&l, &l.val, 0.0),
        names_json.into_bytes(),
        edges_csv(&l, &all).into_bytes(),
        graph_dot(&l, &all).into_bytes(),
        graph_graphml(&l, &all).into_bytes(),
    ];
    std::fs::create_dir_all(dir).map_err(ExperimentsError::io("creating", dir))?;
    let mut written = Vec::with_capacity(EXPORT_FILES.len());
    for (name, bytes) in EXPORT_FILES.iter().zip(contents) {
        let path = dir.join(name);
        crate::atomic_write(&path, &bytes)?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// d = 2, m = 1: g1 → g0, a0 → g1, g0 → r, r → g1 (N = 4, order g0 g1 a0 r).
    fn small() -> (VarNames, Masks) {
        let mut m = Masks::empty(2, 1).unwrap();
        m.set_g_to_g(0, 1, true).unwrap();
        m.set_a_to_g(1, 0, true).unwrap();
        m.set_g_to_r(0, true).unwrap();
        m.set_r_to_g(1, true).unwrap();
        let names = VarNames::new(
            vec!["price".into(), "stock".into()],
            vec!["order".into()],
            "profit".into(),
        )
        .unwrap();
        (names, m)
    }

    fn header_len(bytes: &[u8]) -> usize {
        10 + u16::from_le_bytes([bytes[8], bytes[9]]) as usize
    }

    #[test]
    fn npy_header_is_nep1_padded() {
        let h = npy_header("<U3", &[4, 4, 2]);
        assert_eq!(&h[..8], b"\x93NUMPY\x01\x00");
        assert_eq!(h.len() % 64, 0);
        assert_eq!(header_len(&h), h.len());
        assert_eq!(*h.last().unwrap(), b'\n');
        let text = std::str::from_utf8(&h[10..]).unwrap();
        assert!(
            text.starts_with("{'descr': '<U3', 'fortran_order': False, 'shape': (4, 4, 2), }"),
            "{text}"
        );
        let dict_end = text.find('}').unwrap() + 1;
        assert!(
            text[dict_end..text.len() - 1].bytes().all(|b| b == b' '),
            "{text:?}"
        );
        // a big shape crosses into the next 64-byte block and stays aligned
        let h = npy_header("<f8", &[123_456, 123_456, 2]);
        assert_eq!((h.len() % 64, header_len(&h)), (0, h.len()));
        assert!(
            std::str::from_utf8(&npy_header("<f8", &[5])[10..])
                .unwrap()
                .contains("(5,)")
        );
    }

    /// The lag-1 mark of graph[i, j, 1] in the raw `<U3` bytes.
    fn mark(bytes: &[u8], n: usize, i: usize, j: usize, k: usize) -> String {
        let at = header_len(bytes) + ((i * n + j) * 2 + k) * 12;
        bytes[at..at + 12]
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
            .take_while(|&c| c != 0)
            .map(|c| char::from_u32(c).unwrap())
            .collect()
    }

    #[test]
    fn graph_npy_has_the_marks_where_the_masks_have_edges() {
        let (names, masks) = small();
        let dir = tempfile::tempdir().unwrap();
        let files = write_export(dir.path(), &ExportInput::masks(&names, &masks)).unwrap();
        assert_eq!(files[0], dir.path().join("graph.npy"));
        let b = std::fs::read(&files[0]).unwrap();
        let n = 4;
        assert_eq!(b.len(), header_len(&b) + n * n * 2 * 12);
        // (source, target) at lag 1, indices in [price, stock, order, profit]
        let want = [(1, 0), (2, 1), (0, 3), (3, 1)];
        for i in 0..n {
            for j in 0..n {
                assert_eq!(mark(&b, n, i, j, 0), "", "lag 0 [{i},{j}]");
                let m = if want.contains(&(i, j)) { "-->" } else { "" };
                assert_eq!(mark(&b, n, i, j, 1), m, "lag 1 [{i},{j}]");
            }
        }
        // one "-->" is exactly '-', '-', '>' as UCS-4 little-endian
        let at = header_len(&b) + ((3 * n + 1) * 2 + 1) * 12;
        assert_eq!(&b[at..at + 12], b"-\0\0\0-\0\0\0>\0\0\0");
    }

    fn f64_at(bytes: &[u8], n: usize, i: usize, j: usize, k: usize) -> f64 {
        let at = header_len(bytes) + ((i * n + j) * 2 + k) * 8;
        f64::from_le_bytes(bytes[at..at + 8].try_into().unwrap())
    }

    /// p-values, effects and tested entries: entry of (target row, candidate column) = a
    /// distinct value so every position is checked.
    fn with_values() -> (VarNames, Masks, EdgeMatrix, EdgeMatrix, EdgeMatrix) {
        let (names, masks) = small();
        let (d, m) = (2, 1);
        let mut p = EdgeMatrix::filled(d, m, 1.0);
        let mut e = EdgeMatrix::filled(d, m, 0.0);
        let mut t = EdgeMatrix::filled(d, m, 1.0);
        for target in [Var::g(0, 0), Var::g(1, 0), Var::r(0)] {
            for (c, cand) in p.candidates().into_iter().enumerate() {
                let r = p.row_of(target).unwrap() as f64;
                p.set(target, cand, (r * 10.0 + c as f64) / 100.0).unwrap();
                e.set(target, cand, -(r * 10.0 + c as f64) / 50.0).unwrap();
            }
        }
        // r@-1 → r@0 not tested
        t.set(Var::r(0), Var::r(-1), 0.0).unwrap();
        (names, masks, p, e, t)
    }

    #[test]
    fn p_and_val_matrices_are_float64_in_tigramite_layout() {
        let (names, masks, p, e, t) = with_values();
        let dir = tempfile::tempdir().unwrap();
        let input = ExportInput {
            names: &names,
            masks: &masks,
            p_values: Some(&p),
            effects: Some(&e),
            tested: Some(&t),
        };
        write_export(dir.path(), &input).unwrap();
        let pb = std::fs::read(dir.path().join("p_matrix.npy")).unwrap();
        let vb = std::fs::read(dir.path().join("val_matrix.npy")).unwrap();
        let n = 4;
        assert!(
            std::str::from_utf8(&pb[10..header_len(&pb)])
                .unwrap()
                .starts_with("{'descr': '<f8', 'fortran_order': False, 'shape': (4, 4, 2), }")
        );
        assert_eq!(pb.len(), header_len(&pb) + n * n * 2 * 8);
        assert_eq!(vb.len(), pb.len());
        // g1@t-1 → g0@t: EdgeMatrix row 0, column 1
        assert_eq!(f64_at(&pb, n, 1, 0, 1), 0.01);
        assert_eq!(f64_at(&vb, n, 1, 0, 1), -0.02);
        // order@t-1 → profit@t: row 2 (r), column 2 (a0)
        assert_eq!(f64_at(&pb, n, 2, 3, 1), 0.22);
        assert_eq!(f64_at(&vb, n, 2, 3, 1), -0.44);
        // profit@t-1 → stock@t: row 1, column 3
        assert_eq!(f64_at(&pb, n, 3, 1, 1), 0.13);
        // untested r → r, targets that are actions, and lag 0: p = 1, val = 0
        assert_eq!(
            (f64_at(&pb, n, 3, 3, 1), f64_at(&vb, n, 3, 3, 1)),
            (1.0, 0.0)
        );
        for i in 0..n {
            assert_eq!(
                (f64_at(&pb, n, i, 2, 1), f64_at(&vb, n, i, 2, 1)),
                (1.0, 0.0)
            );
            for j in 0..n {
                assert_eq!(
                    (f64_at(&pb, n, i, j, 0), f64_at(&vb, n, i, j, 0)),
                    (1.0, 0.0)
                );
            }
        }
    }

    #[test]
    fn csv_dot_and_names_list_the_edges_with_the_users_names() {
        let (names, masks, p, e, t) = with_values();
        let dir = tempfile::tempdir().unwrap();
        let input = ExportInput {
            names: &names,
            masks: &masks,
            p_values: Some(&p),
            effects: Some(&e),
            tested: Some(&t),
        };
        write_export(dir.path(), &input).unwrap();
        let csv = std::fs::read_to_string(dir.path().join("edges.csv")).unwrap();
        assert_eq!(
            csv,
            "source,target,lag,p,val\n\
             price,profit,1,0.2,-0.4\n\
             stock,price,1,0.01,-0.02\n\
             order,stock,1,0.12,-0.24\n\
             profit,stock,1,0.13,-0.26\n"
        );
        let v: Vec<String> = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("var_names.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(v, ["price", "stock", "order", "profit"]);
        let dot = std::fs::read_to_string(dir.path().join("graph.dot")).unwrap();
        assert!(dot.starts_with("// lagged") && dot.contains("digraph lagged {"));
        assert!(
            dot.contains("\"stock@t-1\" -> \"price@t\" [lag=1, p=\"0.01\", val=\"-0.02\"];"),
            "{dot}"
        );
        assert_eq!(dot.matches("\" -> \"").count(), 4);
        assert_eq!(dot.matches("\"order@t\";").count(), 1);
        // without values: empty p / val fields, no p / val attributes
        let dir2 = tempfile::tempdir().unwrap();
        write_export(dir2.path(), &ExportInput::masks(&names, &masks)).unwrap();
        let csv = std::fs::read_to_string(dir2.path().join("edges.csv")).unwrap();
        assert!(csv.contains("\nstock,price,1,,\n"), "{csv}");
        let dot = std::fs::read_to_string(dir2.path().join("graph.dot")).unwrap();
        assert!(
            dot.contains("\"stock@t-1\" -> \"price@t\" [lag=1];"),
            "{dot}"
        );
    }

    #[test]
    fn graphml_declares_its_keys_and_lists_nodes_and_edges() {
        let (names, masks, p, e, t) = with_values();
        let dir = tempfile::tempdir().unwrap();
        let input = ExportInput {
            names: &names,
            masks: &masks,
            p_values: Some(&p),
            effects: Some(&e),
            tested: Some(&t),
        };
        write_export(dir.path(), &input).unwrap();
        let g = std::fs::read_to_string(dir.path().join("graph.graphml")).unwrap();
        assert!(g.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<graphml "));
        for key in ["lag", "p", "val"] {
            assert!(
                g.contains(&format!(
                    "<key id=\"{key}\" for=\"edge\" attr.name=\"{key}\""
                )),
                "{key}"
            );
        }
        assert!(g.contains("<graph id=\"lagged\" edgedefault=\"directed\">"));
        assert_eq!(g.matches("<node id=").count(), 8);
        assert_eq!(g.matches("<edge ").count(), 4);
        assert!(g.contains(
            "<edge source=\"order@t-1\" target=\"stock@t\">\n      <data key=\"lag\">1</data>\n      \
             <data key=\"p\">0.12</data>\n      <data key=\"val\">-0.24</data>\n    </edge>"
        ));
        // every opened element is closed (no stray markup from names)
        assert_eq!(g.matches("<edge ").count(), g.matches("</edge>").count());
        assert_eq!(g.matches("<node ").count(), g.matches("</node>").count());
        assert!(g.trim_end().ends_with("</graphml>"));
        assert_eq!(xml_escape("a<&>\"'"), "a&lt;&amp;&gt;&quot;&apos;");
    }

    #[test]
    fn bad_input_is_refused_naming_the_entry() {
        let (names, masks, mut p, _, _) = with_values();
        p.set(Var::g(1, 0), Var::a(0, -1), f64::NAN).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let input = ExportInput {
            p_values: Some(&p),
            ..ExportInput::masks(&names, &masks)
        };
        let e = write_export(dir.path(), &input).unwrap_err().to_string();
        assert!(
            e.contains("order@t-1 → stock@t") && e.contains("NaN"),
            "{e}"
        );
        // nothing written on refusal
        assert!(!dir.path().join("graph.npy").exists());
        let other = VarNames::canonical(3, 1);
        let e = write_export(dir.path(), &ExportInput::masks(&other, &masks)).unwrap_err();
        assert!(e.to_string().contains("d = 3"), "{e}");
        let wrong = EdgeMatrix::filled(2, 2, 0.5);
        let input = ExportInput {
            effects: Some(&wrong),
            ..ExportInput::masks(&names, &masks)
        };
        assert!(write_export(dir.path(), &input).is_err());
    }

    #[test]
    fn the_directory_is_created_and_files_replaced() {
        let (names, masks) = small();
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("a/b");
        write_export(&dir, &ExportInput::masks(&names, &masks)).unwrap();
        let empty = Masks::empty(2, 1).unwrap();
        write_export(&dir, &ExportInput::masks(&names, &empty)).unwrap();
        let csv = std::fs::read_to_string(dir.join("edges.csv")).unwrap();
        assert_eq!(csv, "source,target,lag,p,val\n");
        let mut listed: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        listed.sort();
        let mut want: Vec<String> = EXPORT_FILES.iter().map(|s| s.to_string()).collect();
        want.sort();
        assert_eq!(listed, want, "no temporaries left");
    }
}
