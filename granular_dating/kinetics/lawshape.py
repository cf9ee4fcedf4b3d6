"""What the forward models and their tables need of a restitution law with a speed scale.

For a one-scale law ``eps = f(v / v_c)`` the gas is that of the ``restitution`` callable
``x -> f(x^5)`` at the effective dissipation parameter ``delta = (sqrt(T0) / v_c)^(1/5)``
(docs/theory.md, "Restitution laws"): the scale only moves a cloud along the ``delta`` axis.
A law's table (:mod:`granular_dating.kinetics.table`) is therefore keyed by the law's *shape*
(its record at the unit scale ``v_c = 1 m/s``, :func:`shape_record`) and spans the law's
domain in ``delta`` (:func:`law_delta_range`).

The domain runs from :data:`LAW_DELTA_MIN` up to the largest ``delta`` where the base model
was measured against direct simulation to hold for the law
(:func:`granular_dating.kinetics.law_validity.check_law_domain` at
``theta0 = sqrt(2 T0) / v_c = sqrt(2) delta^5``, docs/validation.md), and never beyond what the
base model accepts.  Without a shipped measurement it is provisional: up to where the law's
thermal restitution ``eps_T`` (:func:`granular_dating.kinetics.law_validity.thermal_eps`) falls
to :data:`EPS_THERMAL_MIN` (strong dissipation, where the Sonine expansion breaks down:
Brilliantov & Pöschel, EPL 75, 188 (2006)).
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from ..base.validation import InputError

#: Models that solve any restitution law (``restitution=`` option) and can be tabulated.
LAW_BASES: tuple[str, ...] = ("closure", "closure3")

#: Lower end of a law's table in the effective delta (below it the gas is as good as elastic
#: for a law that is elastic below its scale, and the base model is solved directly).
LAW_DELTA_MIN: float = 0.02

#: Provisional upper end of a law's domain (no shipped measurement): ``eps_T`` at least this.
EPS_THERMAL_MIN: float = 0.6

#: Nodes in ``ln delta`` on which the domain's upper end is located.
DOMAIN_NODES: int = 241


def _plain_record(law: Any) -> dict[str, Any]:
    rec = dict(law.record())
    for key in ("source", "speed_range"):  # what was measured where: not the gas's physics
        rec.pop(key, None)
    return rec


def shape_record(law: Any) -> dict[str, Any]:
    """The law's record at the unit scale ``v_c = 1 m/s`` (its shape; no citation, no
    measured speed range)."""
    import astropy.units as u  # deferred: astropy.units, 0.7 s, only with a law

    try:
        unit = law.with_scale(1.0 * u.m / u.s)
    except (InputError, AttributeError, TypeError, ValueError):
        unit = law  # a law whose scale is fixed by its definition (a table of eps(v))
    return _plain_record(unit)


def shape_key(law: Any) -> str:
    """A stable string of :func:`shape_record` (the law tables' key)."""
    return json.dumps(shape_record(law), sort_keys=True, default=str)


def shape_label(law: Any) -> str:
    """Short name of the law's shape, e.g. ``"power"``."""
    return str(law.kind)


def restitution_of(law: Any) -> Any:
    """The law's ``restitution`` callable ``x -> f(x^5)`` (the models' ``restitution=``)."""
    return law.restitution()


def base_delta_max(base: str, law: Any = None) -> float:
    """Largest delta the base model accepts for the law's restitution callable: the
    model's own range, or as far as the law's collision moments are computed
    (``delta' = delta 2^(1/10)`` at the impact)."""
    from . import MODELS, closure  # deferred: kinetics.closure, 3.8 s, with its moment tables

    hi = float(min(MODELS[base].delta_range[1], closure.TABLE_DELTA_PRIME_MAX / 2.0**0.1))
    dp_max = getattr(restitution_of(law), "delta_prime_max", None) if law is not None else None
    return max(hi, float(dp_max) / 2.0**0.1) if dp_max is not None else hi


def _theta0(delta: float) -> float:
    return math.sqrt(2.0) * delta**5


def domain_delta_max(law: Any, base: str, hi: float) -> tuple[float, str]:
    """The largest ``delta <= hi`` up to which ``base`` holds for ``law``, and how it is
    known: ``"measured"`` (every node below it inside the measured domain) or
    ``"provisional"`` (no measurement shipped: ``eps_T >= EPS_THERMAL_MIN``)."""
    from . import law_validity  # deferred: kinetics.law_validity, 3.7 s, the shipped measurement

    nodes = np.geomspace(LAW_DELTA_MIN, hi, DOMAIN_NODES)
    if law_validity.load():
        last = LAW_DELTA_MIN
        for d in nodes:
            try:
                if law_validity.check_law_domain(law, _theta0(float(d)), base) is not None:
                    break
            except InputError:
                break
            last = float(d)
        return last, "measured"
    last = LAW_DELTA_MIN
    for d in nodes:
        if law_validity.thermal_eps(law, _theta0(float(d))) < EPS_THERMAL_MIN:
            break
        last = float(d)
    return last, "provisional"


#: Domains found, by (law shape, base).
_DOMAINS: dict[tuple[str, str], tuple[float, float, str]] = {}


def law_domain(law: Any, base: str = "closure3") -> tuple[float, float, str]:
    """``(low, high, how)``: the law's domain in the effective delta and whether its upper
    end was ``"measured"`` or is ``"provisional"`` (module docstring); cached per shape."""
    key = (shape_key(law), base)
    if key not in _DOMAINS:
        hi, how = domain_delta_max(law, base, base_delta_max(base, law))
        _DOMAINS[key] = (LAW_DELTA_MIN, hi, how)
    return _DOMAINS[key]


def law_delta_range(law: Any, base: str = "closure3") -> tuple[float, float]:
    """The law's domain in the effective delta: ``(LAW_DELTA_MIN, upper end)``.

    Raises
    ------
    InputError
        If the domain is empty (the law dissipates strongly already at the smallest delta).
    """
    lo, hi, _ = law_domain(law, base)
    if not hi > lo:
        raise InputError(f"law {shape_label(law)}: {base} does not hold for it even at "
                         f"delta = {lo:g} (theta0 = {_theta0(lo):.3g}): no domain to fit in")
    return (lo, float(hi))


__all__ = ["LAW_BASES", "LAW_DELTA_MIN", "EPS_THERMAL_MIN", "shape_record", "shape_key",
           "shape_label", "restitution_of", "law_delta_range", "law_domain", "domain_delta_max",
           "base_delta_max"]
