"""The verified on-disk cache (granular_dating.base.cache) and the table cache built on it.

Truth: a fresh build of the same table in memory (``table.build``, never cached), compared
bit for bit; file modes against the umask set by the test; the number of builds against the
log of each process.
"""

from __future__ import annotations

import logging
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from granular_dating.base import cache as C
from granular_dating.kinetics import table

ROOT = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------------- small tables
@pytest.fixture
def small(tmp_path, monkeypatch):
    """A small 'linear' table grid in an empty cache directory; the fresh build is the truth."""
    monkeypatch.setenv("GRANULAR_DATING_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(table, "N_T", 41)
    monkeypatch.setattr(table, "N_DELTA", 9)
    table.load.cache_clear()
    fresh = table.build("linear")
    yield fresh
    table.load.cache_clear()


def _load() -> table._Table:
    table.load.cache_clear()
    return table.load("linear")


def _same(got: table._Table, want: table._Table) -> None:
    np.testing.assert_array_equal(got.w, want.w)
    np.testing.assert_array_equal(got.r, want.r)
    assert (got.x0, got.hx) == (want.x0, want.hx)
    np.testing.assert_array_equal(got.y, want.y)
    assert got.info.max_abs_a2_error == want.info.max_abs_a2_error
    # and what a user computes with it
    t = np.array([[0.0, 0.3, 7.0, 1e3, 1e8]])
    d = np.array([0.05])
    np.testing.assert_array_equal(table._evaluate(got, t, d)[1], table._evaluate(want, t, d)[1])


def _file(tmp_path: Path) -> Path:
    (f,) = (tmp_path / "cache").glob("table-linear-*.npz")
    return f


def test_round_trip_equals_a_fresh_build(small, tmp_path):
    first = _load()
    f = _file(tmp_path)
    assert first.info.path == str(f)
    _same(first, small)
    _same(_load(), small)  # read back from the file
    with np.load(f, allow_pickle=False) as z:
        assert "__sha256__" in z.files and '"base":"linear"' in str(z["__provenance__"])


def _truncate(f: Path) -> None:
    os.truncate(f, 1000)


def _random_bytes(f: Path) -> None:
    data = bytearray(f.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 64] = np.random.default_rng(1).integers(0, 256, 64, dtype=np.uint8).tobytes()
    f.write_bytes(bytes(data))


def _altered_values(f: Path) -> None:
    # valid file, other numbers: w scaled by 1.01 and saved again with every other entry
    with np.load(f, allow_pickle=False) as z:
        d = {k: z[k] for k in z.files}
    d["w"] = d["w"] * 1.01
    np.savez(f, **d)


def _without_checksum(f: Path) -> None:
    # a file of the old layout (no provenance, no checksum)
    with np.load(f, allow_pickle=False) as z:
        d = {k: z[k] for k in z.files if not k.startswith("__")}
    np.savez(f, **d)


def _wrong_shapes(f: Path) -> None:
    # internally consistent (checksum recomputed) but of another grid
    with np.load(f, allow_pickle=False) as z:
        prov = __import__("json").loads(str(z["__provenance__"]))
        d = {k: z[k] for k in z.files if not k.startswith("__")}
    d["w"] = d["w"][:, :-1]
    C.save_arrays(f, d, prov)


def _other_provenance(f: Path) -> None:
    # a valid cache file of another table under this file's name
    with np.load(f, allow_pickle=False) as z:
        d = {k: z[k] for k in z.files if not k.startswith("__")}
    C.save_arrays(f, d, {"kind": "table", "base": "sonine2"})


def _empty(f: Path) -> None:
    f.write_bytes(b"")


DAMAGE = {"truncated": _truncate, "random bytes in the middle": _random_bytes,
          "altered values": _altered_values, "no checksum": _without_checksum,
          "wrong shapes": _wrong_shapes, "other provenance": _other_provenance,
          "empty": _empty}


@pytest.mark.parametrize("case", list(DAMAGE))
def test_a_damaged_cache_file_is_rebuilt_with_the_same_numbers(small, tmp_path, caplog, case):
    _load()
    f = _file(tmp_path)
    DAMAGE[case](f)
    with caplog.at_level(logging.WARNING, logger="granular_dating.base.cache"):
        got = _load()
    _same(got, small)
    assert "rebuilding it" in caplog.text and str(f) in caplog.text
    records = [r for r in caplog.records if r.name == "granular_dating.base.cache"]
    assert len(records) == 1 and "\n" not in records[0].getMessage()
    # rebuilt in place (atomically: no temporaries), and good from now on
    assert sorted(p.name for p in (tmp_path / "cache").iterdir()) == [f.name, f.name + ".lock"]
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="granular_dating.base.cache"):
        _same(_load(), small)
    assert caplog.text == ""


