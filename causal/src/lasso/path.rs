//! The Lasso path by cyclic coordinate descent in Gram ("covariance update") form, with warm
//! starts, sequential strong-rule screening plus KKT checks, and duality-gap stopping.
//!
//! Objective (scikit-learn's `Lasso`/`lasso_path`): minimize over β
//!
//! ```text
//! P(β) = (1/2n)‖y − Xβ‖² + λ‖β‖₁  =  ½·yy − cᵀβ + ½·βᵀGβ + λ‖β‖₁,
//! G = XᵀX/n,  c = Xᵀy/n,  yy = yᵀy/n.
//! ```
//!
//! The solver only sees (G, c, yy), so one Gram matrix of the whole design serves every target
//! (glmnet's covariance updates: Friedman, Hastie & Tibshirani 2010, §2.2). It keeps the
//! gradient h = c − Gβ = Xᵀ(y − Xβ)/n; a coordinate update is
//! β_j ← S(h_j + G_jj β_j, λ)/G_jj with S the soft threshold, followed by h ← h − δ·G[:, j].
//!
//! **Screening** (Tibshirani et al. 2012, sequential strong rule): at λ_k only the features with
//! β_j ≠ 0 or |h_j| ≥ 2λ_k − λ_{k−1} are swept; once that subproblem has converged, every other
//! feature is checked against the KKT condition |h_j| ≤ λ_k and violators are re-added.
//!
//! **Stopping** (scikit-learn `cd_fast.enet_coordinate_descent`): with the residual r = y − Xβ
//! and the dual point θ = s·r, s = min(1, λ/‖Xᵀr/n‖_∞), the duality gap in the 1/n scaling is
//!
//! ```text
//! gap = ½(rr)(1 + s²) + λ‖β‖₁ − s·ry,   rr = ‖r‖²/n = yy − βᵀc − βᵀh,   ry = rᵀy/n = yy − βᵀc,
//! ```
//!
//! **Active-set solves** (Osborne, Presnell & Turlach 2000, the sign-constrained active-set
//! step of their homotopy method): when coordinate descent has not converged after 2 sweeps
//! (the low-λ end of the path, where hundreds of correlated features are active and plain
//! sweeps number in the hundreds), the smooth problem on the current face {β_j = 0 off the
//! support A, sign(β_A) = s fixed} is solved exactly, G_AA x = c_A − λ·s (by a Cholesky factor
//! kept along the path and updated as A changes), and β moves to x or, if a sign would flip,
//! to the first
//! sign change on the segment towards x (that coordinate becomes 0). Every point of the segment
//! lies on the face, where P is the convex quadratic minimized by x, so P never increases (the
//! step is also rejected outright if it would, by rounding on a near-singular G_AA). Then the
//! sweeps resume (they add the features the face excluded); with the right support and signs
//! the step lands on the exact solution and the gap test passes at once. The first attempt at
//! each λ is made on the warm start's face before any sweep (at the dense end consecutive λ
//! share support and signs); further attempts follow at geometrically spaced sweep counts.
//!
//! **Instruction set**: the path runs inside `pulp`'s run-time dispatch (AVX2 where the CPU has
//! it); the solver and its helpers are `#[inline(always)]` so that their loops are compiled
//! for that level. They are elementwise or sequential reductions without fused multiply-add,
//! so every level gives the same bits.
//!
//! A λ is done when gap ≤ tol·yy — exactly scikit-learn's test gap_sk < tol·‖y‖², since
//! gap_sk = n·gap. P(β) − P(β*) ≤ gap, and ½‖β − β*‖²_G ≤ P(β) − P(β*), so every
//! |h_j − h*_j| ≤ √(2·gap) (G_jj = 1): the KKT conditions hold to √(2·gap).

use std::sync::Arc;

use nalgebra::DMatrix;

use crate::error::{CausalError, Result};
use crate::lasso::hyperparams::LassoValidParams;

/// A Lasso problem in Gram form: G = XᵀX/n (p × p, symmetric, positive diagonal), c = Xᵀy/n,
/// yy = yᵀy/n.
///
/// The learner builds it from the standardized design (G is then the correlation matrix of the
/// candidates); [`GramProblem::from_data`] builds it from a design used as given.
#[derive(Debug, Clone, PartialEq)]
pub struct GramProblem {
    /// Shared between the targets of one design (the standardized feature Gram does not depend
    /// on the target), so a learner with many targets holds one p × p matrix, not one each.
    gram: Arc<DMatrix<f64>>,
    xty: Vec<f64>,
    yty: f64,
}

fn numerical(msg: String) -> CausalError {
    CausalError::Numerical(msg)
}

/// Sweeps of a λ after which the first active-set solve is tried (module docs); later tries
/// after 2×, 4×, … as many (each costs about one sweep: the face's Cholesky factor is updated,
/// not refactored).
pub(crate) const NEWTON_FIRST_SWEEP: usize = 2;

