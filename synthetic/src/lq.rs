//! Linear-quadratic models read off a structure, and the latents an optimal LQR policy reads:
//! the numeric side of erratum E3 (docs/THEORY.md; "minimal for reward prediction ≠ read by the
//! optimal policy"), used by `adacred errata`, the proofs-tests and the teaching examples.
//!
//! The gain is the synthetic crate's DARE solution ([`crate::solve_dare`]).

use adacred_causal::Masks;
use nalgebra::DMatrix;

use crate::error::{Result, SynthError};

/// Discount of the E3 LQR problems.
pub const E3_DISCOUNT: f64 = 0.95;

/// The optimal gain K (m × d, a = −K g) of the discounted LQR problem
/// g_{t+1} = A g_t + B a_t + ε, stage cost gᵀQg + aᵀRa, discount γ (Bertsekas, *Dynamic
/// Programming and Optimal Control* I, §4.1), from [`crate::solve_dare`] (structure-preserving
/// doubling, residual < 1e-9).
///
/// If a latent cannot reach a costed latent, its column of K is 0 up to rounding
/// ([`gain_support`] thresholds relative to max |K|).
///
/// ```
/// use nalgebra::DMatrix;
/// use adacred_synthetic::lq::{gain_support, lqr_gain};
/// // g0 is costed and driven by the action; g1 is neither: K reads g0 alone
/// let a = DMatrix::from_row_slice(2, 2, &[0.5, 0.0, 0.0, 0.5]);
/// let b = DMatrix::from_row_slice(2, 1, &[1.0, 0.0]);
/// let q = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]);
/// let k = lqr_gain(&a, &b, &q, &DMatrix::identity(1, 1), 0.95).unwrap();
/// assert_eq!(gain_support(&k), vec![0]);
/// ```
///
/// # Errors
/// As [`crate::solve_dare`]: inconsistent shapes, m = 0, non-finite entries, a discount outside
/// (0, 1], R not positive definite, or no convergence.
pub fn lqr_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    discount: f64,
) -> Result<DMatrix<f64>> {
    Ok(crate::solve_dare(a, b, q, r, discount)?.gain)
}

/// The latents the gain reads: columns j with `max_k |K[k][j]| > 1e-9 · max(1, max |K|)`.
///
/// ```
/// use nalgebra::DMatrix;
/// let k = DMatrix::from_row_slice(1, 3, &[0.3, 0.0, 1e-12]);
/// assert_eq!(adacred_synthetic::gain_support(&k), vec![0]);
/// ```
pub fn gain_support(k: &DMatrix<f64>) -> Vec<usize> {
    let scale = k.amax().max(1.0);
    (0..k.ncols())
        .filter(|&j| k.column(j).amax() > 1e-9 * scale)
        .collect()
}

/// A linear-quadratic problem g' = A g + B a + ε, stage cost gᵀQg + aᵀRa.
#[derive(Debug, Clone, PartialEq)]
pub struct LqModel {
    /// A (d × d).
    pub a: DMatrix<f64>,
    /// B (d × m).
    pub b: DMatrix<f64>,
    /// Q (d × d, PSD).
    pub q: DMatrix<f64>,
    /// R (m × m, PD).
    pub r: DMatrix<f64>,
}

impl LqModel {
    /// The optimal gain at `discount` ([`lqr_gain`]).
    ///
    /// # Errors
    /// As [`lqr_gain`].
    pub fn gain(&self, discount: f64) -> Result<DMatrix<f64>> {
        lqr_gain(&self.a, &self.b, &self.q, &self.r, discount)
    }
}

