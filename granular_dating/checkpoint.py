"""The HDF5 checkpoint of a fit: crash-consistent chain storage, free-space checks.

:class:`Checkpoint` is the file (the multi-start result on the root group and one emcee group
per mode); :func:`resumable_backend` is the emcee backend of one mode.  It fixes two
problems of ``emcee.backends.HDFBackend`` (emcee 3.1):

* **Torn steps.**  ``HDFBackend.save_step`` writes, in one HDF5 session, the walkers, the
  acceptance counts (``accepted += ...``), the random state and then ``iteration += 1``.  A
  process killed (SIGKILL, power loss) or interrupted (Ctrl-C) between those writes leaves
  the counts and the random state of a step that ``iteration`` says never happened; resuming
  counted that step's acceptances twice and continued from the wrong random state.  Before
  each step this backend records what the counts and the random state will be *after* the
  step, keyed by the iteration they belong to, in a two-slot ring (dataset ``gd_resume``,
  shape ``(2, 1 + nwalkers + 627)``), and flushes it to the file before emcee writes
  anything of the step (same HDF5 session, so no extra open per step).  The slot of the
  stored ``iteration`` is therefore always complete, and ``repair()`` (called when a
  checkpoint is reopened, :meth:`Checkpoint.backend`) rewrites ``accepted`` and
  ``random_state_*`` from it: the resumed chain is identical, step for step and count for
  count, to an uninterrupted run.  The torn step's walkers are simply overwritten.
* **Readers.**  Every open uses ``locking=False``: a reader holding the file open (h5ls, a
  monitoring script, ``granular-dating plot``) would otherwise make the next write fail with
  ``BlockingIOError: unable to lock file``.  The price: nothing stops two fits from writing
  the same checkpoint at once (the CLI refuses an existing checkpoint without ``--resume``).

Disk space: :func:`required_bytes` estimates what a fit will write (chains at full
``max_steps`` plus the results) and :meth:`Checkpoint.ensure_space` refuses to start, with one
line naming the directory and the bytes needed and free, when the disk cannot hold it (HDF5
fails with unhelpful messages, and can crash, when the disk fills up mid-write).  HDF5
``OSError`` s are re-raised as one line naming the file (:func:`clear_os_error`).
"""

from __future__ import annotations

import contextlib
import functools
import json
import logging
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .diskio import (  # re-exported: checkpoint.clear_os_error, checkpoint.ensure_free
    HDF5_OVERHEAD_BYTES,
    RESULTS_FIXED_BYTES,
    clear_os_error,
    ensure_free,
)
from .validation import InputError

log = logging.getLogger(__name__)

#: Version of the checkpoint layout (root attribute ``granular_dating_format``).
CHECKPOINT_FORMAT: int = 1

#: Words (float64) of an MT19937 state in the ring (624 keys, position, has_gauss, cached_gaussian).
_RNG_WORDS: int = 624 + 3

#: Name of the ring dataset in each mode group.
_RING: str = "gd_resume"

#: File growth per stored step besides the walkers themselves (bytes).  emcee rewrites the
#: random state (2.5 KB of attributes) at every step and HDF5 does not reuse the space:
#: measured 4.0-4.7 KB per step for 8 and 32 walkers (a 400-step chain of 32 walkers and 4
#: parameters is 2.3 MB, of which 0.66 MB are the chunks of the chain).
STEP_OVERHEAD_BYTES: int = 6 * 1024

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
    import h5py

    return h5py.File(path, mode, locking=False)


