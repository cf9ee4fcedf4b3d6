"""Sampling variables along the ridge of a cloud that has forgotten its initial temperature.

Late in the cooling the window's ``a2(t)`` and ``T(t)`` are fixed by the state of the gas at
the first epoch ``t_1`` (its temperature, its cooling rate and its running dissipation), while
the initial temperature ``T0`` and with it the age are left to a one-dimensional ridge: a
hotter, older gas with shorter collision times cools into the same state at ``t_1``
(``docs/dating.md``, "Ridge variables").  In the plain variables
``(t_i, ln delta, ln tau_c0, ln T0)`` that ridge is long and curved.  With the cooling before
the first epoch and the cooling rate there,

    rho = ln(T0 / T(t_1)) = -ln u(tau_1; delta),    tau_1 = (t_1 - t_i) / tau_c0,
    k_1 = |d ln T / dt|(t_1) = |d ln u / d tau|(tau_1; delta) / tau_c0,

the ridge variables replace two columns:

    impact time -> ln T_1 = ln T0 - rho   (the temperature at t_1; ``rho`` itself when T0 is
                                           not sampled)
    ln tau_c0   -> ln k_1                 (the cooling rate at t_1, per unit of time)

and keep ``ln delta`` and ``ln T0``, whose prior bounds stay walls along the axes.  The data
fix ``ln T_1``, ``ln k_1`` and the running dissipation ``ln delta - rho / 10``, all linear in
these variables, and the ridge runs along ``ln T0`` (along ``rho`` without ``T0``).  The
inverse map solves ``ln u(tau_1; delta) = -rho`` for ``tau_1`` (``u`` falls monotonically;
the compiled table does it and gives the slope there,
:meth:`granular_dating.inference.fastlike.FusedTable.invert_log_u`), then
``tau_c0 = |d ln u / d tau| / k_1`` and ``t_i = t_1 - tau_c0 tau_1``: explicit, no search in
two dimensions.  The Jacobian of the map to the plain variables is exactly

    |d(t_i, ln delta, ln tau_c0, ln T0) / d(ridge variables)| = tau_c0 / |d ln u / d tau|

at ``tau_1`` (the derivative of the slope cancels from the determinant), and the density of
the ridge variables is the plain density times it.  Other columns (a law's scale, the grain
radius) pass through unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..kinetics.mixture_table import S_MAX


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
    def _t0_column(self) -> int | None:
        names = self.space.names
        return names.index("initial_temperature") if "initial_temperature" in names else None

    def _delta(self, theta: np.ndarray) -> np.ndarray:
        with np.errstate(over="ignore"):
            return np.exp(theta[:, self.space.index("delta")])

    def _invert_log_u(self, target: np.ndarray, theta: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(tau_1, d ln u / d tau, outside)`` where ``ln u(tau_1) = target`` for the rows
        ``theta`` (their ``delta``; the compiled table's inverse)."""
        return self.fused.invert_log_u(target, self._delta(theta))

    def _log_u(self, tau1: np.ndarray, theta: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(ln u(tau_1), d ln u / d tau, outside)`` for the rows ``theta``."""
        delta = self._delta(theta)
        log_u, outside = self.fused.log_u(tau1, delta)
        log_u = np.where(outside, np.nan, log_u)
        _, slope, out2 = self.fused.invert_log_u(log_u, delta)
        return log_u, slope, outside | out2

    def rho(self, theta: np.ndarray) -> np.ndarray:
        """``rho = ln(T0 / T(t_1))``, the cooling before the first epoch, of ridge variables
        ``(W, d)``."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        i_t, i_T = self.space.index("impact_time"), self._t0_column
        return theta[:, i_t] if i_T is None else theta[:, i_T] - theta[:, i_t]

    def to_plain(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ridge variables ``(W, d)`` -> ``(plain variables (W, d), ln |Jacobian| (W,))``;
        rows the map cannot take (``rho < 0``, outside the table) are NaN with ``-inf``."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        space = self.space
        i_t, i_c = space.index("impact_time"), space.index("tau_c0")
        rho = self.rho(theta)
        out = np.array(theta, dtype=float, copy=True)
        logj = np.full(theta.shape[0], -np.inf)
        ok = np.all(np.isfinite(theta), axis=1) & (rho >= 0.0)
        if np.any(ok):
            idx = np.flatnonzero(ok)
            tau, slope, outside = self._invert_log_u(-rho[idx], theta[idx])
            good = ~outside & (slope < 0.0) & np.isfinite(tau)
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                ln_tc = np.log(-slope) - theta[idx, i_c]  # tau_c0 = |d ln u/d tau| / rate
                out[idx, i_c] = ln_tc
                out[idx, i_t] = np.where(good, self.t1 - np.exp(ln_tc) * tau, np.nan)
                logj[idx] = np.where(good, ln_tc - np.log(-slope), -np.inf)
        out[~np.isfinite(logj)] = np.nan
        return out, logj

    def from_plain(self, theta: np.ndarray) -> np.ndarray:
        """Plain variables ``(W, d)`` -> ridge variables (NaN rows where the table does not
        cover the point or the impact is after the first epoch)."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        space = self.space
        i_t, i_d, i_c, i_T = (space.index("impact_time"), space.index("delta"),
                              space.index("tau_c0"), self._t0_column)
        with np.errstate(over="ignore", invalid="ignore"):
            tau1 = (self.t1 - theta[:, i_t]) / np.exp(theta[:, i_c])
            delta = np.exp(theta[:, i_d])
        ok = np.isfinite(tau1) & (tau1 >= 0.0) & np.isfinite(delta)
        rho = np.full(theta.shape[0], np.nan)
        rate = np.full(theta.shape[0], np.nan)
        if np.any(ok):
            log_u, slope, out2 = self._log_u(tau1[ok], theta[ok])
            rho[ok] = np.where(out2, np.nan, -log_u)
            with np.errstate(invalid="ignore", divide="ignore"):
                rate[ok] = np.log(-slope) - theta[ok, i_c]
        out = np.array(theta, dtype=float, copy=True)
        out[:, i_t] = rho if i_T is None else theta[:, i_T] - rho
        out[:, i_c] = rate
        out[~np.isfinite(rho) | ~np.isfinite(rate)] = np.nan
        return out


@dataclass(frozen=True)
class MixtureRidgeMap(RidgeMap):
    """The ridge variables of a polydisperse fit: ``u`` is that of class 0 (the smallest
    grains, whose ``T_0/m_0`` the ``T0`` column holds), from the fit's mixture table at the
    walker's ``delta`` and size index (:meth:`MixtureTable.class_log_u
    <granular_dating.kinetics.mixture_table.MixtureTable.class_log_u>` and its inverse).
    ``fused`` is the :class:`~granular_dating.kinetics.mixture_table.MixtureTable`.  The map
    and its Jacobian are those of :class:`RidgeMap`: the size index passes through, like
    ``delta``."""

    def _p(self, theta: np.ndarray) -> np.ndarray | None:
        names = self.space.names
        return theta[:, names.index("size_index")] if "size_index" in names else None

    def _usable(self, theta: np.ndarray) -> np.ndarray:
        """Rows whose ``delta`` and size index the table covers."""
        lo, hi = self.fused.delta_range
        ok = (self._delta(theta) >= lo) & (self._delta(theta) <= hi)
        p = self._p(theta)
        if p is not None:
            plo, phi = self.fused.p_range
            ok &= (p >= plo) & (p <= phi)
        return ok

    def _invert_log_u(self, target: np.ndarray, theta: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self._on_table(theta, lambda d, p, rows: self.fused.invert_class_log_u(
            target[rows], d, p))

    def _log_u(self, tau1: np.ndarray, theta: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        def one(d, p, rows):
            t = tau1[rows]
            v, slope = self.fused.class_log_u(np.clip(t, 0.0, S_MAX), d, p)
            out = ~(t <= S_MAX) | ~(slope < 0.0)
            return v, slope, out
        return self._on_table(theta, one)

    def _on_table(self, theta, fn) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = theta.shape[0]
        a, b = np.full(n, np.nan), np.full(n, np.nan)
        outside = np.ones(n, dtype=bool)
        ok = self._usable(theta)
        if np.any(ok):
            rows = np.flatnonzero(ok)
            p = self._p(theta)
            a[rows], b[rows], outside[rows] = fn(self._delta(theta)[rows],
                                                 None if p is None else p[rows], rows)
        return a, b, outside


__all__ = ["MixtureRidgeMap", "RidgeMap"]
