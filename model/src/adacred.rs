//! The AdaCred transformer (paper §3.2, Algorithm 1; architecture after StARformer,
//! elicassion/StARformer): a spatial transformer over each step's OAR group
//! {s_{a_{t−1}}, s_{r_t}, s_{o_1,t} … s_{o_n,t}} and a temporal causal transformer over
//! {g^l_1, h^{l−1}_1, …, g^l_K, h^{l−1}_K}, with token crediting in every block.
//!
//! * Spatial layer l: the crediting function σ (LN → MLP → logit on each patch token) gives keep
//!   probabilities; the cumulative policy `π_l = π_{l−1} ⊙ m_l` (DynamicViT: a pruned token
//!   stays pruned) masks the block's attention. Action and reward tokens are never pruned.
//!   Pooling: g^l_t = FC(concat(S^l_t ⊙ π_l)) + e_t — pruned tokens are **zero-filled** in the
//!   fixed-size concat, in training (multiplied by their 0 mask) and at inference (dropped
//!   slots left at zero), so both give the same g^l_t.
//! * Temporal layer l: h⁰_t = Linear(o_t) + e_t (+ Linear(R̂_t) with RTG conditioning). The
//!   g^l_t tokens are credited (keep mask m^T_l, independent per layer since g^l are new
//!   tokens); the h tokens are readouts and never pruned. Attention weight of query i on key j:
//!   `causal[i,j] · keep[j]`, diagonal forced to 1. h^l_t = output at the h positions.
//! * Head: LN → Linear on h^L_t predicts a_t.
//!
//! Training (stage 2): m = Gumbel-sigmoid straight-through samples. Inference: **top-⌈ρN⌉**
//! — each spatial block keeps the ⌈ρ_S·n⌉ patch tokens with the highest keep probability among
//! those still kept (so with one ρ_S for every block, pruning happens in the first block), each
//! temporal block the ⌈ρ_T·K⌉ g tokens of highest probability per window. A fixed count keeps
//! batches dense, so dropped tokens can really be removed ([`CreditMode::TopK`] `drop = true`).

use candle_core::{D, DType, Device, Tensor};
use rand::rngs::ChaCha8Rng;

use crate::attention::Block;
use crate::config::ModelConfig;
use crate::data::{ActionSpace, WindowBatch};
use crate::error::{ModelError, Result};
use crate::gumbel::gumbel_sigmoid;
use crate::nn::{INIT_STD, LayerNorm, Linear, Mlp};
use crate::params::{ParamGroup, ParamStore};

/// Shape of the data a model was built for (saved with every run).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataShape {
    /// Observation patches per step (1..=4096).
    pub n_patches: usize,
    /// Values per patch (1..=4096).
    pub patch_dim: usize,
    /// Action space (width 1..=4096).
    pub action_space: ActionSpace,
}

impl DataShape {
    /// Checks every size against its bound ([`MAX_DATA_WIDTH`](crate::MAX_DATA_WIDTH)), so a
    /// model built for it cannot ask for an allocation that aborts the process.
    ///
    /// # Errors
    /// [`ModelError::Config`] naming the field of `data_shape.json`, its value and the range.
    pub fn check(&self) -> Result<()> {
        let max = crate::config::MAX_DATA_WIDTH;
        for (field, v) in [
            ("data_shape.n_patches", self.n_patches),
            ("data_shape.patch_dim", self.patch_dim),
            ("data_shape.action_space", self.action_space.width()),
        ] {
            if !(1..=max).contains(&v) {
                return Err(crate::error::ModelError::config(
                    field,
                    v,
                    format!("1..={max}"),
                ));
            }
        }
        Ok(())
    }
}