/// Solves G_II x = rhs in place for the principal submatrix of the column-major p × p `g` on
/// `idx`, by a sequential faer Cholesky (blocked; the same summation order on any thread
/// count). False if G_II is not numerically positive definite or x is not finite.
pub(crate) fn spd_solve_sub(g: &[f64], p: usize, idx: &[usize], rhs: &mut [f64]) -> bool {
    use faer::linalg::cholesky::llt;
    let s = idx.len();
    debug_assert_eq!(rhs.len(), s);
    if s == 0 {
        return true;
    }
    // lower triangle only: the factorization and the solves read nothing else
    let mut a = faer::Mat::<f64>::zeros(s, s);
    for (b, &j) in idx.iter().enumerate() {
        let col = &g[j * p..(j + 1) * p];
        for (a_row, &i) in idx.iter().enumerate().skip(b) {
            a[(a_row, b)] = col[i];
        }
    }
    let par = faer::Par::Seq;
    let mut mem = faer::dyn_stack::MemBuffer::new(llt::factor::cholesky_in_place_scratch::<f64>(
        s,
        par,
        Default::default(),
    ));
    let stack = faer::dyn_stack::MemStack::new(&mut mem);
    if llt::factor::cholesky_in_place(
        a.as_mut(),
        Default::default(),
        par,
        stack,
        Default::default(),
    )
    .is_err()
    {
        return false;
    }
    let b = faer::MatMut::from_column_major_slice_mut(rhs, s, 1);
    llt::solve::solve_in_place(a.as_ref(), b, par, stack);
    rhs.iter().all(|v| v.is_finite())
}

/// P(β) from the maintained gradient h = c − Gβ: ½(yy − βᵀc − βᵀh) + λ‖β‖₁.
#[inline(always)]
fn objective_from(yy: f64, beta: &[f64], c: &[f64], h: &[f64], lambda: f64) -> f64 {
    let (bc, bh, l1) = dots(beta, c, h);
    0.5 * (yy - bc - bh) + lambda * l1
}

