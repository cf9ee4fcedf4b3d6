"""Faults: SIGKILL and Ctrl-C during a fit, full disks, unwritable directories, overwrites,
atomic writes and pickle-free reading.

The truth every interrupted run is compared with is the same fit run without interruption
(same seed): after resuming, the stored chain must be *identical* step for step - nothing
lost (same number of steps), nothing duplicated (same values at every step) - and so must
``summary.json``.  Faults are injected at an exact sampler step by a child process that
kills or interrupts itself (``tests/test_faults_support.py``); the slow tests also kill from
outside at a random moment and fill a real (tiny tmpfs) disk.
"""

from __future__ import annotations

import errno
import os
import pickle
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from granular_dating.base.validation import InputError
from granular_dating.cli import main as cli_main

from .test_faults_support import (
    FLUSH_STEPS,
    SEED,
    TINY,
    chain_record,
    make_scene,
    run_child,
    summary_bytes,
)

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")

PACKAGE = Path(__file__).resolve().parents[1] / "granular_dating"


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted fit: checkpoint chain, summary.json bytes and the Result."""
    from granular_dating.fitting import fit

    d = tmp_path_factory.mktemp("reference")
    scene = make_scene(d / "scene")
    ck = d / "checkpoint.h5"
    result = fit(scene, checkpoint=ck, seed=SEED, progress=False)
    return {"scene": scene, "chain": chain_record(ck), "result": result,
            "summary": summary_bytes(result, d / "out")}


def _assert_same_chain(got: dict, want: dict) -> None:
    assert int(got["iteration"]) == int(want["iteration"]) == TINY["max_steps"]
    np.testing.assert_array_equal(got["chain"], want["chain"])  # no lost/duplicated step
    np.testing.assert_array_equal(got["log_prob"], want["log_prob"])
    np.testing.assert_array_equal(got["accepted"], want["accepted"])


def _resume(scene: Path, ck: Path):
    from granular_dating.fitting import fit

    return fit(scene, checkpoint=ck, seed=SEED, resume=True, progress=False)


# --------------------------------------------------------------------------- SIGKILL
def _stored(ck: Path) -> int:
    """Steps of mode 0 the checkpoint vouches for (its newest intact commit record)."""
    from granular_dating.inference.checkpoint import BlockBackend

    return BlockBackend(ck, "mode_0", read_only=True).iteration


def _killed_then_resumed(reference, tmp_path, step: int, point: str, stored: int,
                         sig: str = "KILL") -> tuple[dict, bytes]:
    ck = tmp_path / "checkpoint.h5"
    proc = run_child(["fit", str(step), point, sig, str(reference["scene"]), str(ck),
                      str(SEED)])
    assert proc.returncode == -getattr(signal, f"SIG{sig}"), proc.stderr[-2000:]
    assert _stored(ck) == stored  # the kill cut the run short, losing at most one block
    result = _resume(reference["scene"], ck)
    return chain_record(ck), summary_bytes(result, tmp_path / "out")


def test_sigkill_between_blocks_loses_at_most_one_block(reference, tmp_path):
    # blocks end at steps 10, 20, 30 (one per "second"); killed after step 37 of 60:
    # steps 31-37 were only in memory
    assert FLUSH_STEPS == 10
    chain, summary = _killed_then_resumed(reference, tmp_path, 37, "step", 30)
    _assert_same_chain(chain, reference["chain"])
    assert summary == reference["summary"]


def test_sigkill_after_the_commit_record_keeps_the_block(reference, tmp_path):
    # emcee's attributes still say 20 steps; the commit record says 30 and wins
    ck = tmp_path / "checkpoint.h5"
    proc = run_child(["fit", "30", "commit", "KILL", str(reference["scene"]), str(ck),
                      str(SEED)])
    assert proc.returncode == -signal.SIGKILL
    assert int(chain_record(ck)["iteration"]) == 20 and _stored(ck) == 30
    _resume(reference["scene"], ck)
    _assert_same_chain(chain_record(ck), reference["chain"])


@pytest.mark.slow
@pytest.mark.parametrize(("point", "stored"), [("chain", 20), ("commit", 30), ("attrs", 30)])
def test_sigkill_inside_a_block_write(reference, tmp_path, point, stored):
    chain, summary = _killed_then_resumed(reference, tmp_path, 30, point, stored)
    _assert_same_chain(chain, reference["chain"])
    assert summary == reference["summary"]


@pytest.mark.parametrize("slot", ["older", "newer"])
def test_a_torn_commit_record_falls_back_to_the_previous_block(reference, tmp_path, slot):
    # killed after the walkers of the block 21-30 were written, before its record; then the
    # slot that record was going to overwrite is torn as a kill inside its write would leave
    # it (half new bytes): the newest record (20 steps) is used.  Tearing the newest record
    # instead is damage no kill makes (emcee's attributes say 20 steps, the only intact
    # record 10): refused.
    import h5py

    from granular_dating.inference.checkpoint import CheckpointError

    ck = tmp_path / "checkpoint.h5"
    proc = run_child(["fit", "30", "chain", "KILL", str(reference["scene"]), str(ck),
                      str(SEED)])
    assert proc.returncode == -signal.SIGKILL and _stored(ck) == 20
    with h5py.File(ck, "r+", locking=False) as f:
        ring = f["mode_0/gd_commit"]
        seq = [int.from_bytes(ring[i, 12:20].tobytes(), "little") for i in (0, 1)]
        i = int(np.argmax(seq)) if slot == "newer" else int(np.argmin(seq))
        row = ring[i]
        half = row.size // 2
        row[half:] = np.random.default_rng(0).integers(0, 256, row.size - half, dtype=np.uint8)
        ring[i] = row
    if slot == "newer":
        with pytest.raises(CheckpointError, match=r"step counter \(20\) is beyond.*--force"):
            _resume(reference["scene"], ck)
        return
    assert _stored(ck) == 20
    _resume(reference["scene"], ck)
    _assert_same_chain(chain_record(ck), reference["chain"])


@pytest.mark.slow
def test_sigkill_from_outside_at_a_random_moment(reference, tmp_path):
    # the real thing: the CLI killed by another process while it samples
    out = tmp_path / "out"
    ck = out / "checkpoint.h5"
    scene = make_scene(tmp_path / "scene", settings=dict(TINY))
    cmd = [sys.executable, "-m", "granular_dating.cli", "fit", str(scene), "--out", str(out),
           "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 240
    rng = np.random.default_rng()
    wait_for = rng.uniform(0.0, 1.5)
    started = None
    while time.monotonic() < deadline and proc.poll() is None:
        if started is None and ck.exists() and ck.stat().st_size > 20000:
            started = time.monotonic()
        if started is not None and time.monotonic() - started > wait_for:
            break
        time.sleep(0.01)
    if proc.poll() is not None:
        pytest.skip("the fit finished before it could be killed (machine too fast)")
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert cli_main(["fit", str(scene), "--out", str(out), "--resume", "--no-progress"]) == 0
    _assert_same_chain(chain_record(ck), reference["chain"])
    # the CLI's summary.json equals the in-process reference (same seed, same numbers)
    assert (out / "summary.json").read_bytes() == reference["summary"]


# --------------------------------------------------------------------------- Ctrl-C
@pytest.fixture(scope="module")
def interrupted(reference, tmp_path_factory):
    """The CLI interrupted by SIGINT (Ctrl-C) right after step 30 of 60."""
    d = tmp_path_factory.mktemp("ctrl_c")
    out = d / "out"
    proc = run_child(["cli", "30", "step", "INT", "fit", str(reference["scene"]), "--out",
                      str(out), "--no-progress"])
    return {"proc": proc, "out": out}


def test_ctrl_c_saves_the_checkpoint_and_resume_completes_it(reference, interrupted, capsys):
    proc, out = interrupted["proc"], interrupted["out"]
    assert proc.returncode == 130, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    assert int(chain_record(out / "checkpoint.h5")["iteration"]) == 30
    assert not (out / "summary.json").exists()
    # an interrupted fit is not silently restarted or overwritten
    assert cli_main(["fit", str(reference["scene"]), "--out", str(out), "--no-progress"]) == 1
    assert "--resume" in capsys.readouterr().err
    assert cli_main(["fit", str(reference["scene"]), "--out", str(out), "--resume",
                     "--no-progress"]) == 0
    _assert_same_chain(chain_record(out / "checkpoint.h5"), reference["chain"])
    assert (out / "summary.json").read_bytes() == reference["summary"]


@pytest.mark.slow
def test_force_starts_again_and_overwrites(reference, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("old")
    (out / "checkpoint.h5").write_bytes(b"an old, unrelated checkpoint")
    assert cli_main(["fit", str(reference["scene"]), "--out", str(out), "--force",
                     "--no-progress"]) == 0
    # from scratch (the old checkpoint is discarded) and, same seed, the same numbers
    assert (out / "summary.json").read_bytes() == reference["summary"]
    _assert_same_chain(chain_record(out / "checkpoint.h5"), reference["chain"])


@pytest.mark.parametrize(("step", "point", "sig"), [
    (33, "step", "TERM"), pytest.param(30, "chain", "INT", marks=pytest.mark.slow)])
def test_sigterm_and_ctrl_c_inside_a_block_write_save_every_step(reference, tmp_path, step,
                                                                  point, sig):
    # SIGTERM is handled like Ctrl-C while the checkpoint is written; a signal that arrives
    # while a block is being written waits for the block to be complete
    out = tmp_path / "out"
    proc = run_child(["cli", str(step), point, sig, "fit", str(reference["scene"]), "--out",
                      str(out), "--no-progress"])
    assert proc.returncode == 130, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and "--resume" in proc.stderr
    ck = out / "checkpoint.h5"
    assert _stored(ck) == int(chain_record(ck)["iteration"]) == step
    assert cli_main(["fit", str(reference["scene"]), "--out", str(out), "--resume",
                     "--no-progress"]) == 0
    _assert_same_chain(chain_record(ck), reference["chain"])
    assert (out / "summary.json").read_bytes() == reference["summary"]


def test_ctrl_c_says_how_to_resume(interrupted):
    err = interrupted["proc"].stderr
    assert "--resume" in err and "checkpoint" in err


# --------------------------------------------------------------------------- overwriting
def test_results_are_not_overwritten_without_force(reference, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("precious")
    assert cli_main(["fit", str(reference["scene"]), "--out", str(out), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "--force" in err and len(err.strip().splitlines()) == 1
    assert (out / "summary.json").read_text() == "precious"
    with pytest.raises(InputError, match="force"):
        reference["result"].save(out)
    assert (out / "summary.json").read_text() == "precious"


def test_resume_and_force_exclude_each_other(reference, tmp_path, capsys):
    assert cli_main(["fit", str(reference["scene"]), "--out", str(tmp_path / "o"), "--resume",
                     "--force"]) == 1
    assert "exclude" in capsys.readouterr().err


def test_resume_without_checkpoint_is_a_clear_error(reference, tmp_path, capsys):
    assert cli_main(["fit", str(reference["scene"]), "--out", str(tmp_path / "o"),
                     "--resume"]) == 1
    assert "no checkpoint" in capsys.readouterr().err


def test_resume_refuses_a_checkpoint_of_another_fit(reference, tmp_path):
    from granular_dating.fitting import fit

    ck = tmp_path / "checkpoint.h5"
    shutil.copy(Path(reference["scene"]).parent.parent / "checkpoint.h5", ck)
    with pytest.raises(InputError, match="different fit"):
        fit(reference["scene"], checkpoint=ck, seed=SEED + 1, resume=True, progress=False)


def test_corrupt_checkpoint_is_a_clear_error(reference, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "checkpoint.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + b"\x00" * 100)
    code = cli_main(["fit", str(reference["scene"]), "--out", str(out), "--resume"])
    err = capsys.readouterr().err
    assert code == 1 and "checkpoint" in err and len(err.strip().splitlines()) == 1


# --------------------------------------------------------------------------- atomic writes
def test_failed_write_leaves_old_files_and_no_temporaries(reference, tmp_path, monkeypatch):
    out = tmp_path / "out"
    reference["result"].save(out, figures=False)
    old = {p.name: p.read_bytes() for p in out.iterdir()}
    data_cls = type(reference["result"].data)

    def broken(self, path, *args, **kwargs):
        Path(path).write_bytes(b"half a netcdf file")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(data_cls, "to_netcdf", broken)
    with pytest.raises(OSError, match="No space left"):
        reference["result"].save(out, force=True, figures=False)
    assert sorted(p.name for p in out.iterdir()) == sorted(old)  # no temporary left behind
    assert (out / "posterior.nc").read_bytes() == old["posterior.nc"]


def test_failed_write_leaves_a_consistent_pair(reference, tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text('{"old": true}')
    (out / "posterior.nc").write_bytes(b"old")
    data_cls = type(reference["result"].data)

    def broken(self, path, *args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(data_cls, "to_netcdf", broken)
    with pytest.raises(OSError):
        reference["result"].save(out, force=True, figures=False)
    assert (out / "summary.json").read_text() == '{"old": true}'


def test_saved_result_loads_back(reference, tmp_path):
    from granular_dating.outputs.results import Result

    out = reference["result"].save(tmp_path / "out", figures=False)
    back = Result.load(out)
    assert back.summary() == reference["result"].summary()
    np.testing.assert_array_equal(back.draws("impact_time"),
                                  reference["result"].draws("impact_time"))


# --------------------------------------------------------------------------- no pickle
def test_package_never_unpickles():
    # results, checkpoints and data files are read as HDF5/netCDF, JSON, CSV, TOML, npz
    # without pickles; a file from elsewhere must never be able to run code
    bad = re.compile(r"^\s*(import|from)\s+(pickle|cPickle|dill|joblib|shelve|cloudpickle)\b"
                     r"|pickle\.loads?\(|allow_pickle\s*=\s*True|read_pickle|torch\.load",
                     re.M)
    offenders = []
    for path in PACKAGE.rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        # (np.load refuses object arrays unless allow_pickle=True: its default is safe)
        offenders += [f"{path.name}: {m.group(0).strip()}" for m in bad.finditer(text)]
    assert not offenders, offenders


class _Bomb:
    def __reduce__(self):
        return (os.mkdir, (str(_Bomb.target),))


def test_a_pickle_posing_as_results_is_refused(tmp_path):
    from granular_dating.outputs.results import Result

    out = tmp_path / "out"
    out.mkdir()
    _Bomb.target = tmp_path / "pwned"
    (out / "posterior.nc").write_bytes(pickle.dumps(_Bomb()))
    (out / "summary.json").write_text("{}")
    with pytest.raises((OSError, ValueError)):
        Result.load(out)
    assert not _Bomb.target.exists()


def test_a_pickle_posing_as_samples_is_refused(tmp_path):
    from granular_dating.scenefile import read_samples_npz

    _Bomb.target = tmp_path / "pwned2"
    p = tmp_path / "samples.npz"
    np.save(p.with_suffix(".npy"), np.array([_Bomb()], dtype=object), allow_pickle=True)
    p.with_suffix(".npy").rename(p)
    with pytest.raises(InputError):
        read_samples_npz(p, time_unit="yr", velocity_unit="m/s")
    assert not _Bomb.target.exists()


# --------------------------------------------------------------------------- unwritable
def test_out_under_a_regular_file_is_a_clear_error(reference, tmp_path, capsys):
    f = tmp_path / "file.txt"
    f.write_text("x")
    assert cli_main(["fit", str(reference["scene"]), "--out", str(f / "out")]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Not a directory" in err and "file.txt" in err
    assert cli_main(["fit", str(reference["scene"]), "--out", str(f)]) == 1
    assert "not a directory" in capsys.readouterr().err


def _mount_tmpfs(path: Path, options: str) -> None:
    path.mkdir(parents=True, exist_ok=True)
    if shutil.which("mount") is None:
        pytest.skip("no mount command")
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({proc.stderr.strip()})")


def _umount(path: Path) -> None:
    subprocess.run(["umount", "-l", str(path)], capture_output=True)


@pytest.fixture
def read_only_dir(tmp_path):
    mnt = tmp_path / "ro"
    _mount_tmpfs(mnt, "ro,size=64k")
    yield mnt
    _umount(mnt)


@pytest.fixture
def full_disk(tmp_path):
    mnt = tmp_path / "full"
    _mount_tmpfs(mnt, "size=64k")
    with open(mnt / "filler", "wb") as fh:  # fill it to the last byte
        try:
            while True:
                fh.write(b"\0" * 4096)
                fh.flush()
        except OSError as err:
            assert err.errno == errno.ENOSPC
    yield mnt
    _umount(mnt)


def test_read_only_directory_is_a_clear_error(reference, read_only_dir, capsys):
    # a read-only file system refuses root too (permission bits do not)
    assert cli_main(["fit", str(reference["scene"]), "--out", str(read_only_dir / "out")]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Read-only file system" in err


def test_full_disk_when_saving_is_a_clear_error(reference, full_disk):
    out = full_disk / "out"
    out.mkdir()
    with pytest.raises(OSError) as err:
        reference["result"].save(out, figures=False)
    assert err.value.errno == errno.ENOSPC and "No space left" in str(err.value)
    assert list(out.iterdir()) == []  # nothing half-written left behind


@pytest.mark.slow
@pytest.mark.parametrize("size", ["4k", "24k", "400k"])
def test_full_disk_during_a_fit(reference, tmp_path, size):
    mnt = tmp_path / "disk"
    _mount_tmpfs(mnt, f"size={size}")
    try:
        out = mnt / "out"
        proc = subprocess.run([sys.executable, "-m", "granular_dating.cli", "fit",
                               str(reference["scene"]), "--out", str(out), "--no-progress"],
                              capture_output=True, text=True, timeout=300)
        last = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else ""
        assert proc.returncode == 1, proc.stderr[-1500:]
        assert "Traceback" not in proc.stderr
        assert last.startswith("granular-dating fit: error:") and "No space left" in last
        files = set(os.listdir(out)) if out.exists() else set()
        assert ("summary.json" in files) == ("posterior.nc" in files)
    finally:
        _umount(mnt)


@pytest.mark.slow
def test_reading_the_checkpoint_does_not_crash_a_running_fit(tmp_path):
    import h5py

    settings = dict(TINY, max_steps=400, check_every=100)
    scene = make_scene(tmp_path / "scene", settings=settings)
    out = tmp_path / "out"
    ck = out / "checkpoint.h5"
    proc = subprocess.Popen([sys.executable, "-m", "granular_dating.cli", "fit", str(scene),
                             "--out", str(out), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    held = False
    while not held and proc.poll() is None and time.monotonic() < deadline:
        try:
            with h5py.File(ck, "r") as f:
                if "mode_0" in f:
                    held = True
                    time.sleep(2.0)  # a user looking at the file
        except OSError:
            pass
        time.sleep(0.02)
    _, err = proc.communicate(timeout=300)
    assert held, "never saw the checkpoint"
    assert proc.returncode == 0, err[-1500:]
