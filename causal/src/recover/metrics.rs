//! Recovery metrics: per-block precision / recall / F1, structural Hamming distance, exact
//! match, and whether g^min of the estimate equals the true g^min (docs/THEORY.md).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::edges::{Block, EdgeMatrix};
use crate::error::{CausalError, Result};
use crate::masks::Masks;
use crate::theory::g_min;

/// Confusion counts and the scores derived from them.
///
/// Conventions (never NaN): precision = 1 when nothing was predicted, recall = 1 when there
/// is nothing to find, F1 = 0 when precision + recall = 0.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Confusion {
    /// True positives.
    pub tp: usize,
    /// False positives (extra edges).
    pub fp: usize,
    /// False negatives (missed edges); serialized as `fn`.
    #[serde(rename = "fn", alias = "fn_")]
    pub fn_: usize,
    /// True negatives.
    pub tn: usize,
}

impl Confusion {
    /// Adds one (truth, estimate) pair.
    pub fn add(&mut self, truth: bool, est: bool) {
        match (truth, est) {
            (true, true) => self.tp += 1,
            (false, true) => self.fp += 1,
            (true, false) => self.fn_ += 1,
            (false, false) => self.tn += 1,
        }
    }
    /// tp / (tp + fp), 1 if nothing predicted.
    pub fn precision(&self) -> f64 {
        if self.tp + self.fp == 0 {
            1.0
        } else {
            self.tp as f64 / (self.tp + self.fp) as f64
        }
    }
    /// tp / (tp + fn), 1 if nothing to find.
    pub fn recall(&self) -> f64 {
        if self.tp + self.fn_ == 0 {
            1.0
        } else {
            self.tp as f64 / (self.tp + self.fn_) as f64
        }
    }
    /// Harmonic mean of precision and recall (0 when both are 0).
    pub fn f1(&self) -> f64 {
        let (p, r) = (self.precision(), self.recall());
        if p + r == 0.0 {
            0.0
        } else {
            2.0 * p * r / (p + r)
        }
    }
    /// Number of disagreements (fp + fn).
    pub fn errors(&self) -> usize {
        self.fp + self.fn_
    }
}

/// Scores of one block, as serialized in reports.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BlockScore {
    /// The counts.
    pub confusion: Confusion,
    /// Precision.
    pub precision: f64,
    /// Recall.
    pub recall: f64,
    /// F1.
    pub f1: f64,
}

impl From<Confusion> for BlockScore {
    fn from(c: Confusion) -> Self {
        BlockScore {
            confusion: c,
            precision: c.precision(),
            recall: c.recall(),
            f1: c.f1(),
        }
    }
}

/// Estimated vs true masks over the transition/reward blocks (g_to_o and policy excluded:
/// lagged data do not identify them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecoveryMetrics {
    /// Per block, keyed by `masks.json` field name.
    pub per_block: BTreeMap<String, BlockScore>,
    /// All blocks pooled.
    pub overall: BlockScore,
    /// Structural Hamming distance: edges missing + edges extra (orientation is fixed by time).
    pub shd: usize,
    /// Every block equal.
    pub exact: bool,
    /// True g^min.
    pub g_min_true: Vec<usize>,
    /// g^min of the estimate.
    pub g_min_estimated: Vec<usize>,
    /// Whether the two g^min agree.
    pub g_min_exact: bool,
}

