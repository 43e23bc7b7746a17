//! Figures from experiment outputs, drawn with plotters as SVG and as PNG (embedded DejaVu
//! font, no system fonts), chosen by input ([`plot`], `adacred plot`):
//!
//! | kind | input | figure | files |
//! |------|-------|--------|-------|
//! | [`PlotKind::SampleComplexity`] | sweep results JSONL | exact-recovery rate and mean SHD vs n, per method | `sample_complexity.{svg,png,json}` |
//! | [`PlotKind::Type1Power`] | sweep results JSONL with confusion counts | type-I error and power vs n, per method ([`mod@type1_power`]) | `type1_power.{svg,png,json}` |
//! | [`PlotKind::Training`] | `metrics.jsonl` of `adacred train` (or its run directory) | losses and keep rates vs step ([`mod@training`]) | `training.{svg,png}` |
//!
//! Bands are 95%: the Wilson score interval for rates, mean ± 1.96 standard errors for the SHD.
//! Curves are keyed by the result's `method`, plus every other grid parameter that varies in the
//! file (`fullci/fisher-z alpha=0.01`), except `n` (the x axis), `seed` (pooled) and `learner` /
//! `test` (named by the method).
//!
//! Wilson interval: E. B. Wilson, "Probable inference, the law of succession, and statistical
//! inference", JASA 22 (1927), eq. for p̂ ± z·sqrt(p̂(1−p̂)/k + z²/4k²) / (1 + z²/k).
//!
//! ```
//! let (lo, hi) = adacred_experiments::plot::wilson(10, 10, 1.96);
//! assert!(lo > 0.69 && lo < 0.73 && (hi - 1.0).abs() < 1e-12);
//! ```
pub mod training;
pub mod type1_power;

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use anyhow::{Context, Result, bail};
use plotters::coord::Shift;
use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use serde_json::Value;

pub use training::{TrainingCurves, training_curves};
pub use type1_power::{RatePoint, Type1Power, type1_power};

/// Bad plot input, naming the file and (where there is one) the line.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// The file could not be read.
    #[error("{}: {source}", file.display())]
    Io {
        /// The input file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// One line is malformed (not JSON, a missing or mistyped field).
    #[error("{} line {line}: {reason}", file.display())]
    BadLine {
        /// The input file.
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// The file as a whole does not fit the requested figure (empty, unknown format, …).
    #[error("{}: {reason}", file.display())]
    BadInput {
        /// The input file.
        file: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// One parsed line of a JSONL input: its 1-based line number and value.
pub type Line = (usize, Value);

/// Reads a JSONL file: every non-empty line must be JSON, except a torn last line (no
/// trailing newline and not valid JSON, as an interrupted sweep leaves it), which is skipped.
///
/// # Errors
/// [`PlotError::Io`], [`PlotError::BadLine`] naming the first bad line.
pub fn read_jsonl(path: &Path) -> Result<Vec<Line>, PlotError> {
    let text = std::fs::read_to_string(path).map_err(|source| PlotError::Io {
        file: path.into(),
        source,
    })?;
    let complete = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<Value>(line) {
            Ok(v) => out.push((i + 1, v)),
            Err(_) if i + 1 == lines.len() && !complete => {} // torn tail
            Err(e) => {
                return Err(PlotError::BadLine {
                    file: path.into(),
                    line: i + 1,
                    reason: format!("not valid JSON: {e}"),
                });
            }
        }
    }
    Ok(out)
}

/// A field of a line, or [`PlotError::BadLine`] naming it.
pub(crate) fn field<'a>(
    file: &Path,
    (line, v): &'a Line,
    pointer: &str,
) -> Result<&'a Value, PlotError> {
    v.pointer(pointer).ok_or_else(|| PlotError::BadLine {
        file: file.into(),
        line: *line,
        reason: format!("no `{}`", pointer.trim_start_matches('/').replace('/', ".")),
    })
}

/// A non-negative integer field.
pub(crate) fn field_u64(file: &Path, l: &Line, pointer: &str) -> Result<u64, PlotError> {
    field(file, l, pointer)?
        .as_u64()
        .ok_or_else(|| PlotError::BadLine {
            file: file.into(),
            line: l.0,
            reason: format!(
                "`{}` is not a non-negative integer",
                pointer.trim_start_matches('/').replace('/', ".")
            ),
        })
}

