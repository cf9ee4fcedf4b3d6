"""Compiled right-hand side of the mixture's moment equations (:mod:`.mixture`).

One call evaluates, for every ordered pair of classes, the speed integrals ``I_jk(delta'_ij)``
from the piecewise Chebyshev table, the pair moments ``M_0, M_2, M_4`` from the sparse exact
reduction of :mod:`granular_dating.physics.mixture_moments`, and the rates of ``ln u_i``,
``a2_i`` and the collision counts.  Plain floats only; compiled by numba on first use (cached).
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
def rates(u: np.ndarray, a2: np.ndarray, sonine: bool, masses: np.ndarray,
          rate: np.ndarray, dscale: np.ndarray, mu: np.ndarray,
          cheb: np.ndarray, edges: np.ndarray, divide: bool, dp_max: float,
          constant: np.ndarray, elastic: np.ndarray,
          m_order: np.ndarray, m_exp: np.ndarray, m_ptr: np.ndarray, m_col: np.ndarray,
          m_coef: np.ndarray, moments: np.ndarray) -> np.ndarray:
    """``(d ln u_i/dt, d a2_i/dt, dN_i/dt)`` stacked (3K), in units of ``1/tau_c(0)``.

    ``m_*`` describe the monomials ``a_i^na a_j^nb p^ip q^iq mu^im`` (exponents ``m_exp``,
    order index ``m_order`` in 0, 1, 2 for ``P = 0, 2, 4``) with their sparse rows
    ``m_ptr``/``m_col``/``m_coef`` over the integral columns.  ``moments`` (3, K, K) receives
    ``M_0, M_2, M_4``.
    """
    K = u.size
    n_cols = cheb.shape[2] + elastic.size
    ints = np.empty(n_cols)
    s = u / masses
    out = np.zeros(3 * K)
    for i in range(K):
        for j in range(K):
            S = s[i] + s[j]
            theta = s[i] / S
            p = math.sqrt(theta)
            q = math.sqrt(s[j] / S)
            _integrals(dscale[i, j] * S**0.1, cheb, edges, divide, dp_max, constant, elastic,
                       ints)
            acc0 = 0.0
            acc2 = 0.0
            acc4 = 0.0
            for m in range(m_order.size):
                na = m_exp[m, 0]
                nb = m_exp[m, 1]
                if not sonine and (na or nb):
                    continue
                val = 0.0
                for e in range(m_ptr[m], m_ptr[m + 1]):
                    val += m_coef[e] * ints[m_col[e]]
                val *= p ** m_exp[m, 2] * q ** m_exp[m, 3] * mu[i, j] ** m_exp[m, 4]
                if na:
                    val *= a2[i]
                if nb:
                    val *= a2[j]
                o = m_order[m]
                if o == 0:
                    acc0 += val
                elif o == 1:
                    acc2 += val
                else:
                    acc4 += val
            moments[0, i, j] = acc0
            moments[1, i, j] = acc2
            moments[2, i, j] = acc4
            nu = rate[i, j] * math.sqrt(S)
            out[i] += nu * acc2 / (3.0 * theta)
            out[K + i] += nu * acc4 / (15.0 * theta * theta)
            out[2 * K + i] += nu * acc0
    for i in range(K):
        out[K + i] -= 2.0 * (1.0 + a2[i]) * out[i]
    return out
