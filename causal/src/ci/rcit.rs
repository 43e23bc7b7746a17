//! RCoT: a nonlinear CI test in O(n) with random Fourier features (Strobl, Zhang & Visweswaran
//! 2019, "Approximate kernel-based conditional independence tests for fast non-parametric
//! causal discovery", J. Causal Inference; the RCoT variant of their R package `RCIT`).
//!
//! Steps, for standardized X, Y, Z:
//! 1. random Fourier features of the Gaussian kernel (Rahimi & Recht 2007):
//!    f(u) = √2 cos(Wu/σ + b), W ~ N(0, 1), b ~ U(0, 2π), σ = median pairwise distance on the
//!    first `bandwidth_rows` rows; `num_features_xy` features for X and for Y,
//!    `num_features_z` for Z; every feature column standardized;
//! 2. ridge regression (λ = `ridge`) of the X and Y features on the Z features; residuals
//!    R_x, R_y (with Z = ∅ the centered features themselves);
//! 3. statistic S = n ‖R_xᵀR_y / n‖²_F;
//! 4. null: S ≈ Σ_k λ_k χ²_1 with λ_k the eigenvalues of the covariance of the products
//!    vec(R_x,i ⊗ R_y,i) (row i of each), approximated by the **Hall–Buckley–Eagleson** three-moment
//!    chi-square (match the mean Σλ, variance 2Σλ², third cumulant 8Σλ³ by a scaled, shifted
//!    χ²_ν with ν = 8(2Σλ²)³ / (8Σλ³)²). Why HBE: it is closed-form (no root finding), it is
//!    one of the approximations RCoT ships, and Bodenham & Adams (2016, Stat. Comput.) find it
//!    accurate to a few percent relative error at the 0.05 / 0.01 tail levels that CI-based
//!    structure search uses, close to Lindsay–Pilla–Basak at a fraction of the cost; the
//!    calibration test (`tests/ci_rcit.rs`) checks the type-I error rate.
//!
//! Seeding: every variable's feature weights come from `ChaCha8Rng` seeded by
//! (`seed`, role, variable), and the phases of Z from the sorted Z set, so the same variable gets
//! the same features in every query. X/Y and the order of Z are canonicalized first, which makes
//! the result exactly symmetric in X and Y and invariant to the order of Z.

use nalgebra::{DMatrix, DMatrixView, SymmetricEigen};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal, Uniform};
use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::ci::checks::{check_full_conditional_query, check_query};
use crate::ci::{CiResult, CiTest};
use crate::data::{LaggedData, gram};
use crate::error::{CausalError, Result};
use crate::var::{Node, Var};

/// Parameters of [`Rcit`].
///
/// | field             | default | purpose                                   | range        |
/// |-------------------|---------|-------------------------------------------|--------------|
/// | `num_features_xy` | 5       | Fourier features for X and for Y          | 1..=50       |
/// | `num_features_z`  | 100     | Fourier features for Z                    | 1..=2000     |
/// | `seed`            | 0       | seed of all random features               | any          |
/// | `bandwidth_rows`  | 500     | rows used for the median-distance σ       | ≥ 2          |
/// | `ridge`           | 1e-10   | ridge λ of the regression on Z features   | 0 ≤ λ < 1    |
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RcitParams {
    /// Fourier features for X and for Y (RCoT's `num_f2`).
    pub num_features_xy: usize,
    /// Fourier features for Z (RCoT's `num_f`).
    pub num_features_z: usize,
    /// Seed of the random features.
    pub seed: u64,
    /// Rows (from the start) used to compute the median-distance bandwidth.
    pub bandwidth_rows: usize,
    /// Ridge added to the (unit-diagonal) feature covariance of Z.
    pub ridge: f64,
}

impl Default for RcitParams {
    fn default() -> Self {
        RcitParams {
            num_features_xy: 5,
            num_features_z: 100,
            seed: 0,
            bandwidth_rows: 500,
            ridge: 1e-10,
        }
    }
}

