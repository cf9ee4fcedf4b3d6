"""Velocity distributions ``phi(c) (1 + a2 S2(c^2))`` of a granular gas: synthetic grain
velocities (:func:`sample_velocities`) and the exact error of the moment estimator for grains
drawn from them (:func:`sonine_covariance`).

The moment estimator itself and the observations built from raw samples are in
:mod:`granular_dating.observations` (which re-exports these names); docs/formats.md,
"Synthetic samples" and "The estimator".
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from scipy import optimize, special

from ..base.validation import check_choice, check_scalar

#: ``kind=`` values of raw velocity samples and their number of velocity components.
SAMPLE_KINDS: dict[str, int] = {"3d": 3, "2d": 2, "los": 1}

# The density of x = c^2 under f = phi (1 + a2 S2) in 3-D is g_{3/2}(x) (1 + a2 S2(x)), with
# g_s the Gamma(s) density; S2 is the Laguerre polynomial L_2^{(1/2)}, and x g_{3/2} =
# (3/2) g_{5/2}, x^2 g_{3/2} = (15/4) g_{7/2}, so it is the signed mixture
# (1 + 15 a2/8) g_{3/2} - (15 a2/4) g_{5/2} + (15 a2/8) g_{7/2}.
_SHAPES = np.array([1.5, 2.5, 3.5])


def _mixture_weights(a2: float) -> np.ndarray:
    return np.array([1.0 + 15.0 * a2 / 8.0, -15.0 * a2 / 4.0, 15.0 * a2 / 8.0])


def _sonine_root(a2: float) -> float:
    """Where ``1 + a2 S2(x)`` turns negative (largest root), ``inf`` if it never does."""
    if a2 >= 0:
        return math.inf
    # x^2 - 5x + 15/4 + 2/a2 = 0
    return (5.0 + math.sqrt(10.0 - 8.0 / a2)) / 2.0


def clipped_x_moments(b: float, kmax: int = 2) -> np.ndarray:
    """Moments ``E[x^k]``, k = 0..kmax, of ``max(0, g_{3/2}(x)(1 + b S2(x)))`` (unnormalised).

    ``x = c^2``; exact (regularised incomplete gamma functions).  For ``b >= 0`` the density
    is positive and ``E[1] = 1``, ``E[x] = 3/2``, ``E[x^2] = (15/4)(1 + b)``.
    Valid for ``-8/15 < b <= 4/5`` (positive at ``x = 0``).
    """
    X = _sonine_root(b)
    w = _mixture_weights(b)
    out = np.empty(kmax + 1)
    for k in range(kmax + 1):
        # int_0^X x^k g_s(x) dx = Gamma(s + k)/Gamma(s) P(s + k, X)
        ratio = special.poch(_SHAPES, k)
        P = np.ones(3) if math.isinf(X) else special.gammainc(_SHAPES + k, X)
        out[k] = float(np.sum(w * ratio * P))
    return out


def clipped_a2(b: float) -> float:
    """Moment ``a2 = (3/5) <c^4>/<c^2>^2 - 1`` of ``max(0, phi (1 + b S2))`` (3-D)."""
    m = clipped_x_moments(b)
    return 0.6 * m[2] * m[0] / m[1] ** 2 - 1.0


#: Lowest Sonine coefficient for which the clipped density can be moment-matched.
_B_MIN = -8.0 / 15.0 + 1e-9
A2_SAMPLE_RANGE: tuple[float, float] = (-0.2, 0.8)


def _matched_b(a2: float) -> float:
    """The ``b <= 0`` whose clipped density ``max(0, phi (1 + b S2))`` has moment a2."""
    if a2 >= 0:
        return a2
    return float(optimize.brentq(lambda b: clipped_a2(b) - a2, _B_MIN, 0.0, xtol=1e-14,
                                 rtol=1e-13))


def _matched_x_moments(a2: float, kmax: int) -> np.ndarray:
    """Normalised ``E[x^k]``, k = 0..kmax, of ``x = c^2`` under the density that
    :func:`sample_velocities` draws for ``a2`` (moment-matched for ``a2 < 0``; then the
    draw's ``x`` is rescaled so that ``E[x] = 3/2``)."""
    b = _matched_b(a2)
    m = clipped_x_moments(b, kmax)
    m = m / m[0]
    scale = 1.5 / m[1]
    return m * scale ** np.arange(kmax + 1)


def sample_velocities(
    n: int,
    a2: float,
    T: float = 1.0,
    kind: str = "3d",
    rng: np.random.Generator | int | None = None,
    *,
    match_moments: bool = True,
) -> np.ndarray:
    """Draw grain velocities from ``f(v) ∝ phi(c) (1 + a2 S2(c^2))``, ``c = v / sqrt(2 T)``.

    The squared reduced speed ``x = c^2`` has the density ``g_{3/2}(x) (1 + a2 S2(x))``,
    a signed mixture of Gamma(3/2), Gamma(5/2) and Gamma(7/2) densities; it is drawn by
    rejection against the mixture of their positive parts (a sum of Maxwellian-type
    envelopes; a plain Maxwellian cannot bound it since ``S2`` grows like ``x^2``).
    Directions are isotropic.  The acceptance rate is ``1 / (1 + 15 |a2| / 4)``.

    For ``a2 >= 0`` (up to 4/5) the density is positive and the draw is exact.  For
    ``a2 < 0`` it is negative for ``c^2 > x+ = (5 + sqrt(10 - 8/a2))/2`` (``x+ = 12.6`` at
    ``a2 = -0.02``): no sampler can draw it.  Then the positive part
    ``max(0, phi (1 + b S2))`` is drawn, with ``b`` chosen (``match_moments=True``, default)
    so that its moments are exactly ``<v^2> = 3 T`` and ``(3/5)<v^4>/<v^2>^2 - 1 = a2``,
    the quantities the model predicts and the estimator measures.  With
    ``match_moments=False`` the positive part with ``b = a2`` is drawn as it is (its moment
    ``a2`` is then ``clipped_a2(a2)``, e.g. -0.0464 for -0.05, and ``<v^2> != 3T``).

    Parameters
    ----------
    n : int
        Number of grains (>= 1).
    a2 : float
        Sonine coefficient, in [-0.2, 0.8] (``match_moments``) or (-8/15, 0.8].
    T : float
        Granular temperature per unit mass ``<v^2>/3``, in (velocity unit)^2; velocities are
        returned in the matching velocity unit.
    kind : {"3d", "2d", "los"}
        Return full vectors ``(n, 3)``, two Cartesian components ``(n, 2)`` or one
        (line of sight) ``(n,)``.
    rng : numpy.random.Generator, int or None
        Random generator or seed.
    match_moments : bool
        See above (only matters for ``a2 < 0``).

    Returns
    -------
    numpy.ndarray
        Velocities.
    """
    n = int(check_scalar("n", n, low=1))
    lo, hi = A2_SAMPLE_RANGE if match_moments else (-8.0 / 15.0, 0.8)
    a2 = check_scalar("a2", a2, low=lo, high=hi, low_inclusive=match_moments)
    T = check_scalar("T", T, low=0.0, low_inclusive=False)
    kind = check_choice("kind", kind, tuple(SAMPLE_KINDS))
    rng = np.random.default_rng(rng)
    b = _matched_b(a2) if match_moments else a2
    T_draw = T
    if match_moments and b < 0:
        m = clipped_x_moments(b, 1)
        T_draw = T * 1.5 / (m[1] / m[0])  # so that <v^2> = 2 T_draw <x> = 3 T
    x = _draw_x(n, b, rng)
    speed = np.sqrt(2.0 * T_draw * x)
    d = SAMPLE_KINDS[kind]
    direction = rng.standard_normal((n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    v = speed[:, None] * direction[:, :d]
    return v[:, 0] if d == 1 else v


def _draw_x(n: int, b: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` draws of ``x = c^2`` from ``max(0, g_{3/2}(x)(1 + b S2(x)))`` by rejection."""
    w = _mixture_weights(b)
    wp = np.clip(w, 0.0, None)
    total = wp.sum()
    gam = special.gamma(_SHAPES)
    out = np.empty(n)
    filled = 0
    while filled < n:
        m = int((n - filled) * total * 1.1) + 16
        comp = rng.choice(3, size=m, p=wp / total)
        x = rng.gamma(_SHAPES[comp])
        # ratio target/envelope: the common factor x^(1/2) e^(-x) cancels
        powers = x[:, None] ** (_SHAPES - 1.5)[None, :] / gam[None, :]
        ratio = np.clip(powers @ w, 0.0, None) / (powers @ wp)
        keep = x[rng.random(m) < ratio]
        take = min(keep.size, n - filled)
        out[filled:filled + take] = keep[:take]
        filled += take
    return out


def speed_cdf(x: Any, a2: float) -> np.ndarray:
    """CDF of ``x = c^2`` under ``phi (1 + a2 S2)`` for ``0 <= a2 <= 4/5`` (exact).

    ``P(c^2 <= x) = sum_k w_k P(s_k, x)`` with the mixture weights of
    :func:`sample_velocities`; used to test the sampler.
    """
    a2 = check_scalar("a2", a2, low=0.0, high=0.8)
    x = np.asarray(x, dtype=float)
    w = _mixture_weights(a2)
    return np.sum(w * special.gammainc(_SHAPES, x[..., None]), axis=-1)


def _sonine_cov_exact(a2: float, T: float, n: int, kind: str = "3d") -> np.ndarray:
    """Covariance of the ``(a2, T)`` estimates of :func:`estimate_moments` for ``n`` grains
    drawn by :func:`sample_velocities` with these ``a2`` and ``T`` (delta method, order 1/n).

    That is ``phi (1 + a2 S2)`` itself for ``a2 >= 0``, its moment-matched positive part
    for ``a2 < 0`` (``phi (1 + a2 S2)`` has no 8th moment worth the name there: it is
    negative in the tail that dominates it).  With ``x = c^2`` and ``p`` the fraction of
    ``|c|^2`` in the ``d`` observed components (``p = 1`` in 3-D; ``cos^2`` of an isotropic
    direction, Beta(1/2, 1), for the line of sight; Beta(1, 1/2) for two components),
    ``E[|w|^(2k)] = (2 T)^k E[x^k] E[p^k]``, ``k <= 4``.  ``a2`` is clipped to the range
    of :func:`sample_velocities`, [-0.2, 0.8].

    Returns
    -------
    numpy.ndarray
        2x2 covariance, order ``[a2, T]``, T in the unit of ``T``.
    """
    d = SAMPLE_KINDS[check_choice("kind", kind, tuple(SAMPLE_KINDS))]
    a2 = min(max(float(a2), A2_SAMPLE_RANGE[0]), A2_SAMPLE_RANGE[1])
    k = np.arange(5)
    ex = _matched_x_moments(a2, 4)
    if d == 3:
        ep = np.ones(5)
    else:  # p ~ Beta(alpha, beta): E[p^k] = poch(alpha, k) / poch(alpha + beta, k)
        alpha, beta = (0.5, 1.0) if d == 1 else (1.0, 0.5)
        ep = special.poch(alpha, k) / special.poch(alpha + beta, k)
    m = (2.0 * T) ** k * ex * ep          # E[|w|^(2k)], k = 0..4
    sigma = np.array([[m[2] - m[1] ** 2, m[3] - m[1] * m[2]],
                      [m[3] - m[1] * m[2], m[4] - m[2] ** 2]])
    c = d / (d + 2.0)
    grad = np.array([[-2.0 * c * m[2] / m[1] ** 3, c / m[1] ** 2],   # a2
                     [1.0 / d, 0.0]])                               # T
    return grad @ sigma @ grad.T / n


@functools.lru_cache(maxsize=8)
def _cov_table(kind: str) -> tuple[np.ndarray, np.ndarray]:
    """``n * cov`` at ``T = 1`` on a grid of ``a2`` (memoised pure function)."""
    grid = np.linspace(A2_SAMPLE_RANGE[0], A2_SAMPLE_RANGE[1], 1001)
    table = np.array([_sonine_cov_exact(a, 1.0, 1, kind) for a in grid])
    grid.setflags(write=False)
    table.setflags(write=False)
    return grid, table


def sonine_covariance(a2: Any, T: Any, n: Any, kind: str = "3d") -> np.ndarray:
    """Covariance of the ``(a2, T)`` estimates of :func:`estimate_moments` for ``n`` grains
    drawn by :func:`sample_velocities` with these ``a2`` and ``T`` (delta method, order 1/n).

    Vectorised (arrays broadcast; result shape ``(..., 2, 2)``), for a likelihood that
    evaluates the error model at the *model's* ``a2`` and ``T`` rather than at the noisy
    estimates (which correlates each error bar with its value).  Interpolated from a table
    of the exact expression (relative accuracy ~1e-6); ``a2`` is clipped to [-0.2, 0.8].

    That density is ``phi (1 + a2 S2)`` itself for ``a2 >= 0`` and its moment-matched
    positive part for ``a2 < 0`` (``phi (1 + a2 S2)`` is negative in the tail that
    dominates the 8th moment there).  With ``x = c^2`` and ``p`` the fraction of ``|c|^2``
    in the ``d`` observed components (``p = 1`` in 3-D; ``cos^2`` of an isotropic
    direction, Beta(1/2, 1), for the line of sight; Beta(1, 1/2) for two components),
    ``E[|w|^(2k)] = (2 T)^k E[x^k] E[p^k]``, ``k <= 4``, and the covariance follows from
    the gradient of ``(a2, T)`` in ``(<|w|^2>, <|w|^4>)``.

    Parameters
    ----------
    a2 : array_like
        Sonine coefficient.
    T : array_like
        Temperature per unit mass (any unit; the result's T entries are in that unit).
    n : array_like
        Number of grains.
    kind : {"3d", "2d", "los"}
        What was measured per grain.

    Returns
    -------
    numpy.ndarray
        Shape ``(..., 2, 2)``, order ``[a2, T]``.
    """
    kind = check_choice("kind", kind, tuple(SAMPLE_KINDS))
    a2, T, n = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (a2, T, n)))
    grid, table = _cov_table(kind)
    x = np.clip(a2, grid[0], grid[-1])
    f = np.stack([np.interp(x, grid, table[:, i, j]) for i in range(2) for j in range(2)],
                 axis=-1).reshape(*x.shape, 2, 2)
    f[..., 0, 1] *= T
    f[..., 1, 0] *= T
    f[..., 1, 1] *= T * T
    return f / n[..., None, None]


__all__ = ["SAMPLE_KINDS", "A2_SAMPLE_RANGE", "sample_velocities", "speed_cdf", "clipped_a2",
           "clipped_x_moments", "sonine_covariance"]
