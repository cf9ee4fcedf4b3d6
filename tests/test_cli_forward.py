"""granular-dating forward: JSON output and one-line errors."""

import json
import subprocess
import sys

import numpy as np

from granular_dating import evolve
from granular_dating.cli import main


def test_forward_json_matches_evolve(capsys):
    assert main(["forward", "--delta", "0.16", "--times", "0,1,10,100,1000", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"t", "u", "a2", "model"} and out["model"] == "sonine2"
    ref = evolve(out["t"], 0.16, "sonine2")
    np.testing.assert_allclose(out["a2"], ref.a2, rtol=1e-12)
    # the corrected theory: an early positive a2 at delta = 0.16, negative later
    assert out["a2"][1] > 0 > out["a2"][4]


def test_forward_haff(capsys):
    assert main(["forward", "--model", "haff", "--epsilon", "0.8", "--times", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert abs(out["a2"][0] + 0.012577) < 1e-6


def test_cli_error_is_one_line_and_nonzero():
    r = subprocess.run([sys.executable, "-m", "granular_dating.cli", "forward", "--delta", "-1",
                        "--times", "1"], capture_output=True, text=True)
    assert r.returncode == 1
    assert r.stderr.strip().count("\n") == 0 and "delta must be in [1e-12, 0.3]" in r.stderr
    assert "Traceback" not in r.stderr
