"""The closed-form theory linear in delta ("linear").

``a2`` (docs/theory.md, item 4; [BP01] eq. (30), which prints it as ``a21`` and in a form
that overflows)::

    a2(t) = -(12/5) y(z_t),   y(z) = g(z) - exp(-(z - z0)) g(z0),   g(z) = exp(-z) Ei(z),
    z_t = (1 + t/tau_0)^(1/6) / (q0 delta),   z0 = 1/(q0 delta),   tau_0 = 5 / (16 q0 delta).

``y`` solves ``y' = 1/z - y``, ``y(z0) = 0``, i.e. ``y(z) = int_{z0}^{z} exp(-(z - s))/s ds``.
For ``Delta = z - z0 < 1`` it is evaluated by Gauss-Legendre quadrature of that integral
(no cancellation as t -> 0); for ``Delta >= 1`` from a scaled ``g`` (exp(-z) Ei(z) by scipy
below z = 50 and by its asymptotic series above, so no overflow for any delta >= 1e-8).

``u``: to first order in delta, with ``U = u^(-3/5)``, the temperature equation of [BP01]
(eq. (26)) gives ``dU/dt = (1/tau_0) (1 + (6/25) a2 - q1 delta u^(1/10))``, hence::

    U(t) = 1 + t/tau_0 + (6/25) J(t) - (6/5) q1 delta ((1 + t/tau_0)^(5/6) - 1),
    J(t) = int_0^t a2 dt'/tau_0 = -(12/5) (6/z0^6) int_{z0}^{z_t} s^5 y(s) ds,

and ``u = U^(-5/3)``.  For ``t >> tau_0`` this reduces to the corrected late-time law
(docs/theory.md, item 3; [BP01] eq. (33) with its missing factor delta)
``u = (1 + t/tau_0)^(-5/3) + delta (12 h/25 + 2 q1) (t/tau_0)^(-11/6)``.
The moment integral uses the recursion ``K_n = (z^n - z0^n)/n - z^n y(z) + n K_{n-1}``,
``K_0 = ln(z/z0) - y(z)`` (from ``y = 1/z - y'``) for ``Delta >= 1`` and Gauss-Legendre
quadrature below.  All functions broadcast over ``t`` and ``delta``.
"""

from __future__ import annotations

from functools import lru_cache
from math import factorial

import numpy as np
from scipy.special import expi

from ..physics.constants import h, q0, q1
from ..physics.timescales import tau_0

_NODES = 24
_ASYMPTOTIC_Z = 50.0
#: k! for the 25 terms of the asymptotic series of exp(-z) Ei(z).
_FACTORIALS: tuple[float, ...] = tuple(float(factorial(k)) for k in range(25))


@lru_cache(maxsize=1)
def _gauss() -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(_NODES)
    return (x + 1) / 2, w / 2  # on [0, 1]


def scaled_ei(z: np.ndarray) -> np.ndarray:
    """``g(z) = exp(-z) Ei(z)`` for ``z >= 10`` without overflow.

    Parameters
    ----------
    z : ndarray
        Argument (>= 10 here; the linear theory has z >= 1/(q0 delta) >= 11.5 for delta <= 0.5).

    Returns
    -------
    ndarray
        ``exp(-z) Ei(z)``; the asymptotic series ``sum_k k!/z^(k+1)`` (25 terms, error below
        1e-17 relative) is used for ``z >= 50``.
    """
    z = np.asarray(z, dtype=float)
    out = np.empty_like(z)
    small = z < _ASYMPTOTIC_Z
    zs = z[small]
    out[small] = np.exp(-zs) * expi(zs)
    zl = z[~small]
    if zl.size:
        inv = 1.0 / zl
        acc = np.full_like(zl, _FACTORIALS[-1])
        for f in _FACTORIALS[-2::-1]:  # Horner form of sum_k k! z^-(k+1)
            acc = acc * inv + f
        out[~small] = acc * inv
    return out


def _y(z0: np.ndarray, dz: np.ndarray) -> np.ndarray:
    """``y(z0 + dz) = int_{z0}^{z0+dz} exp(-(z0 + dz - s))/s ds`` (>= 0), stable for dz >= 0."""
    z0, dz = np.broadcast_arrays(np.asarray(z0, float), np.asarray(dz, float))
    out = np.empty_like(dz)
    near = dz < 1.0
    if np.any(near):
        x, w = _gauss()
        d = dz[near][..., None]
        s0 = z0[near][..., None]
        out[near] = d[..., 0] * np.sum(w * np.exp(-d * (1 - x)) / (s0 + d * x), axis=-1)
    far = ~near
    if np.any(far):
        out[far] = scaled_ei(z0[far] + dz[far]) - np.exp(-dz[far]) * scaled_ei(z0[far])
    return out


