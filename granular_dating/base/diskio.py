"""Disk-space checks and one-line I/O errors, shared by the checkpoint and the saved result.

A full disk or an unwritable directory must give one clear line naming the path (never an
HDF5 traceback, never a half-written result): writers call :func:`ensure_free` with the bytes
they are about to write (estimated from :data:`HDF5_OVERHEAD_BYTES` and
:data:`RESULTS_FIXED_BYTES`) and turn I/O errors into :func:`clear_os_error`.
"""

from __future__ import annotations

import errno
import logging
import os
import re
import shutil
from pathlib import Path

log = logging.getLogger(__name__)

#: HDF5 bookkeeping per mode group and for the root (bytes; a new group with its first
#: chunks takes ~70 KiB).
HDF5_OVERHEAD_BYTES: int = 128 * 1024

#: The two files of a saved result (besides its figures): the arviz DataTree and the summary
#: (``docs/formats.md``).
POSTERIOR_FILE: str = "posterior.nc"
SUMMARY_FILE: str = "summary.json"

#: Figures and summary.json of a saved result (bytes; three PNGs of ~60-200 KiB).
RESULTS_FIXED_BYTES: int = 1 << 20


def clear_os_error(err: OSError, path: str | os.PathLike[str], action: str) -> OSError:
    """One-line ``OSError`` naming ``path`` for an error of h5py/HDF5 (or any I/O).

    h5py's messages are long ("Can't close file (file write failed: time = ..., errno = 28,
    error message = 'No space left on device', ...)"); the errno is recovered (from the
    exception or the message) and reported with its standard text.

    Parameters
    ----------
    err : OSError
        The original error.
    path : path-like
        The file being accessed.
    action : str
        What was being done, e.g. ``"writing the checkpoint"``.

    Returns
    -------
    OSError
        ``[Errno N] <strerror> (<action> <path>)`` with ``errno`` set, or
        ``<action> <path>: <first line>`` when no errno is known.
    """
    code = err.errno if isinstance(err.errno, int) and err.errno > 0 else None
    text = str(err)
    if code is None:
        m = re.search(r"errno = (\d+)", text)
        code = int(m.group(1)) if m else None
    if "No space left" in text:
        code = errno.ENOSPC
    if code is not None:
        return OSError(code, f"{os.strerror(code)} ({action} {path})")
    first = text.strip().splitlines()[0] if text.strip() else type(err).__name__
    return OSError(f"{action} {path}: {first}")


def _free_bytes(directory: Path) -> tuple[Path, int]:
    """Free bytes of the file system of ``directory`` or its first parent that exists."""
    d = Path(directory).absolute()
    while not d.exists() and d != d.parent:
        d = d.parent
    return d, int(shutil.disk_usage(d).free)


def ensure_free(directory: str | os.PathLike[str], need: int, what: str) -> None:
    """Raise ``OSError`` (ENOSPC, one line naming the directory, the bytes needed and free)
    unless the file system of ``directory`` has at least ``need`` bytes free.

    HDF5 reacts badly to a full disk (unhelpful messages, sometimes a segmentation fault
    when the file is closed after a failed write), so writers check first.

    Parameters
    ----------
    directory : path-like
        Where the data will be written (or a parent, if it does not exist yet).
    need : int
        Bytes about to be written.
    what : str
        What they are, for the message (e.g. ``"this fit (checkpoint and results)"``).
    """
    where, free = _free_bytes(Path(directory))
    log.debug("%s: need about %d bytes, %d free in %s", what, need, free, where)
    if need > free:
        raise OSError(errno.ENOSPC, f"No space left on device for {what} in {where}: it needs "
                      f"about {need} bytes, {free} are free")


__all__ = ["HDF5_OVERHEAD_BYTES", "RESULTS_FIXED_BYTES", "clear_os_error", "ensure_free"]
