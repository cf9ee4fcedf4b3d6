"""The checkpoint (granular_dating.inference.checkpoint): blocks, commit records, one writer,
damage.

The truth is always a fit with the same seed run without interruption (chain,
log-probabilities, acceptance counts and summary.json identical), the same fit without any
checkpoint (emcee's in-memory backend), or a direct measurement (file sizes, errno values,
the lock's owner).
"""

from __future__ import annotations

import errno
import fcntl
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from granular_dating.base import diskio
from granular_dating.cli import main as cli_main
from granular_dating.inference import checkpoint as C

from .test_faults_support import SEED, TINY, chain_record, make_scene, summary_bytes

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    from granular_dating.fitting import fit

    d = tmp_path_factory.mktemp("ck_ref")
    scene = make_scene(d / "scene")
    ck = d / "checkpoint.h5"
    result = fit(scene, checkpoint=ck, seed=SEED, progress=False)
    return {"scene": scene, "ck": ck, "chain": chain_record(ck),
            "summary": summary_bytes(result, d / "out")}


def _same_chain(ck: Path, want: dict) -> None:
    got = chain_record(ck)
    assert int(got["iteration"]) == int(want["iteration"]) == TINY["max_steps"]
    np.testing.assert_array_equal(got["chain"], want["chain"])
    np.testing.assert_array_equal(got["log_prob"], want["log_prob"])
    np.testing.assert_array_equal(got["accepted"], want["accepted"])


@pytest.fixture
def step_clock(monkeypatch):
    """A clock that advances one second per step, blocks every 10 s: blocks end at 10, 20..."""
    steps = [0]
    orig = C.BlockBackend.save_step

    def save_step(self, state, accepted):
        steps[0] += 1
        orig(self, state, accepted)

    monkeypatch.setattr(C, "FLUSH_INTERVAL_S", 10.0)
    monkeypatch.setattr(C, "_clock", lambda: float(steps[0]))
    monkeypatch.setattr(C.BlockBackend, "save_step", save_step)
    return steps


# --------------------------------------------------------------------------- blocks
def test_a_checkpoint_changes_no_number(ref, tmp_path):
    # the same fit with emcee's in-memory backend (no checkpoint) is the truth
    from granular_dating.fitting import fit

    r = fit(ref["scene"], seed=SEED, progress=False)
    assert summary_bytes(r, tmp_path / "out") == ref["summary"]


def test_steps_are_written_in_blocks(ref, tmp_path, monkeypatch, step_clock):
    from granular_dating.fitting import fit

    blocks = []
    monkeypatch.setattr(C, "_stage", lambda name: blocks.append(step_clock[0])
                        if name == "commit" else None)
    ck = tmp_path / "ck.h5"
    r = fit(ref["scene"], checkpoint=ck, seed=SEED, progress=False)
    assert blocks == [10, 20, 30, 40, 50, 60]  # one block per 10 "seconds", none more
    _same_chain(ck, ref["chain"])
    assert summary_bytes(r, tmp_path / "out") == ref["summary"]


def test_with_the_real_clock_at_most_one_block_a_second(ref, tmp_path, monkeypatch):
    from granular_dating.fitting import fit

    blocks = []
    monkeypatch.setattr(C, "_stage", lambda name: blocks.append(time.monotonic())
                        if name == "commit" else None)
    t0 = time.monotonic()
    fit(ref["scene"], checkpoint=tmp_path / "ck.h5", seed=SEED, progress=False)
    # blocks at >= 1 s intervals, plus the last one at the end of the run
    assert 1 <= len(blocks) <= (time.monotonic() - t0) / C.FLUSH_INTERVAL_S + 2
    assert all(b - a >= C.FLUSH_INTERVAL_S for a, b in zip(blocks[:-2], blocks[1:-1],
                                                           strict=True))
    _same_chain(tmp_path / "ck.h5", ref["chain"])


