//! Partial correlations from a covariance matrix: the shared engine of Fisher-z, Student-t and
//! the population oracle.
//!
//! One query "ρ(X, Y | Z)" takes the correlation sub-matrix of (Z, X, Y), factors it by Cholesky
//! (Z first), and reads ρ from the bottom 2×2 block of the factor: the Schur complement of Z is
//! `[[l_xx², l_xx·l_yx], [l_xx·l_yx, l_yx² + l_yy²]]`, so ρ = l_yx / √(l_yx² + l_yy²).
//! A whole target's full-conditional tests take ONE factorization of (candidates, Y): with
//! P = R⁻¹, ρ(Y, X_j | rest) = −P_yj / √(P_yy·P_jj) (Lauritzen 1996, §5.1.3).
//!
//! Numerics (all in correlation units, so the rules are scale free): a pivot is the fraction of a
//! variable's variance not explained by the variables factored before it. A pivot below
//! [`PIVOT_TOL`] inside Z is a collinear conditioning set; at X or Y it means X (or Y) is a
//! linear function of Z; both are [`CausalError::Numerical`] naming the variable. A zero-variance
//! column is [`CausalError::Data`] naming it. When Y is (nearly) a linear function of (Z, X),
//! ρ → ±1 and the result is defined: ρ is clamped to [−1, 1].

use nalgebra::DMatrix;

use crate::ci::checks::{check_full_conditional_query, check_query, fmt_set};
use crate::error::{CausalError, Result};
use crate::var::Var;

/// Smallest residual-variance fraction a variable may keep after regressing out the variables
/// before it (1e-10: below it the partial correlations carry fewer than ~5 significant digits).
pub const PIVOT_TOL: f64 = 1e-10;

/// Covariance matrix with tagged rows/columns and constant-column flags.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CovEngine {
    vars: Vec<Var>,
    cov: DMatrix<f64>,
    sd: Vec<f64>,
    constant: Vec<bool>,
    /// Columns from this index on are targets whose mutual covariances were not computed
    /// ([`crate::ci::covariance::Moments::targets_from`]).
    targets_from: Option<usize>,
}

/// Where a Cholesky factorization stopped: pivot index and its residual fraction.
struct PivotFailure {
    index: usize,
    fraction: f64,
}

/// In-place lower Cholesky of a row-major k×k correlation matrix; fails at the first pivot below
/// [`PIVOT_TOL`] unless `allow_last` and it is the last pivot (then the pivot is clamped to 0).
fn cholesky(r: &mut [f64], k: usize, allow_last: bool) -> std::result::Result<(), PivotFailure> {
    for j in 0..k {
        let mut diag = r[j * k + j];
        for p in 0..j {
            diag -= r[j * k + p] * r[j * k + p];
        }
        if diag.is_nan() || diag < PIVOT_TOL {
            if allow_last && j == k - 1 {
                r[j * k + j] = diag.max(0.0).sqrt();
                return Ok(());
            }
            return Err(PivotFailure {
                index: j,
                fraction: diag,
            });
        }
        let ljj = diag.sqrt();
        r[j * k + j] = ljj;
        for i in j + 1..k {
            let mut s = r[i * k + j];
            for p in 0..j {
                s -= r[i * k + p] * r[j * k + p];
            }
            r[i * k + j] = s / ljj;
        }
    }
    Ok(())
}

/// Validates the sample size of a partial-correlation test: `n − |Z| − reserve ≥ 1`.
pub(crate) fn check_n(
    name: &str,
    n: usize,
    x: Var,
    y: Var,
    k: usize,
    reserve: usize,
) -> Result<f64> {
    if n < k + reserve + 1 {
        return Err(CausalError::Data(format!(
            "{name} test of {x} _||_ {y} given |Z| = {k} variables needs n >= |Z| + {} = {}, have n = {n}",
            reserve + 1,
            k + reserve + 1
        )));
    }
    Ok((n - k - reserve) as f64)
}

impl CovEngine {
    /// A single query of a partial-correlation test (Fisher-z, Student-t): validates the sets,
    /// the variables and the sample size (`n − |Z| − reserve ≥ 1`), then returns ρ̂.
    pub(crate) fn checked_partial_corr(
        &self,
        name: &str,
        n: usize,
        reserve: usize,
        x: Var,
        y: Var,
        z: &[Var],
    ) -> Result<f64> {
        crate::ci::checks::check_query(x, y, z)?;
        self.check_known(&[x, y])?;
        self.check_known(z)?;
        check_n(name, n, x, y, z.len(), reserve)?;
        self.partial_corr(x, y, z)
    }

