"""Where the closures hold for each restitution-law family (measured, not assumed).

The numbers come from ``granular_dating/data/law_validity.json``, written by
``scripts/validation_laws.py --write-data`` from direct simulations (DSMC, ``docs/validation.md``,
"Restitution-law families").  For each family of :mod:`granular_dating.physics.laws` it holds a
grid in ``theta0 = sqrt(2 T0) / v_c`` (constant eps: a grid in eps), the errors of ``closure3``
and ``closure`` against the simulation at every grid point (``t <= 1e4 tau_c(0)``), and the end
of the domain where the model stays within the simulation's error.  All families are also put
on one axis, ``eps_T`` (:func:`thermal_eps`): the constant restitution with the same initial
cooling rate, i.e. the strength of the dissipation at thermal speeds.

:func:`check_law_domain` is what the cloud and the fit call: ``None`` inside the measured
domain, a one-line warning outside it, and an :class:`~granular_dating.base.validation.InputError`
where the model cannot run at all.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ..base.validation import InputError, check_choice
from . import LAW_MODELS, closure
from .validity import Z2_MEAN_MAX, Z_MAX, shipped_json, validity

#: The shipped measurement (written by ``scripts/validation_laws.py --write-data``).
DATA_FILE: Path = Path(__file__).resolve().parents[1] / "data" / "law_validity.json"

#: Models with a form for any restitution law (``restitution=law.restitution()``).

#: Relative tolerance of a shape parameter for a law to count as the simulated one.
_SAME_SHAPE_RTOL: float = 1e-9

# ----------------------------------------------------------------------------- eps_T
#: Quadrature of :func:`thermal_eps`: ``w = s^2/4`` on a grid fine enough that a kink costs
#: < 1e-7 in ``eps_T`` (trapezoid, 20001 nodes to ``w = 60``: the weight is e^-60 there).
_W = np.concatenate([np.linspace(0.0, 1.0, 5001)[:-1], np.linspace(1.0, 60.0, 15001)])


def thermal_eps(law: Any, theta0: float) -> float:
    """``eps_T``: the constant restitution with the initial cooling rate of ``law`` at ``theta0``.

    ``1 - eps_T^2 = <(1 - eps(g_n)^2) g_n^3> / <g_n^3>`` over the normal relative speeds of
    the colliding pairs of a Maxwellian at ``T0`` (flux weight ``g_n^3 exp(-g_n^2 / 4)``,
    ``g_n`` in ``sqrt(T0)``; ``z = g_n theta0 / sqrt(2)``), which is ``int w e^-w (1 - eps^2)
    dw`` with ``w = g_n^2 / 4``.

    Parameters
    ----------
    law : law object
        Of :mod:`granular_dating.physics.laws` (``shape(z)`` vectorised).
    theta0 : float
        ``sqrt(2 T0) / v_c`` (dimensionless, > 0); ignored for a constant law.

    Returns
    -------
    float
        ``eps_T`` in (0, 1].
    """
    if getattr(law, "kind", None) == "constant":
        return float(np.asarray(law.shape(np.ones(1)), dtype=float)[0])
    z = 2.0 * np.sqrt(_W) * float(theta0) / math.sqrt(2.0)
    eps = np.asarray(law.shape(z), dtype=float)
    f = _W * np.exp(-_W) * (1.0 - eps**2)
    loss = float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(_W)))
    return math.sqrt(max(1.0 - loss, 0.0))


def path_eps(law: Any, theta0: float) -> float:
    """Smallest ``eps_T`` over the cooling from ``theta0`` to zero speed (a monotone law's
    extremes are the ends: ``eps_T(theta0)`` and ``eps`` at zero speed)."""
    at_rest = float(np.asarray(law.shape(np.array([1e-300])), dtype=float)[0])
    return min(thermal_eps(law, theta0), at_rest)


# ----------------------------------------------------------------------------- summary
def _limit(cases: list[dict], model: str) -> dict:
    """End of the domain of ``model`` along a family's grid (weak to strong dissipation)."""
    last, first_out = None, None
    for row in cases:
        m = row["models"].get(model, {})
        if m.get("within_error"):
            last = row
            continue
        first_out = row
        break
    inside = [r["models"][model] for r in cases
              if last is not None and r["eps_T"] >= last["eps_T"] and "max_z_a2" in
              r["models"].get(model, {})]
    outside = first_out["models"].get(model, {}) if first_out else {}
    return {
        "max_within": None if last is None else last["x"],
        "eps_T_at_max_within": None if last is None else last["eps_T"],
        "first_outside": None if first_out is None else first_out["x"],
        "eps_T_first_outside": None if first_out is None else first_out["eps_T"],
        "max_abs_a2_error_within": max((m["max_abs_a2_error"] for m in inside), default=None),
        "max_rel_u_error_within": max((m["max_rel_u_error"] for m in inside), default=None),
        "max_abs_a2_error_outside": outside.get("max_abs_a2_error"),
        "failed_outside": outside.get("failed"),
    }


