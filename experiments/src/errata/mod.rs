//! The live errata catalogue (docs/THEORY.md, E1–E6): for each erratum of the AdaCred paper, a
//! minimal counterexample **found by search over small structures and checked at run time**,
//! with the paper's statement, the corrected statement and the property test that checks it.
//!
//! Every search enumerates structures ([`adacred_causal::structures::enumerate`]) in a fixed order — d = 1, 2, … latents; within one d,
//! by number of edges, then by the edge pattern read as a binary number (slot order:
//! g→r, r→g, g→g by parent then child, a→g, a→r, policy) — and returns the first structure that shows the
//! erratum. The witness is then re-checked by an independent route (an active path checked
//! against Pearl's definition by [`adacred_causal::check_active_path`], the corrected query
//! answered by d-separation, the gain recomputed, the p-values recomputed).
//!
//! | id | witness | found on |
//! |----|---------|----------|
//! | E1 | open path g_{j,t} … r_{t+k} given g^min_t | masks, m = 0 |
//! | E2 | open path through an action, closed under do(a) | masks, m = 1, policy |
//! | E3 | numeric: LQR gain columns vs g^min | linear-quadratic model, m = 1 |
//! | E4 | open path given the paper's Theorem 2 set (no r_{t-1}) | masks, m = 0 |
//! | E5 | the edge that makes a non-minimal latent compact | masks, m = 0, no observation edges |
//! | E6 | numeric: Fisher-z vs RCIT p-values on g_1 = g_0² + ε | samples of a 2-latent model |
//!
//! Queries and paths use absolute times of the DBN unrolled over slices 0..=`horizon`
//! ([`adacred_causal::Unrolled::new`]), so `adacred dsep` can re-check them.

mod e1;
mod e2;
mod e3;
mod e4;
mod e5;
mod e6;
mod search;

use std::fmt;

use adacred_causal::{Masks, Var};
use serde_json::{Value, json};

pub use e1::e1;
pub use e2::e2;
pub use e3::e3;
pub use e4::e4;
pub use e5::e5;
pub use e6::{E6_ALPHA, E6_SIZES, e6};

use crate::error::{ExperimentsError, Result};

/// One erratum with its live counterexample.
#[derive(Debug, Clone, PartialEq)]
pub struct Erratum {
    /// `E1` … `E6`.
    pub id: &'static str,
    /// Short title.
    pub title: &'static str,
    /// The paper's statement, with section / equation.
    pub paper: &'static str,
    /// The corrected statement (docs/THEORY.md).
    pub corrected: &'static str,
    /// The property test that checks it (`file::test`).
    pub property: &'static str,
    /// The structure the counterexample was found on.
    pub masks: Masks,
    /// The unrolled graph the query lives in (slices 0..=horizon).
    pub horizon: usize,
    /// Query X.
    pub x: Vec<Var>,
    /// Query Y.
    pub y: Vec<Var>,
    /// Query Z (the conditioning set).
    pub given: Vec<Var>,
    /// Whether X ⟂_d Y | Z in the unrolled graph (false for every active-path witness).
    pub separated: bool,
    /// The witness path, node by node: an active path from X to Y given Z.
    pub path: Vec<Var>,
    /// The path with edge directions (`g1@6 ← g0@5 → r@6`).
    pub path_text: String,
    /// What the witness shows, in one or two sentences.
    pub explanation: String,
    /// Number of structures (or sample sizes, E6) examined before the first hit.
    pub searched: usize,
    /// Every re-check passed (the catalogue is built only if so; kept for the JSON).
    pub checked: bool,
    /// Extra numbers of the witness (gain, p-values, the corrected query, …), by name.
    pub numbers: serde_json::Map<String, Value>,
}

/// A failed re-check of erratum `id`.
fn recheck(id: &'static str, reason: &str) -> ExperimentsError {
    ExperimentsError::Recheck {
        id,
        reason: reason.into(),
    }
}

fn strings(v: &[Var]) -> Vec<String> {
    v.iter().map(Var::to_string).collect()
}

fn set_text(v: &[Var]) -> String {
    format!("{{{}}}", strings(v).join(", "))
}

impl Erratum {
    /// The JSON object: `id`, `masks` (masks.json schema), `x`, `y`, `given`, `path` as lists of
    /// variables in the dsep notation (`g0@2`, `r@3`), and every other field.
    pub fn to_json(&self) -> Value {
        let mut o = json!({
            "id": self.id,
            "title": self.title,
            "paper": self.paper,
            "corrected": self.corrected,
            "property": self.property,
            "masks": self.masks,
            "horizon": self.horizon,
            "x": strings(&self.x),
            "y": strings(&self.y),
            "given": strings(&self.given),
            "separated": self.separated,
            "path": strings(&self.path),
            "path_text": self.path_text,
            "explanation": self.explanation,
            "searched": self.searched,
            "checked": self.checked,
        });
        if let Value::Object(m) = &mut o {
            for (k, v) in &self.numbers {
                m.insert(k.clone(), v.clone());
            }
        }
        o
    }
}

