//! Sample-complexity curves from sweep results: exact-recovery rate and mean SHD against n, one
//! line per method, with 95% bands (Wilson score interval for the rate; mean ± 1.96 standard
//! errors for the SHD), drawn with plotters as SVG and as PNG (embedded DejaVu font, no system fonts).
//!
//! Wilson interval: E. B. Wilson, "Probable inference, the law of succession, and statistical
//! inference", JASA 22 (1927), eq. for p̂ ± z·sqrt(p̂(1−p̂)/k + z²/4k²) / (1 + z²/k).
//!
//! ```
//! let (lo, hi) = adacred::plot::wilson(10, 10, 1.96);
//! assert!(lo > 0.69 && lo < 0.73 && (hi - 1.0).abs() < 1e-12);
//! ```
use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, bail};
use plotters::prelude::*;
use serde_json::Value;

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

/// Groups sweep result lines (as written by `adacred sweep`) into curves: method → points
/// sorted by n. The method is the result's `method` (`learner/test`); n is the cell's `n`.
///
/// # Errors
/// A line without `params.n`, `result.method`, `result.exact` or `result.shd` (line named).
pub fn sample_complexity(lines: &[Value]) -> Result<BTreeMap<String, Vec<CurvePoint>>> {
    // method → n → (exact flags, shds)
    let mut acc: BTreeMap<String, BTreeMap<u64, (usize, Vec<f64>)>> = BTreeMap::new();
    for (i, v) in lines.iter().enumerate() {
        let field = |name: &str, x: Option<&Value>| {
            x.cloned()
                .with_context(|| format!("results line {}: no `{name}`", i + 1))
        };
        let n = field("params.n", v.pointer("/params/n"))?
            .as_u64()
            .with_context(|| format!("results line {}: `params.n` is not an integer", i + 1))?;
        let method = field("result.method", v.pointer("/result/method"))?;
        let method = method.as_str().unwrap_or("?").to_string();
        let exact = field("result.exact", v.pointer("/result/exact"))?.as_bool() == Some(true);
        let shd = field("result.shd", v.pointer("/result/shd"))?
            .as_f64()
            .with_context(|| format!("results line {}: `result.shd` is not a number", i + 1))?;
        let e = acc.entry(method).or_default().entry(n).or_default();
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

type Curves = BTreeMap<String, Vec<CurvePoint>>;

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    curves: &Curves,
    title: &str,
    y_max: f64,
    value: fn(&CurvePoint) -> (f64, (f64, f64)),
    legend: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (n_lo, n_hi) = curves
        .values()
        .flatten()
        .fold((u64::MAX, 0), |(a, b), p| (a.min(p.n), b.max(p.n)));
    let (x_lo, x_hi) = ((n_lo as f64 * 0.8).max(1.0), n_hi as f64 * 1.25);
    // x ticks exactly at the swept sizes
    let mut ns: Vec<f64> = curves.values().flatten().map(|p| p.n as f64).collect();
    ns.sort_by(f64::total_cmp);
    ns.dedup();
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d((x_lo..x_hi).log_scale().with_key_points(ns), 0.0..y_max)
        .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    chart
        .configure_mesh()
        .x_desc("n (transitions, log scale)")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .draw()
        .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    for (i, (method, pts)) in curves.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        let band: Vec<(f64, f64)> = pts
            .iter()
            .map(|p| (p.n as f64, value(p).1.1))
            .chain(pts.iter().rev().map(|p| (p.n as f64, value(p).1.0)))
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(
                band,
                colour.mix(0.2).filled(),
            )))
            .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
        let line: Vec<(f64, f64)> = pts.iter().map(|p| (p.n as f64, value(p).0)).collect();
        chart
            .draw_series(LineSeries::new(line.clone(), colour.stroke_width(2)))
            .map_err(|e| anyhow::anyhow!("plot: {e}"))?
            .label(method.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
        chart
            .draw_series(line.into_iter().map(|c| Circle::new(c, 3, colour.filled())))
            .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    }
    if legend {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    }
    Ok(())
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

fn draw_figure<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    curves: &Curves,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    if curves.values().all(Vec::is_empty) {
        bail!("no results to plot");
    }
    ensure_fonts();
    root.fill(&WHITE)
        .map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    let (left, right) = root.split_horizontally(FIGURE_SIZE.0 / 2);
    panel(
        &left,
        curves,
        "exact recovery rate (Wilson 95%)",
        1.05,
        |p| (p.rate, p.rate_band),
        false,
    )?;
    let shd_max = curves
        .values()
        .flatten()
        .map(|p| p.shd_band.1)
        .fold(1.0_f64, f64::max);
    panel(
        &right,
        curves,
        "mean SHD (± 1.96 s.e.)",
        shd_max * 1.1,
        |p| (p.shd_mean, p.shd_band),
        true,
    )?;
    root.present().map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    Ok(())
}

/// Renders the two-panel sample-complexity figure (exact-recovery rate | mean SHD vs n) as SVG.
///
/// # Errors
/// No curves, or a plotters drawing error.
pub fn sample_complexity_svg(curves: &Curves) -> Result<String> {
    let mut svg = String::new();
    draw_figure(
        SVGBackend::with_string(&mut svg, FIGURE_SIZE).into_drawing_area(),
        curves,
    )?;
    Ok(svg)
}

/// Renders the same figure as PNG bytes (RGB, 8 bit), with the embedded font.
///
/// # Errors
/// No curves, a plotters drawing error, or a PNG encoding error.
pub fn sample_complexity_png(curves: &Curves) -> Result<Vec<u8>> {
    let (w, h) = FIGURE_SIZE;
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    draw_figure(
        BitMapBackend::with_buffer(&mut rgb, FIGURE_SIZE).into_drawing_area(),
        curves,
    )?;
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

/// Reads a results JSONL file, writes `sample_complexity.svg`, `sample_complexity.png` and
/// `sample_complexity.json`
/// (the curve points) into `dir`, atomically. Returns the curves.
///
/// # Errors
/// I/O, malformed lines, or drawing errors.
pub fn plot_results(results: &Path, dir: &Path) -> Result<Curves> {
    let lines: Vec<Value> = crate::sweep::read_results(results)?.into_values().collect();
    let curves = sample_complexity(&lines)?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let svg = sample_complexity_svg(&curves)?;
    crate::atomic_write(&dir.join("sample_complexity.svg"), svg.as_bytes())?;
    let png = sample_complexity_png(&curves)?;
    crate::atomic_write(&dir.join("sample_complexity.png"), &png)?;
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
    crate::atomic_write(
        &dir.join("sample_complexity.json"),
        serde_json::to_string_pretty(&table)?.as_bytes(),
    )?;
    Ok(curves)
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
}
