//! Credit analysis: how often each observation patch (= latent) and each window position is
//! kept at inference, and how well the keep rates separate g^min from the other latents.

use serde::{Deserialize, Serialize};

use rand::rngs::ChaCha8Rng;

use crate::adacred::CreditMode;
use crate::data::TrajectoryData;
use crate::error::{ModelError, Result};
use crate::train::TrainedRun;

/// Keep statistics over held-out windows (the `adacred credit --json` schema).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CreditReport {
    /// Per observation patch (latent patches first in latent order, then distractors): the
    /// fraction of steps in which the patch survives the last spatial block (top-⌈ρN⌉ rule).
    pub spatial_keep_rate: Vec<f64>,
    /// Per patch: mean keep probability of the last spatial block (σ of its crediting logit,
    /// times the earlier blocks' keep decisions) — a tie-free score for AUROCs.
    pub spatial_keep_prob: Vec<f64>,
    /// Per patch: the held-out **hard keep rate** of training-time crediting — the fraction of
    /// steps in which the patch survives the last spatial block when every block draws its
    /// Gumbel-sigmoid straight-through sample (temperature `model.credit.tau`, noise from a
    /// fixed seed, so the report is reproducible). Unlike the top-⌈ρN⌉ rule it does not fix
    /// how many patches survive, so it can say which patches the credit keeps
    /// ([`credit_mask`]). All ones without crediting.
    pub spatial_hard_keep_rate: Vec<f64>,
    /// Per window position 0..K: fraction of windows in which the g token is kept, averaged
    /// over temporal blocks.
    pub temporal_keep_rate: Vec<f64>,
    /// Windows analysed.
    pub n_windows: usize,
}

/// Runs the model over every window of `data` (stride `stride` ≥ 1 within episodes, in batches
/// of `batch`) at inference (top-⌈ρN⌉, masked so full-size keep masks are returned) and
/// averages the keep decisions.
///
/// # Errors
/// [`ModelError::Config`] if `stride` or `batch` is 0; [`ModelError::Data`] if no window fits.
pub fn credit_analysis(
    run: &TrainedRun,
    data: &TrajectoryData,
    stride: usize,
    batch: usize,
) -> Result<CreditReport> {
    if stride == 0 || batch == 0 {
        return Err(ModelError::config("stride/batch", 0, ">= 1"));
    }
    let k = run.config.model.context_len;
    let windows: Vec<_> = data
        .windows(k)
        .into_iter()
        .filter(|(_, t0)| t0 % stride == 0)
        .collect();
    if windows.is_empty() {
        return Err(ModelError::Data(format!(
            "no window of length {k} in the data"
        )));
    }
    let n = data.n_patches();
    let mut keep = vec![0f64; n];
    let mut prob = vec![0f64; n];
    let mut tkeep = vec![0f64; k];
    let mut hard = vec![0f64; n];
    let mut steps = 0usize;
    let dev = run.params.device().clone();
    let gumbel = run.config.model.credit.enabled && run.model.has_credit();
    let mut noise = <ChaCha8Rng as rand::SeedableRng>::seed_from_u64(HARD_KEEP_SEED);
    for chunk in windows.chunks(batch) {
        let b = data.batch(
            chunk,
            k,
            run.config.train.gamma,
            run.config.train.rtg_scale,
            &dev,
        )?;
        let out = run.predict(&b, false)?;
        if gumbel {
            let tau = run.config.model.credit.tau;
            let g = run
                .model
                .forward(&b, CreditMode::Gumbel { tau }, Some(&mut noise))?;
            if let Some(kk) = g.spatial_keep.last() {
                for row in kk.to_vec2::<f32>()? {
                    for (h, v) in hard.iter_mut().zip(row) {
                        *h += f64::from(v);
                    }
                }
            }
        } else {
            for h in hard.iter_mut() {
                *h += (chunk.len() * k) as f64;
            }
        }
        if let (Some(kk), Some(pp)) = (out.spatial_keep.last(), out.spatial_prob.last()) {
            for (row_k, row_p) in kk.to_vec2::<f32>()?.iter().zip(pp.to_vec2::<f32>()?) {
                for j in 0..n {
                    keep[j] += row_k[j] as f64;
                    prob[j] += row_p[j] as f64;
                }
            }
        } else {
            for j in 0..n {
                keep[j] += (chunk.len() * k) as f64;
                prob[j] += (chunk.len() * k) as f64;
            }
        }
        if out.temporal_keep.is_empty() {
            for v in tkeep.iter_mut() {
                *v += chunk.len() as f64;
            }
        } else {
            let nb = out.temporal_keep.len() as f64;
            for t in &out.temporal_keep {
                for row in t.to_vec2::<f32>()? {
                    for (j, v) in row.iter().enumerate() {
                        tkeep[j] += *v as f64 / nb;
                    }
                }
            }
        }
        steps += chunk.len() * k;
    }
    let nw = windows.len() as f64;
    Ok(CreditReport {
        spatial_keep_rate: keep.iter().map(|x| x / steps as f64).collect(),
        spatial_keep_prob: prob.iter().map(|x| x / steps as f64).collect(),
        spatial_hard_keep_rate: hard.iter().map(|x| x / steps as f64).collect(),
        temporal_keep_rate: tkeep.iter().map(|x| x / nw).collect(),
        n_windows: windows.len(),
    })
}

