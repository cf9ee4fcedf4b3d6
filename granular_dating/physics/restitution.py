"""Normal restitution coefficient of viscoelastic spheres, eps(v).

Everything here is a function of the dimensionless impact parameter

    x = A alpha^(2/5) v^(1/5),

with ``v`` the normal relative speed, ``A`` the dissipative time constant of the material
(seconds) and ``alpha = (3/2)^(3/2) Y sqrt(R_eff) / (m_eff (1 - nu^2))``
(Brilliantov & Pöschel, LNP 2001, [BP01] after eq. (2)).  In the kinetic theory
``x = delta' * g_n^(1/5)`` with ``g_n`` the reduced normal relative speed (docs/theory.md).

Laws
----
``series(x, order)``
    The truncated expansion ``1 - C1 x (+ C2 x^2)``, [BP01] eq. (2).  The two-term
    series has a minimum ``7/12`` at ``x = 5/(6 C1) = 0.7225`` and rises beyond it; the
    one-term series becomes negative beyond ``x = 1/C1 = 0.8670``.  Values are returned
    anyway; :func:`valid_x` gives the range where each truncation is monotone and >= 0.
``exact(x)``
    From the viscoelastic Hertz contact equation (below), to < 1e-12 absolute for every
    ``x >= 0`` (a Chebyshev interpolant built once on first use, ~1 s, and cached).
``exact_direct(x)``
    The same by direct numerical integration (slow; for tests and for checking).
``fast(x)``
    A closed rational approximant in ``sqrt(x)`` (no special functions); its maximum
    absolute error against ``exact`` is :data:`FAST_MAX_ERROR` on ``0 <= x <= FAST_X_RANGE``.
``constant(eps)``
    A constant restitution coefficient, for the reference (Haff) case.

The contact equation (and where a factor 3/2 goes)
--------------------------------------------------
The viscoelastic Hertz force is ``F = rho (xi^(3/2) + (3/2) A sqrt(xi) xi')`` with
``rho = 2 Y sqrt(R_eff) / (3 (1 - nu^2))`` (Brilliantov, Spahn, Hertzsch & Pöschel,
PRE 53, 5382 (1996)), so ``m_eff xi'' + F = 0``.  The ``alpha`` of [BP01] is *not*
``rho/m_eff`` but ``alpha = (3/2)^(5/2) rho / m_eff``, which makes
``A (rho/m_eff)^(2/5) v^(1/5) * 3/2 = x``.  Scaling ``xi = L z``, ``t = tau s`` with
``L = (v^2 m_eff/rho)^(2/5)``, ``tau = L / v`` gives

    z'' = -z^(3/2) - x sqrt(z) z',      z(0) = 0,  z'(0) = 1,

(no extra factor 3/2 in front of ``x`` when ``x`` is the [BP01] variable: with a factor
3/2 the computed eps is ``1 - 1.5 C1 x``, contradicting [BP01] eq. (2)).  The
collision ends when the normal force vanishes, ``z + x z' = 0`` with ``z' < 0``
(Schwager & Pöschel, PRE 78, 051304 (2008)), not when ``z`` returns to 0; then
``eps = -z'(end)``.  The ``sqrt(z)`` singularity at the start is removed by integrating in
``w = sqrt(s)``, in which ``z(w) = w^2 - (2/5) x w^5 + ...`` is smooth.

Measured properties (tests in ``tests/test_restitution.py``): small-x fit recovers
``C1`` and ``C2``; the next term is ``~ 0.26 x^(5/2)`` (half-integer powers, as found by
Schwager & Pöschel 2008); for large ``x``, ``eps -> 1.31037 x^(-5/3)`` (overdamped limit).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from functools import lru_cache
from typing import Any

import numpy as np
from astropy import units as u
from numpy.polynomial import chebyshev
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, least_squares

from ..base.validation import InputError, as_quantity, check_array, check_choice, check_scalar
from .constants import C1, C2

logger = logging.getLogger(__name__)

#: x where the two-term series has its minimum 7/12 (docs/theory.md, "Exact restitution").
X_MIN_SERIES2: float = 5 / (6 * C1)

#: x where the one-term series reaches zero.
X_ZERO_SERIES1: float = 1 / C1

#: Largest x the truncated series accept (x^2 stays far below the float overflow; the
#: series are unphysical long before, see :func:`valid_x`).
SERIES_X_MAX: float = 1e150

#: Number of Chebyshev nodes of the interpolant behind :func:`exact` (measured error < 6e-13
#: against fresh direct integrations for 1e-9 <= x <= 1e4; 64 nodes gave 2.6e-12 near
#: x ~ 1e-7, found by tests/test_properties_restitution.py).
_N_CHEB: int = 96

#: Relative tolerance of the direct integration used to build the interpolant.
_RTOL_BUILD: float = 1e-13

#: Range of x over which the error of :func:`fast` is stated.
FAST_X_RANGE: float = 10.0

#: Coefficients of :func:`fast`: eps = P(u) / Q(u), u = sqrt(x), P(u) = sum p_k u^k,
#: Q(u) = sum q_k u^k with p_0 = q_0 = 1; fitted (minimax, see :func:`_fit_fast`) to
#: :func:`exact` on 0 <= x <= FAST_X_RANGE with the series terms 1 - C1 x imposed.
_FAST_P: tuple[float, ...] = (
    1.0,
    0.9767507962299307,
    0.2917209707516131,
    0.19501809162166753,
    0.01905721705301144,
)
_FAST_Q: tuple[float, ...] = (
    1.0,
    0.9767507962299307,
    1.4451698288469015,
    1.321648333562219,
    0.8879772467269396,
    0.47524028019284104,
    0.14607747356754883,
    0.04912707193393605,
)

#: Maximum absolute error of :func:`fast` against :func:`exact` on [0, FAST_X_RANGE]
#: (measured on a dense grid and checked by the tests).
FAST_MAX_ERROR: float = 2.0e-8


# --------------------------------------------------------------------------- series
def valid_x(order: int) -> tuple[float, float]:
    """Range of ``x`` where a truncated series is monotone decreasing and non-negative.

    Parameters
    ----------
    order : int
        1 or 2.

    Returns
    -------
    (float, float)
        ``(0, 1/C1)`` for order 1, ``(0, 5/(6 C1))`` for order 2; for ``"exact"``-like laws
        the whole half line is valid (``exact`` is monotone on ``[0, inf)``).
    """
    order = _check_order(order)
    return (0.0, X_ZERO_SERIES1) if order == 1 else (0.0, X_MIN_SERIES2)


def _check_order(order: Any) -> int:
    if isinstance(order, bool) or order not in (1, 2):
        raise InputError(f"order must be 1 or 2, got {order!r}")
    return int(order)


def _as_x(x: Any) -> np.ndarray:
    return check_array("x", x, low=0.0)


def _out(x_in: Any, values: np.ndarray) -> Any:
    """Return a Python float for scalar input, else an array of the input's shape."""
    return float(values) if np.ndim(x_in) == 0 else values