/// How token crediting runs in a forward pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CreditMode {
    /// No crediting: every token is used (stage 1, the 100% baseline).
    Off,
    /// Training: Gumbel-sigmoid straight-through keep samples at temperature `tau` (needs an RNG).
    Gumbel {
        /// Temperature τ.
        tau: f64,
    },
    /// Inference: keep the top ⌈ρN⌉ tokens by keep probability; `drop = true` removes the
    /// others from the computation, `drop = false` masks them (same outputs, a test checks it).
    TopK {
        /// Remove (true) or mask (false) the pruned tokens.
        drop: bool,
    },
}

/// Output of a forward pass.
#[derive(Debug, Clone)]
pub struct ForwardOut {
    /// Action predictions `[B, K, width]` (continuous values or logits).
    pub pred: Tensor,
    /// Per spatial block, the cumulative keep mask `[B·K, n_patches]` (empty without crediting).
    pub spatial_keep: Vec<Tensor>,
    /// Per spatial block, keep probabilities σ(ℓ) `[B·K, n_patches]` (0 for pruned tokens).
    pub spatial_prob: Vec<Tensor>,
    /// Per temporal block, the keep mask of the g tokens `[B, K]`.
    pub temporal_keep: Vec<Tensor>,
    /// Per temporal block, keep probabilities `[B, K]`.
    pub temporal_prob: Vec<Tensor>,
    /// Reward heads' predictions `[B, K, H]` of the standardized r_{t+1..t+H} from the last
    /// spatial summary g^L_t and the actions a_t..a_{t+H−1} (`None` without reward heads, for a
    /// batch without [`crate::FutureRewards`], and for the Decision Transformer).
    pub reward_pred: Option<Tensor>,
}

/// The AdaCred model (see the module docs). Parameters of the crediting functions are named
/// `credit.*` so stage 1 can leave them out of the optimizer.
#[derive(Debug, Clone)]
pub struct AdaCred {
    cfg: ModelConfig,
    shape: DataShape,
    patch_emb: Linear,
    patch_pos: Tensor,
    act_emb: Linear,
    rew_emb: Option<Linear>,
    state_emb: Option<Linear>,
    rtg_emb: Option<Linear>,
    t_pos: Tensor,
    spatial: Vec<Block>,
    temporal: Vec<Block>,
    pool: Vec<Linear>,
    s_pred: Vec<(LayerNorm, Mlp)>,
    t_pred: Vec<(LayerNorm, Mlp)>,
    ln_f: LayerNorm,
    head: Linear,
    // boxed: most models have none, and `Model` stays small
    reward_head: Option<Box<(LayerNorm, Mlp)>>,
}

fn credit_fn(ps: &mut ParamStore, name: &str, dim: usize) -> Result<(LayerNorm, Mlp)> {
    Ok((
        LayerNorm::new(ps, &format!("{name}.ln"), dim)?,
        Mlp::new(ps, &format!("{name}.mlp"), dim, (dim / 2).max(1), 1)?,
    ))
}

fn credit_logits(f: &(LayerNorm, Mlp), x: &Tensor) -> Result<Tensor> {
    Ok(f.1.forward(&f.0.forward(x)?)?.squeeze(D::Minus1)?)
}

/// Top-`k` selection per row among entries with `alive = 1`: returns a 0/1 mask (f32 rows).
fn topk_mask(prob: &[Vec<f32>], alive: Option<&[Vec<f32>]>, k: usize) -> Vec<Vec<f32>> {
    prob.iter()
        .enumerate()
        .map(|(r, row)| {
            let mut idx: Vec<usize> = (0..row.len())
                .filter(|&j| alive.is_none_or(|a| a[r][j] > 0.5))
                .collect();
            // descending probability, ties by index (deterministic)
            idx.sort_by(|&a, &b| row[b].total_cmp(&row[a]).then(a.cmp(&b)));
            let mut out = vec![0f32; row.len()];
            for &j in idx.iter().take(k) {
                out[j] = 1.0;
            }
            out
        })
        .collect()
}

