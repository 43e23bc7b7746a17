//! SVG figures of the verify report, drawn with plotters on pixel coordinates (no chart
//! widgets, so every cell, bar and node sits exactly where the layout puts it):
//!
//! - [`mask_heatmap_svg`]: true vs recovered masks, one panel per block (`g_to_g`, `a_to_g`,
//!   `r_to_g`, `g_to_r`, `a_to_r`), cells coloured found / missed / extra / correct non-edge;
//! - [`p_value_heatmap_svg`]: −log10 p of every FullCI test, true edges outlined;
//! - [`credit_bars_svg`]: per latent, the score or selection of each credit route, g^min shaded;
//! - [`witness_svg`] / [`witness_dot`]: an erratum's witness path on the unrolled DBN.
//!
//! They are drawn with the primitives of [`crate::plot::render`] (the embedded fonts, pixel
//! text and rectangles, the SVG document); same input ⇒ same bytes.
//!
//! ```
//! use adacred_causal::Masks;
//! let mut t = Masks::empty(2, 1).unwrap();
//! t.set_g_to_r(0, true).unwrap();
//! let svg = adacred_experiments::report::figures::mask_heatmap_svg("demo", Some(&t), &t).unwrap();
//! assert!(svg.starts_with("<svg") && svg.contains("g_to_r"));
//! ```

use adacred_causal::Masks;
use adacred_causal::recover::EdgeMatrix;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::error::{ExperimentsError, Result};
use crate::plot::render::{rect, svg_document as svg_of, text};
use crate::verify::CreditRoute;

mod witness;

pub use witness::{witness_dot, witness_svg};

/// Colour of a correctly recovered edge.
pub const FOUND: RGBColor = RGBColor(46, 139, 87);
/// Colour of a true edge the estimate misses.
pub const MISSED: RGBColor = RGBColor(214, 39, 40);
/// Colour of an estimated edge that is not true.
pub const EXTRA: RGBColor = RGBColor(255, 150, 30);
/// Colour of a correct non-edge.
pub const NON_EDGE: RGBColor = RGBColor(240, 240, 240);
const EDGE_NO_TRUTH: RGBColor = RGBColor(70, 70, 70);
pub(super) const GREY: RGBColor = RGBColor(150, 150, 150);

/// One mask block: its name, row labels, column labels, and the cell accessor.
struct Block {
    name: &'static str,
    rows: Vec<String>,
    cols: Vec<String>,
    get: fn(&Masks, usize, usize) -> bool,
}

fn blocks(d: usize, m: usize) -> Vec<Block> {
    let g = |t: &str| (0..d).map(|i| format!("g{i}{t}")).collect::<Vec<_>>();
    let a = (0..m).map(|k| format!("a{k}@t-1")).collect::<Vec<_>>();
    vec![
        Block {
            name: "g_to_g",
            rows: g("@t"),
            cols: g("@t-1"),
            get: |ms, i, j| ms.g_to_g(i, j),
        },
        Block {
            name: "a_to_g",
            rows: g("@t"),
            cols: a.clone(),
            get: |ms, i, k| ms.a_to_g(i, k),
        },
        Block {
            name: "r_to_g",
            rows: g("@t"),
            cols: vec!["r@t-1".into()],
            get: |ms, i, _| ms.r_to_g(i),
        },
        Block {
            name: "g_to_r",
            rows: vec!["r@t".into()],
            cols: g("@t-1"),
            get: |ms, _, j| ms.g_to_r(j),
        },
        Block {
            name: "a_to_r",
            rows: vec!["r@t".into()],
            cols: a,
            get: |ms, _, k| ms.a_to_r(k),
        },
    ]
}

