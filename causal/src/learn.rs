//! The common interface of structure learners (corrected Theorem 2, docs/THEORY.md): whatever the
//! method — CI recovery by full lagged conditioning, the Lasso, a masked world model — it reads
//! a [`LaggedData`] and returns a [`LearnedStructure`]: the estimated [`Masks`], a score per
//! candidate edge in the same block layout, and what was chosen per target (λ, coefficients).
//!
//! Targets are every g_{i,t} and r_t; candidates are all of L_{t-1} = (g_{t-1}, a_{t-1},
//! r_{t-1}). An edge (parent at time −1, child at time 0) maps to a mask block as
//!
//! | child | parent | block |
//! |-------|--------|-------|
//! | g_i@0 | g_j@-1 | `g_to_g[i][j]` |
//! | g_i@0 | a_k@-1 | `a_to_g[i][k]` |
//! | g_i@0 | r@-1   | `r_to_g[i]` |
//! | r@0   | g_i@-1 | `g_to_r[i]` |
//! | r@0   | a_k@-1 | `a_to_r[k]` |
//!
//! r_{t-1} → r_t has no mask block (the model has no such edge, docs/THEORY.md, Definitions); when a learner
//! selects it, it is reported in [`LearnedStructure::warnings`].
//!
//! **g_to_o is not learned**: lagged data carry no observation, so the estimated `g_to_o` is 1
//! for every latent (every latent rendered) unless the caller copies the true one with
//! [`LearnedStructure::with_g_to_o`]. Policy edges are not learned either (none are set).

use serde::{Deserialize, Serialize};

use crate::credit::SetMetrics;
use crate::data::LaggedData;
use crate::error::{CausalError, Result};
use crate::masks::Masks;
use crate::var::{Node, Var};

/// A structure learner: lagged data in, estimated masks and per-edge scores out.
///
/// Implemented by [`crate::LassoLearner`] (the paper's J_reg, linear),
/// [`crate::recover::FullCiLearner`] (FullCI with a statistical CI test) and
/// `adacred_model::MaskedWorldModel` (the nonlinear masked world model), so a caller holds any
/// of them as a `Box<dyn MaskLearner>`.
pub trait MaskLearner: Send + Sync {
    /// Short method name (`lasso`, `fullci-fisher-z`, `masked-mlp`, ...).
    fn name(&self) -> &'static str;

    /// Learns the transition/reward masks from `data`.
    ///
    /// # Errors
    /// Data that cannot support the method, or invalid settings (named).
    fn learn(&self, data: &LaggedData) -> Result<LearnedStructure>;
}

/// What an edge score measures, and so which direction is "stronger".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum ScoreKind {
    /// |β_j|·sd(x_j)/sd(y) of the fitted coefficient (fully standardized); larger = stronger,
    /// 0 = not selected.
    CoefficientMagnitude,
    /// Selection probability in [0, 1] (stability selection, σ(ℓ) of a mask logit);
    /// larger = stronger.
    SelectionProbability,
    /// A p-value in [0, 1]; smaller = stronger.
    PValue,
    /// |partial correlation| in [0, 1]; larger = stronger.
    EffectSize,
}

/// One score per candidate edge, in the mask block layout (row = child, column = parent).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EdgeScores {
    /// d × d: parent g_j@-1 → child g_i@0 at `[i][j]`.
    pub g_to_g: Vec<Vec<f64>>,
    /// d × m.
    pub a_to_g: Vec<Vec<f64>>,
    /// d.
    pub r_to_g: Vec<f64>,
    /// d.
    pub g_to_r: Vec<f64>,
    /// m.
    pub a_to_r: Vec<f64>,
}

impl EdgeScores {
    /// All-zero scores for `d` latents and `m` actions.
    pub fn zeros(d: usize, m: usize) -> Self {
        EdgeScores {
            g_to_g: vec![vec![0.0; d]; d],
            a_to_g: vec![vec![0.0; m]; d],
            r_to_g: vec![0.0; d],
            g_to_r: vec![0.0; d],
            a_to_r: vec![0.0; m],
        }
    }
}

