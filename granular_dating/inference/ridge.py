"""Sampling variables along the ridge of a cloud that has forgotten its initial temperature.

Late in the cooling the window's ``a2(t)`` and ``T(t)`` are fixed by the state of the gas at
the first epoch ``t_1`` (its temperature, its collision time and its running dissipation),
while the initial temperature ``T0`` and with it the age are left to a one-dimensional ridge:
a hotter, younger-looking gas with shorter collision times cools into the same state at
``t_1`` (``docs/dating.md``, "Sampling variables").  In the plain variables
``(t_i, ln delta, ln tau_c0, ln T0)`` that ridge is long and curved; in

    rho     = ln(T0 / T(t_1)) = -ln u(tau_1; delta),  tau_1 = (t_1 - t_i) / tau_c0
    ln d_1  = ln delta - rho / 10     (the running delta' at t_1 is delta (2 u_1)^(1/10))
    ln c_1  = ln tau_c0 + rho / 2     (the collision time at t_1, tau_c0 / sqrt(u_1))
    ln T_1  = ln T0 - rho             (the temperature at t_1)

the data fix the last three and the ridge runs along ``rho``.  The inverse map solves
``ln u(tau_1; delta) = -rho`` for ``tau_1`` (``u`` falls monotonically; the compiled table
does it, :meth:`granular_dating.inference.fastlike.FusedTable.invert_log_u`), then
``t_i = t_1 - tau_c0 tau_1``.  The Jacobian of the map to the plain variables is

    |d(t_i, ln delta, ln tau_c0, ln T0) / d(rho, ln d_1, ln c_1, ln T_1)|
        = tau_c0 / |d ln u / d tau|

(the three logarithms are shifted by multiples of ``rho``, so the determinant is the
derivative of ``t_i`` along ``rho`` at fixed ``delta``, ``tau_c0``), and the density of the new
variables is the plain density times it.  Other columns (a law's scale, the grain radius)
pass through unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

#: Shifts of the columns ``(ln delta, ln tau_c0, ln T0)`` per unit of ``rho``.
_SHIFT: dict[str, float] = {"delta": 0.1, "tau_c0": -0.5, "initial_temperature": 1.0}


@dataclass(frozen=True)
class RidgeMap:
    """The map between the ridge variables and the plain sampling variables.

    Parameters
    ----------
    space : ParameterSpace
        The plain space (impact time itself in its column, no origin, no log age).
    t1 : float
        The first epoch (the observations' time unit).
    fused : FusedTable
        The compiled table of the posterior (:mod:`granular_dating.inference.fastlike`).
    """

    space: Any
    t1: float
    fused: Any

    @property
    def _cols(self) -> tuple[int, dict[int, float]]:
        names = self.space.names
        shifts = {names.index(n): s for n, s in _SHIFT.items() if n in names}
        return names.index("impact_time"), shifts

    def to_plain(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ridge variables ``(W, d)`` -> ``(plain variables (W, d), ln |Jacobian| (W,))``;
        rows the map cannot take (``rho < 0``, outside the table) are NaN with ``-inf``."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        i_t, shifts = self._cols
        rho = theta[:, i_t]
        out = np.array(theta, dtype=float, copy=True)
        for j, s in shifts.items():
            out[:, j] = theta[:, j] + s * rho
        i_d = self.space.index("delta")
        i_c = self.space.index("tau_c0")
        logj = np.full(theta.shape[0], -np.inf)
        ok = np.all(np.isfinite(theta), axis=1) & (rho >= 0.0)
        if np.any(ok):
            with np.errstate(over="ignore"):
                delta = np.exp(out[ok, i_d])
            tau, slope, outside = self.fused.invert_log_u(-rho[ok], delta)
            good = ~outside & (slope < 0.0) & np.isfinite(tau)
            idx = np.flatnonzero(ok)
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                tc = np.exp(out[idx, i_c])
                out[idx, i_t] = np.where(good, self.t1 - tc * tau, np.nan)
                logj[idx] = np.where(good, out[idx, i_c] - np.log(-slope), -np.inf)
        bad = ~np.isfinite(logj)
        out[bad] = np.nan
        return out, logj

    def from_plain(self, theta: np.ndarray) -> np.ndarray:
        """Plain variables ``(W, d)`` -> ridge variables (NaN rows where the table does not
        cover the point or the impact is after the first epoch)."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        i_t, shifts = self._cols
        i_d = self.space.index("delta")
        i_c = self.space.index("tau_c0")
        with np.errstate(over="ignore", invalid="ignore"):
            tau1 = (self.t1 - theta[:, i_t]) / np.exp(theta[:, i_c])
            delta = np.exp(theta[:, i_d])
        ok = np.isfinite(tau1) & (tau1 >= 0.0) & np.isfinite(delta)
        rho = np.full(theta.shape[0], np.nan)
        if np.any(ok):
            log_u, outside = self.fused.log_u(tau1[ok], delta[ok])
            rho[ok] = np.where(outside, np.nan, -log_u)
        out = np.array(theta, dtype=float, copy=True)
        out[:, i_t] = rho
        for j, s in shifts.items():
            out[:, j] = theta[:, j] - s * rho
        return out


__all__ = ["RidgeMap"]