    /// The full-conditional queries of one target, validated as
    /// [`CovEngine::checked_partial_corr`], with one factorization for the target.
    pub(crate) fn checked_full_conditional(
        &self,
        name: &str,
        n: usize,
        reserve: usize,
        y: Var,
        candidates: &[Var],
    ) -> Result<Vec<f64>> {
        crate::ci::checks::check_full_conditional_query(y, candidates)?;
        self.check_known(&[y])?;
        self.check_known(candidates)?;
        check_n(name, n, candidates[0], y, candidates.len() - 1, reserve)?;
        self.full_conditional(y, candidates)
    }

    /// Validates a covariance: square, p = number of tags, finite, symmetric to 1e-9 relative,
    /// non-negative diagonal. `constant[j]` marks zero-variance columns (default: variance ≤ 0).
    pub(crate) fn new(
        vars: Vec<Var>,
        cov: DMatrix<f64>,
        constant: Option<Vec<bool>>,
    ) -> Result<Self> {
        let p = vars.len();
        if cov.nrows() != p || cov.ncols() != p {
            return Err(CausalError::InvalidParam {
                name: "covariance",
                value: format!("{} × {}", cov.nrows(), cov.ncols()),
                allowed: format!("{p} × {p} (one row/column per variable)"),
            });
        }
        for (j, v) in vars.iter().enumerate() {
            if vars[..j].contains(v) {
                return Err(CausalError::InvalidParam {
                    name: "variables",
                    value: v.to_string(),
                    allowed: "distinct variables".into(),
                });
            }
        }
        for i in 0..p {
            for j in 0..p {
                let (a, b) = (cov[(i, j)], cov[(j, i)]);
                if !a.is_finite() {
                    return Err(CausalError::InvalidParam {
                        name: "covariance",
                        value: format!("entry ({}, {}) = {a}", vars[i], vars[j]),
                        allowed: "finite values".into(),
                    });
                }
                if (a - b).abs() > 1e-9 * (1.0 + a.abs().max(b.abs())) {
                    return Err(CausalError::InvalidParam {
                        name: "covariance",
                        value: format!(
                            "entries ({0}, {1}) = {a} and ({1}, {0}) = {b}",
                            vars[i], vars[j]
                        ),
                        allowed: "a symmetric matrix".into(),
                    });
                }
            }
            if cov[(i, i)] < 0.0 {
                return Err(CausalError::InvalidParam {
                    name: "covariance",
                    value: format!("variance of {} = {}", vars[i], cov[(i, i)]),
                    allowed: ">= 0".into(),
                });
            }
        }
        let constant = match constant {
            Some(c) if c.len() == p => c,
            Some(c) => {
                return Err(CausalError::InvalidParam {
                    name: "constant",
                    value: format!("{} flags", c.len()),
                    allowed: format!("{p} flags"),
                });
            }
            None => (0..p).map(|j| cov[(j, j)] <= 0.0).collect(),
        };
        let sd = (0..p)
            .map(|j| if constant[j] { 0.0 } else { cov[(j, j)].sqrt() })
            .collect();
        Ok(CovEngine {
            vars,
            cov,
            sd,
            constant,
            targets_from: None,
        })
    }

    /// The engine of a covariance test built from [`crate::ci::covariance::Moments`]: the
    /// moments' constant flags and skipped target block carried over.
    ///
    /// # Errors
    /// [`CausalError::Data`] if n < 2; as [`CovEngine::new`] otherwise.
    pub(crate) fn from_moments(
        vars: Vec<Var>,
        m: crate::ci::covariance::Moments,
    ) -> Result<(Self, usize)> {
        if m.n < 2 {
            return Err(CausalError::Data(format!(
                "covariance needs at least 2 rows (transitions), have {}",
                m.n
            )));
        }
        let engine =
            CovEngine::new(vars, m.cov, Some(m.constant))?.with_targets_from(m.targets_from);
        Ok((engine, m.n))
    }

    /// Marks the columns from `q` on as targets without mutual covariances: a query that needs
    /// one is refused (see [`CovEngine::indices`]).
    pub(crate) fn with_targets_from(mut self, q: Option<usize>) -> Self {
        self.targets_from = q;
        self
    }

    /// The variables, in covariance order.
    pub(crate) fn vars(&self) -> &[Var] {
        &self.vars
    }

    /// The covariance matrix.
    pub(crate) fn cov(&self) -> &DMatrix<f64> {
        &self.cov
    }