fn rows_to_tensor(rows: &[Vec<f32>], dev: &Device) -> Result<Tensor> {
    let r = rows.len();
    let c = rows.first().map_or(0, Vec::len);
    let flat: Vec<f32> = rows.iter().flatten().copied().collect();
    Ok(Tensor::from_vec(flat, (r, c), dev)?)
}

/// Records one spatial block's keep probabilities (`prob` on the tokens still alive, 0 for
/// pruned ones) and its cumulative keep mask `pol`; returns the key policy over all tokens
/// (the fixed action / reward tokens are always kept).
fn record_spatial(
    out: &mut ForwardOut,
    policy: &mut Option<Tensor>,
    prob: Tensor,
    pol: Tensor,
    ones_fixed: &Tensor,
) -> Result<Tensor> {
    out.spatial_prob.push(match policy.as_ref() {
        Some(prev) => prob.mul(prev)?,
        None => prob,
    });
    out.spatial_keep.push(pol.clone());
    let key_policy = Tensor::cat(&[ones_fixed, &pol], 1)?;
    *policy = Some(pol);
    Ok(key_policy)
}

/// Tokens `x` `[R, T, D]` scaled by `m` `[R, T]` (the fused op on the CPU).
fn scale_tokens(x: &Tensor, m: &Tensor) -> Result<Tensor> {
    if adacred_kernels::fusable(x) {
        Ok(adacred_kernels::scale_tokens(x, m)?)
    } else {
        Ok(x.broadcast_mul(&m.unsqueeze(2)?)?)
    }
}

/// Key-keep weights of the interleaved temporal sequence from the g-token mask `m` `[B, K]`:
/// `[m_1, 1, m_2, 1, …]` (the h readout tokens are never pruned).
fn temporal_key_policy(m: &Tensor) -> Result<Tensor> {
    let ones = Tensor::ones(m.shape(), m.dtype(), m.device())?;
    Ok(interleave(&m.unsqueeze(2)?, &ones.unsqueeze(2)?)?.squeeze(2)?)
}

/// The outputs at the h positions (odd indices) of an interleaved `[B, 2K, D]` sequence.
fn h_positions(y: &Tensor) -> Result<Tensor> {
    let (b, k2, d) = y.dims3()?;
    Ok(y.reshape((b, k2 / 2, 2, d))?.narrow(2, 1, 1)?.squeeze(2)?)
}

/// Interleaves `[B, K, D]` tensors a, b into `[B, 2K, D]` (a_1, b_1, a_2, b_2, …).
fn interleave(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    let (bs, k, d) = a.dims3()?;
    Ok(Tensor::stack(&[a, b], 2)?.reshape((bs, 2 * k, d))?)
}