@pytest.mark.parametrize("stage", ["chain", "commit", "attrs"])
def test_an_exception_inside_a_block_write_resumes_to_the_reference(ref, tmp_path,
                                                                    monkeypatch, step_clock,
                                                                    stage):
    from granular_dating.fitting import fit

    fired = []

    def fail(name):
        if name == stage and step_clock[0] == 30 and not fired:
            fired.append(name)
            raise KeyboardInterrupt

    monkeypatch.setattr(C, "_stage", fail)
    ck = tmp_path / "ck.h5"
    with pytest.raises(KeyboardInterrupt):
        fit(ref["scene"], checkpoint=ck, seed=SEED, progress=False)
    monkeypatch.setattr(C, "_stage", lambda name: None)
    # the block of steps 21-30 was retried on the way out
    assert C.BlockBackend(ck, "mode_0", read_only=True).iteration == 30
    fit(ref["scene"], checkpoint=ck, seed=SEED, resume=True, progress=False)
    _same_chain(ck, ref["chain"])


def test_backend_reads_buffered_and_stored_steps_like_emcee(tmp_path):
    # get_chain / get_log_prob with thin and discard across the stored/buffered boundary
    import emcee

    rng = np.random.default_rng(0)
    mem = emcee.backends.Backend()
    b = C.BlockBackend(tmp_path / "ck.h5", "m", flush_interval=1e9)
    for backend in (mem, b):
        backend.reset(4, 2)
        backend.grow(23, None)
    for i in range(23):
        st = emcee.State(rng.standard_normal((4, 2)), log_prob=rng.standard_normal(4),
                         random_state=np.random.RandomState(i).get_state())
        acc = rng.random(4) < 0.5
        mem.save_step(st, acc)
        b.save_step(st, acc)
        if i in (6, 14):
            b.flush()
    for kw in ({}, {"thin": 3}, {"discard": 5, "thin": 4}, {"discard": 16}, {"discard": 7},
               {"flat": True, "thin": 2}):
        np.testing.assert_array_equal(b.get_chain(**kw), mem.get_chain(**kw))
        np.testing.assert_array_equal(b.get_log_prob(**kw), mem.get_log_prob(**kw))
    np.testing.assert_array_equal(b.accepted, mem.accepted)
    assert b.iteration == mem.iteration == 23
    b.flush()
    again = C.BlockBackend(tmp_path / "ck.h5", "m", read_only=True)
    np.testing.assert_array_equal(again.get_chain(), mem.get_chain())
    last, want = again.get_last_sample(), mem.get_last_sample()
    np.testing.assert_array_equal(last.coords, want.coords)
    assert all(np.array_equal(x, y) for x, y in zip(last.random_state, want.random_state,
                                                    strict=True))


# --------------------------------------------------------------------------- one writer
def test_a_second_writer_is_refused_in_the_api(tmp_path):
    from granular_dating.inference.modes import Mode

    ck = tmp_path / "ck.h5"
    mode = Mode(theta=np.zeros(2), log_post=0.0, cov=np.eye(2), log_laplace=0.0,
                impact_range=(-1.0, 0.0), sampled=True)
    first = C.Checkpoint(ck)
    first.write_meta("0" * 64, 1, [mode])
    second = C.Checkpoint(ck)
    with pytest.raises(C.CheckpointError, match=rf"{ck} is being written by another fit "
                       rf"\(process {os.getpid()}\)"):
        second.write_meta("1" * 64, 2, [mode])
    with pytest.raises(C.CheckpointError, match="being written"):
        second.backend(0)
    with pytest.raises(C.CheckpointError, match="being written"):  # a backend of its own
        C.resumable_backend(ck, "mode_0").reset(4, 2)
    assert C.Checkpoint(ck).read_meta()["seed"] == 1  # readers are never refused
    first.close()
    second.write_meta("1" * 64, 2, [mode])
    assert C.Checkpoint(ck).read_meta()["seed"] == 2


def test_a_writer_in_another_process_is_refused_until_it_dies(tmp_path):
    ck = tmp_path / "ck.h5"
    code = ("import sys, time; from granular_dating.inference.checkpoint import WriterLock; "
            f"w = WriterLock({str(ck)!r}); w.acquire(); print('ready', flush=True); "
            "time.sleep(120)")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        with pytest.raises(C.CheckpointError, match=rf"process {proc.pid}\)"):
            C.Checkpoint(ck).lock()
    finally:
        proc.kill()
        proc.wait()
    C.Checkpoint(ck).lock()  # the lock died with its process