/// aᵀb over the common length with 8 independent partial sums (a single running sum is a
/// chain of dependent additions that does not vectorize: it was half the solver's time in the
/// face updates at d = 500). Partial sum k takes the indices ≡ k (mod 8), held as two 4-lane
/// halves, one vector register each; the final tree is (s0+s1)+(s2+s3) with s_k = lo_k + hi_k.
/// (Written as one 8-array with that tree, the vectorizer packed lanes (0, 2) and (1, 3) into
/// 2-lane registers and shuffled every load.)
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut lo = [0.0f64; 4];
    let mut hi = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            lo[k] += x[k] * y[k];
        }
        for k in 0..4 {
            hi[k] += x[4 + k] * y[4 + k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    // the barrier keeps the vectorizer from choosing the register layout from this final
    // tree (it paired lanes 0 and 2, which costs a shuffle per load in the loop)
    let (lo, hi) = std::hint::black_box((lo, hi));
    let s = [lo[0] + hi[0], lo[1] + hi[1], lo[2] + hi[2], lo[3] + hi[3]];
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}

/// The Cholesky factor L (G_FF = LLᵀ) of the Gram restricted to an ordered face F, kept
/// across the active-set steps of one path and updated as F changes (Golub & Van Loan, Matrix
/// Computations §6.5.4: a new column is a forward solve, O(|F|²); a removed one a rank-one
/// update of the trailing block by Givens-type rotations, O(|F|²)) instead of refactored, which
/// is O(|F|³) per step. Row i of L is `rows[i]` (i + 1 entries).
struct FaceChol {
    idx: Vec<usize>,
    rows: Vec<Vec<f64>>,
    /// Scratch: whether a feature is in the requested face.
    want: Vec<bool>,
}

impl FaceChol {
    fn new(p: usize) -> Self {
        FaceChol {
            idx: Vec::new(),
            rows: Vec::new(),
            want: vec![false; p],
        }
    }

    fn clear(&mut self) {
        self.idx.clear();
        self.rows.clear();
    }

    /// Deletes position k: drops row k and entry k of every later row, then restores the
    /// trailing block with the rank-one update L₂₂L₂₂ᵀ + xxᵀ (x = the deleted column below k).
    #[inline(always)]
    fn remove(&mut self, k: usize) {
        self.idx.remove(k);
        self.rows.remove(k);
        let m = self.rows.len() - k;
        let mut x: Vec<f64> = (k..self.rows.len())
            .map(|i| self.rows[i].remove(k))
            .collect();
        for j in 0..m {
            let jj = k + j;
            let ljj = self.rows[jj][jj];
            let r = ljj.hypot(x[j]);
            let (c, sn) = (r / ljj, x[j] / ljj);
            self.rows[jj][jj] = r;
            for (row, xi) in self.rows[jj + 1..].iter_mut().zip(&mut x[j + 1..]) {
                let l = &mut row[jj];
                *l = (*l + sn * *xi) / c;
                *xi = c * *xi - sn * *l;
            }
        }
    }

    /// Appends feature j: L's new row is (l, √(G_jj − ‖l‖²)) with L l = G[F, j]. False if that
    /// pivot is not clearly positive (G_FF numerically singular).
    #[inline(always)]
    fn push(&mut self, g: &[f64], p: usize, j: usize) -> bool {
        let col = &g[j * p..(j + 1) * p];
        let s = self.idx.len();
        let mut l = Vec::with_capacity(s + 1);
        for i in 0..s {
            let ri = &self.rows[i];
            l.push((col[self.idx[i]] - dot(&ri[..i], &l)) / ri[i]);
        }
        let d2 = col[j] - dot(&l, &l);
        if d2.is_nan() || d2 <= 1e-12 * col[j] {
            return false;
        }
        l.push(d2.sqrt());
        self.idx.push(j);
        self.rows.push(l);
        true
    }

    /// Makes the face the set `act` (kept members stay in place, new ones are appended in the
    /// order given). False (and the factor is dropped) if G_FF is numerically singular or a
    /// pivot is not finite.
    #[inline(always)]
    fn sync(&mut self, g: &[f64], p: usize, act: &[usize]) -> bool {
        for &j in act {
            self.want[j] = true;
        }
        let mut k = self.idx.len();
        while k > 0 {
            k -= 1;
            if !self.want[self.idx[k]] {
                self.remove(k);
            }
        }
        for &j in &self.idx {
            self.want[j] = false;
        }
        let mut ok = true;
        for &j in act {
            if self.want[j] {
                self.want[j] = false;
                ok = ok && self.push(g, p, j);
            }
        }
        ok = ok
            && self
                .rows
                .iter()
                .enumerate()
                .all(|(i, r)| r[i].is_finite() && r[i] > 0.0);
        if !ok {
            self.clear();
        }
        ok
    }

    /// Solves G_FF x = b in place (b in face order): L y = b, then Lᵀ x = y by rows of L.
    #[inline(always)]
    fn solve(&self, b: &mut [f64]) -> bool {
        let s = self.idx.len();
        for i in 0..s {
            let ri = &self.rows[i];
            b[i] = (b[i] - dot(&ri[..i], &b[..i])) / ri[i];
        }
        for i in (0..s).rev() {
            let ri = &self.rows[i];
            b[i] /= ri[i];
            let xi = b[i];
            for (bk, lk) in b[..i].iter_mut().zip(&ri[..i]) {
                *bk -= lk * xi;
            }
        }
        b.iter().all(|v| v.is_finite())
    }
}

/// One active-set step at λ (module docs): moves `beta` towards the exact minimizer of P on
/// its current face and refreshes `h` exactly. False (nothing changed) if the support is empty,
/// G_AA is not positive definite, or the step would not lower P.
#[inline(always)]
fn active_set_step(
    problem: &GramProblem,
    face: &mut FaceChol,
    beta: &mut [f64],
    h: &mut Vec<f64>,
    lam: f64,
) -> bool {
    let p = problem.p();
    let sorted: Vec<usize> = (0..p).filter(|&j| beta[j] != 0.0).collect();
    if sorted.is_empty() || !face.sync(problem.gram.as_slice(), p, &sorted) {
        return false;
    }
    let act = face.idx.clone();
    let c = &problem.xty;
    let mut x: Vec<f64> = act.iter().map(|&j| c[j] - lam * beta[j].signum()).collect();
    if !face.solve(&mut x) {
        return false;
    }
    // largest step t ∈ (0, 1] that keeps every sign; `hit` lands exactly on 0
    let mut t = 1.0f64;
    let mut hit = None;
    for (a, &j) in act.iter().enumerate() {
        let (b, xa) = (beta[j], x[a]);
        if xa * b.signum() <= 0.0 {
            let ta = b / (b - xa);
            if ta < t {
                t = ta;
                hit = Some(a);
            }
        }
    }
    let before = objective_from(problem.yty, beta, c, h, lam);
    let old: Vec<f64> = act.iter().map(|&j| beta[j]).collect();
    for (a, &j) in act.iter().enumerate() {
        beta[j] = if hit == Some(a) {
            0.0
        } else if t == 1.0 {
            x[a]
        } else {
            old[a] + t * (x[a] - old[a])
        };
        // rounding may carry a coordinate across zero: the face ends there
        if beta[j] * old[a] < 0.0 {
            beta[j] = 0.0;
        }
    }
    let h_new = problem.gradient(beta);
    let after = objective_from(problem.yty, beta, c, &h_new, lam);
    if after.is_finite() && after <= before {
        *h = h_new;
        true
    } else {
        for (a, &j) in act.iter().enumerate() {
            beta[j] = old[a];
        }
        false
    }
}

impl GramProblem {
    /// Validates and wraps (G, c, yy).
    ///
    /// # Errors
    /// [`CausalError::Data`] if G is not square p × p with p = len(c), has a non-finite entry, a
    /// diagonal entry ≤ 0, or is not symmetric (relative 1e-10); or if yy is not finite and ≥ 0.
    pub fn new(gram: DMatrix<f64>, xty: Vec<f64>, yty: f64) -> Result<Self> {
        Self::new_shared(Arc::new(gram), xty, yty)
    }

    /// As [`GramProblem::new`] with a Gram matrix shared with other problems (e.g. every
    /// target of one design); the checks of [`GramProblem::new`] run on it.
    ///
    /// # Errors
    /// As [`GramProblem::new`].
    pub fn new_shared(gram: Arc<DMatrix<f64>>, xty: Vec<f64>, yty: f64) -> Result<Self> {
        Self::check_gram(&gram)?;
        Self::with_checked_gram(gram, xty, yty)
    }

    /// As [`GramProblem::new_shared`] for a Gram matrix that already passed
    /// [`GramProblem::check_gram`]: only the shapes, c and yy are checked (O(p), not O(p²)).
    pub(crate) fn with_checked_gram(
        gram: Arc<DMatrix<f64>>,
        xty: Vec<f64>,
        yty: f64,
    ) -> Result<Self> {
        let p = xty.len();
        if gram.nrows() != p || gram.ncols() != p {
            return Err(CausalError::Data(format!(
                "Gram matrix is {}×{}, expected {p}×{p} (len of Xᵀy)",
                gram.nrows(),
                gram.ncols()
            )));
        }
        if let Some(j) = xty.iter().position(|x| !x.is_finite()) {
            return Err(CausalError::Data(format!("Xᵀy[{j}] is not finite")));
        }
        if !(yty.is_finite() && yty >= 0.0) {
            return Err(CausalError::Data(format!(
                "yᵀy/n = {yty}: must be finite and >= 0"
            )));
        }
        Ok(GramProblem { gram, xty, yty })
    }

    /// The matrix checks of [`GramProblem::new`]: square, finite, positive diagonal, symmetric
    /// (relative 1e-10).
    pub(crate) fn check_gram(gram: &DMatrix<f64>) -> Result<()> {
        let p = gram.nrows();
        if gram.ncols() != p {
            return Err(CausalError::Data(format!(
                "Gram matrix is {}×{}: not square",
                gram.nrows(),
                gram.ncols()
            )));
        }
        if let Some(k) = gram.iter().position(|x| !x.is_finite()) {
            return Err(CausalError::Data(format!(
                "Gram entry ({}, {}) is not finite",
                k % p,
                k / p
            )));
        }
        for j in 0..p {
            if gram[(j, j)] <= 0.0 {
                return Err(CausalError::Data(format!(
                    "Gram diagonal ({j}, {j}) = {} <= 0: column {j} is zero (drop it)",
                    gram[(j, j)]
                )));
            }
            for i in 0..j {
                let (a, b) = (gram[(i, j)], gram[(j, i)]);
                let scale = (gram[(i, i)] * gram[(j, j)]).sqrt();
                if (a - b).abs() > 1e-10 * scale {
                    return Err(CausalError::Data(format!(
                        "Gram matrix not symmetric at ({i}, {j}): {a} vs {b}"
                    )));
                }
            }
        }
        Ok(())
    }

    /// The problem of a design `x` (column-major n × p, used exactly as given: no centering or
    /// scaling) and response `y`: G = XᵀX/n, c = Xᵀy/n, yy = yᵀy/n.
    ///
    /// # Errors
    /// [`CausalError::Data`] on length mismatch, n = 0, non-finite values or a zero column.
    pub fn from_data(x: &[f64], n: usize, p: usize, y: &[f64]) -> Result<Self> {
        if n == 0 || x.len() != n * p || y.len() != n {
            return Err(CausalError::Data(format!(
                "design has {} values and y {} for n = {n}, p = {p}",
                x.len(),
                y.len()
            )));
        }
        if x.iter().chain(y).any(|v| !v.is_finite()) {
            return Err(CausalError::Data(
                "design or y has a non-finite value".into(),
            ));
        }
        let mut g = crate::data::gram(x, n, p);
        g /= n as f64;
        for i in 0..p {
            for j in 0..i {
                let v = 0.5 * (g[(i, j)] + g[(j, i)]);
                g[(i, j)] = v;
                g[(j, i)] = v;
            }
        }
        let c = (0..p)
            .map(|j| {
                x[j * n..(j + 1) * n]
                    .iter()
                    .zip(y)
                    .map(|(a, b)| a * b)
                    .sum::<f64>()
                    / n as f64
            })
            .collect();
        let yy = y.iter().map(|v| v * v).sum::<f64>() / n as f64;
        GramProblem::new(g, c, yy)
    }

    /// Number of features p.
    pub fn p(&self) -> usize {
        self.xty.len()
    }
    /// G = XᵀX/n.
    pub fn gram(&self) -> &DMatrix<f64> {
        &self.gram
    }
    /// c = Xᵀy/n.
    pub fn xty(&self) -> &[f64] {
        &self.xty
    }
    /// yy = yᵀy/n.
    pub fn yty(&self) -> f64 {
        self.yty
    }
    /// λ_max = ‖c‖_∞, the smallest λ at which β = 0 is optimal.
    pub fn lambda_max(&self) -> f64 {
        self.xty.iter().fold(0.0f64, |a, &b| a.max(b.abs()))
    }

    /// The gradient h = c − Gβ = Xᵀ(y − Xβ)/n.
    ///
    /// # Panics
    /// If `beta.len() != p` (caller invariant).
    #[inline(always)]
    pub fn gradient(&self, beta: &[f64]) -> Vec<f64> {
        assert_eq!(beta.len(), self.p(), "gradient: beta must have p entries");
        let p = self.p();
        let g = self.gram.as_slice();
        let mut h = self.xty.clone();
        for (j, &b) in beta.iter().enumerate() {
            if b != 0.0 {
                for (hi, gi) in h.iter_mut().zip(&g[j * p..(j + 1) * p]) {
                    *hi -= b * gi;
                }
            }
        }
        h
    }

    /// The objective P(β) = (1/2n)‖y − Xβ‖² + λ‖β‖₁.
    pub fn objective(&self, beta: &[f64], lambda: f64) -> f64 {
        let h = self.gradient(beta);
        let (bc, bh, l1) = dots(beta, &self.xty, &h);
        0.5 * (self.yty - bc - bh).max(0.0) + lambda * l1
    }

    /// The duality gap at β (see the module docs); ≥ 0.
    pub fn duality_gap(&self, beta: &[f64], lambda: f64) -> f64 {
        let h = self.gradient(beta);
        let dn = h.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
        gap_from(self.yty, beta, &self.xty, &h, dn, lambda)
    }

    /// The largest KKT violation at β: for β_j = 0, max(0, |h_j| − λ); for β_j ≠ 0,
    /// |h_j − λ·sign(β_j)|.
    pub fn kkt_violation(&self, beta: &[f64], lambda: f64) -> f64 {
        let h = self.gradient(beta);
        beta.iter()
            .zip(&h)
            .map(|(&b, &hj)| {
                if b == 0.0 {
                    (hj.abs() - lambda).max(0.0)
                } else {
                    (hj - lambda * b.signum()).abs()
                }
            })
            .fold(0.0, f64::max)
    }
}

#[inline(always)]
fn dots(beta: &[f64], c: &[f64], h: &[f64]) -> (f64, f64, f64) {
    let (mut bc, mut bh, mut l1) = (0.0, 0.0, 0.0);
    for j in 0..beta.len() {
        let b = beta[j];
        if b != 0.0 {
            bc += b * c[j];
            bh += b * h[j];
            l1 += b.abs();
        }
    }
    (bc, bh, l1)
}

/// Brings the entries of h outside the strong set from β = `synced` to the current β
/// (h_i −= Σ_k G_ik (β_k − synced_k)), then `synced` = β.
#[inline(always)]
fn sync_off_strong(
    g: &[f64],
    p: usize,
    in_strong: &[bool],
    beta: &[f64],
    synced: &mut [f64],
    h: &mut [f64],
) {
    for k in 0..p {
        let delta = beta[k] - synced[k];
        if delta != 0.0 {
            for ((hi, gi), &s) in h.iter_mut().zip(&g[k * p..(k + 1) * p]).zip(in_strong) {
                if !s {
                    *hi -= delta * gi;
                }
            }
            synced[k] = beta[k];
        }
    }
}

/// Duality gap from the maintained quantities; `dn` is ‖h‖_∞ over the features considered.
#[inline(always)]
fn gap_from(yy: f64, beta: &[f64], c: &[f64], h: &[f64], dn: f64, lambda: f64) -> f64 {
    let (bc, bh, l1) = dots(beta, c, h);
    let rr = (yy - bc - bh).max(0.0);
    let ry = yy - bc;
    let (s, mut gap) = if dn > lambda {
        let s = lambda / dn;
        (s, 0.5 * rr * (1.0 + s * s))
    } else {
        (1.0, rr)
    };
    gap += lambda * l1 - s * ry;
    gap.max(0.0)
}

/// Solver settings (from [`LassoValidParams`] or [`SolverOptions::new`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    tol: f64,
    max_sweeps: usize,
    screening: bool,
}

