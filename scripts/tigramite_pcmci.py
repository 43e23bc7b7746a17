#!/usr/bin/env python3
"""Tigramite PCMCI / FullCI (ParCorr, tau = 1) on an adacred dataset: the peer of `adacred recover`.

Optional comparison script (never used by tests or CI). It reads `trajectories.csv` (header
`episode,t,g0..,a0..,r`) and `masks.json` of a dataset directory written by `adacred generate`,
runs Tigramite on the same lagged problem as `adacred recover` (FullCI, corrected Theorem 2),
times it, and scores the result against the truth exactly as
`adacred_causal::recover::compare_masks` does.

Lagged problem (README, "Lag convention": slice t-1 produces slice t): variables
X = (g_0..g_{d-1}, a_0..a_{m-1}, r), N = d + m + 1, in Tigramite's order [g..., a..., r].
Targets g_{i,t} and r_t; candidate parents every variable at t-1. Links INTO actions are not
tested (`link_assumptions` gives actions no parents: the behaviour policy is exogenous and our
FullCI has no action targets either), contemporaneous links are not tested (tau_min = 1).

Episode boundaries (the choice, `--episodes`):
  * `concat` (default): episodes are concatenated with one separator row of `missing_flag`
    between them; Tigramite drops every sample whose own window (Y at t and the lags it uses)
    touches a missing row, so no sample straddles two episodes. FullCI then uses every
    within-episode transition (t = 1..T-1, as adacred does) except t = 1 of the first episode
    (Tigramite's default cut_off = 2*tau_max at the series start); MCI tests whose conditions
    reach t-2 also lose t = 1 of each episode. Fast: one dataset, vectorized sample selection.
  * `multiple`: one dataset per episode (`analysis_mode='multiple'`); cut_off = 2*tau_max then
    applies to every episode (t = 2..T-1: 99 of 100 transitions), and Tigramite builds every
    test's array in a Python loop over the episodes (slower).
  On a d = 8, 10k-transition dataset both modes give the same F1; their p-values differ only
  through those ~1% of samples.

Scoring: the raw lag-1 p-values of the tested family (targets g_t, r_t × parents
g_{t-1}, a_{t-1}, r_{t-1}: (d+1)(d+m+1) tests, the same family as adacred's FullCI, r→r
included in the family) are corrected here with Holm and with Benjamini-Hochberg (the same
definitions as adacred's `multitest`), edge iff adjusted p <= alpha; Tigramite's own
`fdr_method='fdr_bh'` (over all its tested lagged links) is reported too. F1 pools the blocks
g_to_g (d x d, diagonal included), a_to_g, r_to_g, g_to_r, a_to_r; r→r is excluded.

With `--adacred BIN` the script also runs `BIN recover --data DIR --json` with Holm and with
BH in the same run, times their wall clock (CSV parsing included) and scores their masks with
the same Python code (cross-checked against the metrics adacred prints).

With `--save-graph FILE` the script also saves each method's decision as a Tigramite graph
(`np.save` of a `<U3` array (N, N, 2): graph[i, j, 1] = "-->" when variable i at t-1 is a parent
of j at t; lag 0 empty), which `adacred score --truth DATASET_DIR --estimate FILE` grades. The
lag-1 links are those the script scores, decided with `--save-correction` (default `holm`, the
default of `adacred recover`; `bh`, `none`, or `tigramite` for Tigramite's own
`results["graph"]` at `alpha_level` without correction). With `--method both` FILE gets the
PCMCI graph and FILE with `_fullci` before its extension the FullCI graph.

Usage:
  python scripts/tigramite_pcmci.py DATASET_DIR \
      [--method pcmci|fullci|both] [--episodes concat|multiple] [--max-episodes K] \
      [--pc-alpha 0.2] [--alpha 0.05] [--adacred target/release/adacred] [--json OUT.json] \
      [--save-graph graph.npy] [--save-correction holm|bh|none|tigramite]
"""

import argparse
import json
import os
import subprocess
import sys
import time

