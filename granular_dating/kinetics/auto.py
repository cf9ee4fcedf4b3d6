"""The ``"auto"`` model: the cheapest forward model that is accurate enough.

Two errors are kept apart:

* the *physics* error of the reference model - the most accurate installed one
  (``REFERENCES``: ``"boltzmann"``, then the closures, then ``"sonine2"``) - measured against
  direct simulation of the Boltzmann equation (:mod:`.validity`, docs/validation.md); no
  choice of model can reduce it, so it is recorded, not used to choose;
* the *deviation* of a cheaper candidate from the reference over the delta range of the fit:
  for ``"table"`` built on the reference it is the interpolation error measured when the
  table was built; for other candidates it is computed by solving both on a grid of delta
  and time.

:func:`choose` returns the cheapest candidate (``COST``, measured by
``benchmarks/bench_models.py``) whose deviation is within the tolerance; its error bound is
deviation + physics error.  When none is within, it returns the reference itself.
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

#: Reference models, most accurate first (the first installed one is used).
REFERENCES: tuple[str, ...] = ("boltzmann", "closure3", "closure", "sonine2")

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
        Bound on ``|a2 - a2_true|`` over the delta range: deviation from the reference plus
        the reference's error against direct simulation (inf where it was not measured).
    error_u : float
        The same for ``|u/u_true - 1|``.
    within_tolerance : bool
        Whether the deviation from the reference is below the requested tolerances.
    considered : list
        ``(label, deviation_a2, deviation_u, cost)`` of every candidate tried.
    reference : str
        The reference model.
    physics_a2, physics_u : float
        The reference's largest measured deviation from direct simulation over the delta
        range (it includes the simulation's own noise, ~0.002 in a2).
    stated_bound : dict
        The reference's stated error bound, when it has one (:class:`.validity.Validity`).
    """

    model: str
    options: dict
    error_a2: float
    error_u: float
    within_tolerance: bool
    considered: list = field(default_factory=list)
    reference: str = ""
    physics_a2: float = math.inf
    physics_u: float = math.inf
    stated_bound: dict = field(default_factory=dict)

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
            "reference": self.reference,
            "physics_error_a2": _finite_or_none(self.physics_a2),
            "physics_error_u": _finite_or_none(self.physics_u),
            "reference_stated_bound": dict(self.stated_bound),
        }


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _available(model: str) -> bool:
    import importlib

    from . import MODELS

    try:
        importlib.import_module(MODELS[model].target.split(":")[0])
    except ImportError:
        return False
    return True


def reference_model() -> str:
    """The most accurate installed model (:data:`REFERENCES`)."""
    for name in REFERENCES:
        if _available(name):
            return name
    raise InputError("no forward model is available for 'auto'")  # pragma: no cover


def _deviation(model: str, options: dict, reference: str, lo: float, hi: float,
               t_max: float) -> tuple[float, float]:
    """Max ``|a2 - a2_ref|`` and ``|u/u_ref - 1|`` over a grid in [lo, hi] x [0, t_max]."""
    from . import evolve

    if model == "table" and options.get("base") == reference:
        from . import table

        inf = table.info(reference)
        if lo >= table.DELTA_MIN:
            return inf.max_abs_a2_error, inf.max_rel_u_error
        return inf.max_abs_a2_error, inf.max_rel_u_error  # below the grid: the base itself
    deltas = np.unique(np.geomspace(lo, hi, 7)) if hi > lo else np.array([lo])
    t = np.concatenate([[0.0], np.geomspace(1e-2, max(t_max, 1e-2), 40)])
    e_a2 = e_u = 0.0
    for d in deltas:
        a = evolve(t, d, model, **options)
        b = evolve(t, d, reference)
        e_a2 = max(e_a2, float(np.max(np.abs(a.a2 - b.a2))))
        e_u = max(e_u, float(np.max(np.abs(a.u / b.u - 1))))
    return e_a2, e_u


def choose(
    delta_range: tuple[float, float],
    t_max: float = 1e4,
    tolerance_a2: float = DEFAULT_TOLERANCE,
    tolerance_u: float | None = None,
) -> Choice:
    """Cheapest model within the tolerances of the reference over ``delta_range``.

    Parameters
    ----------
    delta_range : (float, float)
        Smallest and largest delta the fit can visit.
    t_max : float
        Largest time (tau_c(0)) needed.
    tolerance_a2 : float
        Allowed absolute deviation of a2 from the reference model (e.g. a fraction of the
        smallest a2 error bar).
    tolerance_u : float, optional
        Allowed relative deviation of T/T0 (default: no constraint on u).

    Returns
    -------
    Choice
        With the error bound (deviation + the reference's measured physics error).
    """
    lo = check_scalar("delta_range[0]", delta_range[0], low=0.0, high=0.5, low_inclusive=False)
    hi = check_scalar("delta_range[1]", delta_range[1], low=lo, high=0.5)
    tol_a2 = check_scalar("tolerance_a2", tolerance_a2, low=0.0, low_inclusive=False)
    tol_u = math.inf if tolerance_u is None else check_scalar(
        "tolerance_u", tolerance_u, low=0.0, low_inclusive=False)
    t_max = check_scalar("t_max", t_max, low=0.0)
    ref = reference_model()
    ref_validity = validity(ref)
    phys_a2, phys_u = ref_validity.error(lo, hi)
    bound = ref_validity.stated_bound
    candidates = [("table", {"base": ref}), ("linear", {})]
    considered = []
    for model, options in sorted(candidates, key=lambda c: COST.get(c[0], 1e3)):
        dev_a2, dev_u = _deviation(model, options, ref, lo, hi, t_max)
        label = f"{model}[{options['base']}]" if "base" in options else model
        considered.append((label, dev_a2, dev_u, COST.get(model, 1e3)))
        if dev_a2 <= tol_a2 and dev_u <= tol_u:
            return Choice(model, dict(options), dev_a2 + phys_a2, dev_u + phys_u, True,
                          considered, reference=ref, physics_a2=phys_a2, physics_u=phys_u,
                          stated_bound=bound)
    log.warning("no cheaper model is within tolerance %.3g of %s over delta in [%.3g, %.3g]; "
                "solving %s directly", tol_a2, ref, lo, hi, ref)
    return Choice(ref, {}, phys_a2, phys_u, True, considered, reference=ref,
                  physics_a2=phys_a2, physics_u=phys_u, stated_bound=bound)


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


__all__ = ["choose", "Choice", "solve", "reference_model", "REFERENCES", "COST",
           "DEFAULT_TOLERANCE"]