/// The curve label of a sweep line: `result.method`, plus `key=value` for every parameter
/// that takes more than one value in `lines` (except `n`, `seed`, and `learner` / `test`,
/// which the method already names).
pub(crate) fn curve_labels(file: &Path, lines: &[Line]) -> Result<Vec<String>, PlotError> {
    let mut values: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (_, v) in lines {
        if let Some(Value::Object(p)) = v.get("params") {
            for (k, x) in p {
                values.entry(k.clone()).or_default().insert(x.to_string());
            }
        }
    }
    // a key absent from some lines also varies
    for (_, v) in lines {
        for (k, set) in values.iter_mut() {
            if v.pointer(&format!("/params/{k}")).is_none() {
                set.insert("(default)".into());
            }
        }
    }
    let varying: Vec<&String> = values
        .iter()
        .filter(|(k, set)| set.len() > 1 && !["n", "seed", "learner", "test"].contains(&k.as_str()))
        .map(|(k, _)| k)
        .collect();
    lines
        .iter()
        .map(|l| {
            let method =
                field(file, l, "/result/method")?
                    .as_str()
                    .ok_or_else(|| PlotError::BadLine {
                        file: file.into(),
                        line: l.0,
                        reason: "`result.method` is not a string".into(),
                    })?;
            let mut label = method.to_string();
            for k in &varying {
                let x = match l.1.pointer(&format!("/params/{k}")) {
                    Some(Value::String(s)) => s.clone(),
                    Some(x) => x.to_string(),
                    None => "(default)".into(),
                };
                label.push_str(&format!(" {k}={x}"));
            }
            Ok(label)
        })
        .collect()
}

/// One point of a curve: all cells of one method at one n.
#[derive(Debug, Clone, PartialEq)]
pub struct CurvePoint {
    /// Transitions.
    pub n: u64,
    /// Cells (seeds) at this point.
    pub trials: usize,
    /// Cells with exactly recovered masks.
    pub exact: usize,
    /// Exact-recovery rate.
    pub rate: f64,
    /// Wilson 95% band of the rate.
    pub rate_band: (f64, f64),
    /// Mean SHD.
    pub shd_mean: f64,
    /// Mean SHD ± 1.96 standard errors (clamped at 0).
    pub shd_band: (f64, f64),
}

/// Wilson score interval for `successes` out of `trials` at normal quantile `z`.
/// `trials` = 0 gives the uninformative (0, 1).
pub fn wilson(successes: usize, trials: usize, z: f64) -> (f64, f64) {
    if trials == 0 {
        return (0.0, 1.0);
    }
    let k = trials as f64;
    let p = successes as f64 / k;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * k)) / (1.0 + z2 / k);
    let half = z * (p * (1.0 - p) / k + z2 / (4.0 * k * k)).sqrt() / (1.0 + z2 / k);
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Groups sweep result lines (as written by `adacred sweep`) into curves: label → points
/// sorted by n. The label is the result's `method` (`learner/test`) plus the other varying
/// parameters (module docs); n is the cell's `n`. Lines are numbered 1, 2, … in errors.
///
/// # Errors
/// [`PlotError::BadLine`] for a line without `params.n`, `result.method`, `result.exact` or
/// `result.shd`.
pub fn sample_complexity(lines: &[Value]) -> Result<BTreeMap<String, Vec<CurvePoint>>> {
    let numbered: Vec<Line> = lines
        .iter()
        .cloned()
        .enumerate()
        .map(|(i, v)| (i + 1, v))
        .collect();
    Ok(sample_complexity_lines(Path::new("results"), &numbered)?)
}

