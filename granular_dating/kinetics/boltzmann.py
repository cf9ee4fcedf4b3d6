"""Model ``"boltzmann"``: an untruncated closure corrected against direct simulation.

Evidence (``docs/validation.md``, data in ``granular_dating/data/boltzmann_dsmc.npz``): a DSMC
of the homogeneous Boltzmann equation with the exact contact law (delta = 0.01 ... 0.3,
t <= 1e4 tau_c(0), 1e6 particle-equivalents per point) shows that

* the ``a2`` closure with collision moments *not* expanded in ``delta'`` (``"closure"``) gets
  ``T(t)`` right to ~1e-3 but its ``|a2|`` is ~10 % too small once the higher Sonine modes
  have relaxed (the error of keeping only ``a2``);
* the ``a2 + a3`` closure (``"closure3"``) agrees with the simulation within its errors.

The model is the base closure times fitted corrections,

    u(t)  = u_base(t) * exp(epsilon(delta) * (1 - exp(-t / t_u))),
    epsilon(delta) = e_inf * delta^2 / (delta^2 + delta_c^2),
    a2(t) = a2_base(t) * (1 + kappa(delta'(t)) * (1 - exp(-t / t_r))),
    kappa(delta') = k0 + k1 * delta',      delta'(t) = delta (2 u_base(t))^(1/10),

where the base (the one of ``"closure"``, ``"closure3"`` with the smaller chi-square after
correction; at present ``closure3``, whose correction is ~1-2 %, i.e. within the errors) and
``k0``, ``k1``, ``t_r`` are fitted to the DSMC data by ``scripts/validation.py fit``, shipped
in ``granular_dating/data/boltzmann_correction.json`` with bootstrap errors over independent
runs. The temperature's correction ``epsilon``, ``t_u`` (:class:`UCorrection`, about 1e-4:
the base cools slightly too fast while the distribution relaxes, then keeps that offset) is
fitted to the high-statistics campaign's runs that no held-out check reads by
``scripts/validation_floor.py fit-u`` and shipped in
``granular_dating/data/boltzmann_u_correction.json``; it vanishes at ``t = 0`` and as
``delta -> 0``, and is constant once the gas is quasi-steady. The a2 correction's transient
factor vanishes at ``t = 0``, where the closures' slope is exact (the gas is Maxwellian),
and the correction depends on ``delta'`` alone once the gas is quasi-steady, so it carries
over beyond the simulated times (``t > 1e4``) where ``delta'`` keeps falling; there ``kappa
-> k0`` and the closures tend to their first-order limit (``a2`` proportional to
``delta'``).

Stated error (:func:`error_bound`): ``|a2 - a2_Boltzmann| <= a2_rel(delta) |a2| +
a2_abs(delta)`` and ``|u/u_Boltzmann - 1| <= u_rel(delta)`` for ``delta`` in ``(0, 0.3]`` and
all ``t``, certified per simulated delta on a high-statistics campaign
(:class:`granular_dating.kinetics.validity.StatedBound`, docs/validation.md, *Noise floor*).
The correction's own fit carries a coarser estimate for all deltas (:class:`Correction`).

Speed: one call is one closure ODE solve (tens of ms); for dating use ``model="table"`` with
``base="boltzmann"`` (interpolation, microseconds per point), whose error against this
model is measured by the table itself.
"""

from __future__ import annotations

import importlib
import json
import logging
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any

import numpy as np

from ..base.validation import InputError, check_scalar
from . import MODELS, get_solver
from .validity import validity

logger = logging.getLogger(__name__)

#: Largest delta the model is measured for (the DSMC grid ends at 0.3).
DELTA_MAX: float = 0.3

_FILE = "data/boltzmann_correction.json"
_U_FILE = "data/boltzmann_u_correction.json"


