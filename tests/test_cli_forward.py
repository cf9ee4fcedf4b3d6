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


def _argparse_error(capsys, argv: list[str]) -> str:
    """The last stderr line of an argparse refusal (which exits with status 2)."""
    import pytest

    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    return capsys.readouterr().err.strip().splitlines()[-1]


def test_forward_times_with_a_leading_minus_reach_the_times_check(capsys):
    # argparse alone takes "-1,10" for an option ("expected one argument"); both spellings
    # must get to the check of the values, which names the option and the valid range
    for argv in (["--times", "-1,10"], ["--times=-1,10"], ["--times", "-.5"]):
        err = _argparse_error(capsys, ["forward", "--delta", "0.1", *argv])
        assert "argument --times:" in err and "must be finite and >= 0" in err, err
        assert "expected one argument" not in err


def test_forward_times_not_numbers_is_a_clear_refusal(capsys):
    for text in ("1,x", "", "nan,1"):
        err = _argparse_error(capsys, ["forward", "--delta", "0.1", "--times", text])
        assert err.startswith("granular-dating forward: error: argument --times: "), err
        assert "invalid" not in err and "_times" not in err


def test_join_negative_values_only_joins_the_listed_options():
    from granular_dating.cli import join_negative_values

    assert join_negative_values(["forward", "--times", "-1,10", "--delta", "0.1"]) == [
        "forward", "--times=-1,10", "--delta", "0.1"]
    # a following option is left alone, and so is any other option
    assert join_negative_values(["--times", "--json"]) == ["--times", "--json"]
    assert join_negative_values(["--delta", "-1"]) == ["--delta", "-1"]
