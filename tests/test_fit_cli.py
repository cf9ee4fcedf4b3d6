"""``granular-dating fit``: outputs, overwrite protection, and resume after SIGKILL."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from granular_dating.cli import main

from ._dating_cases import small_delta_case

SCENE = """name = "cli test cloud"
[cloud]
number_density = "100 m-3"
number_density_err = "10 m-3"
[observations]
file = "obs.csv"
time_unit = "d"
temperature_unit = "m2 / s2"
[priors]
impact_time = {{ dist = "uniform", low = "-5 d", high = "0 d" }}
tau_c0 = {{ dist = "loguniform", low = "0.01 d", high = "1 d" }}
initial_temperature = {{ dist = "loguniform", low = "0.5 m2 / s2", high = "50 m2 / s2" }}
[model]
name = "linear"
[sampler]
seed = 4
nwalkers = 12
max_steps = {max_steps}
check_every = 100
n_prior_draws = 100
n_starts = 3
n_tau = 1000.0
evidence_draws = 500
"""


def _scene(tmp_path: Path, max_steps: int = 300) -> Path:
    obs, _, _ = small_delta_case()
    lines = ["time,a2,a2_err,temperature,temperature_err"]
    for row in zip(obs.time, obs.a2, obs.a2_err, obs.temperature, obs.temperature_err,
                   strict=True):
        lines.append(",".join(f"{x:.17g}" for x in row))
    (tmp_path / "obs.csv").write_text("\n".join(lines) + "\n")
    path = tmp_path / "scene.toml"
    path.write_text(SCENE.format(max_steps=max_steps))
    return path


def test_fit_writes_outputs_and_refuses_to_overwrite(tmp_path, capsys):
    scene = _scene(tmp_path, max_steps=200)
    out = tmp_path / "res"
    assert main(["fit", str(scene), "--out", str(out), "--no-progress"]) == 0
    for name in ("posterior.nc", "summary.json", "a2_fit.png", "corner.png",
                 "temperature_fit.png", "checkpoint.h5"):
        assert (out / name).is_file(), name
    s = json.loads((out / "summary.json").read_text())
    assert s["scene"] == "cli test cloud" and s["model_info"]["model"] == "linear"
    assert s["seed"] == 4
    # step cap reached with n_tau = 1000: a clear warning, not silence
    assert not s["convergence"]["converged"] and s["convergence"]["warnings"]
    assert s["parameters"]["grain_diameter"]["unit"] == "m"
    assert s["parameters"]["number_density"]["prior_dominated"] is True
    assert main(["fit", str(scene), "--out", str(out), "--no-progress"]) == 1
    assert "--force" in capsys.readouterr().err
    assert main(["fit", str(scene), "--out", str(out), "--no-progress", "--seed", "9",
                 "--force"]) == 0
    assert json.loads((out / "summary.json").read_text())["seed"] == 9


def _iterations(path: Path) -> int:
    try:
        with h5py.File(path, "r", locking=False) as f:
            return int(f["mode_0"].attrs["iteration"])
    except (OSError, KeyError):
        return 0


@pytest.mark.slow
def test_sigkill_then_resume_gives_the_uninterrupted_chain(tmp_path):
    scene = _scene(tmp_path, max_steps=3000)
    ref = tmp_path / "ref"
    assert main(["fit", str(scene), "--out", str(ref), "--no-progress"]) == 0
    killed = tmp_path / "killed"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]),
               HDF5_USE_FILE_LOCKING="FALSE")
    proc = subprocess.Popen([sys.executable, "-m", "granular_dating.cli", "fit", str(scene),
                             "--out", str(killed), "--no-progress"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ck = killed / "checkpoint.h5"
    deadline = time.time() + 120
    while time.time() < deadline and _iterations(ck) < 300 and proc.poll() is None:
        time.sleep(0.05)
    if proc.poll() is not None:
        pytest.skip("the fit finished before it could be killed (machine too fast)")
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = _iterations(ck)
    assert 0 < done < 3000
    assert not (killed / "summary.json").exists()
    assert main(["fit", str(scene), "--out", str(killed), "--no-progress"]) == 1  # needs --resume
    assert main(["fit", str(scene), "--out", str(killed), "--no-progress", "--resume"]) == 0
    with h5py.File(ref / "checkpoint.h5", "r") as a, h5py.File(ck, "r") as b:
        assert a["mode_0"].attrs["iteration"] == b["mode_0"].attrs["iteration"] == 3000
        np.testing.assert_array_equal(a["mode_0"]["chain"][...], b["mode_0"]["chain"][...])
        np.testing.assert_array_equal(a["mode_0"]["log_prob"][...], b["mode_0"]["log_prob"][...])
    sa = json.loads((ref / "summary.json").read_text())
    sb = json.loads((killed / "summary.json").read_text())
    assert sa["parameters"] == sb["parameters"]
