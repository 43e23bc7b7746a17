"""Bad input raises adacred.AdacredError (a ValueError) with the Rust library's message, naming
the field, column, row or value."""
import numpy as np
import pytest

import adacred

E1 = {"g_to_g": [[0, 0], [1, 0]], "a_to_g": [[], []], "r_to_g": [1, 0], "g_to_r": [1, 0], "a_to_r": [], "g_to_o": [1, 1]}


def raises(match, f, *args, **kwargs):
    with pytest.raises(adacred.AdacredError, match=match) as info:
        f(*args, **kwargs)
    assert isinstance(info.value, ValueError)
    return str(info.value)


def test_the_error_is_a_value_error():
    assert issubclass(adacred.AdacredError, ValueError)


def test_masks_errors_name_the_field():
    raises("polcy", adacred.truth, {**E1, "polcy": [[1, 0]]})
    raises("g_to_r", adacred.truth, {k: v for k, v in E1.items() if k != "g_to_r"})
    raises(r"masks.*2", adacred.truth, {**E1, "g_to_r": [2, 0]})
    raises("(?i)no such file", adacred.truth, "/nonexistent/masks.json")
    raises("not a finite number", adacred.truth, {**E1, "g_to_r": [float("nan"), 0]})
    raises("no true masks", adacred.truth, adacred.Dataset.from_array(
        np.array([[0, 0, 1.0, 2.0], [0, 1, 3.0, 4.0]]), columns=["episode", "t", "g0", "r"]))


def test_variable_errors_name_the_variable():
    raises("g9", adacred.dsep, E1, 8, "g9@4", "r@6")
    raises("r@6", adacred.dsep, E1, 4, "g1@2", "r@6")
    raises("comma", adacred.dsep, E1, 8, ["g1@4,g0@4"], "r@6")


def test_generate_errors_name_the_config_field_or_argument():
    raises("episodes.horizon", adacred.generate, horizon=1)
    raises("unknown argument `dd`", adacred.generate, dd=3)
    raises("sampled structure", adacred.generate, masks=E1, d=4)
    raises("config", adacred.generate, config={"seed": 1, "nonsense": 2})


def test_array_errors_name_the_row_and_column():
    x = adacred.generate(seed=1, episodes=5).trajectories.copy()
    cols = adacred.generate(seed=1, episodes=5).columns
    x[7, 4] = np.nan
    msg = raises("non-finite", adacred.recover, x, columns=cols)
    assert "line 8" in msg and "g2" in msg
    raises("columns=", adacred.recover, x)
    raises("2 names for an array of 3 columns", adacred.recover, x[:, :3], columns=["a", "b"])
    raises("not in the header", adacred.recover, x, columns=cols, schema={"g": ["zz"], "r": "r"})
    raises("reward", adacred.recover, x, columns=cols, schema={"g": ["g0"], "reward": "r"})


def test_parameter_errors_list_what_is_allowed():
    ds = adacred.generate(seed=1, episodes=20)
    msg = raises("nope", adacred.recover, ds, test="nope")
    assert "fisher-z" in msg
    raises("alpha", adacred.recover, ds, alpha=5.0)
    raises("correction", adacred.recover, ds, correction="holmes")
    raises("discretize", adacred.recover, ds, discretize=4)
    raises("method `svm`", adacred.learn_masks, ds, method="svm")
    raises("format", ds.save, "/tmp/never-written", format="parquet")


def test_no_panic_escapes_as_panic_exception():
    # every failure surfaces as AdacredError, never as PyO3's PanicException (a BaseException)
    for bad in [dict(horizon=0), dict(d=0), dict(episodes=0), dict(density_gg=2.0)]:
        with pytest.raises(adacred.AdacredError):
            adacred.generate(**bad)


def test_a_file_read_through_a_bad_schema_words_the_error_alike_on_both_routes(tmp_path):
    # fisher-z streams the file through the covariance, g2 loads it: one wording for both
    ds = adacred.generate(seed=1, episodes=5)
    path = tmp_path / "traj.csv"
    ds.save(str(tmp_path / "set"), format="csv")
    (tmp_path / "set" / "trajectories.csv").rename(path)
    bad = {"g": ["zz"], "r": "r"}
    streamed = raises("not in the header", adacred.recover, str(path), schema=bad)
    loaded = raises("not in the header", adacred.recover, str(path), schema=bad, test="g2", discretize=3)
    prefix = f"data {path} read through a schema"
    assert streamed.startswith(prefix) and loaded.startswith(prefix), (streamed, loaded)
