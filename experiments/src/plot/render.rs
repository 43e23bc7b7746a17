//! The drawing framework of every figure: fonts (the embedded DejaVu Sans, [`ensure_fonts`]),
//! line panels with bands on plotters charts (`line_panel`), pixel-coordinate primitives for
//! the report's layout figures (`text`, `rect`), and SVG / PNG encoding (`render_svg`,
//! `render_png`, `svg_document`), with the atomic writers of the figure files.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde_json::Value;

use crate::error::{ExperimentsError, Result};

/// The drawing area of an SVG document.
pub(crate) type SvgArea<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// One point of a drawn line and its band (`band = (y, y)` for no band).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BandPoint {
    /// Abscissa.
    pub x: f64,
    /// Ordinate.
    pub y: f64,
    /// Lower and upper end of the band at `x`.
    pub band: (f64, f64),
}

/// Lines of one panel: legend label → points sorted by x.
pub type Series = BTreeMap<String, Vec<BandPoint>>;

/// How one panel is drawn.
#[derive(Debug, Clone)]
pub(crate) struct PanelSpec {
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    /// Log-scaled x with ticks exactly at these values (`None`: linear x).
    pub log_x_ticks: Option<Vec<f64>>,
    pub y_range: (f64, f64),
    pub legend: bool,
    /// Dashed horizontal reference lines (y, label).
    pub hlines: Vec<(f64, String)>,
    /// Dashed vertical reference lines (x, label).
    pub vlines: Vec<(f64, String)>,
}

fn draw_err<E: std::fmt::Display>(e: E) -> ExperimentsError {
    ExperimentsError::draw(e)
}

/// Line colours: the ten "tab10" colours of matplotlib (distinct, readable on white), cycled.
pub(crate) fn colour(i: usize) -> RGBAColor {
    const TAB10: [(u8, u8, u8); 10] = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ];
    let (r, g, b) = TAB10[i % TAB10.len()];
    RGBColor(r, g, b).to_rgba()
}

/// Largest magnitude of an axis end that [`axis_range`] returns (before widening a flat range):
/// the width of any axis and plotters' arithmetic on it stay finite (its tick search loops
/// forever on an infinite width, as `(-f64::MAX, f64::MAX)` gives).
const AXIS_LIMIT: f64 = f64::MAX / 8.0;

/// A drawable axis range from any pair of ends (infinite, NaN, reversed, equal, subnormal, or
/// with an overflowing width): both ends finite and at most `1.05 · f64::MAX / 8` in magnitude,
/// `lo < hi`, and `hi − lo` finite and at least `max(1e-9 · |ends|, 1e-300)`: a narrower range
/// (a single point, a flat line) is widened around its centre by `max(5% of |ends|, 0.5)`.
/// Valid ranges (`(0, 1.05)`, `(3, 7)`) are returned unchanged.
pub(crate) fn axis_range(lo: f64, hi: f64) -> (f64, f64) {
    let fix = |v: f64, nan: f64| {
        if v.is_nan() {
            nan
        } else {
            v.clamp(-AXIS_LIMIT, AXIS_LIMIT)
        }
    };
    let (a, b) = (fix(lo, 0.0), fix(hi, 1.0));
    let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
    let mag = lo.abs().max(hi.abs());
    if hi - lo >= (mag * 1e-9).max(1e-300) {
        return (lo, hi);
    }
    let centre = lo / 2.0 + hi / 2.0;
    let half = (mag * 0.05).max(0.5);
    (centre - half, centre + half)
}

/// `range` extended by its width on either side: drawn coordinates clamped to it stay within a
/// few panel sizes of the area whatever the data.
fn widened((lo, hi): (f64, f64)) -> (f64, f64) {
    let w = hi - lo;
    (lo - w, hi + w)
}

/// `v` clamped to `(lo, hi)` (NaN: `lo`).
fn clamp_to(v: f64, (lo, hi): (f64, f64)) -> f64 {
    if v.is_nan() { lo } else { v.clamp(lo, hi) }
}

fn x_extent(series: &Series) -> (f64, f64) {
    series
        .values()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.x), b.max(p.x))
        })
}

