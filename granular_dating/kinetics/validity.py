"""How accurate each forward model is against the Boltzmann equation (measured, not assumed).

The numbers come from ``granular_dating/data/validity.json``, written by the validation
script (``scripts/validation.py``, docs/validation.md) from direct simulations (DSMC).
For every model it stores the maximum errors of ``a2`` (absolute) and ``u = T/T0``
(relative) over ``t <= 1e4 tau_c(0)`` at each simulated ``delta``, and the largest delta at
which the model stays within the simulation's error.  A model without a measurement gets
infinite error (never chosen by ``"auto"`` on accuracy grounds).

The stated bound of ``"boltzmann"`` (:class:`StatedBound`) is the one certified against the
high-statistics campaign (``granular_dating/data/boltzmann_floor.json``, written by
``scripts/validation_floor.py``; docs/validation.md, *Noise floor*), per simulated delta;
without that file, the bound of the correction's own fit (one for all deltas).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any

import numpy as np

#: The criterion of ``docs/validation.md``: a model is *within the simulation's error* when,
#: for a2 and for u, every ``|z| <= Z_MAX`` (family-wise false alarm ~0.4 % for 61 records)
#: and the mean ``z^2 <= Z2_MEAN_MAX`` (catches a systematic offset of ~1 sigma over the
#: whole curve).  ``z`` is the error over the simulation's standard error, with floors:
Z_MAX: float = 4.0
Z2_MEAN_MAX: float = 2.0
#: relative u tolerance (finite-N bias of the simulated T(t)), entering as ``U_FLOOR / Z_MAX``;
U_FLOOR: float = 2e-4
#: a2 error floor (records before any collision have zero scatter).
A2_FLOOR: float = 1e-5


@dataclass(frozen=True)
class StatedBound:
    """A model's stated error bound per simulated ``delta``:
    ``|da2| <= a2_rel |a2_model(t)| + a2_abs`` and ``|du/u| <= u_rel`` for all ``t``.

    Attributes
    ----------
    delta : tuple of float
        Increasing nodes (dimensionless).
    a2_rel, a2_abs, u_rel : tuple of float
        The bound's parts at the nodes (``a2_rel``, ``u_rel`` relative, ``a2_abs``
        absolute).
    source : str
        Where the numbers come from.
    """

    delta: tuple[float, ...]
    a2_rel: tuple[float, ...]
    a2_abs: tuple[float, ...]
    u_rel: tuple[float, ...]
    source: str

    def at(self, delta: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(a2_rel, a2_abs, u_rel)`` at ``delta`` (any shape): linear between the nodes,
        constant beyond them (the likelihood's envelope, :mod:`..inference.modelerror`)."""
        d = np.asarray(delta, dtype=float)
        return tuple(np.interp(d, self.delta, np.asarray(v)) for v in
                     (self.a2_rel, self.a2_abs, self.u_rel))  # type: ignore[return-value]

    def over(self, delta_low: float, delta_high: float, a2_max: float) -> tuple[float, float]:
        """The largest ``(a2, u)`` bound over ``[delta_low, delta_high]`` for a model whose
        ``|a2|`` reaches ``a2_max`` there: the envelope of :meth:`at` (piecewise linear, so
        its largest value is at the ends or at a node inside)."""
        grid = np.asarray(self.delta)
        d = np.concatenate([[delta_low, delta_high],
                            grid[(grid > delta_low) & (grid < delta_high)]])
        a2_rel, a2_abs, u_rel = self.at(d)
        return float(np.max(a2_rel * a2_max + a2_abs)), float(np.max(u_rel))

    def record(self) -> dict[str, Any]:
        """JSON-ready (``model_info["reference_stated_bound"]``)."""
        return {"delta": list(self.delta), "a2_rel": list(self.a2_rel),
                "a2_abs": list(self.a2_abs), "u_rel": list(self.u_rel), "source": self.source}