def series(x: Any, order: int = 2) -> Any:
    """Truncated viscoelastic series ``1 - C1 x (+ C2 x^2)``, [BP01] eq. (2).

    Parameters
    ----------
    x : float or array_like
        ``A alpha^(2/5) v^(1/5)``, dimensionless, >= 0.
    order : int
        1 (``1 - C1 x``) or 2 (``1 - C1 x + C2 x^2``).

    Returns
    -------
    float or ndarray
        Dimensionless; same shape as ``x``.  Outside :func:`valid_x` the truncation is
        unphysical (order 2 rises again past its minimum 7/12 at ``x = 5/(6 C1)``; order 1
        goes negative past ``1/C1``): values are returned but should not be used there.

    Raises
    ------
    InputError
        If ``x`` is negative, not finite or above :data:`SERIES_X_MAX` (where ``x^2``
        would overflow a float).
    """
    order = _check_order(order)
    xa = check_array("x", x, low=0.0, high=SERIES_X_MAX)
    val = 1.0 - C1 * xa
    if order == 2:
        val = val + C2 * xa * xa
    return _out(x, val)


def series1(x: Any) -> Any:
    """:func:`series` of order 1."""
    return series(x, 1)


def series2(x: Any) -> Any:
    """:func:`series` of order 2."""
    return series(x, 2)


# --------------------------------------------------------------------------- exact
def _rhs(w: float, y: np.ndarray, x: float) -> list[float]:
    z, p = y
    sz = math.sqrt(z) if z > 0.0 else 0.0
    return [2.0 * w * p, -2.0 * w * sz * (z + x * p)]


