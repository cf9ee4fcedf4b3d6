"""Restitution laws ``eps(v)`` as they were measured, with units (``docs/theory.md``,
"Restitution laws").

Every law here is a one-scale law ``eps = f(v / v_c)`` of the normal relative speed ``v``
(or has no scale at all).  With ``z = v / v_c`` and ``x = z^(1/5)`` the law becomes an
ordinary ``restitution=`` callable of the package's dimensionless argument ``x``, and the gas
of temperature ``T0`` (per unit mass, m2/s2) is the gas of the models at

    delta_eff = (sqrt(T0) / v_c)^(1/5),      theta0 = sqrt(2 T0) / v_c = sqrt(2) delta_eff^5,

so ``evolve(t, delta_eff, restitution=law.restitution())``, the closures and the simulation
solve that law's gas exactly (no approximation is made in the mapping).  The viscoelastic
law is the case ``v_c = (A alpha^(2/5))^(-5)``, ``f(z) = exact(z^(1/5))``.

Laws
----
:class:`Viscoelastic`
    ``eps = exact(A alpha^(2/5) v^(1/5))`` (:func:`granular_dating.physics.restitution.exact`).
:class:`Constant`
    ``eps`` independent of ``v`` (no scale: Haff's gas).
:class:`PowerLaw`
    ``eps = min(1, (v / v_c)^(-p))``, the form Bridges, Hatzes & Lin (Nature 309, 333
    (1984)) measured on frost-covered ice (``p = 0.234``, ``v_c = 0.0077 cm/s``).
:class:`Exponential`
    ``eps = eps0 exp(-v / v_c)``: the exponential law with which Hatzes, Bridges & Lin (MNRAS
    231, 1091 (1988)) fitted frost-free ice (their abstract: "well fitted by an exponential
    law").  Their fitted constants were not available to this package; no preset uses it.
:class:`Tabulated`
    Measured pairs ``(v_i, eps_i)``, monotone (PCHIP) interpolation in ``ln v``; ``eps(v)``
    refuses speeds outside the table, the hot path (``shape``) holds the end values.

Plain floats in the hot path (``shape``, ``restitution()``), astropy Quantities at the edge
(``eps(v)``, ``scale``, ``delta(T0)``).  Bad laws are refused with one-line
:class:`~granular_dating.base.validation.InputError` messages naming the parameter and the range.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np
from astropy import units as _units
from scipy.interpolate import PchipInterpolator

from ..base.validation import InputError, as_quantity, as_temperature, check_scalar
from . import restitution as _restitution
from .constants import A_ALPHA25_UNIT

logger = logging.getLogger(__name__)

#: Kinds of law, the ``kind`` of each class.
KINDS: tuple[str, ...] = ("viscoelastic", "constant", "power", "exponential", "tabulated")

#: The unit speed that is the scale of a tabulated law (m/s).
TABULATED_SCALE_M_S: float = 1.0

#: Largest ``delta' = delta_eff (2 T/T0)^(1/10)`` for which the collision moments of the
#: measured laws (power, exponential, tabulated, constant) are computed and tabulated
#: (:mod:`granular_dating.physics.moments`, :mod:`granular_dating.kinetics.closure`).
#: ``delta' = 4`` is ``theta0 = sqrt(2) (4 / 2^(1/10))^5 = 1024``; at the thermal speed the
#: Bridges ice law is then ``eps ~ 0.2``, far beyond any validated kinetic model, so the
#: limit refuses nothing a model can describe.
LAW_DELTA_PRIME_MAX: float = 4.0


def _u() -> Any:
    return _units


def _speed(name: str, value: Any, *, positive: bool = True) -> Any:
    """A speed Quantity in m/s (strings like ``"0.0077 cm/s"`` accepted; bare numbers refused)."""
    return as_quantity(name, value, "m / s", positive=positive)


def _scalar_speed(name: str, value: Any) -> float:
    q = as_quantity(name, value, "m / s", positive=True, scalar=True)
    return float(q.value)


def _plain_temperature(T0: Any) -> float:
    """``T0`` in m2/s2 as a float (Quantity in m2/s2 or a speed dispersion, or a float)."""
    u = _u()
    if isinstance(T0, u.Quantity | str):
        t = as_temperature("initial_temperature", T0)
        return float(np.asarray(t.to_value(u.m**2 / u.s**2)).reshape(()))
    return check_scalar("initial_temperature", T0, low=0.0, low_inclusive=False)


def _fmt(value: float, unit: str = "") -> str:
    text = repr(float(value))
    return f"{text} {unit}" if unit else text


# ----------------------------------------------------------------------------- shapes (hot path)
@dataclass(frozen=True)
class ViscoelasticShape:
    """``x -> exact(x)`` (a picklable, hashable restitution callable)."""

    breaks_x: tuple[float, ...] = ()

    def __call__(self, x: Any) -> Any:
        return _restitution.exact(x)


@dataclass(frozen=True)
class ConstantShape:
    """``x -> eps`` for every ``x``; ``value`` is the constant (used as Haff's ``eps``)."""

    value: float
    breaks_x: tuple[float, ...] = ()
    delta_prime_max: float = LAW_DELTA_PRIME_MAX

    def __call__(self, x: Any) -> Any:
        xa = np.asarray(x, dtype=float)
        out = np.full(xa.shape, self.value)
        return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class PowerShape:
    """``x -> min(1, x^(-5 p))`` = ``min(1, z^(-p))`` with ``z = x^5``; kink at ``x = 1``."""

    exponent: float
    breaks_x: tuple[float, ...] = (1.0,)
    delta_prime_max: float = LAW_DELTA_PRIME_MAX

    def __call__(self, x: Any) -> Any:
        xa = np.asarray(x, dtype=float)
        out = np.maximum(xa, 1.0) ** (-5.0 * self.exponent)
        return float(out) if out.ndim == 0 else out


#: Points in ``x`` where the quadrature of an exponential law is split: ``eps0 exp(-x^5)``
#: falls from ``eps0`` to ``~0`` between ``x ~ 0.5`` and ``x ~ 1.5``; splitting there keeps
#: Gauss-Legendre accurate when that fall is narrow in ``y = s^(1/5)`` (large ``delta'``).
_EXP_BREAKS_X: tuple[float, ...] = (0.5, 0.8, 1.0, 1.2, 1.5)


@dataclass(frozen=True)
class ExponentialShape:
    """``x -> eps0 exp(-x^5)`` = ``eps0 exp(-z)``."""

    eps0: float
    breaks_x: tuple[float, ...] = _EXP_BREAKS_X
    delta_prime_max: float = LAW_DELTA_PRIME_MAX

    def __call__(self, x: Any) -> Any:
        xa = np.asarray(x, dtype=float)
        out = self.eps0 * np.exp(-(xa**5))
        return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class TabulatedShape:
    """PCHIP interpolation of ``eps`` in ``ln z`` between the nodes ``z_i`` (end values held).

    The interpolant is a cubic between nodes; ``breaks_x = z_i^(1/5)`` tell the quadrature
    where its derivatives jump.
    """

    z: tuple[float, ...]
    eps: tuple[float, ...]
    delta_prime_max: float = LAW_DELTA_PRIME_MAX

    @property
    def breaks_x(self) -> tuple[float, ...]:
        return tuple(float(v) ** 0.2 for v in self.z)

    @cached_property
    def _interp(self) -> Any:
        return PchipInterpolator(np.log(np.asarray(self.z)), np.asarray(self.eps))

    def shape_z(self, z: Any) -> np.ndarray:
        za = np.asarray(z, dtype=float)
        lo, hi = math.log(self.z[0]), math.log(self.z[-1])
        with np.errstate(divide="ignore"):
            lz = np.clip(np.log(np.maximum(za, 0.0)), lo, hi)
        return np.clip(self._interp(lz), 1e-300, 1.0)

    def __call__(self, x: Any) -> Any:
        xa = np.asarray(x, dtype=float)
        out = self.shape_z(xa**5)
        return float(out) if out.ndim == 0 else out

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("_interp", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)


# ----------------------------------------------------------------------------- laws
class _LawBase:
    """Shared methods of the laws (``scale`` in m/s is ``_v_c``; ``None`` for no scale)."""

    kind: str = ""
    free_scale: bool = False
    kink_z: float | None = None
    source: str = ""
    _speed_range: tuple[float, float] | None = None

    # -- scale ----------------------------------------------------------------------
    def _scale_m_s(self) -> float | None:
        raise NotImplementedError

    @property
    def scale(self) -> Any:
        """The scale ``v_c`` (Quantity in m/s), or None for a law without scale."""
        v = self._scale_m_s()
        return None if v is None else v * _u().m / _u().s

    def _set_range(self, speed_range: Any) -> None:
        rng = _check_range(speed_range)
        object.__setattr__(self, "_speed_range", rng)
        if rng is not None:
            u = _u()
            object.__setattr__(self, "speed_range", (rng[0] * u.m / u.s, rng[1] * u.m / u.s))

    def _key(self) -> str:
        return json.dumps(self.record(), sort_keys=True)

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and self._key() == other._key()  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((type(self).__name__, self._key()))

    # -- hot path -------------------------------------------------------------------
    def shape(self, z: Any) -> np.ndarray:
        """``eps`` at ``z = v / v_c`` (plain floats, vectorised)."""
        raise NotImplementedError

    def restitution(self) -> Any:
        """The ``restitution=`` callable ``x -> eps`` with ``z = x^5`` (picklable, hashable)."""
        raise NotImplementedError

    # -- edge -----------------------------------------------------------------------
    def eps(self, v: Any) -> np.ndarray:
        """Restitution coefficient at the normal impact speed(s) ``v`` (Quantity, >= 0)."""
        q = _speed("v", v, positive=False)
        vs = np.asarray(q.value, dtype=float)
        vc = self._scale_m_s()
        z = vs if vc is None else vs / vc
        return np.asarray(self.shape(z), dtype=float)

    def delta(self, T0: Any) -> float:
        """``delta_eff = (sqrt(T0) / v_c)^(1/5)`` (dimensionless) for ``T0`` (m2/s2).

        A law without scale (:class:`Constant`) has no ``delta``: refused.
        """
        vc = self._scale_m_s()
        if vc is None:
            raise InputError(f"a {self.kind} restitution law has no scale, hence no delta_eff")
        return (math.sqrt(_plain_temperature(T0)) / vc) ** 0.2

    def theta0(self, T0: Any) -> float:
        """``theta0 = sqrt(2 T0) / v_c`` (dimensionless) for ``T0`` (m2/s2)."""
        vc = self._scale_m_s()
        if vc is None:
            raise InputError(f"a {self.kind} restitution law has no scale, hence no theta0")
        return math.sqrt(2.0 * _plain_temperature(T0)) / vc

    def with_scale(self, v_c: Any) -> Any:
        """The same law with another scale ``v_c`` (Quantity, > 0)."""
        raise InputError(f"a {self.kind} restitution law has no free scale to change")

    def _record_common(self, params: dict[str, Any]) -> dict[str, Any]:
        rec: dict[str, Any] = {"kind": self.kind, **params}
        if self._speed_range is not None:
            rec["speed_range"] = [_fmt(v, "m / s") for v in self._speed_range]
        rec["source"] = self.source
        return rec

    def record(self) -> dict[str, Any]:
        """JSON-able description: kind, parameters as ``"value unit"`` strings, source."""
        raise NotImplementedError


def _check_range(speed_range: Any) -> tuple[float, float] | None:
    if speed_range is None:
        return None
    if isinstance(speed_range, tuple | list) and len(speed_range) == 2:
        lo = _scalar_speed("speed_range[0]", speed_range[0])
        hi = _scalar_speed("speed_range[1]", speed_range[1])
        if lo < hi:
            return (lo, hi)
    raise InputError("speed_range: must be two speeds (low, high) with low < high, e.g. "
                     "(\"0.05 cm/s\", \"2 cm/s\")")


@dataclass(frozen=True, eq=False)
class Viscoelastic(_LawBase):
    """The viscoelastic law ``eps = exact(A alpha^(2/5) v^(1/5))``.

    Parameters
    ----------
    A_alpha25 : Quantity
        ``A alpha^(2/5)`` in ``s^(1/5) m^(-1/5)``, > 0.
    source : str
        Citation.
    speed_range : (Quantity, Quantity), optional
        Measured range of speeds of the calibration.
    """

    A_alpha25: Any
    source: str = "viscoelastic spheres, Brilliantov & Poeschel, LNP (2001), eq. (2)"
    speed_range: Any = None

    kind = "viscoelastic"
    free_scale = True
    kink_z = None

    def __post_init__(self) -> None:
        u = _u()
        q = as_quantity("A_alpha25", self.A_alpha25, (u.s / u.m) ** 0.2, positive=True,
                        scalar=True)
        object.__setattr__(self, "A_alpha25", q)
        self._set_range(self.speed_range)

    @classmethod
    def from_material(cls, material: Any, grain_radius: Any) -> Viscoelastic:
        """The law of identical grains of radius ``grain_radius`` of ``material``.

        Parameters
        ----------
        material : Material
            A :class:`granular_dating.cloud.materials.Material` with a dissipative constant.
        grain_radius : Quantity
            Grain radius (length).
        """
        a25 = material.A_alpha25(grain_radius)
        src = material.sources.get("dissipative_constant", "A as given")
        return cls(a25, source=f"viscoelastic law of {material.name!r}: {src}")

    @property
    def a25(self) -> float:
        """``A alpha^(2/5)`` in SI, a float."""
        return float(self.A_alpha25.value)

    def _scale_m_s(self) -> float:
        return self.a25 ** -5.0

    def shape(self, z: Any) -> np.ndarray:
        return np.asarray(_restitution.exact(np.asarray(z, dtype=float) ** 0.2), dtype=float)

    def restitution(self) -> ViscoelasticShape:
        return ViscoelasticShape()

    def delta(self, T0: Any) -> float:
        """``delta = A alpha^(2/5) T0^(1/10)``, the viscoelastic ``delta``."""
        return self.a25 * _plain_temperature(T0) ** 0.1

    def with_scale(self, v_c: Any) -> Viscoelastic:
        vc = _scalar_speed("v_c", v_c)
        u = _u()
        return replace(self, A_alpha25=vc ** -0.2 * (u.s / u.m) ** 0.2)

    def record(self) -> dict[str, Any]:
        return self._record_common({"A_alpha25": _fmt(self.a25, A_ALPHA25_UNIT),
                                    "v_c": _fmt(self._scale_m_s(), "m / s")})


@dataclass(frozen=True, eq=False)
class Constant(_LawBase):
    """A constant restitution coefficient ``eps`` in (0, 1] (no scale: Haff's gas)."""

    value: float
    source: str = "constant restitution coefficient"
    speed_range: Any = None

    kind = "constant"
    free_scale = False
    kink_z = None

    def __post_init__(self) -> None:
        e = check_scalar("eps", self.value, low=0.0, high=1.0, low_inclusive=False)
        object.__setattr__(self, "value", e)
        self._set_range(self.speed_range)

    def _scale_m_s(self) -> None:
        return None

    def shape(self, z: Any) -> np.ndarray:
        return np.full(np.shape(z), self.value)

    def restitution(self) -> ConstantShape:
        return ConstantShape(self.value)

    def record(self) -> dict[str, Any]:
        return self._record_common({"eps": _fmt(self.value)})


@dataclass(frozen=True, eq=False)
class PowerLaw(_LawBase):
    """``eps = min(1, (v / v_c)^(-exponent))``.

    Parameters
    ----------
    exponent : float
        ``p > 0`` (dimensionless; Bridges et al. 1984: 0.234).
    v_c : Quantity
        Speed below which collisions are elastic (> 0; Bridges et al. 1984: 0.0077 cm/s).
    """

    exponent: float
    v_c: Any
    source: str = "power law eps = min(1, (v/v_c)^-p)"
    speed_range: Any = None

    kind = "power"
    free_scale = True
    kink_z = 1.0

    def __post_init__(self) -> None:
        p = check_scalar("exponent", self.exponent, low=0.0, low_inclusive=False, high=50.0)
        object.__setattr__(self, "exponent", p)
        object.__setattr__(self, "v_c", as_quantity("v_c", self.v_c, "m / s", scalar=True))
        self._set_range(self.speed_range)

    def _scale_m_s(self) -> float:
        return float(self.v_c.value)

    def shape(self, z: Any) -> np.ndarray:
        za = np.asarray(z, dtype=float)
        return np.maximum(za, 1.0) ** (-self.exponent)

    def restitution(self) -> PowerShape:
        return PowerShape(self.exponent)

    def with_scale(self, v_c: Any) -> PowerLaw:
        return replace(self, v_c=v_c)

    def record(self) -> dict[str, Any]:
        return self._record_common({"exponent": _fmt(self.exponent),
                                    "v_c": _fmt(self._scale_m_s(), "m / s")})


@dataclass(frozen=True, eq=False)
class Exponential(_LawBase):
    """``eps = eps0 exp(-v / v_c)`` (the exponential form of Hatzes, Bridges & Lin 1988).

    Parameters
    ----------
    eps0 : float
        Restitution at vanishing speed, in (0, 1].
    v_c : Quantity
        e-folding speed (> 0).
    """

    eps0: float
    v_c: Any
    source: str = ("exponential law eps = eps0 exp(-v/v_c), the form fitted to frost-free ice "
                   "by Hatzes, Bridges & Lin, MNRAS 231, 1091 (1988)")
    speed_range: Any = None

    kind = "exponential"
    free_scale = True
    kink_z = None

    def __post_init__(self) -> None:
        e = check_scalar("eps0", self.eps0, low=0.0, high=1.0, low_inclusive=False)
        object.__setattr__(self, "eps0", e)
        object.__setattr__(self, "v_c", as_quantity("v_c", self.v_c, "m / s", scalar=True))
        self._set_range(self.speed_range)

    def _scale_m_s(self) -> float:
        return float(self.v_c.value)

    def shape(self, z: Any) -> np.ndarray:
        return self.eps0 * np.exp(-np.asarray(z, dtype=float))

    def restitution(self) -> ExponentialShape:
        return ExponentialShape(self.eps0)

    def with_scale(self, v_c: Any) -> Exponential:
        return replace(self, v_c=v_c)

    def record(self) -> dict[str, Any]:
        return self._record_common({"eps0": _fmt(self.eps0),
                                    "v_c": _fmt(self._scale_m_s(), "m / s")})


@dataclass(frozen=True, eq=False)
class Tabulated(_LawBase):
    """A measured table ``(v_i, eps_i)``, monotone interpolation (PCHIP in ``ln v``).

    ``eps(v)`` refuses speeds outside ``[v_1, v_n]``; the hot path (``shape``, used by the
    models, whose Maxwellian reaches all speeds) holds ``eps_1`` below ``v_1`` and ``eps_n``
    above ``v_n``.  The scale is the unit speed 1 m/s (``free_scale`` is False): the family of
    gases is indexed by ``T0`` itself.

    Parameters
    ----------
    v : Quantity
        At least two strictly increasing speeds (> 0).
    eps : array_like
        Restitution coefficients in (0, 1], monotone in ``v`` (non-increasing or
        non-decreasing).
    """

    v: Any
    eps_values: Any
    source: str = "tabulated measurement"

    kind = "tabulated"
    free_scale = False
    kink_z = None

    def __post_init__(self) -> None:
        q = _speed("v", self.v)
        vs = tuple(float(a) for a in np.atleast_1d(q.value).ravel())
        try:
            es = tuple(float(a) for a in np.atleast_1d(np.asarray(self.eps_values, float)).ravel())
        except (TypeError, ValueError):
            raise InputError("eps: must be numbers in (0, 1]") from None
        if len(vs) < 2 or len(vs) != len(es):
            raise InputError(f"v, eps: need at least two (v, eps) pairs of equal length, got "
                             f"{len(vs)} speeds and {len(es)} values")
        if any(b <= a for a, b in zip(vs, vs[1:], strict=False)):
            raise InputError("v: the speeds of a tabulated law must be strictly increasing")
        if any(not (0.0 < e <= 1.0) for e in es):
            raise InputError("eps: every tabulated eps must be in (0, 1]")
        d = np.diff(es)
        if np.any(d > 0) and np.any(d < 0):
            raise InputError("eps: the tabulated eps must be monotone in v (non-increasing or "
                             "non-decreasing)")
        object.__setattr__(self, "v", vs)
        object.__setattr__(self, "eps_values", es)
        u = _u()
        self._set_range((vs[0] * u.m / u.s, vs[-1] * u.m / u.s))
        object.__setattr__(self, "_shape_obj", TabulatedShape(
            tuple(v / TABULATED_SCALE_M_S for v in vs), es))

    def _scale_m_s(self) -> float:
        return TABULATED_SCALE_M_S

    def _shape(self) -> TabulatedShape:
        return self._shape_obj  # type: ignore[attr-defined]

    def shape(self, z: Any) -> np.ndarray:
        return self._shape().shape_z(z)

    def eps(self, v: Any) -> np.ndarray:
        q = _speed("v", v, positive=False)
        vs = np.asarray(q.value, dtype=float)
        if np.any(vs < self.v[0]) or np.any(vs > self.v[-1]):
            raise InputError(f"v: a tabulated law is known only in [{self.v[0]:g}, "
                             f"{self.v[-1]:g}] m/s (no extrapolation), got "
                             f"{vs.min():g}..{vs.max():g} m/s")
        return np.asarray(self.shape(vs / TABULATED_SCALE_M_S), dtype=float)

    def restitution(self) -> TabulatedShape:
        return self._shape()

    def record(self) -> dict[str, Any]:
        return self._record_common({"v": [_fmt(v, "m / s") for v in self.v],
                                    "eps": [_fmt(e) for e in self.eps_values]})


Law = Viscoelastic | Constant | PowerLaw | Exponential | Tabulated

#: Law classes by kind.
LAW_CLASSES: dict[str, type] = {
    "viscoelastic": Viscoelastic,
    "constant": Constant,
    "power": PowerLaw,
    "exponential": Exponential,
    "tabulated": Tabulated,
}


def is_law(obj: Any) -> bool:
    """True for a law object of this module."""
    return isinstance(obj, _LawBase)


# ----------------------------------------------------------------------------- scene files
#: Keys a scene-file law table accepts per kind (besides ``kind`` and ``source``):
#: (required, optional).
LAW_KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "viscoelastic": ((), ("A_alpha25", "v_c", "speed_range")),
    "constant": (("eps",), ("speed_range",)),
    "power": (("exponent",), ("v_c", "speed_range")),
    "exponential": (("eps0",), ("v_c", "speed_range")),
    "tabulated": (("v", "eps"), ()),
}

