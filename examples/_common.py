"""Shared switches of the examples: quick mode, sampler settings, output directory, numbers.

Every example runs in two modes:

* full (default): the package's convergence criteria; everything (results, figures and
  ``numbers.json``) goes to ``examples/out/<name>/`` or ``--out DIR``;
* quick (``--quick`` or ``GRANULAR_DATING_QUICK=1``; used by ``tests/test_examples.py``):
  tiny sampler settings and relaxed convergence criteria, a check that the script runs,
  written to a temporary directory (or ``--out DIR``).

An example never writes outside its output directory.  ``scripts/docs_figures.py`` runs the
examples and copies the figures and numbers that ``docs/examples.md`` shows into
``docs/figures/``.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent

#: Quick sampler settings (not converged: a smoke test of the pipeline).
QUICK = {"nwalkers": 16, "max_steps": 200, "check_every": 100, "n_prior_draws": 300,
         "n_starts": 4, "ess_min": 50.0, "n_tau": 5.0, "tau_rtol": 0.5, "rhat_max": 1.2,
         "evidence_draws": 200}
#: Full settings: the package defaults (50 autocorrelation times, R-hat < 1.01, ESS >= 1000).
FULL = {"max_steps": 20000}


class Numbers:
    """The numbers and figures an example reports, saved as ``numbers.json`` in its output.

    ``numbers(key, value, fmt)`` formats ``value`` once; the example prints the returned
    text, and the same text is what ``docs/examples.md`` quotes (through
    ``scripts/docs_figures.py``), so the page cannot quote what the script did not print.
    """

    def __init__(self, example: int, out: Path, quick: bool) -> None:
        self.example, self.out, self.quick = example, out, quick
        self.values: dict[str, dict[str, Any]] = {}
        self.figures: dict[str, str] = {}

    def __call__(self, key: str, value: Any, fmt: str = "{:.3g}") -> str:
        """Record ``value`` under ``ex<n>_<key>`` and return its text (``fmt`` applied)."""
        text = fmt.format(value)
        name = f"ex{self.example}_{key}"
        if name in self.values:
            raise KeyError(f"{name} reported twice")
        self.values[name] = {"text": text,
                             "value": value if isinstance(value, (bool, str)) else float(value)}
        return text

    def figure(self, path: Path, name: str) -> None:
        """Record a figure of the docs, ``docs/figures/example_<n>_<name>.png``."""
        self.figures[f"example_{self.example}_{name}.png"] = str(path.relative_to(self.out))

    def save(self) -> Path:
        """Write ``numbers.json`` into the output directory."""
        path = self.out / "numbers.json"
        path.write_text(json.dumps({"example": self.example, "quick": self.quick,
                                    "numbers": self.values, "figures": self.figures},
                                   indent=2) + "\n")
        return path


def setup(name: str, doc: str) -> tuple[bool, Path, Numbers]:
    """Parse ``--quick``/``--out``; return ``(quick, out_dir, numbers)``."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="tiny sampler settings (tests)")
    parser.add_argument("--out", help="output directory")
    args = parser.parse_args()
    quick = args.quick or os.environ.get("GRANULAR_DATING_QUICK", "") not in ("", "0")
    if args.out:
        out = Path(args.out)
    elif quick:
        out = Path(tempfile.mkdtemp(prefix=f"gd-{name}-"))
    else:
        out = ROOT / "examples" / "out" / name
    out.mkdir(parents=True, exist_ok=True)
    return quick, out, Numbers(int(name[:2]), out, quick)


def sampler(quick: bool, **extra: object) -> dict:
    """Sampler settings for :func:`granular_dating.fit`."""
    return dict(QUICK if quick else FULL, **extra)
