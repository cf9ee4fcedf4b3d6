"""A dust cloud in physical units <-> the dimensionless parameters of the kinetic theory.

A :class:`Cloud` of identical viscoelastic spheres (material, grain radius ``R``, number
density ``n``, initial granular temperature per unit mass ``T0``) maps to

* ``alpha = (3/2)^(3/2) Y sqrt(R/2) / ((m/2)(1 - nu^2))`` (identical grains, [BP01]),
* ``A alpha^(2/5)`` in (s/m)^(1/5) and ``delta = A alpha^(2/5) T0^(1/10)`` (docs/theory.md),
* ``sigma = 2R``, packing fraction ``eta = pi n sigma^3 / 6``, Carnahan-Starling
  ``g2 = (2 - eta)/(2 (1 - eta)^3)``,
* ``tau_c(0) = 1/(4 sqrt(pi) g2 sigma^2 n sqrt(T0))``, ``tau_0 = 5 tau_c(0)/(16 q0 delta)``,
* mean free path ``lambda = 1/(sqrt(2) pi sigma^2 n g2)`` (= mean speed sqrt(8 T/pi) times
  ``tau_c(0)``).

The inverse map (:func:`invert`, :func:`grain_diameter_from_tau`) recovers ``A alpha^(2/5)``
and ``sigma`` from ``delta``, ``tau_c(0)``, ``T0`` and ``n``.  Uniqueness: with
``sigma = (6 eta/(pi n))^(1/3)`` the relation reads ``F(eta) = eta^(2/3) g2(eta) = k`` with
``k = (pi n/6)^(2/3) / (4 sqrt(pi) n sqrt(T0) tau_c(0))``; ``F`` is a product of two
positive, strictly increasing functions on [0, 1), so ``F`` is strictly increasing from 0 to
infinity and the root is unique.  It is a *gas* (``eta < ETA_MAX = 0.49``, the freezing
point of hard spheres) only if ``k < F(0.49) = 3.5364...``; otherwise no dilute solution exists
and an :class:`~granular_dating.base.validation.InputError` says so.

Validity rules (:class:`ValidityWarning` unless stated):

* ``eta >= 0.49``: not a gas - :class:`InputError`;
* ``delta`` above :data:`DELTA_VALID_MAX` (0.3, where no kinetic model is valid): warning at
  construction, naming the range;
* ``delta`` outside the range where the chosen model was validated
  (``MODELS[model].valid_delta``): warning in :meth:`Cloud.predict` naming the model and its
  stated error;
* the 99th percentile of the collision-weighted normal impact speed (a Rayleigh
  distribution of scale ``sqrt(2 T)``: ``3.035 sqrt(2 T)``) above the material's
  ``yield_speed``, or the median (``1.177 sqrt(2 T)``) below its adhesion (sticking) speed:
  warning with the threshold and its source.
"""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..base.textfile import MAX_TOML_BYTES, read_scene_table
from ..base.validation import InputError, as_quantity, as_temperature, check_array, check_choice
from ..kinetics import MODELS, evolve, evolve_mixture
from ..kinetics.law_validity import check_law_domain
from ..physics.timescales import tau_0
from .materials import PRESETS, Material
from .materials import get as get_material
from .sizes import as_size_classes

logger = logging.getLogger(__name__)

#: Packing fraction at which hard spheres freeze: a denser "cloud" is not a gas.
ETA_MAX: float = 0.49

#: Range of the grain radius (m), number density (m-3) and T0 (m2/s2) of a Cloud: far
#: beyond any cloud, and small enough that the derived quantities stay in the float range.
CLOUD_SI_RANGE: tuple[float, float] = (1e-100, 1e100)

#: Rayleigh quantiles of the collision-weighted normal impact speed, in units of sqrt(2 T).
_Q99: float = math.sqrt(-2 * math.log(0.01))
_Q50: float = math.sqrt(2 * math.log(2))

#: Default validated range of delta when a ModelSpec does not state one.
_DEFAULT_VALID_DELTA: tuple[float, float] = (0.0, 0.3)


class ValidityWarning(UserWarning):
    """The physics behind a result is outside its validated range."""


# --------------------------------------------------------------------------- pure helpers
def g2_carnahan_starling(eta: Any) -> Any:
    """Contact value of the pair correlation, ``(2 - eta)/(2 (1 - eta)^3)`` (dimensionless)."""
    eta = np.asarray(eta, dtype=float)
    return (2.0 - eta) / (2.0 * (1.0 - eta) ** 3)


def _f_eta(eta: np.ndarray) -> np.ndarray:
    return eta ** (2 / 3) * g2_carnahan_starling(eta)


#: F(ETA_MAX): the largest k = (pi n/6)^(2/3) sigma^2 g2 of a gas.
K_MAX: float = float(_f_eta(np.asarray(ETA_MAX)))


def tau_c0_from_grain(sigma_m: Any, T0_m2s2: Any, n_m3: Any) -> Any:
    """``tau_c(0) = 1/(4 sqrt(pi) g2 sigma^2 n sqrt(T0))`` in seconds (plain floats, SI).

    Parameters
    ----------
    sigma_m : float or ndarray
        Grain diameter (m).
    T0_m2s2 : float or ndarray
        Initial temperature per unit mass (m2/s2).
    n_m3 : float or ndarray
        Number density (m^-3).
    """
    sigma = np.asarray(sigma_m, dtype=float)
    n = np.asarray(n_m3, dtype=float)
    eta = math.pi * n * sigma**3 / 6
    return 1.0 / (
        4 * math.sqrt(math.pi) * g2_carnahan_starling(eta) * sigma**2 * n * np.sqrt(T0_m2s2)
    )


