//! `recover --export` and `learn-masks --export`: the files other tools read (Tigramite's
//! graph / p / val arrays, var_names, an edge list, DOT, GraphML), checked byte by byte against
//! the estimate the same run prints as JSON, and graded back by `score`.

mod common;

use std::path::Path;

use common::{adacred, text};

fn json_of(args: &[&str]) -> serde_json::Value {
    let o = adacred(args);
    assert!(o.status.success(), "{}", text(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// (shape, data offset) of an NPY file with the given dtype descriptor.
fn npy_header(bytes: &[u8], descr: &str) -> (Vec<usize>, usize) {
    assert_eq!(&bytes[..6], b"\x93NUMPY");
    let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + len]).unwrap();
    assert!(header.contains(&format!("'descr': '{descr}'")), "{header}");
    assert!(header.contains("'fortran_order': False"), "{header}");
    assert_eq!((10 + len) % 64, 0, "NEP 1 alignment");
    let shape = header
        .split("'shape': (")
        .nth(1)
        .unwrap()
        .split(')')
        .next()
        .unwrap();
    let shape = shape
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| s.trim().parse().unwrap())
        .collect();
    (shape, 10 + len)
}

/// The `<U3` string at flat index `k` (3 UCS-4 code units, NUL padded).
fn u3(bytes: &[u8], off: usize, k: usize) -> String {
    (0..3)
        .map(|c| {
            let b = &bytes[off + 12 * k + 4 * c..off + 12 * k + 4 * c + 4];
            u32::from_le_bytes([b[0], b[1], b[2], b[3]])
        })
        .take_while(|&u| u != 0)
        .map(|u| char::from_u32(u).unwrap())
        .collect()
}

fn f8(bytes: &[u8], off: usize, k: usize) -> f64 {
    f64::from_le_bytes(bytes[off + 8 * k..off + 8 * k + 8].try_into().unwrap())
}

/// The parent → child pairs (indices into [g…, a…, r]) of a masks.json value.
fn edges_of(masks: &serde_json::Value, d: usize, m: usize) -> Vec<(usize, usize)> {
    let on = |v: &serde_json::Value| v.as_i64().unwrap() == 1;
    let mut e = vec![];
    for i in 0..d {
        for j in 0..d {
            if on(&masks["g_to_g"][i][j]) {
                e.push((j, i));
            }
        }
        for k in 0..m {
            if on(&masks["a_to_g"][i][k]) {
                e.push((d + k, i));
            }
        }
        if on(&masks["r_to_g"][i]) {
            e.push((d + m, i));
        }
        if on(&masks["g_to_r"][i]) {
            e.push((i, d + m));
        }
    }
    for k in 0..m {
        if on(&masks["a_to_r"][k]) {
            e.push((d + k, d + m));
        }
    }
    e.sort();
    e
}

fn check_export(dir: &Path, est: &serde_json::Value, with_effects: bool) {
    let names: Vec<String> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("var_names.json")).unwrap())
            .unwrap();
    let d = est["masks"]["g_to_r"].as_array().unwrap().len();
    let m = est["masks"]["a_to_r"].as_array().unwrap().len();
    let n = d + m + 1;
    assert_eq!(names.len(), n);
    let want = edges_of(&est["masks"], d, m);
    // graph.npy: "-->" exactly at [parent, child, 1]
    let g = std::fs::read(dir.join("graph.npy")).unwrap();
    let (shape, off) = npy_header(&g, "<U3");
    assert_eq!(shape, [n, n, 2]);
    assert_eq!(g.len(), off + 12 * n * n * 2);
    let mut found = vec![];
    for i in 0..n {
        for j in 0..n {
            assert_eq!(u3(&g, off, (i * n + j) * 2), "", "lag 0 is empty");
            match u3(&g, off, (i * n + j) * 2 + 1).as_str() {
                "-->" => found.push((i, j)),
                "" => {}
                other => panic!("unexpected mark {other}"),
            }
        }
    }
    assert_eq!(found, want);
    // p_matrix.npy: the JSON's raw p-values at the tested entries of the lagged slice
    let p = std::fs::read(dir.join("p_matrix.npy")).unwrap();
    let (shape, off) = npy_header(&p, "<f8");
    assert_eq!(shape, [n, n, 2]);
    if with_effects {
        let pv = &est["p_values"];
        for i in 0..d {
            for j in 0..d {
                let want = pv["g_to_g"][i][j].as_f64().unwrap();
                assert_eq!(f8(&p, off, (j * n + i) * 2 + 1), want, "p g{j} → g{i}");
            }
            let want = pv["g_to_r"][i].as_f64().unwrap();
            assert_eq!(f8(&p, off, (i * n + d + m) * 2 + 1), want);
        }
        let v = std::fs::read(dir.join("val_matrix.npy")).unwrap();
        let (_, off) = npy_header(&v, "<f8");
        let eff = &est["effects"];
        for i in 0..d {
            let want = eff["g_to_r"][i].as_f64().unwrap();
            assert_eq!(f8(&v, off, (i * n + d + m) * 2 + 1), want);
        }
    }
    for k in 0..n * n {
        assert_eq!(f8(&p, off, 2 * k), 1.0, "lag 0 untested: p = 1");
    }
    // edges.csv: one row per edge, names from var_names
    let csv = std::fs::read_to_string(dir.join("edges.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next().unwrap(), "source,target,lag,p,val");
    let mut rows: Vec<(usize, usize)> = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f[2], "1");
            let at = |s: &str| names.iter().position(|x| x == s).unwrap();
            (at(f[0]), at(f[1]))
        })
        .collect();
    rows.sort();
    assert_eq!(rows, want);
    // GraphML and DOT name the nodes NAME@t-1 / NAME@t
    let gml = std::fs::read_to_string(dir.join("graph.graphml")).unwrap();
    let dot = std::fs::read_to_string(dir.join("graph.dot")).unwrap();
    let (pa, ch) = want[0];
    for s in [format!("{}@t-1", names[pa]), format!("{}@t", names[ch])] {
        assert!(gml.contains(&format!("\"{s}\"")), "{s} in graphml");
        assert!(dot.contains(&format!("\"{s}\"")), "{s} in dot");
    }
    assert_eq!(gml.matches("<edge ").count(), want.len());
}

#[test]
fn recover_and_learn_masks_export_what_they_print_and_score_grades_it_back() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("ex1");
    let ds = data.to_str().unwrap();
    assert!(
        adacred(&["generate", "--seed", "2", "--out", ds])
            .status
            .success()
    );
    let exp = tmp.path().join("exp");
    let est = json_of(&[
        "recover",
        "--data",
        ds,
        "--json",
        "--export",
        exp.to_str().unwrap(),
    ]);
    check_export(&exp, &est, true);
    // score reads the export back: the SHD recover computed
    for file in ["graph.npy", "edges.csv"] {
        let s = json_of(&[
            "score",
            "--truth",
            ds,
            "--estimate",
            exp.join(file).to_str().unwrap(),
            "--json",
        ]);
        assert_eq!(s["shd"], est["metrics"]["shd"], "{file}");
        assert_eq!(s["g_min_exact"], est["metrics"]["g_min_exact"], "{file}");
    }
    let exp2 = tmp.path().join("exp2");
    let learned = json_of(&[
        "learn-masks",
        "--data",
        ds,
        "--select",
        "bic",
        "--json",
        "--export",
        exp2.to_str().unwrap(),
    ]);
    check_export(&exp2, &learned, false);
}