def test_a_second_cli_fit_of_the_same_checkpoint_is_refused(ref, tmp_path, capsys):
    from granular_dating.inference.checkpoint import WriterLock

    out = tmp_path / "out"
    out.mkdir()
    shutil.copy(ref["ck"], out / "checkpoint.h5")
    other = WriterLock(out / "checkpoint.h5")
    other.acquire()  # a fit writing it
    for extra in (["--resume"], ["--force"]):
        assert cli_main(["fit", str(ref["scene"]), "--out", str(out), "--no-progress",
                         *extra]) == 1
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "being written by another fit" in err
    _same_chain(out / "checkpoint.h5", ref["chain"])  # --force did not destroy it
    other.release()


def test_a_reader_holding_a_lock_does_not_stop_the_writer(tmp_path):
    import emcee

    path = tmp_path / "ck.h5"
    C.resumable_backend(path, "m").reset(8, 2)
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)  # what an HDF5 reader holds
        b = C.resumable_backend(path, "m")
        _run_steps(b)
        b.flush()
        assert C.resumable_backend(path, "m", read_only=True).iteration == 5
        # control: emcee's backend (HDF5 file locking) fails while the lock is held
        with pytest.raises(OSError):
            _run_steps(emcee.backends.HDFBackend(str(path), name="m2"))
    finally:
        os.close(fd)


def _run_steps(backend, steps: int = 5) -> None:
    import emcee

    sampler = emcee.EnsembleSampler(8, 2, lambda x: -0.5 * float(np.sum(x * x)),
                                    backend=backend)
    sampler.run_mcmc(np.random.default_rng(0).standard_normal((8, 2)), steps)


# --------------------------------------------------------------------------- errors, disk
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


def test_a_fit_is_refused_up_front_when_the_disk_is_too_small(ref, tmp_path, monkeypatch):
    from granular_dating.fitting import fit

    monkeypatch.setattr(diskio, "_free_bytes", lambda d: (d, 1000))
    ck = tmp_path / "out" / "ck.h5"
    with pytest.raises(OSError) as err:
        fit(ref["scene"], checkpoint=ck, seed=SEED, progress=False)
    msg = str(err.value)
    assert err.value.errno == errno.ENOSPC and "No space left" in msg
    assert str(tmp_path / "out") in msg and "1000 are free" in msg and len(msg.splitlines()) == 1
    assert not ck.exists()


def test_the_disk_filling_up_mid_fit_stops_before_the_next_chunk(ref, tmp_path, monkeypatch):
    from granular_dating.fitting import fit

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
    _same_chain(ck, ref["chain"])


# --------------------------------------------------------------------------- damage
@pytest.fixture(scope="module")
def interrupted(ref, tmp_path_factory):
    """A CLI fit stopped by Ctrl-C after step 30 of 60 (its checkpoint is resumable)."""
    orig = C.BlockBackend.save_step
    count = [0]

    def save_step(self, state, accepted):
        orig(self, state, accepted)
        count[0] += 1
        if count[0] == 30:
            raise KeyboardInterrupt

    d = tmp_path_factory.mktemp("interrupted")
    C.BlockBackend.save_step = save_step
    try:
        assert cli_main(["fit", str(ref["scene"]), "--out", str(d / "out"),
                         "--no-progress"]) == 130
    finally:
        C.BlockBackend.save_step = orig
    ck = d / "out" / "checkpoint.h5"
    assert C.BlockBackend(ck, "mode_0", read_only=True).iteration == 30
    return ck


@pytest.fixture
def no_figures(monkeypatch):
    """The CLI saves results without figures (they cost more than these tiny fits)."""
    from granular_dating.outputs.results import Result

    save = Result.save
    monkeypatch.setattr(Result, "save", lambda self, *a, **kw: save(self, *a, **{
        **kw, "figures": False}))


def _h5_edit(edit):
    def damage(ck: Path) -> None:
        with h5py.File(ck, "r+", locking=False) as f:
            edit(f)
    return damage


def _random_bytes(ck: Path) -> None:
    data = bytearray(ck.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 64] = np.random.default_rng(2).integers(0, 256, 64, dtype=np.uint8).tobytes()
    ck.write_bytes(bytes(data))


def _random_bytes_in_the_walkers(ck: Path) -> None:
    with h5py.File(ck, "r", locking=False) as f:
        offset = f["mode_0/chain"].id.get_chunk_info(0).byte_offset
    with open(ck, "r+b") as fh:
        fh.seek(offset + 200)
        fh.write(np.random.default_rng(3).integers(0, 256, 64, dtype=np.uint8).tobytes())