/// The true-vs-recovered heatmap of `estimate` (method name `method`): one panel per mask block,
/// rows = children, columns = parents at t−1. With a truth, cells are found (green), missed
/// (red), extra (orange) or correct non-edges (light grey); without, edges are dark grey.
///
/// # Errors
/// `truth` and `estimate` of different sizes; plotters drawing errors.
pub fn mask_heatmap_svg(method: &str, truth: Option<&Masks>, estimate: &Masks) -> Result<String> {
    let (d, m) = (estimate.d(), estimate.m());
    if let Some(t) = truth
        && (t.d(), t.m()) != (d, m)
    {
        return Err(ExperimentsError::Figure(format!(
            "mask heatmap: truth has d = {}, m = {}, the estimate d = {d}, m = {m}",
            t.d(),
            t.m()
        )));
    }
    let cell = 26i32;
    let (label_w, top, gap) = (64i32, 104i32, 80i32);
    let bl = blocks(d, m);
    // top row: g_to_g | a_to_g | r_to_g (d rows); bottom row: g_to_r | a_to_r (1 row)
    let x_gg = label_w;
    let x_ag = x_gg + cell * d as i32 + gap;
    let x_rg = x_ag + cell * m.max(1) as i32 + gap;
    let y_bottom = top + cell * d as i32 + 100;
    let width = (x_rg + cell + gap).max(x_ag + cell * m.max(1) as i32 + 40) as u32;
    let height = (y_bottom + cell + 90) as u32;
    let origins = [
        (x_gg, top),
        (x_ag, top),
        (x_rg, top),
        (x_gg, y_bottom),
        (x_ag, y_bottom),
    ];
    svg_of((width.max(660), height), |root| {
        text(
            root,
            &format!(
                "{method}: {} masks, rows = child, columns = parent at t-1",
                if truth.is_some() {
                    "true vs recovered"
                } else {
                    "recovered (no truth)"
                }
            ),
            (10, 18),
            16,
            HPos::Left,
        )?;
        for (b, &(x0, y0)) in bl.iter().zip(&origins) {
            text(root, b.name, (x0, y0 - 58), 14, HPos::Left)?;
            if b.cols.is_empty() {
                text(root, "(no actions)", (x0, y0 + 10), 11, HPos::Left)?;
                continue;
            }
            for (j, c) in b.cols.iter().enumerate() {
                let style = TextStyle::from(("sans-serif", 10).into_font())
                    .pos(Pos::new(HPos::Left, VPos::Center))
                    .transform(FontTransform::Rotate270)
                    .color(&BLACK);
                root.draw(&Text::new(
                    c.clone(),
                    (x0 + j as i32 * cell + cell / 2, y0 - 4),
                    style,
                ))
                .map_err(ExperimentsError::draw)?;
            }
            for (i, r) in b.rows.iter().enumerate() {
                let y = y0 + i as i32 * cell;
                text(root, r, (x0 - 4, y + cell / 2), 10, HPos::Right)?;
                for j in 0..b.cols.len() {
                    let est = (b.get)(estimate, i, j);
                    let colour = match truth.map(|t| (b.get)(t, i, j)) {
                        Some(true) if est => FOUND,
                        Some(true) => MISSED,
                        Some(false) if est => EXTRA,
                        Some(false) => NON_EDGE,
                        None if est => EDGE_NO_TRUTH,
                        None => NON_EDGE,
                    };
                    let x = x0 + j as i32 * cell;
                    rect(
                        root,
                        (x + 1, y + 1),
                        (x + cell - 1, y + cell - 1),
                        colour.filled(),
                    )?;
                }
            }
        }
        // legend
        let ly = height as i32 - 50;
        let items: Vec<(RGBColor, &str)> = if truth.is_some() {
            vec![
                (FOUND, "found (true edge, recovered)"),
                (MISSED, "missed (true edge, not recovered)"),
                (EXTRA, "extra (recovered, not true)"),
                (NON_EDGE, "correct non-edge"),
            ]
        } else {
            vec![(EDGE_NO_TRUTH, "recovered edge"), (NON_EDGE, "non-edge")]
        };
        for (k, (c, label)) in items.into_iter().enumerate() {
            // two items per line
            let (x, y) = (10 + 300 * (k as i32 % 2), ly + 24 * (k as i32 / 2));
            rect(root, (x, y - 8), (x + 16, y + 8), c.filled())?;
            rect(root, (x, y - 8), (x + 16, y + 8), GREY.stroke_width(1))?;
            text(root, label, (x + 22, y), 11, HPos::Left)?;
        }
        Ok(())
    })
}

