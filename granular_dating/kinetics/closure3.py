"""Model ``"closure3"``: the ``a2 + a3`` Sonine truncation with untruncated collision moments.

With ``f~ = phi (1 + a2 S2(c^2) + a3 S3(c^2))``, ``S_p = L_p^(1/2)`` (associated Laguerre;
``S2 = x^2/2 - 5x/2 + 15/8``, ``S3 = -x^3/6 + 7x^2/4 - 35x/8 + 35/16``), the moment equations
of [BP01] eq. (21) for ``p = 4`` and ``p = 6`` are, per ``tau_c(0)``,

    nu_24 da2/dt + nu_34 da3/dt = B ((4/3) mu2 <c^4> - mu4),
    nu_26 da2/dt + nu_36 da3/dt = B (2 mu2 <c^6> - mu6),
    <c^p> = nu_0p + a2 nu_2p + a3 nu_3p,     nu_kp = Int phi c^p S_k(c^2) dc,

with ``nu_04 = 15/4``, ``nu_24 = 15/4``, ``nu_34 = 0``, ``nu_06 = 105/8``, ``nu_26 = 315/8``,
``nu_36 = -105/8`` (computed exactly below) and ``du/dt = -(2/3) B u mu2``,
``B = sqrt(2) u^(1/2)/(4 sqrt(pi))``.  ``p = 2`` is an identity.  The collision moments are
those of :mod:`granular_dating.physics.moments`, exact for this ``f~``: quadratic in ``(a2, a3)``
with all terms (``a2^2``, ``a2 a3``, ``a3^2``) kept, and not expanded in ``delta'``; the
products ``mu2 <c^p>`` are kept as they are (cubic).  Nothing is linearised.

[BP01]: N. V. Brilliantov and T. Pöschel, "Granular Gases - the early stage", LNP (2001).
"""

from __future__ import annotations

import logging
import math
from fractions import Fraction

import numpy as np
from scipy.integrate import solve_ivp

from ..physics.constants import b0
from ..physics.moments import Restitution, moment_poly
from .closure import DEFAULT_RTOL, check_options, moment_table

logger = logging.getLogger(__name__)

#: Sonine polynomials S_k(x) = L_k^(1/2)(x) as {power: coefficient}.
SONINE: dict[int, dict[int, Fraction]] = {
    0: {0: Fraction(1)},
    1: {0: Fraction(3, 2), 1: Fraction(-1)},
    2: {0: Fraction(15, 8), 1: Fraction(-5, 2), 2: Fraction(1, 2)},
    3: {0: Fraction(35, 16), 1: Fraction(-35, 8), 2: Fraction(7, 4), 3: Fraction(-1, 6)},
}


def maxwell_moment(m: int) -> Fraction:
    """``Int phi c^(2m) dc = Gamma(m + 3/2) / Gamma(3/2) = (2m+1)!! / 2^m`` (exact)."""
    out = Fraction(1)
    for i in range(m):
        out *= Fraction(2 * i + 3, 2)
    return out