def grain_diameter_from_tau(
    tau_c0_s: Any, T0_m2s2: Any, n_m3: Any, *, invalid: str = "raise"
) -> Any:
    """Grain diameter ``sigma`` (m) from ``tau_c(0)``, ``T0`` and ``n`` (vectorised, SI floats).

    Solves ``eta^(2/3) g2(eta) = k`` (module docstring: unique root) by Newton's method in
    ``ln eta`` started at the dilute bound ``eta = min(k^(3/2), 0.49)`` (>= the root since
    ``g2 >= 1``), then ``sigma = (6 eta/(pi n))^(1/3)``.  Converges to machine precision in
    < 10 steps.

    Parameters
    ----------
    tau_c0_s, T0_m2s2, n_m3 : float or ndarray
        ``tau_c(0)`` (s), ``T0`` (m2/s2), ``n`` (m^-3), all > 0; broadcast together.
    invalid : {"raise", "nan"}
        Where no gas solution exists (``eta`` would be >= 0.49): raise :class:`InputError`
        or return NaN there (for posterior samples).

    Returns
    -------
    float or ndarray
        ``sigma`` in metres.
    """
    check_choice("invalid", invalid, ("raise", "nan"))
    tau, T0, n = np.broadcast_arrays(
        check_array("tau_c0", tau_c0_s, low=0.0, low_inclusive=False),
        check_array("T0", T0_m2s2, low=0.0, low_inclusive=False),
        check_array("number_density", n_m3, low=0.0, low_inclusive=False),
    )
    k = (math.pi * n / 6) ** (2 / 3) / (4 * math.sqrt(math.pi) * n * np.sqrt(T0) * tau)
    bad = k >= K_MAX
    if invalid == "raise" and np.any(bad):
        kb = float(np.asarray(k)[bad].flat[0])
        raise InputError(
            "no gas grain diameter for these tau_c0, T0 and number_density: "
            f"(pi n/6)^(2/3) sigma^2 g2 = {kb:.4g} would need packing fraction >= {ETA_MAX} "
            f"(limit {K_MAX:.4g}); tau_c0 is too short for this n and T0"
        )
    kk = np.where(bad, 0.5 * K_MAX, k)
    y = np.log(np.minimum(kk**1.5, ETA_MAX))
    for _ in range(60):
        eta = np.exp(y)
        g = (2 / 3) * y + np.log(g2_carnahan_starling(eta)) - np.log(kk)
        dg = 2 / 3 + eta * (-1 / (2 - eta) + 3 / (1 - eta))
        step = g / dg
        y = y - step
        if np.all(np.abs(step) < 1e-15):
            break
    eta = np.exp(y)
    sigma = (6 * eta / (math.pi * n)) ** (1 / 3)
    sigma = np.where(bad, np.nan, sigma)
    return float(sigma) if sigma.ndim == 0 else sigma


def A_alpha25_from_delta(delta: Any, T0_m2s2: Any) -> Any:
    """``A alpha^(2/5) = delta / T0^(1/10)`` in (s/m)^(1/5) (plain floats, SI)."""
    return np.asarray(delta, dtype=float) / np.asarray(T0_m2s2, dtype=float) ** 0.1


def invert(delta: Any, tau_c0: Any, T0: Any, number_density: Any) -> tuple[Any, Any]:
    """Physical parameters from the dimensionless ones: ``(A alpha^(2/5), grain diameter)``.

    Parameters
    ----------
    delta : float or array_like
        Dissipation parameter, dimensionless, > 0.
    tau_c0 : Quantity
        Initial mean collision time (time units).
    T0 : Quantity
        Initial granular temperature per unit mass (m2/s2, or a 1-D velocity dispersion in
        velocity units, squared).
    number_density : Quantity
        Grain number density (m^-3).

    Returns
    -------
    (Quantity, Quantity)
        ``A alpha^(2/5)`` in (s/m)^(1/5) and the grain diameter ``sigma`` in m.
    """
    from astropy import units as u  # deferred: astropy.units, 0.7 s

    d = check_array("delta", delta, low=0.0, low_inclusive=False)
    tau = as_quantity("tau_c0", tau_c0, "s").value
    t0 = as_temperature("T0", T0).value
    n = as_quantity("number_density", number_density, "m-3").value
    a25 = A_alpha25_from_delta(d, t0) * (u.s / u.m) ** 0.2
    sigma = grain_diameter_from_tau(tau, t0, n) * u.m
    return a25, sigma


# --------------------------------------------------------------------------- mixtures
def _pair_sum(radius_m: np.ndarray, fraction: np.ndarray, t0_m2s2: Any) -> np.ndarray:
    """``sum_ij x_i x_j pi sigma_ij^2 sqrt(8 S_ij/pi)`` (m^3/s), vectorised over ``T0``
    and over fractions of shape ``(..., K)``."""
    r = radius_m / radius_m[0]
    s = (1.0 / r**3)  # s_k / (T0/m_0)
    sig = radius_m[:, None] + radius_m[None, :]
    S = s[:, None] + s[None, :]
    a = math.pi * sig**2 * np.sqrt(8 * S / math.pi)
    x = np.asarray(fraction, dtype=float)
    c = np.einsum("...i,...j,ij->...", x, x, a)
    return c * np.sqrt(np.asarray(t0_m2s2, dtype=float))


def _mean_volume(radius_m: np.ndarray, fraction: np.ndarray) -> np.ndarray:
    """``sum_k x_k (4/3) pi R_k^3`` (m^3), over fractions of shape ``(..., K)``."""
    return np.asarray(fraction, dtype=float) @ (4.0 / 3.0 * math.pi * radius_m**3)


def mixture_packing_fraction(radius_m: np.ndarray, fraction: np.ndarray, n_m3: Any) -> Any:
    """Total packing fraction ``sum_k n x_k (4/3) pi R_k^3`` (dimensionless)."""
    return np.asarray(n_m3, dtype=float) * _mean_volume(radius_m, fraction)


def mixture_tau_c0(radius_m: np.ndarray, fraction: np.ndarray, n_m3: Any, t0_m2s2: Any
                   ) -> Any:
    """The mixture's ``tau_c(0)`` in s (plain floats, SI):
    ``1/tau_c(0) = g2 sum_ij x_i n_j pi sigma_ij^2 sqrt(8 S_ij/pi)`` with ``n_j = x_j n``,
    ``sigma_ij = R_i + R_j``, ``S_ij = T0/m_i + T0/m_j`` (all classes at one ``T0`` at the
    impact, ``docs/mixtures.md``) and ``g2`` of the total packing fraction
    (:func:`mixture_packing_fraction`; one factor for all pairs: for one class this is
    :func:`tau_c0_from_grain`, and 1 in the dilute limit of the mixture model).

    Parameters
    ----------
    radius_m : ndarray (K,)
        Class radii (m), class 0 first.
    fraction : ndarray (K,)
        Number fractions.
    n_m3 : float or ndarray
        Total number density (m^-3).
    t0_m2s2 : float or ndarray
        ``T0/m_0``, class 0's initial temperature per unit mass (m2/s2).
    """
    n = np.asarray(n_m3, dtype=float)
    g2 = g2_carnahan_starling(mixture_packing_fraction(radius_m, fraction, n))
    return 1.0 / (g2 * n * _pair_sum(radius_m, fraction, t0_m2s2))


def number_density_from_tau(radius_m: np.ndarray, fraction: np.ndarray, tau_c0_s: Any,
                            t0_m2s2: Any) -> Any:
    """The total number density (m^-3) whose mixture ``tau_c(0)`` is ``tau_c0_s``: the
    inverse of :func:`mixture_tau_c0` (vectorised; NaN where no gas, ``eta >= 0.49``, fits).

    ``eta g2(eta) = k`` with ``k = V / (tau_c0 P)`` (``V`` the mean grain volume, ``P`` the
    pair sum) is strictly increasing in ``eta``; Newton in ``ln eta`` from the dilute root.
    ``fraction`` may be ``(K,)`` or one row per value, ``(..., K)``.
    """
    tau = np.asarray(tau_c0_s, dtype=float)
    vol = _mean_volume(radius_m, fraction)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        k = vol / (tau * _pair_sum(radius_m, fraction, t0_m2s2))
        kmax = ETA_MAX * float(g2_carnahan_starling(ETA_MAX))
        bad = ~(np.isfinite(k) & (k > 0) & (k < kmax))
        kk = np.where(bad, 0.5 * kmax, k)
        y = np.log(np.minimum(kk, ETA_MAX))
        for _ in range(60):
            eta = np.exp(y)
            g = y + np.log(g2_carnahan_starling(eta)) - np.log(kk)
            dg = 1.0 + eta * (-1.0 / (2.0 - eta) + 3.0 / (1.0 - eta))
            step = g / dg
            y = y - step
            if np.all(np.abs(step) < 1e-14):
                break
        n = np.exp(y) / vol
    n = np.where(bad, np.nan, n)
    return float(n) if n.ndim == 0 else n