    /// Index of `v`, or an error naming it.
    pub(crate) fn index(&self, v: Var) -> Result<usize> {
        self.vars
            .iter()
            .position(|&c| c == v)
            .ok_or_else(|| CausalError::UnknownVariable {
                var: v,
                why: "not among the variables of this CI test".into(),
            })
    }

    /// Errors with [`CausalError::UnknownVariable`] for the first unknown variable.
    pub(crate) fn check_known(&self, vs: &[Var]) -> Result<()> {
        vs.iter().try_for_each(|&v| self.index(v).map(|_| ()))
    }

    fn indices(&self, vs: &[Var]) -> Result<Vec<usize>> {
        let idx: Vec<usize> = vs.iter().map(|&v| self.index(v)).collect::<Result<_>>()?;
        if let Some(q) = self.targets_from {
            let mut t = idx.iter().zip(vs).filter(|(i, _)| **i >= q);
            if let (Some((_, a)), Some((_, b))) = (t.next(), t.next()) {
                return Err(CausalError::InvalidQuery(format!(
                    "the covariance of {a} and {b} was not computed: these statistics were \
                     streamed for FullCI (each target with the lagged slice only); a query with \
                     two current-slice variables needs the loaded dataset"
                )));
            }
        }
        for (&i, &v) in idx.iter().zip(vs) {
            if self.constant[i] {
                return Err(CausalError::Data(format!(
                    "column {v} is constant (zero variance): no correlation with it is defined"
                )));
            }
        }
        Ok(idx)
    }

    /// Row-major correlation sub-matrix over `idx`.
    fn corr_sub(&self, idx: &[usize]) -> Vec<f64> {
        let k = idx.len();
        let mut r = vec![0.0; k * k];
        for (a, &ia) in idx.iter().enumerate() {
            for (b, &ib) in idx.iter().enumerate().take(a + 1) {
                let v = if a == b {
                    1.0
                } else {
                    self.cov[(ia, ib)] / (self.sd[ia] * self.sd[ib])
                };
                r[a * k + b] = v;
                r[b * k + a] = v;
            }
        }
        r
    }

    fn collinear(&self, order: &[Var], f: &PivotFailure, z_len: usize) -> CausalError {
        let v = order[f.index];
        let before = fmt_set(&order[..f.index]);
        let frac = f.fraction.max(0.0);
        if f.index < z_len {
            CausalError::Numerical(format!(
                "collinear variables: {v} is (numerically) a linear combination of {before} \
                 (unexplained variance fraction {frac:.1e} < {PIVOT_TOL:.0e})"
            ))
        } else {
            CausalError::Numerical(format!(
                "{v} is (numerically) a linear function of the conditioning set {before} \
                 (unexplained variance fraction {frac:.1e} < {PIVOT_TOL:.0e}): \
                 its partial correlation is undefined"
            ))
        }
    }

    /// ρ(X, Y | Z), validated query.
    pub(crate) fn partial_corr(&self, x: Var, y: Var, z: &[Var]) -> Result<f64> {
        check_query(x, y, z)?;
        let mut order: Vec<Var> = z.to_vec();
        order.push(x);
        order.push(y);
        let idx = self.indices(&order)?;
        let k = idx.len();
        let mut r = self.corr_sub(&idx);
        cholesky(&mut r, k, true).map_err(|f| self.collinear(&order, &f, z.len()))?;
        let lyx = r[(k - 1) * k + (k - 2)];
        let lyy = r[(k - 1) * k + (k - 1)];
        let syy = lyx * lyx + lyy * lyy;
        if syy.is_nan() || syy < PIVOT_TOL {
            return Err(self.collinear(
                &[z, &[y]].concat(),
                &PivotFailure {
                    index: z.len(),
                    fraction: syy,
                },
                z.len(),
            ));
        }
        Ok((lyx / syy.sqrt()).clamp(-1.0, 1.0))
    }

