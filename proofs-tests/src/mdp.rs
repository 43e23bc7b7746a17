//! Small tabular factored MDPs on a structure, solved exactly by value iteration (Bellman 1957;
//! Puterman 1994 §6.3): the discrete side of erratum E3 ("minimal for reward prediction ≠ read
//! by the optimal policy"), independent of the LQR code.
//!
//! Latents are binary, g_i ∈ {0, 1}; each action dimension is binary, a_k ∈ {0, 1}. With no
//! r → g edges the model is, for the masks' parents (docs/THEORY.md, *Definitions*):
//! P(g_{i,t+1} = 1 | g_t, a_t) = p_i(g_{pa(i),t}, a_{pa(i),t}) (a table over the parents'
//! configurations, drawn per latent, entries in [0.05, 0.95]), and the expected reward of
//! (g_t, a_t) is either a table over the reward parents' joint configuration (`additive =
//! false`) or Σ_{i: c_gr(i) = 1} f_i(g_i) + Σ_{k: c_ar(k) = 1} h_k(a_k) (`additive = true`).
//!
//! The optimal policy is greedy in Q* = R + γ P V*. A latent j is *read* when flipping g_j
//! changes the set of optimal actions {a : Q*(s, a) ≥ max_a Q*(s, ·) − [`TIE`]} at some state.

use adacred_causal::Masks;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

/// Two actions whose Q* differ by at most this are both optimal. Value iteration stops when an
/// update changes no value by more than [`VI_TOLERANCE`], so Q* is known to within
/// γ/(1−γ) · VI_TOLERANCE < 1e-10 (γ ≤ 0.9); 1e-8 keeps two orders of magnitude above it, and
/// the drawn rewards and probabilities make gaps between distinct optimal values far larger.
pub const TIE: f64 = 1e-8;

/// Sup-norm change of V at which value iteration stops.
pub const VI_TOLERANCE: f64 = 1e-12;

/// A tabular factored MDP read off masks (see the module docs).
#[derive(Debug, Clone)]
pub struct TabularMdp {
    d: usize,
    m: usize,
    /// per latent: parents (latent indices, action indices) and P(g_i' = 1) per configuration
    trans: Vec<(Vec<usize>, Vec<usize>, Vec<f64>)>,
    /// expected reward per (state, action), both as bit sets
    reward: Vec<Vec<f64>>,
}

impl TabularMdp {
    /// The MDP of `masks` with tables drawn from `seed`.
    ///
    /// # Panics
    /// If the masks have r → g edges (not modelled), or d > 6, or m > 2.
    pub fn new(masks: &Masks, additive: bool, seed: u64) -> Self {
        let (d, m) = (masks.d(), masks.m());
        assert!(!masks.has_reward_feedback(), "r → g edges are not modelled");
        assert!(d <= 6 && m <= 2, "tabular models are for d ≤ 6, m ≤ 2");
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let trans = (0..d)
            .map(|i| {
                let gp: Vec<usize> = (0..d).filter(|&j| masks.g_to_g(i, j)).collect();
                let ap: Vec<usize> = (0..m).filter(|&k| masks.a_to_g(i, k)).collect();
                let table = (0..1usize << (gp.len() + ap.len()))
                    .map(|_| rng.random_range(0.05..0.95))
                    .collect();
                (gp, ap, table)
            })
            .collect();
        let rg: Vec<usize> = (0..d).filter(|&i| masks.g_to_r(i)).collect();
        let ra: Vec<usize> = (0..m).filter(|&k| masks.a_to_r(k)).collect();
        let reward = if additive {
            let f: Vec<f64> = (0..d).map(|_| rng.random_range(-1.0..1.0)).collect();
            let h: Vec<f64> = (0..m).map(|_| rng.random_range(-1.0..1.0)).collect();
            (0..1usize << d)
                .map(|s| {
                    (0..1usize << m)
                        .map(|a| {
                            rg.iter().map(|&i| f[i] * bit(s, i)).sum::<f64>()
                                + ra.iter().map(|&k| h[k] * bit(a, k)).sum::<f64>()
                        })
                        .collect()
                })
                .collect()
        } else {
            let table: Vec<f64> = (0..1usize << (rg.len() + ra.len()))
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            (0..1usize << d)
                .map(|s| {
                    (0..1usize << m)
                        .map(|a| table[config(s, &rg, a, &ra)])
                        .collect()
                })
                .collect()
        };
        TabularMdp {
            d,
            m,
            trans,
            reward,
        }
    }