/// As [`sample_complexity`], on numbered lines of `file` (errors name the file and line).
///
/// # Errors
/// As [`sample_complexity`].
pub fn sample_complexity_lines(file: &Path, lines: &[Line]) -> Result<Curves, PlotError> {
    // label → n → (exact flags, shds)
    let mut acc: BTreeMap<String, BTreeMap<u64, (usize, Vec<f64>)>> = BTreeMap::new();
    let labels = curve_labels(file, lines)?;
    for (l, label) in lines.iter().zip(labels) {
        let n = field_u64(file, l, "/params/n")?;
        let exact =
            field(file, l, "/result/exact")?
                .as_bool()
                .ok_or_else(|| PlotError::BadLine {
                    file: file.into(),
                    line: l.0,
                    reason: "`result.exact` is not a boolean".into(),
                })?;
        let shd = field(file, l, "/result/shd")?
            .as_f64()
            .ok_or_else(|| PlotError::BadLine {
                file: file.into(),
                line: l.0,
                reason: "`result.shd` is not a number".into(),
            })?;
        let e = acc.entry(label).or_default().entry(n).or_default();
        e.0 += usize::from(exact);
        e.1.push(shd);
    }
    Ok(acc
        .into_iter()
        .map(|(m, by_n)| {
            let pts = by_n
                .into_iter()
                .map(|(n, (exact, shds))| {
                    let k = shds.len();
                    let mean = shds.iter().sum::<f64>() / k as f64;
                    let var = if k > 1 {
                        shds.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / (k - 1) as f64
                    } else {
                        0.0
                    };
                    let se = (var / k as f64).sqrt();
                    CurvePoint {
                        n,
                        trials: k,
                        exact,
                        rate: exact as f64 / k as f64,
                        rate_band: wilson(exact, k, 1.96),
                        shd_mean: mean,
                        shd_band: ((mean - 1.96 * se).max(0.0), mean + 1.96 * se),
                    }
                })
                .collect();
            (m, pts)
        })
        .collect())
}

/// Sample-complexity curves: label → points sorted by n.
pub type Curves = BTreeMap<String, Vec<CurvePoint>>;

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

fn draw_err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow::anyhow!("plot: {e}")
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
            if x.abs() >= 100.0 {
                format!("{x:.0}")
            } else {
                format!("{x}")
            }
        })
        .draw()
        .map_err(draw_err)?;
    for (i, (label, pts)) in series.iter().enumerate() {
        let colour = colour(i);
        if pts.iter().any(|p| p.band.0 != p.band.1) {
            let band: Vec<(f64, f64)> = pts
                .iter()
                .map(|p| (p.x, p.band.1))
                .chain(pts.iter().rev().map(|p| (p.x, p.band.0)))
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    band,
                    colour.mix(0.2).filled(),
                )))
                .map_err(draw_err)?;
        }
        let line: Vec<(f64, f64)> = pts.iter().map(|p| (p.x, p.y)).collect();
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
                vec![(x_lo, *y), (x_hi, *y)],
                6,
                4,
                grey.stroke_width(1),
            ))
            .map_err(draw_err)?;
        chart
            .draw_series(std::iter::once(Text::new(
                label.clone(),
                (x_lo, *y),
                ("sans-serif", 13).into_font().color(&grey),
            )))
            .map_err(draw_err)?;
    }
    let (y_lo, y_hi) = spec.y_range;
    for (x, label) in &spec.vlines {
        chart
            .draw_series(DashedLineSeries::new(
                vec![(*x, y_lo), (*x, y_hi)],
                6,
                4,
                grey.stroke_width(1),
            ))
            .map_err(draw_err)?;
        chart
            .draw_series(std::iter::once(Text::new(
                label.clone(),
                (*x, y_hi),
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
        bail!("plot: no points in panel `{}`", spec.title);
    }
    let (y_lo, y_hi) = spec.y_range;
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(spec.title.as_str(), ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60);
    match &spec.log_x_ticks {
        Some(ticks) => {
            let (a, b) = ((x_lo * 0.8).max(f64::MIN_POSITIVE), x_hi * 1.25);
            let mut chart = builder
                .build_cartesian_2d(
                    (a..b).log_scale().with_key_points(ticks.clone()),
                    y_lo..y_hi,
                )
                .map_err(draw_err)?;
            finish_panel(&mut chart, series, spec)
        }
        None => {
            let pad = ((x_hi - x_lo) * 0.02).max(0.5);
            let mut chart = builder
                .build_cartesian_2d((x_lo - pad)..(x_hi + pad), y_lo..y_hi)
                .map_err(draw_err)?;
            finish_panel(&mut chart, series, spec)
        }
    }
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

/// Renders a figure as an SVG document.
pub(crate) fn render_svg<F: Figure>(fig: &F) -> Result<String> {
    ensure_fonts();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, fig.size()).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        fig.draw(&root)?;
        root.present().map_err(draw_err)?;
    }
    Ok(svg)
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
        let mut writer = enc.write_header().context("PNG header")?;
        writer.write_image_data(&rgb).context("PNG data")?;
        writer.finish().context("PNG end")?;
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

struct SampleComplexityFigure<'a>(&'a Curves);

impl Figure for SampleComplexityFigure<'_> {
    fn size(&self) -> (u32, u32) {
        FIGURE_SIZE
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let curves = self.0;
        if curves.values().all(Vec::is_empty) {
            bail!("no results to plot");
        }
        let to_series = |value: fn(&CurvePoint) -> (f64, (f64, f64))| -> Series {
            curves
                .iter()
                .map(|(m, pts)| {
                    let v = pts
                        .iter()
                        .map(|p| {
                            let (y, band) = value(p);
                            BandPoint {
                                x: p.n as f64,
                                y,
                                band,
                            }
                        })
                        .collect();
                    (m.clone(), v)
                })
                .collect()
        };
        let rate = to_series(|p| (p.rate, p.rate_band));
        let shd = to_series(|p| (p.shd_mean, p.shd_band));
        let ticks = distinct_x(&rate);
        let shd_max = curves
            .values()
            .flatten()
            .map(|p| p.shd_band.1)
            .fold(1.0_f64, f64::max);
        let (left, right) = root.split_horizontally(FIGURE_SIZE.0 / 2);
        let spec = |title: &str, y_desc: &str, y_max: f64, legend: bool| PanelSpec {
            title: title.into(),
            x_desc: "n (transitions, log scale)".into(),
            y_desc: y_desc.into(),
            log_x_ticks: Some(ticks.clone()),
            y_range: (0.0, y_max),
            legend,
            hlines: vec![],
            vlines: vec![],
        };
        line_panel(
            &left,
            &rate,
            &spec("exact recovery rate (Wilson 95%)", "rate", 1.05, false),
        )?;
        line_panel(
            &right,
            &shd,
            &spec("mean SHD (± 1.96 s.e.)", "SHD", shd_max * 1.1, true),
        )
    }
}