    /// ρ(Y, X_j | candidates \ {X_j}) for every candidate, from one factorization of
    /// (candidates, Y). Falls back to one factorization per candidate when Y is (nearly) a linear
    /// function of the candidates (ρ → ±1, defined by clamping).
    pub(crate) fn full_conditional(&self, y: Var, candidates: &[Var]) -> Result<Vec<f64>> {
        check_full_conditional_query(y, candidates)?;
        let mut order: Vec<Var> = candidates.to_vec();
        order.push(y);
        let idx = self.indices(&order)?;
        let k = idx.len();
        let mut l = self.corr_sub(&idx);
        match cholesky(&mut l, k, false) {
            Ok(()) => {}
            Err(f) if f.index == k - 1 => {
                return candidates
                    .iter()
                    .map(|&x| {
                        let z: Vec<Var> = candidates.iter().copied().filter(|&c| c != x).collect();
                        self.partial_corr(x, y, &z)
                    })
                    .collect();
            }
            Err(f) => return Err(self.collinear(&order, &f, k - 1)),
        }
        // Linv = L⁻¹ (lower triangular), column by column of the identity.
        let mut inv = vec![0.0; k * k];
        for c in 0..k {
            inv[c * k + c] = 1.0 / l[c * k + c];
            for i in c + 1..k {
                let mut s = 0.0;
                for p in c..i {
                    s += l[i * k + p] * inv[p * k + c];
                }
                inv[i * k + c] = -s / l[i * k + i];
            }
        }
        // P = Linvᵀ Linv: P_jj = Σ_{i≥j} Linv_ij², P_yj = Linv_yy·Linv_yj (row y = k-1 is last).
        let yrow = (k - 1) * k;
        let lyy = inv[yrow + k - 1];
        Ok((0..k - 1)
            .map(|j| {
                let pjj: f64 = (j..k).map(|i| inv[i * k + j] * inv[i * k + j]).sum();
                let pyj = lyy * inv[yrow + j];
                let pyy = lyy * lyy;
                (-pyj / (pyy * pjj).sqrt()).clamp(-1.0, 1.0)
            })
            .collect())
    }

    /// The full-conditional queries of many targets over ONE candidate set, validated as
    /// [`CovEngine::checked_full_conditional`] (the first target's errors are exactly the
    /// per-target ones), with one factorization for all targets:
    /// [`CovEngine::full_conditional_all`].
    pub(crate) fn checked_full_conditional_all(
        &self,
        name: &str,
        n: usize,
        reserve: usize,
        targets: &[Var],
        candidates: &[Var],
    ) -> Result<Vec<Vec<f64>>> {
        let Some(&first) = targets.first() else {
            return Ok(Vec::new());
        };
        check_full_conditional_query(first, candidates)?;
        self.check_known(&[first])?;
        self.check_known(candidates)?;
        check_n(name, n, candidates[0], first, candidates.len() - 1, reserve)?;
        self.full_conditional_all(targets, candidates)
    }