/// Compares estimated masks with the truth.
///
/// # Errors
/// `InvalidParam` if the dimensions (d, m) differ.
///
/// ```
/// use adacred_causal::{Masks, recover::compare_masks};
/// let mut truth = Masks::empty(2, 0).unwrap();
/// truth.set_g_to_r(0, true).unwrap();
/// let mut est = truth.clone();
/// est.set_g_to_g(1, 0, true).unwrap(); // one extra edge, g^min unchanged
/// let m = compare_masks(&truth, &est).unwrap();
/// assert_eq!((m.shd, m.exact, m.g_min_exact), (1, false, true));
/// ```
pub fn compare_masks(truth: &Masks, est: &Masks) -> Result<RecoveryMetrics> {
    if (truth.d(), truth.m()) != (est.d(), est.m()) {
        return Err(CausalError::InvalidParam {
            name: "estimated masks",
            value: format!("d = {}, m = {}", est.d(), est.m()),
            allowed: format!("the true dimensions d = {}, m = {}", truth.d(), truth.m()),
        });
    }
    let (t, e) = (EdgeMatrix::from_masks(truth), EdgeMatrix::from_masks(est));
    let mut per: BTreeMap<Block, Confusion> = Block::ALL
        .iter()
        .map(|&b| (b, Confusion::default()))
        .collect();
    let targets = t.targets();
    let cands = t.candidates();
    for (r, tv) in targets.iter().enumerate() {
        for (c, cv) in cands.iter().enumerate() {
            if let Some(b) = Block::of(tv.node, cv.node) {
                per.get_mut(&b)
                    .expect("all blocks present")
                    .add(t.values()[(r, c)] > 0.5, e.values()[(r, c)] > 0.5);
            }
        }
    }
    let mut overall = Confusion::default();
    for c in per.values() {
        overall.tp += c.tp;
        overall.fp += c.fp;
        overall.fn_ += c.fn_;
        overall.tn += c.tn;
    }
    let (gt, ge) = (g_min(truth), g_min(est));
    Ok(RecoveryMetrics {
        per_block: per
            .iter()
            .map(|(b, c)| (b.name().to_string(), BlockScore::from(*c)))
            .collect(),
        overall: overall.into(),
        shd: overall.errors(),
        exact: overall.errors() == 0,
        g_min_exact: gt == ge,
        g_min_true: gt,
        g_min_estimated: ge,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_per_block() {
        let mut truth = Masks::empty(3, 1).unwrap();
        truth.set_g_to_r(0, true).unwrap();
        truth.set_g_to_g(0, 1, true).unwrap();
        truth.set_a_to_g(2, 0, true).unwrap();
        let mut est = truth.clone();
        est.set_g_to_g(0, 1, false).unwrap(); // missed: g^min loses g1
        est.set_r_to_g(1, true).unwrap(); // extra
        let m = compare_masks(&truth, &est).unwrap();
        assert_eq!(m.shd, 2);
        assert!(!m.exact && !m.g_min_exact);
        assert_eq!(m.per_block["g_to_g"].confusion.fn_, 1);
        assert_eq!(m.per_block["r_to_g"].confusion.fp, 1);
        assert_eq!(m.per_block["a_to_g"].recall, 1.0);
        assert_eq!(m.overall.confusion.tp, 2);
        // 3*3 + 3*1 + 3 + 3 + 1 = 19 entries in all
        let c = m.overall.confusion;
        assert_eq!(c.tp + c.fp + c.fn_ + c.tn, 19);
        assert!(compare_masks(&truth, &Masks::empty(3, 2).unwrap()).is_err());
    }

    /// Precision, recall and F1 worked by hand, including a count with no true positive
    /// beside false ones (precision or recall 0, not the empty-set 1).
    #[test]
    fn rates_match_hand_counts() {
        let c = Confusion {
            tp: 3,
            fp: 1,
            fn_: 2,
            tn: 4,
        };
        assert_eq!((c.precision(), c.recall()), (0.75, 0.6));
        assert!((c.f1() - 2.0 * 0.75 * 0.6 / 1.35).abs() < 1e-15);
        assert_eq!(c.errors(), 3);
        let only_fp = Confusion {
            fp: 2,
            ..Confusion::default()
        };
        assert_eq!(
            (only_fp.precision(), only_fp.recall(), only_fp.f1()),
            (0.0, 1.0, 0.0)
        );
        let only_fn = Confusion {
            fn_: 2,
            ..Confusion::default()
        };
        assert_eq!(
            (only_fn.precision(), only_fn.recall(), only_fn.f1()),
            (1.0, 0.0, 0.0)
        );
    }

    #[test]
    fn empty_sets_never_nan() {
        let c = Confusion::default();
        assert_eq!((c.precision(), c.recall(), c.f1()), (1.0, 1.0, 1.0));
    }
}
