"""Old import paths of moved modules: each warns once and then is the new module.

The modules of the package moved into subpackages by role (``docs/architecture.md``).  For
one release the old paths that the documentation showed still import, with a
``DeprecationWarning`` naming the new one; each is a three-line module calling
:func:`moved`.
"""

from __future__ import annotations

import importlib
import sys
import warnings

#: Frames skipped when the warning names the importing line.
_SKIP = ("<frozen importlib", __file__.rsplit("_deprecated", 1)[0])


def moved(old: str, new: str) -> None:
    """Make the module ``old`` (being imported) an alias of ``new``, with a warning.

    Parameters
    ----------
    old : str
        Dotted name of the old module (pass ``__name__``).
    new : str
        Dotted name of the module it moved to.
    """
    warnings.warn(f"{old} moved to {new}; import it from there (the old path will be "
                  f"removed in the next release)", DeprecationWarning, stacklevel=2,
                  skip_file_prefixes=_SKIP)
    sys.modules[old] = importlib.import_module(new)


def split(old: str, news: tuple[str, ...]) -> None:
    """Make the module ``old`` a deprecated view of several modules it was split into.

    A name looked up on ``old`` is taken from the first of ``news`` that has it (the modules
    are imported on first use), with one ``DeprecationWarning`` naming them at import.

    Parameters
    ----------
    old : str
        Dotted name of the old module (pass ``__name__``).
    news : tuple of str
        Dotted names of the modules that hold its names now.
    """
    warnings.warn(f"{old} moved to {' and '.join(news)}; import it from there (the old path "
                  f"will be removed in the next release)", DeprecationWarning, stacklevel=2,
                  skip_file_prefixes=_SKIP)
    module = sys.modules[old]

    def __getattr__(name: str):  # noqa: N807 - the module-level hook
        for new in news:
            target = importlib.import_module(new)
            if hasattr(target, name):
                return getattr(target, name)
        raise AttributeError(f"module {old!r} has no attribute {name!r}")

    module.__getattr__ = __getattr__  # type: ignore[method-assign]
    module.__all__ = sorted({n for new in news
                             for n in getattr(importlib.import_module(new), "__all__", [])})

