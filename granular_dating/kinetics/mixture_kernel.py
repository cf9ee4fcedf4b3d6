"""Compiled right-hand side of the mixture's moment equations (:mod:`.mixture`).

One call evaluates, for every ordered pair of classes, the speed integrals
``I_jk(delta'_ij)`` from the piecewise Chebyshev table, the pair moments ``M_0 ... M_6`` from
the sparse exact reduction of :mod:`granular_dating.physics.mixture_moments`, and the rates
of ``ln u_i``, ``a2_i``, ``a3_i`` and the collision counts.  Plain floats only; compiled by
numba on first use (cached).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _integrals(dp: float, cheb: np.ndarray, edges: np.ndarray, divide: bool, dp_max: float,
               constant: np.ndarray, elastic: np.ndarray, out: np.ndarray) -> None:
    """Fill ``out`` with the inelastic integrals (table columns) then the elastic ones."""
    n_in = cheb.shape[2]
    if constant.size:
        for c in range(n_in):
            out[c] = constant[c]
    else:
        d = min(max(dp, 0.0), dp_max)
        r = math.sqrt(d)
        n_piece = cheb.shape[0]
        i = 0
        while i < n_piece - 1 and r >= edges[i + 1]:
            i += 1
        a = edges[i]
        b = edges[i + 1]
        z = min(1.0, max(-1.0, (2.0 * r - a - b) / (b - a)))
        for c in range(n_in):
            out[c] = 0.0
        t_prev = 1.0
        t_cur = z
        for k in range(cheb.shape[1]):
            if k == 0:
                tk = 1.0
            elif k == 1:
                tk = z
            else:
                tk = 2.0 * z * t_cur - t_prev
                t_prev = t_cur
                t_cur = tk
            for c in range(n_in):
                out[c] += cheb[i, k, c] * tk
        if divide:
            for c in range(n_in):
                out[c] *= d
    for c in range(elastic.size):
        out[n_in + c] = elastic[c]


@njit(cache=True)
def rates(u: np.ndarray, a2: np.ndarray, a3: np.ndarray, level: int, masses: np.ndarray,
          rate: np.ndarray, dscale: np.ndarray,
          cheb: np.ndarray, edges: np.ndarray, divide: bool, dp_max: float,
          constant: np.ndarray, elastic: np.ndarray,
          m_order: np.ndarray, m_exp: np.ndarray, m_ptr: np.ndarray, m_col: np.ndarray,
          m_coef: np.ndarray, moments: np.ndarray) -> np.ndarray:
    """``(d ln u_i/dt, d a2_i/dt, d a3_i/dt, dN_i/dt)`` stacked (4K), units ``1/tau_c(0)``.

    ``level`` 0: Maxwellian classes; 1: ``a2``; 2: ``a2`` and ``a3`` (the caller passes only
    the monomials of its level; ``level`` selects the equations).  ``m_*`` describe the
    monomials ``a2_i^na a2_j^nb a3_i^ma a3_j^mb p^ip q^iq`` (exponents ``m_exp`` in that
    order, order index ``m_order`` 0..3 for ``P = 0, 2, 4, 6``) with their sparse rows
    ``m_ptr``/``m_col`` over the integral columns and the values ``m_coef[i K + j]`` of the
    pair (the powers of ``mu_ij`` summed in).  ``moments`` (4, K, K) receives
    ``M_0, M_2, M_4, M_6``.
    """
    K = u.size
    n_cols = cheb.shape[2] + elastic.size
    ints = np.empty(n_cols)
    s = u / masses
    out = np.zeros(4 * K)
    acc = np.zeros(4)
    n_pow = m_exp[:, 4:].max() + 1
    ppow = np.ones(n_pow)
    qpow = np.ones(n_pow)
    for i in range(K):
        for j in range(K):
            S = s[i] + s[j]
            theta = s[i] / S
            p = math.sqrt(theta)
            q = math.sqrt(s[j] / S)
            _integrals(dscale[i, j] * S**0.1, cheb, edges, divide, dp_max, constant, elastic,
                       ints)
            for e in range(1, n_pow):
                ppow[e] = ppow[e - 1] * p
                qpow[e] = qpow[e - 1] * q
            pair = i * K + j
            acc[:] = 0.0
            for m in range(m_order.size):
                val = 0.0
                for e in range(m_ptr[m], m_ptr[m + 1]):
                    val += m_coef[pair, e] * ints[m_col[e]]
                val *= ppow[m_exp[m, 4]] * qpow[m_exp[m, 5]]
                # each class's Sonine coefficients enter linearly (exponents 0 or 1)
                if m_exp[m, 0]:
                    val *= a2[i]
                if m_exp[m, 1]:
                    val *= a2[j]
                if m_exp[m, 2]:
                    val *= a3[i]
                if m_exp[m, 3]:
                    val *= a3[j]
                acc[m_order[m]] += val
            for o in range(4):
                moments[o, i, j] = acc[o]
            nu = rate[i, j] * math.sqrt(S)
            out[i] += nu * acc[1] / (3.0 * theta)
            out[K + i] += nu * acc[2] / (15.0 * theta * theta)
            out[2 * K + i] += nu * acc[3] / (105.0 * theta * theta * theta)
            out[3 * K + i] += nu * acc[0]
    for i in range(K):
        dlnu = out[i]
        da2 = out[K + i] - 2.0 * (1.0 + a2[i]) * dlnu
        out[K + i] = da2
        # <v^6> = 105 s^3 (1 + 3 a2 - a3)
        out[2 * K + i] = 3.0 * da2 - out[2 * K + i] + 3.0 * (1.0 + 3.0 * a2[i] - a3[i]) * dlnu
    return out


# ----------------------------------------------------------------------------- integrator
#: Parameters of the 4-stage, order-4 L-stable Rosenbrock method with an embedded order-3
#: error estimate (Shampine's parameters of the Kaps-Rentrop scheme, ACM TOMS 8, 93 (1982)).
_GAM = 0.5
_A21, _A31, _A32 = 2.0, 48.0 / 25.0, 6.0 / 25.0
_C21, _C31, _C32 = -8.0, 372.0 / 25.0, 12.0 / 5.0
_C41, _C42, _C43 = -112.0 / 125.0, -54.0 / 125.0, -2.0 / 5.0
_B1, _B2, _B3, _B4 = 19.0 / 9.0, 0.5, 25.0 / 108.0, 125.0 / 108.0
_E1, _E2, _E3, _E4 = 17.0 / 54.0, 7.0 / 36.0, 0.0, 125.0 / 108.0
_C1X, _C2X, _C3X, _C4X = 0.5, -1.5, 121.0 / 50.0, 29.0 / 250.0
_A2X, _A3X = 1.0, 0.6

#: Status codes of :func:`rosenbrock` (the last two are returned by the right-hand side).
OK, TOO_MANY_STEPS, STEP_UNDERFLOW, MISSING_PIECE, OUT_OF_DOMAIN = 0, 1, 2, 3, 4


@njit(cache=True)
def _lu(a: np.ndarray, piv: np.ndarray) -> None:
    """In-place LU decomposition with partial pivoting of the square ``a``."""
    n = a.shape[0]
    for k in range(n):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                p = i
        piv[k] = p
        if p != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
        d = a[k, k]
        if d == 0.0:
            d = 1e-300
            a[k, k] = d
        for i in range(k + 1, n):
            f = a[i, k] / d
            a[i, k] = f
            for j in range(k + 1, n):
                a[i, j] -= f * a[k, j]


@njit(cache=True)
def _lu_solve(a: np.ndarray, piv: np.ndarray, b: np.ndarray) -> None:
    """Solve ``a x = b`` in place with the factors of :func:`_lu`."""
    n = a.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= a[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= a[i, j] * b[j]
        b[i] = s / a[i, i]


@njit(cache=True)
def rosenbrock(args, y0: np.ndarray, tau_out: np.ndarray, n_jac: int, rtol: float,
               atol: np.ndarray, h0: float, h_max: float, max_steps: int, out: np.ndarray,
               counts: np.ndarray) -> int:
    """Integrate ``dy/dtau = f(tau, y)`` from ``tau = 0`` through the sorted ``tau_out``.

    ``f`` is :func:`rhs_tables` (called by name: numba cannot cache a function that takes
    another one as an argument): ``f(tau, y, args, dydt, col) -> int`` fills ``dydt`` and
    returns 0, or a status (:data:`MISSING_PIECE`, :data:`OUT_OF_DOMAIN`) that stops the
    integration.  ``col = -1`` is a new state; ``col = c >= 0`` says that ``y`` differs from
    the last ``col = -1`` state only in component ``c`` (the Jacobian's differences: ``f``
    reuses the pairs that do not involve it).  The explicit time dependence is
    ``dydt ~ exp(tau)`` (``d f/d tau = f``: an autonomous ODE in ``t`` written in
    ``tau = ln(1 + t)``).  Jacobian by forward differences over the first ``n_jac``
    components (the others do not enter ``f``).  Step control on
    ``max_i |err_i|/(atol_i + rtol |y_i|)``.  Outputs between steps by cubic Hermite
    interpolation where the step is not stiff (``h |J| <= 2``); otherwise, and for the last
    output, the step lands on the output.  Fills ``out`` (n_out, n) and ``counts = (steps,
    rejected, evaluations)``; returns a status code.
    """
    n = y0.size
    y = y0.copy()
    ysav = np.empty(n)
    dysav = np.empty(n)
    dyold = np.empty(n)
    dydx = np.empty(n)
    ftmp = np.empty(n)
    yp = np.empty(n)
    g1 = np.empty(n)
    g2 = np.empty(n)
    g3 = np.empty(n)
    g4 = np.empty(n)
    jac = np.zeros((n, n))
    a = np.empty((n, n))
    piv = np.empty(n, dtype=np.int64)
    n_out = tau_out.size
    tau = 0.0
    h = h0
    k_out = 0
    counts[0] = 0
    counts[1] = 0
    counts[2] = 0
    while k_out < n_out and tau_out[k_out] <= 0.0:
        out[k_out, :] = y
        k_out += 1
    if k_out == n_out:
        return OK
    status = rhs_tables(tau, y, args, dysav, -1)
    if status:
        return status
    nfev = 1
    steps = 0
    rejected = 0
    while k_out < n_out:
        if steps >= max_steps:
            status = TOO_MANY_STEPS
            break
        h = min(h, h_max)
        # Jacobian by forward differences
        for c in range(n_jac):
            for i in range(n):
                yp[i] = y[i]
            dc = 1e-7 * max(1.0, abs(y[c]))
            yp[c] += dc
            status = rhs_tables(tau, yp, args, ftmp, c)
            if status:
                break
            nfev += 1
            for i in range(n):
                jac[i, c] = (ftmp[i] - dysav[i]) / dc
        if status:
            break
        jnorm = 0.0
        for i in range(n):
            row = 0.0
            for c in range(n_jac):
                row += abs(jac[i, c])
            jnorm = max(jnorm, row)
        # land on the next output when the step is stiff (h |J| > 2: the Hermite
        # interpolant's end derivatives carry the step's error times |J|) or it is the last
        target = tau_out[k_out]
        land = False
        h_natural = h
        if tau + h >= target * (1.0 - 1e-14) and (h * jnorm > 2.0 or k_out == n_out - 1):
            h = target - tau
            land = True
        for i in range(n):
            ysav[i] = y[i]
        errmax = 0.0
        while True:
            for i in range(n):
                for j in range(n):
                    a[i, j] = -jac[i, j]
                a[i, i] += 1.0 / (_GAM * h)
            _lu(a, piv)
            # d f/d tau = f for these equations
            for i in range(n):
                g1[i] = dysav[i] + h * _C1X * dysav[i]
            _lu_solve(a, piv, g1)
            for i in range(n):
                y[i] = ysav[i] + _A21 * g1[i]
            bad = rhs_tables(tau + _A2X * h, y, args, dydx, -1)
            nfev += 1
            if not bad:
                for i in range(n):
                    g2[i] = dydx[i] + h * _C2X * dysav[i] + _C21 * g1[i] / h
                _lu_solve(a, piv, g2)
                for i in range(n):
                    y[i] = ysav[i] + _A31 * g1[i] + _A32 * g2[i]
                bad = rhs_tables(tau + _A3X * h, y, args, dydx, -1)
                nfev += 1
            if bad == MISSING_PIECE:
                status = bad
                break
            errmax = 0.0
            if not bad:
                for i in range(n):
                    g3[i] = dydx[i] + h * _C3X * dysav[i] + (_C31 * g1[i] + _C32 * g2[i]) / h
                _lu_solve(a, piv, g3)
                for i in range(n):
                    g4[i] = (dydx[i] + h * _C4X * dysav[i]
                             + (_C41 * g1[i] + _C42 * g2[i] + _C43 * g3[i]) / h)
                _lu_solve(a, piv, g4)
                for i in range(n):
                    y[i] = ysav[i] + _B1 * g1[i] + _B2 * g2[i] + _B3 * g3[i] + _B4 * g4[i]
                    err = _E1 * g1[i] + _E2 * g2[i] + _E3 * g3[i] + _E4 * g4[i]
                    sc = abs(err) / (atol[i] + rtol * max(abs(y[i]), abs(ysav[i])))
                    if not sc <= errmax:  # also catches NaN
                        errmax = sc
            else:
                errmax = math.inf
            if errmax <= 1.0:
                # the state at the end of the step must be evaluable too
                for i in range(n):
                    dyold[i] = dysav[i]
                bad = rhs_tables(tau + h, y, args, dysav, -1)
                nfev += 1
                if bad == MISSING_PIECE:
                    status = bad
                    break
                if not bad:
                    break
                for i in range(n):
                    dysav[i] = dyold[i]
                errmax = math.inf
            rejected += 1
            land = False
            h_new = 0.9 * h * errmax ** (-1.0 / 3.0) if math.isfinite(errmax) else 0.25 * h
            h = max(h_new, 0.25 * h)
            if h < 1e-10:
                status = STEP_UNDERFLOW
                break
        if status:
            break
        steps += 1
        t_new = target if land else tau + h
        # outputs inside (tau, t_new]: cubic Hermite on (ysav, dyold) - (y, dysav)
        hh = t_new - tau
        while k_out < n_out and tau_out[k_out] <= t_new:
            th = (tau_out[k_out] - tau) / hh
            if land or th >= 1.0:
                for i in range(n):
                    out[k_out, i] = y[i]
            else:
                h00 = (1.0 + 2.0 * th) * (1.0 - th) ** 2
                h10 = th * (1.0 - th) ** 2
                h01 = th * th * (3.0 - 2.0 * th)
                h11 = th * th * (th - 1.0)
                for i in range(n):
                    out[k_out, i] = (h00 * ysav[i] + h10 * hh * dyold[i] + h01 * y[i]
                                     + h11 * hh * dysav[i])
            k_out += 1
        tau = t_new
        h = 0.9 * h * errmax ** -0.25 if errmax > 0.1296 else 1.5 * h
        if land:
            h = max(h, h_natural)
    counts[0] = steps
    counts[1] = rejected
    counts[2] = nfev
    return status


@njit(cache=True, fastmath=True)
def _pair_tables(i: int, j: int, K: int, y: np.ndarray, masses: np.ndarray,
                 dscale: np.ndarray, dp_max: float, divide: bool, coef: np.ndarray,
                 index: np.ndarray,
                 xmax: float, wx: float, wr: float, g: np.ndarray, need: np.ndarray,
                 tx: np.ndarray, tr: np.ndarray, h: np.ndarray, first: int) -> int:
    """Fill ``g`` (4, 9) with the tabulated ``G[P, c]`` of the ordered pair ``(i, j)``, from
    the order index ``first`` on (1: skip ``M_0``, which only counts the collisions)."""
    pair = i * K + j
    fx = (y[i] - y[j] + xmax) / wx
    if not (fx >= 0.0 and fx < index.shape[1]):
        return OUT_OF_DOMAIN
    ix = int(fx)
    S = math.exp(y[i]) / masses[i] + math.exp(y[j]) / masses[j]
    dp = min(max(dscale[i, j] * S**0.1, 0.0), dp_max)
    fr = math.sqrt(dp) / wr
    ir = min(int(fr), index.shape[2] - 1)
    slot = index[pair, ix, ir]
    if slot < 0:
        need[0] = pair
        need[1] = ix
        need[2] = ir
        return MISSING_PIECE
    zx = 2.0 * (fx - ix) - 1.0
    zr = min(1.0, 2.0 * (fr - ir) - 1.0)
    nx = tx.size
    nr = tr.size
    tx[0] = 1.0
    tr[0] = 1.0
    if nx > 1:
        tx[1] = zx
    if nr > 1:
        tr[1] = zr
    for k in range(2, nx):
        tx[k] = 2.0 * zx * tx[k - 1] - tx[k - 2]
    for k in range(2, nr):
        tr[k] = 2.0 * zr * tr[k - 1] - tr[k - 2]
    scale = dp if divide else 1.0
    # coef[slot, kb, row] (kb < nr): the inelastic part, row = (9 P + c) nx + ka (contiguous
    # for each kb); coef[slot, nr, row]: the elastic part (no r dependence)
    n_row = 36 * nx
    row0 = 9 * nx * first
    for row in range(row0, n_row):
        h[row] = 0.0
    for kb in range(nr):
        w = tr[kb]
        for row in range(row0, n_row):
            h[row] += coef[slot, kb, row] * w
    for oc in range(9 * first, 36):
        base = oc * nx
        acc = 0.0
        el = 0.0
        for ka in range(nx):
            acc += h[base + ka] * tx[ka]
            el += coef[slot, nr, base + ka] * tx[ka]
        g[oc // 9, oc % 9] = el + scale * acc
    return 0


@njit(cache=True)
def rhs_tables(tau: float, y: np.ndarray, args, dydt: np.ndarray, col: int) -> int:
    """``d y/d ln(1+t)`` of the state ``(ln u, a2, a3, N)`` of ``"closure3"`` from the pair
    tables of :class:`granular_dating.kinetics.mixture.PairTables`.

    ``args = (K, masses, rate, dscale, dp_max, divide, coef, index, geometry, g_base, g_work,
    need, tx, tr, h, m, first)`` with ``geometry = (xmax, wx, wr)``; ``g_base``/``g_work``
    (K*K, 4, 9) hold the pairs' ``G[P, c]`` of the last new state and of the current
    difference (``col``); ``need`` receives ``(pair, ix, ir)`` of a missing piece; ``tx``,
    ``tr``, ``h``, ``m`` are scratch; ``first = 1`` skips ``M_0`` (the collision counts stay
    0), ``first = 0`` counts them.
    """
    (K, masses, rate, dscale, dp_max, divide, coef, index, geometry, g_base, g_work, need,
     tx, tr, h, m, first) = args
    xmax, wx, wr = geometry
    for i in range(K):
        for j in range(K):
            if col < 0:
                status = _pair_tables(i, j, K, y, masses, dscale, dp_max, divide, coef, index,
                                      xmax, wx, wr, g_base[i * K + j], need, tx, tr, h,
                                      first)
                if status:
                    return status
            elif col < K and (i == col or j == col):
                status = _pair_tables(i, j, K, y, masses, dscale, dp_max, divide, coef, index,
                                      xmax, wx, wr, g_work[i * K + j], need, tx, tr, h,
                                      first)
                if status:
                    return status
    for i in range(4 * K):
        dydt[i] = 0.0
    for i in range(K):
        si = math.exp(y[i]) / masses[i]
        ai = y[K + i]
        bi = y[2 * K + i]
        for j in range(K):
            sj = math.exp(y[j]) / masses[j]
            aj = y[K + j]
            bj = y[2 * K + j]
            pair = i * K + j
            g = g_work[pair] if (0 <= col < K and (i == col or j == col)) else g_base[pair]
            S = si + sj
            theta = si / S
            for o in range(4):
                m[o] = (g[o, 0] + aj * g[o, 1] + bj * g[o, 2]
                        + ai * (g[o, 3] + aj * g[o, 4] + bj * g[o, 5])
                        + bi * (g[o, 6] + aj * g[o, 7] + bj * g[o, 8]))
            nu = rate[i, j] * math.sqrt(S)
            dydt[i] += nu * m[1] / (3.0 * theta)
            dydt[K + i] += nu * m[2] / (15.0 * theta * theta)
            dydt[2 * K + i] += nu * m[3] / (105.0 * theta * theta * theta)
            dydt[3 * K + i] += nu * m[0]
    e = math.exp(tau)
    for i in range(K):
        a2 = y[K + i]
        a3 = y[2 * K + i]
        dlnu = dydt[i]
        da2 = dydt[K + i] - 2.0 * (1.0 + a2) * dlnu
        # <v^6> = 105 s^3 (1 + 3 a2 - a3)
        da3 = 3.0 * da2 - dydt[2 * K + i] + 3.0 * (1.0 + 3.0 * a2 - a3) * dlnu
        dydt[i] = dlnu * e
        dydt[K + i] = da2 * e
        dydt[2 * K + i] = da3 * e
        dydt[3 * K + i] *= e
    return 0


#: Input checks of :func:`forward` (negative status codes).
BAD_T, BAD_RADII, BAD_FRACTIONS, BAD_DELTA = -1, -2, -3, -4


@njit(cache=True)
def forward(t: np.ndarray, delta: float, radii: np.ndarray, fractions: np.ndarray,
            alpha_ratio: np.ndarray, constant_law: bool, dp_max: float, divide: bool,
            coef: np.ndarray, index: np.ndarray, xmax: float, wx: float, wr: float,
            rtol: float, atol_a: float, h0: float, h_max: float, max_steps: int,
            t_max: float, nx: int, nr: int, collisions: bool):
    """``"closure3"`` of a mixture at the sorted times ``t`` (units of ``tau_c(0)``), from
    the pair tables: the whole of :func:`granular_dating.kinetics.mixture.mixture_forward`
    after its cached set-up.

    ``collisions``: also integrate the collision counts (else they are returned as 0).
    Returns ``(status, u (K, n), a2 (K, n), collisions (n,), counts (3,), need (3,))``;
    ``status`` is 0, a status of :func:`rosenbrock`, or a negative input code
    (:data:`BAD_T`, :data:`BAD_RADII`, :data:`BAD_FRACTIONS`, :data:`BAD_DELTA`).
    """
    K = radii.size
    n = t.size
    u = np.empty((K, n))
    a2 = np.empty((K, n))
    coll = np.zeros(n)
    counts = np.zeros(3, dtype=np.int64)
    need = np.zeros(3, dtype=np.int64)
    for k in range(n):
        if not (t[k] >= 0.0 and t[k] <= t_max) or (k and t[k] < t[k - 1]):
            return BAD_T, u, a2, coll, counts, need
    total = 0.0
    for k in range(K):
        if not (radii[k] > 0.0 and radii[k] < math.inf):
            return BAD_RADII, u, a2, coll, counts, need
        if not (fractions[k] >= 0.0 and fractions[k] < math.inf):
            return BAD_FRACTIONS, u, a2, coll, counts, need
        total += fractions[k]
    if not abs(total - 1.0) <= 1e-6:
        return BAD_FRACTIONS, u, a2, coll, counts, need
    r = radii / radii[0]
    x = fractions / total
    m = r**3
    z = 0.0
    for i in range(K):
        for j in range(K):
            z += x[i] * x[j] * (r[i] + r[j]) ** 2 * math.sqrt(1.0 / m[i] + 1.0 / m[j])
    rate = np.empty((K, K))
    dscale = np.zeros((K, K))
    for i in range(K):
        for j in range(K):
            rate[i, j] = x[j] * (r[i] + r[j]) ** 2 / z
            if not constant_law:
                dscale[i, j] = delta * alpha_ratio[i, j]
                if dscale[i, j] * (1.0 / m[i] + 1.0 / m[j]) ** 0.1 > dp_max:
                    return BAD_DELTA, u, a2, coll, counts, need
    args = (K, m, rate, dscale, dp_max, divide, coef, index, (xmax, wx, wr),
            np.zeros((K * K, 4, 9)), np.zeros((K * K, 4, 9)), need, np.empty(nx),
            np.empty(nr), np.empty(36 * nx), np.empty(4), 0 if collisions else 1)
    tau = np.empty(n)
    for k in range(n):
        tau[k] = math.log1p(t[k])
    y0 = np.zeros(4 * K)
    atol = np.full(4 * K, rtol)
    for i in range(K, 3 * K):
        atol[i] = atol_a
    out = np.empty((n, 4 * K))
    status = rosenbrock(args, y0, tau, 3 * K, rtol, atol, h0, h_max, max_steps,
                        out, counts)
    if status:
        return status, u, a2, coll, counts, need
    for k in range(n):
        for i in range(K):
            u[i, k] = math.exp(out[k, i])
            a2[i, k] = out[k, K + i]
            coll[k] += x[i] * out[k, 3 * K + i]
    return OK, u, a2, coll, counts, need