fn finish_panel<'a, DB, X>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, RangedCoordf64>>,
    series: &Series,
    spec: &PanelSpec,
    (y_range, x_clamp): ((f64, f64), (f64, f64)),
) -> Result<()>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    chart
        .configure_mesh()
        .x_desc(spec.x_desc.as_str())
        .y_desc(spec.y_desc.as_str())
        .x_label_formatter(&|x| {
            if x.abs() >= 1e9 {
                format!("{x:.3e}")
            } else if x.abs() >= 100.0 {
                format!("{x:.0}")
            } else {
                format!("{x}")
            }
        })
        .y_label_formatter(&|y| {
            // plotters' own formatting, except for magnitudes it would print with hundreds of
            // digits
            if y.abs() >= 1e9 || (*y != 0.0 && y.abs() < 1e-6) {
                format!("{y:.3e}")
            } else {
                <RangedCoordf64 as ValueFormatter<f64>>::format(y)
            }
        })
        .draw()
        .map_err(draw_err)?;
    // drawn coordinates: x within `x_clamp`, y within the axis range widened by its width
    let y_clamp = widened(y_range);
    let at = |x: f64, y: f64| (clamp_to(x, x_clamp), clamp_to(y, y_clamp));
    for (i, (label, pts)) in series.iter().enumerate() {
        let colour = colour(i);
        if pts.iter().any(|p| p.band.0 != p.band.1) {
            let band: Vec<(f64, f64)> = pts
                .iter()
                .map(|p| at(p.x, p.band.1))
                .chain(pts.iter().rev().map(|p| at(p.x, p.band.0)))
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    band,
                    colour.mix(0.2).filled(),
                )))
                .map_err(draw_err)?;
        }
        let line: Vec<(f64, f64)> = pts.iter().map(|p| at(p.x, p.y)).collect();
        chart
            .draw_series(LineSeries::new(line.clone(), colour.stroke_width(2)))
            .map_err(draw_err)?
            .label(label.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
        if line.len() <= 50 {
            chart
                .draw_series(line.into_iter().map(|c| Circle::new(c, 3, colour.filled())))
                .map_err(draw_err)?;
        }
    }
    let (x_lo, x_hi) = x_extent(series);
    let grey = BLACK.mix(0.6);
    for (y, label) in &spec.hlines {
        chart
            .draw_series(DashedLineSeries::new(
                vec![at(x_lo, *y), at(x_hi, *y)],
                6,
                4,
                grey.stroke_width(1),
            ))
            .map_err(draw_err)?;
        chart
            .draw_series(std::iter::once(Text::new(
                label.clone(),
                at(x_lo, *y),
                ("sans-serif", 13).into_font().color(&grey),
            )))
            .map_err(draw_err)?;
    }
    let (y_lo, y_hi) = y_range;
    for (x, label) in &spec.vlines {
        chart
            .draw_series(DashedLineSeries::new(
                vec![at(*x, y_lo), at(*x, y_hi)],
                6,
                4,
                grey.stroke_width(1),
            ))
            .map_err(draw_err)?;
        chart
            .draw_series(std::iter::once(Text::new(
                label.clone(),
                at(*x, y_hi),
                ("sans-serif", 13).into_font().color(&grey),
            )))
            .map_err(draw_err)?;
    }
    if spec.legend {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(draw_err)?;
    }
    Ok(())
}

/// Draws one panel of lines with bands on `area`.
pub(crate) fn line_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    series: &Series,
    spec: &PanelSpec,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (x_lo, x_hi) = x_extent(series);
    if !x_lo.is_finite() {
        return Err(ExperimentsError::Figure(format!(
            "plot: no points in panel `{}`",
            spec.title
        )));
    }
    // every range through `axis_range`: plotters' tick search does not terminate on an
    // infinite width, and a zero width divides by zero
    let y_range = axis_range(spec.y_range.0, spec.y_range.1);
    let (y_lo, y_hi) = y_range;
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(spec.title.as_str(), ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60);
    match &spec.log_x_ticks {
        Some(ticks) => {
            let a = (x_lo * 0.8).clamp(f64::MIN_POSITIVE, AXIS_LIMIT);
            let b = (x_hi * 1.25).clamp(f64::MIN_POSITIVE, AXIS_LIMIT);
            // a log axis needs b/a > 1 by a margin; points outside (x ≤ 0) are clamped to it
            let b = if b > a * 1.5 { b } else { a * 10.0 };
            let mut chart = builder
                .build_cartesian_2d(
                    (a..b).log_scale().with_key_points(ticks.clone()),
                    y_lo..y_hi,
                )
                .map_err(draw_err)?;
            // x clamped within a decade of the axis, above 0 (where the log is finite)
            let x_clamp = ((a / 10.0).max(f64::MIN_POSITIVE), b * 10.0);
            finish_panel(&mut chart, series, spec, (y_range, x_clamp))
        }
        None => {
            let (x_lo, x_hi) = axis_range(x_lo, x_hi);
            let pad = ((x_hi - x_lo) * 0.02).max(0.5);
            let x_range = axis_range(x_lo - pad, x_hi + pad);
            let mut chart = builder
                .build_cartesian_2d(x_range.0..x_range.1, y_lo..y_hi)
                .map_err(draw_err)?;
            finish_panel(&mut chart, series, spec, (y_range, widened(x_range)))
        }
    }
}

