"""Progress bars that suit where the package runs.

A terminal (or a redirected stream) gets tqdm's text bar.  A Jupyter kernel gets tqdm's
widget bar when ``ipywidgets`` is installed, and no bar otherwise: the text bar would turn
into one stream output per refresh (dozens per fit) next to a ``TqdmWarning: IProgress not
found``, which is what ``tqdm.auto`` does there.
"""

from __future__ import annotations

import importlib.util
import logging
import sys
from typing import Any

from tqdm.std import tqdm as _text_bar

log = logging.getLogger(__name__)

_told = False


def in_jupyter_kernel() -> bool:
    """Whether the code runs in a Jupyter (IPython) kernel."""
    ipython = sys.modules.get("IPython")
    shell = getattr(ipython, "get_ipython", lambda: None)() if ipython else None
    return shell is not None and "IPKernelApp" in getattr(shell, "config", {})


def progress_bar(*args: Any, **kwargs: Any) -> Any:
    """A tqdm bar (same arguments as ``tqdm.tqdm``): the widget bar in a Jupyter kernel with
    ``ipywidgets``, a disabled bar in one without, the text bar elsewhere."""
    global _told
    if not in_jupyter_kernel():
        return _text_bar(*args, **kwargs)
    if importlib.util.find_spec("ipywidgets") is not None:
        from tqdm.notebook import tqdm as widget_bar  # deferred: IPython widgets, notebooks only

        return widget_bar(*args, **kwargs)
    if not _told and not kwargs.get("disable"):
        log.info("no progress bar in this notebook: install ipywidgets for one")
        _told = True
    return _text_bar(*args, **{**kwargs, "disable": True})


__all__ = ["progress_bar", "in_jupyter_kernel"]