def _direct_one(x: float, rtol: float) -> float:
    def force_zero(w: float, y: np.ndarray, x: float) -> float:
        return y[0] + x * y[1]

    force_zero.terminal = True  # type: ignore[attr-defined]
    force_zero.direction = -1  # type: ignore[attr-defined]
    # The contact lasts s ~ 3.2 at x = 0 and shrinks with x (overdamped: s ~ x^(-1/3)...),
    # but may last longer in between; extend the window until the event is found.
    w_end = 4.0
    for _ in range(8):
        sol = solve_ivp(
            _rhs,
            (0.0, w_end),
            [0.0, 1.0],
            method="DOP853",
            rtol=rtol,
            atol=rtol * 1e-3,
            events=force_zero,
            args=(x,),
        )
        if sol.t_events[0].size:
            return float(-sol.y_events[0][0][1])
        w_end *= 4.0
    raise RuntimeError(f"contact equation: no end of collision found for x = {x:g}")


def exact_direct(x: Any, rtol: float = 1e-12) -> Any:
    """Restitution coefficient by direct integration of the contact equation (slow).

    Parameters
    ----------
    x : float or array_like
        ``A alpha^(2/5) v^(1/5)``, dimensionless, finite, >= 0.
    rtol : float
        Relative tolerance of the integrator (DOP853), in [1e-14, 1e-3]; the absolute
        tolerance is ``1e-3 rtol``.  At the default the result is accurate to ~1e-11.

    Returns
    -------
    float or ndarray
        ``eps(x)`` in (0, 1], same shape as ``x``.
    """
    rtol = check_scalar("rtol", rtol, low=1e-14, high=1e-3)
    xa = _as_x(x)
    out = np.array([_direct_one(float(v), rtol) for v in xa.ravel()]).reshape(xa.shape)
    return _out(x, out)


def _cheb_nodes(n: int) -> np.ndarray:
    k = np.arange(n)
    return np.cos(np.pi * (k + 0.5) / n)


@lru_cache(maxsize=1)
def _exact_coefficients() -> np.ndarray:
    """Chebyshev coefficients of g(t) = eps(x) (1 + x)^(5/3), t = 1/(1 + sqrt(x)) in (0, 1].

    ``g`` is smooth on [0, 1]: near x = 0 it is a series in sqrt(x) = (1 - t)/t, and for
    x -> inf it tends to the overdamped constant 1.31037 with corrections in powers of
    x^(-1/2) ~ t.  96 nodes give < 1e-12 (measured against fresh direct integrations).
    """
    s = _cheb_nodes(_N_CHEB)
    t = 0.5 * (s + 1.0)
    u = (1.0 - t) / t
    xn = u * u
    logger.debug("building the exact restitution interpolant (%d integrations)", _N_CHEB)
    g = np.array([_direct_one(float(v), _RTOL_BUILD) for v in xn]) * (1.0 + xn) ** (5 / 3)
    coef = chebyshev.chebfit(s, g, _N_CHEB - 1)
    # pin the elastic limit eps(0) = 1 exactly (removes the ~1e-12 global integration error
    # there; a constant shift of g changes eps by < 1e-12 (1 + x)^(-5/3) elsewhere)
    coef[0] += 1.0 - chebyshev.chebval(1.0, coef)
    return coef


def exact(x: Any) -> Any:
    """Restitution coefficient from the viscoelastic contact equation (fast interpolant).

    Parameters
    ----------
    x : float or array_like
        ``A alpha^(2/5) v^(1/5)``, dimensionless, >= 0 (``inf`` is allowed and gives 0).

    Returns
    -------
    float or ndarray
        ``eps(x)`` in [0, 1], monotone decreasing, same shape as ``x``; absolute error
        < 1e-12 for all ``x`` (the first call builds the interpolant, ~1 s).
    """
    try:
        xa = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        xa = _as_x(x)  # raises InputError with the standard message
    if xa.size and (np.isnan(xa).any() or (xa < 0).any()):
        xa = _as_x(x)  # raises InputError with the standard message

    coef = _exact_coefficients()
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        t = 1.0 / (1.0 + np.sqrt(xa))
        val = chebyshev.chebval(2.0 * t - 1.0, coef) / (1.0 + xa) ** (5 / 3)
    val = np.clip(np.where(np.isinf(xa), 0.0, val), 0.0, 1.0)
    return _out(x, val)


