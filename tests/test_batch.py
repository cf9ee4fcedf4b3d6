"""Batches: ``fit_many`` on a process pool and on a dask cluster, ``fit A.toml B.toml ...``.

The independent truth is the plain in-process :func:`granular_dating.fit` with the same seed:
a fit run on another process or machine must give the same numbers, bit for bit, and a
failing fit must neither stop the others nor shift their results.
"""

from __future__ import annotations

import json
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import granular_dating
from granular_dating.base.validation import InputError
from granular_dating.cli import main

from ._dating_cases import FAST, small_delta_case
from .test_fit_cli import _scene

#: The smallest sampler that still gives a posterior (a pipeline check, seconds per fit).
TINY = {**FAST, "nwalkers": 12, "max_steps": 200, "check_every": 100, "n_prior_draws": 100,
        "n_starts": 3, "evidence_draws": 500}


def _tasks(tmp_path):
    obs, priors, _ = small_delta_case()
    good = {"observations": obs, "priors": priors, "model": "linear", "sampler": TINY}
    return [{"observations": str(tmp_path / "nonexist.toml")}, dict(good, seed=1)]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The in-process fit of the first task."""
    task = dict(_tasks(tmp_path_factory.mktemp("ref"))[1])
    return granular_dating.fit(task.pop("observations"), **task)


def _check(results, reference):
    """The failed task's error in its place; the other fit as if run alone, bit for bit."""
    assert len(results) == 2
    assert isinstance(results[0], InputError) and "nonexist.toml: no such file" in str(
        results[0])
    assert results[1].summary()["seed"] == 1
    for name in ("impact_time", "delta", "tau_c0", "initial_temperature"):
        np.testing.assert_array_equal(results[1].draws(name), reference.draws(name))


def test_fit_many_on_a_process_pool(tmp_path, reference):
    assert granular_dating.fit_many is granular_dating.fitting.fit_many
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("forkserver")) as pool:
        results = granular_dating.fit_many(_tasks(tmp_path), executor=pool,
                                           return_exceptions=True)
    _check(results, reference)
    # by default (and on the default pool) a failure is raised
    with pytest.raises(InputError, match="no such file"):
        granular_dating.fit_many(_tasks(tmp_path)[:1], max_workers=1)


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as c:
        yield c


def test_fit_many_on_a_dask_cluster(tmp_path, reference, cluster):
    from dask.distributed import Client

    with Client(cluster) as client:
        results = granular_dating.fit_many(_tasks(tmp_path),
                                           executor=client.get_executor(pure=False),
                                           return_exceptions=True)
    _check(results, reference)


@pytest.fixture(scope="module")
def single(tmp_path_factory):
    """summary.json of ``fit scene.toml --max-steps 200`` alone, in this process."""
    tmp = tmp_path_factory.mktemp("single")
    assert main(["fit", str(_scene(tmp)), "--out", str(tmp / "r"), "--max-steps", "200",
                 "--no-progress", "--no-figures"]) == 0
    return json.loads((tmp / "r" / "summary.json").read_text())


def _batch_scenes(tmp_path):
    a = _scene(tmp_path)
    b = tmp_path / "second.toml"
    b.write_text(a.read_text().replace("seed = 4", "seed = 5"))
    bad = tmp_path / "broken.toml"
    bad.write_text("name = \n")
    return a, b, bad


