#!/usr/bin/env python3
"""Compare adacred's Lasso path with scikit-learn's `lasso_path` on the same data and λ grid.

Optional, run by hand (never in tests). First export the benchmark data from Rust:

    ADACRED_LASSO_EXPORT=/tmp/lasso_cmp cargo bench -p adacred-causal --bench lasso

then, in the venv with numpy + scikit-learn (python3 -m venv /work/venvs/sk &&
/work/venvs/sk/bin/pip install numpy scikit-learn):

    /work/venvs/sk/bin/python scripts/sklearn_lasso.py /tmp/lasso_cmp

The export holds the standardized design X (centered, divided by the population sd, so
X_j'X_j/n = 1), the centered targets, each target's λ grid and the Rust solutions at
tol = 1e-12 (duality gap <= tol * y'y, scikit-learn's own criterion). Both minimize
(1/2n)||y - Xb||^2 + λ||b||_1 with no intercept (the data are centered).

Agreement: for each target and λ, ||b_sk - b_rust||_inf divided by the target's path scale
max_λ ||b_sk(λ)||_inf, maximized over all targets and λ (target: <= 1e-6); also the per-λ
relative difference where ||b_sk(λ)||_inf >= 1e-3 of the path scale (at λ_max both solutions are
0 up to rounding, where a per-λ ratio is meaningless), and the number of support mismatches.
Pass --no-timing to skip the timing part.

Timing: the same operation as the Rust benchmark (the 50-λ path of every target) with
scikit-learn's default tol = 1e-4, (a) calling `lasso_path(X, y)` per target as a user would
(it computes the Gram per call, precompute='auto'), and (b) with the Gram and X'y computed
once and passed in, and (c) as (b) with check_input=False (skips scikit-learn's input and
Gram validation: its fastest use). The Rust time (default tol 1e-8, Gram and
centering included) was measured by the export run in the same session.
"""

import json
import os
import sys
import time

import numpy as np
import sklearn
from sklearn.linear_model import lasso_path


def main() -> None:
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    d = args[0] if args else "/tmp/lasso_cmp"
    x = np.load(f"{d}/x_std.npy")
    y = np.load(f"{d}/y_centered.npy")
    lambdas = np.load(f"{d}/lambdas.npy")
    coef_rust = np.load(f"{d}/coef_rust.npy")
    rust = json.load(open(f"{d}/rust_timing.json"))
    n, p = x.shape
    nt, k = lambdas.shape
    assert np.allclose((x * x).sum(0) / n, 1.0), "X must be standardized"

    # --- agreement at tight tolerance -------------------------------------------------------
    worst = 0.0  # relative to the target's path scale max_lambda ||b_sk(lambda)||_inf
    worst_at = None
    worst_per_lambda = 0.0  # relative to ||b_sk(lambda)||_inf, over lambda where that is >= 1e-3 * path scale
    support_mismatch = 0
    for t in range(nt):
        _, coefs, _ = lasso_path(x, y[:, t], alphas=lambdas[t], tol=1e-12, max_iter=1_000_000)
        path_scale = np.abs(coefs).max()
        for j in range(k):
            sk = coefs[:, j]
            rs = coef_rust[t, j]
            diff = np.abs(sk - rs).max()
            err = diff / path_scale
            if err > worst:
                worst, worst_at = err, (t, j)
            s = np.abs(sk).max()
            if s >= 1e-3 * path_scale:
                worst_per_lambda = max(worst_per_lambda, diff / s)
            # supports, ignoring entries below 1e-9 of the path scale (rounding-level entries)
            big = 1e-9 * path_scale
            support_mismatch += int(((np.abs(sk) > big) != (np.abs(rs) > big)).sum())
    print(f"max |b_sk - b_rust| / path scale over {nt} targets x {k} lambdas: {worst:.3e} at {worst_at}")
    print(f"max per-lambda relative difference (||b_sk|| >= 1e-3 path scale): {worst_per_lambda:.3e}")
    print(f"support mismatches (entries > 1e-9 path scale): {support_mismatch}")
    if "--no-timing" in sys.argv:
        return

    # --- timing at scikit-learn's default tol ---------------------------------------------
    def run_plain():
        for t in range(nt):
            lasso_path(x, y[:, t], alphas=lambdas[t])

    def run_gram():
        g = x.T @ x
        xy = x.T @ y
        for t in range(nt):
            lasso_path(x, y[:, t], alphas=lambdas[t], precompute=g, Xy=xy[:, t])

    def run_gram_nocheck():
        g = x.T @ x
        xy = x.T @ y
        for t in range(nt):
            lasso_path(
                x,
                y[:, t],
                alphas=lambdas[t],
                precompute=g,
                Xy=np.ascontiguousarray(xy[:, t]),
                check_input=False,
            )

    # The machine may be shared: report the minimum over runs (the least-disturbed run) and
    # the median, for both sides.
    times = {}
    mins = {}
    for name, f, reps in [
        ("plain", run_plain, 3),
        ("gram_once", run_gram, 3),
        ("gram_once_nocheck", run_gram_nocheck, 7),
    ]:
        runs = []
        for _ in range(reps):
            t0 = time.perf_counter()
            f()
            runs.append(time.perf_counter() - t0)
        runs.sort()
        times[name] = runs[len(runs) // 2]
        mins[name] = runs[0]
    r = rust["rust_path_all_targets_median_s"]
    r_min = min(rust["rust_path_all_targets_runs_s"])
    out = {
        "sklearn_version": sklearn.__version__,
        "numpy_version": np.__version__,
        "n": n,
        "features": p,
        "targets": nt,
        "n_lambdas": k,
        "max_rel_diff_path_scale": worst,
        "max_rel_diff_per_lambda": worst_per_lambda,
        "support_mismatches": support_mismatch,
        "rust_median_s": r,
        "sklearn_plain_median_s": times["plain"],
        "sklearn_gram_once_median_s": times["gram_once"],
        "sklearn_gram_once_nocheck_median_s": times["gram_once_nocheck"],
        "ratio_plain": times["plain"] / r,
        "ratio_gram_once": times["gram_once"] / r,
        "ratio_gram_once_nocheck": times["gram_once_nocheck"] / r,
        "rust_min_s": r_min,
        "sklearn_min_s": mins,
        "ratio_min_plain": mins["plain"] / r_min,
        "ratio_min_gram_once": mins["gram_once"] / r_min,
        "ratio_min_gram_once_nocheck": mins["gram_once_nocheck"] / r_min,
        "loadavg_after": os.getloadavg(),
    }
    print(json.dumps(out, indent=2))
    with open(f"{d}/sklearn_result.json.tmp", "w") as fh:
        json.dump(out, fh, indent=2)
    os.replace(f"{d}/sklearn_result.json.tmp", f"{d}/sklearn_result.json")


if __name__ == "__main__":
    main()