fn value_text(v: &Value) -> String {
    match v {
        Value::Number(n) => match n.as_f64() {
            Some(x) if n.is_f64() => format!("{x:.4e}"),
            _ => n.to_string(),
        },
        Value::String(s) => s.clone(),
        Value::Array(a) => format!(
            "[{}]",
            a.iter().map(value_text).collect::<Vec<_>>().join(", ")
        ),
        other => other.to_string(),
    }
}

impl fmt::Display for Erratum {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{} — {}", self.id, self.title)?;
        writeln!(f, "  paper:     {}", self.paper)?;
        writeln!(f, "  corrected: {}", self.corrected)?;
        writeln!(f, "  property:  {}", self.property)?;
        writeln!(
            f,
            "  found on:  {} (search examined {}; re-checked: {})",
            crate::errata::describe(&self.masks),
            self.searched,
            if self.checked { "yes" } else { "NO" }
        )?;
        writeln!(
            f,
            "  query:     {} {} {} | {}   (slices 0..={})",
            set_text(&self.x),
            if self.separated { "⟂" } else { "not ⟂" },
            set_text(&self.y),
            set_text(&self.given),
            self.horizon
        )?;
        writeln!(f, "  witness:   {}", self.path_text)?;
        for (k, v) in &self.numbers {
            writeln!(f, "  {k}: {}", value_text(v))?;
        }
        writeln!(f, "  why:       {}", self.explanation)
    }
}

/// One line per structure: `d=2 m=0: g0→g1, g0→r, r→g0 | policy g1→a0`.
pub fn describe(m: &Masks) -> String {
    let (d, mm) = (m.d(), m.m());
    let mut e = Vec::new();
    for i in 0..d {
        for j in 0..d {
            if m.g_to_g(i, j) {
                e.push(format!("g{j}→g{i}"));
            }
        }
        for k in 0..mm {
            if m.a_to_g(i, k) {
                e.push(format!("a{k}→g{i}"));
            }
        }
    }
    e.extend((0..d).filter(|&i| m.g_to_r(i)).map(|i| format!("g{i}→r")));
    e.extend((0..mm).filter(|&k| m.a_to_r(k)).map(|k| format!("a{k}→r")));
    e.extend((0..d).filter(|&i| m.r_to_g(i)).map(|i| format!("r→g{i}")));
    let mut s = format!("d={d} m={mm}: {}", e.join(", "));
    if m.has_policy() {
        let p: Vec<String> = (0..mm)
            .flat_map(|k| (0..d).filter(move |&j| m.policy(k, j)).map(move |j| (j, k)))
            .map(|(j, k)| format!("g{j}→a{k}"))
            .collect();
        s.push_str(&format!(" | policy {}", p.join(", ")));
    }
    s
}

/// All six errata, computed live, in order E1..E6.
///
/// ```
/// let c = adacred_experiments::errata::catalogue().unwrap();
/// assert_eq!(c.len(), 6);
/// // E1 is the two-latent case of docs/THEORY.md, with the path open given g^min_t
/// assert_eq!(adacred_experiments::errata::describe(&c[0].masks), "d=2 m=0: g0→g1, g0→r, r→g0");
/// assert_eq!(c[0].path_text, "g1@6 ← g0@5 → r@6 → g0@7 → r@8");
/// assert!(c.iter().all(|e| e.checked && !e.separated));
/// ```
///
/// # Errors
/// The first erratum whose search or re-check fails.
pub fn catalogue() -> Result<Vec<Erratum>> {
    Ok(vec![e1()?, e2()?, e3()?, e4()?, e5()?, e6()?])
}

/// The catalogue as a JSON array ([`Erratum::to_json`] per entry).
pub fn to_json(errata: &[Erratum]) -> Value {
    Value::Array(errata.iter().map(Erratum::to_json).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn catalogue_is_live_and_minimal() {
        let c = catalogue().unwrap();
        let ids: Vec<&str> = c.iter().map(|e| e.id).collect();
        assert_eq!(ids, ["E1", "E2", "E3", "E4", "E5", "E6"]);
        // E1 is docs/THEORY.md's minimal case
        let e1 = &c[0];
        assert_eq!(describe(&e1.masks), "d=2 m=0: g0→g1, g0→r, r→g0");
        let t = e1.x[0].time;
        assert_eq!(
            e1.path,
            vec![
                Var::g(1, t),
                Var::g(0, t - 1),
                Var::r(t),
                Var::g(0, t + 1),
                Var::r(t + 2)
            ]
        );
        for e in &c {
            assert!(e.checked && !e.separated && e.path.len() >= 2, "{e}");
            let j = e.to_json();
            assert_eq!(j["id"], e.id);
            assert!(j["masks"]["g_to_g"].is_array());
            let back: Masks = serde_json::from_value(j["masks"].clone()).unwrap();
            assert_eq!(back, e.masks);
            let path: Vec<Var> = j["path"]
                .as_array()
                .unwrap()
                .iter()
                .map(|s| s.as_str().unwrap().parse().unwrap())
                .collect();
            assert_eq!(path, e.path);
        }
        assert!(c[5].numbers["fisher_z_p"].as_f64().unwrap() > E6_ALPHA);
        assert!(c[5].numbers["rcit_p"].as_f64().unwrap() < E6_ALPHA);
    }
}
