"""The stated error of the mixture model ``"closure3"`` against the mixture DSMC.

One statement, used by the validation script, the tests, the polydisperse fit's validity note
and its a2 systematic (``docs/mixtures.md``, *Stated error*): over :data:`DOMAIN`, at every
record time and for every class ``k``::

    |T_k/T0 (model) / T_k/T0 (sim) - 1|   <= b_T + N_SIGMA sigma_T,
    |(T_k/T_0) (model) / (T_k/T_0) (sim) - 1| <= b_T + N_SIGMA sigma_ratio,
    |a2_k (model) - a2_k (sim)|           <= b_a2 + N_SIGMA sigma_a2,

with ``b_T = T_REL (1 + T_CORNER_GAIN g)``, ``b_a2 = A2_ABS (1 + A2_CORNER_GAIN g)`` and the
corner variable ``g = (delta/0.3) ln(R_max/R_0)/ln 10`` (1 at a size ratio of 10 and
``delta = 0.3``, where the Sonine truncation at ``a3_k`` is weakest).  ``sigma`` is the
standard error of the simulation, never below the Gaussian sampling error of its class
(:func:`noise_floor`): an error estimated from 8 runs is itself uncertain by a quarter, and
for a rare class of a thousand grains it was once half the sampling error.  ``N_SIGMA`` is 4,
not 3: a campaign makes some 7000 comparisons, and those of the rare classes are dominated
by the simulation's noise, which passes 3 sigma once in 400 and 4 sigma once in 16 000.

Plain floats in, plain floats out; no units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

#: The domain the statement covers: number of classes, size ratio of the biggest to the
#: smallest class, ``delta`` of class 0 and the size index ``q`` of power-law fractions
#: (the DART ejecta have ``q = 2.7 - 4.2``), times in units of ``tau_c(0)``.
DOMAIN: dict[str, tuple[float, float]] = {
    "classes": (1, 5), "ratio": (1.0, 10.0), "delta": (0.0, 0.3), "q": (2.5, 4.5),
    "t": (0.0, 1000.0)}

#: Relative bound of ``T_k/T0`` and ``T_k/T_0`` away from the corner, and its growth into it.
T_REL: float = 0.003
T_CORNER_GAIN: float = 1.0
#: Absolute bound of ``a2_k`` away from the corner, and its growth into it.
A2_ABS: float = 0.003
A2_CORNER_GAIN: float = 5.0 / 3.0
#: Standard errors of the simulation added to the bound.
N_SIGMA: float = 4.0


def corner(delta: Any, ratio: float) -> Any:
    """The corner variable ``g = (delta/0.3) ln(ratio)/ln 10`` (module docstring); ``delta``
    a number or an array (the likelihood's walkers)."""
    return np.asarray(delta, dtype=float) / 0.3 * (math.log(max(float(ratio), 1.0))
                                                   / math.log(10.0))


def a2_bound(delta: Any, ratio: float) -> Any:
    """``b_a2`` of :func:`bound` for a number or an array of ``delta``."""
    return A2_ABS * (1.0 + A2_CORNER_GAIN * corner(delta, ratio))


@dataclass(frozen=True)
class Bound:
    """Bounds at one ``(delta, ratio)``: ``t`` relative (``T_k/T0`` and ``T_k/T_0``),
    ``a2`` absolute, each to which ``n_sigma`` standard errors are added."""

    t: float
    a2: float
    n_sigma: float = N_SIGMA


def bound(delta: float, ratio: float) -> Bound:
    """The stated bound of ``"closure3"`` for class-0 ``delta`` and size ratio ``ratio``."""
    g = float(corner(delta, ratio))
    return Bound(t=T_REL * (1.0 + T_CORNER_GAIN * g), a2=float(a2_bound(delta, ratio)))


def in_domain(classes: int, ratio: float) -> bool:
    """Whether ``classes`` classes with size ratio ``ratio`` are in :data:`DOMAIN` (``delta``
    is not checked: a viscoelastic fit's prior lies within 0.3 by its limits; nor ``q``:
    fixed fractions have none)."""
    return bool(DOMAIN["classes"][0] <= classes <= DOMAIN["classes"][1]
                and float(ratio) <= DOMAIN["ratio"][1] * (1 + 1e-9))


def noise_floor(counts: Any, runs: int) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian sampling errors of a class of ``counts`` grains averaged over ``runs`` runs:
    relative in ``T_k`` (``sqrt(2/(3 N))``) and absolute in ``a2_k`` (``sqrt(8/(15 N))``, the
    delta-method variance of ``(3/5) <w^4>/<w^2>^2 - 1`` for a Maxwellian), shape ``(K, 1)``."""
    n = np.asarray(counts, dtype=float).reshape(-1, 1) * float(runs)
    return np.sqrt(2.0 / (3.0 * n)), np.sqrt(8.0 / (15.0 * n))


def excess(model: dict[str, np.ndarray], sim: dict[str, Any]) -> dict[str, np.ndarray]:
    """Deviations of ``model`` from ``sim`` in units of the stated bound (``<= 1``: within).

    Parameters
    ----------
    model : dict
        ``u``, ``ratio``, ``a2``: arrays ``(K, n)`` of the model at the record times.
    sim : dict
        The simulation's ``u``, ``u_err``, ``ratio``, ``ratio_err``, ``a2``, ``a2_err``
        (``(K, n)``), ``counts`` (grains per class), ``runs``, ``radii`` and ``delta``.

    Returns
    -------
    dict
        ``u``, ``ratio`` (class 0 is zero) and ``a2``: arrays ``(K, n)`` of
        ``|deviation| / (b + N_SIGMA sigma)``.
    """
    radii = np.asarray(sim["radii"], dtype=float)
    b = bound(float(sim["delta"]), float(radii.max() / radii.min()))
    f_t, f_a2 = noise_floor(sim["counts"], int(sim["runs"]))
    s_u = np.maximum(np.asarray(sim["u_err"]) / np.asarray(sim["u"]), f_t)
    s_r = np.maximum(np.asarray(sim["ratio_err"]) / np.asarray(sim["ratio"]),
                     np.sqrt(f_t ** 2 + f_t[0] ** 2))
    s_a = np.maximum(np.asarray(sim["a2_err"]), f_a2)
    out = {
        "u": np.abs(model["u"] / sim["u"] - 1) / (b.t + b.n_sigma * s_u),
        "ratio": np.abs(model["ratio"] / sim["ratio"] - 1) / (b.t + b.n_sigma * s_r),
        "a2": np.abs(model["a2"] - sim["a2"]) / (b.a2 + b.n_sigma * s_a),
    }
    out["ratio"][0] = 0.0
    return out
