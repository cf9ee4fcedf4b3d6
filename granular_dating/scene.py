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
and an :class:`~granular_dating.validation.InputError` says so.

Validity rules (:class:`ValidityWarning` unless stated):

* ``eta >= 0.49``: not a gas - :class:`InputError`;
* ``delta`` outside the range where the chosen model was validated
  (``MODELS[model].valid_delta``): warning naming the model and its stated error;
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

from .materials import Material, as_quantity
from .materials import get as get_material
from .textfile import read_toml
from .timescales import tau_0
from .validation import InputError, check_array, check_choice

logger = logging.getLogger(__name__)

#: Packing fraction at which hard spheres freeze: a denser "cloud" is not a gas.
ETA_MAX: float = 0.49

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
    from astropy import units as u

    d = check_array("delta", delta, low=0.0, low_inclusive=False)
    tau = as_quantity("tau_c0", tau_c0, "s").value
    t0 = _temperature(T0).value
    n = as_quantity("number_density", number_density, "m-3").value
    a25 = A_alpha25_from_delta(d, t0) * (u.s / u.m) ** 0.2
    sigma = grain_diameter_from_tau(tau, t0, n) * u.m
    return a25, sigma


def _temperature(value: Any):
    """Temperature per unit mass (m2/s2) from a Quantity in m2/s2 or a 1-D dispersion (m/s)."""
    from astropy import units as u

    if isinstance(value, str):
        try:
            value = u.Quantity(value)
        except (TypeError, ValueError):
            raise InputError(f"initial_temperature: cannot parse {value!r}") from None
    if isinstance(value, u.Quantity) and value.unit.is_equivalent(u.m / u.s):
        return as_quantity("initial_temperature", value, "m / s") ** 2
    return as_quantity("initial_temperature", value, "m2 / s2")


