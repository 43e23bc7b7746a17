#!/usr/bin/env python3
"""Print a masks.json (the masks.json schema) of a chain structure for `adacred truth` scaling runs.

The chain is g_{d-1} -> g_{d-2} -> ... -> g_0 -> r (c^{g->g}[i][i+1] = 1, c^{g->r}[0] = 1), the
structure of the `truth` size test in tests/robustness_cli.rs: every latent is in g^min and the
depth of the summary graph is d. With m >= 1 (default 1) action a_0 feeds g_0 and, unless
--no-policy, the behavior policy reads g_0 (so `truth` runs three checks: corrected, paper form,
do(a)). Standard library only:

    python3 scripts/chain_masks.py 300 > /tmp/chain300.json
    /usr/bin/time -f "%e s %M KB" target/release/adacred truth --masks /tmp/chain300.json
"""

import argparse
import json


def chain(d, m, policy, self_loops):
    gg = [[1 if (j == i + 1 or (self_loops and j == i)) else 0 for j in range(d)] for i in range(d)]
    unit = [1 if i == 0 else 0 for i in range(d)]
    out = {
        "g_to_g": gg,
        "a_to_g": [[1 if (i == 0 and k == 0) else 0 for k in range(m)] for i in range(d)],
        "r_to_g": [0] * d,
        "g_to_r": unit,
        "a_to_r": [0] * m,
        "g_to_o": [1] * d,
    }
    if policy and m > 0:
        out["policy"] = [unit if k == 0 else [0] * d for k in range(m)]
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("d", type=int, help="number of latents (chain length)")
    ap.add_argument("--m", type=int, default=1, help="action dimensions (default 1)")
    ap.add_argument("--no-policy", action="store_true", help="exogenous actions (no policy key)")
    ap.add_argument("--self-loops", action="store_true", help="add g_i -> g_i edges")
    a = ap.parse_args()
    if a.d < 1 or a.m < 0:
        ap.error("need d >= 1 and m >= 0")
    print(json.dumps(chain(a.d, a.m, not a.no_policy, a.self_loops)))


if __name__ == "__main__":
    main()