    /// ρ(Y, X_j | candidates \ {X_j}) for every target Y in `targets` and every candidate X_j,
    /// from ONE Cholesky R_LL = L·Lᵀ of the candidates' correlation matrix (FullCI's lagged set
    /// is the same for every target). With c = corr(candidates, Y), w = L⁻¹c, the residual
    /// fraction s = 1 − ‖w‖², β = L⁻ᵀw and A = R_LL⁻¹, the block inverse of
    /// [[R_LL, c], [cᵀ, 1]] gives P_yy = 1/s, P_jy = −β_j/s, P_jj = A_jj + β_j²/s, hence
    /// ρ_j = −P_jy/√(P_yy·P_jj) = β_j / √(s·A_jj + β_j²) (Lauritzen 1996, §5.1.3).
    ///
    /// Results equal [`CovEngine::full_conditional`] per target up to rounding; a target that is
    /// (nearly) a linear function of the candidates (s below [`PIVOT_TOL`]) takes the per-target
    /// path, so degenerate cases are decided exactly as there. Errors are those of the first
    /// target in order that has one.
    ///
    /// # Complexity
    /// O(k³/3) for the factorization plus O(k²·T) for the triangular solves and one gemm, for
    /// k candidates and T targets, instead of O(T·k³/3) for one factorization per target.
    pub(crate) fn full_conditional_all(
        &self,
        targets: &[Var],
        candidates: &[Var],
    ) -> Result<Vec<Vec<f64>>> {
        use rayon::prelude::*;
        use std::collections::{HashMap, HashSet};
        if targets.is_empty() {
            return Ok(Vec::new());
        }
        check_full_conditional_query(targets[0], candidates)?;
        let cand_set: HashSet<Var> = candidates.iter().copied().collect();
        let pos: HashMap<Var, usize> = self.vars.iter().enumerate().map(|(i, &v)| (v, i)).collect();
        let idx = self.indices(candidates)?;
        // target 0's own checks come before the factorization, as in the per-target path
        let target_index = |y: Var| -> Result<usize> {
            if cand_set.contains(&y) {
                check_full_conditional_query(y, candidates)?;
            }
            let i = *pos.get(&y).ok_or_else(|| CausalError::UnknownVariable {
                var: y,
                why: "not among the variables of this CI test".into(),
            })?;
            if self.constant[i] {
                return Err(CausalError::Data(format!(
                    "column {y} is constant (zero variance): no correlation with it is defined"
                )));
            }
            Ok(i)
        };
        target_index(targets[0])?;
        let k = idx.len();
        let mut l = self.corr_sub(&idx);
        cholesky(&mut l, k, false).map_err(|f| self.collinear(candidates, &f, k))?;
        let iy: Vec<usize> = targets
            .iter()
            .map(|&y| target_index(y))
            .collect::<Result<_>>()?;
        let t = targets.len();
        // Right-hand sides [C | I] (k × (T + k)), solved by forward substitution L·X = RHS in
        // column blocks (independent, in parallel): W = L⁻¹C and Linv = L⁻¹.
        const BLOCK: usize = 128;
        let cols = t + k;
        let blocks: Vec<(usize, Vec<f64>)> = (0..cols.div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| {
                let c0 = b * BLOCK;
                let w = BLOCK.min(cols - c0);
                let mut x = vec![0.0; k * w];
                for (c, col) in (c0..c0 + w).enumerate() {
                    if col < t {
                        let j = iy[col];
                        for (r, &i) in idx.iter().enumerate() {
                            x[r * w + c] = self.cov[(i, j)] / (self.sd[i] * self.sd[j]);
                        }
                    } else {
                        x[(col - t) * w + c] = 1.0;
                    }
                }
                for r in 0..k {
                    let (done, rest) = x.split_at_mut(r * w);
                    let row = &mut rest[..w];
                    for (p, &lrp) in l[r * k..r * k + r].iter().enumerate() {
                        if lrp != 0.0 {
                            let src = &done[p * w..p * w + w];
                            for (a, &s) in row.iter_mut().zip(src) {
                                *a -= lrp * s;
                            }
                        }
                    }
                    let inv = 1.0 / l[r * k + r];
                    for a in row.iter_mut() {
                        *a *= inv;
                    }
                }
                (w, x)
            })
            .collect();
        let mut wmat = DMatrix::<f64>::zeros(k, t);
        let mut linv = DMatrix::<f64>::zeros(k, k);
        for (b, (w, x)) in blocks.iter().enumerate() {
            for c in 0..*w {
                let col = b * BLOCK + c;
                for r in 0..k {
                    let v = x[r * w + c];
                    if col < t {
                        wmat[(r, col)] = v;
                    } else {
                        linv[(r, col - t)] = v;
                    }
                }
            }
        }
        // A_jj = Σ_i Linv_ij², β = Linvᵀ W (one gemm), s = 1 − ‖w‖² per target.
        let a_diag: Vec<f64> = (0..k).map(|j| linv.column(j).norm_squared()).collect();
        let beta = linv.transpose() * &wmat;
        let out: Vec<Result<Vec<f64>>> = (0..t)
            .into_par_iter()
            .map(|c| {
                let s = 1.0 - wmat.column(c).norm_squared();
                if s.is_nan() || s < PIVOT_TOL {
                    return self.full_conditional(targets[c], candidates);
                }
                Ok((0..k)
                    .map(|j| {
                        let b = beta[(j, c)];
                        (b / (s * a_diag[j] + b * b).sqrt()).clamp(-1.0, 1.0)
                    })
                    .collect())
            })
            .collect();
        out.into_iter().collect()
    }