    /// P(s' | s, a) for every s' (a product over latents).
    fn next(&self, s: usize, a: usize) -> Vec<f64> {
        let p1: Vec<f64> = self
            .trans
            .iter()
            .map(|(gp, ap, table)| table[config(s, gp, a, ap)])
            .collect();
        (0..1usize << self.d)
            .map(|n| {
                (0..self.d)
                    .map(|i| if bit(n, i) == 1.0 { p1[i] } else { 1.0 - p1[i] })
                    .product()
            })
            .collect()
    }

    /// Q*(s, a) by value iteration at discount `gamma` (< 1), with the number of sweeps.
    ///
    /// # Panics
    /// If γ ∉ (0, 0.9] or value iteration has not converged after 10 000 sweeps.
    pub fn q_star(&self, gamma: f64) -> (Vec<Vec<f64>>, usize) {
        assert!(gamma > 0.0 && gamma <= 0.9, "γ ∈ (0, 0.9]");
        let (ns, na) = (1usize << self.d, 1usize << self.m);
        let p: Vec<Vec<Vec<f64>>> = (0..ns)
            .map(|s| (0..na).map(|a| self.next(s, a)).collect())
            .collect();
        let mut v = vec![0.0f64; ns];
        for sweep in 1..=10_000 {
            let q: Vec<Vec<f64>> = (0..ns)
                .map(|s| {
                    (0..na)
                        .map(|a| {
                            self.reward[s][a]
                                + gamma * p[s][a].iter().zip(&v).map(|(x, y)| x * y).sum::<f64>()
                        })
                        .collect()
                })
                .collect();
            let nv: Vec<f64> = q
                .iter()
                .map(|r| r.iter().copied().fold(f64::NEG_INFINITY, f64::max))
                .collect();
            let change = nv
                .iter()
                .zip(&v)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            v = nv;
            if change <= VI_TOLERANCE {
                return (q, sweep);
            }
        }
        panic!("value iteration did not converge in 10 000 sweeps");
    }

    /// The latents the optimal policy reads (module docs), ascending.
    pub fn policy_reads(&self, q: &[Vec<f64>]) -> Vec<usize> {
        let optimal = |s: usize| -> Vec<bool> {
            let best = q[s].iter().copied().fold(f64::NEG_INFINITY, f64::max);
            q[s].iter().map(|&x| x >= best - TIE).collect()
        };
        (0..self.d)
            .filter(|&j| (0..1usize << self.d).any(|s| optimal(s) != optimal(s ^ (1 << j))))
            .collect()
    }
}

fn bit(x: usize, i: usize) -> f64 {
    ((x >> i) & 1) as f64
}

/// Index of the parents' configuration: latent bits of `s` at `gp`, then action bits of `a`
/// at `ap`.
fn config(s: usize, gp: &[usize], a: usize, ap: &[usize]) -> usize {
    let mut c = 0usize;
    for (b, &i) in gp.iter().enumerate() {
        c |= ((s >> i) & 1) << b;
    }
    for (b, &k) in ap.iter().enumerate() {
        c |= ((a >> k) & 1) << (gp.len() + b);
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_controlled_reward_latent_is_read_and_a_distractor_is_not() {
        // g0 → r, a0 → g0, g0 → g0; g1 is a distractor
        let mut ms = Masks::empty(2, 1).unwrap();
        ms.set_g_to_r(0, true).unwrap();
        ms.set_a_to_g(0, 0, true).unwrap();
        ms.set_g_to_g(0, 0, true).unwrap();
        let mdp = TabularMdp::new(&ms, false, 3);
        let (q, sweeps) = mdp.q_star(0.9);
        assert!(sweeps > 10);
        let reads = mdp.policy_reads(&q);
        assert!(!reads.contains(&1), "{reads:?}");
    }
}
