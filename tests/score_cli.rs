//! `adacred score` through the built binary: a generated dataset's masks.json is the truth; the
//! estimates (a Tigramite `<U3` graph.npy, an edges.csv, a numeric (N, N, 2) f8 array, a
//! credit set) are written here by hand with a known number of missing and added edges, and
//! the expected SHD, counts and g^min are computed here from masks.json alone (an independent
//! count, not the code under test). An export of the truth scores SHD 0; bad inputs exit 2
//! naming the file.

mod common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde_json::Value;

use common::{adacred, text};

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// The truth as read here: d, m and the lagged edges (source, target) in the variable order
/// [g…, a…, r] (index of a_k = d + k, of r = d + m).
struct Truth {
    dir: PathBuf,
    d: usize,
    m: usize,
    edges: BTreeSet<(usize, usize)>,
}

impl Truth {
    fn n(&self) -> usize {
        self.d + self.m + 1
    }
    fn r(&self) -> usize {
        self.d + self.m
    }
    /// Every (source, target) of the five blocks: target a latent or r, not r → r.
    fn block_entries(&self) -> Vec<(usize, usize)> {
        let mut v = Vec::new();
        for s in 0..self.n() {
            for t in (0..self.d).chain([self.r()]) {
                if !(s == self.r() && t == self.r()) {
                    v.push((s, t));
                }
            }
        }
        v
    }
    /// g^min of an edge set, computed here: latents with g → r, then their latent parents,
    /// until nothing is added.
    fn g_min(&self, edges: &BTreeSet<(usize, usize)>) -> Vec<usize> {
        let mut inset: Vec<bool> = (0..self.d)
            .map(|i| edges.contains(&(i, self.r())))
            .collect();
        loop {
            let mut changed = false;
            for &(s, t) in edges {
                if s < self.d && t < self.d && inset[t] && !inset[s] {
                    inset[s] = true;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        (0..self.d).filter(|&i| inset[i]).collect()
    }
}

fn bits(v: &Value) -> Vec<bool> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_i64().unwrap() == 1)
        .collect()
}

/// Generates a small dataset and reads its masks.json with serde_json only.
// the indices are the point: each mask entry becomes an edge between variable indices
#[allow(clippy::needless_range_loop)]
fn truth(tmp: &Path) -> Truth {
    let dir = tmp.join("data");
    let o = adacred(&[
        "generate",
        "--seed",
        "7",
        "--d",
        "5",
        "--m",
        "2",
        "--distractors",
        "1",
        "--episodes",
        "3",
        "--horizon",
        "10",
        "--format",
        "csv",
        "--out",
        p(&dir),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let masks: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("masks.json")).unwrap()).unwrap();
    let gg: Vec<Vec<bool>> = masks["g_to_g"]
        .as_array()
        .unwrap()
        .iter()
        .map(bits)
        .collect();
    let ag: Vec<Vec<bool>> = masks["a_to_g"]
        .as_array()
        .unwrap()
        .iter()
        .map(bits)
        .collect();
    let (rg, gr, ar) = (
        bits(&masks["r_to_g"]),
        bits(&masks["g_to_r"]),
        bits(&masks["a_to_r"]),
    );
    let (d, m) = (gr.len(), ar.len());
    let r = d + m;
    let mut edges = BTreeSet::new();
    for i in 0..d {
        for j in 0..d {
            if gg[i][j] {
                edges.insert((j, i)); // g_j@t-1 → g_i@t
            }
        }
        for k in 0..m {
            if ag[i][k] {
                edges.insert((d + k, i));
            }
        }
        if rg[i] {
            edges.insert((r, i));
        }
        if gr[i] {
            edges.insert((i, r));
        }
    }
    for k in 0..m {
        if ar[k] {
            edges.insert((d + k, r));
        }
    }
    let t = Truth { dir, d, m, edges };
    assert!(t.edges.len() >= 3, "the test needs a few true edges");
    t
}

/// The NPY 1.0 header, padded with spaces and a newline to a multiple of 64 bytes.
fn npy_header(descr: &str, shape: &[usize]) -> Vec<u8> {
    let s: Vec<String> = shape.iter().map(|x| x.to_string()).collect();
    let dict = format!(
        "{{'descr': '{descr}', 'fortran_order': False, 'shape': ({}), }}",
        s.join(", ")
    );
    let mut h = dict.into_bytes();
    while (10 + h.len() + 1) % 64 != 0 {
        h.push(b' ');
    }
    h.push(b'\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(h.len() as u16).to_le_bytes());
    out.extend_from_slice(&h);
    out
}

/// A `<U3` (n, n, 2) graph with `marks[(i, j, lag)]`, as np.save(results["graph"]) writes.
fn write_u3(path: &Path, n: usize, marks: &[(usize, usize, usize, &str)]) {
    let mut out = npy_header("<U3", &[n, n, 2]);
    for i in 0..n {
        for j in 0..n {
            for k in 0..2 {
                let mark = marks
                    .iter()
                    .find(|e| (e.0, e.1, e.2) == (i, j, k))
                    .map_or("", |e| e.3);
                let mut c = mark.chars();
                for _ in 0..3 {
                    out.extend_from_slice(&c.next().map_or(0, |c| c as u32).to_le_bytes());
                }
            }
        }
    }
    std::fs::write(path, out).unwrap();
}

/// A numeric `<f8` (n, n, 2) graph: 1.0 at the given entries.
fn write_f8(path: &Path, n: usize, ones: &[(usize, usize, usize)], fill: f64) {
    let mut out = npy_header("<f8", &[n, n, 2]);
    for i in 0..n {
        for j in 0..n {
            for k in 0..2 {
                let x = if ones.contains(&(i, j, k)) { 1.0 } else { fill };
                out.extend_from_slice(&f64::to_le_bytes(x));
            }
        }
    }
    std::fs::write(path, out).unwrap();
}

/// The estimate: the truth without its first two edges, with the first two non-edges of the
/// blocks added.
fn estimate(t: &Truth) -> (BTreeSet<(usize, usize)>, usize, usize) {
    let mut est = t.edges.clone();
    let missing: Vec<_> = t.edges.iter().copied().take(2).collect();
    for e in &missing {
        est.remove(e);
    }
    let added: Vec<_> = t
        .block_entries()
        .into_iter()
        .filter(|e| !t.edges.contains(e))
        .take(2)
        .collect();
    est.extend(added.iter().copied());
    (est, missing.len(), added.len())
}

fn score_json(args: &[&str]) -> Value {
    let mut all = vec!["score", "--json"];
    all.extend_from_slice(args);
    let o = adacred(&all);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn usizes(v: &Value) -> Vec<usize> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap() as usize)
        .collect()
}

/// The counts every graph estimate must give.
fn check_counts(t: &Truth, est: &BTreeSet<(usize, usize)>, r: &Value) {
    let tp = est.intersection(&t.edges).count();
    let fp = est.difference(&t.edges).count();
    let fn_ = t.edges.difference(est).count();
    assert_eq!(
        (r["tp"].as_u64(), r["fp"].as_u64(), r["fn"].as_u64()),
        (Some(tp as u64), Some(fp as u64), Some(fn_ as u64)),
        "{r:#}"
    );
    assert_eq!(r["shd"], fp + fn_);
    let block_shd: u64 = r["blocks"]
        .as_object()
        .unwrap()
        .values()
        .map(|b| b["shd"].as_u64().unwrap())
        .sum();
    assert_eq!(block_shd, (fp + fn_) as u64);
    assert_eq!(r["blocks"].as_object().unwrap().len(), 5);
    let want_p = if tp + fp == 0 {
        1.0
    } else {
        tp as f64 / (tp + fp) as f64
    };
    assert!((r["precision"].as_f64().unwrap() - want_p).abs() < 1e-12);
    let (gt, ge) = (t.g_min(&t.edges), t.g_min(est));
    assert_eq!(usizes(&r["g_min_true"]), gt);
    assert_eq!(usizes(&r["g_min_estimate"]), ge);
    assert_eq!(r["g_min_exact"], gt == ge);
}

fn has_extra(r: &Value, source: &str, target: &str, lag: u64, mark: &str) -> bool {
    r["extra"].as_array().unwrap().iter().any(|x| {
        x["source"] == source && x["target"] == target && x["lag"] == lag && x["mark"] == mark
    })
}

fn canonical(t: &Truth, i: usize) -> String {
    if i < t.d {
        format!("g{i}")
    } else if i < t.d + t.m {
        format!("a{}", i - t.d)
    } else {
        "r".into()
    }
}

#[test]
fn a_tigramite_graph_scores_the_independent_shd_and_lists_extras() {
    let tmp = tempfile::tempdir().unwrap();
    let t = truth(tmp.path());
    let (est, n_missing, n_added) = estimate(&t);
    let (n, d, r) = (t.n(), t.d, t.r());
    let mut marks: Vec<(usize, usize, usize, &str)> =
        est.iter().map(|&(s, tg)| (s, tg, 1, "-->")).collect();
    // outside the blocks: a contemporaneous link (both of Tigramite's entries), an edge into
    // a0@t, r → r
    marks.extend([
        (0, 1, 0, "-->"),
        (1, 0, 0, "<--"),
        (0, d, 1, "-->"),
        (r, r, 1, "-->"),
    ]);
    let g = tmp.path().join("graph.npy");
    write_u3(&g, n, &marks);
    let rep = score_json(&["--truth", p(&t.dir), "--estimate", p(&g)]);
    check_counts(&t, &est, &rep);
    assert_eq!(rep["shd"], n_missing + n_added);
    assert_eq!(
        rep["extra"].as_array().unwrap().len(),
        4,
        "{:#}",
        rep["extra"]
    );
    assert!(has_extra(&rep, "g0", "g1", 0, "-->"));
    assert!(has_extra(&rep, "g1", "g0", 0, "<--"));
    assert!(has_extra(&rep, "g0", "a0", 1, "-->"));
    assert!(has_extra(&rep, "r", "r", 1, "-->"));
    assert_eq!(rep["format"], "tigramite");
    // the text table: exit 0 although the SHD is not 0, the blocks and the missing edges named
    let o = adacred(&["score", "--truth", p(&t.dir), "--estimate", p(&g)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let s = text(&o);
    let (ms, mt) = *t.edges.iter().next().unwrap();
    assert!(
        s.contains("g_to_g")
            && s.contains(&format!(
                "{}@t-1 → {}@t",
                canonical(&t, ms),
                canonical(&t, mt)
            ))
            && s.contains("g0@t --> g1@t  (lag 0)"),
        "{s}"
    );
}

#[test]
fn an_edges_csv_and_a_numeric_array_score_the_same_counts() {
    let tmp = tempfile::tempdir().unwrap();
    let t = truth(tmp.path());
    let (est, n_missing, n_added) = estimate(&t);
    let (n, d, r) = (t.n(), t.d, t.r());
    // CSV, canonical names, p / val columns (one empty), extras as rows
    let mut csv = String::from("source,target,lag,p,val\n");
    for &(s, tg) in &est {
        csv.push_str(&format!(
            "{},{},1,0.001,\n",
            canonical(&t, s),
            canonical(&t, tg)
        ));
    }
    csv.push_str("g0,g1,0,,\ng0,a0,1,,\nr,r,1,,\n");
    let f = tmp.path().join("edges.csv");
    std::fs::write(&f, csv).unwrap();
    let rep = score_json(&["--truth", p(&t.dir.join("masks.json")), "--estimate", p(&f)]);
    check_counts(&t, &est, &rep);
    assert_eq!(rep["shd"], n_missing + n_added);
    assert_eq!(rep["extra"].as_array().unwrap().len(), 3);
    assert!(has_extra(&rep, "g0", "g1", 0, "-->") && has_extra(&rep, "g0", "a0", 1, "-->"));
    // a numeric 0/1 f8 array, given without extension: --format tigramite
    let mut ones: Vec<(usize, usize, usize)> = est.iter().map(|&(s, tg)| (s, tg, 1)).collect();
    ones.extend([(0, 1, 0), (0, d, 1), (r, r, 1)]);
    let a = tmp.path().join("adjacency");
    write_f8(&a, n, &ones, 0.0);
    let rep = score_json(&[
        "--truth",
        p(&t.dir),
        "--estimate",
        p(&a),
        "--format",
        "tigramite",
    ]);
    check_counts(&t, &est, &rep);
    assert_eq!(rep["extra"].as_array().unwrap().len(), 3);
    // the same estimate as masks.json (by content: a .json object)
    let json_of = |pred: &dyn Fn(usize, usize) -> bool, rows: usize, cols: usize| -> Value {
        (0..rows)
            .map(|i| (0..cols).map(|j| u8::from(pred(i, j))).collect::<Vec<_>>())
            .collect::<Vec<_>>()
            .into()
    };
    let m = t.m;
    let masks = serde_json::json!({
        "g_to_g": json_of(&|i, j| est.contains(&(j, i)), d, d),
        "a_to_g": json_of(&|i, k| est.contains(&(d + k, i)), d, m),
        "r_to_g": (0..d).map(|i| u8::from(est.contains(&(r, i)))).collect::<Vec<_>>(),
        "g_to_r": (0..d).map(|i| u8::from(est.contains(&(i, r)))).collect::<Vec<_>>(),
        "a_to_r": (0..m).map(|k| u8::from(est.contains(&(d + k, r)))).collect::<Vec<_>>(),
        "g_to_o": vec![1; d],
    });
    let mf = tmp.path().join("est.json");
    std::fs::write(&mf, masks.to_string()).unwrap();
    let rep = score_json(&["--truth", p(&t.dir), "--estimate", p(&mf)]);
    check_counts(&t, &est, &rep);
    assert_eq!(rep["format"], "masks");
    assert!(rep["extra"].as_array().unwrap().is_empty());
}

#[test]
fn a_credit_set_is_graded_against_g_min() {
    let tmp = tempfile::tempdir().unwrap();
    let t = truth(tmp.path());
    let gt = t.g_min(&t.edges);
    // drop the first g^min latent, add the first latent outside it (the distractor)
    let outside: Vec<usize> = (0..t.d).filter(|i| !gt.contains(i)).collect();
    assert!(!gt.is_empty() && !outside.is_empty(), "{gt:?}");
    let mut set: Vec<usize> = gt[1..].to_vec();
    set.push(outside[0]);
    let list: Vec<String> = set.iter().map(usize::to_string).collect();
    let rep = score_json(&["--truth", p(&t.dir), "--estimate-credit", &list.join(",")]);
    assert_eq!(
        (rep["tp"].as_u64(), rep["fp"].as_u64(), rep["fn"].as_u64()),
        (Some(gt.len() as u64 - 1), Some(1), Some(1))
    );
    assert_eq!(rep["shd"], 2);
    assert_eq!(rep["g_min_exact"], false);
    assert_eq!(usizes(&rep["g_min_true"]), gt);
    assert_eq!(rep["g_min_missing"][0], format!("g{}", gt[0]));
    // the exact set from a JSON file, by names
    let f = tmp.path().join("credit.json");
    let names: Vec<String> = gt.iter().map(|i| format!("g{i}")).collect();
    std::fs::write(&f, serde_json::to_string(&names).unwrap()).unwrap();
    let rep = score_json(&[
        "--truth",
        p(&t.dir),
        "--estimate",
        p(&f),
        "--format",
        "credit",
    ]);
    assert_eq!(
        (rep["shd"].as_u64(), rep["g_min_exact"].as_bool()),
        (Some(0), Some(true))
    );
    // detected as credit by content (a JSON list)
    let rep = score_json(&["--truth", p(&t.dir), "--estimate", p(&f)]);
    assert_eq!(rep["format"], "credit");
}

#[test]
fn the_estimates_own_variable_order_and_names_are_honoured() {
    let tmp = tempfile::tempdir().unwrap();
    let t = truth(tmp.path());
    let (est, _, _) = estimate(&t);
    let n = t.n();
    // the user's names, in [g…, a…, r] order, and a Tigramite order that reverses them
    let user: Vec<String> = (0..n)
        .map(|i| format!("v{}_{}", i, canonical(&t, i).to_uppercase()))
        .collect();
    let tn = tmp.path().join("truth_names.json");
    std::fs::write(&tn, serde_json::to_string(&user).unwrap()).unwrap();
    let perm: Vec<usize> = (0..n).rev().collect(); // array index → variable
    let pos = |v: usize| perm.iter().position(|&x| x == v).unwrap();
    let order: Vec<&String> = perm.iter().map(|&v| &user[v]).collect();
    let vn = tmp.path().join("var_names.json");
    std::fs::write(&vn, serde_json::to_string(&order).unwrap()).unwrap();
    let marks: Vec<(usize, usize, usize, &str)> = est
        .iter()
        .map(|&(s, tg)| (pos(s), pos(tg), 1, "-->"))
        .collect();
    let g = tmp.path().join("perm.npy");
    write_u3(&g, n, &marks);
    let args = [
        "--truth",
        p(&t.dir),
        "--estimate",
        p(&g),
        "--var-names",
        p(&vn),
        "--truth-names",
        p(&tn),
    ];
    let rep = score_json(&args);
    check_counts(&t, &est, &rep);
    let o = adacred(&[&["score"][..], &args[..]].concat());
    let s = text(&o);
    let (ms, mt) = *t.edges.iter().next().unwrap();
    assert!(
        s.contains(&format!("{}@t-1 → {}@t", user[ms], user[mt])),
        "{s}"
    );
    // the same names list with canonical names works without --truth-names
    let canon: Vec<String> = perm.iter().map(|&v| canonical(&t, v)).collect();
    std::fs::write(&vn, serde_json::to_string(&canon).unwrap()).unwrap();
    let rep = score_json(&[
        "--truth",
        p(&t.dir),
        "--estimate",
        p(&g),
        "--var-names",
        p(&vn),
    ]);
    check_counts(&t, &est, &rep);
}

#[test]
fn an_export_of_the_truth_scores_zero() {
    use adacred::causal::{Masks, VarNames};
    use adacred::experiments::export::{ExportInput, write_export};
    let tmp = tempfile::tempdir().unwrap();
    let t = truth(tmp.path());
    let masks =
        Masks::from_json(&std::fs::read_to_string(t.dir.join("masks.json")).unwrap()).unwrap();
    let names = VarNames::new(
        (0..t.d).map(|i| format!("lat{i}")).collect(),
        (0..t.m).map(|k| format!("act{k}")).collect(),
        "reward".into(),
    )
    .unwrap();
    let out = tmp.path().join("export");
    write_export(&out, &ExportInput::masks(&names, &masks)).unwrap();
    let rep = score_json(&[
        "--truth",
        p(&t.dir),
        "--estimate",
        p(&out.join("graph.npy")),
    ]);
    assert_eq!(
        (rep["shd"].as_u64(), rep["g_min_exact"].as_bool()),
        (Some(0), Some(true))
    );
    assert_eq!(rep["tp"], t.edges.len());
    assert!(rep["extra"].as_array().unwrap().is_empty());
    let rep = score_json(&[
        "--truth",
        p(&t.dir),
        "--estimate",
        p(&out.join("edges.csv")),
        "--truth-names",
        p(&out.join("var_names.json")),
    ]);
    assert_eq!(
        (rep["shd"].as_u64(), rep["g_min_exact"].as_bool()),
        (Some(0), Some(true))
    );
    assert_eq!(rep["names"][0], "lat0");
    // without the names the CSV's names are unknown: exit 2, naming the file and the flag
    let o = adacred(&[
        "score",
        "--truth",
        p(&t.dir),
        "--estimate",
        p(&out.join("edges.csv")),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("edges.csv")
            && text(&o).contains("`lat")
            && text(&o).contains("--truth-names"),
        "{}",
        text(&o)
    );
}

#[test]
fn bad_inputs_exit_2_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let t = truth(tmp.path());
    let n = t.n();
    let run2 = |args: &[&str], needles: &[&str]| {
        let mut all = vec!["score", "--truth", p(&t.dir)];
        all.extend_from_slice(args);
        let o = adacred(&all);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        for s in needles {
            assert!(text(&o).contains(s), "{args:?}: `{s}` not in {}", text(&o));
        }
    };
    // wrong N: both shapes
    let small = tmp.path().join("small.npy");
    write_u3(&small, n - 1, &[]);
    let want = format!("({n}, {n}, τ_max + 1)");
    let found = format!("({0}, {0}, 2)", n - 1);
    run2(&["--estimate", p(&small)], &["small.npy", &found, &want]);
    // an unknown dtype
    let c16 = tmp.path().join("complex.npy");
    let mut b = npy_header("<c16", &[n, n, 2]);
    b.extend(std::iter::repeat_n(0u8, n * n * 2 * 16));
    std::fs::write(&c16, b).unwrap();
    run2(&["--estimate", p(&c16)], &["complex.npy", "'<c16'"]);
    // a p_matrix-like array is not a graph
    let pm = tmp.path().join("p_matrix.npy");
    write_f8(&pm, n, &[], 0.5);
    run2(&["--estimate", p(&pm)], &["p_matrix.npy", "0 or 1"]);
    // unknown names in --var-names
    let vn = tmp.path().join("names.json");
    let mut list: Vec<String> = (0..n).map(|i| canonical(&t, i)).collect();
    list[1] = "bogus".into();
    std::fs::write(&vn, serde_json::to_string(&list).unwrap()).unwrap();
    let g = tmp.path().join("g.npy");
    write_u3(&g, n, &[]);
    run2(
        &["--estimate", p(&g), "--var-names", p(&vn)],
        &["names.json", "`bogus`"],
    );
    // a credit index out of range
    run2(
        &["--estimate-credit", "0,99"],
        &["--estimate-credit", "99", "out of range"],
    );
    // unknown keys in a masks estimate
    let masks = std::fs::read_to_string(t.dir.join("masks.json")).unwrap();
    let typo = tmp.path().join("typo.json");
    std::fs::write(&typo, masks.replacen("\"g_to_o\"", "\"g_to_obs\"", 1)).unwrap();
    run2(&["--estimate", p(&typo)], &["typo.json", "g_to_obs"]);
    // a CSV row naming an unknown variable: file and line
    let csv = tmp.path().join("bad.csv");
    std::fs::write(&csv, "source,target,lag\ng0,r,1\nzz,r,1\n").unwrap();
    run2(&["--estimate", p(&csv)], &["bad.csv", "line 3", "`zz`"]);
    // a missing estimate file; a truth directory without masks.json
    run2(
        &["--estimate", p(&tmp.path().join("nope.npy"))],
        &["nope.npy"],
    );
    let o = adacred(&["score", "--truth", p(tmp.path()), "--estimate", p(&g)]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("no masks.json"), "{}", text(&o));
}
