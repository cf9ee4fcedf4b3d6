"""Sub-commands of the ``granular-dating`` CLI: each module has ``add_parser`` and ``run``."""

from __future__ import annotations


def error_line(exc: BaseException) -> str:
    """The one line a user error prints: the message's first line (a user error, i.e. a
    ``ValueError``, ``OSError`` or ``KeyError``), else the exception's type and message."""
    text = str(exc).strip()
    first = text.splitlines()[0] if text else ""
    if isinstance(exc, (ValueError, OSError, KeyError)) and first:
        return first
    return f"{type(exc).__name__}: {first}" if first else type(exc).__name__
