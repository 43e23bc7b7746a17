"""The Python calls give what the CLI gives on the same data: the generator's arrays bit for
bit, recover's masks, ci-test's and errata's JSON, dsep's answers, learn-masks' masks and
credit. The CLI binary comes from ADACRED_BIN (see conftest.py)."""
import json

import numpy as np
import pytest

import adacred


def masks_equal(a, b):
    """A masks dict of numpy arrays against masks.json's lists (same keys, shapes, entries)."""
    assert set(a) == set(b), (sorted(a), sorted(b))
    for k in a:
        want = np.asarray(b[k], dtype=np.int64)
        assert a[k].dtype == np.int64 and a[k].shape == want.shape, k
        assert np.array_equal(a[k], want), k


@pytest.fixture(scope="module")
def cli_dir(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "seed5"
    cli("generate", "--seed", 5, "--episodes", 60, "--out", out)
    return out


@pytest.fixture(scope="module")
def py_ds():
    return adacred.generate(seed=5, episodes=60)


def test_generate_equals_the_cli_files(cli_dir, py_ds):
    npy = np.load(cli_dir / "trajectories.npy")
    assert py_ds.trajectories.dtype == np.float64
    # bit for bit: the same config and seed give the same values
    assert npy.shape == py_ds.trajectories.shape
    assert np.array_equal(npy, py_ds.trajectories)
    csv = np.loadtxt(cli_dir / "trajectories.csv", delimiter=",", skiprows=1)
    assert np.array_equal(csv, py_ds.trajectories)
    header = (cli_dir / "trajectories.csv").read_text().splitlines()[0].split(",")
    assert header == py_ds.columns
    assert json.loads((cli_dir / "trajectories.columns.json").read_text()) == py_ds.columns
    masks_equal(py_ds.masks, json.loads((cli_dir / "masks.json").read_text()))
    assert py_ds.config == json.loads((cli_dir / "config.json").read_text())
    # the sampler overrides land where the CLI flags do
    assert py_ds.n_episodes == 60 and py_ds.config["seed"] == 5


def test_save_writes_the_cli_directory_and_load_reads_it(cli_dir, py_ds, tmp_path):
    out = tmp_path / "saved"
    assert py_ds.save(out) == []
    for name in ["trajectories.npy", "trajectories.csv", "masks.json", "config.json", "weights.json"]:
        assert (out / name).read_bytes() == (cli_dir / name).read_bytes(), name
    back = adacred.load(cli_dir)
    assert np.array_equal(back.trajectories, py_ds.trajectories)
    assert back.g_min == py_ds.g_min
    # a non-empty directory needs force=True
    with pytest.raises(adacred.AdacredError):
        py_ds.save(out)
    py_ds.save(out, format="npy", force=True)
    assert not (out / "trajectories.csv").exists()


def test_recover_gives_the_cli_masks(cli, cli_dir, py_ds):
    want = cli.json("recover", "--data", cli_dir, "--json")
    for data in (py_ds, adacred.load(cli_dir), str(cli_dir)):
        res = adacred.recover(data)
        got = res.to_dict()
        assert got["masks"] == want["masks"]
        masks_equal(res.masks, want["masks"])
        for k in ("var_names", "test", "alpha", "correction", "conditioning", "n", "n_tests"):
            assert got[k] == want[k], k
        assert got["metrics"] == want["metrics"]
        # the CLI streams the file through the covariance, the binding reads the loaded
        # rows: the same estimator with another block layout, equal to rounding
        for block in ("g_to_g", "a_to_g", "r_to_g", "g_to_r", "a_to_r"):
            np.testing.assert_allclose(
                np.asarray(got["p_values"][block], dtype=float),
                np.asarray(want["p_values"][block], dtype=float),
                rtol=1e-9,
                atol=1e-300,
                err_msg=block,
            )


def test_recover_of_a_path_is_the_cli_bit_for_bit(cli, cli_dir):
    # a canonical file with a covariance test streams as the CLI does: the same numbers
    for test in ("fisher-z", "student-t"):
        want = cli.json("recover", "--data", cli_dir, "--test", test, "--json")
        assert adacred.recover(cli_dir, test=test).to_dict() == want
        npy = cli.json("recover", "--data", cli_dir / "trajectories.npy", "--test", test, "--json")
        assert adacred.recover(str(cli_dir / "trajectories.npy"), test=test).to_dict() == npy


def test_tigramite_arrays_equal_the_cli_export(cli, cli_dir, py_ds, tmp_path):
    cli("recover", "--data", cli_dir, "--export", tmp_path / "export")
    res = adacred.recover(py_ds)
    graph = np.load(tmp_path / "export" / "graph.npy")
    assert graph.dtype == res.graph.dtype and np.array_equal(graph, res.graph)
    assert json.loads((tmp_path / "export" / "var_names.json").read_text()) == res.var_names
    # p-values and effects equal to rounding (streamed vs loaded covariance, as above)
    np.testing.assert_allclose(res.p_matrix, np.load(tmp_path / "export" / "p_matrix.npy"), rtol=1e-9, atol=1e-300)
    np.testing.assert_allclose(res.val_matrix, np.load(tmp_path / "export" / "val_matrix.npy"), rtol=1e-9, atol=1e-15)
    assert not res.graph.flags.writeable


def test_recover_other_settings_match_the_cli(cli, cli_dir, py_ds):
    args = ["--test", "student-t", "--alpha", "0.01", "--correction", "bh", "--conditioning", "paper-form"]
    want = cli.json("recover", "--data", cli_dir, *args, "--json")
    got = adacred.recover(py_ds, test="student-t", alpha=0.01, correction="bh", conditioning="paper-form").to_dict()
    assert got["masks"] == want["masks"]
    assert (got["n_tests"], got["correction"], got["conditioning"]) == (want["n_tests"], "bh", "paper-form")


def test_recover_own_columns_equals_the_cli_schema_path(cli, py_ds, tmp_path):
    # the user's own table: columns shuffled and renamed, one column the schema ignores
    x = py_ds.trajectories
    d, m = py_ds.d, py_ds.m
    names = ["ep", "step"] + [f"x{i}" for i in range(d)] + [f"u{k}" for k in range(m)] + ["gain"]
    order = [d + m + 2, 0] + list(range(2, 2 + d + m))[::-1] + [1]
    table = np.column_stack([x[:, order], np.zeros(len(x))])
    columns = [names[j] for j in order] + ["note"]
    schema = {"episode": "ep", "t": "step", "g": names[2 : 2 + d], "a": names[2 + d : 2 + d + m], "r": "gain"}
    csv = tmp_path / "own.csv"
    np.savetxt(csv, table, delimiter=",", header=",".join(columns), comments="", fmt="%.17g")
    sfile = tmp_path / "schema.json"
    sfile.write_text(json.dumps(schema))
    want = cli.json("recover", "--data", csv, "--schema", sfile, "--json")
    # a path with a schema (dict or file) streams through the covariance as the CLI does:
    # the same numbers
    for s in (schema, str(sfile)):
        assert adacred.recover(csv, schema=s).to_dict() == want
    # the table is loaded rows: the same masks and names, p-values and effects equal to
    # rounding (the same estimator with another block layout)
    got = adacred.recover(table, columns=columns, schema=schema).to_dict()
    assert got["var_names"] == want["var_names"] == names[2:]
    assert got["masks"] == want["masks"]
    for key, atol in (("p_values", 1e-300), ("effects", 1e-15)):
        for block in ("g_to_g", "a_to_g", "r_to_g", "g_to_r", "a_to_r"):
            np.testing.assert_allclose(
                np.asarray(got[key][block], dtype=float),
                np.asarray(want[key][block], dtype=float),
                rtol=1e-9,
                atol=atol,
                err_msg=f"{key} {block}",
            )


def test_ci_test_equals_the_cli(cli, cli_dir, py_ds):
    want = cli.json("ci-test", "--data", cli_dir, "--x", "g1@-1", "--y", "g0@0", "--given", "g0@-1,a0@-1", "--json")
    assert adacred.ci_test(py_ds, "g1@-1", "g0@0", given=["g0@-1", "a0@-1"]) == want
    assert adacred.ci_test(py_ds, "g1@-1", "g0@0", given="g0@-1,a0@-1") == want


def test_dsep_equals_the_cli_batch(cli, tmp_path, py_ds):
    masks_file = tmp_path / "masks.json"
    masks_file.write_text(json.dumps({k: v.tolist() for k, v in py_ds.masks.items()}))
    queries = [
        {"x": ["g1@4"], "y": ["r@7"], "given": ["g0@4"]},
        {"x": ["g9@3"], "y": ["r@8"], "given": []},
        {"x": ["g2@5", "g3@5"], "y": ["r@9"], "given": ["g0@5", "g4@5", "r@5"]},
        {"x": ["a0@4"], "y": ["g5@6"], "given": ["g5@5"]},
    ]
    qfile = tmp_path / "q.jsonl"
    qfile.write_text("\n".join(json.dumps(q) for q in queries) + "\n")
    want = [json.loads(l) for l in cli("dsep", "--masks", masks_file, "--horizon", 10, "--queries", qfile).splitlines()]
    for q, w in zip(queries, want):
        sep, path = adacred.dsep(py_ds.masks, 10, q["x"], q["y"], given=q["given"])
        assert {"separated": sep, "path": path} == w
        # masks from a file and from the Dataset give the same answers
        assert adacred.dsep(str(masks_file), 10, q["x"], q["y"], q["given"]) == (sep, path)
        assert adacred.dsep(py_ds, 10, q["x"], q["y"], q["given"]) == (sep, path)


def test_errata_equals_the_cli(cli):
    assert adacred.errata() == cli.json("errata", "--json")


def test_truth_agrees_with_the_cli_text(cli, tmp_path, py_ds):
    masks_file = tmp_path / "masks.json"
    masks_file.write_text(json.dumps({k: v.tolist() for k, v in py_ds.masks.items()}))
    text = cli("truth", "--masks", masks_file)
    t = adacred.truth(masks_file)
    gmin = "{" + ", ".join(f"g{i}" for i in t["g_min"]) + "}"
    assert f"g^min (latents with a directed path to r) = {gmin}" in text
    assert t["g_min"] == py_ds.g_min
    # each report's text is the CLI's paragraph
    assert t["theorem1"]["corrected"]["text"] in text
    assert t["theorem1"]["paper"]["text"] in text
    assert t["theorem1"]["corrected"]["holds"]


def test_learn_masks_equals_the_cli(cli, cli_dir, py_ds):
    want = cli.json("learn-masks", "--data", cli_dir, "--select", "bic", "--json")
    got = adacred.learn_masks(py_ds, select="bic")
    assert got.to_dict()["masks"] == want["masks"]
    assert got.credit == want["credit"]
    assert got.to_dict() == want


def test_masked_mlp_equals_the_cli(cli, tmp_path):
    ds = adacred.generate(seed=2, d=3, m=1, distractors=1, episodes=40, horizon=30)
    ds.save(tmp_path / "d")
    want = cli.json("learn-masks", "--data", tmp_path / "d", "--method", "masked-mlp", "--steps", 30, "--json")
    assert adacred.learn_masks(ds, method="masked-mlp", steps=30).to_dict() == want
