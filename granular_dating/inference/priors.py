"""Prior distributions of the sampled parameters of a dating fit.

Four families, each carrying the parameter's ``name``, its ``unit`` (an astropy unit;
dimensionless allowed) and a plain-text ``label`` for axes:

* :class:`Uniform` ``(low, high)``;
* :class:`LogUniform` ``(low, high)``, density ``1 / (x log(high/low))``, ``0 < low``;
* :class:`Normal` ``(mu, sigma)``;
* :class:`TruncatedNormal` ``(mu, sigma, low, high)`` (either bound may be infinite).

All numbers are plain floats in the prior's ``unit``; :meth:`Prior.logpdf` is vectorised and
returns ``-inf`` (never NaN) outside the support or for NaN input.  A :class:`PriorSet` is
the ordered collection of the sampled parameters; :func:`default_priors` gives the
documented defaults (``docs/formats.md``), :func:`from_spec` reads a scene-file entry.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, ClassVar

import astropy.units as u
import numpy as np
from scipy import special

from ..base.validation import InputError, as_quantity, as_unit, conversion_error
from .parameters import LABELS, SAMPLED

if TYPE_CHECKING:
    from ..observations import Observations

#: Canonical order of the sampled parameters.
PARAMETERS: tuple[str, ...] = SAMPLED

#: Default prior ranges (see :func:`default_priors`).
IMPACT_WINDOWS_BEFORE: float = 1000.0
DELTA_RANGE: tuple[float, float] = (1e-4, 0.3)
#: Default prior of the size index ``q`` of a polydisperse fit (``dN/dR ~ R^-q``): uniform on
#: this range (the DART ejecta have q = 2.7 - 4.2, Kim & Jewitt 2023; docs/mixtures.md).
Q_PRIOR_RANGE: tuple[float, float] = (2.0, 5.0)
TAU_C0_WINDOWS: tuple[float, float] = (1e-5, 1e2)
T0_OVER_TMAX: tuple[float, float] = (0.5, 1e6)

_SQRT2 = math.sqrt(2.0)
_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


def _unit(unit: Any) -> u.UnitBase:
    """A prior's unit (None: dimensionless), through :func:`base.validation.as_unit`."""
    if unit is None:
        return u.dimensionless_unscaled
    return as_unit("prior unit", unit, None)


def _fmt(x: float, unit: u.UnitBase) -> Any:
    """A number in ``unit`` as it appears in a scene file (a string with its unit)."""
    if unit == u.dimensionless_unscaled:
        return float(x)
    text = unit.to_string()
    return f"{float(x)!r} {text}"


