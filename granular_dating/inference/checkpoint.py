"""The HDF5 checkpoint of a fit: block-buffered, verified chain storage with one writer.

:class:`Checkpoint` is the file (the multi-start result on the root group and one chain group
per mode); :meth:`Checkpoint.backend` is the emcee backend of one mode
(:class:`BlockBackend`, the interface of ``emcee.backends.HDFBackend`` plus :meth:`flush`).

* **Blocks.**  Steps are kept in memory and written as one block every
  :data:`FLUSH_INTERVAL_S` seconds (sooner if :data:`MAX_BUFFER_BYTES` of steps wait), when
  the sampling of a mode ends, on Ctrl-C (SIGINT) and on SIGTERM
  (:meth:`Checkpoint.writing`), so a checkpoint costs a few milliseconds a second instead
  of ~3.6 ms a step.  A kill (SIGKILL, power loss) loses at most the steps of the last
  second, never the file.
* **Commit records.**  A block is written in this order: the walkers and log-probabilities
  of its steps (after the stored ones), flushed and ``fsync``-ed; then a *commit record*
  (dataset ``gd_commit``, two slots used in turn: step counter, block number, acceptance
  counts, the sampler's random state, the SHA-256 of the whole stored chain, and the SHA-256
  of the record itself), flushed and ``fsync``-ed; then emcee's own attributes (``iteration``,
  ``accepted``, ``random_state_*``) for readers such as ``emcee.backends.HDFBackend``.  The
  newest intact record is the truth: a kill before it leaves the previous block's record
  (the partial block is ignored and overwritten), a kill inside it leaves a record that fails
  its checksum (the other slot is used), a kill after it leaves stale emcee attributes, which
  are rewritten from the record when the file is reopened for writing.
* **Verified resume.**  Reopening checks the layout, the shapes, the step counter against
  the stored chain and the chain's checksum against the record, and the metadata (format,
  fingerprint, seed, modes) against their own checksum.  Anything wrong is one line,
  :class:`CheckpointError` (an ``InputError``), naming the file and offering ``--force``:
  never a traceback, never a silent restart.
* **One writer.**  A writer holds an exclusive ``flock`` of ``<checkpoint>.lock`` (released,
  and the file removed, when it closes; released when its process dies, which leaves a
  stale file that the next writer takes over); a second writer of the same checkpoint, in this or
  another process, is refused.  Readers take no lock: h5py is opened with
  ``locking=False`` so that ``h5ls``, a monitoring script or ``granular-dating plot`` may
  hold the file open while the fit writes.

Disk space: :func:`required_bytes` estimates what a fit will write (chains at full
``max_steps`` plus the results) and :meth:`Checkpoint.ensure_space` refuses to start, with one
line naming the directory and the bytes needed and free, when the disk cannot hold it (HDF5
fails with unhelpful messages, and can crash, when the disk fills up mid-write).  HDF5
``OSError`` s are re-raised as one line naming the file (:func:`clear_os_error`).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import logging
import os
import re
import signal
import struct
import threading
import time
import weakref
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from emcee import State, autocorr
from emcee import __version__ as emcee_version

from ..base.cache import atomic_write_path
from ..base.diskio import (  # re-exported: checkpoint.clear_os_error, checkpoint.ensure_free
    HDF5_OVERHEAD_BYTES,
    RESULTS_FIXED_BYTES,
    clear_os_error,
    ensure_free,
)
from ..base.validation import InputError
from .modes import Mode

log = logging.getLogger(__name__)

#: Version of the checkpoint layout (root attribute ``granular_dating_format``).
CHECKPOINT_FORMAT: int = 2

#: Longest time steps stay in memory before they are written (s).
FLUSH_INTERVAL_S: float = 1.0

#: Most bytes of steps kept in memory before a block is written regardless of the time.
MAX_BUFFER_BYTES: int = 64 << 20

#: Name of the commit-record dataset in each mode group.
_COMMIT: str = "gd_commit"

#: Magic of a commit record.
_MAGIC: bytes = b"GDC2"

#: File growth per stored step besides the walkers themselves (bytes): the chain grows in
#: blocks, and each block rewrites the random state and the commit record (~8 KB, not
#: reused by HDF5), so a block of >= 8 steps costs at most ~1 KB a step.
STEP_OVERHEAD_BYTES: int = 1024


class CheckpointError(InputError):
    """A checkpoint that cannot be resumed (damaged, inconsistent) or is being written."""


def _refuse(path: Path, reason: str) -> CheckpointError:
    return CheckpointError(f"checkpoint {path} cannot be resumed: {reason}; start over with "
                           "--force (or delete the file)")


def _clock() -> float:
    """Seconds of a monotonic clock (a function, so that tests can drive the blocks)."""
    return time.monotonic()


def _stage(name: str) -> None:
    """Called after each stage of a block write (``"chain"``, ``"commit"``, ``"attrs"``):
    a no-op; the fault tests replace it to kill the process at an exact point."""


def required_bytes(nwalkers: int, max_steps: int, ndim: int, n_modes: int, *,
                   max_draws: int = 0, n_epochs: int = 0, steps_done: int = 0) -> int:
    """Bytes a fit will still write: the chains to ``max_steps`` and the saved results.

    Chains: ``n_modes * (max_steps - steps_done) * (1.1 * nwalkers * (ndim + 1) * 8 +
    STEP_OVERHEAD_BYTES)`` (walkers and log-probabilities, float64, 10 % for chunk padding,
    and the per-step growth of the file, :data:`STEP_OVERHEAD_BYTES`) plus
    :data:`HDF5_OVERHEAD_BYTES` per mode and for the root.  Results
    (``posterior.nc`` and figures): ``max_draws * 32 * 8`` (posterior, derived quantities,
    log-likelihoods) plus ``min(max_draws, 4000) * n_epochs * 2 * 8`` (posterior predictive)
    plus :data:`RESULTS_FIXED_BYTES`.

    Parameters
    ----------
    nwalkers, max_steps, ndim, n_modes : int
        Ensemble size, step cap, sampled dimensions, sampled modes.
    max_draws : int
        Stored posterior draws (0: do not count the results).
    n_epochs : int
        Observed epochs.
    steps_done : int
        Steps already in the checkpoint (resume).

    Returns
    -------
    int
        Bytes.
    """
    remaining = max(int(max_steps) - int(steps_done), 0)
    need = (int(n_modes) * remaining * (step_bytes(nwalkers, ndim) + STEP_OVERHEAD_BYTES)
            + (int(n_modes) + 1) * HDF5_OVERHEAD_BYTES)
    if max_draws:
        need += (int(max_draws) * 32 * 8 + min(int(max_draws), 4000) * int(n_epochs) * 16
                 + RESULTS_FIXED_BYTES)
    return need


def step_bytes(nwalkers: int, ndim: int) -> int:
    """Bytes of one stored step of ``nwalkers`` walkers in ``ndim`` dimensions (walkers and
    log-probabilities, float64, plus 10 % for chunk padding)."""
    return int(1.1 * int(nwalkers) * (int(ndim) + 1) * 8)


def _h5(path: Path, mode: str) -> Any:
    """``h5py.File(path, mode)`` without HDF5 file locking (see the module notes)."""
    return h5py.File(path, mode, locking=False)


def _fsync(f: Any) -> None:
    """Flush an open h5py file to the disk (HDF5's caches, then the OS's)."""
    f.flush()
    try:
        os.fsync(f.id.get_vfd_handle())
    except (OSError, ValueError, TypeError):  # not a POSIX file driver
        pass


# --------------------------------------------------------------------------------------
# The writer lock
# --------------------------------------------------------------------------------------


class WriterLock:
    """Exclusive ``flock`` of ``<checkpoint>.lock``: at most one writer per checkpoint.

    Parameters
    ----------
    path : path-like
        The checkpoint (the lock is the file next to it with ``.lock`` appended).
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.lock_path = self.path.with_name(self.path.name + ".lock")
        self._fd: int | None = None
        self._finalizer: Any = None

    @property
    def held(self) -> bool:
        """Whether this object holds the lock."""
        return self._fd is not None

    def acquire(self) -> None:
        """Take the lock, or raise :class:`CheckpointError` naming the other writer.

        A lock file left by a writer that died holds no ``flock`` (it died with the
        process) and is taken over.  A releasing writer removes its lock file while it
        still holds it (:meth:`release`); a lock taken on a file that was removed meanwhile
        would exclude nobody, so it is dropped and taken again on the file now there."""
        for _ in range(8):
            self._acquire_once()
            if self._fd is None or self._is_current():
                return
            self.release_descriptor()

    def _is_current(self) -> bool:
        """Whether the lock file at ``lock_path`` is the one this object holds."""
        try:
            return os.fstat(self._fd).st_ino == os.stat(self.lock_path).st_ino  # type: ignore[arg-type]
        except OSError:
            return False

    def _acquire_once(self) -> None:
        if self._fd is not None:
            return
        try:
            self.lock_path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as err:
            raise clear_os_error(err, self.lock_path, "locking the checkpoint") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            try:
                other = os.pread(fd, 64, 0).decode("ascii", "replace").strip()
            except OSError:
                other = ""
            os.close(fd)
            if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                who = f" (process {other})" if other else ""
                raise CheckpointError(f"checkpoint {self.path} is being written by another "
                                      f"fit{who}; wait for it to finish or use another "
                                      "--out") from None
            log.warning("cannot lock %s (%s); not protected against a second writer",
                        self.lock_path, err)
            return
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd = fd
        self._finalizer = weakref.finalize(self, os.close, fd)

    def release(self) -> None:
        """Release the lock and remove its file (idempotent): the file is removed while the
        lock is still held, so no other writer holds a lock on it (:meth:`acquire`)."""
        if self._fd is not None and self._is_current():
            with contextlib.suppress(OSError):
                os.unlink(self.lock_path)
        self.release_descriptor()

    def release_descriptor(self) -> None:
        """Release the lock, leaving its file."""
        if self._finalizer is not None:
            self._finalizer()  # closes the descriptor, which releases the flock
        self._fd = None
        self._finalizer = None