    /// Regression coefficients of `y` on `xs` (original units): Σ_xx⁻¹ Σ_xy.
    pub(crate) fn regression(&self, y: Var, xs: &[Var]) -> Result<Vec<f64>> {
        check_full_conditional_query(y, xs)?;
        let idx = self.indices(xs)?;
        let iy = self.indices(&[y])?[0];
        let k = idx.len();
        let mut r = self.corr_sub(&idx);
        cholesky(&mut r, k, false).map_err(|f| self.collinear(xs, &f, k))?;
        // Solve R b = c with c_j = corr(x_j, y), then rescale: β_j = b_j·sd_y / sd_j.
        let c: Vec<f64> = idx
            .iter()
            .map(|&i| self.cov[(i, iy)] / (self.sd[i] * self.sd[iy]))
            .collect();
        let mut w = vec![0.0; k];
        for i in 0..k {
            let s: f64 = (0..i).map(|p| r[i * k + p] * w[p]).sum();
            w[i] = (c[i] - s) / r[i * k + i];
        }
        let mut b = vec![0.0; k];
        for i in (0..k).rev() {
            let s: f64 = (i + 1..k).map(|p| r[p * k + i] * b[p]).sum();
            b[i] = (w[i] - s) / r[i * k + i];
        }
        Ok(idx
            .iter()
            .zip(&b)
            .map(|(&i, &bi)| bi * self.sd[iy] / self.sd[i])
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn engine() -> CovEngine {
        // x = z + e1, y = z + e2, z ~ N(0,1), e ~ N(0,1): ρ(x,y) = 1/2, ρ(x,y|z) = 0.
        let vars = vec![Var::g(0, -1), Var::g(1, -1), Var::g(2, -1)];
        let cov = DMatrix::from_row_slice(3, 3, &[2.0, 1.0, 1.0, 1.0, 2.0, 1.0, 1.0, 1.0, 1.0]);
        CovEngine::new(vars, cov, None).unwrap()
    }

    #[test]
    fn textbook_partial_correlations() {
        let e = engine();
        let (x, y, z) = (Var::g(0, -1), Var::g(1, -1), Var::g(2, -1));
        assert!((e.partial_corr(x, y, &[]).unwrap() - 0.5).abs() < 1e-15);
        assert!(e.partial_corr(x, y, &[z]).unwrap().abs() < 1e-15);
        // ρ(x, z | y) = (ρxz − ρxy ρyz) / √((1−ρxy²)(1−ρyz²)), ρxz = ρyz = 1/√2.
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let want = (s - 0.5 * s) / (0.75f64 * 0.5).sqrt();
        assert!((e.partial_corr(x, z, &[y]).unwrap() - want).abs() < 1e-15);
        let fc = e.full_conditional(x, &[y, z]).unwrap();
        assert!(fc[0].abs() < 1e-15);
        assert!((fc[1] - want).abs() < 1e-14);
        let b = e.regression(x, &[y, z]).unwrap();
        assert!(b[0].abs() < 1e-14 && (b[1] - 1.0).abs() < 1e-14, "{b:?}");
    }

    #[test]
    fn degenerate_cases_are_typed() {
        let vars = vec![Var::g(0, -1), Var::g(1, -1), Var::g(2, -1), Var::r(-1)];
        // g2 = g0 + g1 exactly (collinear), r constant.
        let cov = DMatrix::from_row_slice(
            4,
            4,
            &[
                1.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            ],
        );
        let e = CovEngine::new(vars, cov, None).unwrap();
        let err = e.partial_corr(Var::g(0, -1), Var::r(-1), &[]).unwrap_err();
        assert!(matches!(err, CausalError::Data(_)) && err.to_string().contains("r@-1"));
        // Y determined by (Z, X): defined, ρ = ±1.
        let r = e
            .partial_corr(Var::g(0, -1), Var::g(2, -1), &[Var::g(1, -1)])
            .unwrap();
        assert!((r - 1.0).abs() < 1e-12, "{r}");
        assert_eq!(
            e.partial_corr(Var::g(0, -1), Var::g(1, -1), &[])
                .map(|r| r.abs() < 1e-15),
            Ok(true)
        );
        let vars3 = vec![Var::g(0, -1), Var::g(1, -1), Var::g(2, -1), Var::g(0, 0)];
        let cov3 = DMatrix::from_row_slice(
            4,
            4,
            &[
                1.0, 0.0, 1.0, 0.5, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0, 2.0, 0.5, 0.5, 0.0, 0.5, 1.0,
            ],
        );
        let e3 = CovEngine::new(vars3, cov3, None).unwrap();
        let err = e3
            .partial_corr(Var::g(0, 0), Var::g(0, -1), &[Var::g(1, -1), Var::g(2, -1)])
            .unwrap_err();
        assert!(err.to_string().contains("g0@-1"), "{err}");
        let err = e3
            .full_conditional(Var::g(0, 0), &[Var::g(0, -1), Var::g(1, -1), Var::g(2, -1)])
            .unwrap_err();
        assert!(
            err.to_string().contains("g2@-1") && err.to_string().contains("collinear"),
            "{err}"
        );
        // X determined by Z: error naming X.
        let err = e3
            .partial_corr(Var::g(2, -1), Var::g(0, 0), &[Var::g(0, -1), Var::g(1, -1)])
            .unwrap_err();
        assert!(
            err.to_string().contains("g2@-1") && err.to_string().contains("linear function"),
            "{err}"
        );
    }
}
