//! The exact joint covariance of a linear-Gaussian SEM over a window of slices 0..=H, with
//! variables named by absolute time (`g3@4`, the notation of the unrolled DBN), so population
//! partial correlations can be compared query by query with d-separation on the unrolled graph.
//!
//! With u_t = (s_t, a_t), s_t = (g_t, r_t): Cov(s_t) = S_t with S_t = A S_{t-1} Aᵀ + Q;
//! Cov(s_t, s_u) = A^{t-u} S_u and Cov(s_t, a_u) = A^{t-u-1} B Σ_a for t > u; actions are
//! i.i.d. N(0, Σ_a) and independent of the past, so Cov(s_t, a_u) = 0 for t ≤ u.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::ci::partial_corr::CovEngine;
use crate::error::{CausalError, Result};
use crate::population::sem::LinearGaussianSem;
use crate::var::Var;

/// Largest window (slices 0..=H) a [`WindowCovariance`] may span.
pub const MAX_WINDOW_HORIZON: usize = 64;

/// How slice 0 of the window is distributed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WindowStart {
    /// s_0 ~ N(0, Σ), the stationary law: the window is a stretch of the stationary process
    /// (the unrolled graph with an infinite past marginalized out).
    Stationary,
    /// s_0 ~ N(0, diag(noise_g, noise_r)), independent: slice 0 is parentless, exactly the
    /// unrolled DAG that starts at time 0 (with a diagonal action covariance, zeros of the
    /// partial correlations coincide with d-separation there for generic weights).
    Roots,
}

/// Exact covariance of all variables g_i@t, a_k@t, r@t for t = 0..=H.
///
/// ```
/// use adacred_causal::{LinearGaussianSem, LinearGaussianSemData, Var};
/// use adacred_causal::population::{WindowCovariance, WindowStart};
/// // g0 → r with r → g0 (reward feedback) and g0 → g1: the E1 pattern of docs/THEORY.md.
/// let sem = LinearGaussianSem::new(LinearGaussianSemData {
///     g_to_g: vec![vec![0.0, 0.0], vec![0.7, 0.0]], a_to_g: vec![vec![]; 2],
///     r_to_g: vec![0.6, 0.0], g_to_r: vec![0.8, 0.0], a_to_r: vec![],
///     noise_g: vec![1.0, 1.0], noise_r: 1.0, action_cov: None,
/// }).unwrap();
/// let w = WindowCovariance::new(&sem, 3, WindowStart::Roots).unwrap();
/// // g1@1 is dependent on r@3 given g0@1 (path g1@1 ← g0@0 → r@1 → g0@2 → r@3) ...
/// let open = w.partial_correlation(Var::g(1, 1), Var::r(3), &[Var::g(0, 1)]).unwrap();
/// assert!(open.abs() > 1e-3);
/// // ... and adding r@1 blocks it.
/// let closed = w.partial_correlation(Var::g(1, 1), Var::r(3), &[Var::g(0, 1), Var::r(1)]).unwrap();
/// assert!(closed.abs() < 1e-12);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct WindowCovariance {
    engine: CovEngine,
    horizon: usize,
    start: WindowStart,
}

impl WindowCovariance {
    /// Builds the window covariance over slices 0..=`horizon`.
    ///
    /// Variable order: slice by slice, each slice g_0..g_{d-1}, a_0..a_{m-1}, r.
    ///
    /// # Errors
    /// `InvalidParam` if `horizon` > [`MAX_WINDOW_HORIZON`].
    pub fn new(sem: &LinearGaussianSem, horizon: usize, start: WindowStart) -> Result<Self> {
        if horizon > MAX_WINDOW_HORIZON {
            return Err(CausalError::InvalidParam {
                name: "horizon",
                value: horizon.to_string(),
                allowed: format!("0..={MAX_WINDOW_HORIZON}"),
            });
        }
        let (d, m) = (sem.d(), sem.m());
        let ds = d + 1;
        let sys = sem.augmented();
        let sa = sem.action_cov();
        let slices = horizon + 1;
        // S_t and the powers A^k.
        let mut s = Vec::with_capacity(slices);
        s.push(match start {
            WindowStart::Stationary => sem.stationary_covariance().clone(),
            WindowStart::Roots => sys.noise.clone(),
        });
        for t in 1..slices {
            let next = &sys.a * &s[t - 1] * sys.a.transpose() + &sys.q;
            s.push(0.5 * (&next + next.transpose()));
        }
        let mut pow = vec![DMatrix::<f64>::identity(ds, ds)];
        for k in 1..slices {
            let p = &sys.a * &pow[k - 1];
            pow.push(p);
        }
        let bsa = &sys.b * sa;
        // Per slice: s block (ds) then a block (m); stacked index.
        let w = ds + m;
        let mut j = DMatrix::zeros(slices * w, slices * w);
        for t in 0..slices {
            j.view_mut((t * w, t * w), (ds, ds)).copy_from(&s[t]);
            j.view_mut((t * w + ds, t * w + ds), (m, m)).copy_from(sa);
            for u in 0..t {
                let css = &pow[t - u] * &s[u];
                j.view_mut((t * w, u * w), (ds, ds)).copy_from(&css);
                j.view_mut((u * w, t * w), (ds, ds))
                    .copy_from(&css.transpose());
                let csa = &pow[t - u - 1] * &bsa;
                j.view_mut((t * w, u * w + ds), (ds, m)).copy_from(&csa);
                j.view_mut((u * w + ds, t * w), (m, ds))
                    .copy_from(&csa.transpose());
            }
        }
        // Reorder each slice to g.., a.., r.
        let mut vars = Vec::with_capacity(slices * w);
        let mut idx = Vec::with_capacity(slices * w);
        for t in 0..slices {
            let ti = t as i64;
            for i in 0..d {
                vars.push(Var::g(i, ti));
                idx.push(t * w + i);
            }
            for k in 0..m {
                vars.push(Var::a(k, ti));
                idx.push(t * w + ds + k);
            }
            vars.push(Var::r(ti));
            idx.push(t * w + d);
        }
        let mut cov = DMatrix::from_fn(vars.len(), vars.len(), |a, b| j[(idx[a], idx[b])]);
        cov = 0.5 * (&cov + cov.transpose());
        Ok(WindowCovariance {
            engine: CovEngine::new(vars, cov, None)?,
            horizon,
            start,
        })
    }

    /// H: the window spans slices 0..=H.
    pub fn horizon(&self) -> usize {
        self.horizon
    }
    /// How slice 0 is distributed.
    pub fn start(&self) -> WindowStart {
        self.start
    }
    /// All variables, slice by slice.
    pub fn variables(&self) -> &[Var] {
        self.engine.vars()
    }
    /// The joint covariance in [`Self::variables`] order.
    pub fn covariance(&self) -> &DMatrix<f64> {
        self.engine.cov()
    }
    /// The exact partial correlation ρ(X, Y | Z).
    ///
    /// # Errors
    /// `UnknownVariable` outside the window; `InvalidQuery` for overlapping sets.
    pub fn partial_correlation(&self, x: Var, y: Var, z: &[Var]) -> Result<f64> {
        self.engine.partial_corr(x, y, z)
    }

    pub(crate) fn engine(&self) -> &CovEngine {
        &self.engine
    }
}
