"""How accurate each forward model is against the Boltzmann equation (measured, not assumed).

The numbers come from ``granular_dating/data/validity.json``, written by the validation
script (``scripts/validation.py``, docs/validation.md) from direct simulations (DSMC).
For every model it stores the maximum errors of ``a2`` (absolute) and ``u = T/T0``
(relative) over ``t <= 1e4 tau_c(0)`` at each simulated ``delta``, and the largest delta at
which the model stays within the simulation's error.  A model without a measurement gets
infinite error (never chosen by ``"auto"`` on accuracy grounds).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources


@dataclass(frozen=True)
class Validity:
    """Measured accuracy of one model.

    Attributes
    ----------
    model : str
    by_delta : dict[float, tuple[float, float]]
        ``delta -> (max |a2 error|, max |u/u_true - 1|)`` at the simulated deltas.
    delta_max_within_error : float
        Largest simulated delta at which the model is within the simulation's error.
    note : str
        One line for warnings and the docs.
    stated_bound : dict
        The model's own stated error bound when it has one (``"boltzmann"``:
        ``|da2| <= a2_rel |a2| + a2_abs``, ``|du/u| <= u_rel``), else empty.
    """

    model: str
    by_delta: dict[float, tuple[float, float]]
    delta_max_within_error: float
    note: str
    stated_bound: dict = field(default_factory=dict)

    def error(self, delta_low: float, delta_high: float) -> tuple[float, float]:
        """Largest measured (a2, u) error over ``[delta_low, delta_high]``.

        The simulated deltas that bracket the interval are included, so the bound is
        conservative between grid points; outside the simulated range it is infinite.
        """
        if not self.by_delta:
            return math.inf, math.inf
        grid = sorted(self.by_delta)
        if delta_high > grid[-1] * (1 + 1e-9):
            return math.inf, math.inf
        lo = max([g for g in grid if g <= delta_low], default=grid[0])
        hi = min([g for g in grid if g >= delta_high], default=grid[-1])
        picked = [self.by_delta[g] for g in grid if lo <= g <= hi]
        return max(p[0] for p in picked), max(p[1] for p in picked)


@lru_cache(maxsize=1)
def _load() -> dict:
    try:
        text = resources.files("granular_dating").joinpath("data/validity.json").read_text()
    except (FileNotFoundError, OSError):
        return {}
    return json.loads(text)


def validity(model: str) -> Validity:
    """The measured validity of ``model`` (infinite errors when it was not measured)."""
    data = _load().get(model, {})
    by_delta = {}
    for key, entry in data.get("by_delta", {}).items():
        by_delta[float(key)] = (float(entry["max_abs_a2_error"]), float(entry["max_rel_u_error"]))
    return Validity(
        model=model,
        by_delta=by_delta,
        delta_max_within_error=float(data.get("delta_max_within_error", 0.0)),
        note=str(data.get("note", "not measured against direct simulation")),
        stated_bound={k: float(v) for k, v in data.get("stated_error_bound", {}).items()},
    )


__all__ = ["Validity", "validity"]