/// Renders the two-panel sample-complexity figure (exact-recovery rate | mean SHD vs n) as SVG.
///
/// # Errors
/// No curves, or a plotters drawing error.
pub fn sample_complexity_svg(curves: &Curves) -> Result<String> {
    render_svg(&SampleComplexityFigure(curves))
}

/// Renders the same figure as PNG bytes (RGB, 8 bit), with the embedded font.
///
/// # Errors
/// No curves, a plotters drawing error, or a PNG encoding error.
pub fn sample_complexity_png(curves: &Curves) -> Result<Vec<u8>> {
    render_png(&SampleComplexityFigure(curves))
}

fn write_figure<F: Figure>(fig: &F, dir: &Path, stem: &str) -> Result<Vec<PathBuf>> {
    let svg_path = dir.join(format!("{stem}.svg"));
    crate::atomic_write(&svg_path, render_svg(fig)?.as_bytes())?;
    let png_path = dir.join(format!("{stem}.png"));
    crate::atomic_write(&png_path, &render_png(fig)?)?;
    Ok(vec![svg_path, png_path])
}

fn sample_complexity_table(curves: &Curves) -> Value {
    let table: BTreeMap<&String, Vec<Value>> = curves
        .iter()
        .map(|(m, pts)| {
            let rows = pts
                .iter()
                .map(|p| {
                    serde_json::json!({"n": p.n, "trials": p.trials, "exact": p.exact,
                        "rate": p.rate, "rate_band": [p.rate_band.0, p.rate_band.1],
                        "shd_mean": p.shd_mean, "shd_band": [p.shd_band.0, p.shd_band.1]})
                })
                .collect();
            (m, rows)
        })
        .collect();
    serde_json::json!(table)
}

fn write_json(path: &Path, v: &Value) -> Result<PathBuf> {
    crate::atomic_write(path, serde_json::to_string_pretty(v)?.as_bytes())?;
    Ok(path.into())
}