# --------------------------------------------------------------------------- the cloud
@dataclass(frozen=True, init=False)
class Cloud:
    """A homogeneous cloud of identical viscoelastic grains just after an impact.

    Parameters
    ----------
    material : str or Material
        A preset name (:data:`granular_dating.materials.PRESETS`) or a :class:`Material`
        with a ``dissipative_constant``.
    grain_radius : Quantity
        Grain radius ``R`` (length).
    number_density : Quantity
        Grains per volume (m^-3 or compatible).
    initial_temperature : Quantity
        ``T0`` per unit mass (m2/s2), or a 1-D velocity dispersion ``sigma_1D`` (m/s), in
        which case ``T0 = sigma_1D^2``.

    Raises
    ------
    InputError
        Wrong units, non-positive values, a material without ``A``, or a packing fraction
        >= 0.49 (not a gas).

    Warns
    -----
    ValidityWarning
        Impact speeds above the material's yield threshold or below its sticking speed.
    """

    material: Material
    grain_radius: Any
    number_density: Any
    initial_temperature: Any

    def __init__(
        self, material: Any, grain_radius: Any, number_density: Any, initial_temperature: Any
    ) -> None:
        mat = get_material(material)
        object.__setattr__(self, "material", mat)
        object.__setattr__(self, "grain_radius", as_quantity("grain_radius", grain_radius, "m"))
        object.__setattr__(
            self, "number_density", as_quantity("number_density", number_density, "m-3")
        )
        object.__setattr__(self, "initial_temperature", _temperature(initial_temperature))
        for name in ("grain_radius", "number_density", "initial_temperature"):
            if np.ndim(getattr(self, name)) != 0:
                raise InputError(f"{name} must be a scalar Quantity")
        eta = self.packing_fraction.value
        if eta >= ETA_MAX:
            raise InputError(
                f"packing fraction {eta:.4g} >= {ETA_MAX}: not a gas (hard spheres freeze at "
                f"0.494); reduce number_density (< {self._n_max():.4g}) or grain_radius"
            )
        self.A_alpha25  # noqa: B018 - raises early if the material has no A
        self.check_impact_speeds(self.initial_temperature)

    # -- derived quantities -------------------------------------------------------------
    def _n_max(self) -> float:
        return ETA_MAX * 6 / (math.pi * self.grain_diameter.to_value("m") ** 3)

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
        """``A alpha^(2/5)`` in (s/m)^(1/5)."""
        return self.material.A_alpha25(self.grain_radius)

    @property
    def delta(self) -> float:
        """``delta = A alpha^(2/5) T0^(1/10)`` (dimensionless)."""
        return float((self.A_alpha25 * self.initial_temperature**0.1).decompose().value)

    @property
    def packing_fraction(self):
        """``eta = pi n sigma^3 / 6`` (dimensionless Quantity)."""
        from astropy import units as u

        return (math.pi * self.number_density * self.grain_diameter**3 / 6).to(u.one)

    @property
    def g2(self) -> float:
        """Carnahan-Starling contact value of the pair correlation (dimensionless)."""
        return float(g2_carnahan_starling(self.packing_fraction.value))

    @property
    def tau_c0(self):
        """Initial mean collision time ``tau_c(0)`` (s)."""
        return tau_c0_from_grain(
            self.grain_diameter.to_value("m"),
            self.initial_temperature.to_value("m2 / s2"),
            self.number_density.to_value("m-3"),
        ) * _unit("s")

    @property
    def tau_0(self):
        """Slow time ``tau_0 = 5 tau_c(0) / (16 q0 delta)`` (s)."""
        return tau_0(self.tau_c0, self.delta)

    @property
    def mean_free_path(self):
        """``1/(sqrt(2) pi sigma^2 n g2)`` (m)."""
        return (
            1 / (math.sqrt(2) * math.pi * self.grain_diameter**2 * self.number_density * self.g2)
        ).to("m")

    @property
    def velocity_dispersion(self):
        """1-D velocity dispersion ``sqrt(T0)`` (m/s)."""
        return np.sqrt(self.initial_temperature).to("m / s")

    # -- validity ----------------------------------------------------------------------
    def impact_speed_quantiles(self, temperature: Any = None):
        """Median and 99th percentile of the normal impact speed at a temperature (m/s).

        Collisions sample the normal relative speed with weight ``g_n``: a Rayleigh
        distribution of scale ``sqrt(2 T)`` (mean ``sqrt(pi T)``).
        """
        t = self.initial_temperature if temperature is None else _temperature(temperature)
        scale = np.sqrt(2 * t).to("m / s")
        return _Q50 * scale, _Q99 * scale

    def check_impact_speeds(self, temperature: Any = None) -> list[str]:
        """Warn where the viscoelastic law fails at the given temperature (default ``T0``).

        Returns the warning messages (empty if none).
        """
        median, high = self.impact_speed_quantiles(temperature)
        mat = self.material
        msgs = []
        if mat.yield_speed is not None and np.any(high > mat.yield_speed):
            msgs.append(
                f"99th-percentile impact speed {np.max(high):.3g} exceeds the {mat.name} "
                f"threshold {mat.yield_speed:.3g} above which the viscoelastic law fails "
                f"(plastic yield/fracture or untested; source: "
                f"{mat.sources.get('yield_speed', 'unknown')})"
            )
        stick = mat.sticking_speed(self.grain_radius)
        if stick is not None and np.any(median < stick):
            msgs.append(
                f"median impact speed {np.min(median):.3g} is below the {mat.name} sticking "
                f"speed {stick:.3g} for R = {self.grain_radius:.3g}: adhesion dominates "
                f"(source: Chokshi et al., ApJ 407, 806 (1993) eq. 21; "
                f"{mat.sources.get('surface_energy', '')})"
            )
        for m in msgs:
            warnings.warn(m, ValidityWarning, stacklevel=3)
        return msgs

    def check_model(self, model: str) -> str | None:
        """Warn if ``delta`` is outside the range where ``model`` was validated."""
        from .kinetics import MODELS

        spec = MODELS[check_choice("model", model, tuple(MODELS))]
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
    def predict(self, times_since_impact: Any, model: str = "boltzmann", **options: Any):
        """``a2`` and ``T`` at the given times after the impact.

        Parameters
        ----------
        times_since_impact : Quantity
            Times (time units, >= 0), any shape.
        model : str
            A model of :func:`granular_dating.kinetics.evolve` (default ``"boltzmann"``, the
            one measured against direct simulation; ``"sonine2"`` is the paper's theory).
        **options
            Passed to ``evolve`` (e.g. ``rtol=``).

        Returns
        -------
        (Quantity, Quantity)
            ``a2`` (dimensionless) and ``T`` per unit mass (m2/s2), shaped like the times.
        """
        from astropy import units as u

        from .kinetics import evolve

        t = as_quantity("times_since_impact", times_since_impact, "s", positive=False)
        self.check_model(model)
        tau = (t / self.tau_c0).to_value(u.one)
        ev = evolve(tau, self.delta, model=model, **options)
        temperature = ev.u * self.initial_temperature
        if np.size(temperature):
            self.check_impact_speeds(np.min(temperature))
        return ev.a2 * u.one, temperature

    def summary(self) -> dict[str, Any]:
        """The derived parameters as a dict of Quantities/floats (for docs and logs)."""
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
        }


def _unit(name: str):
    from astropy import units as u

    return u.Unit(name)


# --------------------------------------------------------------------------- scene files
#: Names of the packaged scenes (``granular_dating/scenes/<name>.toml``).
PRESET_CLOUDS: tuple[str, ...] = ("icy_impact", "asteroid_collision", "debris_disk")


