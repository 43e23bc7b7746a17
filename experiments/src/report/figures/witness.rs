//! The witness of an erratum on the unrolled DBN: [`witness_dot`] (Graphviz) and
//! [`witness_svg`] (drawn with the primitives of [`crate::plot::render`]).

use adacred_causal::{Masks, Node, Var};
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

use super::{GREY, MISSED};
use crate::errata::Erratum;
use crate::error::{ExperimentsError, Result};
use crate::plot::render::{svg_document as svg_of, text};

/// The window of slices the witness figure shows: the path's slices ± 1, within 0..=horizon.
fn window(e: &Erratum) -> (i64, i64) {
    let ts = e.path.iter().chain(&e.given).map(|v| v.time);
    let (lo, hi) = ts.fold((i64::MAX, i64::MIN), |(a, b), t| (a.min(t), b.max(t)));
    ((lo - 1).max(0), (hi + 1).min(e.horizon as i64))
}

/// Every edge of the unrolled DBN between nodes of slices `lo..=hi` (docs/THEORY.md, Definitions: slice t−1
/// produces slice t; policy edges within a slice).
fn unrolled_edges(ms: &Masks, lo: i64, hi: i64) -> Vec<(Var, Var)> {
    let (d, m) = (ms.d(), ms.m());
    let mut out = Vec::new();
    for t in lo..=hi {
        if ms.has_policy() {
            for k in 0..m {
                for j in 0..d {
                    if ms.policy(k, j) {
                        out.push((Var::g(j, t), Var::a(k, t)));
                    }
                }
            }
        }
        if t == lo {
            continue;
        }
        for i in 0..d {
            for j in 0..d {
                if ms.g_to_g(i, j) {
                    out.push((Var::g(j, t - 1), Var::g(i, t)));
                }
            }
            for k in 0..m {
                if ms.a_to_g(i, k) {
                    out.push((Var::a(k, t - 1), Var::g(i, t)));
                }
            }
            if ms.r_to_g(i) {
                out.push((Var::r(t - 1), Var::g(i, t)));
            }
            if ms.g_to_r(i) {
                out.push((Var::g(i, t - 1), Var::r(t)));
            }
        }
        for k in 0..m {
            if ms.a_to_r(k) {
                out.push((Var::a(k, t - 1), Var::r(t)));
            }
        }
    }
    out
}

fn on_path(e: &Erratum, a: Var, b: Var) -> bool {
    e.path
        .windows(2)
        .any(|w| (w[0] == a && w[1] == b) || (w[0] == b && w[1] == a))
}

/// The witness of `e` as Graphviz DOT: the unrolled DBN over the witness window (one column
/// per slice), the path in red, the conditioning set filled grey, X and Y in bold blue.
pub fn witness_dot(e: &Erratum) -> String {
    let (lo, hi) = window(e);
    let (d, m) = (e.masks.d(), e.masks.m());
    let mut s = format!(
        "// {} witness: {}\n// query: {:?} vs {:?} given {:?} (DBN slices 0..={})\ndigraph witness {{\n  rankdir=LR;\n  node [shape=circle, fontname=\"DejaVu Sans\"];\n",
        e.id,
        e.path_text,
        e.x.iter().map(Var::to_string).collect::<Vec<_>>(),
        e.y.iter().map(Var::to_string).collect::<Vec<_>>(),
        e.given.iter().map(Var::to_string).collect::<Vec<_>>(),
        e.horizon
    );
    for t in lo..=hi {
        s.push_str(&format!("  subgraph slice_{t} {{ rank=same;"));
        let nodes = (0..d)
            .map(|i| Var::g(i, t))
            .chain((0..m).map(|k| Var::a(k, t)))
            .chain(std::iter::once(Var::r(t)));
        for v in nodes {
            let mut attrs = Vec::new();
            if e.given.contains(&v) {
                attrs.push("style=filled, fillcolor=\"#bbbbbb\"".to_string());
            }
            if e.x.contains(&v) || e.y.contains(&v) {
                attrs.push("color=blue, penwidth=3".to_string());
            }
            if attrs.is_empty() {
                s.push_str(&format!(" \"{v}\";"));
            } else {
                s.push_str(&format!(" \"{v}\" [{}];", attrs.join(", ")));
            }
        }
        s.push_str(" }\n");
    }
    for (a, b) in unrolled_edges(&e.masks, lo, hi) {
        let attr = if on_path(e, a, b) {
            " [color=red, penwidth=3]"
        } else {
            " [color=\"#999999\"]"
        };
        s.push_str(&format!("  \"{a}\" -> \"{b}\"{attr};\n"));
    }
    s.push_str("}\n");
    s
}

