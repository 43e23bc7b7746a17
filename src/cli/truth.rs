//! `adacred truth`: the theory computed from a masks file — g^min, compact set, S_t and the
//! Theorem 1 check (corrected and paper form, and under do(a) when a policy is present),
//! with witness paths (thin wrapper over `adacred_causal::theorem1_with`).

use std::path::PathBuf;

use super::dsep::load_masks;
use adacred_causal::{
    Theorem1Config, compact_set, default_horizon, distractors, g_min, sufficient_set, theorem1_with,
};
use anyhow::Result;
use clap::Args;

/// Arguments of `adacred truth`.
#[derive(Args, Debug)]
pub struct TruthArgs {
    /// Masks file (masks.json schema).
    #[arg(long)]
    pub masks: PathBuf,
    /// Horizon H of the unrolled graph (default 4(d + 1); the check runs at t = ⌊H/2⌋).
    #[arg(long)]
    pub horizon: Option<usize>,
}

fn set(v: &[usize]) -> String {
    let s: Vec<String> = v.iter().map(|i| format!("g{i}")).collect();
    format!("{{{}}}", s.join(", "))
}

/// Runs `adacred truth`.
pub fn run(args: &TruthArgs) -> Result<()> {
    let masks = load_masks(&args.masks)?;
    let h = args.horizon.unwrap_or_else(|| default_horizon(&masks));
    println!("{masks}");
    println!(
        "g^min (latents with a directed path to r) = {}",
        set(&g_min(&masks))
    );
    println!(
        "compact set (paper §3.1)                  = {}",
        set(&compact_set(&masks))
    );
    println!(
        "distractors (not in g^min)                = {}",
        set(&distractors(&masks))
    );
    let s = sufficient_set(&masks);
    println!(
        "S_t = g^min_t{}",
        if s.reward {
            " ∪ {r_t} (reward feeds back into g^min)"
        } else {
            " (no r→g edge into g^min, r_t not needed)"
        }
    );
    println!();
    let mut cfgs = vec![Theorem1Config::new(h), Theorem1Config::new(h).paper_form()];
    if masks.has_policy() {
        cfgs.push(Theorem1Config::new(h).intervened());
    }
    for cfg in cfgs {
        print!("{}", theorem1_with(&masks, &cfg)?);
        println!();
    }
    Ok(())
}
