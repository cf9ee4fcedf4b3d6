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
