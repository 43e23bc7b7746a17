"""Shared fixtures: the built CLI binary (for the round trips) and small generated datasets.

The CLI is found through ADACRED_BIN, default ../target/release/adacred relative to python/
(what `cargo build --release --bin adacred` builds); tests that need it are skipped with the
reason when it is absent.
"""
import json
import os
import pathlib
import subprocess

import pytest

import adacred

HERE = pathlib.Path(__file__).resolve().parent
DEFAULT_BIN = HERE.parent.parent / "target" / "release" / "adacred"


def cli_path():
    return pathlib.Path(os.environ.get("ADACRED_BIN", str(DEFAULT_BIN)))


@pytest.fixture(scope="session")
def cli():
    """A function running the adacred CLI: cli("recover", "--data", d, "--json") -> stdout."""
    exe = cli_path()
    if not exe.is_file():
        pytest.skip(
            f"the adacred CLI is not at {exe} (build it with `cargo build --release --bin "
            "adacred`, or point ADACRED_BIN at it): the CLI round trips need it"
        )

    def run(*args, check=True):
        p = subprocess.run(
            [str(exe), *map(str, args)], capture_output=True, text=True, timeout=300
        )
        if check and p.returncode != 0:
            raise AssertionError(f"adacred {' '.join(map(str, args))} failed: {p.stderr}")
        return p.stdout

    run.json = lambda *args: json.loads(run(*args))
    return run


@pytest.fixture(scope="session")
def small():
    """The default structure (d = 10, m = 2) with fewer episodes: fast and still identifiable."""
    return adacred.generate(seed=3, episodes=200)