# Single-threaded BLAS unless the caller says otherwise: Tigramite's tests are many small
# least-squares fits, and on the shared 2-core machine OpenBLAS with 2 threads was 1.8-7x SLOWER
# per lstsq (e.g. 100k x 52: 179 ms with 1 thread, 324 ms with 2), so this is the peer's best
# setting, not a handicap.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from tigramite import data_processing as pp  # noqa: E402
from tigramite.independence_tests.parcorr import ParCorr  # noqa: E402
from tigramite.pcmci import PCMCI  # noqa: E402

MISSING = -9.87654321e300


def load_csv(path, max_episodes=None):
    with open(path) as f:
        header = f.readline().strip().split(",")
    d = sum(1 for h in header[2:] if h.startswith("g"))
    m = len(header) - 3 - d
    arr = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    ep = arr[:, 0].astype(np.int64)
    # episodes are contiguous (adacred's reader enforces it)
    starts = np.flatnonzero(np.r_[True, ep[1:] != ep[:-1]])
    ends = np.r_[starts[1:], len(ep)]
    if max_episodes is not None:
        starts, ends = starts[:max_episodes], ends[:max_episodes]
    episodes = [arr[s:e, 2:] for s, e in zip(starts, ends)]
    return d, m, episodes


def truth_matrix(masks, d, m):
    """Truth as an (N parents) x (N targets) 0/1 array in Tigramite orientation [i, j]."""
    n = d + m + 1
    t = np.zeros((n, n), dtype=bool)
    for i in range(d):
        for j in range(d):
            t[j, i] = masks["g_to_g"][i][j] == 1  # g_j,t-1 -> g_i,t
        for k in range(m):
            t[d + k, i] = masks["a_to_g"][i][k] == 1
        t[d + m, i] = masks["r_to_g"][i] == 1
        t[i, d + m] = masks["g_to_r"][i] == 1
    for k in range(m):
        t[d + k, d + m] = masks["a_to_r"][k] == 1
    return t


def family(d, m):
    """(parent i, target j) of every test in adacred's FullCI family, and the scored subset."""
    n = d + m + 1
    targets = list(range(d)) + [d + m]
    fam = [(i, j) for j in targets for i in range(n)]
    scored = [(i, j) for (i, j) in fam if not (i == d + m and j == d + m)]  # r -> r excluded
    return fam, scored


def holm(p):
    p = np.asarray(p, dtype=float)
    k = len(p)
    order = np.argsort(p, kind="stable")
    adj = np.empty(k)
    running = 0.0
    for rank, idx in enumerate(order):
        running = max(running, min(1.0, (k - rank) * p[idx]))
        adj[idx] = running
    return adj


def bh(p):
    p = np.asarray(p, dtype=float)
    k = len(p)
    order = np.argsort(p, kind="stable")
    adj = np.empty(k)
    running = 1.0
    for rank in range(k - 1, -1, -1):
        idx = order[rank]
        running = min(running, p[idx] * k / (rank + 1))
        adj[idx] = min(running, 1.0)
    return adj


def score(est, truth, scored):
    tp = fp = fn = 0
    for i, j in scored:
        t, e = bool(truth[i, j]), bool(est[i, j])
        tp += t and e
        fp += (not t) and e
        fn += t and (not e)
    prec = 1.0 if tp + fp == 0 else tp / (tp + fp)
    rec = 1.0 if tp + fn == 0 else tp / (tp + fn)
    f1 = 0.0 if prec + rec == 0 else 2 * prec * rec / (prec + rec)
    return {"tp": tp, "fp": fp, "fn": fn, "precision": prec, "recall": rec, "f1": f1}


def decide(p_lag1, fam, correction, alpha, n):
    raw = np.array([p_lag1[i, j] for i, j in fam])
    adj = {"none": lambda x: x, "holm": holm, "bh": bh}[correction](raw)
    est = np.zeros((n, n), dtype=bool)
    for (i, j), a in zip(fam, adj):
        est[i, j] = a <= alpha
    return est


