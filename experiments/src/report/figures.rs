//! The figures of the verify report, drawn with plotters on pixel coordinates (no chart
//! widgets, so every cell, bar and node sits exactly where the layout puts it), on any plotters
//! backend: each has an `_svg` (text) and a `_png` (bytes, the same size in pixels) form, and
//! the report writes both:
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

use adacred_causal::recover::EdgeMatrix;
use adacred_causal::{Masks, Var, VarNames};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::error::{ExperimentsError, Result};
use crate::plot::render::{Figure, rect, render_png, render_svg, text};
use crate::verify::CreditRoute;

mod witness;

pub(crate) use witness::Witness;
pub use witness::{witness_dot, witness_png, witness_svg};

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

/// The mask blocks with their axis labels in the lagged-view notation of every figure
/// ([`VarNames::lagged_label`]: `g0@t-1`, `r@t`).
fn blocks(names: &VarNames) -> Vec<Block> {
    let (d, m) = (names.d(), names.m());
    let g = |t: i64| {
        (0..d)
            .map(|i| names.lagged_label(Var::g(i, t)))
            .collect::<Vec<_>>()
    };
    let a = (0..m)
        .map(|k| names.lagged_label(Var::a(k, -1)))
        .collect::<Vec<_>>();
    vec![
        Block {
            name: "g_to_g",
            rows: g(0),
            cols: g(-1),
            get: |ms, i, j| ms.g_to_g(i, j),
        },
        Block {
            name: "a_to_g",
            rows: g(0),
            cols: a.clone(),
            get: |ms, i, k| ms.a_to_g(i, k),
        },
        Block {
            name: "r_to_g",
            rows: g(0),
            cols: vec![names.lagged_label(Var::r(-1))],
            get: |ms, i, _| ms.r_to_g(i),
        },
        Block {
            name: "g_to_r",
            rows: vec![names.lagged_label(Var::r(0))],
            cols: g(-1),
            get: |ms, _, j| ms.g_to_r(j),
        },
        Block {
            name: "a_to_r",
            rows: vec![names.lagged_label(Var::r(0))],
            cols: a,
            get: |ms, _, k| ms.a_to_r(k),
        },
    ]
}

/// Figure names must have the figure's d and m.
fn check_names(names: &VarNames, d: usize, m: usize) -> Result<()> {
    if (names.d(), names.m()) != (d, m) {
        return Err(ExperimentsError::Figure(format!(
            "variable names for d = {}, m = {}, the figure has d = {d}, m = {m}",
            names.d(),
            names.m()
        )));
    }
    Ok(())
}

/// The true-vs-recovered heatmap of one method's masks ([`mask_heatmap_svg`]).
pub(crate) struct MaskHeatmap<'a> {
    method: &'a str,
    truth: Option<&'a Masks>,
    estimate: &'a Masks,
    /// Axis names (canonical unless [`MaskHeatmap::with_names`]).
    names: VarNames,
}

/// Pixel layout of [`MaskHeatmap`].
struct MaskLayout {
    cell: i32,
    origins: [(i32, i32); 5],
    width: u32,
    height: u32,
}

impl<'a> MaskHeatmap<'a> {
    /// The figure of `estimate` (method name `method`) against `truth`, if known.
    ///
    /// # Errors
    /// `truth` and `estimate` of different sizes.
    pub(crate) fn new(
        method: &'a str,
        truth: Option<&'a Masks>,
        estimate: &'a Masks,
    ) -> Result<Self> {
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
        Ok(MaskHeatmap {
            method,
            truth,
            estimate,
            names: VarNames::canonical(d, m),
        })
    }

    /// The same figure labelled with the dataset's variable names.
    ///
    /// # Errors
    /// Names of other dimensions than the masks.
    pub(crate) fn with_names(mut self, names: &VarNames) -> Result<Self> {
        check_names(names, self.estimate.d(), self.estimate.m())?;
        self.names = names.clone();
        Ok(self)
    }

