#!/usr/bin/env bash
# Mutation score of the theorem code (docs/THEORY.md, "Mutation score"): cargo-mutants over
# causal/src/{theorem1,masks,theory}.rs, causal/src/dsep/ and causal/src/recover/, run against
# the causal and proofs-tests suites (the slow calibration tests left out).
#
# Mutants are applied in place in a scratch worktree of HEAD (default /tmp/adacred-mutants, its
# own target dir), never in this checkout. --iterate skips mutants an earlier run caught or
# found unviable, so the run resumes across sittings; results accumulate in OUT (default
# mutants-out/, ignored by git): caught.txt, missed.txt, timeout.txt, unviable.txt.
#
# Needs `cargo install cargo-mutants` (27.x). Extra arguments go to cargo-mutants, e.g.
# `scripts/mutants.sh --file causal/src/masks.rs` to run that file only, `--list` to count.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
work=${ADACRED_MUTANTS_WORKTREE:-/tmp/adacred-mutants}
out=${ADACRED_MUTANTS_OUT:-$root/mutants-out}
if [ ! -d "$work" ]; then
    git -C "$root" worktree add --detach "$work" HEAD
else
    git -C "$work" checkout --quiet --detach "$(git -C "$root" rev-parse HEAD)"
fi
mkdir -p "$out"
cd "$work"
export CARGO_PROFILE_RELEASE_DEBUG=0 CARGO_PROFILE_RELEASE_INCREMENTAL=true
files=(--file causal/src/theorem1.rs --file causal/src/masks.rs --file 'causal/src/recover/*.rs'
       --file causal/src/theory.rs --file 'causal/src/dsep/*.rs')
# a --file among the arguments replaces the default set (one file at a time)
for a in "$@"; do
    if [ "$a" = "--file" ]; then files=(); fi
done
exec nice -n 10 cargo mutants --in-place --baseline skip --iterate -p adacred-causal \
  "${files[@]}" "$@" \
  --test-package adacred-causal,adacred-proofs-tests \
  --profile release --timeout 60 --build-timeout 900 \
  -o "$out" \
  -- --lib --test dsep --test dsep_oracle --test theorem1 --test theorem1_sweep \
     --test recover --test fullci_batched --test population \
     --test structure --test population_dsep --test e1_reward_feedback \
     --test e2_behavior_policy --test e3_lqr_support --test e4_paper_sets --test e5_compact \
     --test theorem2 --test consistency --test sample_level