# --------------------------------------------------------------------------------------
# Commit records
# --------------------------------------------------------------------------------------


def _record_size(nwalkers: int) -> int:
    return 4 + 8 + 8 + 8 * nwalkers + 4 * 624 + 8 + 8 + 8 + 32 + 32


def _pack(iteration: int, seq: int, accepted: np.ndarray, rng: Any, chain_sha: bytes
          ) -> np.ndarray:
    """A commit record as bytes (``uint8`` array), ending in its own SHA-256."""
    name, keys, pos, has_gauss, cached = rng
    if str(name) != "MT19937":
        raise ValueError(f"unsupported random state {name!r}")
    body = b"".join([
        _MAGIC, struct.pack("<qq", int(iteration), int(seq)),
        np.ascontiguousarray(accepted, dtype="<f8").tobytes(),
        np.ascontiguousarray(keys, dtype="<u4").tobytes(),
        struct.pack("<qqd", int(pos), int(has_gauss), float(cached)), chain_sha])
    return np.frombuffer(body + hashlib.sha256(body).digest(), dtype=np.uint8)


def _unpack(row: np.ndarray, nwalkers: int) -> dict[str, Any] | None:
    """The fields of a commit record, or ``None`` if it is not an intact record."""
    raw = np.asarray(row, dtype=np.uint8).tobytes()
    if len(raw) != _record_size(nwalkers) or raw[:4] != _MAGIC:
        return None
    body, check = raw[:-32], raw[-32:]
    if hashlib.sha256(body).digest() != check:
        return None
    iteration, seq = struct.unpack_from("<qq", body, 4)
    o = 20
    accepted = np.frombuffer(body, "<f8", nwalkers, o).astype(float)
    o += 8 * nwalkers
    keys = np.frombuffer(body, "<u4", 624, o).astype(np.uint32)
    o += 4 * 624
    pos, has_gauss, cached = struct.unpack_from("<qqd", body, o)
    o += 24
    rng = ("MT19937", keys, pos, has_gauss, cached) if iteration > 0 else None
    return {"iteration": iteration, "seq": seq, "accepted": accepted, "random_state": rng,
            "chain_sha": body[o:o + 32]}


