//! Text rendering of estimated masks next to the truth (CLI `recover`, `verify`).

use std::fmt::Write;

use super::edges::EdgeMatrix;
use crate::masks::Masks;
use crate::names::VarNames;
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
    render_comparison_named(truth, est, &VarNames::canonical(est.d(), est.m()))
}

/// [`render_comparison`] with the dataset's variable names: columns `NAME@t-1`, rows
/// `NAME@t`; column widths follow the longest name.
///
/// ```
/// use adacred_causal::{Masks, VarNames, recover::render_comparison_named};
/// let mut est = Masks::empty(1, 0).unwrap();
/// est.set_g_to_r(0, true).unwrap();
/// let names = VarNames::new(vec!["price".into()], vec![], "profit".into()).unwrap();
/// let s = render_comparison_named(None, &est, &names);
/// assert!(s.contains("price@t-1") && s.contains("profit@t"), "{s}");
/// ```
pub fn render_comparison_named(truth: Option<&Masks>, est: &Masks, names: &VarNames) -> String {
    let e = EdgeMatrix::from_masks(est);
    let t = truth.map(EdgeMatrix::from_masks);
    let cands = e.candidates();
    let targets = e.targets();
    let mut out = String::new();
    let col = |v: &Var| names.lagged_label(*v);
    let w = cands.iter().map(|c| col(c).len()).max().unwrap_or(1).max(5) + 1;
    let rw = targets
        .iter()
        .map(|v| col(v).len())
        .max()
        .unwrap_or(1)
        .max("child \\ parent".len());
    let _ = write!(out, "{:>rw$} |", "child \\ parent");
    for c in &cands {
        let _ = write!(out, "{:>w$}", col(c));
    }
    out.push('\n');
    let _ = writeln!(out, "{}", "-".repeat(rw + 2 + w * cands.len()));
    for (r, tv) in targets.iter().enumerate() {
        let _ = write!(out, "{:>rw$} |", col(tv));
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
            let _ = write!(out, "{cell:>w$}");
        }
        out.push('\n');
    }
    let rr = format!(
        "x {r}@t-1 → {r}@t (no mask block holds it: not estimated)",
        r = names.node(crate::Node::Reward)
    );
    if truth.is_some() {
        let _ = writeln!(
            out,
            "legend: 1 found, . correct non-edge, + extra, - missed, {rr}; rows are children at t, columns parents at t-1"
        );
    } else {
        let _ = writeln!(
            out,
            "legend: 1 edge, . no edge, {rr}; rows are children at t, columns parents at t-1"
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every cell of a small comparison: rows g0, g1, r at t; columns g0, g1, a0, r at t-1.
    #[test]
    fn every_cell_carries_its_mark() {
        let mut truth = Masks::empty(2, 1).unwrap();
        truth.set_g_to_r(0, true).unwrap();
        truth.set_a_to_g(1, 0, true).unwrap();
        let mut est = Masks::empty(2, 1).unwrap();
        est.set_g_to_r(0, true).unwrap(); // found
        est.set_g_to_g(1, 0, true).unwrap(); // extra
        let names = VarNames::new(
            vec!["price".into(), "stock".into()],
            vec!["promo".into()],
            "profit".into(),
        )
        .unwrap();
        let cells = |s: &str, row: &str| -> String {
            let line = s
                .lines()
                .find(|l| l.trim_start().starts_with(&format!("{row}@t |")))
                .unwrap_or_else(|| panic!("no row {row} in\n{s}"));
            line.split_once('|').unwrap().1.split_whitespace().collect()
        };
        let s = render_comparison_named(Some(&truth), &est, &names);
        assert_eq!(cells(&s, "price"), "....", "{s}");
        assert_eq!(cells(&s, "stock"), "+.-.", "{s}");
        assert_eq!(cells(&s, "profit"), "1..x", "{s}");
        assert!(s.contains("promo@t-1") && s.contains("+ extra"), "{s}");
        let plain = render_comparison_named(None, &est, &names);
        assert_eq!(cells(&plain, "stock"), "1...", "{plain}");
        assert!(plain.contains("legend: 1 edge"), "{plain}");
    }

    /// Columns are one wider than their longest label, so labels never run together; the
    /// unnamed form is the named one with the canonical names.
    #[test]
    fn columns_are_separated_and_the_canonical_form_uses_canonical_names() {
        let mut est = Masks::empty(2, 0).unwrap();
        est.set_g_to_r(1, true).unwrap();
        let s = render_comparison(None, &est);
        assert_eq!(
            s,
            render_comparison_named(None, &est, &VarNames::canonical(2, 0))
        );
        let header = s.lines().next().unwrap();
        assert!(header.ends_with(" g0@t-1 g1@t-1  r@t-1"), "{s}");
    }
}