class Prior(ABC):
    """Base class of the prior distributions (one parameter, plain floats in ``unit``).

    Attributes
    ----------
    name : str
        The parameter's name (e.g. ``"impact_time"``).
    unit : astropy.units.UnitBase
        Unit of the parameter's values (dimensionless allowed).
    label : str
        Plain-text label for axes, e.g. ``"impact time"``.
    """

    dist: ClassVar[str]
    name: str
    unit: u.UnitBase
    label: str

    def _init_common(self) -> None:
        object.__setattr__(self, "unit", _unit(self.unit))
        if not self.label:
            object.__setattr__(self, "label", LABELS.get(self.name, self.name))

    @abstractmethod
    def _logpdf_inside(self, x: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def ppf(self, q: Any) -> np.ndarray:
        """Quantile function: the value below which a fraction ``q`` (in [0, 1]) lies."""

    @property
    @abstractmethod
    def support(self) -> tuple[float, float]:
        """``(low, high)`` of the support (closed; may be infinite)."""

    @abstractmethod
    def _params(self) -> dict[str, float]:
        """The distribution's parameters in ``unit`` (keys of the scene file)."""

    def logpdf(self, x: Any) -> np.ndarray:
        """Log density at ``x`` (plain floats in ``unit``); ``-inf`` outside the support.

        Vectorised over any shape; NaN input gives ``-inf``, never NaN.
        """
        x = np.asarray(x, dtype=float)
        lo, hi = self.support
        inside = (x >= lo) & (x <= hi)  # False for NaN
        out = np.full(x.shape, -np.inf)
        if np.any(inside):
            with np.errstate(over="ignore", invalid="ignore"):  # |z| -> inf gives -inf
                vals = self._logpdf_inside(x[inside])
            out[inside] = np.where(np.isnan(vals), -np.inf, vals)
        return out if out.ndim else out[()]

    def sample(self, rng: np.random.Generator, size: Any = None) -> np.ndarray:
        """Draw ``size`` values (plain floats in ``unit``) with the generator ``rng``."""
        rng = np.random.default_rng(rng)
        return self.ppf(rng.random(size))

    def _check_q(self, q: Any) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if np.any(~((q >= 0) & (q <= 1))):
            raise InputError(f"prior {self.name}: ppf needs q in [0, 1]")
        return q

    def to_dict(self) -> dict[str, Any]:
        """The scene-file entry of this prior; :func:`from_spec` reads it back exactly."""
        d: dict[str, Any] = {"dist": self.dist}
        for key, value in self._params().items():
            if math.isinf(value):
                continue
            d[key] = _fmt(value, self.unit)
        if self.label != LABELS.get(self.name, self.name):
            d["label"] = self.label
        return d

    def in_unit(self, unit: Any) -> Prior:
        """The same prior expressed in another (linearly related) unit."""
        unit = _unit(unit)
        try:
            factor = float(self.unit.to(unit))
        except u.UnitConversionError:
            raise conversion_error(f"prior {self.name}", self.unit, unit) from None
        params = {k: v * factor for k, v in self._params().items()}
        return replace(self, unit=unit, **params)

    def __str__(self) -> str:
        ps = ", ".join(f"{k}={v:g}" for k, v in self._params().items())
        unit = f" [{self.unit}]" if self.unit != u.dimensionless_unscaled else ""
        return f"{self.name} ~ {self.dist}({ps}){unit}"


def _check_bounds(prior: Prior, low: float, high: float) -> None:
    if math.isnan(low) or math.isnan(high):
        raise InputError(f"prior {prior.name}: low and high must be numbers")
    if not low < high:
        raise InputError(f"prior {prior.name}: low must be < high, got low={low:g}, "
                         f"high={high:g}")


class _Interval:
    """The support and parameters of a prior on ``[low, high]`` (``Uniform``, ``LogUniform``)."""

    low: float
    high: float

    @property
    def support(self) -> tuple[float, float]:
        return (self.low, self.high)

    def _params(self) -> dict[str, float]:
        return {"low": self.low, "high": self.high}


@dataclass(frozen=True)
class Uniform(_Interval, Prior):
    """Uniform on ``[low, high]`` (finite, ``low < high``)."""

    low: float
    high: float
    unit: u.UnitBase = u.dimensionless_unscaled
    name: str = ""
    label: str = ""
    dist: ClassVar[str] = "uniform"

    def __post_init__(self) -> None:
        self._init_common()
        object.__setattr__(self, "low", float(self.low))
        object.__setattr__(self, "high", float(self.high))
        _check_bounds(self, self.low, self.high)
        if not (math.isfinite(self.low) and math.isfinite(self.high)):
            raise InputError(f"prior {self.name}: uniform needs finite low and high")

    def _logpdf_inside(self, x: np.ndarray) -> np.ndarray:
        return np.full(x.shape, -math.log(self.high - self.low))

    def ppf(self, q: Any) -> np.ndarray:
        q = self._check_q(q)
        return np.clip(self.low + q * (self.high - self.low), self.low, self.high)


@dataclass(frozen=True)
class LogUniform(_Interval, Prior):
    """Log-uniform (density ``1/(x log(high/low))``) on ``[low, high]``, ``0 < low < high``."""

    low: float
    high: float
    unit: u.UnitBase = u.dimensionless_unscaled
    name: str = ""
    label: str = ""
    dist: ClassVar[str] = "loguniform"

    def __post_init__(self) -> None:
        self._init_common()
        object.__setattr__(self, "low", float(self.low))
        object.__setattr__(self, "high", float(self.high))
        _check_bounds(self, self.low, self.high)
        if not self.low > 0:
            raise InputError(f"prior {self.name}: loguniform needs low > 0, got {self.low:g}")
        if not math.isfinite(self.high):
            raise InputError(f"prior {self.name}: loguniform needs a finite high")

    def _logpdf_inside(self, x: np.ndarray) -> np.ndarray:
        return -np.log(x) - math.log(math.log(self.high / self.low))

    def ppf(self, q: Any) -> np.ndarray:
        q = self._check_q(q)
        lo, hi = math.log(self.low), math.log(self.high)
        return np.clip(np.exp(lo + q * (hi - lo)), self.low, self.high)


@dataclass(frozen=True)
class Normal(Prior):
    """Normal with mean ``mu`` and standard deviation ``sigma > 0``."""

    mu: float
    sigma: float
    unit: u.UnitBase = u.dimensionless_unscaled
    name: str = ""
    label: str = ""
    dist: ClassVar[str] = "normal"

    def __post_init__(self) -> None:
        self._init_common()
        object.__setattr__(self, "mu", float(self.mu))
        object.__setattr__(self, "sigma", float(self.sigma))
        if not math.isfinite(self.mu):
            raise InputError(f"prior {self.name}: mu must be finite, got {self.mu}")
        if not (self.sigma > 0 and math.isfinite(self.sigma)):
            raise InputError(f"prior {self.name}: sigma must be > 0, got {self.sigma:g}")

    def _logpdf_inside(self, x: np.ndarray) -> np.ndarray:
        z = (x - self.mu) / self.sigma
        return -0.5 * z * z - math.log(self.sigma) - _LOG_SQRT_2PI

    def ppf(self, q: Any) -> np.ndarray:
        q = self._check_q(q)
        return self.mu + self.sigma * special.ndtri(q)

    @property
    def support(self) -> tuple[float, float]:
        return (-math.inf, math.inf)

    def _params(self) -> dict[str, float]:
        return {"mu": self.mu, "sigma": self.sigma}


def _log_diff_exp(a: float, b: float) -> float:
    """``log(exp(a) - exp(b))`` for ``a > b``."""
    return a + math.log1p(-math.exp(b - a))


@dataclass(frozen=True)
class TruncatedNormal(Prior):
    """Normal ``(mu, sigma)`` truncated to ``[low, high]`` (either may be infinite).

    Numerically stable far in the tails (the truncation interval may lie many sigma from
    ``mu``): uses ``log_ndtr`` on the side of the interval away from the mean.
    """

    mu: float
    sigma: float
    low: float = -math.inf
    high: float = math.inf
    unit: u.UnitBase = u.dimensionless_unscaled
    name: str = ""
    label: str = ""
    dist: ClassVar[str] = "truncnormal"
    _log_z: float = field(init=False, repr=False, compare=False, default=0.0)

    def __post_init__(self) -> None:
        self._init_common()
        for k in ("mu", "sigma", "low", "high"):
            object.__setattr__(self, k, float(getattr(self, k)))
        if not math.isfinite(self.mu):
            raise InputError(f"prior {self.name}: mu must be finite, got {self.mu}")
        if not (self.sigma > 0 and math.isfinite(self.sigma)):
            raise InputError(f"prior {self.name}: sigma must be > 0, got {self.sigma:g}")
        _check_bounds(self, self.low, self.high)
        a, b = self._ab()
        if a > 0:  # mirror into the lower tail where log_ndtr is accurate
            log_z = _log_diff_exp(float(special.log_ndtr(-a)), float(special.log_ndtr(-b)))
        else:
            log_z = _log_diff_exp(float(special.log_ndtr(b)), float(special.log_ndtr(a)))
        if not math.isfinite(log_z):
            raise InputError(f"prior {self.name}: truncation [{self.low:g}, {self.high:g}] "
                             f"holds no probability of normal({self.mu:g}, {self.sigma:g})")
        object.__setattr__(self, "_log_z", log_z)

    def _ab(self) -> tuple[float, float]:
        return (self.low - self.mu) / self.sigma, (self.high - self.mu) / self.sigma

    def _logpdf_inside(self, x: np.ndarray) -> np.ndarray:
        z = (x - self.mu) / self.sigma
        return -0.5 * z * z - math.log(self.sigma) - _LOG_SQRT_2PI - self._log_z

    def ppf(self, q: Any) -> np.ndarray:
        q = self._check_q(q)
        a, b = self._ab()
        # z = Phi^-1((1 - q) Phi(a) + q Phi(b)), evaluated in log space (ndtri_exp) so that
        # an interval deep in a tail keeps its precision; for a > 0 mirrored to the lower tail
        sign, lo, hi = (-1.0, -a, -b) if a > 0 else (1.0, a, b)
        with np.errstate(divide="ignore"):
            log_p = np.logaddexp(np.log1p(-q) + special.log_ndtr(lo),
                                 np.log(q) + special.log_ndtr(hi))
        z = sign * special.ndtri_exp(log_p)
        return np.clip(self.mu + self.sigma * z, self.low, self.high)

    @property
    def support(self) -> tuple[float, float]:
        return (self.low, self.high)

    def _params(self) -> dict[str, float]:
        return {"mu": self.mu, "sigma": self.sigma, "low": self.low, "high": self.high}


#: ``dist`` names of the scene file -> (class, required keys, optional keys).
DISTRIBUTIONS: dict[str, tuple[type[Prior], tuple[str, ...], tuple[str, ...]]] = {
    "uniform": (Uniform, ("low", "high"), ()),
    "loguniform": (LogUniform, ("low", "high"), ()),
    "normal": (Normal, ("mu", "sigma"), ()),
    "truncnormal": (TruncatedNormal, ("mu", "sigma"), ("low", "high")),
}


def _parse_value(value: Any, key: str, where: str) -> u.Quantity:
    """A scene-file value: a quantity string, a Quantity, or a bare number (returned
    dimensionless, read later in the parameter's unit); :func:`base.validation.as_quantity`."""
    return as_quantity(f"{where}.{key}", value, u.dimensionless_unscaled, positive=None,
                       allow_inf=True, bare=True, scalar=True, convert=False)


def from_spec(name: str, spec: Any, *, unit: Any = None, where: str = "") -> Prior:
    """A prior from its scene-file entry.

    Parameters
    ----------
    name : str
        Parameter name (becomes :attr:`Prior.name`).
    spec : dict
        ``{dist = "uniform", low = "-100 yr", high = "0 yr"}``,
        ``{dist = "loguniform", low = 1e-4, high = 0.3}``, ``{dist = "normal", mu, sigma}``,
        ``{dist = "truncnormal", mu, sigma, low, high}`` (``low``/``high`` optional), and an
        optional ``label``.  Values are numbers or strings that ``astropy.units.Quantity``
        parses.
    unit : str or astropy.units.UnitBase, optional
        Unit of the parameter.  Quantities are converted to it; bare numbers are taken to be
        in it.  Without ``unit``, the unit of the first quantity given is used.
    where : str
        Location for messages (file and key, e.g. ``"scene.toml: [priors] delta"``).

    Raises
    ------
    InputError
        Naming ``where`` and the key: not a table, unknown ``dist``, missing or unknown key,
        unparsable quantity, unit that does not convert, ``low >= high``, ``sigma <= 0``,
        loguniform ``low <= 0``.
    """
    where = where or f"prior {name}"
    if not isinstance(spec, Mapping):
        raise InputError(f"{where}: must be a table like {{dist = \"uniform\", low = ..., "
                         f"high = ...}}, got {spec!r}")
    dist = spec.get("dist")
    if dist is None:
        raise InputError(f"{where}: missing key 'dist' (one of {', '.join(DISTRIBUTIONS)})")
    if dist not in DISTRIBUTIONS:
        raise InputError(f"{where}.dist: unknown prior {dist!r}; known: "
                         f"{', '.join(DISTRIBUTIONS)}")
    cls, required, optional = DISTRIBUTIONS[dist]
    allowed = {"dist", "label", *required, *optional}
    for key in spec:
        if key not in allowed:
            raise InputError(f"{where}: unknown key {key!r} for dist = {dist!r}; allowed: "
                             f"{', '.join(sorted(allowed))}")
    for key in required:
        if key not in spec:
            raise InputError(f"{where}: missing key {key!r} (dist = {dist!r} needs "
                             f"{', '.join(required)})")
    label = spec.get("label", "")
    if not isinstance(label, str):
        raise InputError(f"{where}.label: must be a string, got {label!r}")
    raw = {k: _parse_value(spec[k], k, where) for k in (*required, *optional) if k in spec}
    target = None if unit is None else _unit(unit)
    if target is None:
        with_unit = [q.unit for q in raw.values() if q.unit != u.dimensionless_unscaled]
        target = with_unit[0] if with_unit else u.dimensionless_unscaled
    values: dict[str, float] = {}
    for key, q in raw.items():
        if q.unit == u.dimensionless_unscaled and not isinstance(spec[key], u.Quantity):
            x = float(q.value)  # a number without unit: already in the parameter's unit
        else:
            try:
                x = float(q.to_value(target))
            except u.UnitConversionError:
                raise conversion_error(f"{where}.{key}", q.unit, target) from None
        if not math.isfinite(x):
            raise InputError(f"{where}.{key}: must be finite, got {spec[key]!r}")
        values[key] = x
    try:
        return cls(**values, unit=target, name=name, label=label)
    except InputError as err:
        msg = str(err)
        prefix = f"prior {name}: "
        raise InputError(f"{where}: {msg.removeprefix(prefix)}") from None


@dataclass(frozen=True)
class PriorSet(Mapping[str, Prior]):
    """Ordered mapping ``name -> Prior`` of the sampled parameters.

    The order is the order of the parameter vector ``theta`` that :meth:`logpdf`,
    :meth:`sample` and :meth:`ppf` use (last axis).
    """

    priors: dict[str, Prior] = field(default_factory=dict)

    def __post_init__(self) -> None:
        priors = dict(self.priors)
        for key, p in priors.items():
            if not isinstance(p, Prior):
                raise InputError(f"priors[{key!r}] must be a Prior, got {type(p).__name__}")
            if p.name != key:
                priors[key] = replace(p, name=key)
        object.__setattr__(self, "priors", priors)

    def __getitem__(self, key: str) -> Prior:
        return self.priors[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self.priors)

    def __len__(self) -> int:
        return len(self.priors)

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names in ``theta`` order."""
        return tuple(self.priors)

    @property
    def units(self) -> tuple[u.UnitBase, ...]:
        """Units in ``theta`` order."""
        return tuple(p.unit for p in self.priors.values())

    @property
    def labels(self) -> tuple[str, ...]:
        """Plain-text labels in ``theta`` order."""
        return tuple(p.label for p in self.priors.values())

    def index(self, name: str) -> int:
        """Position of ``name`` in ``theta``."""
        try:
            return self.names.index(name)
        except ValueError:
            raise InputError(f"no prior for {name!r}; have {', '.join(self.names)}") from None

    def _theta(self, theta: Any) -> np.ndarray:
        theta = np.asarray(theta, dtype=float)
        if theta.ndim == 0 or theta.shape[-1] != len(self):
            raise InputError(f"theta must have last axis of length {len(self)} "
                             f"({', '.join(self.names)}), got shape {theta.shape}")
        return theta

    def logpdf(self, theta: Any) -> np.ndarray:
        """Joint log prior of ``theta`` (last axis = parameters); ``-inf`` outside."""
        theta = self._theta(theta)
        total = np.zeros(theta.shape[:-1])
        for i, p in enumerate(self.priors.values()):
            total = total + p.logpdf(theta[..., i])
        return total if total.ndim else total[()]

    def sample(self, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
        """Draws of ``theta``, shape ``(size, k)`` (``(k,)`` for ``size=None``)."""
        rng = np.random.default_rng(rng)
        cols = [p.sample(rng, size) for p in self.priors.values()]
        return np.stack(cols, axis=-1)

    def ppf(self, q: Any) -> np.ndarray:
        """Quantiles: ``q`` with last axis = parameters, each in [0, 1]."""
        q = self._theta(q)
        cols = [p.ppf(q[..., i]) for i, p in enumerate(self.priors.values())]
        return np.stack(cols, axis=-1)

    def in_support(self, theta: Any) -> np.ndarray:
        """Whether each ``theta`` lies inside every prior's support."""
        return np.isfinite(self.logpdf(theta))

    def with_prior(self, prior: Prior) -> PriorSet:
        """A copy with ``prior`` added or replaced (keeps the position of an existing name)."""
        d = dict(self.priors)
        d[prior.name] = prior
        return PriorSet(d)

    def without(self, name: str) -> PriorSet:
        """A copy without ``name``."""
        return PriorSet({k: v for k, v in self.priors.items() if k != name})

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """The ``[priors]`` table of a scene file."""
        return {k: p.to_dict() for k, p in self.priors.items()}

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], *, units: Mapping[str, Any] | None = None,
                  where: str = "") -> PriorSet:
        """Inverse of :meth:`to_dict` (``units``: the unit of each parameter, optional)."""
        units = units or {}
        prefix = f"{where} " if where else ""
        return cls({k: from_spec(k, v, unit=units.get(k), where=f"{prefix}{k}")
                    for k, v in table.items()})

    def __str__(self) -> str:
        return "\n".join(str(p) for p in self.priors.values())