impl AdaCred {
    /// Registers every parameter (seeded init from `ps`).
    ///
    /// # Errors
    /// [`ModelError::Config`] if the config is inconsistent.
    pub fn new(cfg: &ModelConfig, shape: DataShape, ps: &mut ParamStore) -> Result<Self> {
        let (ds, dt, l) = (cfg.spatial_dim, cfg.temporal_dim, cfg.layers);
        let n = shape.n_patches;
        let a = shape.action_space.width();
        let n_fixed = 1 + usize::from(cfg.use_reward);
        let patch_emb = Linear::new(ps, "embed.patch", shape.patch_dim, ds, true)?;
        let patch_pos = ps.normal("embed.patch_pos", &[n, ds], INIT_STD, ParamGroup::NoDecay)?;
        let act_emb = Linear::new(ps, "embed.action", a, ds, true)?;
        let rew_emb = if cfg.use_reward {
            Some(Linear::new(ps, "embed.reward", 1, ds, true)?)
        } else {
            None
        };
        let state_emb = if cfg.state_embedding {
            Some(Linear::new(
                ps,
                "embed.state",
                n * shape.patch_dim,
                dt,
                true,
            )?)
        } else {
            None
        };
        let rtg_emb = if cfg.rtg_conditioning && cfg.use_reward {
            Some(Linear::new(ps, "embed.rtg", 1, dt, true)?)
        } else {
            None
        };
        let t_pos = ps.normal(
            "embed.time",
            &[cfg.context_len, dt],
            INIT_STD,
            ParamGroup::NoDecay,
        )?;
        let mut spatial = Vec::new();
        let mut temporal = Vec::new();
        let mut pool = Vec::new();
        let mut s_pred = Vec::new();
        let mut t_pred = Vec::new();
        for i in 0..l {
            spatial.push(Block::new(
                ps,
                &format!("spatial.{i}"),
                ds,
                cfg.spatial_heads,
                cfg.mlp_ratio,
                cfg.dropout,
            )?);
            temporal.push(Block::new(
                ps,
                &format!("temporal.{i}"),
                dt,
                cfg.temporal_heads,
                cfg.mlp_ratio,
                cfg.dropout,
            )?);
            pool.push(Linear::new(
                ps,
                &format!("pool.{i}"),
                (n_fixed + n) * ds,
                dt,
                true,
            )?);
            s_pred.push(credit_fn(ps, &format!("credit.spatial.{i}"), ds)?);
            t_pred.push(credit_fn(ps, &format!("credit.temporal.{i}"), dt)?);
        }
        let ln_f = LayerNorm::new(ps, "head.ln", dt)?;
        let head = Linear::new(ps, "head.out", dt, a, true)?;
        // registered last, so a model without reward heads draws the same initial weights
        let h = cfg.credit.reward_horizons;
        let reward_head = if h > 0 {
            Some(Box::new((
                LayerNorm::new(ps, "reward_head.ln", dt)?,
                Mlp::new(ps, "reward_head.mlp", dt + h * a, 2 * dt, h)?,
            )))
        } else {
            None
        };
        Ok(AdaCred {
            cfg: cfg.clone(),
            shape,
            patch_emb,
            patch_pos,
            act_emb,
            rew_emb,
            state_emb,
            rtg_emb,
            t_pos,
            spatial,
            temporal,
            pool,
            s_pred,
            t_pred,
            ln_f,
            head,
            reward_head,
        })
    }

    fn n_fixed(&self) -> usize {
        1 + usize::from(self.cfg.use_reward)
    }

