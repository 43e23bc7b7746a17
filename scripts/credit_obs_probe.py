#!/usr/bin/env python3
"""Which patch sets predict future reward best from the *observations*?

A diagnostic for the model's credit (docs/EXPERIMENTS.md, "Credit and g^min"). For every set S
of k patches it fits the standardized rewards r_{t+1..t+H} from the patches of S at t, the
actions a_t..a_{t+H-1}, a_{t-1} and r_t, by ridge regression on all degree-2 monomials (the
reward is quadratic in the latents), on 80% of the episodes, and prints the held-out R². The
same fit from the latents of S themselves is the reference: there, Theorem 1 says g^min is
sufficient, so no other k-set should beat it by more than the estimation noise.

If a set other than g^min wins from the patches but not from the latents, the rendering lost
what g^min's patches carry, and a credit trained to predict reward from patches is right to
prefer the other set.

Usage:
  adacred generate --config CONFIG.json --out DIR --format npy
  python3 scripts/credit_obs_probe.py DIR --k 4 [--horizons 5] [--top 8]
  python3 scripts/credit_obs_probe.py DIR --sets 1,2,4,6,7 [--sets ...]   # only these (and g^min)
  python3 scripts/credit_obs_probe.py DIR --plus-one   # g^min plus each non-member latent
  python3 scripts/credit_obs_probe.py DIR --minus-one  # g^min less each member: its margin

`--sets` scores only the named patch sets and g^min: cheap enough for large samples (e.g. the
same generator config with ten times the episodes), to ask whether an ordering seen on the
training data's size holds as the sample grows.

Needs numpy only. DIR must hold observations.npy (patch observations, `patch_dim` 4 unless
--patch-dim says otherwise) and trajectories.npy with its columns file.
"""
import argparse
import itertools
import json
import os

import numpy as np