impl SolverOptions {
    /// `tol`: duality-gap tolerance relative to yy (0 < tol < 1); `max_sweeps` ≥ 1 per λ;
    /// `screening`: strong rule with KKT re-adds (false = sweep every feature).
    ///
    /// # Errors
    /// [`CausalError::InvalidParam`] naming `tol` or `max_sweeps`.
    pub fn new(tol: f64, max_sweeps: usize, screening: bool) -> Result<Self> {
        if !(tol > 0.0 && tol < 1.0) {
            return Err(CausalError::InvalidParam {
                name: "tol",
                value: tol.to_string(),
                allowed: "0 < tol < 1".into(),
            });
        }
        if max_sweeps == 0 {
            return Err(CausalError::InvalidParam {
                name: "max_sweeps",
                value: "0".into(),
                allowed: ">= 1".into(),
            });
        }
        Ok(SolverOptions {
            tol,
            max_sweeps,
            screening,
        })
    }
}

impl From<&LassoValidParams> for SolverOptions {
    fn from(p: &LassoValidParams) -> Self {
        SolverOptions {
            tol: p.tol(),
            max_sweeps: p.max_sweeps(),
            screening: p.screening(),
        }
    }
}

/// The solutions along a λ path (in the order of the given λ).
#[derive(Debug, Clone, PartialEq)]
pub struct PathSolution {
    /// The λ values.
    pub lambdas: Vec<f64>,
    /// β(λ_k), one p-vector per λ.
    pub coefs: Vec<Vec<f64>>,
    /// Duality gap reached at each λ (absolute, 1/n scaling).
    pub gaps: Vec<f64>,
    /// Coordinate-descent sweeps spent at each λ.
    pub sweeps: Vec<usize>,
    /// Whether gap ≤ tol·yy was reached within `max_sweeps`.
    pub converged: Vec<bool>,
    /// Features re-added by the KKT check at each λ (strong-rule misses).
    pub kkt_readds: Vec<usize>,
}