/// One series per curve of `curves` (label → points), each point drawn as `point` says (`None`:
/// left out of the line).
pub(crate) fn series_of<P>(
    curves: &BTreeMap<String, Vec<P>>,
    point: impl Fn(&P) -> Option<BandPoint>,
) -> Series {
    curves
        .iter()
        .map(|(label, pts)| (label.clone(), pts.iter().filter_map(&point).collect()))
        .collect()
}

/// The sorted distinct x values of a set of series (tick positions for log axes).
pub(crate) fn distinct_x(series: &Series) -> Vec<f64> {
    let mut xs: Vec<f64> = series.values().flatten().map(|p| p.x).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    xs
}

/// A figure drawn on any plotters backend.
pub(crate) trait Figure {
    /// Size in pixels (SVG user units and PNG pixels).
    fn size(&self) -> (u32, u32);
    /// Draws onto `root` (already white).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static;
}

/// Draws an SVG document of `size` pixels: a white page handed to `draw`.
///
/// # Errors
/// `draw`'s error, or a drawing-backend error.
pub(crate) fn svg_document(
    size: (u32, u32),
    draw: impl FnOnce(&SvgArea<'_>) -> Result<()>,
) -> Result<String> {
    ensure_fonts();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        draw(&root)?;
        root.present().map_err(draw_err)?;
    }
    Ok(svg)
}

/// Renders a figure as an SVG document.
pub(crate) fn render_svg<F: Figure>(fig: &F) -> Result<String> {
    svg_document(fig.size(), |root| fig.draw(root))
}

/// Renders a figure as PNG bytes (RGB, 8 bit).
pub(crate) fn render_png<F: Figure>(fig: &F) -> Result<Vec<u8>> {
    ensure_fonts();
    let (w, h) = fig.size();
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        fig.draw(&root)?;
        root.present().map_err(draw_err)?;
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let png = |stage| move |source| ExperimentsError::Png { stage, source };
        let mut writer = enc.write_header().map_err(png("PNG header"))?;
        writer.write_image_data(&rgb).map_err(png("PNG data"))?;
        writer.finish().map_err(png("PNG end"))?;
    }
    Ok(out)
}

/// Registers the embedded DejaVu Sans (crate `dejavu`) as plotters' `sans-serif`, `serif` and
/// `monospace` fonts, once. Plotters here renders text with `ab_glyph` and no system fonts, so any
/// code drawing text with plotters must call this first (the functions of this module do).
pub fn ensure_fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        for family in ["sans-serif", "serif", "monospace"] {
            for (style, bytes) in [
                (FontStyle::Normal, dejavu::sans::regular()),
                (FontStyle::Bold, dejavu::sans::bold()),
                (FontStyle::Oblique, dejavu::sans::oblique()),
                (FontStyle::Italic, dejavu::sans::oblique()),
            ] {
                // the embedded font is valid TrueType: a failure here is a packaging bug
                plotters::style::register_font(family, style, bytes)
                    .unwrap_or_else(|_| panic!("embedded DejaVu font rejected"));
            }
        }
    });
}

/// Figure size in pixels (SVG user units and PNG pixels).
pub const FIGURE_SIZE: (u32, u32) = (1100, 420);

/// Draws `s` at pixel (x, y), vertically centred, anchored by `h`, in black sans-serif (on any
/// backend: the report's figures are written as SVG and PNG).
pub(crate) fn text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: &str,
    (x, y): (i32, i32),
    size: u32,
    h: HPos,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let style = TextStyle::from(("sans-serif", size).into_font())
        .pos(Pos::new(h, VPos::Center))
        .color(&BLACK);
    area.draw(&Text::new(s.to_string(), (x, y), style))
        .map_err(draw_err)
}

/// Draws the rectangle with corners (x0, y0), (x1, y1) in pixels.
pub(crate) fn rect<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x0, y0): (i32, i32),
    (x1, y1): (i32, i32),
    style: ShapeStyle,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    area.draw(&Rectangle::new([(x0, y0), (x1, y1)], style))
        .map_err(draw_err)
}

/// Largest PNG written next to an SVG, in pixels (40 Mpx, a 120 MB RGB buffer): a report figure
/// that grows with d (the p-value heatmap of d = 1000 is 34 000 px square) is written as SVG
/// only above it.
pub const MAX_PNG_PIXELS: u64 = 40_000_000;