def _stated_bound(entry: dict, grid: list[float]) -> StatedBound | None:
    """The certified bound of the noise-floor campaign, else ``entry``'s one-for-all."""
    cert = shipped_json("boltzmann_floor.json").get("certified_bound") if entry else None
    if cert:
        return StatedBound(tuple(map(float, cert["delta"])), tuple(map(float, cert["a2_rel"])),
                           tuple(map(float, cert["a2_abs"])), tuple(map(float, cert["u_rel"])),
                           "certified on the high-statistics campaign (docs/validation.md, "
                           "Noise floor)")
    b = entry.get("stated_error_bound", {})
    if not {"a2_rel", "a2_abs", "u_rel"} <= set(b) or not grid:
        return None
    n = len(grid)
    return StatedBound(tuple(grid), (float(b["a2_rel"]),) * n, (float(b["a2_abs"]),) * n,
                       (float(b["u_rel"]),) * n, "the correction's fit (docs/validation.md)")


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
    stated_bound : StatedBound or None
        The model's own stated error bound when it has one (``"boltzmann"``), else None.
    """

    model: str
    by_delta: dict[float, tuple[float, float]]
    delta_max_within_error: float
    note: str
    stated_bound: StatedBound | None = None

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


def compare_to_simulation(u_model: Any, a2_model: Any, sim: dict, sel: Any = slice(None)
                          ) -> dict:
    """Errors of a model's ``(u, a2)`` against a simulated case, and whether it is within
    the simulation's error (the criterion above).

    Parameters
    ----------
    u_model, a2_model : ndarray
        The model at the simulated times.
    sim : dict
        ``"u"``, ``"u_err"``, ``"a2"``, ``"a2_err"``: means over independent runs and their
        standard errors, same shape.
    sel : index, optional
        The records compared (e.g. ``t > 0``).

    Returns
    -------
    dict
        ``max_abs_a2_error``, ``max_rel_u_error``, ``max_z_a2``, ``max_z_u``, ``mean_z2_a2``,
        ``mean_z2_u`` (floats) and ``within_error`` (bool).
    """
    da2 = np.asarray(a2_model)[sel] - sim["a2"][sel]
    du = np.asarray(u_model)[sel] / sim["u"][sel] - 1.0
    za2 = np.abs(da2) / np.hypot(sim["a2_err"][sel], A2_FLOOR)
    zu = np.abs(du) / np.hypot(sim["u_err"][sel] / sim["u"][sel], U_FLOOR / Z_MAX)
    ok = all(z.max() <= Z_MAX and np.mean(z**2) <= Z2_MEAN_MAX for z in (za2, zu))
    return {
        "max_abs_a2_error": float(np.max(np.abs(da2))),
        "max_rel_u_error": float(np.max(np.abs(du))),
        "max_z_a2": float(za2.max()),
        "max_z_u": float(zu.max()),
        "mean_z2_a2": float(np.mean(za2**2)),
        "mean_z2_u": float(np.mean(zu**2)),
        "within_error": bool(ok),
    }


def shipped_json(name: str) -> dict:
    """The measurement file ``granular_dating/data/<name>`` (``{}`` when it is missing)."""
    try:
        text = resources.files("granular_dating").joinpath(f"data/{name}").read_text()
    except (FileNotFoundError, OSError):
        return {}
    return json.loads(text)


@lru_cache(maxsize=1)
def _load() -> dict:
    return shipped_json("validity.json")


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
        stated_bound=_stated_bound(data, sorted(by_delta)) if model == "boltzmann" else None,
    )


def splice_section(doc: str, text: str, begin: str, end: str) -> str:
    """``doc`` with its section from the marker ``begin`` to ``end`` replaced by ``text``
    (which carries both markers), or ``text`` appended when ``doc`` has no such section: how
    the validation scripts rewrite their own part of ``docs/validation.md``."""
    if begin in doc and end in doc:
        return doc[:doc.index(begin)] + text + doc[doc.index(end) + len(end):]
    return doc.rstrip("\n") + "\n\n" + text + "\n"


__all__ = ["A2_FLOOR", "U_FLOOR", "Z2_MEAN_MAX", "Z_MAX", "StatedBound", "Validity",
           "compare_to_simulation", "validity", "splice_section", "shipped_json"]