/// Solves the Lasso at every λ of `lambdas` with warm starts (the order is kept; a
/// decreasing sequence is what makes warm starts and the strong rule effective).
///
/// # Complexity
/// O(p·|A|) per λ for the exact gradient refresh (|A| nonzero coefficients), O(|S|) per
/// coordinate change (S the strong set), O(p) per moved coefficient at each KKT check and
/// O(|A|³) per active-set solve; no pass over the data (that was paid once for G).
///
/// # Errors
/// [`CausalError::InvalidParam`] (`lambdas`) if a λ is not finite and > 0.
///
/// ```
/// use adacred_causal::lasso::{GramProblem, SolverOptions, solve_path};
/// // two orthonormal-ish features: the Lasso is the soft threshold of c
/// let g = nalgebra::DMatrix::identity(2, 2);
/// let prob = GramProblem::new(g, vec![0.8, -0.3], 1.0).unwrap();
/// let sol = solve_path(&prob, &[0.5, 0.1], &SolverOptions::new(1e-12, 100, true).unwrap()).unwrap();
/// assert!((sol.coefs[0][0] - 0.3).abs() < 1e-12 && sol.coefs[0][1] == 0.0);
/// assert!((sol.coefs[1][1] + 0.2).abs() < 1e-12);
/// ```
pub fn solve_path(
    problem: &GramProblem,
    lambdas: &[f64],
    opts: &SolverOptions,
) -> Result<PathSolution> {
    solve_path_at(Dispatch::Best, problem, lambdas, opts)
}

