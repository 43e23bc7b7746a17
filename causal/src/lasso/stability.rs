//! Stability selection (Meinshausen & Bühlmann 2010) with complementary pairs (Shah &
//! Samworth 2013): the subsampling plan and the selection-probability bookkeeping.
//!
//! Units (episodes or rows) are dealt into B balanced blocks by a seeded hash
//! ([`crate::data::unit_hash`]); each pair shuffles the blocks with a seeded ChaCha8 and splits
//! them into two disjoint halves. Block sufficient statistics are computed once, so a
//! subsample's Gram matrix costs O(B·p²) and no pass over the data. Deterministic in `seed`
//! for any thread count.

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand::seq::SliceRandom;

use crate::error::{CausalError, Result};
use crate::lasso::hyperparams::{StabilityParams, SubsampleUnit};
use crate::lasso::select::{blocks_by_episode, deal};

/// The subsampling plan: block of every row and the block lists of the 2·pairs half-samples.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct StabilityPlan {
    pub row_block: Vec<usize>,
    pub n_blocks: usize,
    pub halves: Vec<Vec<usize>>,
}

/// Builds the plan for `episodes` (one id per row).
///
/// # Errors
/// [`CausalError::InvalidParam`] (`stability.unit`) if subsampling episodes with fewer than 2
/// episodes, or (`stability.blocks`) with fewer than 2 rows.
pub(crate) fn plan(episodes: &[u32], sp: &StabilityParams) -> Result<StabilityPlan> {
    let n = episodes.len();
    let (row_block, n_blocks) = match sp.unit {
        SubsampleUnit::Episodes => {
            let mut ids = episodes.to_vec();
            ids.sort_unstable();
            ids.dedup();
            if ids.len() < 2 {
                return Err(CausalError::InvalidParam {
                    name: "stability.unit",
                    value: "episodes".into(),
                    allowed: format!(
                        "rows when the data hold fewer than 2 episodes (have {})",
                        ids.len()
                    ),
                });
            }
            let b = sp.blocks.min(ids.len());
            (
                blocks_by_episode(episodes, b, sp.seed, "stability.blocks")?,
                b,
            )
        }
        SubsampleUnit::Rows => {
            if n < 2 {
                return Err(CausalError::InvalidParam {
                    name: "stability.blocks",
                    value: sp.blocks.to_string(),
                    allowed: "data with at least 2 rows".into(),
                });
            }
            let b = sp.blocks.min(n);
            let keys: Vec<u64> = (0..n as u64).collect();
            (deal(&keys, b, sp.seed), b)
        }
    };
    let mut rng = ChaCha8Rng::seed_from_u64(sp.seed ^ 0x57AB_1E5E_1EC7_0000);
    let mut halves = Vec::with_capacity(2 * sp.pairs);
    let mut idx: Vec<usize> = (0..n_blocks).collect();
    for _ in 0..sp.pairs {
        idx.sort_unstable();
        idx.shuffle(&mut rng);
        let h = n_blocks / 2;
        let mut a = idx[..h].to_vec();
        let mut b = idx[h..].to_vec();
        a.sort_unstable();
        b.sort_unstable();
        halves.push(a);
        halves.push(b);
    }
    Ok(StabilityPlan {
        row_block,
        n_blocks,
        halves,
    })
}

/// Selection frequencies: `counts[k][j]` = number of subsamples selecting feature j at λ_k;
/// the probability of j is max_k counts[k][j] / n_sub.
pub(crate) fn max_probability(counts: &[Vec<u32>], n_features: usize, n_sub: usize) -> Vec<f64> {
    (0..n_features)
        .map(|j| counts.iter().map(|c| c[j]).max().unwrap_or(0) as f64 / n_sub.max(1) as f64)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halves_are_complementary_and_seeded() {
        let ep: Vec<u32> = (0..200).map(|r| r / 10).collect();
        let sp = StabilityParams {
            pairs: 5,
            blocks: 8,
            seed: 11,
            ..Default::default()
        };
        let p = plan(&ep, &sp).unwrap();
        assert_eq!(p.halves.len(), 10);
        for pair in p.halves.chunks(2) {
            let mut all = [pair[0].clone(), pair[1].clone()].concat();
            all.sort_unstable();
            assert_eq!(all, (0..8).collect::<Vec<_>>());
        }
        // an episode stays in one block
        for r in 1..200 {
            if ep[r] == ep[r - 1] {
                assert_eq!(p.row_block[r], p.row_block[r - 1]);
            }
        }
        assert_eq!(p, plan(&ep, &sp).unwrap());
        assert_ne!(
            p.halves,
            plan(&ep, &StabilityParams { seed: 12, ..sp })
                .unwrap()
                .halves
        );
    }
}
