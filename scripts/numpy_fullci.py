#!/usr/bin/env python3
"""FullCI (Fisher-z + Holm, corrected Theorem 2) in vectorised numpy: the peer of
`adacred recover` on the same trajectories.npy.

One covariance of the lagged columns [g@-1, a@-1, r@-1 | g@0, r@0] (numpy's BLAS), one inverse
of the lagged block, and every target's partial correlations from the block inverse:
rho_j = beta_j / sqrt(s * A_jj + beta_j^2) with A = inv(S_LL), beta = A S_LY, s = S_YY - S_YL beta
(correlation units), z = sqrt(n - k - 3) atanh(rho), two-sided p, Holm over all tests.

Usage: scripts/numpy_fullci.py DATASET_DIR_OR_NPY [--alpha 0.05] [--compare ADACRED_JSON]
Prints one JSON line: seconds (whole script after imports), peak RSS, n, d, m, edges, and, with
--compare (the output of `adacred recover --json`), whether the masks agree and the largest
|p - p_adacred| over all tests.
"""
import argparse
import json
import os
import resource
import sys
import time

T0 = time.perf_counter()
import numpy as np  # noqa: E402
from math import erfc, sqrt  # noqa: E402


def load(path):
    if os.path.isdir(path):
        path = os.path.join(path, "trajectories.npy")
    names = json.load(open(path[: -len(".npy")] + ".columns.json"))
    x = np.load(path, mmap_mode="r")
    d = sum(1 for c in names if c.startswith("g"))
    m = len(names) - 3 - d
    return np.asarray(x), d, m


def lagged(x, d, m):
    ep = x[:, 0]
    same = ep[1:] == ep[:-1]
    prev = x[:-1][same][:, 2:]  # g, a, r at t-1
    cur = x[1:][same]
    targets = np.concatenate([cur[:, 2 : 2 + d], cur[:, 2 + d + m : 3 + d + m]], axis=1)
    return prev, targets


def holm(p):
    order = np.argsort(p, kind="stable")
    k = len(p)
    adj = np.maximum.accumulate((k - np.arange(k)) * p[order])
    out = np.empty(k)
    out[order] = np.minimum(adj, 1.0)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("data")
    ap.add_argument("--alpha", type=float, default=0.05)
    ap.add_argument("--compare")
    a = ap.parse_args()
    x, d, m = load(a.data)
    lag, tgt = lagged(x, d, m)
    n, k = lag.shape
    z = np.concatenate([lag, tgt], axis=1)
    del x
    c = np.cov(z, rowvar=False)
    del z
    sd = np.sqrt(np.diag(c))
    r = c / np.outer(sd, sd)
    rll, rlt = r[:k, :k], r[:k, k:]
    inv = np.linalg.inv(rll)
    beta = inv @ rlt
    s = 1.0 - np.einsum("ij,ij->j", rlt, beta)
    rho = beta / np.sqrt(s[None, :] * np.diag(inv)[:, None] + beta**2)
    rho = np.clip(rho, -1 + 2.2e-16, 1 - 2.2e-16)
    zs = np.sqrt(n - (k - 1) - 3) * np.arctanh(rho)
    p = np.vectorize(lambda v: erfc(abs(v) / sqrt(2.0)))(zs)  # (k candidates, d + 1 targets)
    adj = holm(p.T.ravel()).reshape(d + 1, k)
    edges = adj <= a.alpha
    out = {
        "seconds": round(time.perf_counter() - T0, 3),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "n": int(n),
        "d": d,
        "m": m,
        "edges": int(edges.sum()),
        "numpy": np.__version__,
    }
    if a.compare:
        ours = json.load(open(a.compare))
        pv = ours["p_values"]
        # adacred's p_values blocks: g_to_g[i][j], a_to_g[i][k], r_to_g[i], g_to_r[j], a_to_r[k]
        mine = np.zeros((d + 1, k))
        mine[:d, :d] = np.array(pv["g_to_g"])
        if m:
            mine[:d, d : d + m] = np.array(pv["a_to_g"])
            mine[d, d : d + m] = np.array(pv["a_to_r"])
        mine[:d, d + m] = np.array(pv["r_to_g"])
        mine[d, :d] = np.array(pv["g_to_r"])
        tested = np.ones((d + 1, k), dtype=bool)
        tested[d, d + m] = False  # r@-1 -> r@0 is not a FullCI test
        out["max_abs_p_gap"] = float(np.abs(mine - p.T)[tested].max())
        mk = ours["masks"]
        est = np.zeros((d + 1, k), dtype=bool)
        est[:d, :d] = np.array(mk["g_to_g"], dtype=bool)
        if m:
            est[:d, d : d + m] = np.array(mk["a_to_g"], dtype=bool)
            est[d, d : d + m] = np.array(mk["a_to_r"], dtype=bool)
        est[:d, d + m] = np.array(mk["r_to_g"], dtype=bool)
        est[d, :d] = np.array(mk["g_to_r"], dtype=bool)
        out["masks_agree"] = bool((est[tested] == edges[tested]).all())
    print(json.dumps(out))


if __name__ == "__main__":
    sys.exit(main())