def domain_summary(results: dict) -> dict:
    """The measured domains from the per-case comparisons of ``scripts/validation_laws.py``.

    ``results[family]["cases"]`` is the family's grid from weak to strong dissipation
    (increasing ``theta0``; constant: decreasing eps), each row with ``x``, ``eps_T`` and
    ``models[model]["within_error"]``.  Adds ``domain[model]`` to every family and returns
    ``{"families": ..., "eps_T_domain": {model: ...}}``: the smallest ``eps_T`` down to which
    every simulated case of every family (sorted by ``eps_T``) is within error.
    """
    fams = {}
    for family, entry in results.items():
        fams[family] = {**entry, "domain": {m: _limit(entry["cases"], m) for m in LAW_MODELS}}
    overall = {}
    for model in LAW_MODELS:
        rows = sorted(((r["eps_T"], f, r) for f, e in results.items() for r in e["cases"]
                       if model in r["models"]), key=lambda a: -a[0])
        lo, out = None, None
        for eps_t, family, row in rows:
            if row["models"][model].get("within_error"):
                lo = eps_t
                continue
            out = (eps_t, f"{family} at {results[family]['grid_variable']} = {row['x']:.3g}")
            break
        overall[model] = {"eps_T_min_within": 1.0 if lo is None else lo,
                          "first_outside": None if out is None else out[1],
                          "eps_T_first_outside": None if out is None else out[0]}
    return {"families": fams, "eps_T_domain": overall}


# ----------------------------------------------------------------------------- reader
@lru_cache(maxsize=1)
def load() -> dict:
    """The shipped measurement (``{}`` when the file is missing)."""
    return shipped_json("law_validity.json")


def _same_shape(law: Any, ref: dict) -> bool:
    """Whether ``law`` has the shape of the simulated reference law (any scale)."""
    rec = law.record()
    if rec.get("kind") != ref.get("kind"):
        return False
    keys = {"power": ("exponent",), "exponential": ("eps0",), "tabulated": ("v", "eps"),
            "viscoelastic": ()}.get(rec["kind"])
    if keys is None:
        return False
    for k in keys:
        a = np.atleast_1d(np.asarray([float(str(x).split()[0]) for x in np.atleast_1d(rec[k])]))
        b = np.atleast_1d(np.asarray([float(str(x).split()[0]) for x in np.atleast_1d(ref[k])]))
        if a.shape != b.shape or not np.allclose(a, b, rtol=_SAME_SHAPE_RTOL, atol=0.0):
            return False
    return True


def _refuse_model(law: Any, model: str, theta0: float | None) -> None:
    """Raise where ``model`` cannot run this law at all."""
    if model not in LAW_MODELS:
        raise InputError(f"model must be one of {', '.join(LAW_MODELS)} for a {law.kind} "
                         f"restitution law (the other models are viscoelastic only), got "
                         f"{model!r}")
    if law.kind == "constant":
        return
    delta = (theta0 / math.sqrt(2.0)) ** 0.2
    closure.check_options(delta, closure.DEFAULT_RTOL, law.restitution())