/// A fitted coefficient of one feature (original scale).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeatureCoef {
    /// Feature text: `g2@-1`, `r@-1`, or `a0@-1==2` for a dummy of a discrete action.
    pub feature: String,
    /// Coefficient on the original scale of the feature and target.
    pub coef: f64,
}

/// What was chosen for one target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetSummary {
    /// The target (g_i@0 or r@0).
    pub target: Var,
    /// The chosen regularization (λ in the units of the target; `None` where the method has
    /// no single λ, e.g. stability selection or CI tests).
    pub lambda: Option<f64>,
    /// Intercept on the original scale (`None` for methods without a regression).
    pub intercept: Option<f64>,
    /// Nonzero coefficients, original scale (empty for methods without a regression).
    pub coefficients: Vec<FeatureCoef>,
    /// Number of selected parents.
    pub n_selected: usize,
}

/// The common output of every structure learner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnedStructure {
    /// Method name.
    pub method: String,
    /// Estimated masks (`g_to_o` = 1 unless copied, see the module docs).
    pub masks: Masks,
    /// Score of every candidate edge (see `score_kind`).
    pub scores: EdgeScores,
    /// What the scores measure.
    pub score_kind: ScoreKind,
    /// One entry per target, in the data's target order.
    pub targets: Vec<TargetSummary>,
    /// Everything that was handled rather than failed (constant columns, non-convergence, an
    /// r→r selection, ...).
    pub warnings: Vec<String>,
    /// Method-specific output beyond the common fields (e.g. the masked world model's gate
    /// probabilities per `[target][input]`, which include r→r); `Null` when there is none.
    #[serde(default, skip_serializing_if = "serde_json::Value::is_null")]
    pub details: serde_json::Value,
}

impl LearnedStructure {
    /// Replaces the estimated `g_to_o` by the given one (e.g. copied from the truth, which the
    /// lagged data cannot reveal).
    ///
    /// # Errors
    /// [`CausalError::MaskShape`] if `g_to_o.len() != d`.
    pub fn with_g_to_o(mut self, g_to_o: &[bool]) -> Result<Self> {
        if g_to_o.len() != self.masks.d() {
            return Err(CausalError::MaskShape {
                field: "g_to_o",
                expected: format!("{} entries (d)", self.masks.d()),
                found: format!("{} entries", g_to_o.len()),
            });
        }
        for (i, &b) in g_to_o.iter().enumerate() {
            self.masks.set_g_to_o(i, b)?;
        }
        Ok(self)
    }

    /// Edge-level precision / recall / exact match against the true masks, over the
    /// transition/reward blocks (`g_to_g`, `a_to_g`, `r_to_g`, `g_to_r`, `a_to_r`).
    ///
    /// # Errors
    /// [`CausalError::MaskShape`] if d or m differ.
    pub fn edge_metrics(&self, truth: &Masks) -> Result<SetMetrics> {
        edge_metrics(&self.masks, truth)
    }
}

/// The edges of the transition/reward blocks as indices in a fixed enumeration
/// (g_to_g row-major, a_to_g, r_to_g, g_to_r, a_to_r).
fn edge_set(m: &Masks) -> Vec<usize> {
    let (d, na) = (m.d(), m.m());
    let mut out = Vec::new();
    let mut k = 0;
    let mut push = |b: bool, out: &mut Vec<usize>| {
        if b {
            out.push(k);
        }
        k += 1;
    };
    for i in 0..d {
        for j in 0..d {
            push(m.g_to_g(i, j), &mut out);
        }
    }
    for i in 0..d {
        for a in 0..na {
            push(m.a_to_g(i, a), &mut out);
        }
    }
    for i in 0..d {
        push(m.r_to_g(i), &mut out);
    }
    for i in 0..d {
        push(m.g_to_r(i), &mut out);
    }
    for a in 0..na {
        push(m.a_to_r(a), &mut out);
    }
    out
}

