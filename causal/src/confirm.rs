//! Edge confirmation: a CI test of every edge a mask learner selected, given the target's other
//! selected parents, with a multiple-testing correction over all of them (a post-selection
//! screen in the spirit of the thresholded Lasso; the test is the full-conditional test of
//! corrected Theorem 2 restricted to the learned parent set, docs/THEORY.md).
//!
//! Why: the Lasso's errors on the linear-Gaussian default are mostly extra weak edges
//! (docs/EXPERIMENTS.md), and an extra g→g edge can add a latent to g^min. Each selected
//! edge j → i is kept only if x_j ⟂̸ y_i | (selected parents of i) \ {j} at the corrected
//! level. With a linear test this is the t-test of the OLS refit on the learned support, and
//! one covariance matrix serves every query.

use serde::{Deserialize, Serialize};

use crate::ci::CiTest;
use crate::error::{CausalError, Result};
use crate::masks::Masks;
use crate::multitest::{Correction, adjust_p_values};
use crate::var::{Node, Var};

/// One confirmation test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EdgeTest {
    /// The parent (time −1).
    pub parent: Var,
    /// The child (time 0).
    pub child: Var,
    /// Raw p-value of parent ⟂ child | other selected parents.
    pub p: f64,
    /// Corrected p-value.
    pub p_adjusted: f64,
    /// Whether the edge is kept.
    pub kept: bool,
}

/// The confirmed masks and every test behind them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Confirmation {
    /// The input masks with unconfirmed edges removed (g_to_o and the policy are kept).
    pub masks: Masks,
    /// One test per selected edge, in target order.
    pub tests: Vec<EdgeTest>,
}

/// The selected lagged parents of a target (g_i@0 or r@0) in `masks`.
fn parents(masks: &Masks, child: Node) -> Vec<Var> {
    let (d, m) = (masks.d(), masks.m());
    let mut out = Vec::new();
    for j in 0..d {
        let on = match child {
            Node::Latent(i) => masks.g_to_g(i, j),
            _ => masks.g_to_r(j),
        };
        if on {
            out.push(Var::g(j, -1));
        }
    }
    for k in 0..m {
        let on = match child {
            Node::Latent(i) => masks.a_to_g(i, k),
            _ => masks.a_to_r(k),
        };
        if on {
            out.push(Var::a(k, -1));
        }
    }
    if let Node::Latent(i) = child
        && masks.r_to_g(i)
    {
        out.push(Var::r(-1));
    }
    out
}

/// Confirms every edge of `masks` with `test` (e.g. [`crate::FisherZ`] on the same data),
/// correcting over all selected edges at family-wise / FDR level `alpha`.
///
/// # Errors
/// [`CausalError::InvalidParam`] (`alpha`) unless 0 < α < 1; errors of `test` (a variable
/// the test's data does not hold) or of the correction.
pub fn confirm_edges(
    masks: &Masks,
    test: &dyn CiTest,
    alpha: f64,
    correction: Correction,
) -> Result<Confirmation> {
    if !(alpha > 0.0 && alpha < 1.0) {
        return Err(CausalError::InvalidParam {
            name: "alpha",
            value: alpha.to_string(),
            allowed: "0 < alpha < 1".into(),
        });
    }
    let d = masks.d();
    let mut tests = Vec::new();
    let children: Vec<Node> = (0..d)
        .map(Node::Latent)
        .chain(std::iter::once(Node::Reward))
        .collect();
    for child in children {
        let y = match child {
            Node::Latent(i) => Var::g(i, 0),
            _ => Var::r(0),
        };
        let pa = parents(masks, child);
        for (a, &x) in pa.iter().enumerate() {
            let z: Vec<Var> = pa
                .iter()
                .enumerate()
                .filter(|&(b, _)| b != a)
                .map(|(_, &v)| v)
                .collect();
            let r = test.test(x, y, &z)?;
            tests.push(EdgeTest {
                parent: x,
                child: y,
                p: r.p_value,
                p_adjusted: 1.0,
                kept: false,
            });
        }
    }
    let mut out = masks.clone();
    if !tests.is_empty() {
        let p: Vec<f64> = tests.iter().map(|t| t.p).collect();
        for (t, a) in tests.iter_mut().zip(adjust_p_values(&p, correction)?) {
            t.p_adjusted = a;
            t.kept = a <= alpha;
            if t.kept {
                continue;
            }
            match (t.child.node, t.parent.node) {
                (Node::Latent(i), Node::Latent(j)) => out.set_g_to_g(i, j, false)?,
                (Node::Latent(i), Node::Action(k)) => out.set_a_to_g(i, k, false)?,
                (Node::Latent(i), Node::Reward) => out.set_r_to_g(i, false)?,
                (_, Node::Latent(j)) => out.set_g_to_r(j, false)?,
                (_, Node::Action(k)) => out.set_a_to_r(k, false)?,
                (_, Node::Reward) => {}
            }
        }
    }
    Ok(Confirmation { masks: out, tests })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ci::DsepOracle;

    #[test]
    fn oracle_confirmation_removes_exactly_the_false_edges() {
        // truth: g1 → g0 → r; learned: truth + a false edge g1 → r
        let mut truth = Masks::empty(2, 1).unwrap();
        truth.set_g_to_g(0, 0, true).unwrap();
        truth.set_g_to_g(0, 1, true).unwrap();
        truth.set_g_to_g(1, 1, true).unwrap();
        truth.set_g_to_r(0, true).unwrap();
        let mut learned = truth.clone();
        learned.set_g_to_r(1, true).unwrap();
        let oracle = DsepOracle::new(&truth).unwrap();
        let c = confirm_edges(&learned, &oracle, 0.05, Correction::Holm).unwrap();
        assert_eq!(c.masks, truth);
        assert_eq!(c.tests.len(), learned.n_edges());
        assert_eq!(c.tests.iter().filter(|t| !t.kept).count(), 1);
    }

    #[test]
    fn bad_alpha_is_a_typed_error() {
        let m = Masks::empty(1, 1).unwrap();
        let oracle = DsepOracle::new(&m).unwrap();
        let e = confirm_edges(&m, &oracle, 1.5, Correction::Holm).unwrap_err();
        assert!(e.to_string().contains("alpha"), "{e}");
    }
}