def _moment_integral(z0: np.ndarray, dz: np.ndarray) -> np.ndarray:
    """``int_{z0}^{z0+dz} s^5 y(s) ds / z0^6`` (dimensionless), stable for all dz >= 0."""
    z0, dz = np.broadcast_arrays(np.asarray(z0, float), np.asarray(dz, float))
    out = np.empty_like(dz)
    near = dz < 1.0
    if np.any(near):
        x, w = _gauss()
        d = dz[near][..., None]
        s0 = z0[near][..., None]
        ys = _y(np.broadcast_to(s0, (d * x).shape), d * x)
        out[near] = d[..., 0] * np.sum(w * (1 + d * x / s0) ** 5 * ys, axis=-1) / s0[..., 0]
    far = ~near
    if np.any(far):
        z0f, dzf = z0[far], dz[far]
        r = 1 + dzf / z0f
        yz = _y(z0f, dzf)
        # K_n / z0^(n+1) by the recursion, scaled by z0 so that z^n never overflows
        k = (np.log1p(dzf / z0f) - yz) / z0f
        for n in range(1, 6):
            rn = r**n
            k = (rn - 1) / (n * z0f) - rn * yz / z0f + n * k / z0f
        out[far] = k
    return out


def _z(t: np.ndarray, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``x = t/tau_0``, ``z0 = 1/(q0 delta)`` and ``z_t - z0`` without cancellation."""
    x = t / tau_0(1.0, np.asarray(delta, dtype=float))
    z0 = np.broadcast_to(1.0 / (q0 * delta), x.shape)
    dz = z0 * np.expm1(np.log1p(x) / 6)
    return x, z0, dz


def a2_linear(t: np.ndarray, delta: np.ndarray | float) -> np.ndarray:
    """``a2(t)`` of the linear theory (broadcasts over t [tau_c(0)] and delta)."""
    _, z0, dz = _z(np.asarray(t, dtype=float), np.asarray(delta, dtype=float))
    return -(12 / 5) * _y(z0, dz)


def u_linear(t: np.ndarray, delta: np.ndarray | float) -> np.ndarray:
    """``T/T0`` of the linear theory (broadcasts over t [tau_c(0)] and delta)."""
    delta = np.asarray(delta, dtype=float)
    x, z0, dz = _z(np.asarray(t, dtype=float), delta)
    J = -(12 / 5) * 6 * _moment_integral(z0, dz)
    U = 1 + x + (6 / 25) * J - (6 / 5) * q1 * delta * np.expm1(5 / 6 * np.log1p(x))
    return U ** (-5 / 3)


def a2_short_time(t: np.ndarray, delta: np.ndarray | float) -> np.ndarray:
    """``-h delta (1 - exp(-8t/15))``, the limit t << tau_0 ([BP01] eq. (31))."""
    return -h * np.asarray(delta) * -np.expm1(-8 * np.asarray(t, dtype=float) / 15)


def a2_long_time(t: np.ndarray, delta: np.ndarray | float) -> np.ndarray:
    """``-h delta (t/tau_0)^(-1/6)``, the limit t >> tau_0 ([BP01] eq. (32))."""
    x = np.asarray(t, dtype=float) / tau_0(1.0, np.asarray(delta, dtype=float))
    return -h * np.asarray(delta) * x ** (-1 / 6)


def u_long_time(t: np.ndarray, delta: np.ndarray | float) -> np.ndarray:
    """Late-time temperature with the factor delta restored (docs/theory.md, item 3)."""
    x = np.asarray(t, dtype=float) / tau_0(1.0, np.asarray(delta, dtype=float))
    return (1 + x) ** (-5 / 3) + np.asarray(delta) * (12 * h / 25 + 2 * q1) * x ** (-11 / 6)


def solve(t: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """The linear theory at sorted times ``t`` (units of tau_c(0)); returns ``(u, a2)``."""
    return u_linear(t, delta), a2_linear(t, delta)


def solve_batch(t: np.ndarray, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised over walkers: ``t`` of shape (W, N), ``delta`` of shape (W,)."""
    d = np.asarray(delta, dtype=float)[:, None]
    return u_linear(t, d), a2_linear(t, d)


__all__ = [
    "solve",
    "solve_batch",
    "a2_linear",
    "u_linear",
    "a2_short_time",
    "a2_long_time",
    "u_long_time",
    "scaled_ei",
]