def graph_of(est, n):
    """A decision (N parents x N targets, lag 1) as Tigramite's `<U3` graph array (N, N, 2)."""
    g = np.full((n, n, 2), "", dtype="<U3")
    g[:, :, 1][est] = "-->"
    return g


def graph_path(path, meth, methods):
    """FILE for the first method; FILE with `_fullci` before the extension for FullCI in `both`."""
    if len(methods) == 1 or meth == methods[0]:
        return path
    root, ext = os.path.splitext(path)
    return f"{root}_{meth}{ext or '.npy'}"


def save_npy_atomic(path, arr):
    tmp = path + ".tmp.npy"
    np.save(tmp, arr)
    os.replace(tmp, path)


def make_dataframe(episodes, mode, names):
    if mode == "multiple":
        return pp.DataFrame({k: e for k, e in enumerate(episodes)}, analysis_mode="multiple",
                            var_names=names)
    sep = np.full((1, episodes[0].shape[1]), MISSING)
    parts = []
    for e in episodes:
        parts.append(e)
        parts.append(sep)
    data = np.vstack(parts[:-1])
    return pp.DataFrame(data, missing_flag=MISSING, var_names=names)


def link_assumptions(d, m):
    n = d + m + 1
    la = {}
    for j in range(n):
        if d <= j < d + m:
            la[j] = {}  # actions: exogenous, not tested
        else:
            la[j] = {(i, -1): "-?>" for i in range(n)}
    return la


