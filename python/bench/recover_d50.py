"""adacred.recover from Python against `adacred recover` on the same d = 50 dataset, same
machine, same run (interleaved repetitions, medians).

    python python/bench/recover_d50.py [--bin target/release/adacred] [--episodes 200] [--reps 7]

The dataset is made by the CLI: `adacred generate --d 50 --m 2 --distractors 10 --density-gg
0.01 --episodes E --horizon 101 --seed 1`. The CLI's time is its wall time minus the wall time
of a process that only starts (`adacred --version`), i.e. reading the file plus the algorithm.
Python's times: `recover(ds)` on a loaded Dataset (the algorithm: lagged covariance + FullCI),
`load(dir)`, and `recover(path)` (load + algorithm, what the CLI does). Prints one JSON line.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import adacred


def wall(cmd):
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t


def clock(f):
    t = time.perf_counter()
    out = f()
    return time.perf_counter() - t, out


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", default=os.environ.get("ADACRED_BIN", os.path.join(here, "..", "..", "target", "release", "adacred")))
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--reps", type=int, default=7)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "d50")
        subprocess.run([a.bin, "generate", "--d", "50", "--m", "2", "--distractors", "10", "--density-gg", "0.01",
                        "--episodes", str(a.episodes), "--horizon", "101", "--seed", "1", "--out", data],
                       check=True, stdout=subprocess.DEVNULL)
        cli_masks = json.loads(subprocess.run([a.bin, "recover", "--data", data, "--json"], check=True,
                                              capture_output=True, text=True).stdout)["masks"]
        ds = adacred.load(data)
        adacred.recover(ds)  # warm: numpy's import, page faults
        t = {"cli_wall": [], "cli_start": [], "py_recover_ds": [], "py_load": [], "py_recover_path": []}
        for _ in range(a.reps):
            t["cli_wall"].append(wall([a.bin, "recover", "--data", data, "--json"]))
            t["cli_start"].append(wall([a.bin, "--version"]))
            dt, res = clock(lambda: adacred.recover(ds))
            t["py_recover_ds"].append(dt)
            t["py_load"].append(clock(lambda: adacred.load(data))[0])
            t["py_recover_path"].append(clock(lambda: adacred.recover(data))[0])
        med = {k: statistics.median(v) for k, v in t.items()}
        out = {
            "d": 50, "m": 2, "episodes": a.episodes, "rows": ds.n_rows, "n": res.n,
            "masks_equal": res.to_dict()["masks"] == cli_masks,
            "cli_wall_s": round(med["cli_wall"], 4),
            "cli_process_start_s": round(med["cli_start"], 4),
            "cli_read_and_algorithm_s": round(med["cli_wall"] - med["cli_start"], 4),
            "py_recover_dataset_s": round(med["py_recover_ds"], 4),
            "py_load_s": round(med["py_load"], 4),
            "py_recover_path_s": round(med["py_recover_path"], 4),
            "ratio_path_vs_cli": round(med["py_recover_path"] / (med["cli_wall"] - med["cli_start"]), 3),
            "reps": a.reps,
        }
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
