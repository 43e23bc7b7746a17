//! SVG figures of the verify report, drawn with plotters on pixel coordinates (no chart
//! widgets, so every cell, bar and node sits exactly where the layout puts it):
//!
//! - [`mask_heatmap_svg`]: true vs recovered masks, one panel per block (`g_to_g`, `a_to_g`,
//!   `r_to_g`, `g_to_r`, `a_to_r`), cells coloured found / missed / extra / correct non-edge;
//! - [`p_value_heatmap_svg`]: −log10 p of every FullCI test, true edges outlined;
//! - [`credit_bars_svg`]: per latent, the score or selection of each credit route, g^min shaded;
//! - [`witness_svg`] / [`witness_dot`]: an erratum's witness path on the unrolled DBN.
//!
//! Every function calls [`crate::plot::ensure_fonts`] before drawing text; same input ⇒ same
//! bytes.
//!
//! ```
//! use adacred_causal::Masks;
//! let mut t = Masks::empty(2, 1).unwrap();
//! t.set_g_to_r(0, true).unwrap();
//! let svg = adacred_experiments::report::figures::mask_heatmap_svg("demo", Some(&t), &t).unwrap();
//! assert!(svg.starts_with("<svg") && svg.contains("g_to_r"));
//! ```

use adacred_causal::recover::EdgeMatrix;
use adacred_causal::{Masks, Node, Var};
use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::errata::Erratum;
use crate::verify::CreditRoute;

type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("figure: {e:?}")
}

/// Colour of a correctly recovered edge.
pub const FOUND: RGBColor = RGBColor(46, 139, 87);
/// Colour of a true edge the estimate misses.
pub const MISSED: RGBColor = RGBColor(214, 39, 40);
/// Colour of an estimated edge that is not true.
pub const EXTRA: RGBColor = RGBColor(255, 150, 30);
/// Colour of a correct non-edge.
pub const NON_EDGE: RGBColor = RGBColor(240, 240, 240);
const EDGE_NO_TRUTH: RGBColor = RGBColor(70, 70, 70);
const GREY: RGBColor = RGBColor(150, 150, 150);

fn text(area: &Area, s: &str, (x, y): (i32, i32), size: u32, h: HPos) -> Result<()> {
    let style = TextStyle::from(("sans-serif", size).into_font())
        .pos(Pos::new(h, VPos::Center))
        .color(&BLACK);
    area.draw(&Text::new(s.to_string(), (x, y), style))
        .map_err(err)
}

fn rect(area: &Area, (x0, y0): (i32, i32), (x1, y1): (i32, i32), style: ShapeStyle) -> Result<()> {
    area.draw(&Rectangle::new([(x0, y0), (x1, y1)], style))
        .map_err(err)
}

fn svg_of(size: (u32, u32), draw: impl FnOnce(&Area) -> Result<()>) -> Result<String> {
    crate::plot::ensure_fonts();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        draw(&root)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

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
        anyhow::bail!(
            "mask heatmap: truth has d = {}, m = {}, the estimate d = {d}, m = {m}",
            t.d(),
            t.m()
        );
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
                .map_err(err)?;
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
            anyhow::bail!("p-value heatmap: truth and p-values differ in d or m")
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
                        .map_err(err)?;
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
        anyhow::bail!("credit bars: no routes");
    }
    for r in routes {
        if r.latents.iter().any(|&i| i >= d) || r.scores.as_ref().is_some_and(|s| s.len() != d) {
            anyhow::bail!("credit bars: route `{}` does not fit d = {d}", r.name);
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
        .map_err(err)?;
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

/// The window of slices the witness figure shows: the path's slices ± 1, within 0..=horizon.
fn window(e: &Erratum) -> (i64, i64) {
    let ts = e.path.iter().chain(&e.given).map(|v| v.time);
    let (lo, hi) = ts.fold((i64::MAX, i64::MIN), |(a, b), t| (a.min(t), b.max(t)));
    ((lo - 1).max(0), (hi + 1).min(e.horizon as i64))
}

/// Every edge of the unrolled DBN between nodes of slices `lo..=hi` (DESIGN §3: slice t−1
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
            .map_err(err)?;
            let (bx, by) = (f64::from(tip.0) - ux * 10.0, f64::from(tip.1) - uy * 10.0);
            let head = vec![
                tip,
                ((bx - uy * 5.0) as i32, (by + ux * 5.0) as i32),
                ((bx + uy * 5.0) as i32, (by - ux * 5.0) as i32),
            ];
            root.draw(&Polygon::new(head, colour.filled()))
                .map_err(err)?;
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
                    .map_err(err)?;
                let ends = e.x.contains(&v) || e.y.contains(&v);
                let ring = if ends {
                    RGBColor(31, 119, 180).stroke_width(3)
                } else {
                    BLACK.stroke_width(1)
                };
                root.draw(&Circle::new(c, rad, ring)).map_err(err)?;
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