# --------------------------------------------------------------------------- validity
#: Largest ``delta`` at which any kinetic model of :mod:`granular_dating.kinetics` is valid
#: (the largest of their ``valid_delta``; the expansion in ``delta``, docs/theory.md).
DELTA_VALID_MAX: float = float(max(spec.valid_delta[1] for spec in MODELS.values()))


def delta_warning(delta: float) -> str | None:
    """The warning for a ``delta`` outside ``(0, DELTA_VALID_MAX]``, or None."""
    if 0 < delta <= DELTA_VALID_MAX:
        return None
    return (f"delta = {delta:.4g} is outside (0, {DELTA_VALID_MAX:g}], the range in which the "
            "kinetic models are valid (the expansion in delta of the viscoelastic "
            "restitution); predict() and fit() cannot describe this cloud: smaller "
            "dissipation needs larger grains or a colder cloud (delta ~ T0^(1/10) / R)")


def distinct(a: Any, b: Any, digits: int = 3) -> tuple[str, str]:
    """``a`` and ``b`` (Quantities in the same unit, or floats) printed with the fewest
    significant digits (at least ``digits``) that tell them apart, so that a message
    comparing two values never reads ``1.5 m / s exceeds 1.5 m / s``."""
    unit = getattr(a, "unit", None)
    x = float(a.value) if unit is not None else float(a)
    y = float(_u().Quantity(b).to_value(unit)) if unit is not None else float(b)
    suffix = f" {unit}" if unit is not None and str(unit) else ""
    for n in range(digits, 18):
        sx, sy = f"{x:.{n}g}", f"{y:.{n}g}"
        if sx != sy or x == y:
            break
    return sx + suffix, sy + suffix


def _sticking_warnings(material: Material, median: Any, grain_radius: Any) -> list[str]:
    """The warning for a median impact speed (m/s) below the material's sticking speed."""
    stick = None if grain_radius is None else material.sticking_speed(grain_radius)
    if stick is None or not np.any(median < stick):
        return []
    v, lim = distinct(np.min(median), stick.to(_u().m / _u().s))
    r = as_quantity("grain_radius", grain_radius, "m")
    return [f"median impact speed {v} is below the {material.name} sticking speed {lim} for "
            f"R = {r:.3g}: adhesion dominates (source: Chokshi et al., ApJ 407, 806 (1993) "
            f"eq. 21; {material.sources.get('surface_energy', '')})"]


def impact_speed_warnings(material: Material, temperature: Any,
                          grain_radius: Any = None) -> list[str]:
    """Where the viscoelastic law fails for ``material`` at a temperature (m2/s2).

    The 99th percentile of the collision-weighted normal impact speed (Rayleigh of scale
    ``sqrt(2 T)``) above the material's ``yield_speed``, or its median below the sticking
    speed of grains of ``grain_radius`` (when given).  Values that differ are printed with
    enough digits to differ (:func:`distinct`).

    Returns
    -------
    list of str
        The messages (empty if none); nothing is warned here.
    """
    u = _u()
    t = as_temperature("temperature", temperature)
    scale = np.sqrt(2 * t).to(u.m / u.s)
    median, high = _Q50 * scale, _Q99 * scale
    msgs = []
    if material.yield_speed is not None and np.any(high > material.yield_speed):
        v, lim = distinct(np.max(high), material.yield_speed.to(u.m / u.s))
        msgs.append(
            f"99th-percentile impact speed {v} exceeds the {material.name} threshold {lim} "
            f"above which the viscoelastic law fails (plastic yield/fracture or untested; "
            f"source: {material.sources.get('yield_speed', 'unknown')})"
        )
    return msgs + _sticking_warnings(material, median, grain_radius)


