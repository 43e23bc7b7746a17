#!/usr/bin/env bash
# The Python package's CI step: a fresh virtual environment, `pip install ./python` (maturin,
# the build backend, comes from the package index; the crates from crates.io), the test
# dependencies, then pytest on python/tests and the teaching example python/examples/quickstart.py.
#
# Run it after the workspace's cargo tests (.ci/run): they leave the release artifacts of the
# library crates in target/, which this build reuses where their features agree
# (CARGO_TARGET_DIR), and target/release/adacred, the CLI the round-trip tests compare with.
#
# Environment: PYTHON (default python3), ADACRED_PY_VENV (default target/python-venv),
# ADACRED_BIN (default target/release/adacred, built here if missing).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
python=${PYTHON:-python3}
venv=${ADACRED_PY_VENV:-$root/target/python-venv}
export CARGO_TARGET_DIR=$root/target
export PIP_DISABLE_PIP_VERSION_CHECK=1

start=$(date +%s)
rm -rf "$venv"
"$python" -m venv "$venv"
echo "python/ci.sh: building the wheel (pip install ./python)"
"$venv/bin/python" -m pip install --quiet ./python
"$venv/bin/python" -m pip install --quiet pytest "networkx>=3.3" numpy
built=$(date +%s)

export ADACRED_BIN=${ADACRED_BIN:-$root/target/release/adacred}
if [ ! -x "$ADACRED_BIN" ]; then
    echo "python/ci.sh: $ADACRED_BIN is missing: cargo build --release --bin adacred"
    cargo build --release --bin adacred
fi

# from outside the source tree, so that `import adacred` is the installed wheel
cd "$venv"
"$venv/bin/python" -m pytest -q -p no:cacheprovider "$root/python/tests"
# the README's fresh-machine check: the teaching example runs on the installed wheel
"$venv/bin/python" "$root/python/examples/quickstart.py" > quickstart.out
echo "python/ci.sh: quickstart.py ran ($(wc -l < quickstart.out) lines)"
echo "python/ci.sh: wheel + venv $((built - start)) s, tests $(($(date +%s) - built)) s"
