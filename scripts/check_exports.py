#!/usr/bin/env python3
"""Check an export directory (`adacred_experiments::export::write_export`) with numpy and networkx.

Optional peer script (never used by tests or CI). It loads the files the way a Python user
does and checks that they tell the same story:

  * graph.npy      np.load: dtype <U3, shape (N, N, 2), lag 0 empty, lag-1 marks "" or "-->";
  * p_matrix.npy,  np.load: float64, shape (N, N, 2), p in [0, 1];
    val_matrix.npy
  * var_names.json the N names (variable i of the arrays);
  * edges.csv      source,target,lag,p,val: the same edges as graph.npy; a non-empty p / val is
                   exactly p_matrix[i, j, 1] / val_matrix[i, j, 1] (shortest round-trip floats),
                   an empty one is p = 1 / val = 0 there;
  * graph.graphml  networkx.read_graphml: a directed graph on the 2N nodes NAME@t-1 / NAME@t
                   with the same edges, lag = 1 and the same p / val;
  * graph.dot      the same edges (one `"NAME@t-1" -> "NAME@t"` line each).

It prints the edges and exits 1 on the first disagreement (0 when everything agrees).

Usage:
    pip install numpy networkx
    python3 scripts/check_exports.py EXPORT_DIR
"""

import argparse
import csv
import json
import re
import sys
from pathlib import Path

import networkx as nx
import numpy as np


def fail(msg):
    print(f"DISAGREE: {msg}", file=sys.stderr)
    sys.exit(1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dir", type=Path, help="export directory")
    d = ap.parse_args().dir

    names = json.loads((d / "var_names.json").read_text())
    n = len(names)
    graph = np.load(d / "graph.npy", allow_pickle=False)
    p = np.load(d / "p_matrix.npy", allow_pickle=False)
    val = np.load(d / "val_matrix.npy", allow_pickle=False)
    if graph.dtype != np.dtype("<U3") or graph.shape != (n, n, 2):
        fail(f"graph.npy: dtype {graph.dtype} shape {graph.shape}, expected <U3 ({n}, {n}, 2)")
    for name, a in (("p_matrix", p), ("val_matrix", val)):
        if a.dtype != np.float64 or a.shape != (n, n, 2):
            fail(f"{name}.npy: dtype {a.dtype} shape {a.shape}, expected float64 ({n}, {n}, 2)")
    if (graph[:, :, 0] != "").any():
        fail("graph.npy: a non-empty lag-0 entry")
    marks = set(np.unique(graph[:, :, 1]).tolist())
    if not marks <= {"", "-->"}:
        fail(f"graph.npy: lag-1 marks {sorted(marks)}, expected only '' and '-->'")
    if not ((p >= 0) & (p <= 1)).all():
        fail("p_matrix.npy: a value outside [0, 1]")

    from_npy = {(names[i], names[j]) for i, j in np.argwhere(graph[:, :, 1] == "-->")}
    print(f"{len(from_npy)} edges in graph.npy (N = {n}: {', '.join(names)})")
    for s, t in sorted(from_npy, key=lambda e: (names.index(e[0]), names.index(e[1]))):
        i, j = names.index(s), names.index(t)
        print(f"  {s}@t-1 --> {t}@t   p = {float(p[i, j, 1])!r}  val = {float(val[i, j, 1])!r}")

    # edges.csv
    with open(d / "edges.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    header = open(d / "edges.csv").readline().strip()
    if header != "source,target,lag,p,val":
        fail(f"edges.csv: header {header!r}")
    csv_edges = {}
    for k, row in enumerate(rows, start=2):
        if row["lag"] != "1":
            fail(f"edges.csv line {k}: lag {row['lag']!r}, expected 1")
        i, j = names.index(row["source"]), names.index(row["target"])
        for col, arr, default in (("p", p, 1.0), ("val", val, 0.0)):
            want = arr[i, j, 1]
            got = float(row[col]) if row[col] != "" else None
            if got is None and want != default:
                fail(f"edges.csv line {k}: empty {col}, but the matrix holds {want!r}")
            if got is not None and got != want:
                fail(f"edges.csv line {k}: {col} = {got!r}, the matrix holds {want!r}")
        csv_edges[(row["source"], row["target"])] = (row["p"], row["val"])
    if set(csv_edges) != from_npy:
        fail(f"edges.csv vs graph.npy: only in csv {set(csv_edges) - from_npy}, "
             f"only in npy {from_npy - set(csv_edges)}")

    # GraphML through networkx
    g = nx.read_graphml(d / "graph.graphml")
    if not g.is_directed():
        fail("graph.graphml: not directed")
    want_nodes = {f"{x}@t-1" for x in names} | {f"{x}@t" for x in names}
    if set(g.nodes) != want_nodes:
        fail(f"graph.graphml: nodes {sorted(g.nodes)}")
    ml_edges = set()
    for u, v, data in g.edges(data=True):
        if not (u.endswith("@t-1") and v.endswith("@t")) or data.get("lag") != 1:
            fail(f"graph.graphml: edge {u} -> {v} {data}")
        s, t = u[: -len("@t-1")], v[: -len("@t")]
        ml_edges.add((s, t))
        cp, cv = csv_edges.get((s, t), ("", ""))
        for key, text in (("p", cp), ("val", cv)):
            got = data.get(key)
            want = float(text) if text != "" else None
            if got != want:
                fail(f"graph.graphml: {u} -> {v} {key} = {got!r}, edges.csv has {text!r}")
    if ml_edges != from_npy:
        fail(f"graph.graphml vs graph.npy: {ml_edges ^ from_npy}")

    # DOT: one edge line each
    dot = (d / "graph.dot").read_text()
    dot_edges = {(a, b) for a, b in re.findall(r'"([^"]+)@t-1" -> "([^"]+)@t"', dot)}
    if dot_edges != from_npy:
        fail(f"graph.dot vs graph.npy: {dot_edges ^ from_npy}")

    print(f"OK: graph.npy, p_matrix.npy, val_matrix.npy, edges.csv, graph.graphml "
          f"({g.number_of_nodes()} nodes, {g.number_of_edges()} edges via networkx) "
          f"and graph.dot agree")


if __name__ == "__main__":
    main()