/// The linear-quadratic model of a structure without r→g edges, as E3 uses it: A = W_gg with
/// weight 0.5 on self-loops and 0.4 elsewhere (rows scaled to absolute sum ≤ 0.9), B = W_ag
/// with weight 1, Q = diag(c_gr) (additive cost of the reward latents), R = I.
///
/// ```
/// use adacred_causal::Masks;
/// // g0 → g0 (weight 0.5) is driven by the action and costed; g1 is neither
/// let mut ms = Masks::empty(2, 1).unwrap();
/// ms.set_g_to_g(0, 0, true).unwrap();
/// ms.set_g_to_r(0, true).unwrap();
/// ms.set_a_to_g(0, 0, true).unwrap();
/// let lq = adacred_synthetic::e3_model(&ms).unwrap();
/// assert_eq!(lq.a[(0, 0)], 0.5);
/// assert_eq!(adacred_synthetic::gain_support(&lq.gain(0.95).unwrap()), vec![0]);
/// ```
///
/// # Errors
/// [`SynthError::NotApplicable`] if the masks have r→g edges or no action.
pub fn e3_model(masks: &Masks) -> Result<LqModel> {
    let (d, m) = (masks.d(), masks.m());
    if masks.has_reward_feedback() || m == 0 {
        return Err(SynthError::NotApplicable(
            "E3 models have no r→g edges and at least one action".into(),
        ));
    }
    let mut a = DMatrix::from_fn(d, d, |i, j| match (masks.g_to_g(i, j), i == j) {
        (false, _) => 0.0,
        (true, true) => 0.5,
        (true, false) => 0.4,
    });
    for i in 0..d {
        let s: f64 = a.row(i).iter().map(|x: &f64| x.abs()).sum();
        if s > 0.9 {
            a.row_mut(i).scale_mut(0.9 / s);
        }
    }
    let b = DMatrix::from_fn(d, m, |i, k| if masks.a_to_g(i, k) { 1.0 } else { 0.0 });
    let q = DMatrix::from_fn(
        d,
        d,
        |i, j| {
            if i == j && masks.g_to_r(i) { 1.0 } else { 0.0 }
        },
    );
    Ok(LqModel {
        a,
        b,
        q,
        r: DMatrix::identity(m, m),
    })
}

/// Autonomous latents: their weakly connected component of the g→g graph has no a→g edge, so
/// their dynamics are untouched by actions and do not feed any action-driven latent.
///
/// ```
/// use adacred_causal::Masks;
/// let mut ms = Masks::empty(3, 1).unwrap();
/// ms.set_a_to_g(0, 0, true).unwrap();
/// ms.set_g_to_g(1, 0, true).unwrap(); // g0 → g1: same component as the driven g0
/// assert_eq!(adacred_synthetic::autonomous(&ms), vec![false, false, true]);
/// ```
pub fn autonomous(masks: &Masks) -> Vec<bool> {
    let d = masks.d();
    let mut comp: Vec<usize> = (0..d).collect();
    fn find(c: &mut [usize], i: usize) -> usize {
        if c[i] != i {
            let r = find(c, c[i]);
            c[i] = r;
        }
        c[i]
    }
    for i in 0..d {
        for j in 0..d {
            if masks.g_to_g(i, j) {
                let (a, b) = (find(&mut comp, i), find(&mut comp, j));
                comp[a] = b;
            }
        }
    }
    let driven: Vec<usize> = (0..d)
        .filter(|&i| (0..masks.m()).any(|k| masks.a_to_g(i, k)))
        .map(|i| find(&mut comp, i))
        .collect();
    (0..d)
        .map(|i| !driven.contains(&find(&mut comp, i)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lqr_gain_matches_the_scalar_riccati_solution_and_rejects_bad_shapes() {
        // scalar: g' = 0.9 g + a, cost g² + a², γ = 1: P = 1 + 0.81P − 0.81P²/(1 + P)
        let one = |x: f64| DMatrix::from_element(1, 1, x);
        let k = lqr_gain(&one(0.9), &one(1.0), &one(1.0), &one(1.0), 1.0).unwrap();
        // closed form: P² − 0.81 P − 1 = 0 ⇒ P = (0.81 + √(0.81² + 4))/2, K = 0.9P/(1 + P)
        let p = (0.81 + (0.81f64 * 0.81 + 4.0).sqrt()) / 2.0;
        assert!((k[(0, 0)] - 0.9 * p / (1.0 + p)).abs() < 1e-10, "{k}");
        assert!(lqr_gain(&one(0.9), &DMatrix::zeros(2, 1), &one(1.0), &one(1.0), 1.0).is_err());
        assert!(lqr_gain(&one(0.9), &one(1.0), &one(1.0), &one(1.0), 0.0).is_err());
        assert_eq!(
            gain_support(&DMatrix::from_row_slice(1, 2, &[0.3, 0.0])),
            vec![0]
        );
    }

    #[test]
    fn e3_model_refuses_reward_feedback_and_no_action() {
        let mut ms = Masks::empty(2, 0).unwrap();
        assert!(e3_model(&ms).is_err());
        let mut fb = Masks::empty(2, 1).unwrap();
        fb.set_r_to_g(0, true).unwrap();
        assert!(e3_model(&fb).is_err());
        ms = Masks::empty(2, 1).unwrap();
        ms.set_g_to_g(0, 0, true).unwrap();
        ms.set_g_to_g(0, 1, true).unwrap();
        let lq = e3_model(&ms).unwrap();
        // row 0: 0.5 + 0.4 = 0.9, not scaled
        assert_eq!((lq.a[(0, 0)], lq.a[(0, 1)]), (0.5, 0.4));
    }
}
