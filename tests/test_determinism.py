"""Determinism: the same seed gives a byte-identical ``summary.json`` - across runs, across
processes (different hash seeds), and across an interrupted-and-resumed run.

The tests can fail: a different seed must change the summary, and every comparison is of
the whole file's bytes (plus the posterior draws).  Interruptions are injected at an exact
sampler step (``tests/test_faults_support.py``): a KeyboardInterrupt in-process here, a
SIGKILL of a child process in ``tests/test_faults.py``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from .test_faults_support import SEED, TINY, chain_record, make_scene, summary_bytes

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


def _fit(scene, **kwargs):
    from granular_dating.fitting import fit

    return fit(scene, progress=False, **kwargs)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return make_scene(tmp_path_factory.mktemp("det") / "scene")


@pytest.fixture(scope="module")
def first(scene, tmp_path_factory):
    d = tmp_path_factory.mktemp("first")
    r = _fit(scene, seed=SEED, checkpoint=d / "checkpoint.h5")
    return {"result": r, "summary": summary_bytes(r, d / "out"), "dir": d}


def test_same_seed_same_summary_twice(scene, first, tmp_path):
    r = _fit(scene, seed=SEED)  # no checkpoint this time: the in-memory backend
    assert summary_bytes(r, tmp_path / "out") == first["summary"]
    for name in ("impact_time", "delta", "tau_c0", "initial_temperature", "age"):
        np.testing.assert_array_equal(r.draws(name), first["result"].draws(name))


def test_different_seed_different_summary(scene, first, tmp_path):
    r = _fit(scene, seed=SEED + 1)
    assert summary_bytes(r, tmp_path / "out") != first["summary"]
    assert json.loads(first["summary"])["seed"] == SEED


def test_seed_from_the_scene_file_is_used(scene, first, tmp_path):
    r = _fit(scene)  # the scene's [sampler] seed = SEED
    assert summary_bytes(r, tmp_path / "out") == first["summary"]


def test_seed_none_is_recorded_and_reproducible(tmp_path):
    from granular_dating.fitting import fit

    sc = make_scene(tmp_path / "s", seed=0)
    text = sc.read_text().replace("seed = 0\n", "")
    sc.write_text(text)
    r1 = fit(sc, progress=False)
    seed = r1.summary()["seed"]
    r2 = fit(sc, seed=seed, progress=False)
    assert summary_bytes(r1, tmp_path / "a") == summary_bytes(r2, tmp_path / "b")


@pytest.mark.parametrize("step", [20, 31])  # at a chunk boundary, and inside a chunk
def test_interrupted_and_resumed_gives_the_same_summary(scene, first, tmp_path, monkeypatch,
                                                        step):
    from granular_dating.inference.checkpoint import BlockBackend

    ck = tmp_path / "checkpoint.h5"
    orig = BlockBackend.save_step
    count = [0]

    def save_step(self, state, accepted):
        orig(self, state, accepted)
        count[0] += 1
        if count[0] == step:
            raise KeyboardInterrupt  # Ctrl-C right after this step (written on the way out)

    monkeypatch.setattr(BlockBackend, "save_step", save_step)
    with pytest.raises(KeyboardInterrupt):
        _fit(scene, seed=SEED, checkpoint=ck)
    monkeypatch.setattr(BlockBackend, "save_step", orig)
    assert int(chain_record(ck)["iteration"]) == step
    r = _fit(scene, seed=SEED, checkpoint=ck, resume=True)
    assert summary_bytes(r, tmp_path / "out") == first["summary"]
    ref = chain_record(first["dir"] / "checkpoint.h5")
    got = chain_record(ck)
    np.testing.assert_array_equal(got["chain"], ref["chain"])
    np.testing.assert_array_equal(got["accepted"], ref["accepted"])


def test_resume_of_a_finished_fit_changes_nothing(scene, first, tmp_path):
    r = _fit(scene, seed=SEED, checkpoint=first["dir"] / "checkpoint.h5", resume=True)
    assert summary_bytes(r, tmp_path / "out") == first["summary"]
    assert int(chain_record(first["dir"] / "checkpoint.h5")["iteration"]) == TINY["max_steps"]


def test_resume_with_a_larger_step_cap_extends_the_same_chain(scene, first, tmp_path):
    # the step cap is not part of the fingerprint: a capped fit continues where it stopped,
    # and its first max_steps steps are exactly the capped fit's
    import shutil

    ck = tmp_path / "checkpoint.h5"
    shutil.copy(first["dir"] / "checkpoint.h5", ck)
    longer = dict(TINY, max_steps=TINY["max_steps"] + 20)
    _fit(scene, seed=SEED, checkpoint=ck, resume=True, sampler=longer)
    got = chain_record(ck)
    ref = chain_record(first["dir"] / "checkpoint.h5")
    assert int(got["iteration"]) == longer["max_steps"]
    np.testing.assert_array_equal(got["chain"][: TINY["max_steps"]], ref["chain"])


def test_same_summary_in_another_process(scene, first, tmp_path):
    # a fresh interpreter with a random hash seed (set/dict order, module import order)
    out = tmp_path / "out"
    env_code = (
        "import sys\n"
        "from granular_dating.fitting import fit\n"
        f"r = fit({str(scene)!r}, seed={SEED}, progress=False)\n"
        f"r.save({str(out)!r}, figures=False)\n"
    )
    proc = subprocess.run([sys.executable, "-c", env_code], capture_output=True, text=True,
                          env=dict(os.environ, PYTHONHASHSEED="12345"),
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (out / "summary.json").read_bytes() == first["summary"]
