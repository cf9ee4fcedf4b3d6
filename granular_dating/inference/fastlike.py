"""The log posterior of the ``"table"`` model in one compiled loop.

With the table (:mod:`granular_dating.kinetics.table`) the forward model costs ~0.3 us per
walker and epoch, and the numpy bookkeeping around it (sampling variables to physical
parameters, prior, clipping, the Gaussian) dominates :meth:`LogPosterior.log_prob`: ~0.2 ms
per call of 16 walkers, against ~15 us for the same arithmetic in a compiled loop.  This
module is that loop: for every walker it maps the sampling variables to physical parameters,
applies the prior and the support rules, interpolates ``a2`` and ``T/T0`` at the epochs and
accumulates the Gaussian log likelihood, with the same formulas and in the same order as the
numpy path of :class:`granular_dating.inference.likelihood.LogPosterior` (which stays the reference:
``tests/test_fastlike.py`` compares the two).

With the model's error in the likelihood (``model_error = "include"``) the kernel adds the
marginalised correlated systematic of :mod:`granular_dating.inference.modelerror` (five sums
per walker, :func:`_model_error_term`), as the numpy path does.

Walkers the table does not cover (``delta`` below its grid, or times beyond ``T_MAX_TABLE``,
where the table falls back to its ODE) are flagged by the kernel and evaluated by the numpy
path, so the result never depends on an extrapolation.

:func:`fused_table` decides whether a posterior can use the kernel (the ``"table"`` model, and
temperature data only together with a sampled ``T0``) and returns a :class:`FusedTable`, or
``None``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from ..kinetics.table import _TAU0_COEF, BASES, T_MAX_TABLE, _hermite, _locate, load
from .priors import Uniform


@njit(cache=True, error_model="numpy")  # IEEE division (0/0 -> NaN, refused), as numpy
def _kernel(theta, prior_given, lp_in, cols, origin, log_age, t_ref, flat_cols, flat_lo, flat_hi,
            prior_const, box, support, time, need_a2, need_u, grid, Y, J, W, R, tab_limits,
            ia, a2_ia, inv_a2_err, it, t_it, inv_t_err, ib, a2_b, t_b, inv_cov, g_const,
            me_on, me_par, me_grid, me_tab, out, status):  # pragma: no cover - compiled
    """Log posterior of every walker; ``status[m] = 1`` where the numpy path must take over.

    ``cols`` = column of (impact time or origin, ln delta, ln tau_c0, ln T0 or -1);
    ``log_age``: that column holds ``ln(t_ref - x)`` of the impact time or origin ``x`` (its
    Jacobian is added to an in-kernel prior);
    ``box`` = (active, low, high) of a uniform prior on the physical impact time;
    ``support`` = (impact low, impact high, delta low, delta high, t_max);
    ``grid`` = (x0, hx, 1 / bin width of ``J``, tau0 coefficient, ``c`` of ``T0 = c delta^10``
    for a law of fixed scale, else NaN), ``Y`` the table's nodes in ln delta and ``J`` its
    cell map; ``tab_limits`` = (delta min, delta max, t max) of the
    table; ``me_on``: the model's error enters as a correlated systematic
    (:mod:`granular_dating.inference.modelerror`), ``me_par = (K,)``, ``me_grid`` its
    delta nodes and ``me_tab`` the (a2_abs, u_rel, a2_rel) rows at them.
    """
    nw, nd = theta.shape
    n = time.shape[0]
    a2m = np.empty(n)
    tm = np.empty(n)
    nx = W.shape[1]
    x0, hx, inv_hb, tau0_coef = grid[0], grid[1], grid[2], grid[3]
    i_t, i_d, i_c, i_T = cols[0], cols[1], cols[2], cols[3]
    for m in range(nw):
        out[m] = -np.inf
        status[m] = 0
        finite = True
        for c in range(nd):
            if not np.isfinite(theta[m, c]):
                finite = False
        if not finite:
            continue
        # physical parameters (exp may overflow to inf: refused below, as in numpy)
        delta = np.exp(theta[m, i_d])
        tauc = np.exp(theta[m, i_c])
        ti = theta[m, i_t]
        if log_age:
            ti = t_ref - np.exp(ti)
        if origin:
            ti = ti + tau0_coef * tauc / delta
        # prior
        if prior_given:
            lp = lp_in[m]
            if not np.isfinite(lp):
                continue
        else:
            lp = prior_const
            inside = True
            for c in range(flat_cols.shape[0]):
                v = theta[m, flat_cols[c]]
                if not (v >= flat_lo[c] and v <= flat_hi[c]):
                    inside = False
            if box[0] > 0.0 and not (ti >= box[1] and ti <= box[2]):
                inside = False
            if not inside or not np.isfinite(lp):
                continue
            if log_age:  # as numpy: flat constants + (box log density + Jacobian)
                lp = prior_const + (box[3] + theta[m, i_t])
            elif box[0] > 0.0:
                lp = prior_const + box[3]
        # support of the likelihood
        if not (ti >= support[0] and ti < support[1] and ti <= time[0]):
            continue
        if not (delta > support[2] and delta < support[3]):
            continue
        tau_first = (time[0] - ti) / tauc
        tau_last = (time[n - 1] - ti) / tauc
        if not (tau_first >= 0.0 and tau_last <= support[4]):
            continue
        if delta < tab_limits[0] or delta > tab_limits[1] or tau_last > tab_limits[2]:
            status[m] = 1  # outside the table: the numpy path solves (or refuses) it
            continue
        temp0 = np.exp(theta[m, i_T]) if i_T >= 0 else grid[4] * delta**10
        j, q, hy = _locate(np.log(delta), Y, J, inv_hb)
        inv_tau0 = delta / tau0_coef
        for k in range(n):
            if not (need_a2[k] or need_u[k]):
                continue
            tau = min(max((time[k] - ti) / tauc, 0.0), support[4])
            fx = (np.log1p(tau) - x0) / hx
            i = min(max(int(fx), 0), nx - 2)
            p = fx - i
            if need_a2[k]:
                a2m[k] = _hermite(W, i, j, p, q, hx, hy) * delta
            if need_u[k]:
                r = _hermite(R, i, j, p, q, hx, hy)
                tm[k] = np.exp(r - (5.0 / 3.0) * np.log1p(tau * inv_tau0)) * temp0
        chi2 = 0.0
        for s in range(ia.shape[0]):
            d = (a2m[ia[s]] - a2_ia[s]) * inv_a2_err[s]
            chi2 += d * d
        for s in range(it.shape[0]):
            d = (tm[it[s]] - t_it[s]) * inv_t_err[s]
            chi2 += d * d
        for s in range(ib.shape[0]):
            ra = a2m[ib[s]] - a2_b[s]
            rt = tm[ib[s]] - t_b[s]
            chi2 += (inv_cov[s, 0, 0] * ra * ra + 2.0 * inv_cov[s, 0, 1] * ra * rt
                     + inv_cov[s, 1, 1] * rt * rt)
        ll = g_const - 0.5 * chi2
        if me_on:
            ll += _model_error_term(delta, a2m, tm, ia, a2_ia, inv_a2_err, it, t_it, inv_t_err,
                                    ib, a2_b, t_b, inv_cov, me_par, me_grid, me_tab)
        if not np.isfinite(ll):
            continue
        res = lp + ll
        if np.isfinite(res):
            out[m] = res


@njit(cache=True, error_model="numpy")
def _interp(x, xp, fp):  # pragma: no cover - compiled
    """``np.interp(x, xp, fp)`` for one point (constant beyond the ends)."""
    k = xp.shape[0]
    if x <= xp[0]:
        return fp[0]
    if x >= xp[k - 1]:
        return fp[k - 1]
    j = 0
    while xp[j + 1] < x:
        j += 1
    w = (x - xp[j]) / (xp[j + 1] - xp[j])
    return fp[j] + w * (fp[j + 1] - fp[j])


@njit(cache=True, error_model="numpy")
def _model_error_term(delta, a2m, tm, ia, a2_ia, inv_a2_err, it, t_it, inv_t_err, ib, a2_b, t_b,
                      inv_cov, me_par, me_grid, me_tab):  # pragma: no cover - compiled
    """``0.5 v^T M^-1 v - 0.5 ln det M`` of one walker: the fully correlated model error
    marginalised (the sums of :func:`granular_dating.inference.modelerror.correction`)."""
    a_abs = _interp(delta, me_grid, me_tab[0])
    u_rel = _interp(delta, me_grid, me_tab[1])
    a2_rel = _interp(delta, me_grid, me_tab[2])
    va = 0.0
    vu = 0.0
    maa = 0.0
    muu = 0.0
    mau = 0.0
    for s in range(ia.shape[0]):
        k = ia[s]
        sa = a2_rel * abs(a2m[k]) + a_abs
        w = inv_a2_err[s] * inv_a2_err[s]
        va += sa * (a2m[k] - a2_ia[s]) * w
        maa += sa * sa * w
    for s in range(it.shape[0]):
        k = it[s]
        st = u_rel * abs(tm[k])
        w = inv_t_err[s] * inv_t_err[s]
        vu += st * (tm[k] - t_it[s]) * w
        muu += st * st * w
    for s in range(ib.shape[0]):
        k = ib[s]
        sa = a2_rel * abs(a2m[k]) + a_abs
        st = u_rel * abs(tm[k])
        ra = a2m[k] - a2_b[s]
        rt = tm[k] - t_b[s]
        p00, p01, p11 = inv_cov[s, 0, 0], inv_cov[s, 0, 1], inv_cov[s, 1, 1]
        va += sa * (p00 * ra + p01 * rt)
        vu += st * (p01 * ra + p11 * rt)
        maa += sa * sa * p00
        muu += st * st * p11
        mau += sa * st * p01
    m00 = 1.0 + maa
    m11 = 1.0 + muu
    det = m00 * m11 - mau * mau
    quad = (m11 * va * va - 2.0 * mau * va * vu + m00 * vu * vu) / det
    return 0.5 * quad - 0.5 * np.log(det)


@njit(cache=True, error_model="numpy")
def _log_u_kernel(tau, delta, grid, Y, J, R, tab_limits, out, status):  # pragma: no cover
    """``ln(T/T0)`` of the table at ``tau`` (units of tau_c(0)) and ``delta``, per walker, as
    :func:`_kernel` computes it; ``status[m] = 1`` where the table does not cover the point."""
    nx = R.shape[1]
    x0, hx, inv_hb, tau0_coef = grid[0], grid[1], grid[2], grid[3]
    for m in range(tau.shape[0]):
        t = tau[m]
        d = delta[m]
        if not (t >= 0.0 and t <= tab_limits[2] and d >= tab_limits[0] and d <= tab_limits[1]):
            status[m] = 1
            out[m] = np.nan
            continue
        status[m] = 0
        j, q, hy = _locate(np.log(d), Y, J, inv_hb)
        fx = (np.log1p(t) - x0) / hx
        i = min(max(int(fx), 0), nx - 2)
        p = fx - i
        out[m] = _hermite(R, i, j, p, q, hx, hy) - (5.0 / 3.0) * np.log1p(t * d / tau0_coef)


@njit(cache=True, inline="always")
def _log_u_at(x, R, j, q, hy, x0, hx, k):  # pragma: no cover - compiled
    """The table's ``ln(T/T0)`` at ``x = ln(1 + tau)`` in the delta cell ``(j, q, hy)``
    (``k = delta / tau0 coefficient``)."""
    nx = R.shape[1]
    fx = (x - x0) / hx
    i = min(max(int(fx), 0), nx - 2)
    return _hermite(R, i, j, fx - i, q, hx, hy) - (5.0 / 3.0) * np.log1p(np.expm1(x) * k)


@njit(cache=True, inline="always")
def _dlog_u_dx(x, h, R, j, q, hy, x0, hx, k):  # pragma: no cover - compiled
    """Central difference of :func:`_log_u_at` in ``x`` with step ``h``."""
    return (_log_u_at(x + h, R, j, q, hy, x0, hx, k)
            - _log_u_at(x - h, R, j, q, hy, x0, hx, k)) / (2.0 * h)


@njit(cache=True, error_model="numpy")
def _invert_log_u_kernel(target, delta, grid, Y, J, R, tab_limits, tau, slope,
                         status):  # pragma: no cover - compiled
    """The time ``tau`` (units of tau_c(0)) at which the table's ``ln(T/T0)`` equals
    ``target <= 0`` for ``delta``, and the slope ``d ln(T/T0) / d tau`` there, per point.

    ``ln u`` falls monotonically with ``tau``: a bracketed Newton iteration in
    ``x = ln(1 + tau)`` (bisection where a Newton step leaves the bracket) converges to a
    relative ``1e-12`` in ``x``.  ``status[m] = 1`` where the table does not cover the point
    (``delta`` outside its grid, or ``target`` below ``ln u`` at the table's last time): the
    caller decides.
    """
    nx = R.shape[1]
    x0, hx, inv_hb, tau0_coef = grid[0], grid[1], grid[2], grid[3]
    x_hi_tab = min(x0 + hx * (nx - 1), np.log1p(tab_limits[2]))
    for m in range(target.shape[0]):
        d = delta[m]
        g = target[m]
        tau[m] = np.nan
        slope[m] = np.nan
        if not (d >= tab_limits[0] and d <= tab_limits[1] and g <= 0.0):
            status[m] = 1
            continue
        status[m] = 0
        j, q, hy = _locate(np.log(d), Y, J, inv_hb)
        k = d / tau0_coef

        if g == 0.0:  # the impact itself: a one-sided slope
            tau[m] = 0.0
            slope[m] = (_log_u_at(1e-7, R, j, q, hy, x0, hx, k)
                        - _log_u_at(0.0, R, j, q, hy, x0, hx, k)) / 1e-7
            continue
        lo = 0.0
        hi = x_hi_tab
        if _log_u_at(hi, R, j, q, hy, x0, hx, k) > g:
            status[m] = 1  # cooler than the table's last time
            continue
        # start from the power law u = (1 + k tau)^(-5/3) of the late cooling
        x = np.log1p(np.expm1(-0.6 * g) / k)
        if not (x > lo and x < hi):
            x = 0.5 * (lo + hi)
        for _ in range(200):
            fx = _log_u_at(x, R, j, q, hy, x0, hx, k) - g
            if fx > 0.0:
                lo = x
            else:
                hi = x
            h = 1e-7 * (1.0 + x)
            dfx = _dlog_u_dx(x, h, R, j, q, hy, x0, hx, k)
            step = fx / dfx if dfx < 0.0 else np.nan
            xn = x - step
            if not (xn > lo and xn < hi):
                xn = 0.5 * (lo + hi)
            if abs(xn - x) <= 1e-12 * x or hi - lo <= 1e-15 * (1.0 + x):
                x = xn
                break
            x = xn
        t = np.expm1(x)
        h = 1e-7 * (1.0 + x)
        dfdx = _dlog_u_dx(x, h, R, j, q, hy, x0, hx, k)
        tau[m] = t
        slope[m] = dfdx / (1.0 + t)  # d ln u / d tau = (d ln u / dx) / (1 + tau)


class FusedTable:
    """The arrays :func:`_kernel` needs, taken once from a :class:`LogPosterior`.

    Built by :func:`fused_table`; not pickled (a :class:`LogPosterior` rebuilds it).

    Attributes
    ----------
    base : str
        Base model of the table.
    prior_in_kernel : bool
        The prior is flat in the sampling variables (and/or uniform in the physical impact
        time) and is applied in the kernel; otherwise numpy evaluates it first.
    """

    def __init__(self, base: str, prior_in_kernel: bool, args: tuple) -> None:
        self.base = base
        self.prior_in_kernel = prior_in_kernel
        self._args = args  # _kernel's arguments after theta, prior flag and lp_in

    def log_u(self, tau: np.ndarray, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(ln(T/T0), outside)`` of the table at ``tau`` (tau_c(0)) and ``delta`` (arrays of
        one shape); ``outside`` marks points the table does not cover (their value NaN)."""
        tau = np.ascontiguousarray(tau, dtype=float)
        delta = np.ascontiguousarray(delta, dtype=float)
        out = np.empty(tau.shape[0])
        status = np.zeros(tau.shape[0], dtype=np.int8)
        a = self._args
        _log_u_kernel(tau, delta, a[13], a[14], a[15], a[17], a[18], out, status)
        return out, status.astype(bool)

    def invert_log_u(self, target: np.ndarray, delta: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(tau, slope, outside)``: the time (tau_c(0)) at which ``ln(T/T0)`` of the table
        equals ``target`` (<= 0) for ``delta``, the slope ``d ln(T/T0) / d tau`` there, and the
        points the table does not cover (their values NaN)."""
        target = np.ascontiguousarray(target, dtype=float)
        delta = np.ascontiguousarray(delta, dtype=float)
        tau = np.empty(target.shape[0])
        slope = np.empty(target.shape[0])
        status = np.zeros(target.shape[0], dtype=np.int8)
        a = self._args
        _invert_log_u_kernel(target, delta, a[13], a[14], a[15], a[17], a[18], tau, slope,
                             status)
        return tau, slope, status.astype(bool)

    def log_prob(self, logpost: Any, theta: np.ndarray) -> np.ndarray:
        """``logpost.log_prob(theta)`` for ``theta`` of shape ``(W, d)``."""
        theta = np.ascontiguousarray(theta, dtype=float)
        nw = theta.shape[0]
        lp_in = _EMPTY if self.prior_in_kernel else logpost.space.log_prior(theta)
        out = np.empty(nw)
        status = np.zeros(nw, dtype=np.int8)
        _kernel(theta, not self.prior_in_kernel, lp_in, *self._args, out, status)
        fallback = np.flatnonzero(status)
        if fallback.size:
            out[fallback] = logpost.log_prob_numpy(theta[fallback])
        return out


_EMPTY = np.empty(0)


def _model_error_args(me: Any) -> tuple[bool, np.ndarray, np.ndarray, np.ndarray]:
    """The kernel's ``(me_on, me_par, me_grid, me_tab)`` of a data set's model error."""
    if me is None:
        return False, np.zeros(1), np.zeros(1), np.zeros((3, 1))
    par, grid, tab = me.arrays()
    return True, par, grid, tab


def fused_table(logpost: Any) -> FusedTable | None:
    """The compiled log posterior of ``logpost``, or ``None`` where only numpy applies.

    The kernel applies to the ``"table"`` model (no option but ``base``), with temperature
    data only when ``initial_temperature`` is sampled.
    """
    if logpost.model != "table" or set(logpost.model_options) - {"base", "law"}:
        return None
    if logpost.model_options.get("base", "sonine2") not in BASES:
        return None  # the numpy path refuses it with a clear error
    space = logpost.space
    names = space.names
    g = logpost.data.gauss_terms
    has_t0 = "initial_temperature" in names
    t0_coef = space.law.t0_coefficient if space.law is not None else math.nan
    if (g.it.size or g.ib.size) and not (has_t0 or math.isfinite(t0_coef)):
        return None
    if tuple(n in names for n in ("impact_time", "delta", "tau_c0")) != (True,) * 3:
        return None
    if any(space.log_scale[space.index(n)] != (n != "impact_time") for n in names):
        return None  # the kernel knows the documented sampling variables only
    cols = np.array([space.index("impact_time"), space.index("delta"), space.index("tau_c0"),
                     space.index("initial_temperature") if has_t0 else -1], dtype=np.int64)
    flat, lows, highs, const, rest = space._flat_columns
    box = np.array([0.0, -np.inf, np.inf, 0.0])
    rest = list(rest)
    i_t = space.index("impact_time")
    prior_t = space.priors[i_t]
    log_age = space.age_from is not None
    if (space.origin or log_age) and rest == [i_t] and isinstance(prior_t, Uniform):
        box = np.array([1.0, prior_t.low, prior_t.high,
                        -math.log(prior_t.high - prior_t.low)])
        rest = []
    lo, hi = logpost.impact_range
    dlo, dhi = logpost.delta_range
    d = logpost.data
    ma = np.zeros(d.time.size, dtype=np.bool_)
    mu = np.zeros(d.time.size, dtype=np.bool_)
    ma[g.ia] = True
    ma[g.ib] = True
    mu[g.it] = True
    mu[g.ib] = True
    base = str(logpost.model_options.get("base", "sonine2"))
    table = load(base, logpost.model_options.get("law"))
    grid = np.array([table.x0, table.hx, table.inv_hb, _TAU0_COEF, t0_coef])
    tab_limits = np.array([table.info.delta_range[0], table.info.delta_range[1], T_MAX_TABLE])
    args = (cols, bool(space.origin), log_age,
            float(space.age_from) if log_age else 0.0, np.asarray(flat, dtype=np.int64),
            np.asarray(lows, dtype=float), np.asarray(highs, dtype=float), float(const), box,
            np.array([lo, hi, dlo, dhi, logpost.t_max], dtype=float),
            np.ascontiguousarray(d.time, dtype=float), ma, mu, grid, table.y, table.jmap,
            table.w, table.r, tab_limits, g.ia, g.a2, g.inv_a2_err, g.it, g.t, g.inv_t_err,
            g.ib, g.a2_b, g.t_b, g.inv_cov, float(g.const), *_model_error_args(d.model_error))
    return FusedTable(base, not rest and not space.joint_prior, args)


__all__ = ["FusedTable", "fused_table"]