/// Seed of the Gumbel noise behind [`CreditReport::spatial_hard_keep_rate`].
pub const HARD_KEEP_SEED: u64 = 0x00AD_AC8E;

/// Keep rule of [`credit_mask`]: a latent is kept when its patch's held-out hard keep rate is
/// above this.
pub const CREDIT_MASK_THRESHOLD: f64 = 0.5;

/// The latents the trained credit keeps: those whose patch has a held-out hard keep rate
/// ([`CreditReport::spatial_hard_keep_rate`]) above [`CREDIT_MASK_THRESHOLD`] — kept in more
/// than half of the steps when crediting runs as in training. The rule reads neither the truth
/// nor a target count; distractor patches (`None` in `patch_latents`) are not latents and are
/// left out. Sorted latent indices.
///
/// ```
/// use adacred_model::credit_mask;
/// let lat = [Some(0), Some(1), Some(2), None];
/// assert_eq!(credit_mask(&[0.9, 0.2, 0.7, 1.0], &lat), vec![0, 2]);
/// ```
pub fn credit_mask(hard_keep_rate: &[f64], patch_latents: &[Option<usize>]) -> Vec<usize> {
    let mut kept: Vec<usize> = hard_keep_rate
        .iter()
        .zip(patch_latents)
        .filter_map(|(r, l)| l.filter(|_| *r > CREDIT_MASK_THRESHOLD))
        .collect();
    kept.sort_unstable();
    kept.dedup();
    kept
}

/// AUROC of per-patch `scores` for the latent patches whose latent is in `positives`, against
/// the other latent patches; distractor patches (`None` in `patch_latents`, the order of
/// [`crate::patch_latents`]) are left out. `None` if either class is empty.
///
/// ```
/// use adacred_model::latent_auroc;
/// let lat = [Some(0), Some(1), Some(2), None];
/// assert_eq!(latent_auroc(&[0.9, 0.2, 0.8, 1.0], &lat, &[0, 2]), Some(1.0));
/// ```
pub fn latent_auroc(
    scores: &[f64],
    patch_latents: &[Option<usize>],
    positives: &[usize],
) -> Option<f64> {
    let (s, l): (Vec<f64>, Vec<bool>) = scores
        .iter()
        .zip(patch_latents)
        .filter_map(|(s, l)| l.map(|i| (*s, positives.contains(&i))))
        .unzip();
    auroc(&s, &l)
}

/// Area under the ROC curve of `scores` for the positives `labels[i] = true` (Mann–Whitney U,
/// ties count ½). `None` if either class is empty or lengths differ.
///
/// ```
/// use adacred_model::auroc;
/// assert_eq!(auroc(&[0.9, 0.8, 0.1], &[true, true, false]), Some(1.0));
/// assert_eq!(auroc(&[0.5, 0.5], &[true, false]), Some(0.5));
/// assert_eq!(auroc(&[0.5], &[true]), None);
/// ```
pub fn auroc(scores: &[f64], labels: &[bool]) -> Option<f64> {
    if scores.len() != labels.len() {
        return None;
    }
    let pos: Vec<f64> = scores
        .iter()
        .zip(labels)
        .filter(|(_, l)| **l)
        .map(|(s, _)| *s)
        .collect();
    let neg: Vec<f64> = scores
        .iter()
        .zip(labels)
        .filter(|(_, l)| !**l)
        .map(|(s, _)| *s)
        .collect();
    if pos.is_empty() || neg.is_empty() {
        return None;
    }
    let mut u = 0.0;
    for p in &pos {
        for q in &neg {
            u += if p > q {
                1.0
            } else if p == q {
                0.5
            } else {
                0.0
            };
        }
    }
    Some(u / (pos.len() * neg.len()) as f64)
}