def nu(k: int, p: int) -> Fraction:
    """``nu_kp = Int phi(c) c^p S_k(c^2) dc`` ([BP01] eq. (22)), exact, for even ``p``."""
    return sum((c * maxwell_moment(p // 2 + i) for i, c in SONINE[k].items()), Fraction(0))


def solve_full(
    t: np.ndarray,
    delta: float,
    *,
    rtol: float = DEFAULT_RTOL,
    restitution: Restitution = "exact",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Solve the ``a2 + a3`` closure; return ``(u, a2, a3)`` at the sorted times ``t``.

    Parameters
    ----------
    t : ndarray
        Sorted distinct times ``>= 0`` in units of ``tau_c(0)``.
    delta : float
        Dissipation parameter ``delta = A alpha^(2/5) T0^(1/10)`` (dimensionless, > 0).
    rtol : float
        Relative tolerance of the ODE solver.
    restitution : str, float or callable
        Restitution law (default ``"exact"``); a float is a constant coefficient.

    Returns
    -------
    u, a2, a3 : ndarray
        ``T/T0`` and the Sonine coefficients.
    """
    t = np.asarray(t, dtype=float)
    dp0, rtol = check_options(delta, rtol, restitution)
    table = moment_table(restitution, (2, 4, 6))
    a_scale = 0.3 if table.cheb is None else 0.5 * dp0
    n04, n24, n34 = (float(nu(k, 4)) for k in (0, 2, 3))
    n06, n26, n36 = (float(nu(k, 6)) for k in (0, 2, 3))

    def rhs(tau: float, y: np.ndarray) -> list[float]:
        lnu, a2, a3 = y
        c = table(dp0 * math.exp(0.1 * lnu))
        m2, m4, m6 = (moment_poly(c[0], a2, a3), moment_poly(c[1], a2, a3),
                      moment_poly(c[2], a2, a3))
        g = math.exp(tau) * b0 * math.sqrt(math.exp(lnu))  # (1 + t) B
        c4 = n04 + a2 * n24 + a3 * n34
        c6 = n06 + a2 * n26 + a3 * n36
        da2 = g * ((4.0 / 3.0) * m2 * c4 - m4) / n24  # nu_34 = 0
        da3 = (g * (2.0 * m2 * c6 - m6) - n26 * da2) / n36
        return [-(2.0 / 3.0) * g * m2, da2, da3]

    tau = np.log1p(t)
    u = np.ones_like(t)
    a2 = np.zeros_like(t)
    a3 = np.zeros_like(t)
    pos = tau > 0
    if np.any(pos):
        atol_a = rtol * 1e-3 * a_scale
        sol = solve_ivp(
            rhs,
            (0.0, float(tau[-1])),
            [0.0, 0.0, 0.0],
            method="LSODA",
            t_eval=tau[pos],
            rtol=rtol,
            atol=[rtol * 1e-3, atol_a, atol_a],
        )
        if not sol.success:
            raise RuntimeError(f"closure3 ODE failed at delta={delta:g}: {sol.message}")
        u[pos] = np.exp(sol.y[0])
        a2[pos], a3[pos] = sol.y[1], sol.y[2]
    return u, a2, a3


def solve_grid(
    t: np.ndarray,
    deltas: np.ndarray,
    *,
    rtol: float = 1e-11,
    restitution: Restitution = "exact",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Solve the closure for many ``delta`` at once (one banded ODE system; for tables).

    The ``3 M`` unknowns are interleaved ``(ln u, a2, a3)`` per delta, so the Jacobian is
    banded (bandwidth 2) and LSODA's cost per step grows only linearly with ``M``.  LSODA's
    error norm is an RMS over all components, so the default ``rtol`` is tighter than for
    :func:`solve_full`; ``tests/test_closure3.py`` checks the result against single solves.

    Parameters
    ----------
    t : ndarray
        Sorted distinct times ``>= 0`` in units of ``tau_c(0)``.
    deltas : ndarray
        Dissipation parameters, shape ``(M,)``.

    Returns
    -------
    u, a2, a3 : ndarray
        Shape ``(len(t), M)``.
    """
    t = np.asarray(t, dtype=float)
    deltas = np.asarray(deltas, dtype=float).reshape(-1)
    dp0 = np.array([check_options(float(d), rtol, restitution)[0] for d in deltas])
    table = moment_table(restitution, (2, 4, 6))
    a_scale = 0.3 if table.cheb is None else 0.5 * dp0
    n04, n24, n34 = (float(nu(k, 4)) for k in (0, 2, 3))
    n06, n26, n36 = (float(nu(k, 6)) for k in (0, 2, 3))
    m = deltas.size

    def rhs(tau: float, y: np.ndarray) -> np.ndarray:
        y = y.reshape(m, 3)
        lnu, a2, a3 = y[:, 0], y[:, 1], y[:, 2]
        c = np.moveaxis(table.many(dp0 * np.exp(0.1 * lnu)), 0, -1)  # (3, 3, 3, M)
        m2, m4, m6 = (moment_poly(c[k], a2, a3) for k in range(3))
        g = math.exp(tau) * b0 * np.exp(0.5 * lnu)
        c4 = n04 + a2 * n24 + a3 * n34
        c6 = n06 + a2 * n26 + a3 * n36
        da2 = g * ((4.0 / 3.0) * m2 * c4 - m4) / n24
        da3 = (g * (2.0 * m2 * c6 - m6) - n26 * da2) / n36
        return np.stack([-(2.0 / 3.0) * g * m2, da2, da3], axis=1).ravel()

    tau = np.log1p(t)
    u = np.ones((t.size, m))
    a2 = np.zeros((t.size, m))
    a3 = np.zeros((t.size, m))
    pos = tau > 0
    if np.any(pos):
        atol = np.stack([np.full(m, rtol * 1e-3), rtol * 1e-3 * a_scale * np.ones(m),
                         rtol * 1e-3 * a_scale * np.ones(m)], axis=1).ravel()
        sol = solve_ivp(rhs, (0.0, float(tau[-1])), np.zeros(3 * m), method="LSODA",
                        t_eval=tau[pos], rtol=rtol, atol=atol, lband=2, uband=2)
        if not sol.success:
            raise RuntimeError(f"closure3 grid ODE failed: {sol.message}")
        y = sol.y.reshape(m, 3, -1)
        u[pos] = np.exp(y[:, 0]).T
        a2[pos] = y[:, 1].T
        a3[pos] = y[:, 2].T
    return u, a2, a3


def solve(
    t: np.ndarray,
    delta: float,
    *,
    rtol: float = DEFAULT_RTOL,
    restitution: Restitution = "exact",
) -> tuple[np.ndarray, np.ndarray]:
    """The kinetics contract: ``(u, a2)`` of :func:`solve_full`."""
    u, a2, _ = solve_full(t, delta, rtol=rtol, restitution=restitution)
    return u, a2


__all__ = ["solve", "solve_full", "solve_grid", "nu", "maxwell_moment", "SONINE"]