# --------------------------------------------------------------------------- fast
def fast(x: Any) -> Any:
    """Closed rational approximant of :func:`exact` in ``u = sqrt(x)``.

    ``eps = P(u)/Q(u)`` with the coefficients ``_FAST_P``, ``_FAST_Q``; it reproduces the
    first series term ``1 - C1 x`` exactly and its maximum absolute error against
    :func:`exact` on ``0 <= x <= FAST_X_RANGE`` is :data:`FAST_MAX_ERROR`.  For larger ``x``
    it keeps decaying (like ``x^(-d/2)``, ``d`` the degree difference) but its error is not
    stated there.

    Parameters
    ----------
    x : float or array_like
        ``A alpha^(2/5) v^(1/5)``, dimensionless, >= 0.

    Returns
    -------
    float or ndarray
        Dimensionless, same shape as ``x``.
    """
    xa = _as_x(x)
    u = np.sqrt(xa)
    poly = np.polynomial.polynomial.polyval
    # for u > 1 evaluate P/Q = w^(deg Q - deg P) Prev(w)/Qrev(w) in w = 1/u: no overflow of
    # u^7 for huge x (up to the largest float), same value to rounding
    big = u > 1.0
    w = 1.0 / np.where(big, u, 1.0)
    small_u = np.where(big, 0.0, u)
    lo = poly(small_u, _FAST_P) / poly(small_u, _FAST_Q)
    d = len(_FAST_Q) - len(_FAST_P)
    hi = w**d * poly(w, _FAST_P[::-1]) / poly(w, _FAST_Q[::-1])
    return _out(x, np.where(big, hi, lo))


