"""The on-disk cache of the package: verified array files, atomic writes, shared directories.

Everything the package caches on disk (the tables of :mod:`granular_dating.kinetics.table`)
goes through :func:`cached_arrays`: a set of named float/int arrays, identified by a
*provenance* dict (what was computed, from which model, options, grid and package/format
version), stored as one ``.npz`` file whose name carries a hash of the provenance.

* **Verified reads.**  Each file holds, besides its arrays, the provenance as JSON and the
  SHA-256 of the arrays (names, dtypes, shapes and bytes, :func:`digest`).  A file that
  does not open, whose provenance is not the one asked for, whose checksum does not match or
  whose arrays have other shapes than expected is treated as missing: a warning is logged and
  the arrays are built again and written over it.  Nothing is read with pickle.
* **Atomic writes** (:func:`atomic_write`, :func:`atomic_write_path`; every file the package
  writes goes through them: cache files, checkpoints, results, figures): a temporary file in
  the same directory, flushed to the disk (``fsync``), then moved into place with
  ``os.replace``; a reader sees the old file or the new one, never half of one, and a crash
  leaves at most a stray ``.<name>.*.tmp``.
* **Non-finite floats in JSON** (:func:`json_float`): ``null``, or ``"inf"``/``"-inf"``.
* **Shared directories.**  Files get the permissions the process's umask gives a new file
  (``0o666 & ~umask``, e.g. ``0o664`` under umask 002), so a group can share one cache
  directory.  Builders of the same file take an advisory lock (``flock`` of
  ``<file>.lock``) so that one builds and the others wait for its result and read it; where
  locks are not available (some network file systems) each builds its own copy, which is
  safe because the writes are atomic.

The directory is ``$GRANULAR_DATING_CACHE``, else ``$XDG_CACHE_HOME/granular_dating``, else
``~/.cache/granular_dating``; an unwritable cache only costs the rebuild (the arrays are kept
in memory).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import logging
import math
import os
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

log = logging.getLogger(__name__)

#: Version of the cache-file layout (part of every key).
CACHE_FORMAT: int = 2

#: Entries of a cache file besides the arrays.
_PROVENANCE: str = "__provenance__"
_CHECKSUM: str = "__sha256__"

#: How long a builder waits for another process building the same file (s) before building
#: its own copy.
LOCK_WAIT_S: float = 900.0


def cache_dir() -> Path:
    """Directory of the package's cache (see the module notes)."""
    env = os.environ.get("GRANULAR_DATING_CACHE")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "granular_dating"


def _canonical(provenance: Mapping[str, Any]) -> str:
    return json.dumps(provenance, sort_keys=True, separators=(",", ":"), default=str)


def cache_key(provenance: Mapping[str, Any]) -> str:
    """16 hex digits of the SHA-256 of the provenance (with :data:`CACHE_FORMAT`)."""
    text = f"{CACHE_FORMAT}|{_canonical(provenance)}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def cache_path(prefix: str, provenance: Mapping[str, Any]) -> Path:
    """``cache_dir() / f"{prefix}-{cache_key(provenance)}.npz"``."""
    return cache_dir() / f"{prefix}-{cache_key(provenance)}.npz"


def digest(arrays: Mapping[str, np.ndarray]) -> str:
    """SHA-256 (hex) of named arrays: each name, dtype, shape and C-order bytes, by name."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def file_mode() -> int:
    """Permission bits of a new file under this process's umask (``0o666 & ~umask``)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # no other portable way to read it
    os.umask(mask)
    return 0o666 & ~mask


def json_float(x: float, *, infinities: bool = False) -> float | str | None:
    """A float for JSON, which has no NaN and no infinity (the package's one way to write one).

    Parameters
    ----------
    x : float
        The number.
    infinities : bool
        Write an infinity as the string ``"inf"`` or ``"-inf"`` (``float()`` reads it back)
        instead of ``None``.

    Returns
    -------
    float, str or None
        ``float(x)`` when finite; ``None`` (JSON ``null``) for NaN, and for an infinity unless
        ``infinities``.
    """
    x = float(x)
    if math.isfinite(x):
        return x
    if infinities and not math.isnan(x):
        return "inf" if x > 0 else "-inf"
    return None


