"""adacred.score on estimates made in numpy (a Tigramite graph array with known errors, a credit
list, a masks dict), against the counts they must give and against `adacred score --json`."""
import json

import numpy as np
import pytest

import adacred


@pytest.fixture(scope="module")
def ds():
    return adacred.generate(seed=4, episodes=20)


def graph_of(masks, d, m):
    """The true masks as a Tigramite graph: graph[i, j, 1] = "-->" for i@t-1 -> j@t, order [g, a, r]."""
    n = d + m + 1
    g = np.full((n, n, 2), "", dtype="<U3")
    r = n - 1
    for i in range(d):
        for j in range(d):
            if masks["g_to_g"][i, j]:
                g[j, i, 1] = "-->"
        for k in range(m):
            if masks["a_to_g"][i, k]:
                g[d + k, i, 1] = "-->"
        if masks["r_to_g"][i]:
            g[r, i, 1] = "-->"
        if masks["g_to_r"][i]:
            g[i, r, 1] = "-->"
    for k in range(m):
        if masks["a_to_r"][k]:
            g[d + k, r, 1] = "-->"
    return g


def edited(ds):
    """The true graph with one edge removed, two added and three entries outside the blocks."""
    d, m = ds.d, ds.m
    n, r = d + m + 1, d + m
    g = graph_of(ds.masks, d, m)
    edges = int((g[:, :, 1] == "-->").sum())
    absent = [(i, j) for i in range(d) for j in range(d) if g[i, j, 1] == ""]
    k, i = next((k, i) for k in range(m) for i in range(d) if g[d + k, i, 1] == "")
    src, dst = np.argwhere(g[:, :, 1] == "-->")[0]
    g[src, dst, 1] = ""  # a missed edge
    g[absent[0][0], absent[0][1], 1] = "-->"  # a false g -> g edge
    g[d + k, i, 1] = "o->"  # a false a -> g edge (LPCMCI's lagged mark counts)
    g[0, 1, 0], g[1, 0, 0] = "-->", "<--"  # a contemporaneous link: extra
    g[r, r, 1] = "-->"  # r -> r: extra
    return g, edges


def test_a_numpy_graph_scores_its_known_errors(ds):
    g, edges = edited(ds)
    s = adacred.score(ds.masks, g)
    assert (s["tp"], s["fp"], s["fn"], s["shd"]) == (edges - 1, 2, 1, 3)
    assert s["precision"] == pytest.approx((edges - 1) / (edges + 1))
    assert s["recall"] == pytest.approx((edges - 1) / edges)
    assert sorted((x["lag"], x["mark"]) for x in s["extra"]) == [(0, "-->"), (0, "<--"), (1, "-->")]
    assert s["blocks"]["a_to_g"]["fp"] == 1 and s["blocks"]["g_to_g"]["fp"] == 1
    # the same array as 0/1 numbers, and as numpy would save it to a file, score the same
    numeric = np.isin(g, ["-->", "o->"]).astype(np.int8)
    numeric[0, 1, 0] = numeric[1, 0, 0] = 0
    assert adacred.score(ds.masks, numeric)["shd"] == 3


def test_score_equals_the_cli(cli, ds, tmp_path):
    g, _ = edited(ds)
    ds.save(tmp_path / "data")
    np.save(tmp_path / "graph.npy", g)
    want = cli.json("score", "--truth", tmp_path / "data", "--estimate", tmp_path / "graph.npy", "--json")
    got = adacred.score(ds, g)
    for k in ("truth", "estimate"):
        want.pop(k), got.pop(k)
    assert got == want
    # a file path goes straight to the library, as the CLI's --estimate
    assert adacred.score(tmp_path / "data", tmp_path / "graph.npy")["shd"] == want["shd"]
    want = cli.json("score", "--truth", tmp_path / "data", "--estimate-credit", "0,2,5", "--json")
    got = adacred.score(ds.masks, credit=[0, 2, 5])
    assert {k: v for k, v in got.items() if k not in ("truth", "estimate")} == {
        k: v for k, v in want.items() if k not in ("truth", "estimate")
    }


def test_a_recovery_graph_in_another_variable_order(ds):
    res = adacred.recover(ds)
    base = adacred.score(ds.masks, res)
    assert base["shd"] == res.metrics["shd"]
    assert adacred.score(ds.masks, res.masks)["shd"] == base["shd"]
    assert adacred.score(ds.masks, res.graph)["shd"] == base["shd"]
    # Tigramite's var_names in another order: the array permuted the same way
    perm = np.random.default_rng(0).permutation(len(res.var_names))
    g = res.graph[perm][:, perm]
    names = [res.var_names[i] for i in perm]
    s = adacred.score(ds.masks, g, var_names=names)
    assert (s["tp"], s["fp"], s["fn"], s["shd"]) == (base["tp"], base["fp"], base["fn"], base["shd"])
    # without the names the permuted array is graded as [g, a, r]: not the same score
    assert adacred.score(ds.masks, g)["shd"] != base["shd"]


def test_credit_lists_are_graded_against_g_min(ds):
    s = adacred.score(ds.masks, ds.g_min)
    assert s["g_min_exact"] and s["shd"] == 0
    s = adacred.score(ds.masks, ["g0"] + [f"g{i}" for i in ds.g_min if i != 0][:-1])
    assert not s["g_min_exact"] and s["fn"] >= 1


def test_bad_estimates_raise_with_the_library_message(ds):
    g, _ = edited(ds)
    g[0, 0, 1] = "~~>"
    with pytest.raises(adacred.AdacredError, match="~~>") as e:
        adacred.score(ds.masks, g)
    assert "adacred-py-" not in str(e.value)  # the temporary file is named by its role
    with pytest.raises(adacred.AdacredError, match="shape"):
        adacred.score(ds.masks, np.zeros((3, 3, 2)))
    with pytest.raises(adacred.AdacredError, match="g99"):
        adacred.score(ds.masks, credit=["g99"])
    with pytest.raises(adacred.AdacredError, match="format"):
        adacred.score(ds.masks, g, format="pcmci")