def run_adacred(binary, ddir, correction, alpha, d, m):
    t0 = time.perf_counter()
    out = subprocess.run([binary, "recover", "--data", ddir, "--json", "--alpha", str(alpha),
                          "--correction", correction], check=True, capture_output=True,
                         text=True)
    wall = time.perf_counter() - t0
    j = json.loads(out.stdout)
    mk = j["masks"]
    return wall, truth_matrix(mk, d, m), j.get("metrics")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dataset")
    ap.add_argument("--method", choices=["pcmci", "fullci", "both"], default="both")
    ap.add_argument("--episodes", choices=["concat", "multiple"], default="concat")
    ap.add_argument("--max-episodes", type=int, default=None)
    ap.add_argument("--pc-alpha", type=float, default=0.2, help="PC1 level (Tigramite default)")
    ap.add_argument("--alpha", type=float, default=0.05)
    ap.add_argument("--adacred", default=None, help="adacred binary to run in the same run, for timing and F1")
    ap.add_argument("--json", default=None)
    ap.add_argument("--verbosity", type=int, default=0, help="Tigramite verbosity (progress)")
    ap.add_argument("--save-graph", default=None, metavar="FILE",
                    help="save each method's decision as a Tigramite graph .npy for "
                         "`adacred score` (with --method both: FILE for PCMCI, FILE_fullci "
                         "for FullCI)")
    ap.add_argument("--save-correction", choices=["holm", "bh", "none", "tigramite"],
                    default="holm",
                    help="which decision --save-graph saves: the script's Holm / BH / "
                         "uncorrected decision over the scored family, or Tigramite's own "
                         "results['graph'] (default holm)")
    args = ap.parse_args()

    d, m, episodes = load_csv(os.path.join(args.dataset, "trajectories.csv"), args.max_episodes)
    with open(os.path.join(args.dataset, "masks.json")) as f:
        masks = json.load(f)
    n = d + m + 1
    truth = truth_matrix(masks, d, m)
    fam, scored = family(d, m)
    names = [f"g{i}" for i in range(d)] + [f"a{k}" for k in range(m)] + ["r"]
    report = {
        "dataset": args.dataset, "d": d, "m": m, "episodes": len(episodes),
        "rows": int(sum(len(e) for e in episodes)),
        "transitions": int(sum(len(e) - 1 for e in episodes)),
        "episode_mode": args.episodes, "alpha": args.alpha, "pc_alpha": args.pc_alpha,
        "n_tests_family": len(fam), "true_edges_scored": int(sum(truth[i, j] for i, j in scored)),
        "results": {},
    }
    from importlib.metadata import version
    report["tigramite_version"] = version("tigramite")
    report["openblas_num_threads"] = os.environ.get("OPENBLAS_NUM_THREADS")
    print(f"{report['transitions']} transitions ({len(episodes)} episodes), d = {d}, m = {m}, "
          f"N = {n}; family {len(fam)} tests; {report['true_edges_scored']} true edges scored",
          flush=True)

    methods = ["pcmci", "fullci"] if args.method == "both" else [args.method]
    for meth in methods:
        df = make_dataframe(episodes, args.episodes, names)
        pc = PCMCI(dataframe=df, cond_ind_test=ParCorr(significance="analytic"),
                   verbosity=args.verbosity)
        la = link_assumptions(d, m)
        t0, c0 = time.perf_counter(), time.process_time()
        if meth == "pcmci":
            res = pc.run_pcmci(link_assumptions=la, tau_min=1, tau_max=1, pc_alpha=args.pc_alpha,
                               alpha_level=args.alpha, fdr_method="none")
        else:
            res = pc.run_fullci(link_assumptions=la, tau_min=1, tau_max=1,
                                alpha_level=args.alpha, fdr_method="none")
        secs, cpu = time.perf_counter() - t0, time.process_time() - c0
        p1 = res["p_matrix"][:, :, 1]
        entry = {"seconds": secs, "cpu_seconds": cpu,
                 "p_lag1": p1.tolist(), "val_lag1": res["val_matrix"][:, :, 1].tolist()}
        for corr in ["holm", "bh", "none"]:
            entry[corr] = score(decide(p1, fam, corr, args.alpha, n), truth, scored)
        q = pc.get_corrected_pvalues(res["p_matrix"], fdr_method="fdr_bh", tau_min=1, tau_max=1,
                                     link_assumptions=la)
        entry["tigramite_fdr_bh"] = score(q[:, :, 1] <= args.alpha, truth, scored)
        if args.save_graph:
            if args.save_correction == "tigramite":
                graph = np.asarray(res["graph"], dtype="<U3")
            else:
                graph = graph_of(decide(p1, fam, args.save_correction, args.alpha, n), n)
            out = graph_path(args.save_graph, meth, methods)
            save_npy_atomic(out, graph)
            entry["saved_graph"] = {"path": out, "correction": args.save_correction}
            print(f"saved the {meth} graph ({args.save_correction}) to {out}: "
                  f"adacred score --truth {args.dataset} --estimate {out}", flush=True)
        report["results"][meth] = entry
        print(f"tigramite {meth}: {secs:.2f} s wall ({cpu:.2f} s CPU); F1 holm {entry['holm']['f1']:.4f}, "
              f"bh {entry['bh']['f1']:.4f}, tigramite fdr_bh {entry['tigramite_fdr_bh']['f1']:.4f}",
              flush=True)

    if args.adacred:
        if args.max_episodes is not None:
            print("note: --max-episodes subsamples Tigramite only; adacred runs on the whole "
                  "dataset", flush=True)
        for corr in ["holm", "bh"]:
            wall, est, metrics = run_adacred(args.adacred, args.dataset, corr, args.alpha, d, m)
            s = score(est, truth, scored)
            if metrics is not None and abs(metrics["overall"]["f1"] - s["f1"]) > 1e-12:
                sys.exit(f"F1 mismatch with adacred's own metrics: {metrics['overall']['f1']} "
                         f"vs {s['f1']}")
            s["wall_seconds_incl_csv"] = wall
            report["results"][f"adacred_{corr}"] = s
            print(f"adacred recover ({corr}): {wall:.2f} s wall incl. CSV parse; F1 {s['f1']:.4f}",
                  flush=True)

    if args.json:
        tmp = args.json + ".tmp"
        with open(tmp, "w") as f:
            json.dump(report, f, indent=2)
        os.replace(tmp, args.json)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