# --------------------------------------------------------------------------- the cloud
@dataclass(frozen=True, init=False)
class Cloud:
    """A homogeneous cloud of identical viscoelastic grains just after an impact.

    Parameters
    ----------
    material : str or Material
        A preset name (:data:`granular_dating.cloud.materials.PRESETS`) or a :class:`Material`
        with a ``dissipative_constant``.
    grain_radius : Quantity
        Grain radius ``R`` (length).
    number_density : Quantity
        Grains per volume (m^-3 or compatible).
    initial_temperature : Quantity
        ``T0`` per unit mass (m2/s2), or a 1-D velocity dispersion ``sigma_1D`` (m/s), in
        which case ``T0 = sigma_1D^2``.
    expansion_time : Quantity or dict, optional
        Expansion time ``t_e`` of a homologously expanding cloud (a time), or
        ``{"radius": R, "speed": v}`` for ``t_e = R/v`` (:mod:`granular_dating.cloud.freezeout`);
        ``None`` (default): a cloud of fixed volume.
    warn : bool
        Emit the validity warnings (else read them from :meth:`validity_messages`).
    law : restitution law, "measured" or None
        ``None`` (default): the viscoelastic law with the material's ``A``, exactly as
        without this argument.  ``"measured"``: the material's measured law
        (``Material.law``).  A law of :mod:`granular_dating.physics.laws`: that law (then the
        material needs no ``A`` unless the law is viscoelastic).  :meth:`predict` solves the
        gas of the law (``docs/theory.md``, "Restitution laws"); a polydisperse cloud's with
        :func:`granular_dating.kinetics.evolve_mixture` (``law`` the law of the class-0 pair,
        the pairs scaled as the viscoelastic law's, ``docs/mixtures.md``).
    size_classes : dict or SizeClasses, optional
        A polydisperse cloud: ``{"grain_radius": [...], "number_fraction": [...]}``
        (:func:`granular_dating.cloud.sizes.size_classes`); then ``grain_radius`` is not
        given, and :attr:`grain_radius` is the smallest class's radius.
    size_distribution : dict, optional
        A polydisperse cloud from a power law, ``{"kind": "power", "q": 3.5, "r_min": ...,
        "r_max": ..., "classes": 5}`` binned into classes by the rule of
        :mod:`granular_dating.cloud.sizes`.  For a polydisperse cloud ``initial_temperature``
        is ``T0/m_0`` of class 0 (all classes start at one ``T_k = m_k <v^2>/3``),
        ``delta`` is class 0's with itself, ``tau_c0`` the mixture's
        (:func:`mixture_tau_c0`), and :meth:`predict` returns per-class values
        (``docs/mixtures.md``, *Polydisperse clouds*); no expansion.

    Raises
    ------
    InputError
        Wrong units, non-positive values, a material without ``A``, or a packing fraction
        >= 0.49 (not a gas).

    Warns
    -----
    ValidityWarning
        Impact speeds above the material's yield threshold or below its sticking speed;
        ``delta`` above :data:`DELTA_VALID_MAX`, where no kinetic model is valid
        (:func:`delta_warning`).
    """

    material: Material
    grain_radius: Any
    number_density: Any
    initial_temperature: Any
    expansion_time: Any = None
    given_law: Any = None
    sizes: Any = None

    def __init__(
        self, material: Any, grain_radius: Any = None, number_density: Any = None,
        initial_temperature: Any = None, expansion_time: Any = None,
        *, warn: bool = True, law: Any = None, size_classes: Any = None,
        size_distribution: Any = None,
    ) -> None:
        from .freezeout import as_expansion_time  # deferred: cloud.freezeout, 3.9 s

        for name, value in (("number_density", number_density),
                            ("initial_temperature", initial_temperature)):
            if value is None:
                raise InputError(f"Cloud needs {name}")
        if size_classes is not None or size_distribution is not None:
            sizes = as_size_classes(size_classes, size_distribution)
            if grain_radius is not None:
                raise InputError("give grain_radius (identical grains) or size_classes / "
                                 "size_distribution (a polydisperse cloud), not both")
            if expansion_time is not None:
                raise InputError("a polydisperse cloud has a fixed volume (no "
                                 "expansion_time=): its expanding model is not built")
            object.__setattr__(self, "sizes", sizes)
            grain_radius = sizes.radius[0]
        elif grain_radius is None:
            raise InputError("Cloud needs grain_radius (or size_classes / size_distribution)")
        object.__setattr__(self, "expansion_time", as_expansion_time(expansion_time))
        mat = get_material(material)
        object.__setattr__(self, "material", mat)
        object.__setattr__(self, "given_law", _resolve_law(law, mat))
        object.__setattr__(self, "grain_radius", as_quantity("grain_radius", grain_radius, "m"))
        object.__setattr__(
            self, "number_density", as_quantity("number_density", number_density, "m-3")
        )
        object.__setattr__(self, "initial_temperature",
                           as_temperature("initial_temperature", initial_temperature))
        for name in ("grain_radius", "number_density", "initial_temperature"):
            if np.ndim(getattr(self, name)) != 0:
                raise InputError(f"{name} must be a scalar Quantity")
            value = float(getattr(self, name).si.value)
            if not (CLOUD_SI_RANGE[0] <= value <= CLOUD_SI_RANGE[1]):
                raise InputError(f"{name} must be in [{CLOUD_SI_RANGE[0]:g}, "
                                 f"{CLOUD_SI_RANGE[1]:g}] (SI units), got {value:g}")
        if self.sizes is None:
            _check_packing(self.grain_radius, self.number_density)
        else:
            _check_mixture_packing(self.sizes, self.number_density)
        _check_float_range(self)
        if self.given_law is None:
            self.A_alpha25  # noqa: B018 - raises early if the material has no A
        if warn:
            for msg in self.validity_messages():
                warnings.warn(msg, ValidityWarning, stacklevel=2)

    def validity_messages(self) -> list[str]:
        """The validity warnings of this cloud at ``T0`` (not emitted): impact speeds
        (:func:`impact_speed_warnings`) and ``delta`` (:func:`delta_warning`).

        With a measured law the impact speeds are compared with the law's measured speed
        range, ``theta0`` with the domain where closure3 was measured against direct
        simulation (:func:`granular_dating.kinetics.law_validity.check_law_domain`), and the
        viscoelastic ``delta`` rule does not apply."""
        if self.given_law is not None and self.given_law.kind != "viscoelastic":
            msgs = law_speed_warnings(self.given_law, self.material, self.initial_temperature,
                                      self.grain_radius)
            theta0 = None if self.given_law.scale is None else self.theta0
            domain = check_law_domain(self.given_law, theta0, "closure3")
            return msgs + ([domain] if domain else [])
        msgs = impact_speed_warnings(self.material, self.initial_temperature, self.grain_radius)
        msg = delta_warning(self.delta)
        return msgs + ([msg] if msg else [])

    # -- the restitution law -------------------------------------------------------------
    @property
    def law(self) -> Any:
        """The restitution law of the cloud: the given one, or (``law=None``) the viscoelastic
        law of the material's ``A`` (:class:`granular_dating.physics.laws.Viscoelastic`)."""
        if self.given_law is not None:
            return self.given_law
        from ..physics.laws import Viscoelastic  # deferred: physics.laws, 3.4 s

        return Viscoelastic.from_material(self.material, self.grain_radius)

    @property
    def theta0(self) -> float:
        """``theta0 = sqrt(2 T0) / v_c`` of the cloud's law (NaN for a constant law)."""
        law = self.law
        if law.scale is None:
            return float("nan")
        return law.theta0(self.initial_temperature)

    # -- derived quantities -------------------------------------------------------------
    @property
    def grain_diameter(self):
        """``sigma = 2 R`` (m)."""
        return (2 * self.grain_radius).to("m")

    @property
    def grain_mass(self):
        """Mass of one grain (kg)."""
        return self.material.grain_mass(self.grain_radius)

    @property
    def alpha(self):
        """``alpha`` for two identical grains, m^(-1/2) s^(-2)."""
        return self.material.alpha(self.grain_radius)

    @property
    def A_alpha25(self):
        """``A alpha^(2/5)`` in (s/m)^(1/5) (of a given viscoelastic law, else the material's)."""
        if self.given_law is not None and self.given_law.kind == "viscoelastic":
            return self.given_law.A_alpha25
        return self.material.A_alpha25(self.grain_radius)

    @property
    def delta(self) -> float:
        """``delta = A alpha^(2/5) T0^(1/10)`` (dimensionless); for a measured law its
        ``delta_eff = (sqrt(T0)/v_c)^(1/5)`` (NaN for a constant law)."""
        if self.given_law is not None:
            if self.given_law.scale is None:
                return float("nan")
            return self.given_law.delta(self.initial_temperature)
        return float((self.A_alpha25 * self.initial_temperature**0.1).decompose().value)

    @property
    def polydisperse(self) -> bool:
        """Whether the cloud has size classes (:attr:`sizes`)."""
        return self.sizes is not None

    @property
    def packing_fraction(self):
        """``eta = pi n sigma^3 / 6`` (dimensionless Quantity); of all classes for a
        polydisperse cloud (:func:`mixture_packing_fraction`)."""
        from astropy import units as u  # deferred: astropy.units, 0.7 s

        if self.sizes is not None:
            return float(mixture_packing_fraction(self.sizes.radius_m, self.sizes.fraction,
                                                  self.number_density.to_value("m-3"))) * u.one
        return (math.pi * self.number_density * self.grain_diameter**3 / 6).to(u.one)

    @property
    def g2(self) -> float:
        """Carnahan-Starling contact value of the pair correlation (dimensionless)."""
        return float(g2_carnahan_starling(self.packing_fraction.value))

    @property
    def tau_c0(self):
        """Initial mean collision time ``tau_c(0)`` (s); the mixture's per grain for a
        polydisperse cloud (:func:`mixture_tau_c0`)."""
        if self.sizes is not None:
            return float(mixture_tau_c0(
                self.sizes.radius_m, self.sizes.fraction, self.number_density.to_value("m-3"),
                self.initial_temperature.to_value("m2 / s2"))) * _u().s
        return tau_c0_from_grain(
            self.grain_diameter.to_value("m"),
            self.initial_temperature.to_value("m2 / s2"),
            self.number_density.to_value("m-3"),
        ) * _u().s

    @property
    def tau_0(self):
        """Slow time ``tau_0 = 5 tau_c(0) / (16 q0 delta)`` (s)."""
        return tau_0(self.tau_c0, self.delta)

    @property
    def mean_free_path(self):
        """``1/(sqrt(2) pi sigma^2 n g2)`` (m); identical grains only."""
        if self.sizes is not None:
            raise InputError("mean_free_path is defined for identical grains; a polydisperse "
                             "cloud has tau_c0 (the mixture's mean collision time)")
        return (
            1 / (math.sqrt(2) * math.pi * self.grain_diameter**2 * self.number_density * self.g2)
        ).to("m")

    @property
    def velocity_dispersion(self):
        """1-D velocity dispersion ``sqrt(T0)`` (m/s)."""
        return np.sqrt(self.initial_temperature).to("m / s")

    # -- expansion (granular_dating.cloud.freezeout; docs/theory.md eqs. (E1)-(E15)) --------------
    @property
    def collisions_per_grain(self) -> float:
        """Collisions per grain still to come after the impact (``inf``: fixed volume)."""
        from .freezeout import cloud_collisions  # deferred: cloud.freezeout, 3.9 s

        return cloud_collisions(self)

    @property
    def freeze_out_time(self):
        """Time after the impact when the collision rate falls below ``H`` (s)."""
        from .freezeout import cloud_freeze_out  # deferred: cloud.freezeout, 3.9 s

        return cloud_freeze_out(self)

    # -- validity ----------------------------------------------------------------------
    def impact_speed_quantiles(self, temperature: Any = None):
        """Median and 99th percentile of the normal impact speed at a temperature (m/s).

        Collisions sample the normal relative speed with weight ``g_n``: a Rayleigh
        distribution of scale ``sqrt(2 T)`` (mean ``sqrt(pi T)``).
        """
        t = (self.initial_temperature if temperature is None
             else as_temperature("temperature", temperature))
        scale = np.sqrt(2 * t).to("m / s")
        return _Q50 * scale, _Q99 * scale

    def check_impact_speeds(self, temperature: Any = None) -> list[str]:
        """Warn where the viscoelastic law fails at the given temperature (default ``T0``).

        Returns the warning messages (empty if none); :func:`impact_speed_warnings`.
        """
        t = (self.initial_temperature if temperature is None
             else as_temperature("temperature", temperature))
        msgs = impact_speed_warnings(self.material, t, self.grain_radius)
        for m in msgs:
            warnings.warn(m, ValidityWarning, stacklevel=3)
        return msgs

    def check_model(self, model: str) -> str | None:
        """Warn if ``delta`` is outside the range where ``model`` was validated (the
        viscoelastic law; the domain of a measured law is not checked here)."""
        spec = MODELS[check_choice("model", model, tuple(MODELS))]
        if self.given_law is not None and self.given_law.kind != "viscoelastic":
            return None
        lo, hi = getattr(spec, "valid_delta", _DEFAULT_VALID_DELTA)
        note = getattr(spec, "error_note", "") or "error not stated"
        d = self.delta
        if not (lo <= d <= hi):
            msg = (
                f"delta = {d:.4g} is outside [{lo:g}, {hi:g}], where model {model!r} was "
                f"validated ({note})"
            )
            warnings.warn(msg, ValidityWarning, stacklevel=3)
            return msg
        return None

    # -- forward model -------------------------------------------------------------------
    def predict(self, times_since_impact: Any, model: str | None = None, **options: Any):
        """``a2`` and ``T`` at the given times after the impact.

        Parameters
        ----------
        times_since_impact : Quantity
            Times (time units, >= 0), any shape.
        model : str, optional
            A model of :func:`granular_dating.kinetics.evolve`.  Default: ``"boltzmann"``
            (the one measured against direct simulation; ``"sonine2"`` is the paper's theory)
            for the viscoelastic law, ``"closure3"`` for a measured one-scale law (solved with
            ``delta_eff`` and the law's restitution), ``"haff"`` for a constant law.
        **options
            Passed to ``evolve`` (e.g. ``rtol=``).

        Returns
        -------
        (Quantity, Quantity)
            ``a2`` (dimensionless) and ``T`` per unit mass (m2/s2), shaped like the times.
        """
        from astropy import units as u  # deferred: astropy.units, 0.7 s

        from .freezeout import reduced_expansion_time  # deferred: cloud.freezeout, 3.9 s

        t = as_quantity("times_since_impact", times_since_impact, "s", positive=False)
        if self.sizes is not None:
            return self._predict_mixture(t, model, **options)
        law = self.given_law
        if model is None:
            model = ("boltzmann" if law is None or law.kind == "viscoelastic"
                     else "haff" if law.kind == "constant" else "closure3")
        self.check_model(model)
        tau = (t / self.tau_c0).to_value(u.one)
        if law is None:
            ev = evolve(tau, self.delta, model=model,
                        expansion_time=reduced_expansion_time(self), **options)
        else:
            ev = evolve(tau, model=model, expansion_time=reduced_expansion_time(self),
                        law=law, initial_temperature=self.initial_temperature, **options)
        temperature = ev.u * self.initial_temperature
        if np.size(temperature):
            if law is not None and law.kind != "viscoelastic":
                for msg in law_speed_warnings(law, self.material, np.min(temperature),
                                              self.grain_radius):
                    warnings.warn(msg, ValidityWarning, stacklevel=2)
            else:
                self.check_impact_speeds(np.min(temperature))
        return ev.a2 * u.one, temperature

    def _predict_mixture(self, t: Any, model: str | None, **options: Any):
        """:meth:`predict` of a polydisperse cloud: per class, shape ``(K, *t.shape)``."""
        from astropy import units as u  # deferred: astropy.units, 0.7 s

        model = "closure3" if model is None else model
        law = self.given_law
        tau = np.asarray((t / self.tau_c0).to_value(u.one), dtype=float)
        r, x = self.sizes.relative_radius, self.sizes.fraction
        if law is None:
            msg = delta_warning(self.delta)
            if msg:
                warnings.warn(msg, ValidityWarning, stacklevel=3)
            ev = evolve_mixture(tau.ravel(), self.delta, r, x, model=model, **options)
        else:  # the law of the class-0 pair, delta_eff from T0 (docs/mixtures.md)
            t0 = None if law.scale is None else self.initial_temperature
            ev = evolve_mixture(tau.ravel(), None, r, x, model=model, law=law,
                                initial_temperature=t0, **options)
        shape = (self.sizes.K,) + tau.shape
        per_mass = (1.0 / self.sizes.relative_radius**3)[:, None]  # (T0/m_k)/(T0/m_0)
        temperature = (ev.u * per_mass).reshape(shape) * self.initial_temperature
        if np.size(temperature):
            self.check_impact_speeds(np.min(temperature[0]))
        return ev.a2.reshape(shape) * u.one, temperature

    def summary(self) -> dict[str, Any]:
        """The derived parameters as a dict of Quantities/floats (for docs and logs); with a
        given law also ``law`` (its record) and ``theta0``."""
        from .freezeout import cloud_summary  # deferred: cloud.freezeout, 3.9 s

        if self.given_law is not None:
            return self._law_summary() | cloud_summary(self)
        if self.sizes is not None:
            return {"material": self.material.name, **self.sizes.record(),
                    "number_density": self.number_density,
                    "initial_temperature": self.initial_temperature,
                    "A_alpha25": self.A_alpha25, "delta": self.delta,
                    "packing_fraction": self.packing_fraction, "g2": self.g2,
                    "tau_c0": self.tau_c0, "tau_0": self.tau_0}
        return {
            "material": self.material.name,
            "grain_radius": self.grain_radius,
            "number_density": self.number_density,
            "initial_temperature": self.initial_temperature,
            "alpha": self.alpha,
            "A_alpha25": self.A_alpha25,
            "delta": self.delta,
            "packing_fraction": self.packing_fraction,
            "g2": self.g2,
            "tau_c0": self.tau_c0,
            "tau_0": self.tau_0,
            "mean_free_path": self.mean_free_path,
        } | cloud_summary(self)

    def _law_summary(self) -> dict[str, Any]:
        law = self.given_law
        out: dict[str, Any] = {
            "material": self.material.name,
            "grain_radius": self.grain_radius,
            "number_density": self.number_density,
            "initial_temperature": self.initial_temperature,
            "law": law.record(),
            "theta0": self.theta0,
            "delta": self.delta,
        }
        if law.kind == "viscoelastic":
            out["A_alpha25"] = law.A_alpha25
        out.update({
            "packing_fraction": self.packing_fraction,
            "g2": self.g2,
            "tau_c0": self.tau_c0,
            "tau_0": self.tau_0,
        })
        if self.sizes is None:
            out["mean_free_path"] = self.mean_free_path
        else:  # the classes in place of one grain radius
            out.pop("grain_radius")
            out.update(self.sizes.record())
        return out