def atomic_write_path(path: str | os.PathLike[str], write: Callable[[str], None]) -> None:
    """Write a file atomically through its name: ``write(tmp)`` writes the temporary file
    ``tmp`` next to ``path`` (for writers that want a path, such as HDF5), then fsync,
    permissions from the umask (:func:`file_mode`), ``os.replace`` and fsync of the directory.

    Raises
    ------
    OSError
        The directory cannot be created or written (nothing is left behind).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.chmod(tmp, file_mode())  # mkstemp creates 0600
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    with contextlib.suppress(OSError):  # make the rename itself durable
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


def atomic_write(path: str | os.PathLike[str], write: Callable[[IO[bytes]], None]) -> None:
    """Write a file atomically: ``write(fh)`` into a temporary binary file next to ``path``,
    then as :func:`atomic_write_path` (fsync, permissions from the umask, ``os.replace``).

    Raises
    ------
    OSError
        The directory cannot be created or written (nothing is left behind).
    """

    def through_handle(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            write(fh)

    atomic_write_path(path, through_handle)


def save_arrays(path: str | os.PathLike[str], arrays: Mapping[str, np.ndarray],
                provenance: Mapping[str, Any]) -> None:
    """Write ``arrays`` with their provenance and checksum to ``path`` (atomically)."""
    bad = [k for k in arrays if k.startswith("__")]
    if bad:
        raise ValueError(f"array names may not start with '__': {bad}")
    payload = {k: np.asarray(v) for k, v in arrays.items()}
    payload[_PROVENANCE] = np.array(_canonical(provenance))
    payload[_CHECKSUM] = np.array(digest(arrays))
    atomic_write(path, lambda fh: np.savez(fh, **payload))


def read_arrays(path: str | os.PathLike[str], provenance: Mapping[str, Any],
                shapes: Mapping[str, tuple[int | None, ...]] | None = None
                ) -> dict[str, np.ndarray]:
    """The arrays of a cache file, verified.

    Parameters
    ----------
    path : path-like
        The ``.npz`` file.
    provenance : mapping
        What the file must hold (compared with the stored provenance).
    shapes : mapping, optional
        Expected shape of each array (the arrays must be exactly these; ``None`` in a shape
        stands for any length of that axis).

    Returns
    -------
    dict of ndarray

    Raises
    ------
    ValueError
        The file does not open, or its provenance, checksum or shapes are wrong (one line
        saying which).
    """
    try:
        with np.load(path, allow_pickle=False) as z:
            stored = {k: z[k] for k in z.files}
    except Exception as exc:  # zipfile, zlib, OSError, ValueError ...: all mean "unreadable"
        raise ValueError(f"does not open ({type(exc).__name__}: {exc})") from None
    try:
        prov = str(stored.pop(_PROVENANCE))
        check = str(stored.pop(_CHECKSUM))
    except KeyError:
        raise ValueError("has no provenance or checksum (not written by this version)") from None
    if prov != _canonical(provenance):
        raise ValueError(f"holds other data (provenance {prov[:200]})")
    if digest(stored) != check:
        raise ValueError("fails its checksum (the arrays were altered or damaged)")
    if shapes is not None:
        want = {k: tuple(v) for k, v in shapes.items()}
        got = {k: tuple(v.shape) for k, v in stored.items()}
        if set(got) != set(want) or any(
                len(got[k]) != len(w) or any(b is not None and a != b
                                             for a, b in zip(got[k], w, strict=True))
                for k, w in want.items()):
            raise ValueError(f"has arrays of the wrong shapes ({got}, expected {want})")
    return stored


@contextlib.contextmanager
def build_lock(path: Path, wait: float = LOCK_WAIT_S) -> Iterator[bool]:
    """Hold ``flock`` on ``<path>.lock`` while building ``path``; yields whether it is held.

    Waits up to ``wait`` seconds for another builder; without locks (unwritable directory,
    a file system without ``flock``) or after the wait it yields ``False`` and the caller
    builds anyway (safe: writes are atomic).
    """
    lock = path.with_name(path.name + ".lock")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(lock, os.O_RDONLY | os.O_CREAT, 0o666)
    except OSError:
        yield False
        return
    held = False
    try:
        deadline = time.monotonic() + wait
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                held = True
                break
            except OSError as err:
                if err.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    break  # ENOLCK & co: no locks here
                if time.monotonic() > deadline:
                    log.warning("%s: still locked by another builder after %.0f s; building "
                                "a copy", path, wait)
                    break
                time.sleep(0.1)
        yield held
    finally:
        os.close(fd)  # releases the lock


def cached_arrays(prefix: str, provenance: Mapping[str, Any],
                  build: Callable[[], Mapping[str, np.ndarray]], *,
                  shapes: Mapping[str, tuple[int | None, ...]] | None = None,
                  what: str = "") -> tuple[dict[str, np.ndarray], Path | None]:
    """Arrays from the cache, or built (and cached) when missing, unreadable or wrong.

    Parameters
    ----------
    prefix : str
        Start of the file name (e.g. ``"table-sonine2"``).
    provenance : mapping
        JSON-serialisable description of what ``build`` computes: base model, options,
        grid, versions.  Its hash is in the file name and it is checked on every read.
    build : callable
        ``build() -> {name: array}`` (called at most once).
    shapes : mapping, optional
        Expected shapes of the arrays (checked on read, as the checksum).
    what : str
        Name for log messages (default: the prefix).

    Returns
    -------
    (dict of ndarray, Path or None)
        The arrays and the file they are cached in (``None``: could not be written; a
        warning was logged).
    """
    path = cache_path(prefix, provenance)
    what = what or prefix

    def stat() -> tuple[int, int, int] | None:
        try:
            st = path.stat()
        except OSError:
            return None
        return st.st_ino, st.st_size, st.st_mtime_ns

    def read() -> dict[str, np.ndarray] | None:
        try:
            return read_arrays(path, provenance, shapes)
        except ValueError as exc:
            log.warning("cache file %s %s; rebuilding it", path, exc)
            return None

    seen = stat()
    arrays = read() if seen is not None else None
    if arrays is not None:
        return arrays, path
    with build_lock(path):
        now = stat()  # written by another builder while this one waited?
        if now is not None and now != seen:
            arrays = read()
            if arrays is not None:
                return arrays, path
        log.info("building %s (cached in %s)", what, path)
        arrays = {k: np.asarray(v) for k, v in build().items()}
        try:
            save_arrays(path, arrays, provenance)
        except OSError as exc:
            log.warning("could not cache %s in %s (%s); it is kept in memory", what, path, exc)
            return arrays, None
    return arrays, path


__all__ = ["cache_dir", "cache_key", "cache_path", "cached_arrays", "read_arrays",
           "save_arrays", "atomic_write", "digest", "file_mode", "build_lock", "CACHE_FORMAT"]
