"""What the forward models and their tables need of a restitution law with a speed scale.

For a one-scale law ``eps = f(v / v_c)`` the gas is that of the ``restitution`` callable
``x -> f(x^5)`` at the effective dissipation parameter ``delta = (sqrt(T0) / v_c)^(1/5)``
(docs/theory.md, "Restitution laws"): the scale only moves a cloud along the ``delta`` axis.
A law's table (:mod:`granular_dating.kinetics.table`) is therefore keyed by the law's *shape*
(its record at the unit scale ``v_c = 1 m/s``, :func:`shape_record`) and spans the law's
domain in ``delta`` (:func:`law_delta_range`).

The domain is provisional until it is measured against direct simulation: from
:data:`LAW_DELTA_MIN` up to the ``delta`` where ``eps`` at the thermal speed
``theta0 = sqrt(2 T0) / v_c = sqrt(2) delta^5`` falls to :data:`EPS_THERMAL_MIN` (strong
dissipation, where the Sonine expansion breaks down: Brilliantov & Pöschel, EPL 75, 188
(2006)), and never beyond what the base model accepts.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from ..validation import InputError

#: Models that solve any restitution law (``restitution=`` option) and can be tabulated.
LAW_BASES: tuple[str, ...] = ("closure", "closure3")

#: Lower end of a law's table in the effective delta (below it the gas is as good as elastic
#: for a law that is elastic below its scale, and the base model is solved directly).
LAW_DELTA_MIN: float = 0.02

#: Provisional upper end of a law's domain: ``eps`` at the thermal speed ``theta0`` at least this.
EPS_THERMAL_MIN: float = 0.6


def _plain_record(law: Any) -> dict[str, Any]:
    rec = dict(law.record())
    for key in ("source", "speed_range"):  # what was measured where: not the gas's physics
        rec.pop(key, None)
    return rec


def shape_record(law: Any) -> dict[str, Any]:
    """The law's record at the unit scale ``v_c = 1 m/s`` (its shape; no citation, no
    measured speed range)."""
    import astropy.units as u  # deferred: astropy only with a law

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
    from . import MODELS, closure  # deferred: the closure module with its moment tables

    hi = float(min(MODELS[base].delta_range[1], closure.TABLE_DELTA_PRIME_MAX / 2.0**0.1))
    dp_max = getattr(restitution_of(law), "delta_prime_max", None) if law is not None else None
    return max(hi, float(dp_max) / 2.0**0.1) if dp_max is not None else hi


def thermal_delta_max(law: Any, eps_min: float = EPS_THERMAL_MIN) -> float:
    """The delta where ``eps(theta0 = sqrt(2) delta^5)`` first falls below ``eps_min``
    (``inf`` if it never does on ``delta <= 10``)."""
    d = np.geomspace(1e-3, 10.0, 4001)
    eps = np.asarray(law.shape(math.sqrt(2.0) * d**5), dtype=float)
    below = np.flatnonzero(eps < eps_min)
    return float(d[below[0] - 1]) if below.size and below[0] > 0 else (
        float(d[0]) if below.size else math.inf)


def law_delta_range(law: Any, base: str = "closure3") -> tuple[float, float]:
    """The law's domain in the effective delta: ``(LAW_DELTA_MIN, upper end)``.

    Raises
    ------
    InputError
        If the domain is empty (the law dissipates strongly already at the smallest delta).
    """
    hi = min(thermal_delta_max(law), base_delta_max(base, law))
    if not hi > LAW_DELTA_MIN:
        raise InputError(f"law {shape_label(law)}: eps at the thermal speed is below "
                         f"{EPS_THERMAL_MIN:g} already at delta = {LAW_DELTA_MIN:g}: no domain "
                         "where the kinetic models hold")
    return (LAW_DELTA_MIN, float(hi))


__all__ = ["LAW_BASES", "LAW_DELTA_MIN", "EPS_THERMAL_MIN", "shape_record", "shape_key",
           "shape_label", "restitution_of", "law_delta_range", "thermal_delta_max",
           "base_delta_max"]
