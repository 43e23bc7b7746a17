#!/usr/bin/env python3
"""Where each g^min member sits in the true graph, and which ones a trained credit dropped.

For every seed: the g^min members with their distance to r (g->g steps to a reward parent,
plus the g->r edge; DESIGN.md section 3 lags), the mediated members (distance >= 2) and the
sources among them (no latent parent but themselves). With --jsonl, also the credit's misses
of that seed's row: each dropped member (distance, latent parents, children) and each
non-member kept (its latent parents in g^min).

    # the data of a credit_study cell, one directory per seed
    for s in 0 1 2 3 4 5 6 7 8 9; do
      cargo run --release --example credit_study -- --grid preset --cell 4 --data-config $s > cfg$s.json
      adacred generate --config cfg$s.json --out d$s
    done
    scripts/gmin_paths.py --masks 'd{seed}/masks.json' --seeds 10 \\
        --jsonl docs/figures/credit_preset.jsonl \\
        --cell '{"data_d": 8, "data_distractors": 3, "steps": 3200, "spatial_keep": 0.5, "data_episodes": 300}'

Standard library only.
"""
import argparse
import json
import sys

UNREACHED = None


def distances(masks):
    """Distance of each latent to r (None when no directed path reaches r)."""
    gg, gr = masks["g_to_g"], masks["g_to_r"]
    d = len(gr)
    dist = [1 if gr[i] else UNREACHED for i in range(d)]
    changed = True
    while changed:
        changed = False
        for child in range(d):
            if dist[child] is None:
                continue
            for parent in range(d):
                if gg[child][parent] and (dist[parent] is None or dist[child] + 1 < dist[parent]):
                    dist[parent] = dist[child] + 1
                    changed = True
    return dist


def parents(masks, i):
    return [j for j, e in enumerate(masks["g_to_g"][i]) if e and j != i]


def children(masks, i):
    return [c for c, row in enumerate(masks["g_to_g"]) if row[i] and c != i]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--masks", required=True, help="masks.json path with {seed} in it")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--jsonl", help="a credit_study JSONL: report the credit's misses")
    ap.add_argument("--cell", default="{}", help="JSON object: the cell fields a row must match")
    a = ap.parse_args()
    want = json.loads(a.cell)
    rows = {}
    if a.jsonl:
        for line in open(a.jsonl):
            r = json.loads(line)
            if all(r["cell"].get(k) == v for k, v in want.items()):
                rows.setdefault(r["seed"], r)
    for seed in range(a.seeds):
        masks = json.load(open(a.masks.format(seed=seed)))
        dist = distances(masks)
        gmin = [i for i, x in enumerate(dist) if x is not None]
        mediated = [i for i in gmin if dist[i] >= 2]
        sources = [i for i in mediated if not parents(masks, i)]
        line = f"seed {seed}: g^min {gmin}, distances {[dist[i] for i in gmin]}, " \
               f"mediated {mediated}, sources {sources}"
        r = rows.get(seed)
        if r is not None:
            if r["g_min"] != gmin:
                sys.exit(f"seed {seed}: the JSONL's g^min {r['g_min']} is not this graph's {gmin}")
            kept = r["credit_mask"]
            dropped = [f"g{i} (distance {dist[i]}; parents {parents(masks, i)}, children "
                       f"{children(masks, i)})" for i in gmin if i not in kept]
            proxies = [f"g{i} (parents in g^min {[p for p in parents(masks, i) if p in gmin]})"
                       for i in kept if i not in gmin]
            line += "; exact" if r["g_min_exact"] else \
                f"; dropped {dropped or '-'}; kept instead {proxies or 'no non-member latent'}"
        print(line)


if __name__ == "__main__":
    main()
