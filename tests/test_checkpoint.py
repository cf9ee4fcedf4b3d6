"""The checkpoint backend (granular_dating.checkpoint): torn steps, readers, disk space.

The truth is always an uninterrupted fit with the same seed (chain, log-probabilities and
acceptance counts identical) or a direct measurement (file sizes, errno values); each fix is
also shown to be needed: the plain emcee backend fails the same check.
"""

from __future__ import annotations

import errno
import fcntl
import os

import numpy as np
import pytest

from granular_dating import checkpoint as C
from granular_dating import diskio

from .test_faults_support import SEED, TINY, chain_record, make_scene

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    from granular_dating.sampling import fit

    d = tmp_path_factory.mktemp("ck_ref")
    scene = make_scene(d / "scene")
    ck = d / "checkpoint.h5"
    fit(scene, checkpoint=ck, seed=SEED, progress=False)
    return {"scene": scene, "ck": ck, "chain": chain_record(ck)}


def _torn_fit(scene, ck, monkeypatch, point: str, at: int = 30) -> None:
    """A fit interrupted (KeyboardInterrupt, like Ctrl-C) inside emcee's save_step of step
    ``at``, after the write named ``point``."""
    import emcee.backends.hdf as hdf

    from granular_dating.sampling import fit

    orig = hdf.HDFBackend.save_step
    count = [0]

    def save_step(self, state, accepted):
        count[0] += 1
        if count[0] != at:
            return orig(self, state, accepted)
        with self.open("a") as f:
            g = f[self.name]
            it = g.attrs["iteration"]
            g["chain"][it, :, :] = state.coords
            g["log_prob"][it, :] = state.log_prob
            g["accepted"][:] += accepted
            if point == "random":
                for i, v in enumerate(state.random_state):
                    g.attrs[f"random_state_{i}"] = v
            raise KeyboardInterrupt

    monkeypatch.setattr(hdf.HDFBackend, "save_step", save_step)
    with pytest.raises(KeyboardInterrupt):
        fit(scene, checkpoint=ck, seed=SEED, progress=False)
    monkeypatch.setattr(hdf.HDFBackend, "save_step", orig)


@pytest.mark.parametrize("point", ["accepted", "random"])
def test_torn_step_is_repaired_on_resume(ref, tmp_path, monkeypatch, point):
    from granular_dating.sampling import fit

    ck = tmp_path / "ck.h5"
    _torn_fit(ref["scene"], ck, monkeypatch, point)
    torn = chain_record(ck)
    assert int(torn["iteration"]) == 29
    # a walker moved at step i iff its proposal was accepted (continuous moves), so the
    # reference chain gives the acceptances of every step after the first
    chain = ref["chain"]["chain"]
    moved = np.any(chain[1:] != chain[:-1], axis=-1)  # moved[i - 1]: step i + 1 (1-based)
    after_29 = ref["chain"]["accepted"] - moved[28:].sum(axis=0)  # counts after 29 steps
    # the torn write really happened: the stored counts include step 30's acceptances
    np.testing.assert_array_equal(torn["accepted"], after_29 + moved[28])
    assert C.Checkpoint(ck).backend(0).repair() is False  # backend() repaired it already
    np.testing.assert_array_equal(chain_record(ck)["accepted"], after_29)
    fit(ref["scene"], checkpoint=ck, seed=SEED, resume=True, progress=False)
    got = chain_record(ck)
    np.testing.assert_array_equal(got["chain"], ref["chain"]["chain"])
    np.testing.assert_array_equal(got["log_prob"], ref["chain"]["log_prob"])
    np.testing.assert_array_equal(got["accepted"], ref["chain"]["accepted"])


def test_without_the_repair_the_counts_are_wrong(ref, tmp_path, monkeypatch):
    # control: the same torn write, resumed without repair(), double counts step 30
    from granular_dating.sampling import fit

    ck = tmp_path / "ck.h5"
    _torn_fit(ref["scene"], ck, monkeypatch, "random")
    cls = C._backend_class()
    monkeypatch.setattr(cls, "repair", lambda self: False)
    fit(ref["scene"], checkpoint=ck, seed=SEED, resume=True, progress=False)
    got = chain_record(ck)
    assert not (np.array_equal(got["accepted"], ref["chain"]["accepted"])
                and np.array_equal(got["chain"], ref["chain"]["chain"]))