@dataclass(frozen=True)
class Correction:
    """The fitted correction of the closure (see the module docstring).

    Attributes
    ----------
    base : str
        Underlying model (``"closure"`` or ``"closure3"``) and its ``restitution`` law.
    restitution : str
    k0, k1 : float
        ``kappa(delta') = k0 + k1 delta'`` (dimensionless).
    t_r : float
        Relaxation time of the correction, units of ``tau_c(0)``.
    delta_prime_range : (float, float)
        Range of ``delta'`` covered by the simulations.
    a2_rel, a2_abs, u_rel : float
        The fit's own error estimate for all deltas (bootstrap and residual scatter of the
        20-run campaign); the stated bound is :func:`error_bound`'s.
    """

    base: str
    restitution: str
    k0: float
    k1: float
    t_r: float
    delta_prime_range: tuple[float, float]
    a2_rel: float
    a2_abs: float
    u_rel: float


@lru_cache(maxsize=1)
def correction() -> Correction:
    """The shipped correction (read once from ``granular_dating/data``)."""
    d = _read(_FILE)
    return Correction(
        base=d["base"],
        restitution=d["restitution"],
        k0=float(d["k0"]),
        k1=float(d["k1"]),
        t_r=float(d["t_r"]),
        delta_prime_range=(float(d["delta_prime_range"][0]), float(d["delta_prime_range"][1])),
        a2_rel=float(d["error_bound"]["a2_rel"]),
        a2_abs=float(d["error_bound"]["a2_abs"]),
        u_rel=float(d["error_bound"]["u_rel"]),
    )


@dataclass(frozen=True)
class UCorrection:
    """The fitted correction of the base's temperature (see the module docstring).

    Attributes
    ----------
    e_inf : float
        Offset of ``ln u`` at large ``delta`` once the gas is quasi-steady (dimensionless).
    delta_c : float
        ``delta`` at which the offset is half of ``e_inf`` (dimensionless).
    t_u : float
        Time over which the offset builds up, units of ``tau_c(0)``.
    """

    e_inf: float
    delta_c: float
    t_u: float

    def epsilon(self, delta: Any) -> np.ndarray:
        """The late offset of ``ln u`` at ``delta`` (dimensionless)."""
        d2 = np.square(np.asarray(delta, dtype=float))
        return self.e_inf * d2 / (d2 + self.delta_c**2)


def _read(name: str) -> dict:
    try:
        text = resources.files("granular_dating").joinpath(name).read_text()
    except (FileNotFoundError, OSError) as exc:  # pragma: no cover - packaging error
        script = "validation_floor.py fit-u" if name == _U_FILE else "validation.py fit"
        raise InputError(
            f"model 'boltzmann' needs {name}; regenerate it with scripts/{script}") from exc
    return json.loads(text)


@lru_cache(maxsize=1)
def u_correction() -> UCorrection:
    """The shipped temperature correction (read once from ``granular_dating/data``)."""
    d = _read(_U_FILE)
    return UCorrection(float(d["e_inf"]), float(d["delta_c"]), float(d["t_u"]))


def apply_u(t: np.ndarray, u: np.ndarray, delta: Any, corr: UCorrection | None = None
            ) -> np.ndarray:
    """Corrected ``u`` from the base model's ``u`` at times ``t`` (units tau_c(0); the
    collisions per grain in an expanding cloud, as for :func:`apply`)."""
    c = u_correction() if corr is None else corr
    ramp = -np.expm1(-np.asarray(t, dtype=float) / c.t_u)
    return np.asarray(u, dtype=float) * np.exp(c.epsilon(delta) * ramp)


def apply(t: np.ndarray, u: np.ndarray, a2: np.ndarray, delta: Any,
          corr: Correction | None = None) -> np.ndarray:
    """Corrected ``a2`` from the base model's ``(u, a2)`` at times ``t`` (units tau_c(0));
    ``u`` is the base's (uncorrected) temperature."""
    c = correction() if corr is None else corr
    dp = delta * (2.0 * np.asarray(u, dtype=float)) ** 0.1
    kappa = c.k0 + c.k1 * np.minimum(dp, c.delta_prime_range[1])
    ramp = -np.expm1(-np.asarray(t, dtype=float) / c.t_r)
    return np.asarray(a2, dtype=float) * (1.0 + kappa * ramp)


