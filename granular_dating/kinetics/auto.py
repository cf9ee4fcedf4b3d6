"""The ``"auto"`` model: the cheapest forward model that is accurate enough.

Accuracy is the *measured* error against the Boltzmann equation (:mod:`.validity`, from
direct simulation) plus the numerical error of the model itself (for ``"table"``, the
interpolation error measured when the table is built).  Cost is the time per call
measured by ``benchmarks/bench_models.py`` (``COST``, relative to the table).  Given the
range of ``delta`` a fit can visit and tolerances on ``a2`` and ``u``, :func:`choose`
returns the cheapest candidate within both; when none is, the most accurate one, with
``within_tolerance=False`` so that the caller can warn.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from ..validation import InputError, check_scalar
from .validity import validity

log = logging.getLogger(__name__)

#: Relative cost per call on 50 times (benchmarks/bench_models.py; the table is 1).
COST: dict[str, float] = {
    "table": 1.0,
    "linear": 20.0,
    "sonine2": 500.0,
    "closure": 500.0,
    "closure3": 1500.0,
    "boltzmann": 500.0,
}

#: Candidates in the order tried: (model, options).
CANDIDATES: tuple[tuple[str, dict], ...] = (
    ("table", {"base": "boltzmann"}),
    ("table", {"base": "closure3"}),
    ("table", {"base": "closure"}),
    ("table", {"base": "sonine2"}),
    ("linear", {}),
    ("boltzmann", {}),
    ("closure3", {}),
    ("closure", {}),
    ("sonine2", {}),
)

DEFAULT_TOLERANCE: float = 1e-3


@dataclass(frozen=True)
class Choice:
    """The model chosen by :func:`choose` and why.

    Attributes
    ----------
    model : str
        Name for :func:`granular_dating.evolve`.
    options : dict
        Its options (e.g. ``{"base": "boltzmann"}`` for the table).
    error_a2 : float
        Bound on ``|a2 - a2_true|`` over the delta range (physics + numerics).
    error_u : float
        Bound on ``|u/u_true - 1|``.
    within_tolerance : bool
        Whether both bounds are below the requested tolerances.
    considered : list
        ``(label, error_a2, error_u, cost)`` of every candidate, for the record.
    """

    model: str
    options: dict
    error_a2: float
    error_u: float
    within_tolerance: bool
    considered: list = field(default_factory=list)

    @property
    def label(self) -> str:
        """``"table[boltzmann]"`` style name."""
        base = self.options.get("base")
        return f"{self.model}[{base}]" if base else self.model

    def to_dict(self) -> dict:
        """JSON-ready record (for summary.json)."""
        return {
            "model": self.model,
            "label": self.label,
            "options": dict(self.options),
            "error_a2": _finite_or_none(self.error_a2),
            "error_u": _finite_or_none(self.error_u),
            "within_tolerance": self.within_tolerance,
        }


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _numerical_error(model: str, options: dict) -> tuple[float, float]:
    if model != "table":
        return 0.0, 0.0
    from . import table

    info = table.info(options.get("base", "sonine2"))
    return info.max_abs_a2_error, info.max_rel_u_error


def _available(model: str, options: dict) -> bool:
    import importlib

    from . import MODELS

    names = [model] + ([options["base"]] if "base" in options else [])
    for name in names:
        module = MODELS[name].target.split(":")[0]
        try:
            importlib.import_module(module)
        except ImportError:
            return False
    return True


def choose(
    delta_range: tuple[float, float],
    t_max: float = 1e4,
    tolerance_a2: float = DEFAULT_TOLERANCE,
    tolerance_u: float | None = None,
) -> Choice:
    """Cheapest model within the tolerances over ``delta_range``.

    Parameters
    ----------
    delta_range : (float, float)
        Smallest and largest delta the fit can visit.
    t_max : float
        Largest time (tau_c(0)) needed; models are validated to 1e4 tau_c(0) and beyond
        that rely on the asymptotic theory (recorded, not penalised).
    tolerance_a2 : float
        Allowed absolute error of a2 (e.g. a fraction of the smallest a2 error bar).
    tolerance_u : float, optional
        Allowed relative error of T/T0 (default: no constraint on u).
    """
    lo = check_scalar("delta_range[0]", delta_range[0], low=0.0, high=0.5, low_inclusive=False)
    hi = check_scalar("delta_range[1]", delta_range[1], low=lo, high=0.5)
    tol_a2 = check_scalar("tolerance_a2", tolerance_a2, low=0.0, low_inclusive=False)
    tol_u = math.inf if tolerance_u is None else check_scalar(
        "tolerance_u", tolerance_u, low=0.0, low_inclusive=False)
    considered = []
    best_ok = None
    best_any = None
    for model, options in CANDIDATES:
        if not _available(model, options):
            continue
        physics = validity(options.get("base", model))
        e_a2, e_u = physics.error(lo, hi)
        if math.isfinite(e_a2):
            n_a2, n_u = _numerical_error(model, options)
            e_a2, e_u = e_a2 + n_a2, e_u + n_u
        cost = COST.get(model, 1e3)
        label = f"{model}[{options['base']}]" if "base" in options else model
        considered.append((label, e_a2, e_u, cost))
        cand = Choice(model, dict(options), e_a2, e_u, e_a2 <= tol_a2 and e_u <= tol_u)
        if cand.within_tolerance and (best_ok is None or cost < COST.get(best_ok.model, 1e3)):
            best_ok = cand
        if best_any is None or (e_a2, e_u) < (best_any.error_a2, best_any.error_u):
            best_any = cand
    chosen = best_ok or best_any
    if chosen is None:
        raise InputError("no forward model is available for 'auto'")
    if not chosen.within_tolerance:
        log.warning("no model is within tolerance %.3g over delta in [%.3g, %.3g]; using %s "
                    "(error bound a2 %.3g, u %.3g)", tol_a2, lo, hi, chosen.label,
                    chosen.error_a2, chosen.error_u)
    return Choice(chosen.model, chosen.options, chosen.error_a2, chosen.error_u,
                  chosen.within_tolerance, considered)


def solve(t: np.ndarray, delta: float, tolerance: float = DEFAULT_TOLERANCE,
          delta_max: float | None = None, rtol: float | None = None):
    """Solve with the model :func:`choose` picks for ``delta`` (or ``[delta, delta_max]``)."""
    from . import MODELS, get_solver

    hi = delta if delta_max is None else max(delta, float(delta_max))
    choice = choose((delta, hi), float(np.max(t, initial=0.0)), tolerance)
    opts = dict(choice.options)
    if rtol is not None and "rtol" in MODELS[choice.model].options:
        opts["rtol"] = rtol
    return get_solver(choice.model)(t, delta, **opts)


__all__ = ["choose", "Choice", "solve", "CANDIDATES", "COST", "DEFAULT_TOLERANCE"]