    /// Forward pass over a batch of windows (K ≤ `context_len`); all B·K steps of a spatial
    /// layer run as one batched attention, all windows of a temporal layer as another.
    ///
    /// # Errors
    /// [`ModelError::Data`] if the batch does not match the model's data shape or K is too
    /// long; [`ModelError::Config`] if `Gumbel` mode gets no RNG.
    pub fn forward(
        &self,
        batch: &WindowBatch,
        mode: CreditMode,
        mut rng: Option<&mut ChaCha8Rng>,
    ) -> Result<ForwardOut> {
        let (b, k, n, p) = batch.obs.dims4()?;
        if n != self.shape.n_patches || p != self.shape.patch_dim || k > self.cfg.context_len {
            return Err(ModelError::Data(format!(
                "batch has {n} patches × {p} values, K = {k}; model expects {} × {}, K <= {}",
                self.shape.n_patches, self.shape.patch_dim, self.cfg.context_len
            )));
        }
        if matches!(mode, CreditMode::Gumbel { .. }) && rng.is_none() {
            return Err(ModelError::config(
                "credit mode",
                "gumbel",
                "Gumbel sampling needs an RNG",
            ));
        }
        let dev = batch.obs.device().clone();
        let bk = b * k;
        let nf = self.n_fixed();
        let (ds, dt) = (self.cfg.spatial_dim, self.cfg.temporal_dim);
        let a_w = self.shape.action_space.width();
        let obs = batch.obs.reshape((bk, n, p))?;
        let patches = self
            .patch_emb
            .forward(&obs)?
            .broadcast_add(&self.patch_pos)?;
        let mut fixed = vec![
            self.act_emb
                .forward(&batch.prev_action.reshape((bk, 1, a_w))?)?,
        ];
        if let Some(re) = &self.rew_emb {
            fixed.push(re.forward(&batch.reward.reshape((bk, 1, 1))?)?);
        }
        let fixed = Tensor::cat(&fixed, 1)?; // [BK, nf, Ds]
        let t_pos = self.t_pos.narrow(0, 0, k)?;
        let mut h = match &self.state_emb {
            Some(se) => se
                .forward(&batch.obs.reshape((b, k, n * p))?)?
                .broadcast_add(&t_pos)?,
            None => t_pos.unsqueeze(0)?.broadcast_as((b, k, dt))?.contiguous()?,
        };
        if let Some(re) = &self.rtg_emb {
            h = (h + re.forward(&batch.rtg)?)?;
        }
        let mut out = ForwardOut {
            pred: Tensor::zeros(1, DType::F32, &dev)?,
            spatial_keep: vec![],
            spatial_prob: vec![],
            temporal_keep: vec![],
            temporal_prob: vec![],
            reward_pred: None,
        };
        let ks = ((self.cfg.credit.spatial_keep * n as f64).ceil() as usize).clamp(1, n);
        let kt = ((self.cfg.credit.temporal_keep * k as f64).ceil() as usize).clamp(1, k);
        let ones_fixed = Tensor::ones((bk, nf), DType::F32, &dev)?;
        let mut policy: Option<Tensor> = None; // [BK, n] cumulative (mask modes)
        let mut kept_idx: Vec<Vec<usize>> = (0..bk).map(|_| (0..n).collect()).collect(); // drop
        // All spatial tokens in one tensor [BK, nf + live patches, Ds] across layers: the masking
        // modes keep every patch (pruned ones masked), the drop mode removes pruned patches.
        let mut s = Tensor::cat(&[&fixed, &patches], 1)?;
        for l in 0..self.cfg.layers {
            // ---- spatial crediting (the fixed tokens' logits are computed and ignored) ----
            // masking modes: (keep probabilities, cumulative keep mask) of this block
            let masked = match mode {
                CreditMode::Off | CreditMode::TopK { drop: true } => None,
                CreditMode::Gumbel { tau } => {
                    let logits = credit_logits(&self.s_pred[l], &s)?.narrow(1, nf, n)?;
                    let r = rng.as_deref_mut().ok_or_else(|| {
                        ModelError::config("credit mode", "gumbel", "needs an RNG")
                    })?;
                    let m = gumbel_sigmoid(&logits, tau, true, r)?;
                    let pol = match &policy {
                        Some(prev) => prev.mul(&m)?,
                        None => m,
                    };
                    Some((candle_nn::ops::sigmoid(&logits)?, pol))
                }
                CreditMode::TopK { drop: false } => {
                    let logits = credit_logits(&self.s_pred[l], &s)?.narrow(1, nf, n)?;
                    let prob = candle_nn::ops::sigmoid(&logits)?.detach();
                    let alive = policy.as_ref().map(|t| t.to_vec2::<f32>()).transpose()?;
                    let mask = topk_mask(&prob.to_vec2::<f32>()?, alive.as_deref(), ks);
                    Some((prob, rows_to_tensor(&mask, &dev)?))
                }
            };
            let key_policy = match masked {
                Some((prob, pol)) => Some(record_spatial(
                    &mut out,
                    &mut policy,
                    prob,
                    pol,
                    &ones_fixed,
                )?),
                None => None,
            };
            if matches!(mode, CreditMode::TopK { drop: true }) {
                // keep the top ⌈ρ_S·n⌉ of the live patches; gather [fixed, kept] in one op
                let c = s.dim(1)? - nf;
                if ks >= c {
                    // nothing to prune: every live patch stays, the crediting function is not
                    // run (its probabilities could not change any output)
                    let mut full_keep = vec![vec![0f32; n]; bk];
                    for (row, idx) in full_keep.iter_mut().zip(&kept_idx) {
                        for &j in idx {
                            row[j] = 1.0;
                        }
                    }
                    out.spatial_keep.push(rows_to_tensor(&full_keep, &dev)?);
                } else {
                    let logits = credit_logits(&self.s_pred[l], &s)?.narrow(1, nf, c)?;
                    let prob_v = candle_nn::ops::sigmoid(&logits)?.to_vec2::<f32>()?;
                    let keep_n = ks; // < c in this branch
                    let sel = topk_mask(&prob_v, None, keep_n);
                    let mut gather = Vec::with_capacity(bk * (nf + keep_n));
                    let mut full_prob = vec![vec![0f32; n]; bk];
                    let mut full_keep = vec![vec![0f32; n]; bk];
                    for r in 0..bk {
                        gather.extend(0..nf as u32);
                        let mut new_idx = Vec::with_capacity(keep_n);
                        for j in 0..c {
                            full_prob[r][kept_idx[r][j]] = prob_v[r][j];
                            if sel[r][j] > 0.5 {
                                gather.push((nf + j) as u32);
                                new_idx.push(kept_idx[r][j]);
                                full_keep[r][kept_idx[r][j]] = 1.0;
                            }
                        }
                        kept_idx[r] = new_idx;
                    }
                    s = take_tokens(&s, gather, nf + keep_n)?;
                    out.spatial_prob.push(rows_to_tensor(&full_prob, &dev)?);
                    out.spatial_keep.push(rows_to_tensor(&full_keep, &dev)?);
                }
            }
            // ---- spatial block; pooling with zero-filled pruned slots ----
            s = self.spatial[l].forward(&s, false, key_policy.as_ref(), rng.as_deref_mut())?;
            let pooled = if let Some(kp) = &key_policy {
                scale_tokens(&s, kp)?
            } else if s.dim(1)? < nf + n {
                // drop mode: put the kept patches back at their original slots
                place_tokens(&s, nf, &kept_idx, n)?
            } else {
                s.clone()
            };
            let flat = pooled.reshape((b, k, (nf + n) * ds))?;
            let g = self.pool[l].forward(&flat)?.broadcast_add(&t_pos)?; // [B, K, Dt]
            if l + 1 == self.cfg.layers
                && let (Some(head), Some(f)) = (&self.reward_head, &batch.future)
            {
                let (ln, mlp) = &**head;
                // only the credited patches (and a_{t−1}, r_t) reach g^L_t; the actions taken
                // enter the head directly, so no latent pays for revealing the behavior policy
                let x = Tensor::cat(&[&ln.forward(&g)?, &f.actions], 2)?;
                out.reward_pred = Some(mlp.forward(&x)?);
            }
            // ---- temporal crediting + block ----
            let g = if self.cfg.credit.action_trains_credit {
                g
            } else {
                g.detach()
            };
            let y = interleave(&g, &h)?; // [B, 2K, Dt]
            h = match mode {
                CreditMode::Off => {
                    h_positions(&self.temporal[l].forward(&y, true, None, rng.as_deref_mut())?)?
                }
                CreditMode::Gumbel { tau } => {
                    let logits = credit_logits(&self.t_pred[l], &g)?; // [B, K]
                    let r = rng.as_deref_mut().ok_or_else(|| {
                        ModelError::config("credit mode", "gumbel", "needs an RNG")
                    })?;
                    let m = gumbel_sigmoid(&logits, tau, true, r)?;
                    out.temporal_prob.push(candle_nn::ops::sigmoid(&logits)?);
                    out.temporal_keep.push(m.clone());
                    let kp = temporal_key_policy(&m)?;
                    h_positions(&self.temporal[l].forward(
                        &y,
                        true,
                        Some(&kp),
                        rng.as_deref_mut(),
                    )?)?
                }
                CreditMode::TopK { drop } => {
                    let logits = credit_logits(&self.t_pred[l], &g)?;
                    let prob = candle_nn::ops::sigmoid(&logits)?.detach();
                    let mask = topk_mask(&prob.to_vec2::<f32>()?, None, kt);
                    let m = rows_to_tensor(&mask, &dev)?;
                    out.temporal_prob.push(prob);
                    out.temporal_keep.push(m.clone());
                    if !drop {
                        let kp = temporal_key_policy(&m)?;
                        h_positions(&self.temporal[l].forward(&y, true, Some(&kp), None)?)?
                    } else if kt == k {
                        // every g token kept: the compacted sequence would be y itself
                        h_positions(&self.temporal[l].forward(&y, true, None, None)?)?
                    } else {
                        // keep kt g tokens + all K h tokens, in original order
                        let len = kt + k;
                        let mut idx = Vec::with_capacity(b * len);
                        let mut hpos = Vec::with_capacity(b * k);
                        for row in &mask {
                            let mut pos_in = 0u32;
                            for (t, &keep) in row.iter().enumerate() {
                                if keep > 0.5 {
                                    idx.push((2 * t) as u32);
                                    pos_in += 1;
                                }
                                idx.push((2 * t + 1) as u32);
                                hpos.push(pos_in);
                                pos_in += 1;
                            }
                        }
                        let y_small = take_tokens(&y, idx, len)?;
                        // kept tokens stay in their original order, so the causal mask over
                        // the compacted sequence is the plain lower triangle
                        let y_small = self.temporal[l].forward(&y_small, true, None, None)?;
                        // the h outputs are the next layer's h (g outputs are never read)
                        take_tokens(&y_small, hpos, k)?
                    }
                }
            };
        }
        out.pred = self.head.forward(&self.ln_f.forward(&h)?)?;
        Ok(out)
    }
}