    fn layout(&self) -> MaskLayout {
        let (d, m) = (self.estimate.d(), self.estimate.m());
        let cell = 26i32;
        let (label_w, top, gap) = (64i32, 104i32, 80i32);
        // top row: g_to_g | a_to_g | r_to_g (d rows); bottom row: g_to_r | a_to_r (1 row)
        let x_gg = label_w;
        let x_ag = x_gg + cell * d as i32 + gap;
        let x_rg = x_ag + cell * m.max(1) as i32 + gap;
        let y_bottom = top + cell * d as i32 + 100;
        let width = (x_rg + cell + gap).max(x_ag + cell * m.max(1) as i32 + 40) as u32;
        let height = (y_bottom + cell + 90) as u32;
        MaskLayout {
            cell,
            origins: [
                (x_gg, top),
                (x_ag, top),
                (x_rg, top),
                (x_gg, y_bottom),
                (x_ag, y_bottom),
            ],
            width: width.max(660),
            height,
        }
    }
}

impl Figure for MaskHeatmap<'_> {
    fn size(&self) -> (u32, u32) {
        let l = self.layout();
        (l.width, l.height)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (method, truth, estimate) = (self.method, self.truth, self.estimate);
        let MaskLayout {
            cell,
            origins,
            height,
            ..
        } = self.layout();
        let bl = blocks(&self.names);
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
    }
}

/// The true-vs-recovered heatmap of `estimate` (method name `method`): one panel per mask block,
/// rows = children, columns = parents at t−1. With a truth, cells are found (green), missed
/// (red), extra (orange) or correct non-edges (light grey); without, edges are dark grey.
///
/// # Errors
/// `truth` and `estimate` of different sizes; plotters drawing errors.
pub fn mask_heatmap_svg(method: &str, truth: Option<&Masks>, estimate: &Masks) -> Result<String> {
    render_svg(&MaskHeatmap::new(method, truth, estimate)?)
}

/// [`mask_heatmap_svg`] as PNG bytes (same layout, pixel for pixel).
///
/// # Errors
/// As [`mask_heatmap_svg`].
pub fn mask_heatmap_png(method: &str, truth: Option<&Masks>, estimate: &Masks) -> Result<Vec<u8>> {
    render_png(&MaskHeatmap::new(method, truth, estimate)?)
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
    render_svg(&PValueHeatmap::new(p, truth, alpha)?)
}

/// [`p_value_heatmap_svg`] as PNG bytes.
///
/// # Errors
/// As [`p_value_heatmap_svg`].
pub fn p_value_heatmap_png(p: &EdgeMatrix, truth: Option<&Masks>, alpha: f64) -> Result<Vec<u8>> {
    render_png(&PValueHeatmap::new(p, truth, alpha)?)
}

/// The −log10 p-value heatmap ([`p_value_heatmap_svg`]).
pub(crate) struct PValueHeatmap<'a> {
    p: &'a EdgeMatrix,
    truth_e: Option<EdgeMatrix>,
    alpha: f64,
    names: VarNames,
}

impl<'a> PValueHeatmap<'a> {
    const CELL: i32 = 34;
    const ORIGIN: (i32, i32) = (70, 108);

    /// The figure of `p` with the true edges of `truth` outlined.
    ///
    /// # Errors
    /// `truth` of a different size than the p-values.
    pub(crate) fn new(p: &'a EdgeMatrix, truth: Option<&Masks>, alpha: f64) -> Result<Self> {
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
        Ok(PValueHeatmap {
            p,
            truth_e,
            alpha,
            names: VarNames::canonical(d, m),
        })
    }

    /// The same figure labelled with the dataset's variable names.
    ///
    /// # Errors
    /// Names of other dimensions than the p-values.
    pub(crate) fn with_names(mut self, names: &VarNames) -> Result<Self> {
        check_names(names, self.p.d(), self.p.m())?;
        self.names = names.clone();
        Ok(self)
    }
}