/// The instruction set the path solver is compiled for at run time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Dispatch {
    /// The widest the CPU has (AVX2 + FMA where present, detected once by `pulp`).
    Best,
    /// The build's baseline (SSE2 on x86-64), for the tests that compare the levels.
    #[cfg(test)]
    Baseline,
}

/// [`solve_path`] at a chosen instruction set. The loops are elementwise (h_i −= δ·G_ij, no
/// fused multiply-add: Rust never contracts `a - b * c`) or sequential reductions, so every
/// level gives the same bits; the wider one only does more entries per instruction.
pub(crate) fn solve_path_at(
    level: Dispatch,
    problem: &GramProblem,
    lambdas: &[f64],
    opts: &SolverOptions,
) -> Result<PathSolution> {
    struct Op<'a>(&'a GramProblem, &'a [f64], &'a SolverOptions);
    impl pulp::WithSimd for Op<'_> {
        type Output = Result<PathSolution>;
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _: S) -> Self::Output {
            // inlined into pulp's `#[target_feature]` frame: its loops are vectorized for S
            solve_path_body(self.0, self.1, self.2)
        }
    }
    match level {
        Dispatch::Best => pulp::Arch::new().dispatch(Op(problem, lambdas, opts)),
        #[cfg(test)]
        Dispatch::Baseline => solve_path_body(problem, lambdas, opts),
    }
}

