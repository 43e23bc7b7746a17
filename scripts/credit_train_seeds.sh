#!/usr/bin/env bash
# How robust is the credit preset's mask on ONE dataset? (docs/EXPERIMENTS.md, "In verify
# --with-model"). Generates the data of GENERATOR_CONFIG once, trains `adacred train --preset
# credit` at STEPS per stage with train.seed = 0 .. N-1 (the seed also picks the held-out split),
# two jobs at a time with one thread each, reads each run's credit (`adacred credit --json`) and
# prints each seed's credit mask and hard keep rates, then how many are exactly g^min.
#
#   scripts/credit_train_seeds.sh GENERATOR_CONFIG STEPS N OUT_DIR
#
# A companion instance's config, e.g. data seed 4 at 300 episodes (verify --with-model's):
#   cargo run --release --example credit_study -- --grid preset --cell 0 --data-config 4 > c4.json
# Needs python3 (standard library only) for the JSON edits; ADACRED overrides the binary.
set -euo pipefail
cfg=${1:?GENERATOR_CONFIG}; steps=${2:?STEPS}; n=${3:?N}; out=${4:?OUT_DIR}
bin=${ADACRED:-target/release/adacred}
mkdir -p "$out"
"$bin" generate --config "$cfg" --out "$out/data" > /dev/null
"$bin" train --print-default-config --preset credit > "$out/preset.json"
run() {
  local s=$1
  # the preset with only the seed and the steps changed (warm-up a tenth, as `set_steps` does)
  python3 - "$out/preset.json" "$steps" "$s" > "$out/rc$s.json" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))
steps, seed = int(sys.argv[2]), int(sys.argv[3])
c["train"].update(seed=seed, stage1_steps=steps, stage2_steps=steps,
                  warmup_steps=max(steps // 10, 1), progress=False)
print(json.dumps(c))
PY
  rm -rf "$out/r$s"
  RAYON_NUM_THREADS=1 "$bin" train --data "$out/data" --config "$out/rc$s.json" \
    --out "$out/r$s" > "$out/train$s.log" 2>&1
  "$bin" credit --run "$out/r$s" --json > "$out/credit$s.json"
}
for ((s = 0; s < n; s += 2)); do
  run "$s" &
  if ((s + 1 < n)); then run $((s + 1)); fi
  wait
done
python3 - "$out" "$n" <<'PY'
import json, os, sys
out, n = sys.argv[1], int(sys.argv[2])
exact = 0
for s in range(n):
    path = os.path.join(out, f"credit{s}.json")
    if not os.path.exists(path):
        sys.exit(f"training seed {s}: no credit report ({path}); see train{s}.log")
    c = json.load(open(path))
    exact += c["g_min_exact"]
    rates = ", ".join(f"{r:.3f}" for r in c["spatial_hard_keep_rate"])
    print(f"seed {s}: keeps {c['credit_mask']}, g^min {c['g_min']}, exact {c['g_min_exact']}; "
          f"hard keep rates [{rates}]")
print(f"exactly g^min on {exact} of {n} training seeds")
PY