#: The random state of the record of an empty chain (no step, no state).
_NO_RNG: tuple = ("MT19937", np.zeros(624, np.uint32), 0, 0, 0.0)


def _steps_bytes(chain: np.ndarray, log_prob: np.ndarray) -> bytes:
    """The bytes of steps as hashed: per step its walkers then their log-probabilities."""
    n = chain.shape[0]
    return np.concatenate([np.asarray(chain, dtype="<f8").reshape(n, -1),
                           np.asarray(log_prob, dtype="<f8").reshape(n, -1)], axis=1).tobytes()


def _meta_sha(fmt: Any, fingerprint: str, seed: Any, modes: str) -> str:
    return hashlib.sha256(f"{fmt}|{fingerprint}|{seed}|{modes}".encode()).hexdigest()


# --------------------------------------------------------------------------------------
# The checkpoint file
# --------------------------------------------------------------------------------------


class Checkpoint:
    """The HDF5 checkpoint of a fit: the multi-start result and one chain group per mode.

    Layout: attributes ``granular_dating_format``, ``granular_dating_fingerprint``, ``seed``,
    ``modes`` (JSON) and ``granular_dating_meta_sha256`` on the root group ``/``; the groups
    ``mode_0``, ``mode_1``, ... in the layout of ``emcee.backends.HDFBackend`` (``chain``,
    ``log_prob``, ``accepted``, attributes ``iteration`` and ``random_state_*``, readable by
    emcee) plus the commit records ``gd_commit`` (module notes).  Nothing else is stored, so a
    copy of the file is a complete record of the run.

    A ``Checkpoint`` that writes (:meth:`write_meta`, :meth:`backend`) holds the writer lock
    (:class:`WriterLock`) until :meth:`close`, an exception out of :meth:`writing`, or until
    it is garbage-collected.

    Parameters
    ----------
    path : path-like
        The ``.h5`` file.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self._lock = WriterLock(self.path)

    def exists(self) -> bool:
        """Whether the file exists (a resume must then read it or refuse it)."""
        return self.path.is_file()

    def lock(self) -> None:
        """Become this checkpoint's writer (:class:`CheckpointError` if another one is)."""
        self._lock.acquire()

    def close(self) -> None:
        """Release the writer lock."""
        self._lock.release()

    def read_meta(self) -> dict[str, Any]:
        """The stored fingerprint, seed and modes
        (:class:`granular_dating.inference.modes.Mode`), verified (:class:`CheckpointError` if
        they cannot be trusted)."""
        try:
            with _h5(self.path, "r") as f:
                a = dict(f.attrs)
        except Exception as exc:  # h5py on a damaged file: OSError, KeyError, RuntimeError..
            raise _refuse(self.path, f"it does not open ({_first_line(exc)})") from None
        fmt = a.get("granular_dating_format")
        if fmt is None or "granular_dating_fingerprint" not in a:
            raise _refuse(self.path, "it is not a granular_dating checkpoint (no metadata)")
        if _as_int(fmt) != CHECKPOINT_FORMAT:
            raise _refuse(self.path, f"it was written in checkpoint format {fmt}, this version "
                          f"reads format {CHECKPOINT_FORMAT}")
        try:
            fingerprint = str(a["granular_dating_fingerprint"])
            seed_raw, modes_raw = a["seed"], str(a["modes"])
            check = str(a["granular_dating_meta_sha256"])
        except KeyError as exc:
            raise _refuse(self.path, f"its metadata lack {exc}") from None
        if not re.fullmatch(r"[0-9a-f]{64}", fingerprint):
            raise _refuse(self.path, f"its fingerprint {fingerprint[:80]!r} does not parse")
        if _meta_sha(fmt, fingerprint, seed_raw, modes_raw) != check:
            raise _refuse(self.path, "its metadata fail their checksum (altered or damaged)")
        try:
            seed = _as_int(seed_raw)
            modes = [Mode.from_json(m) for m in json.loads(modes_raw)]
        except (TypeError, ValueError, KeyError) as exc:
            raise _refuse(self.path, f"its modes do not parse ({_first_line(exc)})") from None
        return {"fingerprint": fingerprint, "seed": seed, "modes": modes}

    def write_meta(self, fingerprint: str, seed: int, modes: list[Any]) -> None:
        """Start a new checkpoint file (replacing any old one atomically); takes the lock."""
        self.lock()
        modes_json = json.dumps([m.to_json() for m in modes])

        def write(tmp: str) -> None:
            with _h5(tmp, "w") as f:
                f.attrs["granular_dating_format"] = CHECKPOINT_FORMAT
                f.attrs["granular_dating_fingerprint"] = fingerprint
                f.attrs["seed"] = int(seed)
                f.attrs["modes"] = modes_json
                f.attrs["granular_dating_meta_sha256"] = _meta_sha(
                    CHECKPOINT_FORMAT, fingerprint, int(seed), modes_json)

        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            ensure_free(self.path.parent, 65536, f"the checkpoint {self.path}")
            atomic_write_path(self.path, write)
        except OSError as err:
            raise clear_os_error(err, self.path, "writing the checkpoint") from None

    def steps_done(self, k: int) -> int:
        """Steps stored for mode ``k`` (0 if none or unreadable; not verified)."""
        try:
            with _h5(self.path, "r") as f:
                g = f.get(f"mode_{k}")
                if g is None or _COMMIT not in g:
                    return 0
                nw = int(g.attrs["nwalkers"])
                recs = [_unpack(r, nw) for r in g[_COMMIT][...]]
                return max((r["iteration"] for r in recs if r is not None), default=0)
        except (OSError, KeyError, ValueError, TypeError):
            return 0

    def ensure_space(self, *, nwalkers: int, max_steps: int, ndim: int,
                     modes: Sequence[int] = (0,), max_draws: int = 0,
                     n_epochs: int = 0) -> int:
        """Refuse to start when the disk cannot hold the rest of the fit.

        The bytes still to be written (:func:`required_bytes`, the chains of ``modes`` from
        their stored steps to ``max_steps`` plus the results) are compared with the free
        bytes of the file system of the checkpoint's directory (or its first existing
        parent).

        Returns
        -------
        int
            The bytes needed.

        Raises
        ------
        OSError
            ``ENOSPC``, one line naming the directory, the bytes needed and free.
        """
        done = min((self.steps_done(k) for k in modes), default=0)
        need = required_bytes(nwalkers, max_steps, ndim, max(len(modes), 1),
                              max_draws=max_draws, n_epochs=n_epochs, steps_done=done)
        ensure_free(self.path.parent, need, "this fit (checkpoint and results)")
        return need

    def backend(self, k: int) -> BlockBackend:
        """The backend of mode ``k``, verified (:class:`CheckpointError` if it cannot be
        resumed); takes the writer lock."""
        self.lock()
        try:
            return BlockBackend(self.path, name=f"mode_{k}", lock=self._lock)
        except BaseException:
            self.close()
            raise

    @contextlib.contextmanager
    def writing(self, backend: BlockBackend) -> Iterator[BlockBackend]:
        """Run the sampler on ``backend``: SIGTERM becomes :class:`Terminated` (a
        ``KeyboardInterrupt``) meanwhile, and the buffered steps are written on the way out,
        whatever the way; an exception also releases the writer lock."""
        with _terminate_as_interrupt():
            try:
                yield backend
            except BaseException:
                try:
                    backend.flush()
                except Exception as exc:  # keep the original error
                    log.warning("could not write the last steps to %s (%s)", self.path, exc)
                finally:
                    self.close()
                raise
            backend.flush()


