"""Size classes of a polydisperse cloud: the binning rule and the mixture's time scales.

A polydisperse cloud of one material is ``K`` size classes (radius ``R_k``, number fraction
``x_k``), ordered by radius; class 0 is the smallest.  The kinetic model of the mixture
(:func:`granular_dating.kinetics.evolve_mixture`, ``docs/mixtures.md``) is written in units of
the mixture's mean collision time ``tau_c(0)`` and the ``delta`` of class 0 with itself; this
package computes them from the physical cloud in :mod:`granular_dating.cloud.scene`
(``mixture_tau_c0``, the one place of ``tau_c(0)`` and ``g2``):

* ``delta_00 = A alpha_00^(2/5) (T0/m_0)^(1/10)``: the monodisperse ``delta`` of the class-0
  grains (``docs/theory.md``), with ``T0/m_0`` the initial temperature per unit mass of
  class 0; all classes start at one temperature ``T_k = m_k <v^2>_k/3``, so class ``k``
  starts at ``T0/m_k = (T0/m_0) (R_0/R_k)^3`` per unit mass;
* ``1/tau_c(0) = g2 sum_ij x_i n_j pi sigma_ij^2 sqrt(8 S_ij/pi)``, ``n_j = x_j n``,
  ``sigma_ij = R_i + R_j``, ``S_ij = T0/m_i + T0/m_j`` (``docs/mixtures.md``, *Objects and
  conventions*), times the Carnahan-Starling contact value ``g2`` of the total packing
  fraction ``eta = sum_k n x_k (4/3) pi R_k^3`` (one factor for all pairs: exact for one
  class, where it is the ``tau_c(0)`` of ``docs/theory.md``, and ``1`` in the dilute limit the
  mixture model assumes).

**Binning rule** of a power-law size distribution ``dN/dR ~ R^-q`` between ``r_min`` and
``r_max`` into ``K`` classes (:func:`power_law_classes`): log-spaced bin edges
``e_i = r_min (r_max/r_min)^(i/K)``, class radius the geometric centre
``R_k = sqrt(e_k e_{k+1})``, number fraction the integral of ``R^-q`` over the bin,
normalised.  For given class radii (:func:`power_law_fractions`, the fit's size parameter
``q``) the edges are the geometric midpoints between neighbouring radii and, outside, the
mirror images of the inner edges; for log-spaced radii the two rules agree and
``x_k ~ R_k^(1 - q)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..base.validation import InputError, as_quantity, check_array, check_scalar

#: Largest number of size classes (the mixture model's cost grows as ``K^2``).
MAX_CLASSES: int = 8

#: Range of the power-law index ``q`` of a size distribution (``dN/dR ~ R^-q``).
Q_RANGE: tuple[float, float] = (0.0, 8.0)

#: Smallest number fraction of a class (a class without grains is not a class).
MIN_FRACTION: float = 1e-12


@dataclass(frozen=True)
class SizeClasses:
    """The size classes of a polydisperse cloud, ordered by radius.

    Attributes
    ----------
    radius : Quantity, shape (K,)
        Class radii (m), strictly increasing; class 0 is the smallest.
    fraction : ndarray, shape (K,)
        Number fractions (> 0, sum 1).
    distribution : dict or None
        The power law they were binned from (``kind``, ``q``, ``r_min``, ``r_max``,
        ``classes``), or None for classes given as such.
    """

    radius: Any
    fraction: np.ndarray
    distribution: dict[str, Any] | None = None

    @property
    def K(self) -> int:
        """Number of classes."""
        return int(self.fraction.size)

    @property
    def radius_m(self) -> np.ndarray:
        """Class radii in m (plain floats)."""
        return np.asarray(self.radius.to_value("m"), dtype=float)

    @property
    def relative_radius(self) -> np.ndarray:
        """``R_k / R_0``."""
        r = self.radius_m
        return r / r[0]

    def record(self) -> dict[str, Any]:
        """JSON-ready description (radii in m)."""
        out: dict[str, Any] = {"grain_radius_m": [float(x) for x in self.radius_m],
                               "number_fraction": [float(x) for x in self.fraction]}
        if self.distribution is not None:
            out["size_distribution"] = dict(self.distribution)
        return out


def _bin_fractions(ln_edges: np.ndarray, q: Any) -> np.ndarray:
    """Normalised integrals of ``R^-q`` over the bins of log edges ``ln_edges`` (K + 1):
    shape ``(K,)``, or ``(*q.shape, K)`` for an array of ``q``."""
    a, b = ln_edges[:-1], ln_edges[1:]
    qq = np.asarray(q, dtype=float)[..., None]
    p = 1.0 - qq
    small = np.abs(p) < 1e-12
    ps = np.where(small, 1.0, p)
    # int_{e_a}^{e_b} R^-q dR = (e_b^p - e_a^p)/p, in logarithms (no overflow);
    # int dR/R = ln(e_{k+1}/e_k) for q = 1
    hi = np.where(ps > 0, b, a)
    w = np.where(small, np.log(b - a),
                 ps * hi + np.log1p(-np.exp(-np.abs(ps) * (b - a))) - np.log(np.abs(ps)))
    w = w - np.max(w, axis=-1, keepdims=True)
    x = np.exp(w)
    return x / x.sum(axis=-1, keepdims=True)


def power_law_fractions(radii: Any, q: Any) -> np.ndarray:
    """Number fractions of classes at ``radii`` for ``dN/dR ~ R^-q`` (module docstring).

    Parameters
    ----------
    radii : array_like, shape (K,)
        Class radii (any one length unit, or relative), strictly increasing, > 0.
    q : float
        Power-law index of the differential size distribution, in :data:`Q_RANGE`.

    Returns
    -------
    ndarray, shape (K,)
        Fractions summing to 1; for log-spaced radii ``x_k ~ R_k^(1 - q)``.
    """
    r = check_array("radii", radii, low=0.0, low_inclusive=False)
    qq = check_scalar("q", q, low=Q_RANGE[0], high=Q_RANGE[1])
    if r.ndim != 1 or r.size < 1:
        raise InputError("radii must be a non-empty 1-D array")
    if r.size == 1:
        return np.ones(1)
    if np.any(np.diff(r) <= 0):
        raise InputError("radii must be strictly increasing")
    return _bin_fractions(_class_edges(r), qq)


def _class_edges(r: np.ndarray) -> np.ndarray:
    """Log bin edges of classes at radii ``r`` (K >= 2): geometric midpoints, mirrored."""
    ln_r = np.log(r)
    mid = 0.5 * (ln_r[1:] + ln_r[:-1])
    return np.concatenate([[2 * ln_r[0] - mid[0]], mid, [2 * ln_r[-1] - mid[-1]]])


def power_law_fractions_many(radii: np.ndarray, q: np.ndarray) -> np.ndarray:
    """:func:`power_law_fractions` for an array of ``q`` (plain floats, no checks; NaN rows
    for non-finite ``q``): shape ``(*q.shape, K)``."""
    r = np.asarray(radii, dtype=float)
    q = np.asarray(q, dtype=float)
    if r.size == 1:
        return np.ones(q.shape + (1,))
    with np.errstate(invalid="ignore"):
        x = _bin_fractions(_class_edges(r), np.where(np.isfinite(q), q, 3.0))
    return np.where(np.isfinite(q)[..., None], x, np.nan)


def power_law_classes(q: Any, r_min: Any, r_max: Any, classes: Any) -> SizeClasses:
    """A power-law size distribution ``dN/dR ~ R^-q`` on ``[r_min, r_max]`` binned into
    ``classes`` log-spaced classes (module docstring).

    Parameters
    ----------
    q : float
        Power-law index, in :data:`Q_RANGE`.
    r_min, r_max : Quantity
        Smallest and largest radius (length), ``0 < r_min < r_max``.
    classes : int
        Number of classes, 1 to :data:`MAX_CLASSES`.
    """
    qq = check_scalar("size_distribution q", q, low=Q_RANGE[0], high=Q_RANGE[1])
    lo = as_quantity("size_distribution r_min", r_min, "m", scalar=True)
    hi = as_quantity("size_distribution r_max", r_max, "m", scalar=True)
    if isinstance(classes, bool) or not isinstance(classes, (int, np.integer)) or not (
            1 <= int(classes) <= MAX_CLASSES):
        raise InputError(f"size_distribution classes must be an integer in [1, {MAX_CLASSES}], "
                         f"got {classes!r}")
    k = int(classes)
    a, b = float(lo.to_value("m")), float(hi.to_value("m"))
    if not (0 < a < b):
        raise InputError(f"size_distribution needs 0 < r_min < r_max, got r_min = {lo}, "
                         f"r_max = {hi}")
    ln_edges = np.linspace(math.log(a), math.log(b), k + 1)
    radius = np.exp(0.5 * (ln_edges[1:] + ln_edges[:-1]))
    from astropy import units as u  # deferred: astropy.units, 0.7 s

    return SizeClasses(radius * u.m, _bin_fractions(ln_edges, qq),
                       {"kind": "power", "q": qq, "r_min": f"{a:.10g} m", "r_max": f"{b:.10g} m",
                        "classes": k})


def size_classes(grain_radius: Any, number_fraction: Any) -> SizeClasses:
    """Size classes given as radii and number fractions (sorted by radius here).

    Parameters
    ----------
    grain_radius : Quantity or list of Quantity/str, shape (K,)
        Class radii (length), distinct, > 0.
    number_fraction : array_like, shape (K,)
        Number fractions, > 0; they must sum to 1 within 1e-6 (then renormalised).
    """
    from astropy import units as u  # deferred: astropy.units, 0.7 s

    if isinstance(grain_radius, (list, tuple)):
        if not grain_radius:
            raise InputError("size_classes grain_radius must list at least one radius")
        radius = u.Quantity([as_quantity("size_classes grain_radius", r, "m", scalar=True)
                             for r in grain_radius])
    else:
        radius = as_quantity("size_classes grain_radius", grain_radius, "m")
    radius = np.atleast_1d(radius.to(u.m))
    x = check_array("size_classes number_fraction", number_fraction, low=0.0,
                    low_inclusive=False)
    x = np.atleast_1d(x)
    if radius.ndim != 1 or x.ndim != 1 or radius.size != x.size:
        raise InputError(f"size_classes: grain_radius ({radius.size}) and number_fraction "
                         f"({x.size}) must be 1-D lists of the same length")
    if not (1 <= x.size <= MAX_CLASSES):
        raise InputError(f"size_classes: 1 to {MAX_CLASSES} classes, got {x.size}")
    if abs(float(x.sum()) - 1.0) > 1e-6:
        raise InputError(f"size_classes number_fraction must sum to 1, got {x.sum():.8g}")
    r = radius.to_value(u.m)
    if np.any(r <= 0) or not np.all(np.isfinite(r)):
        raise InputError("size_classes grain_radius must be finite and > 0")
    order = np.argsort(r, kind="stable")
    if np.any(np.diff(r[order]) <= 0):
        raise InputError("size_classes grain_radius: two classes have the same radius "
                         "(merge them)")
    x = x[order]
    if np.any(x < MIN_FRACTION):
        raise InputError(f"size_classes number_fraction must each be >= {MIN_FRACTION:g}")
    return SizeClasses(radius[order], x / x.sum(), None)


def as_size_classes(size_classes_: Any = None, size_distribution: Any = None) -> SizeClasses:
    """The :class:`SizeClasses` of a ``size_classes`` table (``grain_radius``,
    ``number_fraction``) or a ``size_distribution`` table (``kind = "power"``, ``q``,
    ``r_min``, ``r_max``, ``classes``); exactly one of the two."""
    if (size_classes_ is None) == (size_distribution is None):
        raise InputError("give exactly one of size_classes and size_distribution")
    if isinstance(size_classes_, SizeClasses):
        return size_classes_
    if size_classes_ is not None:
        if not isinstance(size_classes_, dict):
            raise InputError("size_classes must be a table {grain_radius = [...], "
                             f"number_fraction = [...]}}, got {size_classes_!r}")
        extra = sorted(set(size_classes_) - {"grain_radius", "number_fraction"})
        missing = sorted({"grain_radius", "number_fraction"} - set(size_classes_))
        if extra or missing:
            raise InputError(f"size_classes needs exactly the keys grain_radius and "
                             f"number_fraction ({'unknown ' + repr(extra[0]) if extra else ''}"
                             f"{'missing ' + repr(missing[0]) if missing else ''})")
        return size_classes(size_classes_["grain_radius"], size_classes_["number_fraction"])
    if not isinstance(size_distribution, dict):
        raise InputError("size_distribution must be a table {kind = \"power\", q = 3.5, "
                         f"r_min = ..., r_max = ..., classes = 5}}, got {size_distribution!r}")
    keys = {"kind", "q", "r_min", "r_max", "classes"}
    extra = sorted(set(size_distribution) - keys)
    missing = sorted(keys - set(size_distribution))
    if extra:
        raise InputError(f"size_distribution: unknown key {extra[0]!r}; allowed: "
                         f"{', '.join(sorted(keys))}")
    if missing:
        raise InputError(f"size_distribution needs {', '.join(missing)}")
    if size_distribution["kind"] != "power":
        raise InputError(f"size_distribution kind must be \"power\", got "
                         f"{size_distribution['kind']!r}")
    return power_law_classes(size_distribution["q"], size_distribution["r_min"],
                             size_distribution["r_max"], size_distribution["classes"])


__all__ = ["SizeClasses", "power_law_fractions", "power_law_classes", "size_classes",
           "as_size_classes", "MAX_CLASSES", "Q_RANGE"]