/// Edge-level [`SetMetrics`] of `estimated` against `truth` over the transition/reward blocks.
///
/// # Errors
/// [`CausalError::MaskShape`] if d or m differ.
///
/// ```
/// use adacred_causal::{Masks, edge_metrics};
/// let mut t = Masks::empty(2, 0).unwrap();
/// t.set_g_to_r(0, true).unwrap();
/// t.set_g_to_g(1, 0, true).unwrap();
/// let mut e = t.clone();
/// e.set_g_to_g(0, 1, true).unwrap(); // one false positive
/// let s = edge_metrics(&e, &t).unwrap();
/// assert_eq!((s.true_positives, s.false_positives, s.false_negatives), (2, 1, 0));
/// assert!(!s.exact && s.recall == 1.0);
/// ```
pub fn edge_metrics(estimated: &Masks, truth: &Masks) -> Result<SetMetrics> {
    if estimated.d() != truth.d() || estimated.m() != truth.m() {
        return Err(CausalError::MaskShape {
            field: "masks",
            expected: format!("d = {}, m = {} (the truth)", truth.d(), truth.m()),
            found: format!("d = {}, m = {}", estimated.d(), estimated.m()),
        });
    }
    Ok(SetMetrics::compare(&edge_set(estimated), &edge_set(truth)))
}

/// Assembles a [`LearnedStructure`] edge by edge (parent at time −1, child at time 0).
///
/// Several calls for the same edge (the dummies of one discrete action) combine as
/// "selected if any is selected, score = the strongest" (max for larger-is-stronger kinds,
/// min for p-values).
#[derive(Debug, Clone)]
pub struct StructureBuilder {
    kind: ScoreKind,
    masks: Masks,
    scores: EdgeScores,
    touched: EdgeScores,
    targets: Vec<TargetSummary>,
    warnings: Vec<String>,
}

impl StructureBuilder {
    /// An empty structure for `d` latents and `m` action dimensions.
    ///
    /// # Errors
    /// `InvalidParam` if d = 0.
    pub fn new(d: usize, m: usize, kind: ScoreKind) -> Result<Self> {
        Ok(StructureBuilder {
            kind,
            masks: Masks::empty(d, m)?,
            scores: EdgeScores::zeros(d, m),
            touched: EdgeScores::zeros(d, m),
            targets: Vec::new(),
            warnings: Vec::new(),
        })
    }

