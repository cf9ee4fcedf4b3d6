"""The second-order Sonine theory of [BP01] ("sonine2"), with corrected coefficients.

Equations per ``tau_c(0)`` (Brilliantov & Pöschel 2001 [BP01], eqs. (19), (23))::

    du/dt  = -(2/3) B u mu2,            B = sqrt(2) u^(1/2) / (4 sqrt(pi))
    da2/dt =  r0 u^(1/2) (mu2 (1 + a2) - mu4/5)
    mu2 = sum_kn A_kn delta'^k a2^n,  mu4 = sum_kn B_kn delta'^k a2^n,  delta' = delta (2u)^(1/10)

The coefficient tables are those of [BP01] eqs. (24), (25) with the signs settled by
quadrature of the collision integral (``granular_dating.physics.moments``; docs/theory.md item 1):
every second-order coefficient ``A_2n``, ``B_2n`` is negative as printed in magnitude, except
that the exact evaluation gives ``B_12 = -(567/12500) omega0`` and a positive ``B_22``; it also
gives two rationals slightly different from the printed ones:
``B_21 = -(476973/44000) omega1`` (printed 149054/13750, 4e-7 relative off) and
``B_22 = +(4459833/70400000) omega1`` (printed 348424/5500000, 1.3e-6 off).
``tests/test_sonine2.py`` checks these tables against ``granular_dating.physics.moments``, whose own
tests settle every coefficient by fitting the quadrature, so the tables are verified, not
transcribed.

Numerics: the solution spans t = 0 .. 1e15 and u down to 1e-25, so the integration variables
are ``s = ln(1 + t)``, ``y = ln u`` and ``w = a2 / delta`` (O(1) for every delta), with an
stiff-switching method (LSODA, which measured 3-10x faster than Radau or BDF here at equal
accuracy) and the analytic Jacobian.  In these variables the right-hand side is
bounded (u^(3/5) t -> const) and the late-time stiffness grows only like t^(1/6).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.integrate import solve_ivp

from ..base.validation import InputError, check_scalar
from ..physics.constants import B01, b0, omega0, omega1, r0

_SQRT2PI = float(np.sqrt(2 * np.pi))
_K = 2 ** (1 / 10)  # delta' = delta * _K * u^(1/10)

DEFAULT_RTOL = 1e-8


@lru_cache(maxsize=1)
def coefficient_tables() -> tuple[np.ndarray, np.ndarray]:
    """The corrected tables ``A[k, n]``, ``B[k, n]`` of mu2 and mu4 (k: power of delta', n: of a2).

    Returns
    -------
    (A, B) : tuple of (3, 3) ndarrays
        [BP01] eqs. (24), (25); signs as settled by quadrature (module docstring).
    """
    A = np.array(
        [
            [0.0, 0.0, 0.0],
            [omega0, 6 / 25 * omega0, 21 / 2500 * omega0],
            [-omega1, -119 / 400 * omega1, -4641 / 640000 * omega1],
        ]
    )
    B = np.array(
        [
            [0.0, B01, _SQRT2PI / 8],
            [56 / 10 * omega0, 1806 / 250 * omega0, -567 / 12500 * omega0],
            [-77 / 10 * omega1, -476973 / 44000 * omega1, 4459833 / 70400000 * omega1],
        ]
    )
    A.setflags(write=False)
    B.setflags(write=False)
    return A, B


def moments(delta_prime: np.ndarray | float, a2: np.ndarray | float) -> tuple:
    """mu2 and mu4 of the second-order theory.

    Parameters
    ----------
    delta_prime : float or ndarray
        Running dissipation parameter ``delta (2u)^(1/10)``, dimensionless.
    a2 : float or ndarray
        Sonine coefficient.

    Returns
    -------
    (mu2, mu4) : tuple
    """
    A, B = coefficient_tables()
    d = np.asarray(delta_prime, dtype=float)
    a = np.asarray(a2, dtype=float)
    pa = np.stack([np.ones_like(a), a, a * a])
    pd = np.stack([np.ones_like(d), d, d * d])
    mu2 = np.einsum("kn,k...,n...->...", A, pd, pa)
    mu4 = np.einsum("kn,k...,n...->...", B, pd, pa)
    return mu2, mu4


def rhs(t: float, u: float, a2: float, delta: float) -> tuple[float, float]:
    """du/dt and da2/dt per tau_c(0) in the plain variables (for tests and the docs)."""
    dp = delta * _K * u**0.1
    mu2, mu4 = moments(dp, a2)
    du = -(2 / 3) * b0 * u**1.5 * mu2
    da2 = r0 * u**0.5 * (mu2 * (1 + a2) - mu4 / 5)
    return float(du), float(da2)


class _System:
    """Right-hand side and Jacobian in (s = ln(1+t); y = ln u, w = a2/delta)."""

    def __init__(self, delta: float) -> None:
        A, B = coefficient_tables()
        self.delta = delta
        self.A = A
        self.B = B

    def _parts(self, s: float, y: np.ndarray):
        A, B, delta = self.A, self.B, self.delta
        u = np.exp(y[0])
        a = delta * y[1]
        G = np.sqrt(u)
        D = delta * _K * u**0.1
        P = A[1, 0] + A[1, 1] * a + A[1, 2] * a * a
        Pa = A[1, 1] + 2 * A[1, 2] * a
        Q = A[2, 0] + A[2, 1] * a + A[2, 2] * a * a
        Qa = A[2, 1] + 2 * A[2, 2] * a
        R = B[1, 0] + B[1, 1] * a + B[1, 2] * a * a
        Ra = B[1, 1] + 2 * B[1, 2] * a
        S = B[2, 0] + B[2, 1] * a + B[2, 2] * a * a
        Sa = B[2, 1] + 2 * B[2, 2] * a
        mu2 = D * P + D * D * Q
        mu2_y = 0.1 * D * P + 0.2 * D * D * Q
        mu2_a = D * Pa + D * D * Qa
        # mu4 / delta without the 1/delta singularity: B01 a / delta = B01 w
        mu4 = B[0, 1] * a + B[0, 2] * a * a + D * R + D * D * S
        mu4_y = 0.1 * D * R + 0.2 * D * D * S
        mu4_a = B[0, 1] + 2 * B[0, 2] * a + D * Ra + D * D * Sa
        H = mu2 * (1 + a) - mu4 / 5
        H_y = mu2_y * (1 + a) - mu4_y / 5
        H_a = mu2_a * (1 + a) + mu2 - mu4_a / 5
        e = np.exp(s)
        return e, G, mu2, mu2_y, mu2_a, H, H_y, H_a

    def fun(self, s: float, y: np.ndarray) -> np.ndarray:
        e, G, mu2, _, _, H, _, _ = self._parts(s, y)
        return np.array([-e * (2 / 3) * b0 * G * mu2, e * r0 * G * H / self.delta])

    def jac(self, s: float, y: np.ndarray) -> np.ndarray:
        e, G, mu2, mu2_y, mu2_a, H, H_y, H_a = self._parts(s, y)
        c1 = -e * (2 / 3) * b0 * G
        c2 = e * r0 * G
        return np.array(
            [
                [c1 * (0.5 * mu2 + mu2_y), c1 * self.delta * mu2_a],
                [c2 * (0.5 * H + H_y) / self.delta, c2 * H_a],
            ]
        )


def solve(t: np.ndarray, delta: float, rtol: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Integrate the corrected second-order theory.

    Parameters
    ----------
    t : ndarray
        Sorted distinct times >= 0 in units of tau_c(0).
    delta : float
        Dissipation parameter (dimensionless, > 0).
    rtol : float, optional
        Relative tolerance of the integrator in ``ln u`` and ``a2/delta`` (default 1e-8;
        range [1e-13, 1e-3]).  1e-11 gives about 1e-9 relative in u and 1e-10 absolute in a2.

    Returns
    -------
    (u, a2) : tuple of ndarray
        ``T/T0`` and ``a2`` at ``t``.
    """
    rtol = DEFAULT_RTOL if rtol is None else check_scalar("rtol", rtol, low=1e-13, high=1e-3)
    t = np.asarray(t, dtype=float)
    u = np.ones_like(t)
    a2 = np.zeros_like(t)
    s_eval = np.log1p(t)
    pos = s_eval > 0
    if not np.any(pos):
        return u, a2
    system = _System(delta)
    # distinct times can share a value of ln(1 + t) near 1e15: evaluate each value once
    s_unique, inverse = np.unique(s_eval[pos], return_inverse=True)
    sol = solve_ivp(
        system.fun,
        (0.0, float(s_eval[-1])),
        np.array([0.0, 0.0]),
        method="LSODA",
        t_eval=s_unique,
        jac=system.jac,
        rtol=rtol,
        atol=np.array([rtol, rtol]),
        first_step=min(1e-3, float(s_eval[-1])),
    )
    if sol.status != 0 or not np.all(np.isfinite(sol.y)):  # pragma: no cover - defensive
        raise InputError(f"sonine2: integration failed for delta={delta:g}: {sol.message}")
    u[pos] = np.exp(sol.y[0])[inverse]
    a2[pos] = delta * sol.y[1][inverse]
    return u, a2


def solve_grid(t: np.ndarray, deltas: np.ndarray, rtol: float = 1e-11
               ) -> tuple[np.ndarray, np.ndarray]:
    """Solve the theory for many ``delta`` at once (one banded ODE system; for tables).

    The ``2 M`` unknowns ``(ln u, a2/delta)`` are interleaved per delta, so the Jacobian
    (analytic, as in :func:`solve`) is banded with bandwidth 1 and LSODA's cost per step grows
    linearly with ``M``.  LSODA's error norm is an RMS over all components, so the tolerance
    given to it is ``rtol / sqrt(2 M)`` (a bound on each component's share);
    ``tests/test_table.py`` checks the result against single solves.

    Parameters
    ----------
    t : ndarray
        Sorted distinct times ``>= 0`` in units of tau_c(0).
    deltas : ndarray
        Dissipation parameters, shape ``(M,)``, each in (0, 0.3].
    rtol : float
        Relative tolerance per component (as ``rtol`` of :func:`solve`).

    Returns
    -------
    (u, a2) : tuple of ndarray
        Shape ``(len(t), M)``.
    """
    t = np.asarray(t, dtype=float)
    deltas = np.asarray(deltas, dtype=float).reshape(-1)
    m = deltas.size
    u = np.ones((t.size, m))
    a2 = np.zeros((t.size, m))
    s_eval = np.log1p(t)
    pos = s_eval > 0
    if not np.any(pos) or m == 0:
        return u, a2
    system = _System(deltas)
    tol = max(rtol / np.sqrt(2 * m), 2.5e-14)

    def fun(s: float, y: np.ndarray) -> np.ndarray:
        return system.fun(s, y.reshape(m, 2).T).T.ravel()

    def jac(s: float, y: np.ndarray) -> np.ndarray:
        (j00, j01), (j10, j11) = system.jac(s, y.reshape(m, 2).T)
        packed = np.zeros((3, 2 * m))  # packed[1 + i - j, j] = J[i, j] (uband = lband = 1)
        packed[1, 0::2], packed[1, 1::2] = j00, j11
        packed[0, 1::2] = j01
        packed[2, 0::2] = j10
        return packed

    s_unique, inverse = np.unique(s_eval[pos], return_inverse=True)
    sol = solve_ivp(fun, (0.0, float(s_eval[-1])), np.zeros(2 * m), method="LSODA",
                    t_eval=s_unique, jac=jac, lband=1, uband=1, rtol=tol, atol=tol,
                    first_step=min(1e-3, float(s_eval[-1])))
    if sol.status != 0 or not np.all(np.isfinite(sol.y)):  # pragma: no cover - defensive
        raise InputError(f"sonine2: grid integration failed: {sol.message}")
    y = sol.y.reshape(m, 2, -1)[:, :, inverse]
    u[pos] = np.exp(y[:, 0]).T
    a2[pos] = (deltas[:, None] * y[:, 1]).T
    return u, a2


__all__ = ["solve", "solve_grid", "moments", "coefficient_tables", "rhs", "DEFAULT_RTOL"]