/// −log10 of `p` (rows = targets g_0..g_{d-1}, r at t; columns = g, a, r at t−1), capped at
/// `cap`; 0 for p ≥ 1 and `cap` for p = 0.
pub fn neg_log10(p: f64, cap: f64) -> f64 {
    if p <= 0.0 {
        cap
    } else {
        (-p.log10()).clamp(0.0, cap)
    }
}

/// The −log10 p-value heatmap of a FullCI run: darker = smaller p (saturating at p = 1e−20);
/// cells with p ≤ `alpha` are labelled with their −log10 p; true edges (if known) outlined in
/// black.
///
/// # Errors
/// `truth` of a different size than the p-values; drawing errors.
pub fn p_value_heatmap_svg(p: &EdgeMatrix, truth: Option<&Masks>, alpha: f64) -> Result<String> {
    const CAP: f64 = 20.0;
    let (d, m) = (p.d(), p.m());
    let truth_e = match truth {
        Some(t) if (t.d(), t.m()) != (d, m) => {
            return Err(ExperimentsError::Figure(
                "p-value heatmap: truth and p-values differ in d or m".into(),
            ));
        }
        Some(t) => Some(EdgeMatrix::from_masks(t)),
        None => None,
    };
    let rows = p.targets();
    let cols = p.candidates();
    let cell = 34i32;
    let (x0, y0) = (70i32, 80i32);
    let width = (x0 + cell * cols.len() as i32 + 150) as u32;
    let height = (y0 + cell * rows.len() as i32 + 70) as u32;
    let shade = |v: f64| {
        // white → dark blue
        let s = v / CAP;
        RGBColor(
            (255.0 - 225.0 * s) as u8,
            (255.0 - 190.0 * s) as u8,
            (255.0 - 95.0 * s) as u8,
        )
    };
    svg_of((width, height), |root| {
        text(
            root,
            &format!(
                "FullCI −log10 p (Fisher-z, raw): rows = target at t, columns = parent at t-1; outlined = true edge; numbers where p ≤ {alpha}"
            ),
            (10, 18),
            13,
            HPos::Left,
        )?;
        for (j, c) in cols.iter().enumerate() {
            text(
                root,
                &c.to_string(),
                (x0 + j as i32 * cell + cell / 2, y0 - 12),
                10,
                HPos::Center,
            )?;
        }
        for (i, r) in rows.iter().enumerate() {
            let y = y0 + i as i32 * cell;
            text(
                root,
                &r.to_string(),
                (x0 - 6, y + cell / 2),
                10,
                HPos::Right,
            )?;
            for (j, c) in cols.iter().enumerate() {
                let x = x0 + j as i32 * cell;
                let pv = p.get(*r, *c)?;
                let v = neg_log10(pv, CAP);
                rect(root, (x, y), (x + cell, y + cell), shade(v).filled())?;
                if pv <= alpha {
                    let label = if v >= CAP {
                        "≥20".to_string()
                    } else {
                        format!("{v:.0}")
                    };
                    let style = TextStyle::from(("sans-serif", 10).into_font())
                        .pos(Pos::new(HPos::Center, VPos::Center))
                        .color(if v > CAP / 2.0 { &WHITE } else { &BLACK });
                    root.draw(&Text::new(label, (x + cell / 2, y + cell / 2), style))
                        .map_err(ExperimentsError::draw)?;
                }
                if let Some(t) = &truth_e
                    && t.get(*r, *c)? > 0.5
                {
                    // two nested outlines: the SVG backend draws rectangles 1 px wide
                    for inset in [2, 3] {
                        rect(
                            root,
                            (x + inset, y + inset),
                            (x + cell - inset, y + cell - inset),
                            BLACK.stroke_width(1),
                        )?;
                    }
                }
            }
        }
        // colour bar
        let bx = x0 + cell * cols.len() as i32 + 30;
        let bh = cell * rows.len() as i32;
        for k in 0..bh {
            let v = CAP * (1.0 - k as f64 / bh as f64);
            rect(root, (bx, y0 + k), (bx + 18, y0 + k + 1), shade(v).filled())?;
        }
        rect(root, (bx, y0), (bx + 18, y0 + bh), GREY.stroke_width(1))?;
        for v in [0.0, 5.0, 10.0, 15.0, 20.0] {
            let y = y0 + ((1.0 - v / CAP) * bh as f64) as i32;
            text(
                root,
                &format!("{v:.0}{}", if v >= CAP { "+" } else { "" }),
                (bx + 24, y),
                10,
                HPos::Left,
            )?;
        }
        text(root, "−log10 p", (bx - 4, y0 - 12), 10, HPos::Left)?;
        Ok(())
    })
}

