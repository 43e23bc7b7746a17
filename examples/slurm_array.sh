#!/bin/bash
# Runs an adacred sweep as a Slurm job array: each array task runs one deterministic shard
# (cells whose index = k-1 mod N), then a dependent job merges the shards and checks that no
# cell is missing or duplicated.
#
# Submit (N = 8 shards):
#   N=8 sbatch --array=0-7 examples/slurm_array.sh
#   sbatch --dependency=afterok:<array job id> --export=ALL,MERGE=1,N=8 examples/slurm_array.sh
# A shard that was killed (time limit, preemption) resumes where it stopped when resubmitted.
#SBATCH --job-name=adacred-sweep
#SBATCH --cpus-per-task=4
#SBATCH --time=02:00:00
#SBATCH --output=sweep-%A_%a.log
set -euo pipefail

GRID=${GRID:-examples/sweep_grid.toml}
N=${N:-8}
OUTDIR=${OUTDIR:-sweep-out}
ADACRED=${ADACRED:-adacred}
mkdir -p "$OUTDIR"

if [[ "${MERGE:-0}" == "1" ]]; then
  "$ADACRED" sweep merge --grid "$GRID" --out "$OUTDIR/results.jsonl" "$OUTDIR"/shard-*-of-"$N".jsonl
  "$ADACRED" plot --results "$OUTDIR/results.jsonl" --out "$OUTDIR/figures"
  exit 0
fi

K=$((SLURM_ARRAY_TASK_ID + 1))
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-4}
"$ADACRED" sweep --grid "$GRID" --shard "$K/$N" --no-progress \
  --out "$OUTDIR/shard-$K-of-$N.jsonl"
