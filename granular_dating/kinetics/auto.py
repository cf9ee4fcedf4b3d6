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

import importlib
import logging
import math
from dataclasses import dataclass, field

import numpy as np

from ..base.cache import json_float
from ..base.validation import InputError, check_scalar
from . import ACCELERATED, MODELS, check_model_options, evolve, get_solver
from .validity import validity

log = logging.getLogger(__name__)

#: Relative cost per call on 50 times (benchmarks/bench_models.py; the table is 1):
#: ``ModelSpec.cost``.
COST: dict[str, float] = {n: s.cost for n, s in MODELS.items() if s.cost is not None}

#: Reference models, most accurate first (the first installed one is used):
#: ``ModelSpec.reference_rank``.
REFERENCES: tuple[str, ...] = tuple(sorted(
    (n for n, s in MODELS.items() if s.reference_rank is not None),
    key=lambda n: MODELS[n].reference_rank))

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
    deviation_within_tolerance : bool
        Whether the chosen model's *deviation from the reference* (numerics, e.g. a table
        against its base) is within the requested tolerances; it says nothing of the
        physics error.
    considered : list
        ``(label, deviation_a2, deviation_u, cost)`` of every candidate tried.
    reference : str
        The reference model.
    physics_a2, physics_u : float
        The reference's largest measured deviation from direct simulation over the delta
        range (it includes the simulation's own noise, ~0.002 in a2).
    stated_bound : dict
        The reference's stated error bound, when it has one
        (:meth:`.validity.StatedBound.record`), else empty.
    """

    model: str
    options: dict
    error_a2: float
    error_u: float
    deviation_within_tolerance: bool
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
            "error_a2": json_float(self.error_a2),
            "error_u": json_float(self.error_u),
            "deviation_within_tolerance": self.deviation_within_tolerance,
            "reference": self.reference,
            "physics_error_a2": json_float(self.physics_a2),
            "physics_error_u": json_float(self.physics_u),
            "reference_stated_bound": dict(self.stated_bound),
        }


def _available(model: str) -> bool:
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
    if model == "table" and options.get("base") == reference:
        from . import table  # deferred: kinetics.table, 3.1 s, only for the table model

        if hi < table.DELTA_MIN:  # wholly below the grid: the table solves the base itself
            return 0.0, 0.0
        inf = table.info(reference)
        return inf.max_abs_a2_error, inf.max_rel_u_error
    deltas = np.unique(np.geomspace(lo, hi, 7)) if hi > lo else np.array([lo])
    t = np.concatenate([[0.0], np.geomspace(1e-2, max(t_max, 1e-2), 40)])
    e_a2 = e_u = 0.0
    for d in deltas:
        a = evolve(t, d, model, **options)
        b = evolve(t, d, reference, accelerate=False)  # the reference itself, not its table
        e_a2 = max(e_a2, float(np.max(np.abs(a.a2 - b.a2))))
        e_u = max(e_u, float(np.max(np.abs(a.u / b.u - 1))))
    return e_a2, e_u


def _candidates(reference: str) -> list[tuple[str, dict]]:
    """What :func:`choose` tries, cheapest first: the table on the reference, then every
    model of the registry with a cost below the reference's that needs no option."""
    ref_cost = COST.get(reference, math.inf)
    direct = [(n, {}) for n, s in MODELS.items()
              if n not in ("table", reference) and s.cost is not None and s.cost < ref_cost
              and not s.needs]
    table = [("table", {"base": reference})] if MODELS[reference].table_base else []
    return sorted(table + direct, key=lambda c: COST[c[0]])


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
    bound = ref_validity.stated_bound.record() if ref_validity.stated_bound else {}
    candidates = _candidates(ref)
    considered = []
    for model, options in candidates:
        dev_a2, dev_u = _deviation(model, options, ref, lo, hi, t_max)
        label = f"{model}[{options['base']}]" if "base" in options else model
        considered.append((label, dev_a2, dev_u, COST.get(model, 1e3)))
        if dev_a2 <= tol_a2 and dev_u <= tol_u:
            return Choice(model, dict(options), dev_a2 + phys_a2, dev_u + phys_u, True,
                          considered, reference=ref, physics_a2=phys_a2, physics_u=phys_u,
                          stated_bound=bound)
    log.warning("no cheaper model is within tolerance %.3g of %s over delta in [%.3g, %.3g]; "
                "solving %s directly", tol_a2, ref, lo, hi, ref)
    considered.append((ref, 0.0, 0.0, COST.get(ref, 1e3)))
    return Choice(ref, {}, phys_a2, phys_u, True, considered, reference=ref,
                  physics_a2=phys_a2, physics_u=phys_u, stated_bound=bound)


def solve(t: np.ndarray, delta: float, tolerance: float = DEFAULT_TOLERANCE,
          delta_max: float | None = None, rtol: float | None = None):
    """Solve with the model :func:`choose` picks for ``delta`` (or ``[delta, delta_max]``)."""
    hi = delta if delta_max is None else max(delta, float(delta_max))
    choice = choose((delta, hi), float(np.max(t, initial=0.0)), tolerance)
    opts = dict(choice.options)
    if rtol is not None and "rtol" in MODELS[choice.model].options:
        opts["rtol"] = rtol
    return get_solver(choice.model)(t, delta, **opts)


def physics_error(model: str, delta_range: tuple[float, float]) -> tuple[float, float, str]:
    """The error of ``model`` against the Boltzmann equation over ``delta_range``.

    Returns ``(a2, u, source)``: the model's stated bound where it has one
    (``"boltzmann"``: the largest ``a2_rel |a2| + a2_abs`` and ``u_rel`` over the range, linear
    in delta between the simulated values, with the largest ``|a2|`` of the model over it),
    else the largest deviation measured against direct simulation (:mod:`.validity`; it
    includes the simulation's own noise, ~0.002 in ``a2``); infinite where the range was not
    measured.
    """
    v = validity(model)
    lo, hi = delta_range
    m_a2, m_u = v.error(lo, hi)
    bound = v.stated_bound
    if bound is not None and hi <= max(bound.delta) * 1.001:
        t = np.concatenate([[0.0], np.geomspace(1e-2, 1e6, 60)])
        a2_max = max(float(np.max(np.abs(evolve(t, float(d), model).a2)))
                     for d in np.geomspace(lo, hi, 9))
        s_a2, u_rel = bound.over(lo, hi, a2_max)
        if s_a2 <= m_a2 and u_rel <= m_u:
            return s_a2, u_rel, "stated bound (docs/validation.md)"
    return m_a2, m_u, "largest deviation measured against direct simulation (docs/validation.md)"


def _candidate(label: str, method: str, dev_a2: float, dev_u: float, cost: float,
               chosen: bool) -> dict:
    return {"label": label, "method": method,
            "numerical_error_a2": json_float(dev_a2),
            "numerical_error_u": json_float(dev_u),
            "relative_cost": cost, "chosen": chosen}


def _resolve_auto(info: dict, delta_range: tuple[float, float], t_max: float, tol_a2: float,
                  tolerance_u: float | None) -> tuple[str, dict, str, float, float]:
    """:func:`resolve` for ``"auto"``: :func:`choose`, recorded in ``info``; returns
    ``(name, options, physics, numerical_error_a2, numerical_error_u)``."""
    lo, hi = delta_range
    choice = choose((lo, hi), t_max, tol_a2, tolerance_u)
    name, opts = choice.model, dict(choice.options)
    physics = choice.reference
    num_a2 = choice.error_a2 - choice.physics_a2 if math.isfinite(choice.error_a2) else 0.0
    num_u = choice.error_u - choice.physics_u if math.isfinite(choice.error_u) else 0.0
    info["reference"] = choice.reference
    info["reference_stated_bound"] = dict(choice.stated_bound)
    info["candidates"] = [_candidate(lab, "table" if lab.startswith("table") else "direct",
                                     da, du, cost, lab == choice.label)
                          for lab, da, du, cost in choice.considered]
    info["reason"] = (
        f"the cheapest candidate whose numerical error against the most accurate model "
        f"({choice.reference}) is within the fit's tolerance (|da2| <= {tol_a2:.2g})"
        if choice.model == "table" or choice.model != choice.reference else
        f"no cheaper candidate is within the fit's tolerance (|da2| <= {tol_a2:.2g}): "
        f"{choice.reference} is solved directly")
    return name, opts, physics, num_a2, num_u


def _resolve_named(info: dict, model: str, options: dict, tol_a2: float, tol_u: float,
                   accelerate: bool) -> tuple[str, dict, str, float, float]:
    """:func:`resolve` for a named model: through its certified table when it may, recorded
    in ``info``; returns ``(name, options, physics, numerical_error_a2, numerical_error_u)``."""
    name, opts = model, dict(options)
    physics = opts.get("base", "sonine2") if model == "table" else model
    num_a2 = num_u = 0.0
    candidates = []
    if model == "table":
        from . import table  # deferred: kinetics.table, 3.1 s, when a table is used

        t_info = table.info(physics)
        num_a2, num_u = t_info.max_abs_a2_error, t_info.max_rel_u_error
        candidates.append(_candidate(f"table[{physics}]", "table", num_a2, num_u,
                                     COST["table"], True))
        info["reason"] = "the table was requested"
    elif model in ACCELERATED and accelerate and not options:
        from . import table  # deferred: kinetics.table, 3.1 s, when a table is used

        t_info = table.info(model)
        e_a2, e_u = t_info.max_abs_a2_error, t_info.max_rel_u_error
        ok = e_a2 <= tol_a2 and e_u <= tol_u
        candidates.append(_candidate(f"table[{model}]", "table", e_a2, e_u, COST["table"],
                                     ok))
        candidates.append(_candidate(model, "direct", 0.0, 0.0, COST.get(model, 1e3),
                                     not ok))
        if ok:
            name, opts = "table", {"base": model}
            num_a2, num_u = e_a2, e_u
            info["reason"] = (f"{model} through its certified table (stated error "
                              f"|da2| <= {e_a2:.1e}, |du/u| <= {e_u:.1e}, within the "
                              f"fit's tolerance |da2| <= {tol_a2:.2g})")
        else:
            info["reason"] = (f"the table of {model} states |da2| <= {e_a2:.1e}, "
                              f"|du/u| <= {e_u:.1e}, more than the fit's tolerance "
                              f"(|da2| <= {tol_a2:.2g}): {model} is solved directly")
    else:
        candidates.append(_candidate(model, "direct", 0.0, 0.0, COST.get(model, 1e3), True))
        info["reason"] = (
            "accelerate = false: solved directly" if model in ACCELERATED and not accelerate
            else f"model options {sorted(options)} given: solved directly"
            if model in ACCELERATED else f"{model} has no table: solved directly")
    info["candidates"] = candidates
    return name, opts, physics, num_a2, num_u


def resolve(model: str, options: dict, *, delta_range: tuple[float, float], t_max: float,
            tolerance_a2: float | None, tolerance_u: float | None = None,
            accelerate: bool = True, smallest_a2_error: float | None = None,
            smallest_temperature_error: float | None = None) -> tuple[str, dict, dict]:
    """The forward model a fit evaluates, and why: ``(model, options, model_info)``.

    ``"auto"`` is :func:`choose`.  A named model that a table can serve
    (:data:`granular_dating.kinetics.ACCELERATED`) and is given no options is evaluated
    through its certified table (``"table"`` with ``base=model``) when ``accelerate`` and
    the table's stated error is within the tolerances; otherwise it is solved directly, and
    ``model_info["reason"]`` says why.

    Parameters
    ----------
    model : str
        The requested model.
    options : dict
        Its options (without ``accelerate``).
    delta_range : (float, float)
        Smallest and largest delta the fit can visit.
    t_max : float
        Largest time, units of tau_c(0).
    tolerance_a2, tolerance_u : float, optional
        Numerical error allowed in ``a2`` (absolute; default :data:`DEFAULT_TOLERANCE`) and in
        ``u = T/T0`` (relative; default: no constraint).
    accelerate : bool
        Allow the table for a named model.
    smallest_a2_error, smallest_temperature_error : float, optional
        The smallest error bar of the ``a2`` data (absolute) and of the temperatures
        (relative), for the comparison with the physics error.

    Returns
    -------
    (str, dict, dict)
        Model name for :func:`granular_dating.kinetics.evolve_batch`, its options, and the
        JSON-ready ``model_info`` (documented in ``docs/dating.md``).
    """
    if model != "auto":
        if model not in MODELS:
            raise InputError(f"model must be one of {', '.join(MODELS)}; got {model!r}")
        check_model_options(model, options)
    tol_a2 = DEFAULT_TOLERANCE if tolerance_a2 is None else float(tolerance_a2)
    tol_u = math.inf if tolerance_u is None else float(tolerance_u)
    lo, hi = (float(delta_range[0]), float(delta_range[1]))
    info: dict = {"requested": model, "tolerance_a2": tol_a2,
                  "tolerance_u": json_float(tol_u)}
    if model == "auto":
        name, opts, physics, num_a2, num_u = _resolve_auto(info, (lo, hi), t_max, tol_a2,
                                                           tolerance_u)
    else:
        name, opts, physics, num_a2, num_u = _resolve_named(info, model, options, tol_a2,
                                                            tol_u, accelerate)
    p_a2, p_u, source = physics_error(physics, (lo, hi)) if physics in MODELS else (
        math.inf, math.inf, "not measured")
    label = f"table[{opts['base']}]" if name == "table" else name
    info.update({
        "model": physics, "method": "table" if name == "table" else "direct", "label": label,
        "options": dict(opts),
        "numerical_error_a2": num_a2, "numerical_error_u": num_u,
        "numerical_error_within_tolerance": bool(num_a2 <= tol_a2 and num_u <= tol_u),
        "physics_error_a2": json_float(p_a2), "physics_error_u": json_float(p_u),
        "physics_error_source": source,
        "error_a2": json_float(p_a2 + num_a2), "error_u": json_float(p_u + num_u),
        "delta_range": [lo, hi],
        "smallest_a2_error": smallest_a2_error,
        "smallest_temperature_error": smallest_temperature_error,
    })
    warnings = model_error_warnings(physics, (lo, hi), p_a2, p_u, smallest_a2_error,
                                    smallest_temperature_error)
    info["warnings"] = warnings
    log.info("forward model: %s (%s); physics error |da2| <= %s, |du/u| <= %s (%s)", label,
             info["reason"], _fmt(p_a2), _fmt(p_u), source)
    for w in warnings:  # the fit's summary and the CLI report them (summary["warnings"])
        log.info("model warning: %s", w)
    return name, opts, info


def model_error_prefix(physics: str) -> str:
    """How a warning of :func:`model_error_warnings` for ``physics`` begins."""
    return f"model {physics}: its error against the Boltzmann equation over delta in "


def model_error_warnings(physics: str, delta_range: tuple[float, float], error_a2: float,
                         error_u: float, smallest_a2_error: float | None,
                         smallest_temperature_error: float | None) -> list[str]:
    """A warning when the model's physics error over ``delta_range`` exceeds a third of the
    smallest data error (``a2`` absolute, ``T`` relative); ``[]`` otherwise."""
    lo, hi = delta_range
    worse = []
    if smallest_a2_error is not None and not error_a2 <= smallest_a2_error / 3:
        worse.append(f"a2: {_fmt(error_a2)} against the smallest a2 error "
                     f"{smallest_a2_error:.2g}")
    if smallest_temperature_error is not None and not error_u <= smallest_temperature_error / 3:
        worse.append(f"T: {_fmt(error_u)} relative against the smallest relative T error "
                     f"{smallest_temperature_error:.2g}")
    if not worse:
        return []
    return [model_error_prefix(physics) + f"[{lo:.3g}, {hi:.3g}] exceeds a third of the "
            "smallest data error (" + "; ".join(worse) + "): the posterior can be biased by "
            "the model" + (" (the 'boltzmann' model is the most accurate)"
                           if physics != "boltzmann" else "")
            + "; to carry the model's error in the likelihood, set [model] model_error = "
            "\"include\" (fit(..., model_error=\"include\"), docs/dating.md)"]


def _fmt(x: float) -> str:
    return f"{x:.2g}" if math.isfinite(x) else "unmeasured"


__all__ = ["choose", "Choice", "solve", "resolve", "physics_error", "reference_model",
           "model_error_warnings", "model_error_prefix",
           "REFERENCES", "COST", "DEFAULT_TOLERANCE"]
