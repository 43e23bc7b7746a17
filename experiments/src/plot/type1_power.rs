//! Type-I error and power curves from sweep results: per curve label (method and the other
//! varying grid parameters) and per n, the edges of all cells (seeds) pooled —
//! type-I error = false edges / true non-edges = Σfp / Σ(fp + tn), power = found true edges /
//! true edges = Σtp / Σ(tp + fn), each with its 95% Wilson band ([`super::wilson`]).
//!
//! The band treats the pooled candidate edges as independent Bernoulli trials. Edges of one
//! cell share a dataset, so the band is a lower bound on the uncertainty across datasets; the
//! `cells` count of each point says how many datasets were pooled.
//!
//! With FullCI and a family-wise correction (Holm, the default) the per-edge type-I error is
//! far below the level α, which bounds the probability of *any* false edge in a cell; the
//! figure draws α as a reference line when every line has the same `alpha`.
//!
//! ```
//! use serde_json::json;
//! let line = |n: u64, fp: u64, tp: u64| json!({"params": {"n": n},
//!     "result": {"method": "fullci/fisher-z", "tp": tp, "fp": fp, "fn": 4 - tp, "tn": 10 - fp}});
//! let t = adacred_experiments::plot::type1_power(&[line(100, 1, 2), line(100, 0, 4), line(1000, 0, 4)]).unwrap();
//! let p = &t.type1["fullci/fisher-z"];
//! assert_eq!((p[0].successes, p[0].trials), (1, 20)); // 1 false edge among 2 × 10 non-edges
//! assert_eq!(t.power["fullci/fisher-z"][1].rate, 1.0);
//! ```
use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use serde_json::{Value, json};

use super::{
    BandPoint, Line, PanelSpec, PlotError, Series, curve_labels, distinct_x, field_u64, line_panel,
    wilson,
};

/// One point of a rate curve: all cells of one label at one n, edges pooled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RatePoint {
    /// Transitions.
    pub n: u64,
    /// Cells (datasets) pooled.
    pub cells: usize,
    /// Events counted (false edges for type-I, found true edges for power).
    pub successes: u64,
    /// Opportunities (true non-edges for type-I, true edges for power).
    pub trials: u64,
    /// successes / trials (0 when there are no trials).
    pub rate: f64,
    /// Wilson 95% band.
    pub band: (f64, f64),
}

/// Type-I error and power curves: label → points sorted by n.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Type1Power {
    /// Rate of false edges among true non-edges.
    pub type1: BTreeMap<String, Vec<RatePoint>>,
    /// Rate of found edges among true edges.
    pub power: BTreeMap<String, Vec<RatePoint>>,
    /// The common `alpha` of every line (`None` if lines differ; absent = the cell default 0.05).
    pub alpha: Option<f64>,
}

impl Type1Power {
    /// The curves as JSON: `{"type1": {label: [point…]}, "power": {…}, "alpha": α|null}`.
    pub fn to_json(&self) -> Value {
        let side = |m: &BTreeMap<String, Vec<RatePoint>>| -> Value {
            m.iter()
                .map(|(k, pts)| {
                    let rows: Vec<Value> = pts
                        .iter()
                        .map(|p| {
                            json!({"n": p.n, "cells": p.cells, "successes": p.successes,
                                "trials": p.trials, "rate": p.rate, "band": [p.band.0, p.band.1]})
                        })
                        .collect();
                    (k.clone(), Value::Array(rows))
                })
                .collect::<serde_json::Map<_, _>>()
                .into()
        };
        json!({"type1": side(&self.type1), "power": side(&self.power), "alpha": self.alpha})
    }
}

/// Whether a sweep line carries the confusion counts `result.tp`, `fp`, `fn`, `tn`.
pub fn has_counts(v: &Value) -> bool {
    ["tp", "fp", "fn", "tn"].iter().all(|k| {
        v.pointer(&format!("/result/{k}"))
            .is_some_and(Value::is_u64)
    })
}

/// Type-I / power curves from sweep result lines (numbered 1, 2, … in errors).
///
/// # Errors
/// [`PlotError::BadLine`] for a line without `params.n`, `result.method` or one of the counts
/// `result.tp`, `result.fp`, `result.fn`, `result.tn`.
pub fn type1_power(lines: &[Value]) -> Result<Type1Power> {
    let numbered: Vec<Line> = lines
        .iter()
        .cloned()
        .enumerate()
        .map(|(i, v)| (i + 1, v))
        .collect();
    Ok(type1_power_lines(Path::new("results"), &numbered)?)
}

