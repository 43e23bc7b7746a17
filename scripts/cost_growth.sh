#!/usr/bin/env bash
# The cost-growth table of docs/BENCHMARKS.md ("Cost growth past d = 50"): whole-process time
# and peak RSS of `adacred recover` (FullCI, Fisher-z + Holm, from the NPY) and of the numpy peer
# (scripts/numpy_fullci.py) on the same data, best of REPS runs, at each d given.
#
#   scripts/cost_growth.sh DATA_ROOT [REPS] [d ...]
#
# DATA_ROOT/dD must exist, made by
#   adacred generate --d D --m 2 --distractors 10 --density-gg 0.01 --episodes 1000 \
#       --horizon 101 --out DATA_ROOT/dD
# Needs python3 with numpy (OPENBLAS_CORETYPE left unset) and GNU time at /usr/bin/time.
set -euo pipefail
root=${1:?DATA_ROOT}; reps=${2:-3}; shift $(( $# >= 2 ? 2 : 1 ))
ds=${*:-50 100 200 500}
bin=${ADACRED:-target/release/adacred}
here=$(cd "$(dirname "$0")" && pwd)
best() { sort -n | head -1; }
printf "%s\n" "| d | adacred recover | peak RSS | numpy peer | peak RSS | masks agree | max abs dp |"
printf "%s\n" "|---|---|---|---|---|---|---|"
for d in $ds; do
  dir="$root/d$d"; tmp=$(mktemp -d)
  for _ in $(seq "$reps"); do
    /usr/bin/time -f "%e %M" -o "$tmp/t" "$bin" recover --data "$dir" --json > "$tmp/ours.json"
    cat "$tmp/t" >> "$tmp/ours"
    python3 "$here/numpy_fullci.py" "$dir" --compare "$tmp/ours.json" > "$tmp/peer.json"
    /usr/bin/time -f "%e %M" -o "$tmp/t" python3 "$here/numpy_fullci.py" "$dir" > /dev/null
    cat "$tmp/t" >> "$tmp/peer"
  done
  read -r ot orss < <(best < "$tmp/ours")
  read -r pt prss < <(best < "$tmp/peer")
  agree=$(python3 -c "import json;j=json.load(open('$tmp/peer.json'));print(j['masks_agree'], '%.1e' % j['max_abs_p_gap'])")
  printf "| %s | %s s | %s MB | %s s | %s MB | %s |\n" "$d" "$ot" "$((orss / 1024))" "$pt" "$((prss / 1024))" "${agree/ / | }"
  rm -rf "$tmp"
done