#: Placeholder scale (m/s) of a scene law whose ``v_c`` is not given: the fit samples the
#: scale (parameter ``law_scale``); :attr:`SceneLaw.scale_given` is False.
PLACEHOLDER_SCALE_M_S: float = 1.0


@dataclass(frozen=True)
class SceneLaw:
    """A law read from a scene file, and whether the file fixed its scale.

    Attributes
    ----------
    law : Law
        The law (with :data:`PLACEHOLDER_SCALE_M_S` as its scale when none was given).
    scale_given : bool
        False when the file gave no scale (``v_c`` / ``A_alpha25``) for a law with a free
        scale: then the scale is to be sampled (``law_scale``, m/s, log-scaled).
    """

    law: Any
    scale_given: bool

    def record(self) -> dict[str, Any]:
        rec = self.law.record()
        if not self.scale_given:
            rec["v_c"] = "sampled"
            rec.pop("A_alpha25", None)
        rec["scale_given"] = self.scale_given
        return rec


def law_from_table(table: Any, where: str = "[material] law") -> SceneLaw:
    """The law of a scene file's inline table, e.g. ``{kind = "power", exponent = 0.234,
    v_c = "0.0077 cm/s"}``.

    Speeds are strings with units (``"0.0077 cm/s"``); ``A_alpha25`` a string in
    ``s(1/5) / m(1/5)``.  Without ``v_c`` (or ``A_alpha25``) a power, exponential or
    viscoelastic law gets the placeholder scale and ``scale_given = False``.

    Returns
    -------
    SceneLaw
    """
    if not isinstance(table, dict):
        raise InputError(f"{where}: must be a table like {{kind = \"power\", exponent = 0.234, "
                         f"v_c = \"0.0077 cm/s\"}}, got {table!r}")
    kind = table.get("kind")
    if kind not in LAW_KEYS:
        raise InputError(f"{where}: kind must be one of {', '.join(KINDS)}, got {kind!r}")
    required, optional = LAW_KEYS[kind]
    known = ("kind", "source") + required + optional
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(unknown)} for kind {kind!r}; "
                         f"known: {', '.join(known)}")
    missing = [k for k in required if k not in table]
    if missing:
        raise InputError(f"{where}: kind {kind!r} needs {', '.join(missing)}")
    extra: dict[str, Any] = {}
    if "source" in table:
        if not isinstance(table["source"], str):
            raise InputError(f"{where}: source must be a string")
        extra["source"] = table["source"]

    def num(key: str) -> float:
        val = table[key]
        if isinstance(val, bool) or not isinstance(val, int | float):
            raise InputError(f"{where}: {key} must be a number, got {val!r}")
        return float(val)

    def speed(key: str) -> Any:
        val = table[key]
        try:
            if isinstance(val, list):
                u = _u()
                return u.Quantity([_speed(f"{key}[{i}]", a, positive=False).value
                                   for i, a in enumerate(val)], u.m / u.s)
            return _speed(key, val)
        except InputError as err:
            raise InputError(f"{where}: {err}") from None

    try:
        if "speed_range" in table:
            extra["speed_range"] = tuple(table["speed_range"]) if isinstance(
                table["speed_range"], list) else table["speed_range"]
        if kind == "constant":
            return SceneLaw(Constant(num("eps"), **extra), True)
        if kind == "tabulated":
            return SceneLaw(Tabulated(speed("v"), table["eps"], **extra), True)
        given = "v_c" in table or "A_alpha25" in table
        u = _u()
        if kind == "viscoelastic":
            if "v_c" in table and "A_alpha25" in table:
                raise InputError("give either A_alpha25 or v_c, not both")
            if "A_alpha25" in table:
                a25 = as_quantity("A_alpha25", table["A_alpha25"], (u.s / u.m) ** 0.2)
            else:
                vc = speed("v_c").value if "v_c" in table else PLACEHOLDER_SCALE_M_S
                a25 = float(vc) ** -0.2 * (u.s / u.m) ** 0.2
            return SceneLaw(Viscoelastic(a25, **extra), given)
        vc = speed("v_c") if "v_c" in table else PLACEHOLDER_SCALE_M_S * u.m / u.s
        if kind == "power":
            return SceneLaw(PowerLaw(num("exponent"), vc, **extra), given)
        return SceneLaw(Exponential(num("eps0"), vc, **extra), given)
    except InputError as err:
        msg = str(err)
        raise InputError(msg if msg.startswith(where) else f"{where}: {msg}") from None


