"""The shape of the API: arrays, dtypes, names, truth, own data, docstrings, the GIL."""
import json
import threading

import numpy as np
import pytest

import adacred


def test_generate_default_shapes_and_names(small):
    d, m = small.d, small.m
    assert (d, m) == (10, 2)
    x = small.trajectories
    assert x.dtype == np.float64 and x.shape == (small.n_rows, 2 + d + m + 1)
    assert not x.flags.writeable
    assert small.columns == ["episode", "t"] + [f"g{i}" for i in range(d)] + ["a0", "a1", "r"]
    assert small.var_names == small.columns[2:]
    assert small.n_rows == 200 * 101 and small.n_transitions == 200 * 100 and len(small) == small.n_rows
    # episode ids and times are the first two columns; r_0 := 0
    assert np.array_equal(np.unique(x[:, 0]), np.arange(200))
    assert np.array_equal(x[:101, 1], np.arange(101)) and x[0, -1] == 0.0
    mk = small.masks
    assert sorted(mk) == ["a_to_g", "a_to_r", "g_to_g", "g_to_o", "g_to_r", "r_to_g"]
    assert mk["g_to_g"].shape == (d, d) and mk["a_to_g"].shape == (d, m) and mk["a_to_r"].shape == (m,)
    assert all(v.dtype == np.int64 for v in mk.values())
    assert small.observations is None and small.action_levels is None
    # the default's documented g^min: 7 of 10 latents (3 distractors)
    assert len(small.g_min) == 7 and small.g_min == adacred.truth(mk)["g_min"]
    assert small.config["seed"] == 3 and small.config == small.config


def test_the_same_seed_gives_the_same_arrays_and_another_does_not():
    a = adacred.generate(seed=7, episodes=5)
    b = adacred.generate(seed=7, episodes=5)
    c = adacred.generate(seed=8, episodes=5)
    assert np.array_equal(a.trajectories, b.trajectories)
    assert not np.array_equal(a.trajectories, c.trajectories)


def test_config_and_masks_arguments():
    cfg = adacred.default_config()
    cfg["episodes"]["n_episodes"] = 4
    ds = adacred.generate(config=cfg, seed=2)
    assert ds.n_episodes == 4
    e1 = {"g_to_g": [[0, 0], [1, 0]], "a_to_g": [[0], [0]], "r_to_g": [1, 0], "g_to_r": [1, 0], "a_to_r": [1], "g_to_o": [1, 1]}
    ds = adacred.generate(masks=e1, seed=1, episodes=3)
    assert ds.d == 2 and ds.m == 1 and ds.g_min == [0]
    assert ds.masks["g_to_g"].tolist() == e1["g_to_g"]
    # numpy arrays are accepted where lists are
    ds2 = adacred.generate(masks={k: np.array(v) for k, v in e1.items()}, seed=1, episodes=3)
    assert np.array_equal(ds.trajectories, ds2.trajectories)


def test_truth_reports_e1_and_s_t():
    e1 = {"g_to_g": [[0, 0], [1, 0]], "a_to_g": [[], []], "r_to_g": [1, 0], "g_to_r": [1, 0], "a_to_r": [], "g_to_o": [1, 1]}
    t = adacred.truth(e1, horizon=8)
    assert t["g_min"] == [0] and t["distractors"] == [1]
    assert t["s_t"] == {"latents": [0], "reward": True}
    assert t["theorem1"]["corrected"]["holds"]
    paper = t["theorem1"]["paper"]
    assert not paper["holds"] and not paper["sufficiency_holds"]
    v = paper["sufficiency_violations"][0]
    assert v["x"].startswith("g1@") and v["y"].startswith("r@")
    assert "do" not in t["theorem1"]