def correct(t: np.ndarray, u: np.ndarray, a2: np.ndarray, delta: Any,
            corr: Correction | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(u, a2)`` of the model from its base's: both corrections (:func:`apply_u`,
    :func:`apply`) at times ``t`` (units tau_c(0); the collisions per grain in an expanding
    cloud)."""
    return apply_u(t, u, delta), apply(t, u, a2, delta, corr)


def solve(t: np.ndarray, delta: float, **options: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(u, a2)`` at the sorted distinct times ``t >= 0`` (units of ``tau_c(0)``).

    Parameters
    ----------
    t : ndarray
        Sorted distinct times in units of ``tau_c(0)``, 0 <= t <= 1e15.
    delta : float
        Dissipation parameter in (0, 0.3] (the range measured against DSMC).
    **options
        ``rtol`` is passed to the base closure (default its own).

    Returns
    -------
    (ndarray, ndarray)
        ``u = T/T0`` and ``a2``.
    """
    delta = check_scalar("delta", delta, low=0.0, high=DELTA_MAX, low_inclusive=False)
    unknown = sorted(set(options) - {"rtol"})
    if unknown:
        raise InputError(f"model 'boltzmann' takes no option {unknown[0]!r} (options: rtol)")
    c = correction()
    base = get_solver(c.base)
    t = np.asarray(t, dtype=float)
    u, a2 = base(t, delta, restitution=c.restitution, **options)
    return correct(t, u, a2, delta, c)


def solve_grid(t: np.ndarray, deltas: np.ndarray, **options: Any
               ) -> tuple[np.ndarray, np.ndarray]:
    """``(u, a2)`` of shape ``(len(t), len(deltas))`` for many deltas (for tables).

    Uses the base closure's ``solve_grid`` (one banded ODE system) when it has one.
    """
    deltas = np.asarray(deltas, dtype=float).reshape(-1)
    if deltas.size and deltas.max() > DELTA_MAX:
        raise InputError(f"delta must be in (0, {DELTA_MAX:g}], got {deltas.max():g}")
    c = correction()
    t = np.asarray(t, dtype=float)
    module = importlib.import_module(MODELS[c.base].target.split(":")[0])
    grid = getattr(module, "solve_grid", None)
    if grid is not None:
        out = grid(t, deltas, restitution=c.restitution, **options)
        u, a2 = np.asarray(out[0]), np.asarray(out[1])
    else:
        u = np.empty((t.size, deltas.size))
        a2 = np.empty_like(u)
        for j, d in enumerate(deltas):
            u[:, j], a2[:, j] = module.solve(t, float(d), restitution=c.restitution, **options)
    return correct(t[:, None], u, a2, deltas[None, :], c)


def error_bound(a2: Any, delta: float) -> tuple[np.ndarray, float]:
    """Stated error of the model against the Boltzmann equation at ``delta``.

    Parameters
    ----------
    a2 : array_like
        Model values of ``a2`` at ``delta``.
    delta : float
        Dissipation parameter (dimensionless), in (0, 0.3].

    Returns
    -------
    (ndarray, float)
        Bound on ``|a2_model - a2_Boltzmann|`` (same shape as ``a2``) and on
        ``|u_model / u_Boltzmann - 1|``, all t (:class:`.validity.StatedBound`, linear in
        delta between the simulated values).
    """
    delta = check_scalar("delta", delta, low=0.0, high=DELTA_MAX, low_inclusive=False)
    bound = validity("boltzmann").stated_bound
    if bound is None:  # pragma: no cover - packaging error
        raise InputError("model 'boltzmann' has no stated bound; regenerate it with "
                         "scripts/validation_floor.py compare --write-data")
    a2_rel, a2_abs, u_rel = (float(x) for x in bound.at(delta))
    return a2_rel * np.abs(np.asarray(a2, dtype=float)) + a2_abs, u_rel


__all__ = ["solve", "correction", "apply", "u_correction", "apply_u", "correct", "error_bound",
           "Correction", "UCorrection", "DELTA_MAX"]