def law_from_record(record: dict[str, Any]) -> Any:
    """Rebuild a law from :meth:`record` (the summary.json material record)."""
    table = {k: v for k, v in record.items()
             if k not in ("speed_range", "scale_given") and v != "sampled"}
    for key in ("exponent", "eps0", "eps"):
        if key in table:
            val = table[key]
            table[key] = [float(a) for a in val] if isinstance(val, list) else float(val)
    if record.get("kind") == "viscoelastic":
        table.pop("v_c", None)
    if "speed_range" in record and record.get("kind") != "tabulated":
        table["speed_range"] = list(record["speed_range"])
    return law_from_table(table, where="law record").law


# ----------------------------------------------------------------------------- measured laws
def bridges1984_frost() -> PowerLaw:
    """Frost-covered ice, Bridges, Hatzes & Lin, Nature 309, 333 (1984).

    ``eps = (v / 0.0077 cm/s)^(-0.234)`` (``eps = 1`` below ``v_c``), over the speeds of the
    calibration of the ``water_ice`` preset (0.05-2 cm/s; ``docs/materials.md``).
    """
    u = _u()
    return PowerLaw(0.234, 0.0077 * u.cm / u.s,
                    source="frost-covered ice, Bridges, Hatzes & Lin, Nature 309, 333 (1984): "
                    "eps = (v / 0.0077 cm/s)^-0.234",
                    speed_range=(0.05 * u.cm / u.s, 2.0 * u.cm / u.s))


