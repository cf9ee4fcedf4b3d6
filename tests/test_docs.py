"""The Sphinx site builds without warnings (``-W --keep-going``), as CI builds it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parent.parent / "docs"


def test_every_page_is_reachable_from_the_index():
    """index.md globs every page after the listed ones; the listed ones must exist."""
    index = (DOCS / "index.md").read_text()
    block = index.split("```{toctree}", 1)[1].split("```", 1)[0]
    entries = [ln.strip() for ln in block.splitlines()
               if ln.strip() and not ln.strip().startswith(":")]
    assert entries[-1] == "*"
    for e in entries[:-1]:
        assert (DOCS / f"{e}.md").is_file(), e


def test_sphinx_build_has_no_warnings(tmp_path):
    pytest.importorskip("sphinx", reason="sphinx is not installed (the 'docs' extra)")
    pytest.importorskip("myst_parser", reason="myst-parser is not installed (the 'docs' extra)")
    pytest.importorskip("numpydoc", reason="numpydoc is not installed (the 'docs' extra)")
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
         "-d", str(tmp_path / "doctrees"), str(DOCS), str(tmp_path / "html")],
        capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-5000:]
    html = tmp_path / "html"
    for page in ("index", "cli", "api", "examples", "theory"):
        assert (html / f"{page}.html").is_file(), page
    cli = (html / "cli.html").read_text()
    assert "granular-dating demo" in cli and "--force" in cli  # generated from the parser
