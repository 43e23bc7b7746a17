"""adacred.dsep against networkx.is_d_separator on random masks and random queries, over the
DBN unrolled here from the masks (the edges of causal/src/graph/unrolled.rs's module doc)."""
import networkx as nx
import numpy as np
import pytest

import adacred

if not hasattr(nx, "is_d_separator"):
    pytest.skip("networkx >= 3.3 is needed (is_d_separator)", allow_module_level=True)


def random_masks(rng):
    d = int(rng.integers(1, 5))
    m = int(rng.integers(0, 3))
    bits = lambda *shape, p=0.35: (rng.random(shape) < p).astype(int).tolist()
    masks = {
        "g_to_g": bits(d, d),
        "a_to_g": bits(d, m),
        "r_to_g": bits(d, p=0.25),
        "g_to_r": bits(d, p=0.5),
        "a_to_r": bits(m),
        "g_to_o": [1] * d,
    }
    if m and rng.random() < 0.5:
        masks["policy"] = bits(m, d)
    return d, m, masks


def unrolled(d, m, masks, horizon, intervened=False):
    """The DiGraph over slices 0..=horizon, nodes named as adacred names them ("g3@4")."""
    g = nx.DiGraph()
    names = [f"g{i}" for i in range(d)] + [f"a{k}" for k in range(m)] + ["r"]
    for t in range(horizon + 1):
        g.add_nodes_from(f"{v}@{t}" for v in names)
    for t in range(horizon + 1):
        if t >= 1:
            for i in range(d):
                for j in range(d):
                    if masks["g_to_g"][i][j]:
                        g.add_edge(f"g{j}@{t-1}", f"g{i}@{t}")
                for k in range(m):
                    if masks["a_to_g"][i][k]:
                        g.add_edge(f"a{k}@{t-1}", f"g{i}@{t}")
                if masks["r_to_g"][i]:
                    g.add_edge(f"r@{t-1}", f"g{i}@{t}")
                if masks["g_to_r"][i]:
                    g.add_edge(f"g{i}@{t-1}", f"r@{t}")
            for k in range(m):
                if masks["a_to_r"][k]:
                    g.add_edge(f"a{k}@{t-1}", f"r@{t}")
        if "policy" in masks and not intervened:
            for k in range(m):
                for j in range(d):
                    if masks["policy"][k][j]:
                        g.add_edge(f"g{j}@{t}", f"a{k}@{t}")
    return g


def is_active_path(g, path, z):
    """Each consecutive pair adjacent; each collider in Z ∪ an ancestor of Z, each non-collider outside Z."""
    anc_z = set(z)
    for v in z:
        anc_z |= nx.ancestors(g, v)
    for a, b in zip(path, path[1:]):
        if not (g.has_edge(a, b) or g.has_edge(b, a)):
            return False
    for a, v, b in zip(path, path[1:], path[2:]):
        collider = g.has_edge(a, v) and g.has_edge(b, v)
        if collider and v not in anc_z:
            return False
        if not collider and v in z:
            return False
    return True


def test_dsep_agrees_with_networkx_on_random_queries():
    rng = np.random.default_rng(20240617)
    checked = {True: 0, False: 0}
    for _ in range(60):
        d, m, masks = random_masks(rng)
        horizon = int(rng.integers(2, 7))
        do = "policy" in masks and bool(rng.random() < 0.5)
        g = unrolled(d, m, masks, horizon, intervened=do)
        nodes = sorted(g.nodes)
        for _ in range(15):
            pick = list(rng.permutation(len(nodes)))
            nx_, ny_, nz_ = 1 + int(rng.integers(0, 2)), 1 + int(rng.integers(0, 2)), int(rng.integers(0, 4))
            x = [nodes[i] for i in pick[:nx_]]
            y = [nodes[i] for i in pick[nx_ : nx_ + ny_]]
            z = [nodes[i] for i in pick[nx_ + ny_ : nx_ + ny_ + nz_]]
            sep, path = adacred.dsep(masks, horizon, x, y, given=z, do_actions=do)
            want = nx.is_d_separator(g, set(x), set(y), set(z))
            assert sep == want, (masks, horizon, x, y, z, do, path)
            if sep:
                assert path is None
            else:
                assert path[0] in x and path[-1] in y
                assert is_active_path(g, path, set(z)), (masks, path, z)
            checked[sep] += 1
    # both answers occur often enough for the comparison to mean something
    assert checked[True] > 100 and checked[False] > 100, checked


def test_e1_witness_matches_the_paper_counterexample():
    # E1's minimal case: g0 -> r, r -> g0, g0 -> g1 (docs/THEORY.md)
    masks = {"g_to_g": [[0, 0], [1, 0]], "a_to_g": [[], []], "r_to_g": [1, 0], "g_to_r": [1, 0], "a_to_r": [], "g_to_o": [1, 1]}
    assert adacred.dsep(masks, 8, "g1@4", "r@6", given="g0@4") == (False, ["g1@4", "g0@3", "r@4", "g0@5", "r@6"])
    assert adacred.dsep(masks, 8, "g1@4", "r@6", given=["g0@4", "r@4"]) == (True, None)