def _chain_value(f):
    f["mode_0/chain"][5, 0, 0] += 1e-12


def _counter_beyond(f):
    f["mode_0"].attrs["iteration"] = 1000


def _fingerprint(f):
    f.attrs["granular_dating_fingerprint"] = "not a fingerprint"


def _modes(f):
    f.attrs["modes"] = str(f.attrs["modes"]).replace("[", "[1e-9, ", 1)


def _seed(f):
    f.attrs["seed"] = int(f.attrs["seed"]) + 1


def _accepted(f):
    f["mode_0/accepted"][0] += 1


def _wrong_shape(f):
    chain = f["mode_0/chain"][...]
    del f["mode_0/chain"]
    f["mode_0"].create_dataset("chain", data=chain[:, :, :2], maxshape=(None,) + chain.shape[1:2]
                               + (2,))


def _old_format(f):
    f.attrs["granular_dating_format"] = 1


def _no_commit(f):
    del f["mode_0/gd_commit"]


#: case -> (damage, expected outcome: a phrase of the one-line refusal, or None: resumed
#: with the reference's numbers)
CASES = {
    "truncated": (lambda ck: os.truncate(ck, ck.stat().st_size // 2), "does not open"),
    "empty": (lambda ck: ck.write_bytes(b""), "does not open"),
    "random bytes in the middle": (_random_bytes, "any"),
    "random bytes in the stored walkers": (_random_bytes_in_the_walkers, "fails its checksum"),
    "altered walker value": (_h5_edit(_chain_value), "fails its checksum"),
    "step counter beyond the chain": (_h5_edit(_counter_beyond), "beyond the stored chain"),
    "fingerprint that does not parse": (_h5_edit(_fingerprint), "does not parse"),
    "altered modes": (_h5_edit(_modes), "metadata fail their checksum"),
    "altered seed": (_h5_edit(_seed), "metadata fail their checksum"),
    "altered acceptance counts": (_h5_edit(_accepted), None),  # rewritten from the record
    "wrong shapes": (_h5_edit(_wrong_shape), "wrong shapes"),
    "older format": (_h5_edit(_old_format), "checkpoint format 1"),
    "no commit record": (_h5_edit(_no_commit), "no commit record"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_damaged_checkpoint_is_refused_or_resumed_unchanged(ref, interrupted, tmp_path,
                                                             capsys, no_figures, case):
    damage, expect = CASES[case]
    out = tmp_path / "out"
    out.mkdir()
    ck = out / "checkpoint.h5"
    shutil.copy(interrupted, ck)
    damage(ck)
    code = cli_main(["fit", str(ref["scene"]), "--out", str(out), "--resume", "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    if code == 0:  # resumed: the numbers are the uninterrupted fit's
        assert expect in (None, "any"), err
        assert (out / "summary.json").read_bytes() == ref["summary"]
        return
    assert code == 1 and len(err.splitlines()) == 1, err
    assert f"checkpoint {ck} cannot be resumed" in err and "--force" in err
    if expect not in (None, "any"):
        assert expect in err
    assert expect is not None, err
    # never a silent restart: nothing written, the file left as it was for --force
    assert sorted(p.name for p in out.iterdir()) == ["checkpoint.h5", "checkpoint.h5.lock"] \
        or sorted(p.name for p in out.iterdir()) == ["checkpoint.h5"]


def test_force_after_a_refusal_starts_over_with_the_same_numbers(ref, interrupted, tmp_path,
                                                                 capsys, no_figures):
    out = tmp_path / "out"
    out.mkdir()
    ck = out / "checkpoint.h5"
    shutil.copy(interrupted, ck)
    _h5_edit(_chain_value)(ck)
    assert cli_main(["fit", str(ref["scene"]), "--out", str(out), "--resume",
                     "--no-progress"]) == 1
    assert "--force" in capsys.readouterr().err
    assert cli_main(["fit", str(ref["scene"]), "--out", str(out), "--force",
                     "--no-progress"]) == 0
    assert (out / "summary.json").read_bytes() == ref["summary"]
    _same_chain(ck, ref["chain"])


def test_an_unreadable_checkpoint_is_refused(ref, interrupted, tmp_path, monkeypatch, capsys):
    # mode 0000 or another user's file: opening raises EACCES (root is not stopped by modes)
    out = tmp_path / "out"
    out.mkdir()
    ck = out / "checkpoint.h5"
    shutil.copy(interrupted, ck)
    real = C._h5

    def denied(path, mode):
        if Path(path) == ck:
            raise PermissionError(13, "Permission denied", str(path))
        return real(path, mode)

    monkeypatch.setattr(C, "_h5", denied)
    assert cli_main(["fit", str(ref["scene"]), "--out", str(out), "--resume",
                     "--no-progress"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Permission denied" in err and str(ck) in err
    assert "--force" in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads and writes files of any mode")
@pytest.mark.parametrize("mode", [0o000, 0o444])
def test_a_checkpoint_without_permissions_is_refused(ref, interrupted, tmp_path, capsys,
                                                     mode):
    out = tmp_path / "out"
    out.mkdir()
    ck = out / "checkpoint.h5"
    shutil.copy(interrupted, ck)
    ck.chmod(mode)
    assert cli_main(["fit", str(ref["scene"]), "--out", str(out), "--resume",
                     "--no-progress"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(ck) in err


def test_random_damage_anywhere_is_refused_or_changes_nothing(interrupted, tmp_path):
    # 40 copies, each with 64 random bytes at a random place: reading the checkpoint as a
    # resume does either refuses it in one line or yields exactly the undamaged file's state
    good_meta = C.Checkpoint(interrupted).read_meta()
    good = C.BlockBackend(interrupted, "mode_0", read_only=True)
    rng = np.random.default_rng(7)
    size = interrupted.stat().st_size
    outcomes = {"refused": 0, "same": 0}
    for i in range(40):
        ck = tmp_path / f"ck{i}.h5"
        data = bytearray(interrupted.read_bytes())
        at = int(rng.integers(0, size - 64))
        data[at:at + 64] = rng.integers(0, 256, 64, dtype=np.uint8).tobytes()
        ck.write_bytes(bytes(data))
        try:
            meta = C.Checkpoint(ck).read_meta()
            b = C.BlockBackend(ck, "mode_0", read_only=True)
        except C.CheckpointError as err:
            msg = str(err)
            assert len(msg.splitlines()) == 1 and str(ck) in msg and "--force" in msg
            outcomes["refused"] += 1
            continue
        assert meta["fingerprint"] == good_meta["fingerprint"] and meta["seed"] == good_meta["seed"]
        assert [m.to_json() for m in meta["modes"]] == [m.to_json() for m in good_meta["modes"]]
        assert b.iteration == good.iteration == 30
        np.testing.assert_array_equal(b.get_chain(), good.get_chain())
        np.testing.assert_array_equal(b.get_log_prob(), good.get_log_prob())
        np.testing.assert_array_equal(b.accepted, good.accepted)
        assert all(np.array_equal(x, y) for x, y in zip(b.random_state, good.random_state,
                                                        strict=True))
        outcomes["same"] += 1
    assert outcomes["refused"] > 0, outcomes  # the damage was real


def test_a_failed_metadata_write_keeps_the_old_checkpoint_and_leaves_no_temporary_file(
        tmp_path, monkeypatch):
    from granular_dating.inference.modes import Mode

    ck = tmp_path / "ck.h5"
    mode = Mode(theta=np.zeros(2), log_post=0.0, cov=np.eye(2), log_laplace=0.0,
                impact_range=(-np.inf, np.inf), sampled=True)
    first = C.Checkpoint(ck)
    first.write_meta("0" * 64, 1, [mode])
    first.close()
    back = C.Checkpoint(ck).read_meta()["modes"][0]
    assert back.impact_range == (-np.inf, np.inf)  # infinities survive the JSON

    def full_disk(*args):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(C, "_meta_sha", full_disk)  # fails inside the temporary file
    with pytest.raises(OSError, match=rf"No space left on device \(writing the checkpoint {ck}"):
        C.Checkpoint(ck).write_meta("1" * 64, 2, [mode])
    monkeypatch.undo()
    assert C.Checkpoint(ck).read_meta()["seed"] == 1
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.endswith(".lock")) == ["ck.h5"]