def _fit_fast(num_degree: int = 4, den_degree: int = 7, seed: int = 0) -> tuple[list, list, float]:
    """Re-fit the coefficients of :func:`fast` (how ``_FAST_P``, ``_FAST_Q`` were made).

    Least squares of ``P(u)/Q(u) - exact(u^2)`` on 4002 points of ``0 <= x <= 10`` with
    ``p0 = q0 = 1``, ``p1 = q1`` and ``p2 = q2 - C1`` imposed (so ``eps = 1 - C1 x + O(x^2)``),
    best of 6 random starts with a positive denominator.  Not called by the package.

    Returns
    -------
    (list, list, float)
        ``p``, ``q`` and the maximum absolute error on the grid.
    """
    x = np.concatenate([np.linspace(0, 1, 2001), np.linspace(1, FAST_X_RANGE, 2001)])
    u = np.sqrt(x)
    e = exact(x)
    poly = np.polynomial.polynomial.polyval

    def make(par: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = np.r_[1.0, par[:den_degree]]
        p = np.zeros(num_degree + 1)
        p[0], p[1], p[2] = 1.0, q[1], q[2] - C1
        p[3:] = par[den_degree:]
        return p, q

    def resid(par: np.ndarray) -> np.ndarray:
        p, q = make(par)
        return poly(u, p) / poly(u, q) - e

    best: tuple[list, list, float] | None = None
    rng = np.random.default_rng(seed)
    for _ in range(6):
        sol = least_squares(
            resid, rng.normal(0, 1, den_degree + num_degree - 2), method="lm", max_nfev=20000
        )
        p, q = make(sol.x)
        if poly(np.sqrt(np.linspace(0, FAST_X_RANGE, 20001)), q).min() <= 0:
            continue
        err = float(np.abs(resid(sol.x)).max())
        if best is None or err < best[2]:
            best = (p.tolist(), q.tolist(), err)
    if best is None:
        raise RuntimeError("no rational fit with a positive denominator found")
    return best


# --------------------------------------------------------------------------- registry
def constant(eps: float) -> Callable[[Any], Any]:
    """A constant restitution law ``x -> eps`` (broadcast to the shape of ``x``).

    Parameters
    ----------
    eps : float
        Restitution coefficient, dimensionless, in [0, 1].
    """
    e = check_scalar("eps", eps, low=0.0, high=1.0)

    def law(x: Any) -> Any:
        xa = _as_x(x)
        return _out(x, np.full(xa.shape, e))

    law.__doc__ = f"Constant restitution coefficient eps = {e:g}."
    return law


LAWS: tuple[str, ...] = ("series1", "series2", "exact", "fast")


def get(name: str) -> Callable[[Any], Any]:
    """The restitution law ``x -> eps(x)`` of the given name.

    Parameters
    ----------
    name : str
        One of ``"series1"``, ``"series2"``, ``"exact"``, ``"fast"``.
    """
    check_choice("restitution law", name, LAWS)
    return {"series1": series1, "series2": series2, "exact": exact, "fast": fast}[name]


# --------------------------------------------------------------------------- units
def _quantity(name: str, value: Any, unit: str, *, strict: bool = True):
    """``value`` as a Quantity in ``unit``: > 0 (``strict``) or >= 0 (:func:`as_quantity`)."""
    return as_quantity(name, value, unit, positive=strict)


def alpha(
    young_modulus: Any,
    poisson_ratio: float,
    radius: Any,
    mass: Any,
    radius2: Any = None,
    mass2: Any = None,
):
    """Elastic constant ``alpha = (3/2)^(3/2) Y sqrt(R_eff) / (m_eff (1 - nu^2))`` of [BP01].

    Parameters
    ----------
    young_modulus : Quantity
        Young modulus ``Y`` (pressure units, e.g. GPa), > 0.
    poisson_ratio : float
        Poisson ratio ``nu``, dimensionless, in (-1, 0.5).
    radius, radius2 : Quantity
        Radii of the two spheres (length), > 0; ``radius2`` defaults to ``radius``.
    mass, mass2 : Quantity
        Masses of the two spheres, > 0; ``mass2`` defaults to ``mass``.

    Returns
    -------
    Quantity
        ``alpha`` in ``m^(-1/2) s^(-2)``.  (The contact equation's ``rho/m_eff`` is
        ``(2/3)^(5/2) alpha``; see the module docstring.)
    """
    y = _quantity("young_modulus", young_modulus, "Pa")
    nu = check_scalar(
        "poisson_ratio",
        poisson_ratio,
        low=-1.0,
        high=0.5,
        low_inclusive=False,
        high_inclusive=False,
    )
    r1 = _quantity("radius", radius, "m")
    m1 = _quantity("mass", mass, "kg")
    r2 = r1 if radius2 is None else _quantity("radius2", radius2, "m")
    m2 = m1 if mass2 is None else _quantity("mass2", mass2, "kg")
    r_eff = r1 * r2 / (r1 + r2)
    m_eff = m1 * m2 / (m1 + m2)
    a = 1.5**1.5 * y * np.sqrt(r_eff) / (m_eff * (1.0 - nu**2))
    return a.to(u.m ** (-0.5) / u.s**2)


def coefficient(
    impact_speed: Any,
    young_modulus: Any,
    poisson_ratio: float,
    radius: Any,
    mass: Any,
    dissipative_constant: Any,
    law: str = "exact",
) -> Any:
    """Restitution coefficient of two identical spheres at a given normal impact speed.

    Parameters
    ----------
    impact_speed : Quantity
        Normal relative speed (velocity units), >= 0; scalar or array.
    young_modulus : Quantity
        Young modulus (pressure units), > 0.
    poisson_ratio : float
        Poisson ratio, in (-1, 0.5).
    radius : Quantity
        Radius of each sphere (length), > 0.
    mass : Quantity
        Mass of each sphere, > 0.
    dissipative_constant : Quantity
        Dissipative time constant ``A`` (time), >= 0.
    law : str
        A name accepted by :func:`get`.

    Returns
    -------
    float or ndarray
        The dimensionless ``eps``, same shape as ``impact_speed``.
    """
    f = get(law)
    v = _quantity("impact_speed", impact_speed, "m / s", strict=False)
    a_const = _quantity("dissipative_constant", dissipative_constant, "s", strict=False)
    al = alpha(young_modulus, poisson_ratio, radius, mass)
    x = (a_const * al**0.4 * v**0.2).to(u.dimensionless_unscaled).value
    return f(float(x) if np.ndim(x) == 0 else x)


def invert_exact(eps: Any) -> Any:
    """The ``x`` with ``exact(x) = eps`` (``exact`` is strictly decreasing on [0, inf)).

    Parameters
    ----------
    eps : float or array_like
        Restitution coefficient(s), in (0, 1].

    Returns
    -------
    float or ndarray
        ``x = A alpha^(2/5) v^(1/5)`` >= 0, same shape; accurate to ~1e-12 relative in eps.
    """
    ea = check_array("eps", eps, low=0.0, high=1.0, low_inclusive=False)

    def one(e: float) -> float:
        if e == 1.0:
            return 0.0
        hi = 1.0
        while exact(hi) > e:
            hi *= 4.0
        return brentq(lambda x: exact(x) - e, 0.0, hi, xtol=1e-16, rtol=1e-15)

    out = np.array([one(float(e)) for e in ea.ravel()]).reshape(ea.shape)
    return _out(eps, out)


__all__ = [
    "series",
    "series1",
    "series2",
    "valid_x",
    "exact",
    "exact_direct",
    "fast",
    "constant",
    "get",
    "LAWS",
    "alpha",
    "coefficient",
    "invert_exact",
    "X_MIN_SERIES2",
    "X_ZERO_SERIES1",
    "SERIES_X_MAX",
    "FAST_X_RANGE",
    "FAST_MAX_ERROR",
]