def test_repair_of_a_clean_checkpoint_changes_nothing(ref, tmp_path):
    import shutil

    ck = tmp_path / "copy.h5"
    shutil.copy(ref["ck"], ck)
    assert C.Checkpoint(ck).backend(0).repair() is False
    got = chain_record(ck)
    np.testing.assert_array_equal(got["accepted"], ref["chain"]["accepted"])


def _run_steps(backend, steps: int = 5) -> None:
    import emcee

    sampler = emcee.EnsembleSampler(8, 2, lambda x: -0.5 * float(np.sum(x * x)),
                                    backend=backend)
    sampler.run_mcmc(np.random.default_rng(0).standard_normal((8, 2)), steps)


def test_a_reader_holding_a_lock_does_not_stop_the_writer(tmp_path):
    import emcee

    path = tmp_path / "ck.h5"
    C.resumable_backend(path, "m").reset(8, 2)
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)  # what an HDF5 reader holds
        _run_steps(C.resumable_backend(path, "m"))
        assert C.resumable_backend(path, "m").iteration == 5
        # control: emcee's backend (HDF5 file locking) fails while the lock is held
        with pytest.raises(OSError):
            _run_steps(emcee.backends.HDFBackend(str(path), name="m"))
    finally:
        os.close(fd)


def test_hdf5_errors_are_one_line_naming_the_file():
    err = OSError("Can't close file (file write failed: time = Mon, filename = 'x.h5', "
                  "errno = 28, error message = 'No space left on device', buf = 0x1)\nmore")
    out = C.clear_os_error(err, "/d/ck.h5", "writing the checkpoint")
    assert out.errno == errno.ENOSPC
    assert str(out) == "[Errno 28] No space left on device (writing the checkpoint /d/ck.h5)"
    out = C.clear_os_error(OSError("Unable to open (truncated file)\nx"), "/d/f", "reading")
    assert str(out) == "reading /d/f: Unable to open (truncated file)"


def test_required_bytes_bounds_the_real_checkpoint(ref):
    # the estimate (for the checkpoint alone) is above the measured file, not absurdly so
    need = C.required_bytes(TINY["nwalkers"], TINY["max_steps"], 4, 1)
    size = ref["ck"].stat().st_size
    assert size < need < 4 * size, (size, need)
    # and a longer chain of the size docs/limits.md quotes: 400 steps of 32 walkers, d = 4
    assert C.required_bytes(32, 400, 4, 1) > 2.3e6


def test_a_fit_is_refused_up_front_when_the_disk_is_too_small(ref, tmp_path, monkeypatch):
    from granular_dating.sampling import fit

    monkeypatch.setattr(diskio, "_free_bytes", lambda d: (d, 1000))
    ck = tmp_path / "out" / "ck.h5"
    with pytest.raises(OSError) as err:
        fit(ref["scene"], checkpoint=ck, seed=SEED, progress=False)
    msg = str(err.value)
    assert err.value.errno == errno.ENOSPC and "No space left" in msg
    assert str(tmp_path / "out") in msg and "1000 are free" in msg and len(msg.splitlines()) == 1
    assert not ck.exists()


def test_the_disk_filling_up_mid_fit_stops_before_the_next_chunk(ref, tmp_path, monkeypatch):
    from granular_dating.sampling import fit

    calls = []

    def free(d):
        calls.append(d)
        return d, 10**12 if len(calls) <= 4 else 10  # full after the first checks

    monkeypatch.setattr(diskio, "_free_bytes", free)
    ck = tmp_path / "ck.h5"
    with pytest.raises(OSError, match=r"No space left on device for the next \d+ steps"):
        fit(ref["scene"], checkpoint=ck, seed=SEED, progress=False)
    monkeypatch.undo()
    # what was written is a valid checkpoint that resumes to the uninterrupted chain
    fit(ref["scene"], checkpoint=ck, seed=SEED, resume=True, progress=False)
    np.testing.assert_array_equal(chain_record(ck)["chain"], ref["chain"]["chain"])