def durda2011_granite() -> Constant:
    """1-m granite spheres, Durda et al., Icarus 211, 849 (2011): ``eps = 0.83 +- 0.06``,
    no trend with speed, impacts up to 1.5 m/s (range 0.3-1.5 m/s as calibrated)."""
    u = _u()
    return Constant(0.83, source="1-m granite spheres, Durda et al., Icarus 211, 849 (2011): "
                    "eps = 0.83 +- 0.06, no trend with speed",
                    speed_range=(0.3 * u.m / u.s, 1.5 * u.m / u.s))


def foerster1994_glass() -> Constant:
    """Soda-lime glass spheres, Foerster, Louge, Chang & Allia, Phys. Fluids 6, 1108 (1994):
    ``eps = 0.97 +- 0.01``, no clear trend (0.5-2 m/s as calibrated)."""
    u = _u()
    return Constant(0.97, source="3-mm soda-lime glass spheres, Foerster, Louge, Chang & Allia, "
                    "Phys. Fluids 6, 1108 (1994): eps = 0.97 +- 0.01",
                    speed_range=(0.5 * u.m / u.s, 2.0 * u.m / u.s))


__all__ = [
    "KINDS",
    "LAW_CLASSES",
    "LAW_DELTA_PRIME_MAX",
    "LAW_KEYS",
    "PLACEHOLDER_SCALE_M_S",
    "TABULATED_SCALE_M_S",
    "Constant",
    "ConstantShape",
    "Exponential",
    "ExponentialShape",
    "Law",
    "PowerLaw",
    "PowerShape",
    "SceneLaw",
    "Tabulated",
    "TabulatedShape",
    "Viscoelastic",
    "ViscoelasticShape",
    "bridges1984_frost",
    "durda2011_granite",
    "foerster1994_glass",
    "is_law",
    "law_from_record",
    "law_from_table",
]