def parameter_units(obs: Observations) -> dict[str, u.UnitBase]:
    """Unit of each sampled parameter for the observations ``obs``."""
    return {
        "impact_time": obs.time_unit,
        "delta": u.dimensionless_unscaled,
        "tau_c0": obs.time_unit,
        "initial_temperature": obs.temperature_unit,
        "number_density": u.m**-3,
        "expansion_time": obs.time_unit,
        "size_index": u.dimensionless_unscaled,
    }


def default_prior(
    name: str,
    obs: Observations,
    *,
    number_density: u.Quantity | None = None,
    number_density_err: u.Quantity | None = None,
) -> Prior:
    """The documented default prior of one parameter (see :func:`default_priors`).

    Raises
    ------
    InputError
        If no default exists for these data (e.g. ``impact_time`` or ``tau_c0`` with a single
        epoch, ``initial_temperature`` without temperatures, ``number_density`` without its
        error), saying which prior to give in the scene file.
    """
    units = parameter_units(obs)
    W = obs.window
    t0 = float(obs.time[0])
    if name in ("impact_time", "tau_c0") and not W > 0:
        raise InputError(f"no default prior for {name} with a single epoch (the defaults "
                         f"scale with the observed window); give [priors] {name}")
    if name == "impact_time":
        return Uniform(t0 - IMPACT_WINDOWS_BEFORE * W, t0, unit=units[name], name=name)
    if name == "delta":
        return LogUniform(*DELTA_RANGE, unit=units[name], name=name)
    if name == "tau_c0":
        return LogUniform(TAU_C0_WINDOWS[0] * W, TAU_C0_WINDOWS[1] * W, unit=units[name],
                          name=name)
    if name == "initial_temperature":
        if not obs.has_temperature:
            raise InputError("no default prior for initial_temperature without measured "
                             "temperatures; give [priors] initial_temperature")
        tmax = float(np.nanmax(obs.temperature))
        return LogUniform(T0_OVER_TMAX[0] * tmax, T0_OVER_TMAX[1] * tmax, unit=units[name],
                          name=name)
    if name == "number_density":
        if number_density is None or number_density_err is None:
            raise InputError("no default prior for number_density without [cloud] "
                             "number_density and number_density_err")
        mu = float(as_quantity("number_density", number_density, "1 / m3", scalar=True).value)
        sigma = float(as_quantity("number_density_err", number_density_err, "1 / m3",
                                  scalar=True).value)
        return TruncatedNormal(mu, sigma, low=0.0, unit=u.m**-3, name=name)
    if name == "size_index":
        return Uniform(*Q_PRIOR_RANGE, unit=units[name], name=name)
    if name == "expansion_time":
        raise InputError("no default prior for expansion_time (an expanding cloud): give "
                         "[priors] expansion_time with a time unit, or [cloud] expansion_time")
    raise InputError(f"unknown parameter {name!r}; known: {', '.join(PARAMETERS)}")