impl Figure for PValueHeatmap<'_> {
    fn size(&self) -> (u32, u32) {
        let (cell, (x0, y0)) = (Self::CELL, Self::ORIGIN);
        (
            ((x0 + cell * self.p.candidates().len() as i32 + 150) as u32).max(620),
            (y0 + cell * self.p.targets().len() as i32 + 70) as u32,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        const CAP: f64 = 20.0;
        let (p, truth_e, alpha) = (self.p, &self.truth_e, self.alpha);
        let rows = p.targets();
        let cols = p.candidates();
        let (cell, (x0, y0)) = (Self::CELL, Self::ORIGIN);
        let shade = |v: f64| {
            // white → dark blue
            let s = v / CAP;
            RGBColor(
                (255.0 - 225.0 * s) as u8,
                (255.0 - 190.0 * s) as u8,
                (255.0 - 95.0 * s) as u8,
            )
        };
        // two lines: one would be wider than the figure of a small d
        text(
            root,
            "FullCI −log10 p (Fisher-z, raw): rows = target at t, columns = parent at t-1",
            (10, 18),
            13,
            HPos::Left,
        )?;
        text(
            root,
            &format!("outlined = true edge; numbers where p ≤ {alpha}"),
            (10, 36),
            13,
            HPos::Left,
        )?;
        // lagged-view labels, as every figure and table writes them: g0@t-1, r@t
        let names = &self.names;
        for (j, c) in cols.iter().enumerate() {
            // rotated: `g10@t-1` is wider than a cell
            let style = TextStyle::from(("sans-serif", 10).into_font())
                .pos(Pos::new(HPos::Left, VPos::Center))
                .transform(FontTransform::Rotate270)
                .color(&BLACK);
            root.draw(&Text::new(
                names.lagged_label(*c),
                (x0 + j as i32 * cell + cell / 2, y0 - 4),
                style,
            ))
            .map_err(ExperimentsError::draw)?;
        }
        for (i, r) in rows.iter().enumerate() {
            let y = y0 + i as i32 * cell;
            text(
                root,
                &names.lagged_label(*r),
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
    }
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
    render_svg(&CreditBars::new(routes, d, g_min)?)
}

/// [`credit_bars_svg`] as PNG bytes.
///
/// # Errors
/// As [`credit_bars_svg`].
pub fn credit_bars_png(
    routes: &[CreditRoute],
    d: usize,
    g_min: Option<&[usize]>,
) -> Result<Vec<u8>> {
    render_png(&CreditBars::new(routes, d, g_min)?)
}

/// The credit bars ([`credit_bars_svg`]).
pub(crate) struct CreditBars<'a> {
    routes: &'a [CreditRoute],
    d: usize,
    g_min: Option<&'a [usize]>,
    /// Latent names on the x axis (g0… unless [`CreditBars::with_latent_names`]).
    latents: Vec<String>,
}

/// Width right of the credit bars for the threshold labels.
const THRESHOLD_LABEL_W: i32 = 300;

/// The y-axis label of the credit figure.
pub const CREDIT_Y_LABEL: &str = "route score (1 = selected, for routes without a score)";

/// Pixel layout of [`CreditBars`].
struct CreditLayout {
    bar: i32,
    group: i32,
    x0: i32,
    y0: i32,
    h: i32,
    width: u32,
    height: u32,
}

impl<'a> CreditBars<'a> {
    /// The figure of `routes` over `d` latents, `g_min` shaded if known.
    ///
    /// # Errors
    /// No routes, or a route with a latent ≥ d or a score vector not of length d.
    pub(crate) fn new(
        routes: &'a [CreditRoute],
        d: usize,
        g_min: Option<&'a [usize]>,
    ) -> Result<Self> {
        if routes.is_empty() {
            return Err(ExperimentsError::Figure("credit bars: no routes".into()));
        }
        for r in routes {
            if r.latents.iter().any(|&i| i >= d) || r.scores.as_ref().is_some_and(|s| s.len() != d)
            {
                return Err(ExperimentsError::Figure(format!(
                    "credit bars: route `{}` does not fit d = {d}",
                    r.name
                )));
            }
        }
        Ok(CreditBars {
            routes,
            d,
            g_min,
            latents: (0..d).map(|i| format!("g{i}")).collect(),
        })
    }

    /// The same figure with the dataset's latent names on the x axis.
    ///
    /// # Errors
    /// Names for another number of latents.
    pub(crate) fn with_latent_names(mut self, names: &VarNames) -> Result<Self> {
        if names.d() != self.d {
            return Err(ExperimentsError::Figure(format!(
                "credit bars: {} latent names for d = {}",
                names.d(),
                self.d
            )));
        }
        self.latents = names.g.clone();
        Ok(self)
    }

    fn layout(&self) -> CreditLayout {
        let bar = 12i32;
        let group = bar * self.routes.len() as i32 + 16;
        let (x0, y0, h) = (78i32, 60i32, 240i32);
        let legend_h = 22 * self.routes.len() as i32 + 20;
        CreditLayout {
            bar,
            group,
            x0,
            y0,
            h,
            // room right of the bars for the threshold labels
            width: (x0 + group * self.d as i32 + THRESHOLD_LABEL_W).max(560) as u32,
            height: (y0 + h + 76 + legend_h) as u32,
        }
    }
}

impl Figure for CreditBars<'_> {
    fn size(&self) -> (u32, u32) {
        let l = self.layout();
        (l.width, l.height)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (routes, d, g_min) = (self.routes, self.d, self.g_min);
        let CreditLayout {
            bar,
            group,
            x0,
            y0,
            h,
            ..
        } = self.layout();
        text(
            root,
            "credit per latent: bar = route score (or 1 if selected); solid = selected, pale = not; shaded = g^min; dashed = decision threshold",
            (10, 18),
            13,
            HPos::Left,
        )?;
        let x_end = x0 + group * d as i32;
        let y_of = |v: f64| y0 + h - (v.clamp(0.0, 1.0) * h as f64).round() as i32;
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
                &self.latents[i],
                (x + group / 2, y0 + h + 14),
                11,
                HPos::Center,
            )?;
        }
        // axes, ticks and their labels
        root.draw(&PathElement::new(
            vec![(x0 - 4, y0), (x0 - 4, y0 + h), (x_end, y0 + h)],
            BLACK.stroke_width(1),
        ))
        .map_err(ExperimentsError::draw)?;
        for k in 0..=4 {
            let v = k as f64 / 4.0;
            text(root, &format!("{v:.2}"), (x0 - 8, y_of(v)), 10, HPos::Right)?;
        }
        text(
            root,
            "latent",
            (x0 + (x_end - x0) / 2, y0 + h + 32),
            11,
            HPos::Center,
        )?;
        let style = TextStyle::from(("sans-serif", 11).into_font())
            .pos(Pos::new(HPos::Center, VPos::Center))
            .transform(FontTransform::Rotate270)
            .color(&BLACK);
        root.draw(&Text::new(CREDIT_Y_LABEL, (14, y0 + h / 2), style))
            .map_err(ExperimentsError::draw)?;
        for (ri, r) in routes.iter().enumerate() {
            let c = ROUTE_COLOURS[ri % ROUTE_COLOURS.len()];
            for i in 0..d {
                let selected = r.latents.contains(&i);
                let v = match &r.scores {
                    Some(s) => s[i].clamp(0.0, 1.0),
                    None => f64::from(u8::from(selected)),
                };
                let x = x0 + i as i32 * group + 8 + ri as i32 * bar;
                let top = y_of(v);
                let style = if selected {
                    c.filled()
                } else {
                    c.mix(0.3).filled()
                };
                if v > 0.0 {
                    rect(root, (x, top), (x + bar - 2, y0 + h), style)?;
                }
            }
            let ly = y0 + h + 56 + 22 * ri as i32;
            rect(root, (x0, ly - 7), (x0 + 16, ly + 7), c.filled())?;
            text(
                root,
                &format!(
                    "{} — {} [{}]: {}",
                    r.name,
                    if r.checked { "check" } else { "finding" },
                    r.score_kind,
                    crate::verify::latent_set(&r.latents)
                ),
                (x0 + 22, ly),
                11,
                HPos::Left,
            )?;
        }
        // decision thresholds: a dashed line in the route's colour across the bars, labelled
        // at its right end (labels closer than 13 px are stacked downwards)
        let mut last_label_y = i32::MIN;
        for (ri, r) in routes.iter().enumerate() {
            let Some(t) = &r.threshold else { continue };
            let c = ROUTE_COLOURS[ri % ROUTE_COLOURS.len()];
            let y = y_of(t.value);
            let mut x = x0 - 4;
            while x < x_end {
                let x2 = (x + 6).min(x_end);
                root.draw(&PathElement::new(vec![(x, y), (x2, y)], c.stroke_width(2)))
                    .map_err(ExperimentsError::draw)?;
                x += 10;
            }
            let label_y = y.max(last_label_y + 13);
            last_label_y = label_y;
            text(
                root,
                &threshold_label(r, t),
                (x_end + 6, label_y),
                10,
                HPos::Left,
            )?;
        }
        Ok(())
    }
}