def _check_mixture_packing(sizes: Any, number_density: Any) -> float:
    """The total packing fraction of size classes; InputError if it is not a gas."""
    n = float(number_density.to_value("m-3"))
    with np.errstate(over="ignore"):
        eta = float(mixture_packing_fraction(sizes.radius_m, sizes.fraction, n))
    if not eta < ETA_MAX:
        vol = eta / n if n > 0 else float("inf")
        raise InputError(f"packing fraction {eta:.4g} >= {ETA_MAX} of the size classes: not a "
                         f"gas; reduce number_density (< {ETA_MAX / vol:.4g} m-3)")
    return eta


def _check_float_range(cloud: Cloud) -> None:
    """InputError when the grain mass or ``tau_c(0)`` of the inputs leave the float range
    (e.g. a radius of 1e-311 m has a mass of 0 kg), naming the inputs."""
    with np.errstate(over="ignore", under="ignore", divide="ignore", invalid="ignore"):
        mass = float(cloud.grain_mass.to_value("kg"))
        tau = float(cloud.tau_c0.to_value("s"))
    if not (math.isfinite(mass) and mass > 0):
        raise InputError(f"grain_radius: {cloud.grain_radius:.4g} gives a grain mass of "
                         f"{mass:g} kg, outside the float range")
    if not (math.isfinite(tau) and tau > 0):
        raise InputError(f"grain_radius, number_density and initial_temperature give "
                         f"tau_c(0) = {tau:g} s, outside the float range")