    /// Records the edge `parent → child` (selected or not) with its score.
    ///
    /// # Errors
    /// [`CausalError::UnknownVariable`] if `child` is not a latent/reward at time 0 or `parent`
    /// not a variable at time −1, or an index is out of range.
    pub fn edge(&mut self, parent: Var, child: Var, selected: bool, score: f64) -> Result<()> {
        let (d, m) = (self.masks.d(), self.masks.m());
        let bad = |v: Var, why: String| CausalError::UnknownVariable { var: v, why };
        if child.time != 0 {
            return Err(bad(child, "a child must be at time 0".into()));
        }
        if parent.time != -1 {
            return Err(bad(parent, "a parent must be at time -1".into()));
        }
        let check = |v: Var| -> Result<()> {
            match v.node {
                Node::Latent(i) if i >= d => Err(bad(v, format!("latent index {i} >= d = {d}"))),
                Node::Action(k) if k >= m => Err(bad(v, format!("action index {k} >= m = {m}"))),
                _ => Ok(()),
            }
        };
        check(child)?;
        check(parent)?;
        let kind = self.kind;
        let combine = |old: f64, touched: f64, new: f64| -> f64 {
            if touched == 0.0 {
                new
            } else if kind == ScoreKind::PValue {
                old.min(new)
            } else {
                old.max(new)
            }
        };
        match (child.node, parent.node) {
            (Node::Latent(i), Node::Latent(j)) => {
                let s = &mut self.scores.g_to_g[i][j];
                *s = combine(*s, self.touched.g_to_g[i][j], score);
                self.touched.g_to_g[i][j] = 1.0;
                if selected {
                    self.masks.set_g_to_g(i, j, true)?;
                }
            }
            (Node::Latent(i), Node::Action(k)) => {
                let s = &mut self.scores.a_to_g[i][k];
                *s = combine(*s, self.touched.a_to_g[i][k], score);
                self.touched.a_to_g[i][k] = 1.0;
                if selected {
                    self.masks.set_a_to_g(i, k, true)?;
                }
            }
            (Node::Latent(i), Node::Reward) => {
                let s = &mut self.scores.r_to_g[i];
                *s = combine(*s, self.touched.r_to_g[i], score);
                self.touched.r_to_g[i] = 1.0;
                if selected {
                    self.masks.set_r_to_g(i, true)?;
                }
            }
            (Node::Reward, Node::Latent(i)) => {
                let s = &mut self.scores.g_to_r[i];
                *s = combine(*s, self.touched.g_to_r[i], score);
                self.touched.g_to_r[i] = 1.0;
                if selected {
                    self.masks.set_g_to_r(i, true)?;
                }
            }
            (Node::Reward, Node::Action(k)) => {
                let s = &mut self.scores.a_to_r[k];
                *s = combine(*s, self.touched.a_to_r[k], score);
                self.touched.a_to_r[k] = 1.0;
                if selected {
                    self.masks.set_a_to_r(k, true)?;
                }
            }
            (Node::Reward, Node::Reward) => {
                if selected {
                    self.warnings.push(format!(
                        "r@-1 -> r@0 selected (score {score:.4}): not an edge of the mask schema"
                    ));
                }
            }
            (Node::Action(_), _) => {
                return Err(bad(child, "actions are not targets".into()));
            }
        }
        Ok(())
    }

    /// Adds a target summary.
    pub fn target(&mut self, summary: TargetSummary) {
        self.targets.push(summary);
    }

    /// Adds a warning.
    pub fn warn(&mut self, w: impl Into<String>) {
        self.warnings.push(w.into());
    }

    /// The finished structure.
    pub fn finish(self, method: impl Into<String>) -> LearnedStructure {
        LearnedStructure {
            method: method.into(),
            masks: self.masks,
            scores: self.scores,
            score_kind: self.kind,
            targets: self.targets,
            warnings: self.warnings,
            details: serde_json::Value::Null,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builder_maps_blocks_and_combines_dummies() {
        let mut b = StructureBuilder::new(2, 1, ScoreKind::CoefficientMagnitude).unwrap();
        b.edge(Var::g(1, -1), Var::g(0, 0), true, 0.5).unwrap();
        b.edge(Var::a(0, -1), Var::r(0), false, 0.1).unwrap();
        b.edge(Var::a(0, -1), Var::r(0), true, 0.3).unwrap();
        b.edge(Var::r(-1), Var::g(1, 0), true, 0.2).unwrap();
        b.edge(Var::r(-1), Var::r(0), true, 0.2).unwrap();
        assert!(b.edge(Var::g(2, -1), Var::g(0, 0), true, 0.0).is_err());
        assert!(b.edge(Var::g(0, 0), Var::g(0, 0), true, 0.0).is_err());
        let s = b.finish("test");
        assert!(s.masks.g_to_g(0, 1) && !s.masks.g_to_g(1, 0));
        assert!(s.masks.a_to_r(0) && s.masks.r_to_g(1));
        assert_eq!(s.scores.a_to_r[0], 0.3);
        assert_eq!(s.warnings.len(), 1);
        assert_eq!(s.masks.n_edges(), 3);
    }
}