/// Reads a results JSONL file, writes `sample_complexity.svg`, `sample_complexity.png` and
/// `sample_complexity.json`
/// (the curve points) into `dir`, atomically. Returns the curves.
///
/// # Errors
/// I/O, malformed lines ([`PlotError`], naming file and line), or drawing errors.
pub fn plot_results(results: &Path, dir: &Path) -> Result<Curves> {
    let lines = read_jsonl(results)?;
    let curves = sample_complexity_lines(results, &lines)?;
    if curves.is_empty() {
        return Err(PlotError::BadInput {
            file: results.into(),
            reason: "no results to plot".into(),
        }
        .into());
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    write_figure(&SampleComplexityFigure(&curves), dir, "sample_complexity")?;
    write_json(
        &dir.join("sample_complexity.json"),
        &sample_complexity_table(&curves),
    )?;
    Ok(curves)
}

/// Which figure `adacred plot` draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum PlotKind {
    /// Exact-recovery rate and SHD vs n (sweep results).
    SampleComplexity,
    /// Type-I error and power vs n (sweep results with confusion counts).
    Type1Power,
    /// Losses and keep rates vs step (a training metrics log).
    Training,
    /// By input: a metrics log (or a run directory holding `metrics.jsonl`) gives `training`;
    /// sweep results give `sample-complexity`, and `type1-power` too when every line carries
    /// the confusion counts.
    Auto,
}

impl PlotKind {
    /// The CLI name.
    pub const fn name(self) -> &'static str {
        match self {
            PlotKind::SampleComplexity => "sample-complexity",
            PlotKind::Type1Power => "type1-power",
            PlotKind::Training => "training",
            PlotKind::Auto => "auto",
        }
    }
}

impl fmt::Display for PlotKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for PlotKind {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        [
            PlotKind::SampleComplexity,
            PlotKind::Type1Power,
            PlotKind::Training,
            PlotKind::Auto,
        ]
        .into_iter()
        .find(|k| k.name() == s)
        .ok_or_else(|| {
            format!(
                "unknown plot kind `{s}`: allowed sample-complexity, type1-power, training, auto"
            )
        })
    }
}

/// What [`plot`] drew.
#[derive(Debug, Clone)]
pub struct PlotReport {
    /// The input file actually read (`metrics.jsonl` inside a run directory).
    pub input: PathBuf,
    /// The figures drawn, in order.
    pub kinds: Vec<PlotKind>,
    /// Every file written.
    pub files: Vec<PathBuf>,
    /// Sample-complexity curves, if drawn.
    pub sample_complexity: Option<Curves>,
    /// Type-I / power curves, if drawn.
    pub type1_power: Option<Type1Power>,
    /// Training curves, if drawn.
    pub training: Option<TrainingCurves>,
    /// Why an auto-selected figure was skipped, and similar.
    pub notes: Vec<String>,
}

fn is_training_line(v: &Value) -> bool {
    v.get("step").is_some() && v.get("loss").is_some()
}

fn is_sweep_line(v: &Value) -> bool {
    v.get("params").is_some() && v.get("result").is_some()
}