def _resolve_law(law: Any, material: Material) -> Any:
    """``Cloud(law=...)``: None, ``"measured"`` (the material's law) or a law object."""
    if law is None:
        return None
    if isinstance(law, str):
        if law != "measured":
            raise InputError(f"law must be None, \"measured\" or a restitution law, got {law!r}")
        if material.law is None:
            raise InputError(f"material {material.name!r} has no measured restitution law; "
                             "give law= a law of granular_dating.physics.laws")
        return material.law
    from ..physics.laws import is_law  # deferred: physics.laws, 3.4 s

    if not is_law(law):
        raise InputError(f"law must be None, \"measured\" or a restitution law of "
                         f"granular_dating.physics.laws, got {type(law).__name__}")
    return law


def law_speed_warnings(law: Any, material: Material, temperature: Any,
                       grain_radius: Any = None) -> list[str]:
    """Where a measured law is extrapolated at a temperature (m2/s2): the 99th percentile of
    the collision-weighted impact speed above the law's measured range, or the median below
    it; and the sticking speed of the material (as :func:`impact_speed_warnings`)."""
    u = _u()
    t = as_temperature("temperature", temperature)
    scale = np.sqrt(2 * t).to(u.m / u.s)
    median, high = _Q50 * scale, _Q99 * scale
    msgs = []
    rng = law.speed_range
    if rng is not None and np.any(high > rng[1]):
        v, lim = distinct(np.max(high), rng[1].to(u.m / u.s))
        msgs.append(f"99th-percentile impact speed {v} exceeds the top {lim} of the speeds "
                    f"at which the {law.kind} law was measured (extrapolated; source: "
                    f"{law.source})")
    if rng is not None and np.any(median < rng[0]):
        v, lim = distinct(np.min(median), rng[0].to(u.m / u.s))
        msgs.append(f"median impact speed {v} is below the lowest speed {lim} at which the "
                    f"{law.kind} law was measured (extrapolated; source: {law.source})")
    return msgs + _sticking_warnings(material, median, grain_radius)


def _u() -> Any:
    from astropy import units as u  # deferred: astropy.units, 0.7 s

    return u


# --------------------------------------------------------------------------- scene files
#: Names of the packaged scenes (``granular_dating/cloud/scenes/<name>.toml``).
PRESET_CLOUDS: tuple[str, ...] = ("icy_impact", "asteroid_collision", "debris_disk")


