"""The teaching example in Python: generate a latent MDP with known masks, compute its theory,
recover its structure from the data, grade the estimate, and (with matplotlib) draw the masks.

    python3 -m venv v && v/bin/pip install ./python && v/bin/python python/examples/quickstart.py

Runs in a few seconds. Everything printed comes from the Rust library (the same calls as the
`adacred` CLI); numpy holds the arrays.
"""
import argparse
import sys

import numpy as np

import adacred


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--plot", metavar="PNG", help="draw the true and recovered g_to_g masks (matplotlib)")
    args = ap.parse_args()

    # 1. Data with a known truth: d = 10 latents (3 distractors), m = 2 actions, 200 episodes.
    ds = adacred.generate(seed=args.seed)
    print(f"generated {ds.n_episodes} episodes, {ds.n_rows} rows: d = {ds.d}, m = {ds.m}")
    print(f"trajectories {ds.trajectories.shape} columns {ds.columns[:4]} … {ds.columns[-2:]}")

    # 2. The theory of the true masks: g^min (latents that reach the reward), S_t, Theorem 1.
    t = adacred.truth(ds.masks)
    print(f"g^min = {t['g_min']}  distractors = {t['distractors']}  compact = {t['compact']}")
    print(f"S_t = g^min_t{' ∪ {r_t}' if t['s_t']['reward'] else ''}; "
          f"Theorem 1 (corrected) holds: {t['theorem1']['corrected']['holds']}, "
          f"as printed in the paper: {t['theorem1']['paper']['holds']}")
    # one d-separation query of that check: a distractor vs a future reward given S_t
    if t["distractors"]:
        j, at = t["distractors"][0], 8
        given = [f"g{i}@{at}" for i in t["g_min"]] + ([f"r@{at}"] if t["s_t"]["reward"] else [])
        sep, path = adacred.dsep(ds.masks, 16, f"g{j}@{at}", f"r@{at + 3}", given=given)
        print(f"g{j}@{at} ⟂ r@{at + 3} | S_{at}: {sep}" + ("" if sep else f" via {path}"))

    # 3. Structure recovery by full lagged conditioning (corrected Theorem 2): Fisher-z + Holm.
    res = adacred.recover(ds, test="fisher-z", alpha=0.05, correction="holm")
    m = res.metrics
    print(f"FullCI: {res.n_tests} tests on {res.n} transitions; SHD {m['shd']}, "
          f"F1 {m['overall']['f1']:.3f}, exact {m['exact']}, g^min exact {m['g_min_exact']}")
    print(f"Tigramite arrays: graph {res.graph.shape} {res.graph.dtype}, "
          f"{int((res.graph == '-->').sum())} lag-1 links")

    # 4. Grade an estimate made elsewhere (here: the recovered graph with one link removed).
    g = res.graph.copy()
    i, j = np.argwhere(g[:, :, 1] == "-->")[0]
    g[i, j, 1] = ""
    try:
        s = adacred.score(ds.masks, g)
        print(f"score of the edited graph: SHD {s['shd']} (tp {s['tp']}, fp {s['fp']}, fn {s['fn']})")
    except adacred.AdacredError as e:
        print(f"score: {e}")

    # 5. The mask heatmap (optional).
    if args.plot:
        try:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
        except ImportError:
            print("matplotlib is not installed: pip install matplotlib (or adacred[plot])", file=sys.stderr)
            return 0
        fig, ax = plt.subplots(1, 2, figsize=(8, 4))
        for a, (title, mk) in zip(ax, [("true g_to_g", ds.masks), ("recovered g_to_g", res.masks)]):
            a.imshow(mk["g_to_g"], cmap="Greys", vmin=0, vmax=1)
            a.set_title(title)
            a.set_xlabel("parent g_j at t-1")
            a.set_ylabel("child g_i at t")
        fig.tight_layout()
        fig.savefig(args.plot, dpi=100)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
