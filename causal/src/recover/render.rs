//! Text rendering of estimated masks next to the truth (CLI `recover`, `verify`).

use std::fmt::Write;

use super::edges::EdgeMatrix;
use crate::masks::Masks;
use crate::var::Var;

/// Renders the estimated edge set as (targets × candidates) tables, one per target kind.
///
/// Cell legend with a truth: `1` found edge, `.` correct non-edge, `+` extra (false positive),
/// `-` missed (false negative). Without a truth: `1` / `.`. Rows are children (targets at t),
/// columns parents (L_{t-1}); the `r@-1 → r@0` cell is shown as `x` (no mask block holds it).
///
/// ```
/// use adacred_causal::{Masks, recover::render_comparison};
/// let mut truth = Masks::empty(2, 0).unwrap();
/// truth.set_g_to_r(0, true).unwrap();
/// let mut est = truth.clone();
/// est.set_g_to_g(1, 0, true).unwrap();
/// let s = render_comparison(Some(&truth), &est);
/// assert!(s.contains('+'));
/// ```
pub fn render_comparison(truth: Option<&Masks>, est: &Masks) -> String {
    let e = EdgeMatrix::from_masks(est);
    let t = truth.map(EdgeMatrix::from_masks);
    let cands = e.candidates();
    let targets = e.targets();
    let mut out = String::new();
    let label = |v: &Var| format!("{}", v.node);
    let _ = write!(out, "{:>8} |", "child\\par");
    for c in &cands {
        let _ = write!(out, "{:>5}", label(c));
    }
    out.push('\n');
    let _ = writeln!(out, "{}", "-".repeat(10 + 5 * cands.len()));
    for (r, tv) in targets.iter().enumerate() {
        let _ = write!(out, "{:>9} |", format!("{}@t", tv.node));
        for (c, cv) in cands.iter().enumerate() {
            let cell = if matches!(
                (tv.node, cv.node),
                (crate::Node::Reward, crate::Node::Reward)
            ) {
                'x'
            } else {
                let est_edge = e.values()[(r, c)] > 0.5;
                match &t {
                    None => {
                        if est_edge {
                            '1'
                        } else {
                            '.'
                        }
                    }
                    Some(t) => match (t.values()[(r, c)] > 0.5, est_edge) {
                        (true, true) => '1',
                        (false, false) => '.',
                        (false, true) => '+',
                        (true, false) => '-',
                    },
                }
            };
            let _ = write!(out, "{cell:>5}");
        }
        out.push('\n');
    }
    if truth.is_some() {
        out.push_str(
            "legend: 1 found, . correct non-edge, + extra, - missed; columns are parents at t-1\n",
        );
    } else {
        out.push_str("legend: 1 edge, . no edge; columns are parents at t-1\n");
    }
    out
}