fn point(n: u64, cells: usize, successes: u64, trials: u64) -> RatePoint {
    RatePoint {
        n,
        cells,
        successes,
        trials,
        rate: if trials == 0 {
            0.0
        } else {
            successes as f64 / trials as f64
        },
        band: wilson(successes as usize, trials as usize, 1.96),
    }
}

/// Counts of one (label, n), pooled over cells.
#[derive(Debug, Default)]
struct Pooled {
    cells: usize,
    false_edges: u64,
    non_edges: u64,
    found: u64,
    edges: u64,
}

/// As [`type1_power`], on numbered lines of `file`.
///
/// # Errors
/// As [`type1_power`], naming `file`.
pub fn type1_power_lines(file: &Path, lines: &[Line]) -> Result<Type1Power, PlotError> {
    let mut acc: BTreeMap<String, BTreeMap<u64, Pooled>> = BTreeMap::new();
    let labels = curve_labels(file, lines)?;
    let mut alphas: Vec<f64> = Vec::new();
    for (l, label) in lines.iter().zip(labels) {
        let n = field_u64(file, l, "/params/n")?;
        let c = |k: &str| field_u64(file, l, &format!("/result/{k}"));
        let (tp, fp, fn_, tn) = (c("tp")?, c("fp")?, c("fn")?, c("tn")?);
        let a =
            l.1.pointer("/params/alpha")
                .and_then(Value::as_f64)
                .unwrap_or(0.05);
        if !alphas.contains(&a) {
            alphas.push(a);
        }
        let e = acc.entry(label).or_default().entry(n).or_default();
        e.cells += 1;
        e.false_edges += fp;
        e.non_edges += fp + tn;
        e.found += tp;
        e.edges += tp + fn_;
    }
    let mut out = Type1Power {
        alpha: (alphas.len() == 1).then(|| alphas[0]),
        ..Default::default()
    };
    for (label, by_n) in acc {
        let (t1, pw): (Vec<RatePoint>, Vec<RatePoint>) = by_n
            .into_iter()
            .map(|(n, p)| {
                (
                    point(n, p.cells, p.false_edges, p.non_edges),
                    point(n, p.cells, p.found, p.edges),
                )
            })
            .unzip();
        out.type1.insert(label.clone(), t1);
        out.power.insert(label, pw);
    }
    Ok(out)
}

/// Figure size in pixels.
pub const SIZE: (u32, u32) = (1100, 420);

/// The two-panel figure (type-I error | power vs n).
pub(crate) struct Figure<'a>(pub &'a Type1Power);

fn series(m: &BTreeMap<String, Vec<RatePoint>>) -> Series {
    m.iter()
        .map(|(k, pts)| {
            let v = pts
                .iter()
                .map(|p| BandPoint {
                    x: p.n as f64,
                    y: p.rate,
                    band: p.band,
                })
                .collect();
            (k.clone(), v)
        })
        .collect()
}

impl super::Figure for Figure<'_> {
    fn size(&self) -> (u32, u32) {
        SIZE
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let t1 = series(&self.0.type1);
        let pw = series(&self.0.power);
        let ticks = distinct_x(&t1);
        let mut hlines = Vec::new();
        let mut y_max = t1
            .values()
            .flatten()
            .map(|p| p.band.1)
            .fold(0.01_f64, f64::max);
        if let Some(a) = self.0.alpha {
            hlines.push((a, format!("α = {a}")));
            y_max = y_max.max(a);
        }
        let (left, right) = root.split_horizontally(SIZE.0 / 2);
        line_panel(
            &left,
            &t1,
            &PanelSpec {
                title: "type-I error: false edges / non-edges (Wilson 95%)".into(),
                x_desc: "n (transitions, log scale)".into(),
                y_desc: "type-I error".into(),
                log_x_ticks: Some(ticks.clone()),
                y_range: (0.0, y_max * 1.15),
                legend: false,
                hlines,
                vlines: vec![],
            },
        )?;
        line_panel(
            &right,
            &pw,
            &PanelSpec {
                title: "power: found edges / true edges (Wilson 95%)".into(),
                x_desc: "n (transitions, log scale)".into(),
                y_desc: "power".into(),
                log_x_ticks: Some(ticks),
                y_range: (0.0, 1.05),
                legend: true,
                hlines: vec![],
                vlines: vec![],
            },
        )
    }
}