@pytest.mark.parametrize("engine", ["workers", "scheduler"])
def test_cli_batch_fits_each_scene_into_its_directory(tmp_path, capsys, engine, request,
                                                       single):
    a, b, bad = _batch_scenes(tmp_path)
    out = tmp_path / "batch"
    where = (["--workers", "2"] if engine == "workers"
             else ["--scheduler", request.getfixturevalue("cluster").scheduler_address])
    good = [(a, 4), (b, 5)] if engine == "workers" else [(a, 4)]
    rc = main(["fit", str(a), str(bad), *[str(g) for g, _ in good[1:]], "--out", str(out),
               "--max-steps", "200", "--no-figures", *where])
    cap = capsys.readouterr()
    assert rc == 1  # one scene failed...
    assert f"granular-dating fit: {bad}: error: {bad}: not a valid TOML file" in cap.err
    assert f"fitted {len(good)} of {len(good) + 1} scenes into {out}/; failed: {bad}" in cap.out
    # ...and the others were fitted, each into its own directory, as a single fit would
    for scene, seed in good:
        d = out / scene.stem
        s = json.loads((d / "summary.json").read_text())
        assert s["seed"] == seed and s["scene"] == "cli test cloud"
        assert s["sampler_overrides"]["settings"] == {"max_steps": 200}
        assert (d / "checkpoint.h5").is_file() and not list(d.glob("*.png"))
    assert not (out / "broken").exists()
    # the same numbers as the fit of that scene alone
    s = json.loads((out / "scene" / "summary.json").read_text())
    assert s["parameters"] == single["parameters"] and s["modes"] == single["modes"]
    if engine == "workers":  # a second run refuses the finished scenes, each in one line
        assert main(["fit", str(a), str(b), "--out", str(out), *where]) == 1
        assert capsys.readouterr().err.count("already holds results") == 2


def test_cli_batch_workers_log_with_the_verbosity_of_the_command(tmp_path):
    """``-v`` reaches the worker processes: their sampler's INFO lines appear (in a batch the
    fits run only in the workers); a process whose root logger has no handler leaves its
    workers alone."""
    import logging
    import subprocess
    import sys

    from granular_dating.inference import batch

    a, b, _ = _batch_scenes(tmp_path)
    args = ["-v", "fit", str(a), str(b), "--max-steps", "100", "--no-figures", "--workers", "2",
            "--out", str(tmp_path / "loud")]
    loud = subprocess.run([sys.executable, "-m", "granular_dating.cli", *args],
                          capture_output=True, text=True, timeout=300)
    assert loud.returncode == 0, loud.stderr[-2000:]
    assert loud.stderr.count("INFO granular_dating.inference.modes: multi-start") == 2
    root = logging.getLogger()
    saved = root.handlers[:]
    try:
        root.handlers.clear()
        level, fmt = batch.log_configuration()
        assert fmt is None
        batch.configure_worker_logging(level, fmt)
        assert root.handlers == []
    finally:
        root.handlers[:] = saved


def test_cli_batch_refuses_two_scenes_of_the_same_name(tmp_path, capsys):
    (tmp_path / "x").mkdir()
    (tmp_path / "y").mkdir()
    a, b = _scene(tmp_path / "x"), _scene(tmp_path / "y")
    assert main(["fit", str(a), str(b), "--out", str(tmp_path / "o")]) == 1
    assert "would both write" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_batch_interrupted_then_resumed(tmp_path):
    """Ctrl-C stops the batch at once with the resume command; --resume finishes every scene
    (continuing those with a checkpoint, starting those without one)."""
    import os
    import shlex
    import signal
    import subprocess
    import sys
    import time

    a, b, _ = _batch_scenes(tmp_path)
    out = tmp_path / "batch"
    cmd = [sys.executable, "-m", "granular_dating.cli", "fit", str(a), str(b), "--out",
           str(out), "--workers", "2", "--no-figures"]
    p = subprocess.Popen([*cmd, "--max-steps", "100000"], start_new_session=True, text=True,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(8)
    os.killpg(p.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    hint = err.split("continue with: granular-dating ")[1].strip()
    assert hint == f"fit {a} {b} --out {out} --max-steps 100000 --resume"
    assert not list(out.glob("*/summary.json"))
    # the command it printed, with a lower step cap (not part of a checkpoint's identity)
    resume = [*cmd[:3], *shlex.split(hint.replace("100000", "200"))]
    r = subprocess.run(resume, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    for scene in (a, b):
        s = json.loads((out / scene.stem / "summary.json").read_text())
        assert s["sampler_overrides"]["settings"] == {"max_steps": 200}