/// The label of a route's threshold line, e.g. `direct ≥ 0.99 (Holm-adjusted p ≤ 0.01)`
/// (the value to 6 decimals, trailing zeros dropped).
pub fn threshold_label(route: &CreditRoute, t: &crate::verify::ScoreThreshold) -> String {
    let v = (t.value * 1e6).round() / 1e6;
    format!("{} ≥ {v} ({})", short_name(&route.name), t.rule)
}

/// A route's name without its parenthesized detail (`direct (multi-horizon)` → `direct`).
fn short_name(name: &str) -> &str {
    name.split(" (").next().unwrap_or(name)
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
        // axis labels in the lagged-view notation
        for label in ["g0@t-1", "a0@t-1", "r@t-1", "g2@t", "r@t"] {
            assert!(svg.contains(&format!(">\n{label}\n<")), "{label}");
        }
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
        // axis labels in the lagged-view notation of every figure: g0@t-1 (columns), g0@t (rows)
        for label in ["g0@t-1", "g1@t-1", "r@t-1", "g0@t", "r@t"] {
            assert!(svg.contains(&format!(">\n{label}\n<")), "{label}");
        }
        assert!(
            !svg.contains("g0@-1"),
            "the typed notation is for ci-test, not figures"
        );
    }

    /// Width and height of PNG bytes (IHDR) and of a plotters SVG document.
    fn png_dims(b: &[u8]) -> (u32, u32) {
        assert!(b.starts_with(b"\x89PNG\r\n\x1a\n") && &b[12..16] == b"IHDR");
        let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        (be(16), be(20))
    }

    fn svg_dims(svg: &str) -> (u32, u32) {
        let attr = |name: &str| -> u32 {
            let at = svg.find(&format!("{name}=\"")).unwrap() + name.len() + 2;
            svg[at..at + svg[at..].find('"').unwrap()].parse().unwrap()
        };
        (attr("width"), attr("height"))
    }

    /// Every report figure renders as PNG at its SVG's size, and the PNG is not blank.
    #[test]
    fn every_figure_has_a_png_of_the_svgs_size() {
        let mut truth = Masks::empty(3, 1).unwrap();
        truth.set_g_to_g(0, 1, true).unwrap();
        truth.set_g_to_r(0, true).unwrap();
        let p = EdgeMatrix::filled(3, 1, 0.01);
        let routes = [CreditRoute {
            name: "direct".into(),
            checked: true,
            latents: vec![0],
            scores: Some(vec![0.995, 0.2, 0.5]),
            score_kind: "1 − p".into(),
            threshold: None,
        }];
        let e1 = crate::errata::e1().unwrap();
        let pairs: Vec<(String, Vec<u8>)> = vec![
            (
                mask_heatmap_svg("m", Some(&truth), &truth).unwrap(),
                mask_heatmap_png("m", Some(&truth), &truth).unwrap(),
            ),
            (
                p_value_heatmap_svg(&p, Some(&truth), 0.05).unwrap(),
                p_value_heatmap_png(&p, Some(&truth), 0.05).unwrap(),
            ),
            (
                credit_bars_svg(&routes, 3, Some(&[0, 1])).unwrap(),
                credit_bars_png(&routes, 3, Some(&[0, 1])).unwrap(),
            ),
            (witness_svg(&e1).unwrap(), witness_png(&e1).unwrap()),
        ];
        for (svg, png) in &pairs {
            assert_eq!(png_dims(png), svg_dims(svg));
            // a white page compresses to almost nothing; drawn text and cells do not
            assert!(png.len() > 2000, "{} bytes", png.len());
        }
        // the same input gives the same PNG bytes
        assert_eq!(
            mask_heatmap_png("m", Some(&truth), &truth).unwrap(),
            pairs[0].1
        );
    }

    /// credit.svg has its y-axis label, and every route with a decision threshold a dashed line
    /// at that score in the route's colour with a label naming the value and the rule.
    #[test]
    fn credit_bars_label_the_y_axis_and_draw_each_threshold() {
        use crate::verify::ScoreThreshold;
        let routes = [
            CreditRoute {
                name: "structural (confirmed Lasso masks)".into(),
                checked: true,
                latents: vec![0, 2],
                scores: None,
                score_kind: "selection".into(),
                threshold: None,
            },
            CreditRoute {
                name: "direct (multi-horizon)".into(),
                checked: true,
                latents: vec![0],
                scores: Some(vec![0.999, 0.3, 0.98]),
                score_kind: "1 − Holm-adjusted p".into(),
                threshold: Some(ScoreThreshold {
                    value: 0.99,
                    rule: "Holm-adjusted p ≤ 0.01".into(),
                }),
            },
        ];
        let svg = credit_bars_svg(&routes, 3, Some(&[0, 2])).unwrap();
        assert!(svg.contains(CREDIT_Y_LABEL), "y-axis label");
        assert!(svg.contains(">\nlatent\n<"), "x-axis label");
        let label = threshold_label(&routes[1], routes[1].threshold.as_ref().unwrap());
        assert_eq!(label, "direct ≥ 0.99 (Holm-adjusted p ≤ 0.01)");
        assert!(svg.contains(&label), "threshold label");
        // the dashes: stroke of the direct route's colour (index 1), width 2, at y = 0.99
        let c = ROUTE_COLOURS[1];
        let stroke = format!("stroke=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2);
        let y = 60 + 240 - (0.99f64 * 240.0).round() as i32;
        let dashes = svg
            .lines()
            .filter(|l| l.contains(&stroke) && l.contains("stroke-width=\"2\""))
            .filter(|l| l.contains(&format!(",{y} ")) || l.contains(&format!(",{y}\"")))
            .count();
        assert!(dashes >= 5, "{dashes} dashes at y = {y}");
        // no line for the route without a threshold; credit masks in the set notation
        assert_eq!(svg.matches(" ≥ ").count(), 1);
        assert!(svg.contains("{g0, g2}"), "latent sets as {{g0, g2}}");
    }

    #[test]
    fn credit_bars_reject_routes_that_do_not_fit() {
        let route = |latents: Vec<usize>, scores: Option<Vec<f64>>| CreditRoute {
            name: "r".into(),
            checked: true,
            latents,
            scores,
            score_kind: "selection".into(),
            threshold: None,
        };
        assert!(credit_bars_svg(&[route(vec![0, 2], None)], 3, Some(&[0, 2])).is_ok());
        assert!(credit_bars_svg(&[route(vec![3], None)], 3, None).is_err());
        assert!(credit_bars_svg(&[route(vec![], Some(vec![0.5]))], 3, None).is_err());
        assert!(credit_bars_svg(&[], 3, None).is_err());
    }
}