impl RcitParams {
    /// Validates the parameters.
    ///
    /// # Errors
    /// `InvalidParam` naming the field and its allowed range (see the table).
    pub fn check(&self) -> Result<()> {
        let bad = |name: &'static str, value: String, allowed: &str| {
            Err(CausalError::InvalidParam {
                name,
                value,
                allowed: allowed.into(),
            })
        };
        if !(1..=50).contains(&self.num_features_xy) {
            return bad(
                "num_features_xy",
                self.num_features_xy.to_string(),
                "1..=50",
            );
        }
        if !(1..=2000).contains(&self.num_features_z) {
            return bad(
                "num_features_z",
                self.num_features_z.to_string(),
                "1..=2000",
            );
        }
        if self.bandwidth_rows < 2 {
            return bad("bandwidth_rows", self.bandwidth_rows.to_string(), ">= 2");
        }
        if !(0.0..1.0).contains(&self.ridge) {
            return bad("ridge", self.ridge.to_string(), "0 <= ridge < 1");
        }
        Ok(())
    }
}

/// The RCoT random-Fourier-feature CI test (module docs: algorithm, null, seeding).
///
/// ```
/// use adacred_causal::{CiTest, LaggedData, Rcit, RcitParams, Var};
/// // y = x² (zero linear correlation with symmetric x): RCoT detects it.
/// let n = 400;
/// let x: Vec<f64> = (0..n).map(|i| (i as f64 / n as f64) * 4.0 - 2.0).collect();
/// let y: Vec<f64> = x.iter().map(|v| v * v).collect();
/// let data = LaggedData::new(vec![Var::g(0, -1), Var::g(0, 0)], [x, y].concat(),
///     vec![0; n], 1, 0, None).unwrap();
/// let rcit = Rcit::new(&data, RcitParams::default()).unwrap();
/// assert!(rcit.test(Var::g(0, -1), Var::g(0, 0), &[]).unwrap().p_value < 1e-6);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Rcit {
    vars: Vec<Var>,
    /// Standardized columns (None = constant column).
    cols: Vec<Option<Vec<f64>>>,
    n: usize,
    params: RcitParams,
}

/// Smallest sample size RCoT accepts.
pub const RCIT_MIN_N: usize = 10;

fn var_code(v: Var) -> u64 {
    let (kind, idx) = match v.node {
        Node::Latent(i) => (1u64, i as u64),
        Node::Action(k) => (2, k as u64),
        Node::Reward => (3, 0),
    };
    (kind << 60) ^ (idx << 20) ^ (v.time as u64 & 0xF_FFFF)
}

fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn rng_for(seed: u64, role: u64, key: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(mix(
        mix(seed ^ 0x9E37_79B9_7F4A_7C15).wrapping_add(role) ^ mix(key)
    ))
}

/// Median pairwise Euclidean distance over the first `rows` rows of the columns.
fn median_distance(cols: &[&[f64]], rows: usize) -> f64 {
    let r = rows.min(cols[0].len());
    let mut d = Vec::with_capacity(r * (r - 1) / 2);
    for i in 0..r {
        for j in 0..i {
            let s: f64 = cols.iter().map(|c| (c[i] - c[j]) * (c[i] - c[j])).sum();
            d.push(s.sqrt());
        }
    }
    if d.is_empty() {
        return 1.0;
    }
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
    if *m > 0.0 { *m } else { 1.0 }
}

/// Standardizes columns of an n × k column-major matrix in place (zero-variance → all zeros).
fn standardize_columns(m: &mut [f64], n: usize) {
    for c in m.chunks_mut(n) {
        let mean = c.iter().sum::<f64>() / n as f64;
        let var = c.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64;
        let inv = if var > 0.0 { 1.0 / var.sqrt() } else { 0.0 };
        for v in c.iter_mut() {
            *v = (*v - mean) * inv;
        }
    }
}

/// Hall–Buckley–Eagleson upper tail of Σ λ_k χ²_1 at `x`.
pub(crate) fn hbe_sf(lambdas: &[f64], x: f64) -> Result<f64> {
    let k1: f64 = lambdas.iter().sum();
    let k2: f64 = 2.0 * lambdas.iter().map(|l| l * l).sum::<f64>();
    let k3: f64 = 8.0 * lambdas.iter().map(|l| l * l * l).sum::<f64>();
    if !(k1 > 0.0 && k2 > 0.0 && k3 > 0.0) {
        // Degenerate null (no residual variation): S is 0 too; no evidence against H0.
        return Ok(1.0);
    }
    let nu = 8.0 * k2.powi(3) / (k3 * k3);
    let xs = (2.0 * nu / k2).sqrt() * (x - k1) + nu;
    if xs <= 0.0 {
        return Ok(1.0);
    }
    let chi = ChiSquared::new(nu)
        .map_err(|e| CausalError::Numerical(format!("HBE chi-square with nu = {nu}: {e}")))?;
    Ok(chi.sf(xs).clamp(0.0, 1.0))
}

