//! The live errata catalogue (`adacred errata`, `adacred_experiments::errata::catalogue`): every entry's
//! witness is re-checked here by the independent checkers of `adacred-causal`, from its JSON
//! form only (masks in the masks.json schema, query and path as `g0@2`-style strings), as
//! another tool would.

use adacred_causal::graph::Unrolled;
use adacred_causal::{Masks, Var, g_min};
use adacred_experiments::errata::{E6_ALPHA, catalogue, describe, e6, to_json};

fn vars(v: &serde_json::Value) -> Vec<Var> {
    v.as_array()
        .expect("a list")
        .iter()
        .map(|s| {
            s.as_str()
                .expect("a string")
                .parse()
                .expect("dsep notation")
        })
        .collect()
}

#[test]
fn every_witness_checks_from_its_json() {
    let c = catalogue().unwrap();
    let json = to_json(&c);
    let arr = json.as_array().unwrap();
    assert_eq!(arr.len(), 6);
    for (k, e) in arr.iter().enumerate() {
        assert_eq!(e["id"], format!("E{}", k + 1));
        let masks: Masks = serde_json::from_value(e["masks"].clone()).unwrap();
        let h = e["horizon"].as_u64().unwrap() as usize;
        let u = Unrolled::new(&masks, h).unwrap();
        let (x, y, given, path) = (
            vars(&e["x"]),
            vars(&e["y"]),
            vars(&e["given"]),
            vars(&e["path"]),
        );
        // the path is active given the set, and joins x to y
        u.check_active_path(&path, &given).unwrap();
        assert!(
            x.contains(&path[0]) && y.contains(path.last().unwrap()),
            "{e}"
        );
        assert!(!u.d_separated(&x, &y, &given).unwrap().separated);
        for key in ["paper", "corrected", "property"] {
            assert!(!e[key].as_str().unwrap().is_empty());
        }
        // the corrected query, where the entry has one, is d-separated
        if let Some(g) = e.get("corrected_given") {
            assert!(
                u.d_separated(&x, &y, &vars(g)).unwrap().separated,
                "{}",
                e["id"]
            );
        }
    }
    // E1 is the minimal case of docs/THEORY.md
    let e1 = &c[0];
    assert_eq!(describe(&e1.masks), "d=2 m=0: g0→g1, g0→r, r→g0");
    // E2 holds under do(a)
    let e2 = &c[1];
    let ui = Unrolled::intervened(&e2.masks, e2.horizon).unwrap();
    assert!(ui.d_separated(&e2.x, &e2.y, &e2.given).unwrap().separated);
    // E3: the gain support, recomputed here from the masks and the model the entry states
    // (not read from its JSON), is a strict subset of g^min, and equals the printed support
    let e3 = &c[2];
    let (gain, sup) = e3_gain_recomputed(&e3.masks);
    let printed: Vec<usize> = serde_json::from_value(e3.numbers["gain_support"].clone()).unwrap();
    assert_eq!(sup, printed, "recomputed gain {gain:?}");
    let printed_gain: Vec<Vec<f64>> = serde_json::from_value(e3.numbers["gain"].clone()).unwrap();
    for (a, b) in gain.iter().zip(&printed_gain[0]) {
        assert!(
            (a - b).abs() <= 1e-7,
            "gain {gain:?} vs printed {printed_gain:?}"
        );
    }
    let gm = g_min(&e3.masks);
    assert!(!sup.is_empty() && sup.len() < gm.len() && sup.iter().all(|j| gm.contains(j)));
    let unread: usize = serde_json::from_value(e3.numbers["unread_latent"].clone()).unwrap();
    assert!(gm.contains(&unread) && !sup.contains(&unread));
    // E5: compact strictly contains g^min
    let e5 = &c[4];
    assert!(adacred_causal::compact_set(&e5.masks).len() > g_min(&e5.masks).len());
}

/// The LQR gain of the E3 entry's model, as its explanation states it (self-loops 0.5, other
/// g→g edges 0.4 with rows scaled to absolute sum ≤ 0.9, a→g weight 1, Q = diag(c_gr), R = I,
/// γ = 0.95), computed here by the Riccati recursion from P = 0 (dynamic programming,
/// Bertsekas I §4.1) with plain arrays — not by the synthetic crate's doubling solver the
/// catalogue uses. One action dimension (the E3 search space): R + γBᵀPB is a scalar.
/// Returns K (a = −K g) and its support (columns above 1e-9 · max(1, max |K|)).
fn e3_gain_recomputed(m: &Masks) -> (Vec<f64>, Vec<usize>) {
    let d = m.d();
    assert_eq!(m.m(), 1, "the E3 search has one action dimension");
    let g = 0.95;
    let mut a = vec![vec![0.0f64; d]; d];
    for (i, row) in a.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            if m.g_to_g(i, j) {
                *x = if i == j { 0.5 } else { 0.4 };
            }
        }
        let s: f64 = row.iter().map(|x| x.abs()).sum();
        if s > 0.9 {
            row.iter_mut().for_each(|x| *x *= 0.9 / s);
        }
    }
    let b: Vec<f64> = (0..d)
        .map(|i| f64::from(u8::from(m.a_to_g(i, 0))))
        .collect();
    let q: Vec<f64> = (0..d).map(|i| f64::from(u8::from(m.g_to_r(i)))).collect();
    let mut p = vec![vec![0.0; d]; d];
    let mut k = vec![0.0; d];
    for _ in 0..5000 {
        // u = PB, v = AᵀPB, s = R + γBᵀPB
        let pb: Vec<f64> = (0..d)
            .map(|i| (0..d).map(|j| p[i][j] * b[j]).sum())
            .collect();
        let v: Vec<f64> = (0..d)
            .map(|i| (0..d).map(|j| a[j][i] * pb[j]).sum())
            .collect();
        let s = 1.0 + g * (0..d).map(|i| b[i] * pb[i]).sum::<f64>();
        let mut next = vec![vec![0.0; d]; d];
        for i in 0..d {
            for j in 0..d {
                let apa: f64 = (0..d)
                    .flat_map(|x| (0..d).map(move |y| (x, y)))
                    .map(|(x, y)| a[x][i] * p[x][y] * a[y][j])
                    .sum();
                next[i][j] = if i == j { q[i] } else { 0.0 } + g * apa - g * g * v[i] * v[j] / s;
            }
        }
        k = v.iter().map(|x| g * x / s).collect();
        let change = (0..d)
            .flat_map(|i| (0..d).map(move |j| (i, j)))
            .map(|(i, j)| (next[i][j] - p[i][j]).abs())
            .fold(0.0, f64::max);
        p = next;
        if change < 1e-15 {
            break;
        }
    }
    let scale = k.iter().map(|x| x.abs()).fold(1.0, f64::max);
    let sup = (0..d).filter(|&j| k[j].abs() > 1e-9 * scale).collect();
    (k, sup)
}

/// E6 (proofs-tests/tests/e6_test_choice.rs states the rates): the catalogue entry is a miss
/// by Fisher-z and a find by RCIT.
#[test]
fn the_e6_entry_is_a_miss_and_a_find() {
    let e = e6().unwrap();
    let pf = e.numbers["fisher_z_p"].as_f64().unwrap();
    let pr = e.numbers["rcit_p"].as_f64().unwrap();
    assert!(pf > E6_ALPHA && pr < E6_ALPHA);
}
