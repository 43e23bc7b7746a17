"""The teaching example runs and reaches its conclusions (recovery exact on the default data)."""
import pathlib
import subprocess
import sys

EXAMPLE = pathlib.Path(__file__).resolve().parent.parent / "examples" / "quickstart.py"


def test_quickstart_runs_and_recovers_the_default_structure():
    p = subprocess.run([sys.executable, str(EXAMPLE), "--seed", "1"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    out = p.stdout
    assert "g^min = [0, 1, 3, 4, 7, 8, 9]" in out
    assert "SHD 0, F1 1.000, exact True, g^min exact True" in out
    assert "score of the edited graph: SHD 1 (tp 30, fp 0, fn 1)" in out