/// Rows of `[nf fixed, kept patches]` tokens `x` `[R, nf + c, D]` laid out as `[R, nf + n, D]`:
/// the fixed tokens first, each kept patch at its original slot `idx[r]`, dropped slots zero
/// (values copied exactly).
fn place_tokens(x: &Tensor, nf: usize, idx: &[Vec<usize>], n: usize) -> Result<Tensor> {
    let (r, _, _) = x.dims3()?;
    let width = nf + n;
    let mut src = vec![adacred_kernels::NO_TOKEN; r * width];
    for (row, ids) in idx.iter().enumerate() {
        for f in 0..nf {
            src[row * width + f] = f as u32;
        }
        for (j, &slot) in ids.iter().enumerate() {
            src[row * width + nf + slot] = (nf + j) as u32;
        }
    }
    take_tokens(x, src, width)
}

/// Tokens of `x` `[R, c, D]` picked by `src` `[R·m]` ([`adacred_kernels::NO_TOKEN`] = a zero token):
/// the fused op on the CPU, a gather from `x` padded with a zero token elsewhere.
fn take_tokens(x: &Tensor, src: Vec<u32>, m: usize) -> Result<Tensor> {
    if adacred_kernels::fusable(x) {
        return Ok(adacred_kernels::take_tokens(x, src, m)?);
    }
    let (r, c, d) = x.dims3()?;
    let src: Vec<u32> = src
        .into_iter()
        .map(|j| {
            if j == adacred_kernels::NO_TOKEN {
                c as u32
            } else {
                j
            }
        })
        .collect();
    let padded = Tensor::cat(&[x, &Tensor::zeros((r, 1, d), x.dtype(), x.device())?], 1)?;
    let gi = Tensor::from_vec(src, (r, m, 1), x.device())?
        .broadcast_as((r, m, d))?
        .contiguous()?;
    Ok(padded.gather(&gi, 1)?)
}
