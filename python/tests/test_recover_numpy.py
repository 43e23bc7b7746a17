"""adacred.recover against a numpy reference on the same data: for every target Y in
{g_i@t, r@t} and lagged X in L_{t-1}, the partial correlation of X and Y given L_{t-1} \\ {X}
(residuals of least-squares fits, numpy), its Fisher-z p-value, Holm over the tests, and the
masks that follow. Written independently of the library (no shared code)."""
from math import erfc, sqrt

import numpy as np
import pytest

import adacred


def lagged_slices(x, d, m):
    """(L_{t-1}, targets) of a trajectories table: rows t-1 -> t within episodes."""
    same = x[1:, 0] == x[:-1, 0]
    prev = x[:-1][same][:, 2:]  # g, a, r at t-1
    cur = x[1:][same]
    targets = np.column_stack([cur[:, 2 : 2 + d], cur[:, 2 + d + m]])
    return prev, targets


def partial_corr(a, b, z):
    """corr(a, b | z) from the residuals of least squares on [1, z]."""
    zz = np.column_stack([np.ones(len(a)), z])
    ra = a - zz @ np.linalg.lstsq(zz, a, rcond=None)[0]
    rb = b - zz @ np.linalg.lstsq(zz, b, rcond=None)[0]
    return float(ra @ rb / np.sqrt((ra @ ra) * (rb @ rb)))


def holm(p):
    order = np.argsort(p, kind="stable")
    k = len(p)
    adj = np.maximum.accumulate((k - np.arange(k)) * p[order])
    out = np.empty(k)
    out[order] = np.minimum(adj, 1.0)
    return out


@pytest.fixture(scope="module")
def data():
    # d = 4, m = 1 with a reward feedback edge, so every block (r_to_g included) is exercised
    return adacred.generate(seed=11, d=4, m=1, distractors=1, r_to_g=1, episodes=60, horizon=60)


def test_fullci_p_values_and_masks_equal_the_numpy_reference(data):
    d, m = data.d, data.m
    lag, tgt = lagged_slices(np.array(data.trajectories), d, m)
    n, k = lag.shape
    p = np.ones((d + 1, k))
    rho = np.zeros((d + 1, k))
    # every (target, candidate) pair is tested, r@t-1 -> r@t too (it has no mask block but
    # belongs to the correction's family)
    tested = np.ones((d + 1, k), dtype=bool)
    for row in range(d + 1):
        for j in range(k):
            if not tested[row, j]:
                continue
            rest = np.delete(lag, j, axis=1)
            r = partial_corr(lag[:, j], tgt[:, row], rest)
            rho[row, j] = r
            z = sqrt(n - rest.shape[1] - 3) * abs(np.arctanh(r))
            p[row, j] = erfc(z / sqrt(2.0))
    res = adacred.recover(data)
    pv, ef = res.p_values, res.effects
    ours = np.ones((d + 1, k))
    ours[:d, :d] = pv["g_to_g"]
    ours[:d, d : d + m] = pv["a_to_g"]
    ours[:d, d + m] = pv["r_to_g"]
    ours[d, :d] = pv["g_to_r"]
    ours[d, d : d + m] = pv["a_to_r"]
    ours[d, d + m] = pv["r_to_r"]
    np.testing.assert_allclose(ours[tested], p[tested], rtol=0, atol=1e-8)
    eff = np.zeros((d + 1, k))
    eff[:d, :d] = ef["g_to_g"]
    eff[:d, d : d + m] = ef["a_to_g"]
    eff[:d, d + m] = ef["r_to_g"]
    eff[d, :d] = ef["g_to_r"]
    eff[d, d : d + m] = ef["a_to_r"]
    eff[d, d + m] = ef["r_to_r"]
    np.testing.assert_allclose(eff[tested], rho[tested], rtol=0, atol=1e-10)
    # Holm over all tests at alpha = 0.05, decided on the reference's p-values
    assert res.n_tests == int(tested.sum()) and res.n == n
    edges = np.zeros((d + 1, k), dtype=bool)
    edges[tested] = holm(p[tested]) <= 0.05
    mk = res.masks
    assert np.array_equal(mk["g_to_g"].astype(bool), edges[:d, :d])
    assert np.array_equal(mk["a_to_g"].astype(bool), edges[:d, d : d + m])
    assert np.array_equal(mk["r_to_g"].astype(bool), edges[:d, d + m])
    assert np.array_equal(mk["g_to_r"].astype(bool), edges[d, :d])
    assert np.array_equal(mk["a_to_r"].astype(bool), edges[d, d : d + m])
    # and the data are easy enough that the estimate is the truth
    assert res.metrics["exact"], res.metrics
    for key in ("g_to_g", "a_to_g", "r_to_g", "g_to_r", "a_to_r"):
        assert np.array_equal(mk[key], data.masks[key]), key


def test_tigramite_arrays_hold_the_recovery(data):
    res = adacred.recover(data)
    d, m = data.d, data.m
    n = d + m + 1
    assert res.var_names == data.var_names and len(res.var_names) == n
    g, pm, vm = res.graph, res.p_matrix, res.val_matrix
    assert g.shape == pm.shape == vm.shape == (n, n, 2)
    assert g.dtype == np.dtype("<U3") and pm.dtype == vm.dtype == np.float64
    # lag 0 is empty; p = 1 and val = 0 where nothing is tested
    assert (g[:, :, 0] == "").all() and (pm[:, :, 0] == 1).all() and (vm[:, :, 0] == 0).all()
    mk = res.masks
    # variable i at t-1 -> j at t; actions are never targets
    assert (g[:, d : d + m, 1] == "").all()
    for i in range(d):
        for j in range(d):
            assert (g[j, i, 1] == "-->") == bool(mk["g_to_g"][i, j])
            assert pm[j, i, 1] == res.p_values["g_to_g"][i, j]
            assert vm[j, i, 1] == res.effects["g_to_g"][i, j]
        assert (g[i, n - 1, 1] == "-->") == bool(mk["g_to_r"][i])
        assert (g[n - 1, i, 1] == "-->") == bool(mk["r_to_g"][i])
    for k in range(m):
        assert (g[d + k, n - 1, 1] == "-->") == bool(mk["a_to_r"][k])
    # r -> r is tested but is no mask edge
    assert g[n - 1, n - 1, 1] == "" and pm[n - 1, n - 1, 1] == res.p_values["r_to_r"]