#: Quantities of a ``[cloud]`` table and their units (bare numbers are taken in them).
CLOUD_QUANTITIES: dict[str, str] = {
    "grain_radius": "m",
    "grain_radius_err": "m",
    "number_density": "m-3",
    "number_density_err": "m-3",
    "velocity_dispersion": "m / s",
    "initial_temperature": "m2 / s2",
}

#: Keys of a ``[material]`` table besides ``preset`` and ``name``.
MATERIAL_FIELDS: tuple[str, ...] = (
    "young_modulus", "poisson_ratio", "density", "dissipative_constant",
    "dissipative_constant_err", "yield_speed", "surface_energy",
)

#: Short names a scene's ``[material]`` table may use for a field.
MATERIAL_ALIASES: dict[str, str] = {"A": "dissipative_constant",
                                    "A_err": "dissipative_constant_err"}


def scene_law(table: Any, material: Material | None, where: str = "[material]") -> Any:
    """The restitution law of a scene's ``[material]`` table, or None (the viscoelastic law).

    ``law = "measured"`` is the material's measured law (``Material.law``; a law with its
    scale); ``law = {kind = "power", exponent = 0.234, v_c = "0.0077 cm/s"}`` is read by
    :func:`granular_dating.physics.laws.law_from_table` (without ``v_c`` the scale is to be
    sampled: ``SceneLaw.scale_given`` is False).

    Returns
    -------
    SceneLaw or None
    """
    if isinstance(table, str) or not isinstance(table, dict) or "law" not in table:
        return None
    from ..physics.laws import SceneLaw, law_from_table  # deferred: physics.laws, 3.4 s

    value = table["law"]
    if isinstance(value, str):
        if value != "measured":
            raise InputError(f"{where} law: must be \"measured\" or a table like {{kind = "
                             f"\"power\", exponent = 0.234, v_c = \"0.0077 cm/s\"}}, got "
                             f"{value!r}")
        if material is None or material.law is None:
            name = None if material is None else material.name
            raise InputError(f"{where} law = \"measured\": material {name!r} has no measured "
                             "law; give the law as a table")
        return SceneLaw(material.law, True)
    return law_from_table(value, f"{where} law")


def material_from_table(table: Any, where: str = "[material]") -> Material:
    """A :class:`Material` from a scene's ``[material]`` table (``preset =`` or values).

    A ``law`` key (see :func:`scene_law`) is read by :func:`scene_law`; here it only becomes
    the material's ``law`` when it is a table with its scale.

    Explicit values (strings with units) override the preset's, e.g.
    ``{"preset": "water_ice", "dissipative_constant": "1e-4 s"}``, or give a new material:
    ``{"name": "...", "young_modulus": "9 GPa", "poisson_ratio": 0.3, "density":
    "900 kg/m3", "dissipative_constant": "1e-4 s"}``.

    Raises
    ------
    InputError
        One line naming ``where``: an unknown key, an unknown preset (listing the known
        ones), a custom material without its elastic constants, a bad value.
    """
    if isinstance(table, str):
        table = {"preset": table}
    if not isinstance(table, dict):
        raise InputError(f"{where} must be a table (preset = \"...\" or values), got {table!r}")
    table = dict(table)
    unknown = sorted(set(table) - set(MATERIAL_FIELDS) - set(MATERIAL_ALIASES)
                     - {"preset", "name", "law"})
    if unknown:
        raise InputError(f"{where}: unknown key {unknown[0]!r}; allowed: preset, name, "
                         f"{', '.join(MATERIAL_FIELDS)}, {', '.join(MATERIAL_ALIASES)}, law")
    for short, full in MATERIAL_ALIASES.items():
        if short in table:
            if full in table:
                raise InputError(f"{where}: give {short} or {full}, not both")
            table[full] = table.pop(short)
    if isinstance(table.get("law"), dict):
        given = scene_law(table, None, where)
        table.pop("law")
        mat = material_from_table(table, where)
        if not given.scale_given:
            return mat
        srcs = dict(mat.sources)
        srcs["law"] = "given in the scene file"
        return mat.with_values(law=given.law, sources=srcs)
    table.pop("law", None)
    values = {k: table[k] for k in MATERIAL_FIELDS if k in table}
    try:
        if "preset" in table:
            preset = table["preset"]
            if not isinstance(preset, str) or preset not in PRESETS:
                raise InputError(f"unknown preset {preset!r}; known presets: "
                                 f"{', '.join(PRESETS)}")
            mat = get_material(preset)
            if "name" in table and table["name"] != preset:
                raise InputError(f"name = {table['name']!r} contradicts preset = {preset!r} "
                                 "(leave name out to use the preset)")
            if values:
                srcs = dict(mat.sources)
                srcs.update({k: "given in the scene file" for k in values})
                if "dissipative_constant" in values and "dissipative_constant_err" not in values:
                    values["dissipative_constant_err"] = None  # the preset's was for its A
                    srcs["dissipative_constant_err"] = ("none: A given in the scene file "
                                                        "without A_err")
                mat = mat.with_values(**values, sources=srcs)
            return mat
        missing = [k for k in ("young_modulus", "poisson_ratio", "density") if k not in table]
        if missing:
            name = table.get("name")
            hint = (f"; for the preset write preset = {name!r}"
                    if isinstance(name, str) and name in PRESETS else
                    f" (known presets: {', '.join(PRESETS)})")
            raise InputError(f"a custom material needs {', '.join(missing)}, or give "
                             f"preset = \"...\"{hint}")
        return Material(
            table.get("name", "custom"),
            **values,
            sources={k: "given in the scene file" for k in values},
        )
    except InputError as err:
        raise InputError(f"{where}: {err}") from None


def material_record(material: Material) -> dict[str, Any]:
    """The material as recorded in ``summary.json``: name, values with units, sources."""
    out: dict[str, Any] = {"name": material.name}
    for k in MATERIAL_FIELDS:
        v = getattr(material, k)
        out[k] = None if v is None else (f"{v.value:.10g} {v.unit}" if hasattr(v, "unit")
                                         else float(v))
    out["sources"] = dict(material.sources)
    if material.law is not None:
        out["measured_law"] = material.law.record()
    return out


def cloud_values(cloud: Any, where: str = "[cloud]") -> dict[str, Any]:
    """The checked quantities of a ``[cloud]`` table (keys of :data:`CLOUD_QUANTITIES`).

    Each value is a quantity string or a bare number in the key's unit, single, finite and
    > 0.  ``velocity_dispersion`` (a 1-D dispersion ``sigma``) and ``initial_temperature``
    both describe ``T0``: at most one may be given, and the result holds
    ``initial_temperature`` (m2/s2, ``sigma^2``).

    Raises
    ------
    InputError
        One line naming ``where`` and the key.
    """
    if not isinstance(cloud, dict):
        raise InputError(f"{where} must be a table, got {cloud!r}")
    from .freezeout import EXPANSION_KEYS  # deferred: cloud.freezeout, 3.9 s

    for key in cloud:  # the expansion keys are read by freezeout.expansion_from_table
        if key not in CLOUD_QUANTITIES and key not in EXPANSION_KEYS:
            raise InputError(f"{where} unknown key {key!r}; allowed: "
                             f"{', '.join((*CLOUD_QUANTITIES, *EXPANSION_KEYS))}")
    if "initial_temperature" in cloud and "velocity_dispersion" in cloud:
        raise InputError(f"{where} give at most one of initial_temperature (m2/s2) and "
                         "velocity_dispersion (m/s): both describe T0")
    out = {key: as_quantity(f"{where} {key}", cloud[key], unit, bare=True, scalar=True)
           for key, unit in CLOUD_QUANTITIES.items() if key in cloud}
    if "velocity_dispersion" in out:
        out["initial_temperature"] = (out.pop("velocity_dispersion") ** 2).to("m2 / s2")
    return out


