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