class Terminated(KeyboardInterrupt):
    """SIGTERM received while a checkpoint was being written (handled as Ctrl-C)."""


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` in the main thread (if nobody else handles it)."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGTERM) not in (signal.SIG_DFL, None):
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise Terminated(f"signal {signum}")

    signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM wait until a block is written (main thread only): their handlers
    are replaced by one that notes them, and the noted signals go to the original handlers
    afterwards.  (Blocking them with ``pthread_sigmask`` would not do: the kernel delivers a
    process-directed signal to any thread that does not block it.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    old = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        old[sig] = signal.getsignal(sig)
        signal.signal(sig, lambda signum, frame: pending.append(signum))
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        for sig in pending:
            handler = old[sig]
            if callable(handler):
                handler(sig, None)
            elif handler in (signal.SIG_DFL, None):
                signal.raise_signal(sig)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _as_int(v: Any) -> int:
    """An integer attribute (refuses floats with a fraction, strings, arrays)."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
        raise ValueError(f"not an integer: {v!r}")
    return int(v)


# --------------------------------------------------------------------------------------
# The backend
# --------------------------------------------------------------------------------------


class BlockBackend:
    """An emcee backend that buffers steps and writes them to HDF5 in verified blocks.

    The interface of ``emcee.backends.HDFBackend`` (``reset``, ``grow``, ``save_step``,
    ``get_chain``, ``get_log_prob``, ``get_last_sample``, ``iteration``, ``accepted``,
    ``random_state``, ``shape``, ``initialized``...) plus :meth:`flush` (write the buffered
    steps now) and :meth:`close`.  Steps are written when :data:`FLUSH_INTERVAL_S` has
    passed since the last block, and by :meth:`flush`; the file layout and write order are
    in the module notes.  Blobs are not supported.

    Parameters
    ----------
    filename : path-like
        The HDF5 file (created if missing).
    name : str
        The group of this chain.
    read_only : bool
        Refuse writes (and take no lock).
    lock : WriterLock, optional
        A lock already held by the caller (:class:`Checkpoint`); otherwise a writer takes
        its own on its first write.
    flush_interval : float, optional
        Longest time buffered steps wait (s; default :data:`FLUSH_INTERVAL_S`).

    Raises
    ------
    CheckpointError
        The stored chain is damaged or inconsistent.
    """

    def __init__(self, filename: str | os.PathLike[str], name: str = "mcmc", *,
                 read_only: bool = False, lock: WriterLock | None = None,
                 flush_interval: float | None = None) -> None:
        self.filename = str(filename)
        self.path = Path(filename)
        self.name = name
        self.read_only = read_only
        self.flush_interval = float(FLUSH_INTERVAL_S if flush_interval is None
                                    else flush_interval)
        self.dtype = np.float64
        self._lock = lock if lock is not None else WriterLock(self.path)
        self._initialized = False
        self._nw = self._ndim = 0
        self._stored = 0
        self._seq = 0
        self._accepted = np.zeros(0)
        self._rng: Any = None
        self._sha = hashlib.sha256()
        self._buf_chain: list[np.ndarray] = []
        self._buf_lp: list[np.ndarray] = []
        self._last_flush = _clock()
        self._open()

    # ---------------------------------------------------------------- reading the file
    def _open(self) -> None:
        """Read and verify the stored chain (a missing file or group is an empty backend)."""
        if not self.path.exists():
            return
        try:
            with _h5(self.path, "r") as f:
                if self.name not in f:
                    return
                g = f[self.name]
                state = self._verify(g)
        except CheckpointError:
            raise
        except Exception as exc:  # h5py on a damaged file: OSError, KeyError, RuntimeError..
            raise _refuse(self.path, f"it does not open ({_first_line(exc)})") from None
        if state is None:
            return
        self._initialized = True
        (self._nw, self._ndim, self._stored, self._seq, self._accepted, self._rng,
         self._sha, stale) = state
        if stale and not self.read_only:
            self._lock.acquire()
            self._write_attrs()
            log.info("checkpoint %s [%s]: completed the interrupted write of step %d",
                     self.path, self.name, self._stored)

    def _verify(self, g: Any) -> tuple | None:
        where = f"[{self.name}]"
        if _COMMIT not in g:
            # reset() creates the record last: a group without one and without steps is a
            # chain whose creation was interrupted, i.e. empty
            if g.attrs.get("iteration", 0) == 0:
                return None
            raise _refuse(self.path, f"{where} has no commit record")
        try:
            nw, ndim = _as_int(g.attrs["nwalkers"]), _as_int(g.attrs["ndim"])
            it_attr = _as_int(g.attrs["iteration"])
            chain, lp, acc = g["chain"], g["log_prob"], g["accepted"]
            ring = g[_COMMIT][...]
        except (KeyError, ValueError, TypeError) as exc:
            raise _refuse(self.path, f"{where} is incomplete ({_first_line(exc)})") from None
        if nw < 1 or ndim < 1 or chain.ndim != 3 or chain.shape[1:] != (nw, ndim) or \
                lp.shape[1:] != (nw,) or acc.shape != (nw,) or \
                ring.shape != (2, _record_size(nw)) or chain.dtype != np.float64:
            raise _refuse(self.path, f"{where} has arrays of the wrong shapes (chain "
                          f"{chain.shape}, log_prob {lp.shape}, accepted {acc.shape}, "
                          f"{nw} walkers, {ndim} dimensions)")
        recs = [r for r in (_unpack(row, nw) for row in ring) if r is not None]
        if not recs:
            raise _refuse(self.path, f"{where} has no intact commit record")
        rec = max(recs, key=lambda r: r["seq"])
        it = rec["iteration"]
        n_stored = min(chain.shape[0], lp.shape[0])
        if it_attr > n_stored or it > n_stored:
            raise _refuse(self.path, f"{where} its step counter ({max(it_attr, it)}) is beyond "
                          f"the stored chain ({n_stored} steps)")
        if it_attr > it:
            raise _refuse(self.path, f"{where} its step counter ({it_attr}) is beyond the "
                          f"committed steps ({it})")
        sha = hashlib.sha256()
        step = 4096
        for i in range(0, it, step):
            j = min(i + step, it)
            sha.update(_steps_bytes(chain[i:j], lp[i:j]))
        if sha.digest() != rec["chain_sha"]:
            raise _refuse(self.path, f"{where} its stored chain fails its checksum (altered or "
                          "damaged)")
        rng = rec["random_state"]
        stale = it_attr != it or not np.array_equal(acc[...], rec["accepted"]) or (
            rng is not None and not np.array_equal(g.attrs.get("random_state_1", ()), rng[1]))
        return (nw, ndim, it, rec["seq"], rec["accepted"], rec["random_state"], sha, stale)

    # ---------------------------------------------------------------- emcee's interface
    @property
    def initialized(self) -> bool:
        """Whether the chain exists (``reset`` was called or a stored chain was read)."""
        return self._initialized

    @property
    def shape(self) -> tuple[int, int]:
        """``(nwalkers, ndim)``."""
        return self._nw, self._ndim

    @property
    def iteration(self) -> int:
        """Steps in the chain (stored and buffered)."""
        return self._stored + len(self._buf_chain)

    @property
    def accepted(self) -> np.ndarray:
        """Accepted proposals per walker."""
        return self._accepted.copy()

    @property
    def random_state(self) -> Any:
        """The sampler's random state after the last step (``None`` before any)."""
        return self._rng

    def has_blobs(self) -> bool:
        """Always ``False`` (blobs are not supported)."""
        return False

    def reset(self, nwalkers: int, ndim: int) -> None:
        """Start an empty chain of ``nwalkers`` walkers in ``ndim`` dimensions."""
        self._writable()
        nwalkers, ndim = int(nwalkers), int(ndim)
        ensure_free(self.path.parent, HDF5_OVERHEAD_BYTES, f"a new chain in {self.path}")
        self._nw, self._ndim = nwalkers, ndim
        self._stored = self._seq = 0
        self._accepted = np.zeros(nwalkers)
        self._rng = None
        self._sha = hashlib.sha256()
        self._buf_chain, self._buf_lp = [], []
        try:
            with _signals_deferred(), _h5(self.path, "a") as f:
                if self.name in f:
                    del f[self.name]
                g = f.create_group(self.name)
                g.attrs["version"] = emcee_version
                g.attrs["nwalkers"] = nwalkers
                g.attrs["ndim"] = ndim
                g.attrs["has_blobs"] = False
                g.attrs["iteration"] = 0
                g.create_dataset("accepted", data=np.zeros(nwalkers))
                g.create_dataset("chain", (0, nwalkers, ndim), maxshape=(None, nwalkers, ndim),
                                 dtype=np.float64, chunks=(max(1, 16384 // (nwalkers * ndim)),
                                                           nwalkers, ndim))
                g.create_dataset("log_prob", (0, nwalkers), maxshape=(None, nwalkers),
                                 dtype=np.float64, chunks=(max(1, 8192 // nwalkers), nwalkers))
                ring = np.zeros((2, _record_size(nwalkers)), np.uint8)
                ring[0] = _pack(0, 0, self._accepted, _NO_RNG, self._sha.digest())
                g.create_dataset(_COMMIT, data=ring)
                _fsync(f)
        except OSError as err:
            raise clear_os_error(err, self.path, "writing the checkpoint") from None
        self._initialized = True
        self._last_flush = _clock()

    def grow(self, ngrow: int, blobs: Any) -> None:
        """Check the disk has room for ``ngrow`` more steps (the file grows per block)."""
        if blobs is not None:
            raise ValueError("this backend does not store blobs")
        need = (int(ngrow) * (step_bytes(self._nw, self._ndim) + STEP_OVERHEAD_BYTES)
                + HDF5_OVERHEAD_BYTES)
        ensure_free(self.path.parent, need, f"the next {ngrow} steps of {self.path}")

    def save_step(self, state: Any, accepted: np.ndarray) -> None:
        """Add one step (written with the next block)."""
        coords = np.array(state.coords, dtype=np.float64)
        lp = np.array(state.log_prob, dtype=np.float64)
        if coords.shape != (self._nw, self._ndim) or lp.shape != (self._nw,) or \
                np.shape(accepted) != (self._nw,):
            raise ValueError(f"invalid step: coordinates {coords.shape}, log probabilities "
                             f"{lp.shape}, accepted {np.shape(accepted)} for "
                             f"{(self._nw, self._ndim)}")
        if getattr(state, "blobs", None) is not None:
            raise ValueError("this backend does not store blobs")
        self._buf_chain.append(coords)
        self._buf_lp.append(lp)
        self._accepted = self._accepted + accepted
        self._rng = state.random_state
        if _clock() - self._last_flush >= self.flush_interval or \
                len(self._buf_chain) * (coords.nbytes + lp.nbytes) >= MAX_BUFFER_BYTES:
            self.flush()

    def get_value(self, name: str, flat: bool = False, thin: int = 1, discard: int = 0
                  ) -> np.ndarray | None:
        """Stored and buffered values of ``"chain"`` or ``"log_prob"`` (as emcee's)."""
        if name == "blobs":
            return None
        if name not in ("chain", "log_prob"):
            raise ValueError(f"unknown value {name!r}")
        if self.iteration <= 0:
            raise AttributeError("you must run the sampler with 'store == True' before "
                                 "accessing the results")
        idx = np.arange(discard + thin - 1, self.iteration, thin)
        in_file = idx[idx < self._stored]
        in_buf = idx[idx >= self._stored] - self._stored
        parts = []
        if in_file.size:
            try:
                with _h5(self.path, "r") as f:
                    parts.append(f[self.name][name][in_file[0]:in_file[-1] + 1:thin])
            except OSError as err:
                raise clear_os_error(err, self.path, "reading the checkpoint") from None
        if in_buf.size:
            buf = self._buf_chain if name == "chain" else self._buf_lp
            parts.append(np.stack([buf[i] for i in in_buf]))
        shape = (0, self._nw, self._ndim) if name == "chain" else (0, self._nw)
        v = np.concatenate(parts, axis=0) if len(parts) > 1 else \
            parts[0] if parts else np.empty(shape)
        if flat:
            s = list(v.shape[1:])
            s[0] = int(np.prod(v.shape[:2]))
            return v.reshape(s)
        return v

    def get_chain(self, **kwargs: Any) -> np.ndarray:
        """The chain ``(steps, nwalkers, ndim)`` (emcee's keywords ``flat``, ``thin``,
        ``discard``)."""
        return self.get_value("chain", **kwargs)

    def get_log_prob(self, **kwargs: Any) -> np.ndarray:
        """The log-probabilities ``(steps, nwalkers)``."""
        return self.get_value("log_prob", **kwargs)

    def get_blobs(self, **kwargs: Any) -> None:
        """``None`` (no blobs)."""
        return None

    def get_last_sample(self) -> Any:
        """The last step as an ``emcee.State`` with the random state after it."""
        if self.iteration <= 0:
            raise AttributeError("you must run the sampler with 'store == True' before "
                                 "accessing the results")
        it = self.iteration
        return State(self.get_chain(discard=it - 1)[0],
                     log_prob=self.get_log_prob(discard=it - 1)[0], blobs=None,
                     random_state=self.random_state)

    def get_autocorr_time(self, discard: int = 0, thin: int = 1, **kwargs: Any) -> np.ndarray:
        """emcee's integrated autocorrelation time of the chain."""
        return thin * autocorr.integrated_time(self.get_chain(discard=discard, thin=thin),
                                               **kwargs)

    # ---------------------------------------------------------------- writing blocks
    def _writable(self) -> None:
        if self.read_only:
            raise RuntimeError("The backend has been loaded in read-only mode. Set "
                               "`read_only = False` to make changes.")
        self._lock.acquire()

    def flush(self) -> None:
        """Write the buffered steps as one block (no-op if there are none)."""
        if not self._buf_chain:
            return
        self._writable()
        n0 = self._stored
        chain = np.stack(self._buf_chain)
        lp = np.stack(self._buf_lp)
        n1 = n0 + chain.shape[0]
        sha = self._sha.copy()
        sha.update(_steps_bytes(chain, lp))
        record = _pack(n1, self._seq + 1, self._accepted, self._rng, sha.digest())
        try:
            with _signals_deferred(), _h5(self.path, "a") as f:
                g = f[self.name]
                for key, block in (("chain", chain), ("log_prob", lp)):
                    g[key].resize(n1, axis=0)
                    g[key][n0:n1] = block
                _fsync(f)
                _stage("chain")
                g[_COMMIT][(self._seq + 1) % 2] = record
                _fsync(f)
                _stage("commit")
                self._stored, self._seq, self._sha = n1, self._seq + 1, sha
                self._buf_chain, self._buf_lp = [], []
                self._write_attrs(g)
                f.flush()
                _stage("attrs")
        except OSError as err:
            raise clear_os_error(err, self.path, "writing the checkpoint") from None
        self._last_flush = _clock()

    def _write_attrs(self, g: Any = None) -> None:
        """emcee's attributes from the committed state (for emcee's readers)."""
        if g is None:
            try:
                with _signals_deferred(), _h5(self.path, "a") as f:
                    self._write_attrs(f[self.name])
                    f.flush()
            except OSError as err:
                raise clear_os_error(err, self.path, "writing the checkpoint") from None
            return
        g["accepted"][:] = self._accepted
        if self._rng is not None:
            for i, v in enumerate(self._rng):
                g.attrs[f"random_state_{i}"] = v
        g.attrs["iteration"] = self._stored

    def close(self) -> None:
        """Write the buffered steps (the lock stays with its owner)."""
        self.flush()

    def __enter__(self) -> BlockBackend:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def resumable_backend(filename: str | os.PathLike[str], name: str = "mcmc", *,
                      read_only: bool = False) -> BlockBackend:
    """A :class:`BlockBackend` of its own (it takes the writer lock of ``filename`` on its
    first write and keeps it until it is garbage-collected)."""
    return BlockBackend(filename, name=name, read_only=read_only)


__all__ = ["Checkpoint", "BlockBackend", "CheckpointError", "Terminated", "WriterLock",
           "resumable_backend", "CHECKPOINT_FORMAT", "FLUSH_INTERVAL_S", "clear_os_error",
           "ensure_free", "required_bytes", "step_bytes", "STEP_OVERHEAD_BYTES",
           "HDF5_OVERHEAD_BYTES", "RESULTS_FIXED_BYTES"]
