"""``granular-dating fit``: --quick/--max-steps/--walkers, the progress bar, --help, errors."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from granular_dating.apps.demo import QUICK_SAMPLER
from granular_dating.cli import main
from granular_dating.outputs.results import Result

from .test_fit_cli import _scene


@pytest.fixture(scope="module")
def quick_fit(tmp_path_factory):
    """One fit with the progress bar on and the step cap overridden far above what the
    relaxed --quick criteria need, so that it converges early: (out dir, stderr, stdout)."""
    tmp = tmp_path_factory.mktemp("quick")
    scene = _scene(tmp, max_steps=300)  # the scene's own cap: 300 steps, 12 walkers
    out = tmp / "res"
    cap = pytest.MonkeyPatch()
    import io

    err, std = io.StringIO(), io.StringIO()
    cap.setattr(sys, "stderr", err)
    cap.setattr(sys, "stdout", std)
    try:
        rc = main(["fit", str(scene), "--out", str(out), "--quick", "--max-steps", "3000",
                   "--walkers", "14"])
    finally:
        cap.undo()
    assert rc == 0, err.getvalue()
    return out, err.getvalue(), std.getvalue()


def test_overrides_replace_the_scene_sampler_and_are_recorded(quick_fit):
    out, _, stdout = quick_fit
    s = json.loads((out / "summary.json").read_text())
    expected = {**QUICK_SAMPLER, "max_steps": 3000, "nwalkers": 14}
    assert s["sampler_overrides"] == {"options": "--quick --max-steps 3000 --walkers 14",
                                      "settings": expected}
    # what the sampler used: the cap and the relaxed criteria of --quick, 14 walkers
    assert s["convergence"]["criteria"]["max_steps"] == 3000
    assert s["convergence"]["criteria"]["n_tau"] == QUICK_SAMPLER["n_tau"]
    res = Result.load(out)
    assert len(s["modes"]) == 1 and res.data["posterior"].sizes["chain"] == 14
    # the same record inside posterior.nc, and a line on the terminal
    assert json.loads(res.data.attrs["summary_json"])["sampler_overrides"]["options"].startswith(
        "--quick")
    assert "sampler settings overridden by --quick --max-steps 3000 --walkers 14" in stdout


def test_progress_bar_ends_at_100_percent_with_the_reason(quick_fit):
    _, stderr, _ = quick_fit
    s = json.loads((quick_fit[0] / "summary.json").read_text())
    steps = s["modes"][0]["diagnostics"]["steps"]
    assert s["convergence"]["converged"] and steps < 3000  # it stopped early...
    last = stderr.replace("\r", "\n").strip().splitlines()[-1]
    # ...and the bar says so, at 100 %, instead of stopping at steps / 3000
    assert "100%" in last and f"converged after {steps} steps" in last, last
    assert f"{steps}/{steps}" in last


def test_help_lists_every_file_a_fit_writes(quick_fit, capsys):
    out = quick_fit[0]
    with pytest.raises(SystemExit):
        main(["fit", "--help"])
    text = capsys.readouterr().out
    listed = set(re.findall(r"\w+(?:\.(?:png|nc|json|h5|lock))+", text.split("outputs in DIR:")[1]))
    written = {p.name for p in out.iterdir()}
    # the checkpoint's lock file is listed too: it exists while the fit writes, not after
    assert listed == written | {"checkpoint.h5.lock"} and "checkpoint.h5.lock" not in written


def test_overrides_are_checked_with_a_clear_message(tmp_path, capsys):
    scene = _scene(tmp_path)
    assert main(["fit", str(scene), "--out", str(tmp_path / "r"), "--walkers", "2"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "with --walkers 2" in err and "nwalkers must be" in err
    with pytest.raises(SystemExit):
        main(["fit", str(scene), "--out", str(tmp_path / "r"), "--max-steps", "0"])
    assert "--max-steps: must be a positive integer, got '0'" in capsys.readouterr().err


def test_missing_scene_file_is_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "granular_dating.cli", "fit",
                        str(tmp_path / "nonexist.toml"), "--out", str(tmp_path / "r")],
                       capture_output=True, text=True)
    assert r.returncode == 1
    assert r.stderr.strip() == (f"granular-dating fit: error: {tmp_path / 'nonexist.toml'}: "
                                "no such file (expected a TOML file)")
    assert not (tmp_path / "r").exists()


def test_fit_of_a_missing_path_is_an_input_error_naming_it(tmp_path):
    from granular_dating import fit
    from granular_dating.base.validation import InputError

    with pytest.raises(InputError, match=re.escape(str(tmp_path / "my_scene.toml"))) as exc:
        fit(tmp_path / "my_scene.toml")
    assert isinstance(exc.value, OSError)  # what a missing file was before, for old callers
    with pytest.raises(InputError, match="is a directory"):
        fit(Path(tmp_path))


def test_progress_bar_at_the_step_cap_says_so(tmp_path, capsys):
    scene = _scene(tmp_path)  # n_tau = 1000: never converges
    assert main(["fit", str(scene), "--out", str(tmp_path / "r"), "--max-steps", "100",
                 "--no-figures"]) == 0
    last = capsys.readouterr().err.replace("\r", "\n").strip().splitlines()[-1]
    assert "100%" in last and "step cap reached after 100 steps" in last, last
    assert not list((tmp_path / "r").glob("*.png"))


def test_annotate_adds_entries_and_refuses_to_replace(quick_fit):
    from granular_dating.base.validation import InputError

    res = Result.load(quick_fit[0])
    res.annotate(campaign={"observer": "tests", "n": np.int64(3)})
    assert res.summary()["campaign"] == {"observer": "tests", "n": 3}
    assert json.loads(res.data.attrs["summary_json"])["campaign"]["n"] == 3
    with pytest.raises(InputError, match="'seed'"):
        res.annotate(seed=5)
    assert res.summary()["seed"] == json.loads((quick_fit[0] / "summary.json").read_text())[
        "seed"]


def test_interrupt_hint_repeats_what_the_checkpoint_depends_on():
    from granular_dating.cli import build_parser

    args = build_parser().parse_args(["fit", "x.toml", "--out", "r", "--seed", "7", "--quick",
                                      "--walkers", "20"])
    hint = args.interrupt_hint(args)
    # seed and walkers are part of the checkpoint's identity: a resume without them is refused
    assert hint.endswith("continue with: granular-dating fit x.toml --out r --seed 7 --quick "
                         "--walkers 20 --resume")
    assert "r/checkpoint.h5" in hint
