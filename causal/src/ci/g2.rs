//! G² (likelihood-ratio χ²) conditional-independence test for discrete variables.
//!
//! G² = 2 Σ_s Σ_{x,y} n_sxy ln(n_sxy n_s / (n_sx n_sy)) over the strata s of Z, compared with
//! χ² on the adjusted degrees of freedom Σ_s (r_s − 1)(c_s − 1), where r_s and c_s count the
//! levels of X and Y actually observed in stratum s: zero margins are structural zeros and are
//! dropped per stratum (the `adf` rule of bnlearn's `mi-adf` / `x2-adf`; pcalg's `gSquareDis`
//! with `adaptDF` and causal-learn's `gsq` adjust the same way). When the adjusted dof is 0 the
//! data hold no evidence against H0: p = 1 (defined, no NaN).
//! `effect` is the plug-in conditional mutual information Î(X; Y | Z) = G² / (2n) in nats.

use std::collections::HashMap;

use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::ci::checks::{check_full_conditional_query, check_query};
use crate::ci::{CiResult, CiTest};
use crate::data::LaggedData;
use crate::error::{CausalError, Result};
use crate::var::{Node, Var};

/// Largest number of levels a column may have (codes 0..MAX_LEVELS-1).
pub const MAX_LEVELS: usize = 1 << 20;

#[derive(Debug, Clone, PartialEq)]
enum Column {
    Codes { codes: Vec<u32>, levels: usize },
    NotDiscrete(String),
}

/// G² test on integer-coded columns (discrete actions, or continuous columns binned by
/// [`G2::discretized`]).
///
/// ```
/// use adacred_causal::{CiTest, G2, LaggedData, Var};
/// // a0@-1 in {0,1,2}; g0@0 copies it half of the time, else 0.
/// let n = 300;
/// let a: Vec<f64> = (0..n).map(|i| (i % 3) as f64).collect();
/// let g: Vec<f64> = (0..n).map(|i| if i % 2 == 0 { (i % 3) as f64 } else { 0.0 }).collect();
/// let data = LaggedData::new(vec![Var::a(0, -1), Var::g(0, 0)], [a, g].concat(),
///     vec![0; n], 1, 1, Some(3)).unwrap();
/// let r = G2::new(&data).unwrap().test(Var::a(0, -1), Var::g(0, 0), &[]).unwrap();
/// assert_eq!(r.dof, 4.0);
/// assert!(r.p_value < 1e-10);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct G2 {
    vars: Vec<Var>,
    cols: Vec<Column>,
    n: usize,
}

fn integer_codes(v: Var, c: &[f64], max_levels: Option<usize>) -> Column {
    let mut max = 0u32;
    let mut codes = Vec::with_capacity(c.len());
    let cap = max_levels.unwrap_or(MAX_LEVELS);
    for (row, &x) in c.iter().enumerate() {
        if !(x >= 0.0 && x.fract() == 0.0 && x < cap as f64) {
            return Column::NotDiscrete(format!(
                "g2 is a test for discrete data: it needs integer codes 0..{} in every column it \
                 tests (discrete actions, or columns binned into integer levels before the file \
                 is read); column {v} has {x} at row {row}, so it is continuous: test it with \
                 --test fisher-z, student-t or rcit, bin the columns with --discretize BINS, or \
                 write the data with binned columns",
                cap - 1
            ));
        }
        let k = x as u32;
        max = max.max(k);
        codes.push(k);
    }
    let levels = max_levels.unwrap_or(max as usize + 1);
    Column::Codes { codes, levels }
}

/// Equal-frequency bins by rank; tied values share the bin of their first occurrence.
fn quantile_bins(c: &[f64], bins: usize) -> Vec<u32> {
    let n = c.len();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| c[a].total_cmp(&c[b]).then(a.cmp(&b)));
    let mut out = vec![0u32; n];
    let mut current = 0u32;
    for (rank, &i) in order.iter().enumerate() {
        if rank == 0 || c[i] != c[order[rank - 1]] {
            current = ((rank * bins) / n) as u32;
        }
        out[i] = current;
    }
    out
}

impl G2 {
    /// Builds the test on the integer-coded columns of `data`: discrete action columns
    /// (levels = K from `action_levels`) and columns whose values are all integers in
    /// 0..[`MAX_LEVELS`] (levels = max + 1). Other columns are kept but a query touching one is
    /// an error naming it.
    ///
    /// # Errors
    /// None at construction beyond what [`LaggedData`] guarantees (kept `Result` for symmetry).
    pub fn new(data: &LaggedData) -> Result<Self> {
        let cols = data
            .columns()
            .iter()
            .enumerate()
            .map(|(j, &v)| {
                let k = match (v.node, data.action_levels()) {
                    (Node::Action(_), Some(k)) => Some(k),
                    _ => None,
                };
                integer_codes(v, data.col(j), k)
            })
            .collect();
        Ok(G2 {
            vars: data.columns().to_vec(),
            cols,
            n: data.n(),
        })
    }

    /// As [`G2::new`], but every column that is not integer-coded is binned into `bins`
    /// equal-frequency levels by rank (ties share a bin; deterministic).
    ///
    /// # Errors
    /// `InvalidParam` unless 2 ≤ bins ≤ [`MAX_LEVELS`].
    pub fn discretized(data: &LaggedData, bins: usize) -> Result<Self> {
        if !(2..=MAX_LEVELS).contains(&bins) {
            return Err(CausalError::InvalidParam {
                name: "bins",
                value: bins.to_string(),
                allowed: format!("2..={MAX_LEVELS}"),
            });
        }
        let mut g = G2::new(data)?;
        for (j, c) in g.cols.iter_mut().enumerate() {
            if matches!(c, Column::NotDiscrete(_)) {
                *c = Column::Codes {
                    codes: quantile_bins(data.col(j), bins),
                    levels: bins,
                };
            }
        }
        Ok(g)
    }

