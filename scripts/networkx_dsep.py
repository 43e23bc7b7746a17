#!/usr/bin/env python3
"""Times networkx `is_d_separator` on the d-separation benchmark fixture of adacred.

Optional comparison script (never used by tests). Produce the fixture with

    DSEP_BENCH_EXPORT=/tmp/dsep_fixture.json cargo bench -p adacred-causal --bench dsep

then run (networkx from PyPI in a venv, e.g. /work/venvs/nx):

    /work/venvs/nx/bin/python scripts/networkx_dsep.py /tmp/dsep_fixture.json

It checks that networkx gives the same answer as adacred on every query, then prints
queries per second (best of several repetitions over all queries).
"""
import json
import sys
import time

import networkx as nx


def main() -> None:
    path = sys.argv[1] if len(sys.argv) > 1 else "/tmp/dsep_fixture.json"
    reps = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    with open(path) as f:
        fx = json.load(f)
    g = nx.DiGraph()
    g.add_nodes_from(fx["nodes"])
    g.add_edges_from(fx["edges"])
    assert nx.is_directed_acyclic_graph(g)
    queries = [(set(q["x"]), set(q["y"]), set(q["given"])) for q in fx["queries"]]
    # networkx >= 3.3 names it is_d_separator; older versions d_separated
    sep_fn = getattr(nx, "is_d_separator", None) or nx.d_separated
    answers = [sep_fn(g, x, y, z) for x, y, z in queries]
    mismatches = sum(a != b for a, b in zip(answers, fx["separated"]))
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        for x, y, z in queries:
            sep_fn(g, x, y, z)
        best = min(best, time.perf_counter() - t0)
    print(json.dumps({
        "networkx": nx.__version__,
        "python": sys.version.split()[0],
        "fixture": fx["description"],
        "nodes": g.number_of_nodes(),
        "edges": g.number_of_edges(),
        "queries": len(queries),
        "mismatches_vs_adacred": mismatches,
        "best_seconds_all_queries": best,
        "queries_per_second": len(queries) / best,
        "microseconds_per_query": 1e6 * best / len(queries),
    }, indent=2))
    if mismatches:
        sys.exit(f"{mismatches} answers differ from adacred")


if __name__ == "__main__":
    main()