def default_priors(
    obs: Observations,
    *,
    has_number_density: bool,
    number_density: u.Quantity | None = None,
    number_density_err: u.Quantity | None = None,
) -> PriorSet:
    """The documented default priors of the sampled parameters for ``obs``.

    With ``W = time[-1] - time[0]`` the observed window (``time_unit``) and ``T_max`` the
    largest measured temperature:

    * ``impact_time``: uniform on ``[time[0] - 1000 W, time[0]]`` (the impact precedes
      the first epoch);
    * ``delta``: log-uniform on ``[1e-4, 0.3]``;
    * ``tau_c0``: log-uniform on ``[1e-5 W, 1e2 W]``;
    * ``initial_temperature``: log-uniform on ``[0.5 T_max, 1e6 T_max]``, only when
      temperatures are measured (the gas only cools, so ``T0 >= T_max`` up to noise);
    * ``number_density``: normal(``number_density``, ``number_density_err``) truncated to
      ``n >= 0`` (m-3), only when ``has_number_density`` and the error is given.

    Parameters
    ----------
    obs : Observations
        The data (fixes the units and the scales).
    has_number_density : bool
        Whether the scene gives a number density.  It is *sampled* only when its error
        ``number_density_err`` is given too; otherwise it is a fixed input, not a prior.
    number_density, number_density_err : astropy.units.Quantity, optional
        Measured value and one-sigma error (number density units).

    Raises
    ------
    InputError
        With a single epoch (no window to scale ``impact_time`` and ``tau_c0`` by): give
        those priors explicitly.
    """
    names = ["impact_time", "delta", "tau_c0"]
    if obs.has_temperature:
        names.append("initial_temperature")
    if has_number_density and number_density_err is not None:
        if number_density is None:
            raise InputError("number_density_err given without number_density")
        names.append("number_density")
    return PriorSet({n: default_prior(n, obs, number_density=number_density,
                                      number_density_err=number_density_err) for n in names})


__all__ = [
    "Prior",
    "Uniform",
    "LogUniform",
    "Normal",
    "TruncatedNormal",
    "PriorSet",
    "from_spec",
    "default_prior",
    "default_priors",
    "parameter_units",
    "PARAMETERS",
    "LABELS",
    "DISTRIBUTIONS",
]
