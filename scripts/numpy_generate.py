#!/usr/bin/env python3
"""Plain numpy implementation of adacred's linear-Gaussian generator, for speed comparison.

Reads the model from a dataset directory written by `adacred generate` (weights.json), so both
implementations run exactly the same model (not the same random numbers):

    g_t = W g_{t-1} + B a_{t-1} + w_rg r_{t-1} + s_g * eps,   r_t = w_gr . g_{t-1} + w_ar . a_{t-1} + s_r * eps
    a_t ~ N(0, scale^2 I) (exogenous), g_0 ~ N(0, I), r_0 = 0

Vectorized over episodes (one (N x d) @ (d x d) product per time step), which is the fast way to
write this in numpy. Optional --csv writes `episode,t,g0..,a0..,r` with numpy.savetxt (%.18e),
which `adacred` must load (Dataset::read_csv).

Usage:
    python scripts/numpy_generate.py DIR [--episodes 10000] [--horizon 101] [--repeat 3] [--csv OUT]
"""
import argparse
import json
import time

import numpy as np


def generate(w, n, horizon, rng):
    d, m = w["d"], w["m"]
    W = np.array(w["g_to_g"])
    B = np.array(w["a_to_g"])
    rg = np.array(w["r_to_g"])
    gr = np.array(w["g_to_r"])
    ar = np.array(w["a_to_r"])
    sg, sr = w["latent_noise_scale"], w["reward_noise_scale"]
    pol = w["policy"]
    assert w["mechanism"] == "linear" and w["reward"] == "linear" and pol["kind"] == "exogenous"
    sa = pol["scale"]
    G = np.empty((horizon, n, d))
    A = np.empty((horizon, n, m))
    R = np.empty((horizon, n))
    G[0] = rng.standard_normal((n, d))
    R[0] = 0.0
    A[0] = sa * rng.standard_normal((n, m))
    Wt, Bt = W.T.copy(), B.T.copy()
    for t in range(1, horizon):
        G[t] = G[t - 1] @ Wt + A[t - 1] @ Bt + np.outer(R[t - 1], rg) + sg * rng.standard_normal((n, d))
        R[t] = G[t - 1] @ gr + A[t - 1] @ ar + sr * rng.standard_normal(n)
        A[t] = sa * rng.standard_normal((n, m))
    return G, A, R


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--episodes", type=int, default=10000)
    ap.add_argument("--horizon", type=int, default=101)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--csv")
    args = ap.parse_args()
    with open(f"{args.dir}/weights.json") as f:
        w = json.load(f)
    rng = np.random.default_rng(args.seed)
    best = float("inf")
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        G, A, R = generate(w, args.episodes, args.horizon, rng)
        best = min(best, time.perf_counter() - t0)
    values = args.episodes * args.horizon * w["d"]
    print(f"numpy {np.__version__}: {args.episodes} x {args.horizon} rows, d = {w['d']}: "
          f"best {best:.3f} s = {values / best / 1e6:.1f} M latent values/s")
    if args.csv:
        n, T, d, m = args.episodes, args.horizon, w["d"], w["m"]
        ep = np.repeat(np.arange(n), T)[:, None].astype(float)
        tt = np.tile(np.arange(T), n)[:, None].astype(float)
        table = np.hstack([ep, tt, G.transpose(1, 0, 2).reshape(n * T, d),
                           A.transpose(1, 0, 2).reshape(n * T, m), R.T.reshape(n * T, 1)])
        header = ",".join(["episode", "t"] + [f"g{i}" for i in range(d)] + [f"a{k}" for k in range(m)] + ["r"])
        t0 = time.perf_counter()
        np.savetxt(args.csv, table, delimiter=",", header=header, comments="")
        dt = time.perf_counter() - t0
        size = __import__("os").path.getsize(args.csv)
        print(f"numpy.savetxt: {n * T} rows in {dt:.2f} s = {size / dt / 2**20:.1f} MiB/s")


if __name__ == "__main__":
    main()
