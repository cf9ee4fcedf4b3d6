"""Reading the user's text files: bounded in size, UTF-8 (a byte-order mark accepted), TOML.

One place for what the scene files and observation files all need, so that each reader
refuses an oversized, non-UTF-8 or malformed file with the same kind of one-line
:class:`~granular_dating.base.validation.InputError` naming the file (and the line where known).
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any

from .validation import InputError

#: Largest scene file (TOML) read, in bytes; docs/limits.md.
MAX_TOML_BYTES: int = 1 << 20


class FileInputError(InputError, OSError):
    """A user's file that does not exist or is a directory: one clear line naming it (an
    :class:`InputError`), and still an ``OSError`` for code that catches those."""

    def __new__(cls, *args: Any) -> FileInputError:
        # OSError's constructor (its instances' layout), also when an unpickler calls
        # ``cls.__new__`` directly (tblib, for exceptions sent back by dask workers)
        return OSError.__new__(cls, *args)


def read_text(path: str | os.PathLike[str], *, max_bytes: int, src: str, what: str) -> str:
    """The text of ``path`` if it is UTF-8 and at most ``max_bytes`` long.

    Parameters
    ----------
    path : path
        The file.
    max_bytes : int
        Largest accepted size (read at most this plus one byte, so a huge file costs nothing).
    src : str
        How messages name the file.
    what : str
        What the file should be, e.g. ``"a TOML file"``, for the messages.

    Raises
    ------
    InputError
        Too large, or not UTF-8 (with the line of the first bad byte); no such file, or a
        directory (:class:`FileInputError`, also an ``OSError``).
    OSError
        The file cannot be read otherwise (e.g. no permission).
    """
    try:
        with Path(path).open("rb") as fh:
            raw = fh.read(max_bytes + 1)
    except FileNotFoundError:
        raise FileInputError(f"{src}: no such file (expected {what})") from None
    except IsADirectoryError:
        raise FileInputError(f"{src}: is a directory, not {what}") from None
    if len(raw) > max_bytes:
        raise InputError(f"{src}: larger than {max_bytes} bytes (docs/limits.md); not {what}")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = raw[: err.start].count(b"\n") + 1
        raise InputError(f"{src}, line {line}: not UTF-8 text (byte {err.start}), so not "
                         f"{what}; save it as UTF-8") from None


def read_toml(path: str | os.PathLike[str], *, max_bytes: int, src: str) -> dict[str, Any]:
    """Parse a TOML file read by :func:`read_text`; every failure is one :class:`InputError`."""
    text = read_text(path, max_bytes=max_bytes, src=src, what="a TOML file")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{src}: not a valid TOML file: {err}") from None
    except RecursionError:
        raise InputError(f"{src}: not a valid TOML file: arrays or tables nested too "
                         "deeply") from None


def read_scene_table(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The tables of a scene file (TOML, UTF-8, at most :data:`MAX_TOML_BYTES` bytes).

    The one reader of scene files: :func:`granular_dating.scenefile.load_scene` checks what
    it returns, :func:`granular_dating.cloud.scene.preset_cloud` takes the cloud from it.

    Raises
    ------
    InputError
        Not UTF-8, not TOML (including nesting too deep to parse) or too large, naming the
        file (and the line where known).
    OSError
        If the file cannot be read.
    """
    return read_toml(path, max_bytes=MAX_TOML_BYTES, src=str(path))


__all__ = ["FileInputError", "read_text", "read_toml", "read_scene_table", "MAX_TOML_BYTES"]