class Checkpoint:
    """The HDF5 checkpoint of a fit: the multi-start result and one emcee group per mode.

    Layout: attributes ``granular_dating_fingerprint``, ``granular_dating_format``, ``seed``
    and ``modes`` (JSON) on the root group ``/``; the emcee ``HDFBackend`` groups ``mode_0``,
    ``mode_1``, ... (``chain``, ``log_prob``, ``accepted`` and the random state after every
    step, plus the ring ``gd_resume`` of :func:`resumable_backend`).  Nothing else is
    stored, so a copy of the file is a complete record of the run.

    Parameters
    ----------
    path : path-like
        The ``.h5`` file.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)

    def exists(self) -> bool:
        """Whether the file exists and holds a started fit."""
        if not self.path.is_file():
            return False
        try:
            with _h5(self.path, "r") as f:
                return "granular_dating_fingerprint" in f.attrs
        except OSError:
            return False

    def read_meta(self) -> dict[str, Any]:
        """The stored fingerprint, seed and modes (:class:`granular_dating.sampling.Mode`)."""
        from .modes import Mode

        try:
            with _h5(self.path, "r") as f:
                a = f.attrs
                return {
                    "fingerprint": str(a["granular_dating_fingerprint"]),
                    "seed": int(a["seed"]),
                    "modes": [Mode.from_json(m) for m in json.loads(str(a["modes"]))],
                }
        except (OSError, KeyError) as exc:
            raise InputError(f"checkpoint {self.path} is unreadable or incomplete ({exc}); "
                             "start again without resume") from None

    def write_meta(self, fingerprint: str, seed: int, modes: list[Any]) -> None:
        """Start a new checkpoint file (replacing any old one atomically)."""
        tmp = self.path.with_name(self.path.name + ".tmp")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            ensure_free(self.path.parent, 65536, f"the checkpoint {self.path}")
            with _h5(tmp, "w") as f:
                f.attrs["granular_dating_format"] = CHECKPOINT_FORMAT
                f.attrs["granular_dating_fingerprint"] = fingerprint
                f.attrs["seed"] = int(seed)
                f.attrs["modes"] = json.dumps([m.to_json() for m in modes])
            os.replace(tmp, self.path)
        except OSError as err:
            if tmp.exists():
                tmp.unlink()
            raise clear_os_error(err, self.path, "writing the checkpoint") from None

    def steps_done(self, k: int) -> int:
        """Steps stored for mode ``k`` (0 if none)."""
        if not self.path.is_file():
            return 0
        try:
            with _h5(self.path, "r") as f:
                g = f.get(f"mode_{k}")
                return int(g.attrs["iteration"]) if g is not None else 0
        except (OSError, KeyError):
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

    def backend(self, k: int) -> Any:
        """The emcee backend of mode ``k`` (repaired after an interrupted write)."""
        b = resumable_backend(self.path, name=f"mode_{k}")
        b.repair()
        return b


def resumable_backend(filename: str | os.PathLike[str], name: str = "mcmc", *,
                      read_only: bool = False) -> Any:
    """An ``emcee.backends.HDFBackend`` whose chain survives a kill at any point of a step.

    See the module notes: before each step the outcome of the step is recorded in the ring
    ``gd_resume`` (a separate, closed HDF5 session), :meth:`repair` restores ``accepted`` and
    the random state of the stored iteration from it, files are opened without HDF5 locking,
    and I/O errors become one line naming the file (:func:`clear_os_error`).

    Parameters
    ----------
    filename : path-like
        The HDF5 file.
    name : str
        The group of this chain (``mode_<k>``).
    read_only : bool
        Refuse writes.

    Returns
    -------
    emcee.backends.HDFBackend
        An instance of a subclass, with the extra method ``repair() -> bool``.
    """
    return _backend_class()(str(filename), name=name, read_only=read_only)


@functools.cache
def _backend_class() -> type:
    """The subclass of ``HDFBackend`` (built on first use: emcee is imported lazily)."""
    from emcee.backends import HDFBackend

    class ResumableHDFBackend(HDFBackend):
        """``HDFBackend`` with crash-consistent steps (:func:`resumable_backend`)."""

        def open(self, mode: str = "r") -> Any:
            if self.read_only and mode != "r":
                raise RuntimeError("The backend has been loaded in read-only mode. Set "
                                   "`read_only = False` to make changes.")
            shared = getattr(self, "_gd_file", None)
            if shared is not None:  # inside save_step: one HDF5 session per step
                return contextlib.nullcontext(shared)
            try:
                f = _h5(Path(self.filename), mode)
            except OSError as err:
                raise clear_os_error(err, self.filename, "opening the checkpoint") from None
            if not self.dtype_set and self.name in f:
                g = f[self.name]
                if "chain" in g:
                    self.dtype = g["chain"].dtype
                    self.dtype_set = True
            return f

        def reset(self, nwalkers: int, ndim: int) -> None:
            ensure_free(Path(self.filename).parent,
                        HDF5_OVERHEAD_BYTES + 16 * (1 + int(nwalkers) + _RNG_WORDS),
                        f"a new chain in {self.filename}")
            try:
                super().reset(nwalkers, ndim)
                with self.open("a") as f:
                    ring = np.zeros((2, 1 + int(nwalkers) + _RNG_WORDS))
                    ring[:, 0] = -1.0
                    f[self.name].create_dataset(_RING, data=ring)
            except OSError as err:
                raise clear_os_error(err, self.filename, "writing the checkpoint") from None

        def grow(self, ngrow: int, blobs: Any) -> None:
            nwalkers, ndim = self.shape
            need = (int(ngrow) * (step_bytes(nwalkers, ndim) + STEP_OVERHEAD_BYTES)
                    + HDF5_OVERHEAD_BYTES)
            ensure_free(Path(self.filename).parent, need,
                        f"the next {ngrow} steps of {self.filename}")
            try:
                super().grow(ngrow, blobs)
            except OSError as err:
                raise clear_os_error(err, self.filename, "writing the checkpoint") from None

        def save_step(self, state: Any, accepted: np.ndarray) -> None:
            try:
                f = self.open("a")
                try:
                    # 1. the outcome of this step, keyed by the iteration it leads to, flushed
                    #    to the file before emcee writes anything of the step
                    g = f[self.name]
                    if _RING in g:
                        it = int(g.attrs["iteration"])
                        ring = g[_RING]
                        nw = ring.shape[1] - 1 - _RNG_WORDS
                        row = np.empty(ring.shape[1])
                        row[0] = it + 1
                        row[1:1 + nw] = g["accepted"][...] + accepted
                        row[1 + nw:] = _pack_rng(state.random_state)
                        ring[(it + 1) % 2] = row
                        f.flush()
                    # 2. emcee's own write (a kill may tear it), in the same session
                    self._gd_file = f
                    super().save_step(state, accepted)
                finally:
                    self._gd_file = None
                    f.close()
            except OSError as err:
                raise clear_os_error(err, self.filename, "writing the checkpoint") from None

        def repair(self) -> bool:
            """Undo a torn step's effect on ``accepted`` and the random state; returns
            whether anything was rewritten."""
            return _repair(self)

    return ResumableHDFBackend


def _pack_rng(state: Any) -> np.ndarray:
    """An MT19937 ``RandomState.get_state()`` tuple as 627 float64 (exact)."""
    name, keys, pos, has_gauss, cached = state
    if str(name) != "MT19937":
        raise ValueError(f"unsupported random state {name!r}")
    out = np.empty(_RNG_WORDS)
    out[:624] = np.asarray(keys, dtype=np.uint32)
    out[624] = int(pos)
    out[625] = int(has_gauss)
    out[626] = float(cached)
    return out


def _unpack_rng(row: np.ndarray) -> tuple[str, np.ndarray, int, int, float]:
    return ("MT19937", row[:624].astype(np.uint32), int(row[624]), int(row[625]),
            float(row[626]))


def _repair(backend: Any) -> bool:
    """Rewrite ``accepted`` and ``random_state_*`` of ``backend``'s group from the ring slot
    of its stored iteration (a no-op after a clean step or without a ring)."""
    path = Path(backend.filename)
    if not path.is_file():
        return False
    try:
        with backend.open("a") as f:
            if backend.name not in f:
                return False
            g = f[backend.name]
            it = int(g.attrs["iteration"])
            if it == 0 or _RING not in g:
                return False
            row = g[_RING][it % 2]
            if int(row[0]) != it:
                log.warning("checkpoint %s [%s]: no resume record for iteration %d; "
                            "acceptance counts may include an interrupted step", path,
                            backend.name, it)
                return False
            nw = row.size - 1 - _RNG_WORDS
            acc = row[1:1 + nw]
            rng = _unpack_rng(row[1 + nw:])
            old_acc = g["accepted"][...]
            old_rng = [v for k, v in sorted(g.attrs.items()) if k.startswith("random_state_")]
            same = (np.array_equal(old_acc, acc) and len(old_rng) == 5
                    and np.array_equal(np.asarray(old_rng[1]), rng[1])
                    and all(old_rng[i] == rng[i] for i in (2, 3, 4)))
            if same:
                return False
            g["accepted"][:] = acc
            for i, v in enumerate(rng):
                g.attrs[f"random_state_{i}"] = v
            log.info("checkpoint %s [%s]: repaired an interrupted write of step %d", path,
                     backend.name, it + 1)
            return True
    except OSError as err:
        raise clear_os_error(err, path, "repairing the checkpoint") from None


__all__ = ["Checkpoint", "resumable_backend", "CHECKPOINT_FORMAT", "clear_os_error",
           "ensure_free", "required_bytes", "step_bytes", "STEP_OVERHEAD_BYTES",
           "HDF5_OVERHEAD_BYTES", "RESULTS_FIXED_BYTES"]
