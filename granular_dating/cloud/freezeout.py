"""Expanding clouds in physical units: expansion time, collisions per grain, freeze-out, and
whether a cloud can be dated at all (``docs/theory.md``, *Expanding clouds and collisional
freeze-out*, eqs. (E1)-(E15)).

A cloud thrown out by an impact expands homologously with expansion time ``t_e`` (for a
cloud of radius ``R`` whose edge moves at ``v``, ``t_e = R/v``).  Its grains collide a finite
number of times, at most ``t_e/(3 tau_c(0))`` per grain (E12); once the collision rate has
fallen below the expansion rate ``H = 1/(t + t_e)`` (the *freeze-out*), ``a2`` stops changing.
A cloud is **frozen** for dating when fewer than :data:`FROZEN_COLLISIONS` collisions per
grain are left after the first observed epoch: from then on ``a2`` carries no information on
the age.  What can still be said: a lower bound, since a frozen cloud is older at its first
epoch than its *latest datable age* (:func:`latest_datable_age`), and, if the positions of
the grains are observed, the kinematic age ``r/v - t_e`` of the homologous flow.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from astropy import units as u
from scipy.optimize import brentq

from ..base.validation import InputError, as_quantity
from ..kinetics import evolve
from ..kinetics.expansion import (
    FROZEN_COLLISIONS,
    collision_factor,
    collisions_left,
    elastic_collisions_left,
    elastic_freeze_out,
)

logger = logging.getLogger(__name__)

#: Model used for the collision counts of a cloud (valid for delta up to 0.5).
COUNT_MODEL: str = "closure3"

#: Largest delta of :data:`COUNT_MODEL` (its moment tables end at delta' = 0.6).
COUNT_DELTA_MAX: float = 0.5

#: Keys of a scene's ``[cloud]`` table that describe the expansion.
EXPANSION_KEYS: tuple[str, ...] = ("expansion_time", "expansion")


def _positive(value: Any, unit: str, where: str) -> u.Quantity:
    """A single finite quantity > 0 in ``unit``
    (:func:`granular_dating.base.validation.as_quantity`)."""
    return as_quantity(where, value, unit, positive=True, scalar=True)


def expansion_time_from(radius: Any, speed: Any) -> u.Quantity:
    """``t_e = R / v`` (s) of a cloud of radius ``R`` whose edge moves at ``v`` (E1)."""
    r = _positive(radius, "m", "expansion radius")
    v = _positive(speed, "m / s", "expansion speed")
    return (r / v).to(u.s)


def as_expansion_time(value: Any, where: str = "expansion_time") -> u.Quantity | None:
    """``None``, a time (Quantity or string), or ``{"radius": ..., "speed": ...}`` -> s.

    Raises
    ------
    InputError
        A plain number (the unit is needed), a non-time unit, ``<= 0``, NaN, or a mapping
        without exactly the keys ``radius`` and ``speed``.
    """
    if value is None:
        return None
    if isinstance(value, Mapping):
        keys = set(value)
        if keys != {"radius", "speed"}:
            raise InputError(f"{where} = {{radius = ..., speed = ...}} needs exactly the keys "
                             f"radius and speed, got {sorted(keys)}")
        return expansion_time_from(value["radius"], value["speed"])
    return _positive(value, "s", where)


def expansion_from_table(cloud: Mapping[str, Any], src: str = "scene") -> u.Quantity | None:
    """The expansion time of a scene's ``[cloud]`` table (``expansion_time = "..."`` or
    ``expansion = {radius = "...", speed = "..."}``; not both), or ``None``."""
    if "expansion_time" in cloud and "expansion" in cloud:
        raise InputError(f"{src}: [cloud] give expansion_time or expansion, not both")
    for key in EXPANSION_KEYS:
        if key in cloud:
            return as_expansion_time(cloud[key], f"{src}: [cloud] {key}")
    return None


@dataclass(frozen=True)
class Verdict:
    """Whether an expanding cloud can be dated from ``a2`` (see the module docstring).

    Attributes
    ----------
    expansion_time : float
        ``t_e / tau_c(0)``.
    first_age : float
        Age at the first epoch, units of ``tau_c(0)``.
    collisions_left : float
        Collisions per grain still to come after the first epoch.
    frozen : bool
        ``collisions_left < threshold``.
    threshold : float
    message : str
        One line for a warning or a table.
    """

    expansion_time: float
    first_age: float
    collisions_left: float
    frozen: bool
    threshold: float
    message: str


def verdict(expansion_time: Any, first_age: Any = 0.0, *, tau_c0: Any = None,
            delta: float | None = None, threshold: float = FROZEN_COLLISIONS) -> Verdict:
    """Can a cloud with expansion time ``t_e``, first observed at age ``first_age``, be dated?

    Parameters
    ----------
    expansion_time, first_age : float or Quantity
        In units of ``tau_c(0)`` (floats), or times (Quantities) when ``tau_c0`` is given.
    tau_c0 : Quantity, optional
        The initial collision time.
    delta : float, optional
        ``None``: the elastic count (an upper bound up to 0.3 %); otherwise the count of
        :data:`COUNT_MODEL` at this ``delta``.
    threshold : float
        Collisions per grain below which the cloud is frozen.
    """
    if tau_c0 is not None:
        tau = _positive(tau_c0, "s", "tau_c0")
        expansion_time = float((as_expansion_time(expansion_time) / tau).to_value(u.one))
        first_age = float((as_quantity("first_age", first_age, "s", positive=None, scalar=True)
                           / tau).to_value(u.one))
    left = collisions_left(first_age, expansion_time, delta=delta,
                           **({} if delta is None else {"model": COUNT_MODEL}))
    frozen = left < threshold
    head = (f"expanding cloud (t_e = {expansion_time:.3g} tau_c(0)): {left:.3g} collisions "
            f"per grain left after the first epoch (age {first_age:.3g} tau_c(0))")
    if frozen:
        msg = (f"{head}, below {threshold:g}: a2 is frozen and cannot date the impact; what "
               "remains is a lower bound (the age at the first epoch exceeds the latest "
               "datable age) and, with positions, the kinematic age r/v - t_e")
    else:
        msg = f"{head}: a2 still relaxes after the first epoch"
    return Verdict(float(expansion_time), float(first_age), float(left), bool(frozen),
                   float(threshold), msg)


def cloud_verdict(cloud: Any, first_age: Any, threshold: float = FROZEN_COLLISIONS
                  ) -> Verdict:
    """:func:`verdict` for a :class:`~granular_dating.cloud.scene.Cloud` first observed at the age
    ``first_age`` (a time); a cloud of fixed volume is never frozen."""
    s_e = reduced_expansion_time(cloud)
    s1 = float((as_quantity("first_age", first_age, "s", positive=None, scalar=True)
                / cloud.tau_c0).to_value(u.one))
    if s_e is None:
        return Verdict(math.inf, s1, math.inf, False, float(threshold),
                       "fixed volume: the grains keep colliding")
    return verdict(s_e, s1, delta=_count_delta(cloud), threshold=threshold)


# --------------------------------------------------------------------------- a Cloud
def reduced_expansion_time(cloud: Any) -> float | None:
    """``t_e / tau_c(0)`` of a :class:`~granular_dating.cloud.scene.Cloud` (None: fixed volume)."""
    t_e = getattr(cloud, "expansion_time", None)
    if t_e is None:
        return None
    return float((t_e / cloud.tau_c0).to_value(u.one))


def _count_delta(cloud: Any) -> float | None:
    """The cloud's ``delta`` if :data:`COUNT_MODEL` takes it, else ``None`` (then the
    elastic counts are used: upper bounds, since dissipation only cools the gas)."""
    if cloud.delta <= COUNT_DELTA_MAX:
        return cloud.delta
    logger.info("delta = %.3g is beyond %s (<= %g): elastic upper bounds of the counts",
                cloud.delta, COUNT_MODEL, COUNT_DELTA_MAX)
    return None


def cloud_collisions(cloud: Any, after: Any = None) -> float:
    """Collisions per grain still to come after the age ``after`` (Quantity; default the
    impact) in :data:`COUNT_MODEL` at the cloud's ``delta`` (beyond its range: the elastic
    upper bound); ``inf`` for a fixed volume."""
    s_e = reduced_expansion_time(cloud)
    if s_e is None:
        return math.inf
    s1 = 0.0 if after is None else float((_positive(after, "s", "after")
                                           / cloud.tau_c0).to_value(u.one))
    return _model_left(s1, s_e, _count_delta(cloud))


@lru_cache(maxsize=256)
def _model_left(s1: float, s_e: float, delta: float | None) -> float:
    if delta is None:
        return float(elastic_collisions_left(s1, s_e))
    return collisions_left(s1, s_e, delta=delta, model=COUNT_MODEL)


def latest_datable_age(cloud: Any, threshold: float = FROZEN_COLLISIONS) -> u.Quantity:
    """The age after which fewer than ``threshold`` collisions per grain are left (s): a
    first epoch later than this cannot date the impact from ``a2``.  ``inf`` for a fixed
    volume, 0 if the cloud never has that many."""
    s_e = reduced_expansion_time(cloud)
    if s_e is None:
        return math.inf * u.s
    delta = _count_delta(cloud)

    def excess(s1: float) -> float:
        return math.log(max(_model_left(s1, s_e, delta), 1e-300) / threshold)

    if excess(0.0) <= 0.0:
        return 0.0 * u.s
    hi = max(s_e, 1.0)
    while excess(hi) > 0.0:
        hi *= 2.0
    return (brentq(excess, 0.0, hi, rtol=1e-8) * cloud.tau_c0).to(u.s)


def cloud_freeze_out(cloud: Any) -> u.Quantity:
    """Time after the impact when the collision rate falls below ``H`` (s); ``inf`` for a
    fixed volume, 0 for a cloud born frozen (E13 with the model's cooling)."""
    s_e = reduced_expansion_time(cloud)
    if s_e is None:
        return math.inf * u.s
    delta = _count_delta(cloud)
    if delta is None:  # elastic: an upper bound of the freeze-out time
        return (elastic_freeze_out(s_e) * cloud.tau_c0).to(u.s)

    def log_ratio(s: float) -> float:  # ln(nu / H), nu from the model (rho with a3 = 0)
        evo = evolve([s], delta, model=COUNT_MODEL, expansion_time=s_e)
        nu = math.sqrt(evo.u[0]) * float(collision_factor(evo.a2[0])) * (s_e / (s + s_e)) ** 3
        return math.log(nu * (s + s_e))

    if log_ratio(0.0) <= 0.0:
        return 0.0 * u.s
    hi = 2.0 * elastic_freeze_out(s_e) + 1.0  # dissipation only freezes the cloud earlier
    while log_ratio(hi) > 0.0:
        hi *= 2.0
    s_f = brentq(log_ratio, 0.0, hi, rtol=1e-8)
    return (s_f * cloud.tau_c0).to(u.s)


def cloud_summary(cloud: Any) -> dict[str, Any]:
    """Expansion entries of :meth:`Cloud.summary` (empty for a fixed volume)."""
    s_e = reduced_expansion_time(cloud)
    if s_e is None:
        return {}
    return {"expansion_time": cloud.expansion_time, "expansion_time_tau_c0": s_e,
            "collisions_per_grain": cloud.collisions_per_grain,
            "freeze_out_time": cloud.freeze_out_time,
            "latest_datable_age": latest_datable_age(cloud)}


__all__ = [
    "COUNT_DELTA_MAX",
    "COUNT_MODEL",
    "EXPANSION_KEYS",
    "FROZEN_COLLISIONS",
    "Verdict",
    "as_expansion_time",
    "cloud_collisions",
    "cloud_freeze_out",
    "cloud_summary",
    "cloud_verdict",
    "expansion_from_table",
    "expansion_time_from",
    "latest_datable_age",
    "reduced_expansion_time",
    "verdict",
]
