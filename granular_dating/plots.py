"""Figures of a dating result (placeholder while being written)."""
from __future__ import annotations
from pathlib import Path
from typing import Any


def write_all(result: Any, out_dir: Any, *, truths: dict[str, float] | None = None) -> list[Path]:
    from .results import write_figures
    return write_figures(result, out_dir)