    /// Number of levels of `v`.
    ///
    /// # Errors
    /// `UnknownVariable`, or `Data` if the column is not integer-coded.
    pub fn levels(&self, v: Var) -> Result<usize> {
        self.column(v).map(|(_, l)| l)
    }

    fn column(&self, v: Var) -> Result<(&[u32], usize)> {
        let j =
            self.vars
                .iter()
                .position(|&c| c == v)
                .ok_or_else(|| CausalError::UnknownVariable {
                    var: v,
                    why: "not a column of the data of this G² test".into(),
                })?;
        match &self.cols[j] {
            Column::Codes { codes, levels } => Ok((codes, *levels)),
            Column::NotDiscrete(why) => Err(CausalError::Data(why.clone())),
        }
    }
}

impl CiTest for G2 {
    fn name(&self) -> &'static str {
        "g2"
    }

    /// `statistic` = G², `effect` = Î(X; Y | Z) in nats, `dof` = adjusted dof.
    fn test(&self, x: Var, y: Var, z: &[Var]) -> Result<CiResult> {
        check_query(x, y, z)?;
        let all: Vec<Var> = [x, y].iter().chain(z).copied().collect();
        for &v in &all {
            self.column(v)?;
        }
        // Canonical roles and Z order: the result is exactly symmetric and order-invariant.
        let (x, y) = if x <= y { (x, y) } else { (y, x) };
        let mut zs = z.to_vec();
        zs.sort();
        let n = self.n;
        // Dense stratum ids, one Z variable at a time (no overflow, O(n |Z|)).
        let mut strata = vec![0u32; n];
        for &v in &zs {
            let (codes, _) = self.column(v)?;
            let mut map: HashMap<u64, u32> = HashMap::new();
            for (s, &c) in strata.iter_mut().zip(codes) {
                let key = ((*s as u64) << 32) | c as u64;
                let next = map.len() as u32;
                *s = *map.entry(key).or_insert(next);
            }
        }
        let (xc, kx) = self.column(x)?;
        let (yc, ky) = self.column(y)?;
        let kxy = (kx as u64) * (ky as u64);
        let mut keys: Vec<u64> = (0..n)
            .map(|i| strata[i] as u64 * kxy + xc[i] as u64 * ky as u64 + yc[i] as u64)
            .collect();
        keys.sort_unstable();
        let mut g2 = 0.0f64;
        let mut dof = 0usize;
        let mut nx = vec![0u64; kx];
        let mut ny = vec![0u64; ky];
        let mut start = 0usize;
        while start < n {
            let s = keys[start] / kxy;
            let mut end = start;
            while end < n && keys[end] / kxy == s {
                end += 1;
            }
            // Cells of this stratum, run-length encoded.
            let mut cells: Vec<(usize, usize, u64)> = Vec::new();
            let mut i = start;
            while i < end {
                let mut j = i;
                while j < end && keys[j] == keys[i] {
                    j += 1;
                }
                let r = keys[i] % kxy;
                let (cx, cy) = ((r / ky as u64) as usize, (r % ky as u64) as usize);
                cells.push((cx, cy, (j - i) as u64));
                nx[cx] += (j - i) as u64;
                ny[cy] += (j - i) as u64;
                i = j;
            }
            let ns = (end - start) as f64;
            for &(cx, cy, c) in &cells {
                let c = c as f64;
                g2 += 2.0 * c * (c * ns / (nx[cx] as f64 * ny[cy] as f64)).ln();
            }
            let rx = cells
                .iter()
                .map(|c| c.0)
                .collect::<std::collections::BTreeSet<_>>()
                .len();
            let ry = cells
                .iter()
                .map(|c| c.1)
                .collect::<std::collections::BTreeSet<_>>()
                .len();
            dof += (rx - 1) * (ry - 1);
            for &(cx, cy, _) in &cells {
                nx[cx] = 0;
                ny[cy] = 0;
            }
            start = end;
        }
        let g2 = g2.max(0.0);
        let p = if dof == 0 {
            1.0
        } else {
            let chi = ChiSquared::new(dof as f64)
                .map_err(|e| CausalError::Numerical(format!("chi-square({dof}): {e}")))?;
            chi.sf(g2).clamp(0.0, 1.0)
        };
        Ok(CiResult {
            statistic: g2,
            p_value: p,
            effect: g2 / (2.0 * n as f64),
            dof: dof as f64,
            n,
        })
    }

    fn full_conditional(&self, y: Var, candidates: &[Var]) -> Result<Vec<CiResult>> {
        check_full_conditional_query(y, candidates)?;
        candidates
            .iter()
            .map(|&x| {
                let z: Vec<Var> = candidates.iter().copied().filter(|&c| c != x).collect();
                self.test(x, y, &z)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_are_equal_frequency_and_tie_stable() {
        let c = [5.0, 1.0, 3.0, 3.0, 2.0, 4.0];
        let b = quantile_bins(&c, 3);
        assert_eq!(b, vec![2, 0, 1, 1, 0, 2]);
    }
}