def test_evolve_with_an_altered_cache_gives_the_models_numbers(small, tmp_path):
    # the reported failure: w scaled by 1.01 changed evolve(model="table") silently
    from granular_dating import evolve

    t = np.array([1.0, 30.0, 1e4])
    _load()
    want = evolve(t, 0.07, "table", base="linear").a2
    _altered_values(_file(tmp_path))
    table.load.cache_clear()
    np.testing.assert_array_equal(evolve(t, 0.07, "table", base="linear").a2, want)


def test_an_unreadable_cache_file_is_rebuilt(small, tmp_path, monkeypatch, caplog):
    # a file this user may not read (mode 0600 of another user): np.load raises EACCES
    _load()
    f = _file(tmp_path)
    real = np.load

    def denied(path, *args, **kwargs):
        if Path(path) == f:
            raise PermissionError(13, "Permission denied", str(path))
        return real(path, *args, **kwargs)

    monkeypatch.setattr(C.np, "load", denied)
    with caplog.at_level(logging.WARNING, logger="granular_dating.base.cache"):
        got = _load()
    _same(got, small)
    assert "Permission denied" in caplog.text and "rebuilding it" in caplog.text


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads files of any mode")
def test_a_file_of_mode_000_is_rebuilt(small, tmp_path):
    _load()
    f = _file(tmp_path)
    f.chmod(0)
    _same(_load(), small)
    assert f.stat().st_mode & 0o777 == C.file_mode()


def test_an_unwritable_cache_directory_keeps_the_table_in_memory(small, tmp_path, monkeypatch,
                                                                 caplog):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setenv("GRANULAR_DATING_CACHE", str(blocker / "cache"))  # under a regular file
    with caplog.at_level(logging.WARNING, logger="granular_dating.base.cache"):
        got = _load()
    _same(got, small)
    assert got.info.path == "" and "kept in memory" in caplog.text


@pytest.mark.parametrize("umask", [0o002, 0o022, 0o077])
def test_files_get_the_permissions_of_the_umask(tmp_path, umask):
    old = os.umask(umask)
    try:
        assert C.file_mode() == 0o666 & ~umask
        f = tmp_path / "x.npz"
        C.save_arrays(f, {"a": np.arange(3.0)}, {"k": 1})
        assert stat.S_IMODE(f.stat().st_mode) == 0o666 & ~umask
        np.testing.assert_array_equal(C.read_arrays(f, {"k": 1})["a"], np.arange(3.0))
    finally:
        os.umask(old)


def test_the_checksum_covers_names_dtypes_shapes_and_bytes():
    a = np.arange(6.0)
    base = C.digest({"a": a})
    assert C.digest({"a": a.copy()}) == base
    last_bit = a.copy()
    last_bit[-1] = np.nextafter(last_bit[-1], np.inf)
    for other in ({"b": a}, {"a": a.astype(np.float32)}, {"a": a.reshape(2, 3)},
                  {"a": last_bit}):
        assert C.digest(other) != base


def test_a_failed_write_leaves_nothing_behind(tmp_path):
    def broken(fh):
        fh.write(b"half")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        C.atomic_write(tmp_path / "x.npz", broken)
    assert list(tmp_path.iterdir()) == []


CHILD = r'''
import logging, sys
logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
from granular_dating.kinetics import table
table.N_T, table.N_DELTA = 41, 9
t = table.load("linear")
sys.stdout.write(__import__("hashlib").sha256(t.w.tobytes() + t.r.tobytes()).hexdigest())
'''


def test_concurrent_builders_in_an_empty_cache_build_once(tmp_path):
    env = dict(os.environ, GRANULAR_DATING_CACHE=str(tmp_path / "cache"), PYTHONPATH=str(ROOT))
    procs = [subprocess.Popen([sys.executable, "-c", CHILD], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(4)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e[-1500:] for _, e in outs]
    digests = {o for o, _ in outs}
    assert len(digests) == 1  # every process has the same table ...
    builds = sum("building the linear table" in e for _, e in outs)
    assert builds == 1, [e for _, e in outs]  # ... built once, the others waited and read it
    assert not any("WARNING" in e or "rebuilding" in e for _, e in outs)
    names = sorted(p.name for p in (tmp_path / "cache").iterdir())
    assert len(names) == 2 and names[0].endswith(".npz") and names[1].endswith(".lock")