/// What [`write_figure_capped`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Written {
    /// The SVG.
    pub svg: PathBuf,
    /// The PNG, or why there is none (its size over [`MAX_PNG_PIXELS`]).
    pub png: std::result::Result<PathBuf, String>,
}

/// Writes `{stem}.svg` and, when `fig` has at most [`MAX_PNG_PIXELS`] pixels, `{stem}.png` into
/// `dir`, atomically (a stale `{stem}.png` of an earlier, smaller run is removed otherwise).
pub(crate) fn write_figure_capped<F: Figure>(fig: &F, dir: &Path, stem: &str) -> Result<Written> {
    let svg = dir.join(format!("{stem}.svg"));
    crate::atomic_write(&svg, render_svg(fig)?.as_bytes())?;
    let png_path = dir.join(format!("{stem}.png"));
    let (w, h) = fig.size();
    let png = if u64::from(w) * u64::from(h) <= MAX_PNG_PIXELS {
        crate::atomic_write(&png_path, &render_png(fig)?)?;
        Ok(png_path)
    } else {
        match std::fs::remove_file(&png_path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(ExperimentsError::io("removing", &png_path)(e)),
        }
        Err(format!(
            "no PNG: {w} × {h} px is over the {} Mpx limit (the SVG has it all)",
            MAX_PNG_PIXELS / 1_000_000
        ))
    };
    Ok(Written { svg, png })
}

/// Writes `{stem}.svg` and `{stem}.png` of `fig` into `dir`, atomically; returns both paths.
pub(crate) fn write_figure<F: Figure>(fig: &F, dir: &Path, stem: &str) -> Result<Vec<PathBuf>> {
    let svg_path = dir.join(format!("{stem}.svg"));
    crate::atomic_write(&svg_path, render_svg(fig)?.as_bytes())?;
    let png_path = dir.join(format!("{stem}.png"));
    crate::atomic_write(&png_path, &render_png(fig)?)?;
    Ok(vec![svg_path, png_path])
}

/// Writes `v` as pretty JSON to `path`, atomically; returns the path.
pub(crate) fn write_json(path: &Path, v: &Value) -> Result<PathBuf> {
    crate::atomic_write(path, serde_json::to_string_pretty(v)?.as_bytes())?;
    Ok(path.into())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ends no finite input may break: overflowing widths, infinities, NaN, zero widths,
    /// subnormals, reversed ends.
    fn adversarial() -> Vec<(f64, f64)> {
        let vals = [
            -f64::MAX,
            f64::MAX,
            f64::MAX * 1.1, // inf, as `hi * 1.1` gave it
            f64::NEG_INFINITY,
            f64::NAN,
            0.0,
            -0.0,
            5e-324,
            -5e-324,
            f64::MIN_POSITIVE,
            1e-300,
            1.0,
            1.0 + f64::EPSILON,
            -3.0,
            1e300,
            1e300 * (1.0 + 1e-15),
        ];
        vals.iter()
            .flat_map(|&a| vals.iter().map(move |&b| (a, b)))
            .collect()
    }

    #[test]
    fn axis_ranges_are_finite_ordered_and_wide_enough() {
        for (a, b) in adversarial() {
            let (lo, hi) = axis_range(a, b);
            assert!(lo.is_finite() && hi.is_finite(), "{a}, {b} → {lo}, {hi}");
            assert!(lo < hi, "{a}, {b} → {lo}, {hi}");
            let w = hi - lo;
            assert!(w.is_finite(), "{a}, {b} → width {w}");
            assert!(w >= lo.abs().max(hi.abs()) * 1e-9, "{a}, {b} → {lo}, {hi}");
            // the training panel's headroom and the clamping box stay finite too
            let (cl, ch) = widened((lo, hi + 0.1 * w));
            assert!(cl.is_finite() && ch.is_finite(), "{a}, {b}");
        }
        // ordinary ranges are left alone
        assert_eq!(axis_range(0.0, 1.05), (0.0, 1.05));
        assert_eq!(axis_range(7.0, 3.0), (3.0, 7.0));
    }

    /// plotters' tick search on the sanitized range ends, with a bounded number of ticks
    /// (on `(-f64::MAX, inf)` it never returned).
    #[test]
    fn plotters_ticks_terminate_on_every_sanitized_range() {
        for (a, b) in adversarial() {
            let (lo, hi) = axis_range(a, b);
            let ticks = RangedCoordf64::from(lo..hi).key_points(10);
            assert!(ticks.len() <= 11, "{a}, {b}: {} ticks", ticks.len());
            assert!(ticks.iter().all(|t| t.is_finite()), "{a}, {b}");
        }
    }
}
