"""granular-dating forward: JSON output and one-line errors."""

import json
import subprocess
import sys

import numpy as np

from granular_dating import evolve
from granular_dating.cli import main


def test_forward_json_matches_evolve(capsys):
    args = ["forward", "--delta", "0.16", "--times", "0,1,10,100,1000", "--json"]
    assert main([*args, "--model", "sonine2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"t", "u", "a2", "model", "method"} and out["model"] == "sonine2"
    ref = evolve(out["t"], 0.16, "sonine2")
    np.testing.assert_allclose(out["a2"], ref.a2, rtol=1e-12)
    # the corrected theory: an early positive a2 at delta = 0.16, negative later
    assert out["a2"][1] > 0 > out["a2"][4]


def test_forward_defaults_to_the_dating_model_through_its_table(capsys):
    from granular_dating.kinetics import table

    assert main(["forward", "--delta", "0.16", "--times", "0,1,10,100,1000", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["model"], out["method"]) == ("boltzmann", "table")
    direct = evolve(out["t"], 0.16, "boltzmann", accelerate=False)
    bound = table.info("boltzmann").max_abs_a2_error
    assert np.max(np.abs(np.array(out["a2"]) - direct.a2)) <= bound
    assert out["a2"][1] < 0  # no early positive a2 in the Boltzmann equation


def test_forward_haff(capsys):
    assert main(["forward", "--model", "haff", "--epsilon", "0.8", "--times", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert abs(out["a2"][0] + 0.012577) < 1e-6
    assert main(["forward", "--model", "haff", "--epsilon", "0.8", "--times", "1"]) == 0
    header = capsys.readouterr().out.splitlines()[0]
    assert "epsilon=0.8" in header and "nan" not in header


def test_cli_error_is_one_line_and_nonzero():
    r = subprocess.run([sys.executable, "-m", "granular_dating.cli", "forward", "--delta", "-1",
                        "--times", "1"], capture_output=True, text=True)
    assert r.returncode == 1
    assert r.stderr.strip().count("\n") == 0 and "delta must be in [1e-12, 0.3]" in r.stderr
    assert "Traceback" not in r.stderr