/// Draws the figure(s) of `kind` from `input` into `dir` (created if missing), atomically.
///
/// `input` is a sweep results JSONL file (`adacred sweep`), a training metrics log
/// (`metrics.jsonl` of `adacred train`), or a run directory holding one.
///
/// # Errors
/// [`PlotError`] naming the file (and line) for unreadable, empty, malformed or mismatched
/// input (e.g. `training` asked of a sweep file); drawing or I/O errors otherwise.
pub fn plot(input: &Path, dir: &Path, kind: PlotKind) -> Result<PlotReport> {
    let file = if input.is_dir() {
        let f = input.join("metrics.jsonl");
        if !f.exists() {
            return Err(PlotError::BadInput {
                file: input.into(),
                reason: "a directory, but without a metrics.jsonl (not a run directory)".into(),
            }
            .into());
        }
        f
    } else {
        input.to_path_buf()
    };
    let lines = read_jsonl(&file)?;
    let Some(first) = lines.first() else {
        return Err(PlotError::BadInput {
            file,
            reason: "no records".into(),
        }
        .into());
    };
    let looks_training = is_training_line(&first.1);
    let looks_sweep = is_sweep_line(&first.1);
    if !looks_training && !looks_sweep {
        return Err(PlotError::BadLine {
            file,
            line: first.0,
            reason: "neither a sweep result (`params`, `result`) nor a training metrics record \
                     (`step`, `loss`)"
                .into(),
        }
        .into());
    }
    let mut notes = Vec::new();
    let kinds = match kind {
        PlotKind::Auto if looks_training => vec![PlotKind::Training],
        PlotKind::Auto => {
            let counts = lines.iter().all(|(_, v)| type1_power::has_counts(v));
            if !counts {
                notes.push(
                    "type1-power skipped: some lines lack the confusion counts result.tp/fp/fn/tn \
                     (results from before they were recorded; re-run the sweep)"
                        .into(),
                );
            }
            let mut k = vec![PlotKind::SampleComplexity];
            if counts {
                k.push(PlotKind::Type1Power);
            }
            k
        }
        k => {
            let wants_training = k == PlotKind::Training;
            if wants_training != looks_training {
                return Err(PlotError::BadInput {
                    file,
                    reason: format!(
                        "`--kind {k}` needs {}, but line {} is {}",
                        if wants_training {
                            "a training metrics log"
                        } else {
                            "sweep results"
                        },
                        first.0,
                        if looks_training {
                            "a training metrics record"
                        } else {
                            "a sweep result"
                        }
                    ),
                }
                .into());
            }
            vec![k]
        }
    };
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut report = PlotReport {
        input: file.clone(),
        kinds: kinds.clone(),
        files: Vec::new(),
        sample_complexity: None,
        type1_power: None,
        training: None,
        notes,
    };
    for k in kinds {
        match k {
            PlotKind::SampleComplexity => {
                let curves = sample_complexity_lines(&file, &lines)?;
                report.files.extend(write_figure(
                    &SampleComplexityFigure(&curves),
                    dir,
                    "sample_complexity",
                )?);
                report.files.push(write_json(
                    &dir.join("sample_complexity.json"),
                    &sample_complexity_table(&curves),
                )?);
                report.sample_complexity = Some(curves);
            }
            PlotKind::Type1Power => {
                let t = type1_power::type1_power_lines(&file, &lines)?;
                report
                    .files
                    .extend(write_figure(&type1_power::Figure(&t), dir, "type1_power")?);
                report
                    .files
                    .push(write_json(&dir.join("type1_power.json"), &t.to_json())?);
                report.type1_power = Some(t);
            }
            PlotKind::Training => {
                let t = training::training_lines(&file, &lines)?;
                report
                    .files
                    .extend(write_figure(&training::Figure(&t), dir, "training")?);
                report.training = Some(t);
            }
            PlotKind::Auto => {} // resolved into concrete kinds above
        }
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn wilson_contains_the_estimate_and_shrinks_with_trials() {
        for (s, k) in [(0, 5), (3, 7), (7, 7), (50, 100)] {
            let (lo, hi) = wilson(s, k, 1.96);
            let p = s as f64 / k as f64;
            assert!(lo <= p && p <= hi && 0.0 <= lo && hi <= 1.0);
        }
        let w = |k| {
            let (a, b) = wilson(k / 2, k, 1.96);
            b - a
        };
        assert!(w(1000) < w(100) && w(100) < w(10));
    }

    #[test]
    fn curves_group_by_method_and_n() {
        let line = |n: u64, m: &str, exact: bool, shd: u64| json!({"params": {"n": n}, "result": {"method": m, "exact": exact, "shd": shd}});
        let lines = vec![
            line(2000, "a", false, 4),
            line(2000, "a", true, 0),
            line(500, "a", false, 6),
            line(2000, "b", true, 0),
        ];
        let c = sample_complexity(&lines).unwrap();
        assert_eq!(c.len(), 2);
        let a = &c["a"];
        assert_eq!(a.iter().map(|p| p.n).collect::<Vec<_>>(), vec![500, 2000]);
        assert_eq!((a[1].trials, a[1].exact, a[1].shd_mean), (2, 1, 2.0));
        let svg = sample_complexity_svg(&c).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("exact recovery"));
        let png = sample_complexity_png(&c).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert!(sample_complexity(&[json!({"params": {}})]).is_err());
    }

    #[test]
    fn varying_parameters_split_the_curves() {
        let line = |alpha: f64, seed: u64| {
            json!({"params": {"n": 100, "alpha": alpha, "seed": seed},
            "result": {"method": "fullci/fisher-z", "exact": true, "shd": 0}})
        };
        let c = sample_complexity(&[line(0.01, 0), line(0.05, 0), line(0.05, 1)]).unwrap();
        let keys: Vec<&String> = c.keys().collect();
        assert_eq!(
            keys,
            ["fullci/fisher-z alpha=0.01", "fullci/fisher-z alpha=0.05"]
        );
        assert_eq!(c["fullci/fisher-z alpha=0.05"][0].trials, 2); // seeds pooled
    }

    /// A sweep file as `adacred sweep` writes it: two methods, two sizes, three seeds, with
    /// confusion counts over 23 candidate edges (d = 3, m = 2) of which 7 are true.
    fn sweep_file(dir: &Path, counts: bool) -> PathBuf {
        let mut text = String::new();
        let mut index = 0;
        for method in ["fullci/fisher-z", "lasso/bic"] {
            for n in [500u64, 5000] {
                for seed in 0..3u64 {
                    let found = if n == 500 { 4 + seed } else { 7 };
                    let fp = u64::from(method == "lasso/bic" && seed == 0);
                    let mut result = json!({"method": method, "exact": found == 7 && fp == 0,
                        "shd": 7 - found + fp});
                    if counts {
                        result["tp"] = found.into();
                        result["fp"] = fp.into();
                        result["fn"] = (7 - found).into();
                        result["tn"] = (16 - fp).into();
                    }
                    let learner = method.split('/').next().unwrap();
                    let line = json!({"index": index, "key": format!("k{index}"),
                        "params": {"n": n, "learner": learner, "seed": seed}, "result": result});
                    text.push_str(&serde_json::to_string(&line).unwrap());
                    text.push('\n');
                    index += 1;
                }
            }
        }
        let p = dir.join("results.jsonl");
        std::fs::write(&p, text).unwrap();
        p
    }

    fn metrics_file(dir: &Path) -> PathBuf {
        let mut text = String::new();
        for step in (10..=200).step_by(10) {
            let stage2 = step > 100;
            let keep = if stage2 {
                0.75 + 25.0 / step as f64
            } else {
                1.0
            };
            let r = adacred_model::MetricsRecord {
                step,
                stage: if stage2 { 2 } else { 1 },
                loss: 2.0 / step as f64 + if stage2 { 0.1 } else { 0.0 },
                action_loss: 2.0 / step as f64,
                eff_loss: if stage2 { 0.1 } else { 0.0 },
                spatial_keep: keep,
                temporal_keep: keep,
                lr: 1e-3,
                grad_norm: 1.0,
                elapsed_s: step as f64 * 0.01,
            };
            text.push_str(&serde_json::to_string(&r).unwrap());
            text.push('\n');
        }
        let p = dir.join("metrics.jsonl");
        std::fs::write(&p, text).unwrap();
        p
    }

    /// The written SVG is a complete document with the labels, the PNG decodes at the figure
    /// size.
    fn check_files(dir: &Path, stem: &str, labels: &[&str]) {
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{stem}"
        );
        for l in labels {
            assert!(svg.contains(l), "{stem}.svg lacks {l:?}");
        }
        let png = std::fs::read(dir.join(format!("{stem}.png"))).unwrap();
        let decoder = png::Decoder::new(std::io::Cursor::new(png));
        let reader = decoder.read_info().unwrap();
        assert_eq!((reader.info().width, reader.info().height), FIGURE_SIZE);
    }

    #[test]
    fn auto_on_sweep_results_draws_sample_complexity_and_type1_power() {
        let dir = tempfile::tempdir().unwrap();
        let input = sweep_file(dir.path(), true);
        let out = dir.path().join("figs");
        let r = plot(&input, &out, PlotKind::Auto).unwrap();
        assert_eq!(r.kinds, [PlotKind::SampleComplexity, PlotKind::Type1Power]);
        assert_eq!(r.files.len(), 6);
        check_files(
            &out,
            "sample_complexity",
            &["exact recovery rate", "lasso/bic"],
        );
        check_files(
            &out,
            "type1_power",
            &[
                "type-I error",
                "power",
                "fullci/fisher-z",
                "lasso/bic",
                "α = 0.05",
            ],
        );
        let t = r.type1_power.unwrap();
        // n = 500, Fisher-z: found 4 + 5 + 6 of 3 × 7 true edges, no false edge among 3 × 16
        let (a, b) = (
            &t.type1["fullci/fisher-z"][0],
            &t.power["fullci/fisher-z"][0],
        );
        assert_eq!(
            (a.successes, a.trials, b.successes, b.trials),
            (0, 48, 15, 21)
        );
        assert!(a.band.0 == 0.0 && a.band.1 > 0.0 && a.band.1 < 0.1);
        // the Lasso's one false edge per size
        assert_eq!(t.type1["lasso/bic"][1].successes, 1);
        let json: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("type1_power.json")).unwrap())
                .unwrap();
        assert_eq!(json["power"]["fullci/fisher-z"][1]["rate"], json!(1.0));
        // without the counts, auto draws sample complexity only and says why
        let old = tempfile::tempdir().unwrap();
        let input = sweep_file(old.path(), false);
        let r = plot(&input, &old.path().join("f"), PlotKind::Auto).unwrap();
        assert_eq!(r.kinds, [PlotKind::SampleComplexity]);
        assert!(r.notes[0].contains("type1-power skipped"));
        // asking for it explicitly is an error naming the file, line and field
        let e = plot(&input, &old.path().join("f"), PlotKind::Type1Power).unwrap_err();
        let pe = e.downcast_ref::<PlotError>().unwrap();
        assert!(matches!(pe, PlotError::BadLine { line: 1, .. }), "{pe}");
        assert!(
            pe.to_string()
                .contains("results.jsonl line 1: no `result.tp`"),
            "{pe}"
        );
    }

    #[test]
    fn training_curves_from_a_log_or_its_run_directory() {
        let dir = tempfile::tempdir().unwrap();
        metrics_file(dir.path());
        let out = dir.path().join("figs");
        // the run directory is enough
        let r = plot(dir.path(), &out, PlotKind::Auto).unwrap();
        assert_eq!(r.kinds, [PlotKind::Training]);
        check_files(
            &out,
            "training",
            &[
                "training loss",
                "action loss",
                "L_eff",
                "spatial keep",
                "stage 2",
            ],
        );
        let c = r.training.unwrap();
        assert_eq!((c.steps.len(), c.stage2_start), (20, Some(110)));
        // a sweep kind asked of a metrics log is refused, naming the file
        let e = plot(dir.path(), &out, PlotKind::SampleComplexity).unwrap_err();
        let msg = e.downcast_ref::<PlotError>().unwrap().to_string();
        assert!(
            msg.contains("metrics.jsonl") && msg.contains("sweep results"),
            "{msg}"
        );
    }

    #[test]
    fn bad_input_is_a_typed_error_naming_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("figs");
        let write = |name: &str, text: &str| {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let good = r#"{"step":1,"stage":1,"loss":1.0,"action_loss":1.0,"eff_loss":0.0,"spatial_keep":1.0,"temporal_keep":1.0,"lr":0.001,"grad_norm":1.0,"elapsed_s":0.1}"#;
        let cases = [
            // not JSON in the middle
            (
                write("a.jsonl", &format!("{good}\nnot json\n{good}\n")),
                "a.jsonl line 2",
            ),
            // steps out of order
            (
                write(
                    "b.jsonl",
                    &format!("{good}\n{}\n", good.replace("\"step\":1", "\"step\":0")),
                ),
                "b.jsonl line 2",
            ),
            // a record with a field missing
            (
                write(
                    "c.jsonl",
                    &format!("{good}\n{}\n", good.replace(",\"lr\":0.001", "")),
                ),
                "c.jsonl line 2",
            ),
            // neither format
            (write("d.jsonl", "{\"x\": 1}\n"), "d.jsonl line 1"),
            // empty
            (write("e.jsonl", "\n"), "e.jsonl: no records"),
        ];
        for (path, needle) in cases {
            let e = plot(&path, &out, PlotKind::Auto).unwrap_err();
            let pe = e
                .downcast_ref::<PlotError>()
                .unwrap_or_else(|| panic!("untyped error {e:#}"));
            assert!(pe.to_string().contains(needle), "{pe} lacks {needle:?}");
        }
        // a missing file and a directory without a log
        let e = plot(&dir.path().join("none.jsonl"), &out, PlotKind::Auto).unwrap_err();
        assert!(matches!(
            e.downcast_ref::<PlotError>(),
            Some(PlotError::Io { .. })
        ));
        let empty = tempfile::tempdir().unwrap();
        let e = plot(empty.path(), &out, PlotKind::Auto).unwrap_err();
        assert!(e.to_string().contains("without a metrics.jsonl"), "{e}");
        // a torn last line (interrupted sweep) is skipped, not an error
        let torn = write("t.jsonl", &format!("{good}\n{{\"step\":2,\"sta"));
        assert_eq!(read_jsonl(&torn).unwrap().len(), 1);
        assert_eq!("type1-power".parse::<PlotKind>(), Ok(PlotKind::Type1Power));
        assert!(
            "heatmap"
                .parse::<PlotKind>()
                .unwrap_err()
                .contains("allowed")
        );
    }
}
