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
    // E3: the gain support is a strict subset of g^min
    let e3 = &c[2];
    let sup: Vec<usize> = serde_json::from_value(e3.numbers["gain_support"].clone()).unwrap();
    let gm = g_min(&e3.masks);
    assert!(sup.len() < gm.len() && sup.iter().all(|j| gm.contains(j)));
    // E5: compact strictly contains g^min
    let e5 = &c[4];
    assert!(adacred_causal::compact_set(&e5.masks).len() > g_min(&e5.masks).len());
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
