"""Model ``"closure"``: the ``a2`` truncation with collision moments not expanded in ``delta'``.

Same equations as the second-order theory of [BP01] (eqs. (26), (27), in units
of ``tau_c(0)``; docs/theory.md, "The moment equations")

    du/dt  = -(2/3) B u mu2,       B = sqrt(2) u^(1/2) / (4 sqrt(pi)),
    da2/dt = r0 u^(1/2) (mu2 (1 + a2) - mu4/5),

but with ``mu2``, ``mu4`` the exact collision moments of ``f~ = phi (1 + a2 S2)`` for the
chosen restitution law (:mod:`granular_dating.physics.moments`: exactly quadratic in ``a2``, all
orders in ``delta' = delta (2u)^(1/10)``).  The ``delta'``-dependence of the coefficients is
tabulated once per law (lazily, cached) as a fitted Chebyshev series in ``r = sqrt(delta')`` of
``(mu - mu_elastic) / delta'`` (smooth also for the exact contact law, whose ``eps`` has
half-integer powers of ``x``), accurate to ~1e-10 relative for smooth laws (see
``tests/test_closure.py``).  The ODE is integrated in
``tau = ln(1 + t)`` with state ``(ln u, a2)`` (LSODA), well conditioned from ``t = 0`` to
``t = 1e15``.

A float ``restitution`` gives constant restitution (then ``delta`` only sets nothing but the
tolerance scale of ``a2``): the closure then reduces to Haff's law with the nonlinear
van Noije-Ernst ``a2``.

[BP01]: N. V. Brilliantov and T. Pöschel, "Granular Gases - the early stage", LNP (2001).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.polynomial import chebyshev
from scipy.integrate import solve_ivp

from ..base.validation import InputError, check_scalar
from ..physics.constants import r0
from ..physics.moments import Restitution, coefficients, law_limits, resolve_restitution

logger = logging.getLogger(__name__)

#: Largest ``delta'`` covered by the tables (``delta <= 0.5`` gives ``delta' <= 0.536``).
TABLE_DELTA_PRIME_MAX: float = 0.6

#: Chebyshev nodes of the tables, degree of the fitted series, and the ``delta'`` below which
#: the nodes are down-weighted (see :func:`_cached_table`).
TABLE_NODES: int = 96
TABLE_DEGREE: int = 47
TABLE_WEIGHT_CUT: float = 1e-3

#: Default relative tolerance of the ODE solver.
DEFAULT_RTOL: float = 1e-8


@dataclass(frozen=True)
class MomentTable:
    """Collision-moment coefficients as functions of ``delta'`` (one restitution law).

    ``mu_p(delta') = elastic[p] + delta' * F_p(sqrt(delta'))`` with ``F_p`` a Chebyshev
    series (viscoelastic laws), or ``mu_p = elastic[p] + constant[p]`` (constant ``eps``).

    Attributes
    ----------
    orders : tuple of int
        The ``p`` covered, in the order of the arrays.
    elastic : ndarray
        Shape ``(len(orders), 3, 3)``.
    cheb : ndarray or None
        Chebyshev coefficients, shape ``(TABLE_DEGREE + 1, len(orders), 3, 3)``, in
        ``z = 2 sqrt(delta'/TABLE_DELTA_PRIME_MAX) - 1``; ``None`` for constant ``eps``.
    constant : ndarray or None
        Shape ``(len(orders), 3, 3)``: the inelastic part for constant ``eps``.
    """

    orders: tuple[int, ...]
    elastic: np.ndarray
    cheb: np.ndarray | None
    constant: np.ndarray | None

    def __call__(self, delta_prime: float) -> np.ndarray:
        """Coefficient array ``(len(orders), 3, 3)`` at one ``delta'`` (plain float)."""
        if self.cheb is None:
            return self.elastic + self.constant
        z = min(1.0, 2.0 * math.sqrt(delta_prime / TABLE_DELTA_PRIME_MAX) - 1.0)
        # T_k(z) = cos(k arccos z) in one vector operation (faster than Clenshaw here)
        basis = np.cos(np.arange(self.cheb.shape[0]) * math.acos(z))
        flat = self.cheb.reshape(self.cheb.shape[0], -1)
        return self.elastic + delta_prime * (basis @ flat).reshape(self.elastic.shape)


    def many(self, delta_prime: np.ndarray) -> np.ndarray:
        """Coefficient arrays ``(M, len(orders), 3, 3)`` at ``M`` values of ``delta'``."""
        dp = np.asarray(delta_prime, dtype=float).reshape(-1)
        if self.cheb is None:
            return np.broadcast_to(self.elastic + self.constant, (dp.size,) + self.elastic.shape)
        z = np.minimum(1.0, 2.0 * np.sqrt(dp / TABLE_DELTA_PRIME_MAX) - 1.0)
        basis = np.cos(np.arange(self.cheb.shape[0])[None, :] * np.arccos(z)[:, None])
        flat = self.cheb.reshape(self.cheb.shape[0], -1)
        vals = (basis @ flat).reshape((dp.size,) + self.elastic.shape)
        return self.elastic[None] + dp[:, None, None, None] * vals


#: Piecewise table of a measured law (:func:`_law_table`): Chebyshev degree per piece, the
#: initial number of pieces in ``r = sqrt(delta')``, the relative tolerance checked at points
#: between the nodes (with an absolute floor ``LAW_TABLE_FLOOR`` times the largest value of
#: each coefficient), and the narrowest piece.
LAW_TABLE_DEGREE: int = 20
LAW_TABLE_PIECES: int = 8
LAW_TABLE_RTOL: float = 1e-9
LAW_TABLE_FLOOR: float = 1e-11
LAW_TABLE_MIN_WIDTH: float = 1e-3


@dataclass(frozen=True)
class LawMomentTable:
    """Collision-moment coefficients of a measured law, piecewise Chebyshev in ``r = sqrt(delta')``.

    ``mu_p(delta') = elastic[p] + F_p(sqrt(delta'))`` with ``F_p`` a Chebyshev series on each
    piece ``[edges[i], edges[i+1]]`` (the inelastic part itself: for a law with ``eps(0) < 1``
    it does not vanish at ``delta' = 0``).  Beyond the last edge the last value is held.

    Attributes
    ----------
    orders : tuple of int
    elastic : ndarray, shape ``(len(orders), 3, 3)``
    cheb : ndarray, shape ``(n_pieces, LAW_TABLE_DEGREE + 1, len(orders), 3, 3)``
    edges : ndarray, shape ``(n_pieces + 1,)``, in ``r``
    delta_prime_max : float
    """

    orders: tuple[int, ...]
    elastic: np.ndarray
    cheb: np.ndarray
    edges: np.ndarray
    delta_prime_max: float
    constant: None = None

    def __call__(self, delta_prime: float) -> np.ndarray:
        """Coefficient array ``(len(orders), 3, 3)`` at one ``delta'`` (plain float)."""
        r = math.sqrt(min(max(delta_prime, 0.0), self.delta_prime_max))
        i = min(max(int(np.searchsorted(self.edges, r, side="right")) - 1, 0),
                self.cheb.shape[0] - 1)
        a, b = self.edges[i], self.edges[i + 1]
        z = min(1.0, max(-1.0, (2.0 * r - a - b) / (b - a)))
        basis = np.cos(np.arange(self.cheb.shape[1]) * math.acos(z))
        flat = self.cheb[i].reshape(self.cheb.shape[1], -1)
        return self.elastic + (basis @ flat).reshape(self.elastic.shape)

    def many(self, delta_prime: np.ndarray) -> np.ndarray:
        """Coefficient arrays ``(M, len(orders), 3, 3)`` at ``M`` values of ``delta'``."""
        dp = np.clip(np.asarray(delta_prime, dtype=float).reshape(-1), 0.0,
                     self.delta_prime_max)
        r = np.sqrt(dp)
        i = np.clip(np.searchsorted(self.edges, r, side="right") - 1, 0, self.cheb.shape[0] - 1)
        a, b = self.edges[i], self.edges[i + 1]
        z = np.clip((2.0 * r - a - b) / (b - a), -1.0, 1.0)
        basis = np.cos(np.arange(self.cheb.shape[1])[None, :] * np.arccos(z)[:, None])
        flat = self.cheb[i].reshape(dp.size, self.cheb.shape[1], -1)
        vals = np.einsum("mk,mkc->mc", basis, flat).reshape((dp.size,) + self.elastic.shape)
        return self.elastic[None] + vals


def _law_table(eps: Any, orders: tuple[int, ...], dp_max: float) -> LawMomentTable:
    """Adaptive piecewise Chebyshev table of the inelastic moments of a measured law.

    Each piece interpolates at ``LAW_TABLE_DEGREE + 1`` Chebyshev points; it is accepted when
    at the midpoints between them the interpolant agrees with the direct quadrature to
    ``LAW_TABLE_RTOL`` relative (floor ``LAW_TABLE_FLOOR`` times the largest magnitude of
    that coefficient), else it is halved.
    """
    deg = LAW_TABLE_DEGREE
    n = deg + 1
    zn = np.cos(np.pi * (np.arange(n) + 0.5) / n)
    zm = np.cos(np.pi * np.arange(1, n) / n)  # between the nodes

    def inel(r: np.ndarray) -> np.ndarray:
        c = coefficients(r**2, eps, orders=orders)
        return np.stack([c.inelastic[p] for p in orders], axis=1).reshape(r.size, -1)

    r_max = math.sqrt(dp_max)
    scale = np.max(np.abs(inel(np.linspace(0.0, r_max, 65))), axis=0)
    floor = LAW_TABLE_FLOOR * np.maximum(scale, 1e-300)
    todo = list(zip(np.linspace(0, r_max, LAW_TABLE_PIECES + 1)[:-1],
                    np.linspace(0, r_max, LAW_TABLE_PIECES + 1)[1:], strict=True))
    done: list[tuple[float, float, np.ndarray]] = []
    worst = 0.0
    while todo:
        a, b = todo.pop()
        half, mid = 0.5 * (b - a), 0.5 * (a + b)
        coef = chebyshev.chebfit(zn, inel(mid + half * zn), deg)
        check = inel(mid + half * zm)
        err = np.abs(chebyshev.chebval(zm, coef).T - check)
        bad = np.any(err > LAW_TABLE_RTOL * np.abs(check) + floor)
        if bad and (b - a) > LAW_TABLE_MIN_WIDTH:
            todo += [(mid, b), (a, mid)]
            continue
        if bad:
            worst = max(worst, float(np.max(err / (np.abs(check) + floor))))
        done.append((a, b, coef))
    done.sort(key=lambda item: item[0])
    if worst:
        logger.warning("law moment table: %d pieces; tolerance missed by a factor %.3g at "
                       "the narrowest pieces", len(done), worst / LAW_TABLE_RTOL)
    edges = np.array([a for a, _, _ in done] + [done[-1][1]])
    shape = (len(orders), 3, 3)
    cheb = np.stack([c.reshape((n,) + shape) for _, _, c in done])
    el = np.stack([coefficients(0.0, eps, orders=orders).elastic[p] for p in orders])
    logger.debug("built law moment table for %r: %d pieces", eps, len(done))
    return LawMomentTable(orders, el, cheb, edges, dp_max)


def table_delta_prime_max(restitution: Any) -> float:
    """Largest ``delta'`` the moment table of ``restitution`` covers (a constant: any)."""
    eps = resolve_restitution(restitution)
    if isinstance(eps, float):
        return math.inf
    if hasattr(eps, "delta_prime_max"):
        return law_limits(eps)[1]
    return TABLE_DELTA_PRIME_MAX


@lru_cache(maxsize=16)
def _cached_table(restitution: Any, orders: tuple[int, ...]) -> MomentTable | LawMomentTable:
    eps = resolve_restitution(restitution)
    if not isinstance(eps, float) and hasattr(eps, "delta_prime_max"):
        return _law_table(eps, orders, law_limits(eps)[1])
    if isinstance(eps, float):
        c = coefficients(0.0, eps, orders=orders)
        el = np.stack([c.elastic[p] for p in orders])
        const = np.stack([c.inelastic[p] for p in orders])
        return MomentTable(orders, el, None, const)
    n = TABLE_NODES
    z = np.cos(np.pi * (np.arange(n) + 0.5) / n)
    dp = TABLE_DELTA_PRIME_MAX * ((z + 1.0) / 2.0) ** 2
    c = coefficients(dp, eps, orders=orders)
    el = np.stack([c.elastic[p] for p in orders])
    vals = np.stack([c.inelastic[p] for p in orders], axis=1) / dp[:, None, None, None]
    # Weighted least squares: a law known to an absolute accuracy e (restitution.exact:
    # 1e-12) gives node values with relative noise ~ e / delta'; down-weighting the nodes
    # below TABLE_WEIGHT_CUT keeps that noise out of the series (measured: 1e-12 noise gives
    # 2e-7 relative error at delta' -> 0 instead of 4e-5 for plain interpolation).
    weight = np.minimum(1.0, dp / TABLE_WEIGHT_CUT)
    cheb = chebyshev.chebfit(z, vals.reshape(n, -1), TABLE_DEGREE, w=weight)
    cheb = cheb.reshape((TABLE_DEGREE + 1,) + vals.shape[1:])
    logger.debug("built moment table for restitution=%r, orders=%s", restitution, orders)
    return MomentTable(orders, el, cheb, None)


def moment_table(restitution: Restitution = "exact", orders: tuple[int, ...] = (2, 4)):
    """The (cached) :class:`MomentTable` of a restitution law.

    Parameters
    ----------
    restitution : str, float or callable
        As in :func:`granular_dating.physics.moments.resolve_restitution`.  Callables are cached by
        identity; the shapes of :mod:`granular_dating.physics.laws` (``law.restitution()``) by
        value, and they get a :class:`LawMomentTable` over ``[0, delta_prime_max]``.
    orders : tuple of int
        Moment orders to tabulate.

    Returns
    -------
    MomentTable or LawMomentTable
    """
    if isinstance(restitution, float | int) and not isinstance(restitution, bool):
        restitution = check_scalar(
            "restitution", restitution, low=0.0, high=1.0, low_inclusive=False
        )
    return _cached_table(restitution, tuple(orders))


def check_options(delta: float, rtol: Any, restitution: Any) -> tuple[float, float]:
    """Validate the common options; return ``(delta_prime_0, rtol)``."""
    rtol_f = check_scalar("rtol", rtol, low=1e-13, high=1e-2)
    dp0 = delta * 2.0**0.1
    if isinstance(restitution, float | int):
        return dp0, rtol_f
    dp_max = table_delta_prime_max(restitution)
    if dp0 > dp_max:
        raise InputError(
            f"delta must be in (0, {dp_max / 2**0.1:g}] for model closure with this "
            f"restitution law, got {delta:g}"
        )
    return dp0, rtol_f


def solve(
    t: np.ndarray,
    delta: float,
    *,
    rtol: float = DEFAULT_RTOL,
    restitution: Restitution = "exact",
) -> tuple[np.ndarray, np.ndarray]:
    """Solve the ``a2`` closure with untruncated moments.

    Parameters
    ----------
    t : ndarray
        Sorted distinct times ``>= 0`` in units of ``tau_c(0)`` (checked by ``evolve``).
    delta : float
        Dissipation parameter ``delta = A alpha^(2/5) T0^(1/10)`` (dimensionless, > 0).
    rtol : float
        Relative tolerance of the ODE solver.
    restitution : str, float or callable
        Restitution law; default ``"exact"`` (contact equation).

    Returns
    -------
    u, a2 : ndarray
        ``T/T0`` and the Sonine coefficient at ``t``.
    """
    t = np.asarray(t, dtype=float)
    dp0, rtol = check_options(delta, rtol, restitution)
    table = moment_table(restitution, (2, 4))
    constant = table.cheb is None
    a2_scale = 0.3 if constant else 0.5 * dp0

    def rhs(tau: float, y: np.ndarray) -> list[float]:
        lnu, a2 = y
        u = math.exp(lnu)
        c = table(dp0 * math.exp(0.1 * lnu))
        m2 = c[0, 0, 0] + a2 * (c[0, 1, 0] + a2 * c[0, 2, 0])
        m4 = c[1, 0, 0] + a2 * (c[1, 1, 0] + a2 * c[1, 2, 0])
        g = math.exp(tau) * math.sqrt(u)  # dt/dtau = 1 + t; collisions per tau_c(0) ~ sqrt(u)
        return [-0.5 * r0 * g * m2, r0 * g * (m2 * (1.0 + a2) - m4 / 5.0)]

    tau = np.log1p(t)
    u = np.ones_like(t)
    a2 = np.zeros_like(t)
    pos = tau > 0
    if np.any(pos):
        sol = solve_ivp(
            rhs,
            (0.0, float(tau[-1])),
            [0.0, 0.0],
            method="LSODA",
            t_eval=tau[pos],
            rtol=rtol,
            atol=[rtol * 1e-3, rtol * 1e-3 * a2_scale],
        )
        if not sol.success:
            raise RuntimeError(f"closure ODE failed at delta={delta:g}: {sol.message}")
        u[pos] = np.exp(sol.y[0])
        a2[pos] = sol.y[1]
    return u, a2


__all__ = ["solve", "moment_table", "MomentTable", "LawMomentTable", "DEFAULT_RTOL",
           "TABLE_DELTA_PRIME_MAX", "table_delta_prime_max"]
