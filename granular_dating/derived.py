"""Quantities derived from the sampled parameters of a dating fit (plain floats, vectorised).

* ``age``: time from the impact to the last epoch, ``t_last - t_i`` (observer's time unit);
* ``tau_0 = 5 tau_c(0) / (16 q0 delta)``: the slow time of the theory (physics.md; [BP01]
  eq. tau0), same unit as ``tau_c(0)``;
* ``A_alpha25 = delta / T0^(1/10)`` with ``T0`` per unit mass in m^2/s^2, unit (s/m)^(1/5)
  (physics.md, "Objects": ``delta = A alpha^(2/5) T0^(1/10)``);
* ``grain_diameter`` ``sigma`` from ``tau_c(0) = 1 / (4 sqrt(pi) g2 sigma^2 n sqrt(T0))``
  with the Carnahan-Starling ``g2(eta)``, ``eta = pi n sigma^3 / 6`` (physics.md).
"""

from __future__ import annotations

import numpy as np

from .constants import q0

#: Unit string (astropy-parseable) of A alpha^(2/5), i.e. (s/m)^(1/5).
A_ALPHA25_UNIT: str = "s(1/5) / m(1/5)"

#: Packing fraction above which no grain diameter is returned (random close packing).
ETA_MAX: float = 0.64


def age(impact_time: np.ndarray, last_epoch: float) -> np.ndarray:
    """Time from the impact to the last epoch (same unit as the inputs)."""
    return float(last_epoch) - np.asarray(impact_time, dtype=float)


def tau_0(tau_c0: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Slow time ``5 tau_c(0) / (16 q0 delta)`` in the unit of ``tau_c0``."""
    return 5.0 * np.asarray(tau_c0, dtype=float) / (16.0 * q0 * np.asarray(delta, dtype=float))


def a_alpha25(delta: np.ndarray, t0_m2s2: np.ndarray) -> np.ndarray:
    """``A alpha^(2/5) = delta / T0^(1/10)`` in (s/m)^(1/5); ``T0`` per unit mass in m^2/s^2."""
    return np.asarray(delta, dtype=float) / np.asarray(t0_m2s2, dtype=float) ** 0.1


def g2_carnahan_starling(eta: np.ndarray) -> np.ndarray:
    """Contact value of the pair correlation, ``(2 - eta) / (2 (1 - eta)^3)``."""
    eta = np.asarray(eta, dtype=float)
    return (2.0 - eta) / (2.0 * (1.0 - eta) ** 3)


def grain_diameter(tau_c0_s: np.ndarray, t0_m2s2: np.ndarray, n_m3: np.ndarray) -> np.ndarray:
    """Grain diameter ``sigma`` (m) from ``tau_c(0)`` (s), ``T0`` (m^2/s^2) and ``n`` (m^-3).

    Solves ``g2(eta) sigma^2 = K``, ``K = 1 / (4 sqrt(pi) n sqrt(T0) tau_c(0))``, by bisection in
    ``ln sigma`` (the left side increases with ``sigma``; ``g2 >= 1`` bounds ``sigma`` by the
    dilute value ``sqrt(K)``).  NaN where no solution with ``eta < ETA_MAX`` exists or an input
    is not positive.  Vectorised; 60 bisection steps (relative accuracy ~1e-16 of the bracket).
    """
    tau, t0, n = np.broadcast_arrays(
        np.asarray(tau_c0_s, dtype=float),
        np.asarray(t0_m2s2, dtype=float),
        np.asarray(n_m3, dtype=float),
    )
    ok = (tau > 0) & (t0 > 0) & (n > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = 1.0 / (4.0 * np.sqrt(np.pi) * n * np.sqrt(t0) * tau)
        sig_max = np.cbrt(6.0 * ETA_MAX / (np.pi * n))
        hi = np.where(ok, np.minimum(np.sqrt(k), sig_max), 1.0)
        lo = np.where(ok, hi * 1e-6, 0.5)

        def f(s: np.ndarray) -> np.ndarray:
            eta = np.pi * n * s**3 / 6.0
            return g2_carnahan_starling(eta) * s * s - k

        # a root exists iff f(hi) >= 0 (f(0+) = -K < 0)
        ok &= f(hi) >= 0
        for _ in range(60):
            mid = np.sqrt(lo * hi)
            pos = f(mid) >= 0
            hi = np.where(pos, mid, hi)
            lo = np.where(pos, lo, mid)
    out = np.sqrt(lo * hi)
    return np.where(ok, out, np.nan)


__all__ = [
    "age",
    "tau_0",
    "a_alpha25",
    "grain_diameter",
    "g2_carnahan_starling",
    "A_ALPHA25_UNIT",
    "ETA_MAX",
]