def check_law_domain(law: Any, theta0: Any, model: str = "closure3") -> str | None:
    """Whether ``model`` was measured to hold for ``law`` at ``theta0``.

    Parameters
    ----------
    law : law object
        A restitution law of :mod:`granular_dating.physics.laws`.
    theta0 : float
        ``sqrt(2 T0) / v_c`` at the impact (dimensionless, > 0; ``law.theta0(T0)``); ignored
        (may be None) for a ``Constant`` law.  The gas only cools afterwards, so ``theta0``
        is the strongest dissipation of a law whose eps falls with speed.
    model : str
        ``"closure3"`` (default) or ``"closure"``; a ``Viscoelastic`` law also takes the
        viscoelastic-only models of ``granular_dating/data/validity.json``.

    Returns
    -------
    str or None
        ``None`` inside the measured domain (``t <= 1e4 tau_c(0)``, the simulated span);
        otherwise one line saying where the simulation puts the domain's end and how large
        the model's error was there.

    Raises
    ------
    InputError
        ``theta0`` not a finite positive number, ``law`` not a law object, a model without a
        form for this law, or a ``theta0`` beyond the model's collision-moment tables.
    """
    kind = getattr(law, "kind", None)
    if kind is None or not hasattr(law, "shape"):
        raise InputError(f"law must be a restitution-law object of granular_dating.physics.laws"
                         f", got {law!r}")
    model = check_choice("model", model, sorted(set(LAW_MODELS) | (
        {"sonine2", "linear", "boltzmann"} if kind == "viscoelastic" else set())))
    th = None
    if kind != "constant":
        try:
            th = float(getattr(theta0, "value", theta0))
        except (TypeError, ValueError):
            th = math.nan
        if not (math.isfinite(th) and th > 0):
            raise InputError(f"theta0 must be a finite number > 0 (sqrt(2 T0)/v_c), got "
                             f"{theta0!r}")
    if kind == "viscoelastic" and model not in LAW_MODELS:
        return _viscoelastic_only(model, th)
    _refuse_model(law, model, th)
    data = load()
    if not data:
        return f"{model} with a {kind} law: no measurement against direct simulation shipped"
    span = f"t <= {data['times']['t_max']:g} tau_c(0)"
    if kind == "constant":
        eps = thermal_eps(law, 1.0)
        d = data["families"]["constant"]["domain"][model]
        if d["max_within"] is not None and eps >= d["max_within"] * (1 - 1e-12):
            return None
        return (f"{model} with constant eps = {eps:g}: outside the domain measured against "
                f"direct simulation (within error for eps >= {_fmt(d['max_within'])}, {span}; "
                f"at eps = {_fmt(d['first_outside'])} its a2 was off by "
                f"{_fmt(d['max_abs_a2_error_outside'])})")
    for family, entry in data["families"].items():
        if family == "constant" or not _same_shape(law, entry["law"]):
            continue
        d = entry["domain"][model]
        limit = d["max_within"]
        if kind == "viscoelastic":
            limit = max(limit or 0.0, _viscoelastic_theta0_max(model))
        if limit and th <= limit * (1 + 1e-9):
            return None
        return (f"{model} with this {kind} law at theta0 = {th:.3g}: outside the domain "
                f"measured against direct simulation (within error up to theta0 = "
                f"{_fmt(limit)}, eps_T = {_fmt(d['eps_T_at_max_within'])}, {span}; at theta0 = "
                f"{_fmt(d['first_outside'])} its a2 was off by "
                f"{_fmt(d['max_abs_a2_error_outside'])})")
    g = data["eps_T_domain"][model]
    e = path_eps(law, th)
    if e >= g["eps_T_min_within"] * (1 - 1e-12):
        return None
    return (f"{model} with this {kind} law at theta0 = {th:.3g}: its dissipation at thermal "
            f"speeds (eps_T = {e:.3f}) is stronger than anywhere the model was measured to hold "
            f"(every simulated law family was within error for eps_T >= "
            f"{g['eps_T_min_within']:.3f}, {span}; this law's shape itself was not simulated)")


def _fmt(x: Any) -> str:
    return "n/a" if x is None else f"{x:.3g}"


def _viscoelastic_theta0_max(model: str) -> float:
    """``theta0 = sqrt(2) delta^5`` of the viscoelastic validity's largest delta within."""
    return math.sqrt(2.0) * validity(model).delta_max_within_error ** 5


def _viscoelastic_only(model: str, theta0: float) -> str | None:
    delta = (theta0 / math.sqrt(2.0)) ** 0.2
    d_max = validity(model).delta_max_within_error
    if delta <= d_max * (1 + 1e-9):
        return None
    return (f"{model} with the viscoelastic law at delta = {delta:.3g} (theta0 = {theta0:.3g}): "
            f"outside the domain measured against direct simulation (delta <= {d_max:g}, "
            "docs/validation.md)")


__all__ = [
    "DATA_FILE",
    "LAW_MODELS",
    "Z2_MEAN_MAX",
    "Z_MAX",
    "check_law_domain",
    "domain_summary",
    "load",
    "path_eps",
    "thermal_eps",
]