def _exp_text(ln_x: float) -> str:
    """``exp(ln_x)`` printed with 4 significant digits, also beyond the float range."""
    if ln_x < 700:
        return f"{math.exp(ln_x):.4g}"
    e10 = math.floor(ln_x / math.log(10))
    return f"{math.exp(ln_x - e10 * math.log(10)):.4g}e{e10:+d}"


def _check_packing(grain_radius: Any, number_density: Any) -> float:
    """The packing fraction of grains of this radius and number density; InputError if it
    is not a gas (>= :data:`ETA_MAX`)."""
    r = grain_radius.to_value("m")
    n = number_density.to_value("m-3")
    # in logarithms: 2R, sigma**3 and n * sigma**3 overflow a float for extreme (refused) inputs
    ln_sigma = math.log(2.0) + math.log(r)
    ln_eta = math.log(math.pi / 6) + math.log(n) + 3 * ln_sigma
    eta = math.exp(min(ln_eta, 709.0))
    if ln_eta >= math.log(ETA_MAX):
        n_max = math.exp(math.log(ETA_MAX * 6 / math.pi) - 3 * ln_sigma)
        raise InputError(
            f"packing fraction {_exp_text(ln_eta)} >= {ETA_MAX}: not a gas (hard spheres freeze at "
            f"0.494); reduce number_density (< {n_max:.4g} m-3) or grain_radius"
        )
    return eta


def check_cloud_values(material: Material | None, values: dict[str, Any], law: Any = None
                       ) -> tuple[dict[str, Any], list[str]]:
    """The checks of :class:`Cloud` on whatever a scene gives of R, n and T0.

    With the material (and its ``A``), the grain radius, the number density and ``T0`` the
    :class:`Cloud` itself is built; with less, the checks that need less: the packing
    fraction (R and n) and the impact speeds (material and T0).

    Returns
    -------
    (dict, list of str)
        What the values imply (``delta``, ``tau_c0`` in s, ``packing_fraction``, where they
        can be computed) and the validity warnings, which are not emitted here.

    Raises
    ------
    InputError
        A packing fraction >= :data:`ETA_MAX` (not a gas).
    """
    r = values.get("grain_radius")
    n = values.get("number_density")
    t0 = values.get("initial_temperature")
    implied: dict[str, Any] = {}
    if r is not None and n is not None:
        implied["packing_fraction"] = _check_packing(r, n)
    if material is None or t0 is None:
        return implied, []
    if law is not None:
        if r is not None and n is not None:
            cloud = Cloud(material, r, n, t0, warn=False, law=law)
            implied["tau_c0_s"] = float(cloud.tau_c0.to_value("s"))
            if law.scale is not None:
                implied.update({"theta0": cloud.theta0, "delta_eff": cloud.delta})
            return implied, cloud.validity_messages()
        return implied, law_speed_warnings(law, material, t0, r)
    if r is not None and n is not None and material.dissipative_constant is not None:
        cloud = Cloud(material, r, n, t0, warn=False)
        implied.update({"delta": cloud.delta, "tau_c0_s": float(cloud.tau_c0.to_value("s"))})
        return implied, cloud.validity_messages()
    return implied, impact_speed_warnings(material, t0, r)


def load_scene(path: str | Path) -> dict[str, Any]:
    """Deprecated: the tables of a scene file; use
    :func:`granular_dating.base.textfile.read_scene_table`, the one reader of scene files."""
    warnings.warn("granular_dating.cloud.scene.load_scene is deprecated; use "
                  "granular_dating.base.textfile.read_scene_table (or scenefile.load_scene for a "
                  "checked SceneConfig)", DeprecationWarning, stacklevel=2)
    return read_scene_table(path)


def cloud_from_table(scene: dict[str, Any]) -> Cloud:
    """A :class:`Cloud` from a parsed scene (``[material]`` and ``[cloud]`` tables)."""
    if not isinstance(scene, dict) or "material" not in scene or "cloud" not in scene:
        raise InputError("scene needs [material] and [cloud] tables")
    values = cloud_values(scene["cloud"])
    for key in ("grain_radius", "number_density"):
        if key not in values:
            raise InputError(f'[cloud] needs {key} = "<value> <unit>"')
    if "initial_temperature" not in values:
        raise InputError(
            "[cloud] needs exactly one of initial_temperature (m2/s2) or velocity_dispersion (m/s)"
        )
    from .freezeout import expansion_from_table  # deferred: cloud.freezeout, 3.9 s

    material = material_from_table(scene["material"])
    law = scene_law(scene["material"], material)
    if law is not None and not law.scale_given:
        raise InputError("[material] law: a cloud needs the law's scale (v_c); only a fit "
                         "can sample it")
    return Cloud(material, values["grain_radius"],
                 values["number_density"], values["initial_temperature"],
                 expansion_time=expansion_from_table(scene["cloud"]),
                 law=None if law is None else law.law)


def scene_path(name: str) -> Path:
    """Path of a packaged scene file."""
    check_choice("scene", name, PRESET_CLOUDS)
    return Path(str(resources.files("granular_dating.cloud") / "scenes" / f"{name}.toml"))


def preset_cloud(name: str) -> Cloud:
    """The :class:`Cloud` of a packaged scene (:data:`PRESET_CLOUDS`)."""
    return cloud_from_table(read_scene_table(scene_path(name)))


__all__ = [
    "Cloud",
    "ValidityWarning",
    "ETA_MAX",
    "CLOUD_SI_RANGE",
    "K_MAX",
    "g2_carnahan_starling",
    "tau_c0_from_grain",
    "grain_diameter_from_tau",
    "A_alpha25_from_delta",
    "invert",
    "mixture_tau_c0",
    "mixture_packing_fraction",
    "number_density_from_tau",
    "PRESET_CLOUDS",
    "preset_cloud",
    "load_scene",
    "scene_path",
    "cloud_from_table",
    "material_from_table",
    "material_record",
    "scene_law",
    "law_speed_warnings",
    "cloud_values",
    "check_cloud_values",
    "impact_speed_warnings",
    "delta_warning",
    "DELTA_VALID_MAX",
    "MAX_TOML_BYTES",
]