def test_own_columns_keep_their_names(small, tmp_path):
    x = small.trajectories[:, [0, 1, 2, 3, 4, -1]]  # episode, t, g0, g1, g2 (read as an action), r
    cols = ["store", "day", "price", "stock", "promo", "profit"]
    schema = {"episode": "store", "t": "day", "g": ["price", "stock"], "a": ["promo"], "r": "profit"}
    ds = adacred.Dataset.from_array(x, columns=cols, schema=schema)
    assert ds.var_names == ["price", "stock", "promo", "profit"]
    assert ds.columns == ["episode", "t", "price", "stock", "promo", "profit"]
    assert ds.masks is None and ds.g_min is None and ds.config is None
    assert np.array_equal(ds.trajectories, x)
    r = adacred.ci_test(ds, "price@-1", "stock@0", given=["stock@-1", "promo@-1", "profit@-1"])
    assert r["x"] == "price@-1" and r["y"] == "stock@0" and 0 <= r["result"]["p_value"] <= 1
    res = adacred.recover(ds)
    assert res.var_names == ["price", "stock", "promo", "profit"] and res.metrics is None
    # a schema file and a CSV on disk give the same dataset
    csv = tmp_path / "own.csv"
    np.savetxt(csv, x, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")
    (tmp_path / "s.json").write_text(json.dumps(schema))
    back = adacred.load(csv, schema=tmp_path / "s.json")
    assert np.array_equal(back.trajectories, x) and back.var_names == ds.var_names


def test_docstrings_say_what_a_call_does():
    for f in [adacred.generate, adacred.load, adacred.truth, adacred.dsep, adacred.recover,
              adacred.learn_masks, adacred.ci_test, adacred.score, adacred.errata, adacred.Dataset,
              adacred.Recovery, adacred.LearnResult]:
        assert f.__doc__ and len(f.__doc__) > 60, f
    assert "alpha" in adacred.recover.__doc__ and "fisher-z" in adacred.recover.__doc__
    assert adacred.recover.__text_signature__.startswith("(data, columns=None, schema=None, test=")
    assert adacred.__version__


def test_long_calls_release_the_gil():
    # The interpreter's forced switches are pushed out of reach (10 s), so the counter thread,
    # which gives the GIL up at every step (sleep(0)), runs only while the main thread lets the
    # GIL go: inside a call that releases it. A call holding the GIL leaves the count unchanged.
    import sys
    import time

    ds = adacred.generate(seed=1, d=30, m=2, distractors=6, episodes=300)
    stop = threading.Event()
    count = [0]

    def spin():
        while not stop.is_set():
            count[0] += 1
            time.sleep(0)

    old = sys.getswitchinterval()
    sys.setswitchinterval(10.0)
    t = threading.Thread(target=spin)
    t.start()
    try:
        during = {}
        for name, call in [
            ("recover", lambda: adacred.recover(ds)),
            ("generate", lambda: adacred.generate(seed=2, d=30, m=2, distractors=6, episodes=300)),
            ("learn_masks", lambda: adacred.learn_masks(ds, select="bic")),
        ]:
            before = count[0]
            call()
            during[name] = count[0] - before
    finally:
        stop.set()
        t.join()
        sys.setswitchinterval(old)
    assert all(v > 0 for v in during.values()), during


def test_an_array_in_canonical_columns_is_the_same_data(small):
    back = adacred.Dataset.from_array(small.trajectories, columns=small.columns)
    assert back.masks is None and back.var_names == small.var_names
    assert np.array_equal(back.trajectories, small.trajectories)
    a, b = adacred.recover(small), adacred.recover(small.trajectories, columns=small.columns)
    assert a.to_dict()["p_values"] == b.to_dict()["p_values"]
    assert b.metrics is None and a.metrics["exact"]


def test_masked_mlp_learns_masks_of_the_right_shape_and_its_credit():
    ds = adacred.generate(seed=2, d=3, m=1, distractors=1, episodes=40, horizon=30)
    r = adacred.learn_masks(ds, method="masked-mlp", steps=30)
    assert r.method == "masked-mlp"
    assert r.masks["g_to_g"].shape == (3, 3) and r.masks["a_to_g"].shape == (3, 1)
    assert set(r.credit) == {"structural", "true_g_min"} and r.credit["true_g_min"] == ds.g_min
    with pytest.raises(adacred.AdacredError, match="steps"):
        adacred.learn_masks(ds, method="lasso", steps=30)
