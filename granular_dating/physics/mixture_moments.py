"""Collision moments of a pair of size classes, for any restitution law ``eps(v)``.

Classes ``i`` and ``j`` of a mixture (masses ``m_i``, ``m_j``) have velocity variances
``s_i = T_i/m_i``, ``s_j = T_j/m_j`` per component and distributions
``f_k = Maxwellian_k (1 + a2_k S2(c_k^2) + a3_k S3(c_k^2))``, ``c_k^2 = v_k^2/(2 s_k)``.
Per grain of class ``i``, collisions with class ``j`` change ``<psi(v_i)>`` at the rate
``nu_ij M_P``, ``nu_ij = n_j sigma_ij^2 sqrt(8 pi S)``, ``S = s_i + s_j`` (the Maxwellian
collision frequency), with

    M_0 = collision-rate factor (1 for Maxwellians),
    M_P = <Delta |v_i|^P> / S^(P/2)   (P = 2, 4, 6).

With the centre-of-mass and relative velocities whitened (``docs/mixtures.md``) the Gaussian
integrals are exact and

    M_P = sum c a2_i^na a2_j^nb a3_i^ma a3_j^mb p^ip q^iq mu^im
              Int_0^inf s^k exp(-s^2/2) w(delta' s^(1/5))^j ds,

``p = sqrt(s_i/S)``, ``q = sqrt(s_j/S)``, ``mu = m_j/(m_i + m_j)``, ``w = 1 - eps`` and
``delta' s^(1/5)`` the restitution argument ``x`` at the normal relative speed
``sqrt(S) s``.  The rational ``c`` (``granular_dating/data/mixture_moments_coefficients.npz``,
from ``scripts/derive_mixture_moments.py``) make ``M_P`` exact in the Sonine coefficients
(those of each class enter linearly, the pair's bilinearly) and in ``eps``: nothing is
expanded in ``delta'``.  For one class (``p = q``, ``mu = 1/2``)
``M_P = -mu_P/(2 sqrt(2 pi))`` with the ``mu_P`` of :mod:`granular_dating.physics.moments`
(tests/test_mixture.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any

import numpy as np

from ..base.validation import InputError
from .moments import (
    Restitution,
    gaussian_moment,
    law_limits,
    resolve_restitution,
    split_nodes,
)

#: Orders ``P`` of the pair moments: 0 (collision rate), 2 (energy), 4, 6 (higher moments).
ORDERS: tuple[int, ...] = (0, 2, 4, 6)

#: Exponent columns of a monomial: ``a2_i^na a2_j^nb a3_i^ma a3_j^mb p^ip q^iq mu^im``.
EXPONENTS: tuple[str, ...] = ("na", "nb", "ma", "mb", "ip", "iq", "imu")


@dataclass(frozen=True)
class PairTerms:
    """The exact reduction of one order ``P``.

    Attributes
    ----------
    monomials : ndarray, shape (n_mono, 7)
        Exponents (:data:`EXPONENTS`) of ``a2_i, a2_j, a3_i, a3_j, p, q, mu``.
    jk : ndarray, shape (n_jk, 2)
        The ``(j, k)`` of the speed integrals, elastic ``j = 0`` included.
    coef : ndarray, shape (n_mono, n_jk)
        The rational coefficients as floats.
    """

    monomials: np.ndarray
    jk: np.ndarray
    coef: np.ndarray


@lru_cache(maxsize=1)
def pair_terms() -> dict[int, PairTerms]:
    """The stored reduction, per order ``P`` (see the module docstring)."""
    path = resources.files("granular_dating") / "data" / "mixture_moments_coefficients.npz"
    with resources.as_file(path) as fname, np.load(fname) as data:
        cols = {name: data[name] for name in data.files}
    out: dict[int, PairTerms] = {}
    for order in ORDERS:
        sel = cols["order"] == order
        mono = np.stack([cols[n][sel] for n in EXPONENTS], axis=1)
        jk = np.stack([cols["j"][sel], cols["k"][sel]], axis=1)
        mono_u, mi = np.unique(mono, axis=0, return_inverse=True)
        jk_u, ji = np.unique(jk, axis=0, return_inverse=True)
        coef = np.zeros((len(mono_u), len(jk_u)))
        vals = cols["numerator"][sel].astype(float) / cols["denominator"][sel].astype(float)
        np.add.at(coef, (mi.ravel(), ji.ravel()), vals)
        out[order] = PairTerms(mono_u, jk_u, coef)
    return out


def all_jk() -> np.ndarray:
    """Every ``(j, k)`` with ``j >= 1`` used by some order, shape ``(n, 2)``, sorted."""
    keys = {tuple(r) for t in pair_terms().values() for r in t.jk.tolist() if r[0] >= 1}
    return np.array(sorted(keys), dtype=int)


def _one_minus_eps(eps: Any, x: np.ndarray) -> np.ndarray:
    val = np.asarray(eps(x), dtype=float)
    if val.shape != x.shape:
        val = np.broadcast_to(val, x.shape)
    if not np.all(np.isfinite(val)):
        raise InputError("restitution returned non-finite eps at some x = delta' s^(1/5)")
    return 1.0 - val


def speed_integrals(delta_prime: Any, restitution: Restitution, jk: np.ndarray) -> np.ndarray:
    """``I_jk(delta') = Int_0^inf s^k exp(-s^2/2) w(delta' s^(1/5))^j ds``, ``w = 1 - eps``.

    ``j = 0`` in closed form; otherwise Gauss-Legendre in ``y = s^(1/5)`` on
    ``[0, S_MAX^(1/5)]``, split at ``y = x_b/delta'`` for every break ``x_b`` of the law, with
    :data:`~granular_dating.physics.moments.N_NODES_PIECE` nodes per piece (the quadrature of
    :mod:`granular_dating.physics.moments`).

    Parameters
    ----------
    delta_prime : array_like
        ``delta' >= 0`` (dimensionless), shape ``M``.
    restitution : str, float or callable
        Restitution law of ``x`` (:func:`granular_dating.physics.moments.resolve_restitution`).
    jk : ndarray, shape (n, 2)
        The ``(j, k)`` wanted.

    Returns
    -------
    ndarray, shape ``M + (n,)``
    """
    dp = np.asarray(delta_prime, dtype=float)
    flat = dp.reshape(-1)
    jk = np.asarray(jk, dtype=int).reshape(-1, 2)
    eps = resolve_restitution(restitution)
    out = np.empty((flat.size, len(jk)))
    if isinstance(eps, float):
        for i, (j, k) in enumerate(jk):
            out[:, i] = gaussian_moment(int(k)) * (1.0 - eps) ** int(j)
        return out.reshape(dp.shape + (len(jk),))
    breaks, _ = law_limits(eps)
    y, s, base = split_nodes(flat, breaks)
    w = _one_minus_eps(eps, flat[:, None] * y)
    for i, (j, k) in enumerate(jk):
        if j == 0:
            out[:, i] = gaussian_moment(int(k))
        else:
            out[:, i] = np.sum(base * s**k * w**j, axis=1)
    return out.reshape(dp.shape + (len(jk),))


def evaluate(order: int, a_i: Any, a_j: Any, p: Any, q: Any, mu: Any,
             integrals: np.ndarray, b_i: Any = 0.0, b_j: Any = 0.0) -> np.ndarray:
    """``M_P`` from the speed integrals of the order's ``jk`` (broadcasting the scalars).

    Parameters
    ----------
    order : int
        0, 2, 4 or 6.
    a_i, a_j, p, q, mu : array_like
        ``a2`` of the classes, ``sqrt(s_i/S)``, ``sqrt(s_j/S)``, ``m_j/(m_i + m_j)``.
    integrals : ndarray, shape ``B + (n_jk,)``
        ``I_jk`` at the ``jk`` of ``pair_terms()[order]``.
    b_i, b_j : array_like
        ``a3`` of the classes.
    """
    t = pair_terms()[order]
    args = [np.asarray(v, dtype=float)[..., None] for v in (a_i, a_j, b_i, b_j, p, q, mu)]
    mono = np.ones(np.broadcast_shapes(*(a.shape for a in args)))
    for col, a in enumerate(args):
        mono = mono * a ** t.monomials[:, col]
    return np.sum(mono * (integrals @ t.coef.T), axis=-1)


def pair_moment(order: int, delta_prime: Any, a_i: Any = 0.0, a_j: Any = 0.0,
                theta_i: Any = 0.5, mu: Any = 0.5,
                restitution: Restitution = "exact", a3_i: Any = 0.0,
                a3_j: Any = 0.0) -> np.ndarray:
    """``M_P`` of a pair by direct quadrature (the reference the tables are checked against).

    Parameters
    ----------
    order : int
        0, 2, 4 or 6.
    delta_prime : array_like
        ``delta'_ij``: the restitution argument is ``x = delta' s^(1/5)`` at the normal relative
        speed ``sqrt(S) s``.
    a_i, a_j : array_like
        Sonine coefficients of the two classes.
    theta_i : array_like
        ``s_i/(s_i + s_j)`` in ``(0, 1)``.
    mu : array_like
        ``m_j/(m_i + m_j)`` in ``(0, 1)``.
    restitution : str, float or callable
        The law ``eps(x)``.
    a3_i, a3_j : array_like
        Third Sonine coefficients of the two classes.
    """
    if order not in ORDERS:
        raise InputError(f"order must be one of {ORDERS}, got {order!r}")
    th = np.asarray(theta_i, dtype=float)
    if np.any((th <= 0) | (th >= 1)):
        raise InputError("theta_i must be in (0, 1)")
    ints = speed_integrals(delta_prime, restitution, pair_terms()[order].jk)
    return evaluate(order, a_i, a_j, np.sqrt(th), np.sqrt(1.0 - th), mu, ints, a3_i, a3_j)


__all__ = ["ORDERS", "PairTerms", "all_jk", "evaluate", "pair_moment", "pair_terms",
           "speed_integrals"]