const ROUTE_COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(148, 103, 189),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
];

/// Credit bars: per latent, one bar per route — its score in [0, 1] where it has one, else 1
/// for a selected latent; selected bars solid, unselected ones pale. Latents of `g_min` (if
/// known) are shaded and labelled `g^min`.
///
/// # Errors
/// No routes, a route with a latent ≥ d or a score vector not of length d; drawing errors.
pub fn credit_bars_svg(
    routes: &[CreditRoute],
    d: usize,
    g_min: Option<&[usize]>,
) -> Result<String> {
    if routes.is_empty() {
        return Err(ExperimentsError::Figure("credit bars: no routes".into()));
    }
    for r in routes {
        if r.latents.iter().any(|&i| i >= d) || r.scores.as_ref().is_some_and(|s| s.len() != d) {
            return Err(ExperimentsError::Figure(format!(
                "credit bars: route `{}` does not fit d = {d}",
                r.name
            )));
        }
    }
    let bar = 12i32;
    let group = bar * routes.len() as i32 + 16;
    let (x0, y0, h) = (60i32, 60i32, 240i32);
    let legend_h = 22 * routes.len() as i32 + 20;
    let width = (x0 + group * d as i32 + 40).max(560) as u32;
    let height = (y0 + h + 60 + legend_h) as u32;
    svg_of((width, height), |root| {
        text(
            root,
            "credit per latent: bar = route score (or 1 if selected); solid = selected, pale = not; shaded = g^min",
            (10, 18),
            13,
            HPos::Left,
        )?;
        for i in 0..d {
            let x = x0 + i as i32 * group;
            if g_min.is_some_and(|g| g.contains(&i)) {
                rect(
                    root,
                    (x + 2, y0 - 10),
                    (x + group - 2, y0 + h),
                    RGBColor(255, 244, 200).filled(),
                )?;
                text(root, "g^min", (x + group / 2, y0 - 18), 10, HPos::Center)?;
            }
            text(
                root,
                &format!("g{i}"),
                (x + group / 2, y0 + h + 14),
                11,
                HPos::Center,
            )?;
        }
        // axis
        root.draw(&PathElement::new(
            vec![
                (x0 - 4, y0),
                (x0 - 4, y0 + h),
                (x0 + group * d as i32, y0 + h),
            ],
            BLACK.stroke_width(1),
        ))
        .map_err(ExperimentsError::draw)?;
        for k in 0..=4 {
            let v = k as f64 / 4.0;
            let y = y0 + h - (v * h as f64) as i32;
            text(root, &format!("{v:.2}"), (x0 - 8, y), 10, HPos::Right)?;
        }
        for (ri, r) in routes.iter().enumerate() {
            let c = ROUTE_COLOURS[ri % ROUTE_COLOURS.len()];
            for i in 0..d {
                let selected = r.latents.contains(&i);
                let v = match &r.scores {
                    Some(s) => s[i].clamp(0.0, 1.0),
                    None => f64::from(u8::from(selected)),
                };
                let x = x0 + i as i32 * group + 8 + ri as i32 * bar;
                let top = y0 + h - (v * h as f64) as i32;
                let style = if selected {
                    c.filled()
                } else {
                    c.mix(0.3).filled()
                };
                if v > 0.0 {
                    rect(root, (x, top), (x + bar - 2, y0 + h), style)?;
                }
            }
            let ly = y0 + h + 40 + 22 * ri as i32;
            rect(root, (x0, ly - 7), (x0 + 16, ly + 7), c.filled())?;
            text(
                root,
                &format!(
                    "{} — {} [{}]: {:?}",
                    r.name,
                    if r.checked { "check" } else { "finding" },
                    r.score_kind,
                    r.latents
                ),
                (x0 + 22, ly),
                11,
                HPos::Left,
            )?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use adacred_causal::Var;

    fn hex(c: RGBColor) -> String {
        format!("fill=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2)
    }

    #[test]
    fn heatmap_cells_are_coloured_found_missed_extra() {
        let mut truth = Masks::empty(3, 1).unwrap();
        truth.set_g_to_g(0, 1, true).unwrap();
        truth.set_g_to_r(2, true).unwrap();
        let mut est = Masks::empty(3, 1).unwrap();
        est.set_g_to_g(0, 1, true).unwrap(); // found
        est.set_a_to_r(0, true).unwrap(); // extra; g2 → r missed
        let svg = mask_heatmap_svg("t", Some(&truth), &est).unwrap();
        // one cell each, plus the legend swatch
        for c in [FOUND, MISSED, EXTRA] {
            assert_eq!(svg.matches(&hex(c)).count(), 2, "{}", hex(c));
        }
        // 3×3 + 3×1 + 3 + 3 + 1 = 19 cells, 3 of them coloured, + the legend swatch
        assert_eq!(svg.matches(&hex(NON_EDGE)).count(), 19 - 3 + 1);
        // without a truth: no found / missed / extra colours
        let plain = mask_heatmap_svg("t", None, &est).unwrap();
        assert!(!plain.contains(&hex(FOUND)) && plain.contains("no truth"));
        // sizes must agree
        let other = Masks::empty(2, 1).unwrap();
        assert!(mask_heatmap_svg("t", Some(&other), &est).is_err());
    }

    #[test]
    fn p_values_map_to_capped_neg_log10_and_true_edges_are_outlined() {
        assert_eq!(neg_log10(1.0, 20.0), 0.0);
        assert!((neg_log10(1e-3, 20.0) - 3.0).abs() < 1e-12);
        assert_eq!(neg_log10(1e-300, 20.0), 20.0);
        assert_eq!(neg_log10(0.0, 20.0), 20.0);
        let mut truth = Masks::empty(2, 0).unwrap();
        truth.set_g_to_r(0, true).unwrap();
        truth.set_g_to_g(1, 0, true).unwrap();
        let mut p = EdgeMatrix::filled(2, 0, 0.5);
        p.set(Var::r(0), Var::g(0, -1), 1e-8).unwrap();
        let svg = p_value_heatmap_svg(&p, Some(&truth), 0.05).unwrap();
        // two outlined cells (two nested outlines each); one labelled −log10 p = 8
        assert_eq!(svg.matches("fill=\"none\" stroke=\"#000000\"").count(), 4);
        assert!(svg.contains(">\n8\n<"));
    }

    #[test]
    fn credit_bars_reject_routes_that_do_not_fit() {
        let route = |latents: Vec<usize>, scores: Option<Vec<f64>>| CreditRoute {
            name: "r".into(),
            checked: true,
            latents,
            scores,
            score_kind: "selection".into(),
        };
        assert!(credit_bars_svg(&[route(vec![0, 2], None)], 3, Some(&[0, 2])).is_ok());
        assert!(credit_bars_svg(&[route(vec![3], None)], 3, None).is_err());
        assert!(credit_bars_svg(&[route(vec![], Some(vec![0.5]))], 3, None).is_err());
        assert!(credit_bars_svg(&[], 3, None).is_err());
    }
}
