"""Validation of the forward models against direct simulation of the Boltzmann equation.

Three stages (each reads what the previous one wrote, so regeneration is cheap):

``run``
    DSMC (:func:`granular_dating.dsmc.simulate`, exact contact law) for every delta of the
    grid and for constant eps = 0.9, 0.8; ``n_particles x n_runs`` >= 1e6 particle
    equivalents per point.  Writes ``granular_dating/data/boltzmann_dsmc.npz`` after each
    case (partial results are usable).  ~10-20 min on one free core.
``fit``
    Fits the correction of the ``"boltzmann"`` model (closure x (1 + kappa(delta'))) to the
    DSMC data and writes ``granular_dating/data/boltzmann_correction.json``.
``render``
    Compares every model with the DSMC data, writes ``docs/validation.md``, the figures
    ``docs/figures/validation_*.png`` and ``granular_dating/data/validity.json``.

Usage: ``.venv/bin/python scripts/validation.py [run|fit|render|all] [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "granular_dating" / "data"
DSMC_FILE = DATA / "boltzmann_dsmc.npz"
CORRECTION_FILE = DATA / "boltzmann_correction.json"
VALIDITY_FILE = DATA / "validity.json"
DOC = ROOT / "docs" / "validation.md"
FIG = ROOT / "docs" / "figures"

#: delta of the simulations (the issue's validation set plus 0.02 and 0.25 for the fit).
DELTAS = (0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3)
#: delta of the validation table (issue 3).
DELTAS_DOC = (0.01, 0.05, 0.1, 0.15, 0.2, 0.3)
EPSILONS = (0.9, 0.8)
TIMES = np.concatenate([[0.0], np.logspace(-2, 4, 61)])
N_PARTICLES = 50_000
N_RUNS = 20

log = logging.getLogger("validation")


# --------------------------------------------------------------------------- run
def _load_runs() -> dict:
    if not DSMC_FILE.exists():
        return {}
    with np.load(DSMC_FILE) as z:
        return {k: z[k] for k in z.files}


def _save_runs(store: dict) -> None:
    DATA.mkdir(parents=True, exist_ok=True)
    tmp = DSMC_FILE.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **store)
    tmp.replace(DSMC_FILE)


def key_of(delta: float | None = None, epsilon: float | None = None) -> str:
    """Name of a case in the data file: ``d0.1`` or ``e0.8``."""
    return f"d{delta:g}" if delta is not None else f"e{epsilon:g}"


def run(n_particles: int = N_PARTICLES, n_runs: int = N_RUNS, times=TIMES) -> None:
    """Run the DSMC cases missing from the data file (resumable)."""
    from granular_dating import dsmc

    store = _load_runs()
    store["t"] = np.asarray(times)
    cases = [(None, e) for e in EPSILONS] + [(d, None) for d in DELTAS]
    for k, (delta, eps) in enumerate(cases):
        key = key_of(delta, eps)
        if key + "_a2" in store and store[key + "_a2"].shape[0] >= n_runs:
            continue
        t0 = time.time()
        r = dsmc.simulate(
            n_particles, times, delta=delta, epsilon=eps, restitution="exact",
            seed=1000 + k, n_runs=n_runs, progress=True,
        )
        store[key + "_u"] = r.runs_u
        store[key + "_a2"] = r.runs_a2
        store[key + "_a3"] = r.runs_a3
        store[key + "_coll"] = r.runs_collisions
        store[key + "_n"] = np.array(n_particles)
        _save_runs(store)
        log.info("%s: %.0f s, %.3g collisions per particle", key, time.time() - t0,
                 r.collisions_per_particle[-1])


# --------------------------------------------------------------------------- main
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stage", choices=["run", "fit", "render", "all"], default="all", nargs="?")
    ap.add_argument("--quick", action="store_true", help="tiny run (smoke test of the script)")
    a = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    if a.stage in ("run", "all"):
        if a.quick:
            run(n_particles=2000, n_runs=2)
        else:
            run()
    if a.stage in ("fit", "all"):
        fit()
    if a.stage in ("render", "all"):
        render()


if __name__ == "__main__":
    main()
