"""Shared switches of the examples: quick mode, sampler settings, where figures go.

Every example runs in two modes:

* full (default): the package's convergence criteria; figures go to ``docs/figures/``
  (``example_<n>_*.png``) and results to ``examples/out/<name>/``;
* quick (``--quick`` or ``GRANULAR_DATING_QUICK=1``; used by ``tests/test_examples.py``):
  tiny sampler settings and relaxed convergence criteria, a check that the script runs,
  with everything written to a temporary directory (or ``--out DIR``).
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: Quick sampler settings (not converged: a smoke test of the pipeline).
QUICK = {"nwalkers": 16, "max_steps": 200, "check_every": 100, "n_prior_draws": 300,
         "n_starts": 4, "ess_min": 50.0, "n_tau": 5.0, "tau_rtol": 0.5, "rhat_max": 1.2,
         "evidence_draws": 200}
#: Full settings: the package defaults (50 autocorrelation times, R-hat < 1.01, ESS >= 1000).
FULL = {"max_steps": 20000}


def setup(name: str, doc: str) -> tuple[bool, Path, Path]:
    """Parse ``--quick``/``--out``; return ``(quick, out_dir, figure_dir)``."""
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
    figs = out if quick or args.out else ROOT / "docs" / "figures"
    out.mkdir(parents=True, exist_ok=True)
    figs.mkdir(parents=True, exist_ok=True)
    return quick, out, figs


def sampler(quick: bool, **extra: object) -> dict:
    """Sampler settings for :func:`granular_dating.fit`."""
    return dict(QUICK if quick else FULL, **extra)