def poly2(x):
    """1, x and every x_i x_j (i <= j)."""
    n, k = x.shape
    iu = np.triu_indices(k)
    q = (x[:, :, None] * x[:, None, :])[:, iu[0], iu[1]]
    return np.concatenate([np.ones((n, 1)), x, q], 1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dir")
    ap.add_argument("--k", type=int, default=4, help="patches per set")
    ap.add_argument("--horizons", type=int, default=5, help="H: rewards r_{t+1..t+H}")
    ap.add_argument("--patch-dim", type=int, default=4)
    ap.add_argument("--ridge", type=float, default=1.0, help="ridge penalty (standardized features)")
    ap.add_argument("--top", type=int, default=8)
    ap.add_argument("--sets", action="append", default=[],
                    help="score only this comma-separated patch set (repeatable) and g^min")
    ap.add_argument("--plus-one", action="store_true",
                    help="also score g^min plus each latent outside it (implies named sets)")
    ap.add_argument("--minus-one", action="store_true",
                    help="also score g^min less each member, and print each member's margin: "
                         "what it adds to g^min's held-out R² from the latents (implies named sets)")
    a = ap.parse_args()
    tr = np.load(os.path.join(a.dir, "trajectories.npy"))
    obs = np.load(os.path.join(a.dir, "observations.npy"))
    with open(os.path.join(a.dir, "trajectories.columns.json")) as f:
        cols = json.load(f)
    with open(os.path.join(a.dir, "masks.json")) as f:
        masks = json.load(f)
    gmin = g_min(masks)
    ep, t = tr[:, 0].astype(int), tr[:, 1].astype(int)
    gi = [i for i, c in enumerate(cols) if c.startswith("g")]
    ai = [i for i, c in enumerate(cols) if c.startswith("a")]
    r = tr[:, cols.index("r")]
    rs = (r - r.mean()) / r.std()
    h, p = a.horizons, a.patch_dim
    npatch = obs.shape[1] // p
    rows = np.array([i for i in range(len(tr) - h) if t[i] >= 1 and ep[i + h] == ep[i]])
    y = np.stack([rs[rows + j] for j in range(1, h + 1)], 1)
    acts = np.concatenate([tr[rows + j][:, ai] for j in range(h)], 1)
    ctx = np.concatenate([tr[rows - 1][:, ai], rs[rows][:, None]], 1)
    train = (ep[rows] % 5) != 0

    def r2(feat):
        x = poly2(np.concatenate([feat, acts, ctx], 1))
        mu, sd = x[train].mean(0), x[train].std(0) + 1e-9
        mu[0], sd[0] = 0.0, 1.0
        x = (x - mu) / sd
        w = np.linalg.solve(x[train].T @ x[train] + a.ridge * np.eye(x.shape[1]),
                            x[train].T @ y[train])
        e = y[~train] - x[~train] @ w
        sst = ((y[~train] - y[train].mean(0)) ** 2).sum()
        return 1.0 - (e ** 2).sum() / sst, (e ** 2).sum(1), sst

    if a.plus_one:
        a.sets += [",".join(map(str, sorted(gmin + [i]))) for i in range(len(gi)) if i not in gmin]
    if a.minus_one:
        a.sets += [",".join(str(k) for k in gmin if k != m) for m in gmin if len(gmin) > 1]
    if a.sets:
        named = [tuple(sorted(int(v) for v in x.split(","))) for x in a.sets]
        bad = [s for s in named if not s or max(s) >= npatch]
        if bad:
            ap.error(f"--sets {list(bad[0])}: patch indices are 0..{npatch - 1}")
        sets = list(dict.fromkeys(named + [tuple(gmin)]))
    else:
        sets = list(itertools.combinations(range(npatch), a.k))
    res, sq, lat_r2 = [], {}, {}
    for s in sets:
        from_patches, sq[s], sst = r2(np.concatenate([obs[rows][:, j * p:(j + 1) * p] for j in s], 1))
        from_latents = (r2(np.stack([tr[rows][:, gi[j]] for j in s], 1))[0]
                        if all(j < len(gi) for j in s) else float("nan"))
        res.append((from_patches, s, from_latents))
        lat_r2[s] = from_latents
    res.sort(key=lambda z: -z[0])
    best_lat = max((z for z in res if not np.isnan(z[2])), key=lambda z: z[2])
    print(f"{len(rows)} rows ({int(train.sum())} fitted, {int((~train).sum())} held out)")
    print(f"g^min = {gmin}; patches >= {len(gi)} are pure noise")
    print("| rank | patch set | held-out R² from patches | from latents |")
    print("|---|---|---|---|")
    for i, (v, s, lat) in enumerate(res):
        if i < a.top or list(s) == gmin:
            tag = " (g^min)" if list(s) == gmin else ""
            print(f"| {i + 1} | {list(s)}{tag} | {v:.4f} | {lat:.4f} |")
    if a.sets:
        # R²(S) − R²(g^min) from the patches on the same held-out rows, with a 95% interval
        # from the spread of the per-episode differences (rows of one episode are dependent,
        # episodes are independent: a cluster-robust normal interval)
        held = ep[rows][~train]
        ids, inv = np.unique(held, return_inverse=True)
        for s in sets:
            if s == tuple(gmin):
                continue
            per_ep = np.bincount(inv, weights=sq[tuple(gmin)] - sq[s], minlength=len(ids))
            diff = per_ep.sum() / sst
            se = np.sqrt(len(ids)) * per_ep.std(ddof=1) / sst
            print(f"R²({list(s)}) − R²(g^min) from the patches: {diff:+.4f} "
                  f"(95% interval {diff - 1.96 * se:+.4f} to {diff + 1.96 * se:+.4f}, "
                  f"{len(ids)} held-out episodes); from the latents: "
                  f"{lat_r2[s] - lat_r2[tuple(gmin)]:+.4f}")
    if a.minus_one:
        # a member's margin: R²(g^min) − R²(g^min less it), from the latents (Theorem 1's
        # objects); the weakest margin says how hard exact g^min is for a predictive credit
        margins = {m: lat_r2[tuple(gmin)] - lat_r2[tuple(k for k in gmin if k != m)]
                   for m in gmin if len(gmin) > 1}
        print("member margins from the latents: "
              + ", ".join(f"g{m} {v:+.4f}" for m, v in margins.items())
              + (f"; weakest g{min(margins, key=margins.get)} {min(margins.values()):+.4f}"
                 if margins else ""))
    what = "from the latents" + (" among these sets" if a.sets else "")
    print(f"best set {what}: {list(best_lat[1])} (R² {best_lat[2]:.4f})")


def g_min(masks):
    """Latents with a directed path to the reward (masks.json: g_to_g[i][j] = 1 means
    g_j -> g_i, row = child; g_to_r[i] = 1 means g_i -> r)."""
    cgg, cgr = masks["g_to_g"], masks["g_to_r"]
    d = len(cgr)
    reach = {i for i in range(d) if cgr[i]}
    changed = True
    while changed:
        changed = False
        for i in range(d):
            if i not in reach and any(cgg[k][i] and k in reach for k in range(d)):
                reach.add(i)
                changed = True
    return sorted(reach)


if __name__ == "__main__":
    main()
