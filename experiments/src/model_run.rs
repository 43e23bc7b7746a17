//! One model run of the credit experiments (`examples/credit_study.rs`,
//! `examples/ablations.rs`): train in a scratch directory, score the policy by rollouts in the
//! simulator, read the credit on held-out episodes, remove the directory.

use std::path::{Path, PathBuf};

use adacred_model::{
    CreditReport, RolloutConfig, RolloutReport, RunConfig, RunSummary, TrajectoryData,
    credit_analysis, evaluate_run, load_run, train,
};
use adacred_synthetic::GeneratorConfig;

use crate::Result;

/// What [`train_score_credit`] measured.
#[derive(Debug, Clone)]
pub struct ScoredRun {
    /// The training summary (final losses, wall seconds).
    pub summary: RunSummary,
    /// The rollout scores of the trained policy (normalized score: 100 · (R − R_random) /
    /// (R_expert − R_random)).
    pub rollouts: RolloutReport,
    /// The credit read on the held-out episodes (every step, batches of 64), when asked for.
    pub credit: Option<CreditReport>,
    /// Wall seconds of the rollouts and the credit reading.
    pub eval_seconds: f64,
}

/// A directory removed when dropped, so a failed run leaves nothing behind either.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Trains `rc` on `train_data` in `scratch` (made fresh, removed afterwards), scores the
/// trained policy by `rollout_episodes` rollouts of the simulator `sim` ([`evaluate_run`]),
/// and, with `held = Some(..)`, reads its credit on those episodes ([`credit_analysis`],
/// stride 1, batches of 64).
///
/// # Errors
/// The errors of [`train`], [`load_run`], [`evaluate_run`] and [`credit_analysis`].
pub fn train_score_credit(
    rc: &RunConfig,
    sim: &GeneratorConfig,
    train_data: &TrajectoryData,
    held: Option<&TrajectoryData>,
    rollout_episodes: usize,
    scratch: &Path,
) -> Result<ScoredRun> {
    let _ = std::fs::remove_dir_all(scratch);
    let guard = Scratch(scratch.to_path_buf());
    let summary = train(rc, train_data, &guard.0)?;
    let t_eval = std::time::Instant::now();
    let run = load_run(&guard.0)?;
    let rollouts = evaluate_run(
        &run,
        sim,
        &RolloutConfig {
            episodes: rollout_episodes,
            ..Default::default()
        },
    )?;
    let credit = held.map(|h| credit_analysis(&run, h, 1, 64)).transpose()?;
    Ok(ScoredRun {
        summary,
        rollouts,
        credit,
        eval_seconds: t_eval.elapsed().as_secs_f64(),
    })
}

/// A scratch directory for one run under the system's temp directory:
/// `adacred_{study}_{pid}_{seed}_{label}` with the label's non-alphanumeric characters dropped:
/// distinct for two processes or seeds, and for two cells whose labels differ in a letter or
/// digit (labels differing only in punctuation would share one).
pub fn scratch_dir(study: &str, seed: u64, label: &str) -> PathBuf {
    let label: String = label.chars().filter(char::is_ascii_alphanumeric).collect();
    std::env::temp_dir().join(format!(
        "adacred_{study}_{}_{seed}_{label}",
        std::process::id()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scratch_dirs_differ_by_study_seed_and_label_and_are_removed_on_drop() {
        let a = scratch_dir("s", 1, "paper / action (75/75)");
        assert!(a.ends_with(format!(
            "adacred_s_{}_1_paperaction7575",
            std::process::id()
        )));
        assert_ne!(a, scratch_dir("s", 2, "paper / action (75/75)"));
        assert_ne!(a, scratch_dir("t", 1, "paper / action (75/75)"));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("run");
        std::fs::create_dir_all(p.join("inner")).unwrap();
        drop(Scratch(p.clone()));
        assert!(!p.exists());
    }
}