impl Rcit {
    /// Builds the test: validates `params` and stores standardized copies of all columns
    /// (O(n p) memory, so the type owns its data and can be boxed as `dyn CiTest`).
    ///
    /// # Errors
    /// As [`RcitParams::check`]; `Data` if n < [`RCIT_MIN_N`].
    pub fn new(data: &LaggedData, params: RcitParams) -> Result<Self> {
        params.check()?;
        let n = data.n();
        if n < RCIT_MIN_N {
            return Err(CausalError::Data(format!(
                "rcit needs n >= {RCIT_MIN_N} transitions, have n = {n}"
            )));
        }
        let cols = (0..data.p())
            .map(|j| {
                let c = data.col(j);
                if c.iter().all(|&v| v == c[0]) {
                    None
                } else {
                    let mut s = c.to_vec();
                    standardize_columns(&mut s, n);
                    Some(s)
                }
            })
            .collect();
        Ok(Rcit {
            vars: data.columns().to_vec(),
            cols,
            n,
            params,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &RcitParams {
        &self.params
    }

    fn column(&self, v: Var) -> Result<&[f64]> {
        let j =
            self.vars
                .iter()
                .position(|&c| c == v)
                .ok_or_else(|| CausalError::UnknownVariable {
                    var: v,
                    why: "not a column of the data of this RCIT test".into(),
                })?;
        self.cols[j].as_deref().ok_or_else(|| {
            CausalError::Data(format!(
                "column {v} is constant (zero variance): rcit cannot test it"
            ))
        })
    }

    /// n × F standardized Fourier features of the variables `vs` (weights per variable).
    fn features(&self, vs: &[Var], f: usize, role: u64) -> Result<Vec<f64>> {
        let n = self.n;
        let cols: Vec<&[f64]> = vs.iter().map(|&v| self.column(v)).collect::<Result<_>>()?;
        let sigma = median_distance(&cols, self.params.bandwidth_rows);
        let weights: Vec<Vec<f64>> = vs
            .iter()
            .map(|&v| {
                let mut rng = rng_for(self.params.seed, role, var_code(v));
                (0..f).map(|_| StandardNormal.sample(&mut rng)).collect()
            })
            .collect();
        let set_key = vs.iter().fold(0x5EED_u64, |h, &v| mix(h ^ var_code(v)));
        let mut rng = rng_for(self.params.seed, role + 1, set_key);
        let phase = Uniform::new(0.0, std::f64::consts::TAU)
            .map_err(|e| CausalError::Numerical(format!("uniform phase: {e}")))?;
        let b: Vec<f64> = (0..f).map(|_| phase.sample(&mut rng)).collect();
        let mut out = vec![0.0; n * f];
        let mut arg = vec![0.0; n];
        let inv_sigma = 1.0 / sigma;
        for (k, chunk) in out.chunks_mut(n).enumerate() {
            arg.iter_mut().for_each(|a| *a = b[k]);
            for (c, w) in cols.iter().zip(&weights) {
                let wk = w[k] * inv_sigma;
                for (a, &x) in arg.iter_mut().zip(c.iter()) {
                    *a += wk * x;
                }
            }
            for (o, &a) in chunk.iter_mut().zip(&arg) {
                *o = std::f64::consts::SQRT_2 * a.cos();
            }
        }
        standardize_columns(&mut out, n);
        Ok(out)
    }
}

impl CiTest for Rcit {
    fn name(&self) -> &'static str {
        "rcit"
    }

    /// `statistic` = S, `effect` = ‖R_xᵀR_y/n‖_F / √(F_xy²), the root-mean-square
    /// cross-covariance of the residual features (0 in the population under H0; features are
    /// standardized, so it is on a correlation-like scale), `dof` = ν of the HBE approximation.
    fn test(&self, x: Var, y: Var, z: &[Var]) -> Result<CiResult> {
        check_query(x, y, z)?;
        for &v in [x, y].iter().chain(z) {
            self.column(v)?;
        }
        if self.n <= z.len() + 3 {
            return Err(CausalError::Data(format!(
                "rcit test of {x} _||_ {y} given |Z| = {} variables needs n >= {}, have n = {}",
                z.len(),
                z.len() + 4,
                self.n
            )));
        }
        let (x, y) = if x <= y { (x, y) } else { (y, x) };
        let mut zs = z.to_vec();
        zs.sort();
        let n = self.n;
        let nf = n as f64;
        let fxy = self.params.num_features_xy;
        let mut fx = self.features(&[x], fxy, 10)?;
        let mut fy = self.features(&[y], fxy, 10)?;
        if !zs.is_empty() {
            let fzn = self.params.num_features_z;
            let fz = self.features(&zs, fzn, 20)?;
            let mut czz = gram(&fz, n, fzn);
            czz /= nf;
            for i in 0..fzn {
                czz[(i, i)] += self.params.ridge.max(1e-12);
            }
            let chol = czz.cholesky().ok_or_else(|| {
                CausalError::Numerical(format!(
                    "rcit: the Fourier-feature covariance of Z = {} is not positive definite",
                    crate::ci::checks::fmt_set(&zs)
                ))
            })?;
            let fzv = DMatrixView::from_slice(&fz, n, fzn);
            for f in [&mut fx, &mut fy] {
                let fv = DMatrixView::from_slice(f, n, fxy);
                let czf = fzv.tr_mul(&fv) / nf;
                let beta = chol.solve(&czf);
                let fit = fzv * beta;
                for (o, p) in f.iter_mut().zip(fit.iter()) {
                    *o -= p;
                }
            }
        }
        let rx = DMatrixView::from_slice(&fx, n, fxy);
        let ry = DMatrixView::from_slice(&fy, n, fxy);
        let c = rx.tr_mul(&ry) / nf;
        let stat = nf * c.iter().map(|v| v * v).sum::<f64>();
        // Products res_x[:, a] * res_y[:, b] for all (a, b), then their (uncentered) covariance.
        let q = fxy * fxy;
        let mut prod = vec![0.0; n * q];
        for a in 0..fxy {
            for b in 0..fxy {
                let col = &mut prod[(a * fxy + b) * n..(a * fxy + b + 1) * n];
                for ((o, &u), &v) in col
                    .iter_mut()
                    .zip(rx.column(a).iter())
                    .zip(ry.column(b).iter())
                {
                    *o = u * v;
                }
            }
        }
        let mut cov: DMatrix<f64> = gram(&prod, n, q);
        cov /= nf;
        let eig = SymmetricEigen::new(cov).eigenvalues;
        let lmax = eig.iter().copied().fold(0.0, f64::max);
        let lambdas: Vec<f64> = eig.iter().copied().filter(|&l| l > 1e-12 * lmax).collect();
        let p = hbe_sf(&lambdas, stat)?;
        let k2: f64 = 2.0 * lambdas.iter().map(|l| l * l).sum::<f64>();
        let k3: f64 = 8.0 * lambdas.iter().map(|l| l * l * l).sum::<f64>();
        let nu = if k3 > 0.0 {
            8.0 * k2.powi(3) / (k3 * k3)
        } else {
            0.0
        };
        Ok(CiResult {
            statistic: stat,
            p_value: p,
            effect: (c.iter().map(|v| v * v).sum::<f64>() / q as f64).sqrt(),
            dof: nu,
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
    fn hbe_is_exact_for_equal_weights() {
        // Σ_{k=1}^{4} 1·χ²_1 = χ²_4 exactly; HBE reproduces it (ν = 4, no shift).
        let chi4 = ChiSquared::new(4.0).unwrap();
        for x in [0.5, 3.0, 9.49, 20.0] {
            let p = hbe_sf(&[1.0; 4], x).unwrap();
            assert!((p - chi4.sf(x)).abs() < 1e-12, "{x}: {p}");
        }
        // Scaling all weights by c scales the distribution: P(cS > cx) = P(S > x).
        let p1 = hbe_sf(&[0.5, 0.2, 0.1], 2.0).unwrap();
        let p2 = hbe_sf(&[5.0, 2.0, 1.0], 20.0).unwrap();
        assert!((p1 - p2).abs() < 1e-12);
        assert_eq!(hbe_sf(&[], 1.0).unwrap(), 1.0);
    }

    #[test]
    fn params_are_validated() {
        assert!(RcitParams::default().check().is_ok());
        let e = RcitParams {
            num_features_xy: 0,
            ..Default::default()
        }
        .check()
        .unwrap_err();
        assert!(e.to_string().contains("num_features_xy"));
        assert!(
            RcitParams {
                ridge: -1.0,
                ..Default::default()
            }
            .check()
            .is_err()
        );
    }
}