def material_from_table(table: dict[str, Any]) -> Material:
    """A :class:`Material` from a scene's ``[material]`` table (``preset =`` or values).

    Explicit values (strings with units) override the preset's, e.g.
    ``{"preset": "water_ice", "dissipative_constant": "1e-4 s"}``, or give a new material:
    ``{"name": "...", "young_modulus": "9 GPa", "poisson_ratio": 0.3, "density":
    "900 kg/m3", "dissipative_constant": "1e-4 s"}``.
    """
    if isinstance(table, str):
        table = {"preset": table}
    if not isinstance(table, dict):
        raise InputError(f"[material] must be a table (preset = \"...\" or values), got {table!r}")
    table = dict(table)
    fields = (
        "young_modulus",
        "poisson_ratio",
        "density",
        "dissipative_constant",
        "yield_speed",
        "surface_energy",
    )
    unknown = sorted(set(table) - set(fields) - {"preset", "name"})
    if unknown:
        raise InputError(
            f"[material]: unknown key {unknown[0]!r} (keys: preset, name, {', '.join(fields)})"
        )
    values = {k: table[k] for k in fields if k in table}
    if "preset" in table:
        mat = get_material(table["preset"])
        if values:
            srcs = dict(mat.sources)
            srcs.update({k: "given in the scene file" for k in values})
            mat = mat.with_values(**values, sources=srcs)
        return mat
    missing = [k for k in ("young_modulus", "poisson_ratio", "density") if k not in table]
    if missing:
        raise InputError(f"[material] needs preset= or {', '.join(missing)}")
    return Material(
        table.get("name", "custom"),
        **values,
        sources={k: "given in the scene file" for k in values},
    )


def cloud_from_table(scene: dict[str, Any]) -> Cloud:
    """A :class:`Cloud` from a parsed scene (``[material]`` and ``[cloud]`` tables)."""
    if not isinstance(scene, dict) or "material" not in scene or "cloud" not in scene:
        raise InputError("scene needs [material] and [cloud] tables")
    cloud = scene["cloud"]
    if not isinstance(cloud, dict):
        raise InputError(f"[cloud] must be a table, got {cloud!r}")
    for key in ("grain_radius", "number_density"):
        if key not in cloud:
            raise InputError(f'[cloud] needs {key} = "<value> <unit>"')
    if ("initial_temperature" in cloud) == ("velocity_dispersion" in cloud):
        raise InputError(
            "[cloud] needs exactly one of initial_temperature (m2/s2) or velocity_dispersion (m/s)"
        )
    if "initial_temperature" in cloud:
        temp = as_quantity("initial_temperature", cloud["initial_temperature"], "m2 / s2")
    else:
        temp = as_quantity("velocity_dispersion", cloud["velocity_dispersion"], "m / s")
    return Cloud(
        material_from_table(scene["material"]),
        as_quantity("grain_radius", cloud["grain_radius"], "m"),
        as_quantity("number_density", cloud["number_density"], "m-3"),
        temp,
    )


#: Largest scene/cloud TOML file read (bytes); docs/limits.md.
MAX_TOML_BYTES: int = 1 << 20


def load_scene(path: str | Path) -> dict[str, Any]:
    """Parse a scene TOML file (docs/formats.md, "Scene file (TOML)") into a dict.

    The file must be UTF-8 (a byte-order mark is accepted) and at most
    :data:`MAX_TOML_BYTES` long.

    Raises
    ------
    InputError
        Not UTF-8, not TOML (including nesting too deep to parse) or too large, naming the
        file (and the line where known).
    OSError
        If the file cannot be read.
    """
    p = Path(path)
    return read_toml(p, max_bytes=MAX_TOML_BYTES, src=f"scene file {p}")


def scene_path(name: str) -> Path:
    """Path of a packaged scene file."""
    check_choice("scene", name, PRESET_CLOUDS)
    return Path(str(resources.files("granular_dating") / "scenes" / f"{name}.toml"))


def preset_cloud(name: str) -> Cloud:
    """The :class:`Cloud` of a packaged scene (:data:`PRESET_CLOUDS`)."""
    return cloud_from_table(load_scene(scene_path(name)))


__all__ = [
    "Cloud",
    "ValidityWarning",
    "ETA_MAX",
    "K_MAX",
    "g2_carnahan_starling",
    "tau_c0_from_grain",
    "grain_diameter_from_tau",
    "A_alpha25_from_delta",
    "invert",
    "PRESET_CLOUDS",
    "preset_cloud",
    "load_scene",
    "scene_path",
    "cloud_from_table",
    "material_from_table",
    "MAX_TOML_BYTES",
]
