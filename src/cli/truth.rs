//! `adacred truth`: the theory computed from a masks file — g^min, compact set, S_t and the
//! Theorem 1 check (corrected and paper form, and under do(a) when a policy is present),
//! with witness paths (thin wrapper over `adacred_causal::theorem1_with`).

use std::path::PathBuf;

use super::dsep::load_masks;
use adacred_causal::{
    CausalError, THEOREM1_MAX_WORK, THEOREM1_VISITS_PER_SECOND, Theorem1Config, compact_set,
    default_horizon, distractors, g_min, sufficient_set, theorem1_with_progress, theorem1_work,
};
use anyhow::Result;
use clap::Args;

/// Arguments of `adacred truth`.
#[derive(Args, Debug)]
#[command(after_help = "Examples:
  adacred generate --seed 1 --out data/ex1
  adacred truth --masks data/ex1/masks.json
  adacred truth --masks data/ex1/masks.json --horizon 12
  adacred generate --policy linear-feedback --policy-edges 2 --seed 2 --out data/ex2
  adacred truth --masks data/ex2/masks.json")]
pub struct TruthArgs {
    /// Masks file (masks.json schema).
    #[arg(long)]
    pub masks: PathBuf,
    /// Horizon H of the unrolled graph (default 4(d + 1); the check runs at t = ⌊H/2⌋).
    #[arg(long)]
    pub horizon: Option<usize>,
    /// Run the Theorem 1 checks even when their estimated work is over the limit (by default
    /// `truth` refuses sizes that may take minutes, e.g. 200 fully connected distractors among
    /// d = 400 latents at the default horizon, and names the estimate; a d = 1000 chain or
    /// sampled structure runs without it).
    #[arg(long)]
    pub force: bool,
}

/// Progress of one Theorem 1 check on stderr: a rewritten line on a terminal, else a line
/// every 10% — and only for checks big enough to take a while.
struct Progress {
    label: String,
    shown: bool,
    /// An indicatif bar on a terminal; `None` when stderr is a file or pipe (then a line per
    /// tenth, so that a log shows the run is alive).
    bar: Option<indicatif::ProgressBar>,
    last_tenth: u64,
}

impl Progress {
    /// Work ([`theorem1_work`]) above which progress is shown (a second or more).
    const MIN_WORK: u64 = 200_000_000;

    fn new(label: String, work: u64) -> Self {
        use std::io::IsTerminal;
        let shown = work >= Self::MIN_WORK;
        let bar = (shown && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new(0);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{msg}: {pos}/{len} d-separation queries [{elapsed_precise}, eta {eta}]",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b.set_message(label.clone());
            b
        });
        Progress {
            label,
            shown,
            bar,
            last_tenth: 0,
        }
    }

    fn update(&mut self, done: u64, total: u64) {
        if !self.shown || total == 0 {
            return;
        }
        if let Some(b) = &self.bar {
            b.set_length(total);
            b.set_position(done);
            return;
        }
        let tenth = done * 10 / total;
        if tenth > self.last_tenth {
            eprintln!("{}: {}0% ({done}/{total} queries)", self.label, tenth);
        }
        self.last_tenth = tenth;
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// A latent set as `{g0, g2}`, the notation of g^min in every text output.
fn set(v: &[usize]) -> String {
    adacred::experiments::verify::latent_set(v)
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
    let work: u64 = cfgs
        .iter()
        .map(|c| theorem1_work(&masks, c))
        .fold(0, u64::saturating_add);
    if work > THEOREM1_MAX_WORK && !args.force {
        return Err(CausalError::TooExpensive {
            what: format!(
                "the {} Theorem 1 checks on d = {} latents over horizon {h} (up to ≈ {} s)",
                cfgs.len(),
                masks.d(),
                work / THEOREM1_VISITS_PER_SECOND
            ),
            estimate: work,
            limit: THEOREM1_MAX_WORK,
            hint: "pass a smaller --horizon (the check needs at least twice the longest path \
                   to r), or --force to run it anyway (progress is shown on stderr)",
        }
        .into());
    }
    for cfg in cfgs {
        let mut progress = Progress::new(
            format!(
                "Theorem 1 ({:?}{})",
                cfg.form,
                if cfg.intervened { ", do(a)" } else { "" }
            ),
            theorem1_work(&masks, &cfg),
        );
        let report = theorem1_with_progress(&masks, &cfg, &mut |d, t| progress.update(d, t))?;
        progress.finish();
        print!("{report}");
        println!();
    }
    Ok(())
}
