"""Sphinx configuration of the granular_dating documentation (MyST Markdown + numpydoc).

Build: ``python -m sphinx -W --keep-going -b html docs docs/_build/html`` (what
``tests/test_docs.py`` and CI run).  Every ``docs/*.md`` page is part of the site: the
index's toctree lists the main pages in reading order and then globs the rest, so pages
added later need no change here.  The CLI reference (``cli.md``) is generated from the
argument parser itself by the ``cli-help`` directive defined below, so it cannot drift.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
os.environ.setdefault("MPLBACKEND", "Agg")

project = "granular_dating"
author = "the granular_dating developers"
copyright = "2026, the granular_dating developers"  # noqa: A001

try:
    from granular_dating import __version__ as release
except ImportError:  # pragma: no cover
    release = "unknown"
version = release

extensions = [
    "myst_parser",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
master_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "**/.ipynb_checkpoints"]

myst_enable_extensions = ["dollarmath", "colon_fence", "deflist", "substitution"]
myst_heading_anchors = 3
# The numbers quoted by examples.md (``{{ ex2_B_median }}``), as the examples printed them;
# written by scripts/docs_figures.py together with the figures.
myst_substitutions = {
    key: entry["text"]
    for key, entry in json.loads((HERE / "figures" / "examples.json").read_text()).items()
}

autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc's Parameters sections state the types
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "alabaster"
html_title = f"granular_dating {release}"
html_static_path: list[str] = []


def _cli_help_directive():
    """A directive ``.. cli-help:: COMMAND`` that renders ``granular-dating COMMAND --help``."""
    import argparse
    import io

    from docutils import nodes
    from docutils.parsers.rst import Directive

    class CliHelp(Directive):
        required_arguments = 0
        optional_arguments = 1

        def run(self):  # noqa: D102
            from granular_dating.cli import build_parser

            parser = build_parser()
            if self.arguments:
                name = self.arguments[0]
                sub = next(a for a in parser._actions
                           if isinstance(a, argparse._SubParsersAction))
                if name not in sub.choices:
                    raise self.error(f"cli-help: unknown command {name!r}")
                parser = sub.choices[name]
            buf = io.StringIO()
            os.environ["COLUMNS"] = "92"
            parser.print_help(buf)
            block = nodes.literal_block(buf.getvalue(), buf.getvalue())
            block["language"] = "text"
            return [block]

    return CliHelp


def setup(app):  # noqa: D103
    app.add_directive("cli-help", _cli_help_directive())
    return {"parallel_read_safe": True}