#[inline(always)]
fn solve_path_body(
    problem: &GramProblem,
    lambdas: &[f64],
    opts: &SolverOptions,
) -> Result<PathSolution> {
    if let Some((i, l)) = lambdas
        .iter()
        .enumerate()
        .find(|(_, l)| !(l.is_finite() && **l > 0.0))
    {
        return Err(CausalError::InvalidParam {
            name: "lambdas",
            value: format!("[{i}] = {l}"),
            allowed: "finite and > 0".into(),
        });
    }
    let p = problem.p();
    let g = problem.gram.as_slice();
    let c = &problem.xty;
    let yy = problem.yty;
    let tol_abs = opts.tol * yy;
    let mut beta = vec![0.0; p];
    let mut synced = vec![0.0; p];
    let mut in_strong = vec![false; p];
    let mut face = FaceChol::new(p);
    let mut strong: Vec<usize> = Vec::with_capacity(p);
    let mut lambda_prev = problem
        .lambda_max()
        .max(lambdas.first().copied().unwrap_or(0.0));
    let k = lambdas.len();
    let mut out = PathSolution {
        lambdas: lambdas.to_vec(),
        coefs: Vec::with_capacity(k),
        gaps: Vec::with_capacity(k),
        sweeps: Vec::with_capacity(k),
        converged: Vec::with_capacity(k),
        kkt_readds: Vec::with_capacity(k),
    };
    for &lam in lambdas {
        // Exact gradient at the warm start (removes drift of the incremental updates).
        let mut h = problem.gradient(&beta);
        // h is exact on every feature here. During the sweeps only the strong set's entries
        // follow each coordinate change (O(|S|), not O(p)); the others are exact at `synced`
        // and are brought to the current β before every KKT check (O(p) per moved
        // coefficient, once, instead of O(p) per change).
        synced.copy_from_slice(&beta);
        strong.clear();
        let thr = 2.0 * lam - lambda_prev;
        for j in 0..p {
            in_strong[j] = !opts.screening || beta[j] != 0.0 || h[j].abs() >= thr;
            if in_strong[j] {
                strong.push(j);
            }
        }
        let mut sweeps = 0usize;
        let mut readds = 0usize;
        let mut converged = false;
        let mut gap;
        let mut next_newton = NEWTON_FIRST_SWEEP;
        // The warm start's face first: at the dense end of the path consecutive λ share their
        // support and signs, so one solve on it lands on β(λ) and the sweeps only confirm it,
        // instead of two sweeps of p-long column updates first (at d = 500, cv: 57% fewer
        // coordinate changes in all). With no support it returns at once.
        if active_set_step(problem, &mut face, &mut beta, &mut h, lam) {
            synced.copy_from_slice(&beta);
        }
        loop {
            let mut changed = false;
            for &j in &strong {
                let gjj = g[j * p + j];
                let bj = beta[j];
                let z = h[j] + gjj * bj;
                let nb = if z > lam {
                    (z - lam) / gjj
                } else if z < -lam {
                    (z + lam) / gjj
                } else {
                    0.0
                };
                if nb != bj {
                    let delta = nb - bj;
                    beta[j] = nb;
                    let gj = &g[j * p..(j + 1) * p];
                    if 2 * strong.len() >= p {
                        // a strong set of half the features or more: the contiguous update
                        // of every entry is cheaper than the gather, and keeps them all exact
                        for (hi, gi) in h.iter_mut().zip(gj) {
                            *hi -= delta * gi;
                        }
                        // the other entries are now exact at synced_j + delta (= nb when
                        // they were in step before)
                        synced[j] = if synced[j] == bj {
                            nb
                        } else {
                            synced[j] + delta
                        };
                    } else {
                        for &i in &strong {
                            h[i] -= delta * gj[i];
                        }
                    }
                    changed = true;
                }
            }
            sweeps += 1;
            let dn = strong.iter().fold(0.0f64, |a, &j| a.max(h[j].abs()));
            gap = gap_from(yy, &beta, c, &h, dn, lam);
            if gap <= tol_abs || !changed {
                // Strong-set subproblem solved: KKT check of the screened-out features.
                sync_off_strong(g, p, &in_strong, &beta, &mut synced, &mut h);
                let before = strong.len();
                for j in 0..p {
                    if !in_strong[j] && h[j].abs() > lam {
                        in_strong[j] = true;
                        strong.push(j);
                    }
                }
                if strong.len() == before {
                    converged = gap <= tol_abs;
                    if !converged {
                        // No coordinate moves but the gap is above tol: rounding floor.
                        h = problem.gradient(&beta);
                        let dn = h.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
                        gap = gap_from(yy, &beta, c, &h, dn, lam);
                        converged = gap <= tol_abs.max(1e-13 * yy);
                    }
                    break;
                }
                readds += strong.len() - before;
                strong.sort_unstable();
                continue;
            }
            if sweeps >= opts.max_sweeps {
                break;
            }
            if sweeps == next_newton {
                next_newton = next_newton.saturating_mul(2);
                if active_set_step(problem, &mut face, &mut beta, &mut h, lam) {
                    // it set h to the exact gradient at its β
                    synced.copy_from_slice(&beta);
                }
            }
        }
        if !gap.is_finite() {
            return Err(numerical(format!(
                "duality gap is not finite at lambda = {lam}"
            )));
        }
        out.coefs.push(beta.clone());
        out.gaps.push(gap);
        out.sweeps.push(sweeps);
        out.converged.push(converged);
        out.kkt_readds.push(readds);
        lambda_prev = lam;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orthogonal_design_is_soft_threshold() {
        let g = DMatrix::identity(3, 3);
        let prob = GramProblem::new(g, vec![0.9, -0.4, 0.05], 1.0).unwrap();
        let lams = [0.9, 0.5, 0.2, 0.01];
        let sol = solve_path(&prob, &lams, &SolverOptions::new(1e-14, 10, true).unwrap()).unwrap();
        for (k, &l) in lams.iter().enumerate() {
            for (j, &cj) in prob.xty().iter().enumerate() {
                let want = cj.signum() * (cj.abs() - l).max(0.0);
                assert!((sol.coefs[k][j] - want).abs() < 1e-14);
            }
            assert!(sol.converged[k]);
        }
    }

    #[test]
    fn a_shared_face_is_solved_before_the_first_sweep() {
        // 20 equicorrelated features (ρ = 0.6), every one in the model with alternating signs:
        // at these small λ the solution keeps the full support and its signs, so from the
        // second λ on the warm start's face is the solution's face. The active-set solve made
        // before any sweep lands on β(λ), and one sweep confirms it (sweeping first, the solve
        // would come after two sweeps: 3 per λ)
        let p = 20;
        let g = DMatrix::from_fn(p, p, |i, j| if i == j { 1.0 } else { 0.6 });
        let beta_true: Vec<f64> = (0..p)
            .map(|j| if j % 2 == 0 { 0.5 } else { -0.4 })
            .collect();
        let c: Vec<f64> = (0..p)
            .map(|i| (0..p).map(|j| g[(i, j)] * beta_true[j]).sum())
            .collect();
        // yy = 3 > βᵀGβ = 2.24: a residual variance of 0.76, as data could give
        let prob = GramProblem::new(g, c, 3.0).unwrap();
        let lams = [0.02, 0.015, 0.01, 0.005];
        let o = SolverOptions::new(1e-12, 1000, true).unwrap();
        let sol = solve_path(&prob, &lams, &o).unwrap();
        assert!(sol.converged.iter().all(|&c| c));
        for (k, beta) in sol.coefs.iter().enumerate() {
            assert!(
                beta.iter().zip(&beta_true).all(|(b, t)| b * t > 0.0),
                "λ {}: full support, true signs",
                lams[k]
            );
        }
        assert!(sol.sweeps[0] > 1, "the cold start needs sweeps");
        assert_eq!(
            &sol.sweeps[1..],
            &[1, 1, 1],
            "one confirming sweep per warm λ"
        );
        // and β(λ) is the face's closed form G⁻¹(c − λ·s): the face solve is exact to rounding
        // (κ(G) = 31), so 1e-9 is far above rounding (the 1e-12 gap alone would only bound the
        // error by √(2·gap/λ_min(G)) ≈ 4e-6)
        let s: Vec<f64> = beta_true.iter().map(|b| b.signum()).collect();
        for (k, &lam) in lams.iter().enumerate() {
            let mut x: Vec<f64> = prob
                .xty()
                .iter()
                .zip(&s)
                .map(|(c, s)| c - lam * s)
                .collect();
            let idx: Vec<usize> = (0..p).collect();
            assert!(spd_solve_sub(prob.gram().as_slice(), p, &idx, &mut x));
            for (b, want) in sol.coefs[k].iter().zip(&x) {
                assert!((b - want).abs() < 1e-9, "λ {lam}: {b} vs {want}");
            }
        }
    }

    #[test]
    fn face_factor_updates_match_a_fresh_solve() {
        // AR(1) correlation ρ = 0.7: condition number ≈ 5.7, so a solve's relative error is
        // ~1e-15; 1e-11 covers the rounding of a dozen rank-one updates and appends
        let p = 12;
        let g = DMatrix::from_fn(p, p, |i, j| 0.7f64.powi((i as i32 - j as i32).abs()));
        let mut face = FaceChol::new(p);
        let faces: [&[usize]; 4] = [
            &[0, 1, 2, 5, 7],
            &[1, 2, 3, 5, 7, 9, 11],
            &[2, 9],
            &[0, 2, 4, 6, 8, 9, 10],
        ];
        for want in faces {
            assert!(face.sync(g.as_slice(), p, want));
            let mut got_set = face.idx.clone();
            got_set.sort_unstable();
            assert_eq!(got_set, want);
            let b: Vec<f64> = face.idx.iter().map(|&j| 1.0 + j as f64).collect();
            let mut x = b.clone();
            assert!(face.solve(&mut x));
            let s = face.idx.len();
            let gs = DMatrix::from_fn(s, s, |a, c| g[(face.idx[a], face.idx[c])]);
            let want_x = gs
                .cholesky()
                .unwrap()
                .solve(&nalgebra::DVector::from_vec(b));
            for a in 0..s {
                assert!(
                    (x[a] - want_x[a]).abs() < 1e-11,
                    "{want:?}: {} vs {}",
                    x[a],
                    want_x[a]
                );
            }
        }
        // a duplicated feature makes G_FF singular: refused, factor dropped
        let mut g2 = DMatrix::identity(3, 3);
        g2[(0, 1)] = 1.0;
        g2[(1, 0)] = 1.0;
        let mut f2 = FaceChol::new(3);
        assert!(!f2.sync(g2.as_slice(), 3, &[0, 1, 2]));
        assert!(f2.idx.is_empty());
    }

    #[test]
    fn every_dispatch_level_gives_the_same_path_bits() {
        // 80 correlated features (equicorrelation 0.5 plus an AR(1) part), y loaded on a dozen:
        // down to 1e-3·λ_max nearly every feature enters, so the path runs the gathered and
        // the contiguous updates, the KKT syncs and the active-set steps; each level must give
        // the same bits (elementwise loops, sequential reductions, no fused multiply-add)
        let p = 80;
        let g = DMatrix::from_fn(p, p, |i, j| {
            if i == j {
                1.0
            } else {
                0.5 + 0.3 * 0.8f64.powi((i as i32 - j as i32).abs())
            }
        });
        let beta_true: Vec<f64> = (0..p)
            .map(|j| {
                if j % 7 == 0 {
                    0.3 - 0.05 * j as f64 / 7.0
                } else {
                    0.0
                }
            })
            .collect();
        let c: Vec<f64> = (0..p)
            .map(|i| {
                (0..p).map(|j| g[(i, j)] * beta_true[j]).sum::<f64>() + 0.01 * (i as f64).sin()
            })
            .collect();
        let prob = GramProblem::new(g, c, 1.0).unwrap();
        let lmax = prob.lambda_max();
        let lams: Vec<f64> = (0..40)
            .map(|k| lmax * 1e-3f64.powf(k as f64 / 39.0))
            .collect();
        let o = SolverOptions::new(1e-12, 1000, true).unwrap();
        let best = solve_path_at(Dispatch::Best, &prob, &lams, &o).unwrap();
        let base = solve_path_at(Dispatch::Baseline, &prob, &lams, &o).unwrap();
        assert_eq!(best, base);
        let last = best.coefs.last().unwrap();
        assert!(
            last.iter().filter(|b| **b != 0.0).count() * 2 >= p,
            "dense tail reached"
        );
        assert!(
            best.sweeps.iter().any(|&s| s > NEWTON_FIRST_SWEEP),
            "active-set steps ran"
        );
    }

    #[test]
    fn rejects_bad_input() {
        assert!(GramProblem::new(DMatrix::zeros(2, 2), vec![0.0, 0.0], 1.0).is_err());
        assert!(GramProblem::new(DMatrix::identity(2, 2), vec![0.0], 1.0).is_err());
        let prob = GramProblem::new(DMatrix::identity(1, 1), vec![0.5], 1.0).unwrap();
        let o = SolverOptions::new(1e-8, 10, true).unwrap();
        assert!(solve_path(&prob, &[0.1, f64::NAN], &o).is_err());
        assert!(solve_path(&prob, &[0.0], &o).is_err());
        assert!(SolverOptions::new(0.0, 1, true).is_err());
    }
}