/// The witness of `e` drawn on the unrolled DBN (columns = slices of the witness window, rows =
/// g_0…, a_0…, r): every edge grey, the witness path red, the conditioning set filled grey,
/// X and Y circled blue.
///
/// # Errors
/// Drawing errors.
pub fn witness_svg(e: &Erratum) -> Result<String> {
    let (lo, hi) = window(e);
    let (d, m) = (e.masks.d(), e.masks.m());
    let n_rows = d + m + 1;
    let (dx, dy, x0, y0, rad) = (120i32, 80i32, 90i32, 90i32, 20i32);
    let width = (x0 + dx * (hi - lo) as i32 + 110) as u32;
    let height = (y0 + dy * (n_rows as i32 - 1) + 70) as u32;
    let row = |v: &Var| match v.node {
        Node::Latent(i) => i,
        Node::Action(k) => d + k,
        Node::Reward => d + m,
    };
    let pos = |v: &Var| (x0 + dx * (v.time - lo) as i32, y0 + dy * row(v) as i32);
    svg_of((width.max(560), height), |root| {
        text(
            root,
            &format!("{} — {}", e.id, e.title),
            (10, 16),
            14,
            HPos::Left,
        )?;
        text(
            root,
            &format!(
                "open path {} given {{{}}}",
                e.path_text,
                e.given
                    .iter()
                    .map(Var::to_string)
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            (10, 36),
            12,
            HPos::Left,
        )?;
        for t in lo..=hi {
            text(
                root,
                &format!("t = {t}"),
                (x0 + dx * (t - lo) as i32, y0 - 40),
                11,
                HPos::Center,
            )?;
        }
        for (a, b) in unrolled_edges(&e.masks, lo, hi) {
            let hot = on_path(e, a, b);
            let (p, q) = (pos(&a), pos(&b));
            let (vx, vy) = ((q.0 - p.0) as f64, (q.1 - p.1) as f64);
            let len = (vx * vx + vy * vy).sqrt().max(1.0);
            let (ux, uy) = (vx / len, vy / len);
            let r = f64::from(rad);
            let start = (p.0 + (ux * r) as i32, p.1 + (uy * r) as i32);
            let tip = (q.0 - (ux * r) as i32, q.1 - (uy * r) as i32);
            let colour = if hot { MISSED } else { GREY };
            root.draw(&PathElement::new(
                vec![start, tip],
                colour.stroke_width(if hot { 3 } else { 1 }),
            ))
            .map_err(ExperimentsError::draw)?;
            let (bx, by) = (f64::from(tip.0) - ux * 10.0, f64::from(tip.1) - uy * 10.0);
            let head = vec![
                tip,
                ((bx - uy * 5.0) as i32, (by + ux * 5.0) as i32),
                ((bx + uy * 5.0) as i32, (by - ux * 5.0) as i32),
            ];
            root.draw(&Polygon::new(head, colour.filled()))
                .map_err(ExperimentsError::draw)?;
        }
        for t in lo..=hi {
            let nodes = (0..d)
                .map(|i| Var::g(i, t))
                .chain((0..m).map(|k| Var::a(k, t)))
                .chain(std::iter::once(Var::r(t)));
            for v in nodes {
                let c = pos(&v);
                let fill = if e.given.contains(&v) {
                    RGBColor(190, 190, 190)
                } else {
                    WHITE
                };
                root.draw(&Circle::new(c, rad, fill.filled()))
                    .map_err(ExperimentsError::draw)?;
                let ends = e.x.contains(&v) || e.y.contains(&v);
                let ring = if ends {
                    RGBColor(31, 119, 180).stroke_width(3)
                } else {
                    BLACK.stroke_width(1)
                };
                root.draw(&Circle::new(c, rad, ring))
                    .map_err(ExperimentsError::draw)?;
                text(root, &v.to_string(), c, 10, HPos::Center)?;
            }
        }
        let ly = height as i32 - 18;
        text(
            root,
            "red: the witness path (active); grey fill: conditioned on; blue ring: X and Y",
            (10, ly),
            11,
            HPos::Left,
        )?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn witness_dot_marks_exactly_the_path_edges() {
        let e1 = crate::errata::e1().unwrap();
        let dot = witness_dot(&e1);
        assert_eq!(dot.matches("color=red").count(), e1.path.len() - 1);
        for w in e1.path.windows(2) {
            let (a, b) = (w[0].to_string(), w[1].to_string());
            assert!(
                dot.contains(&format!("\"{a}\" -> \"{b}\" [color=red"))
                    || dot.contains(&format!("\"{b}\" -> \"{a}\" [color=red")),
                "{a} – {b}"
            );
        }
        let svg = witness_svg(&e1).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains(&e1.path_text));
    }
}
