"""Material presets for viscoelastic grains, each value with its source.

A :class:`Material` holds what the viscoelastic collision law needs (Young modulus,
Poisson ratio, density, dissipative constant ``A``) and the two thresholds outside which the
viscoelastic law is not the right physics (``yield_speed``: plastic yield / fracture / the end
of the measured range at high impact speed; ``surface_energy``: adhesion, which decides the
sticking speed at low impact speed).  Every number carries its citation in ``sources``.

Where ``A`` is not tabulated it is *calibrated*: a measured restitution law ``eps(v)`` of
the material is matched by the exact viscoelastic ``eps(A alpha^(2/5) v^(1/5))``
(:func:`granular_dating.physics.restitution.exact`) in the least-squares sense over the measured
range of speeds (:func:`calibrate_dissipative_constant`).  The calibrations are rerun by the
tests and must reproduce the stored ``A``.

Presets (see ``docs/materials.md`` for the discussion):

``water_ice``
    Polycrystalline ice; ``A`` calibrated on the frost-covered ice law of Bridges, Hatzes &
    Lin (1984), which is its measured ``law`` (a power law).
``basalt``
    A silicate; ``A`` calibrated on the metre-scale granite spheres of Durda et al. (2011)
    (granite as the measured proxy of a rocky silicate); measured ``law`` constant 0.83.
``forsterite``
    Mg2SiO4 olivine, elastic constants only (``A`` unknown: supply a calibrated Material).
``glass``
    Soda-lime glass (silicate glass, also a proxy of chondrule-like glassy grains); ``A``
    calibrated on Foerster et al. (1994); measured ``law`` constant 0.97.
``fused_quartz``
    Amorphous SiO2, elastic constants only.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..base.validation import InputError, as_quantity, check_choice, check_scalar

logger = logging.getLogger(__name__)


def _u():
    from astropy import units as u  # deferred: astropy.units, 0.7 s

    return u


@dataclass(frozen=True)
class Material:
    """Elastic and dissipative properties of a grain material.

    Attributes
    ----------
    name : str
        Identifier.
    young_modulus : Quantity
        Young modulus ``Y`` (Pa).
    poisson_ratio : float
        Poisson ratio ``nu`` (dimensionless, in (-1, 0.5)).
    density : Quantity
        Mass density of a grain (kg/m3).
    dissipative_constant : Quantity or None
        The viscoelastic time constant ``A`` (s); None if unknown.
    dissipative_constant_err : Quantity or None
        One-sigma uncertainty of ``A`` (s; ``A_err`` in scene files); None if unknown.  For
        the calibrated presets it is derived from the calibration
        (:func:`dissipative_constant_error`) and its derivation is in ``sources``.
    sources : dict
        Field name -> citation string.
    yield_speed : Quantity or None
        Normal impact speed (m/s) above which the viscoelastic law is not to be trusted
        (plastic yield / fracture, or the end of the measured range); None if unknown.
    surface_energy : Quantity or None
        Surface energy per unit area ``gamma`` (J/m2), for the adhesion (sticking) speed.
    law : restitution law or None
        The restitution law as it was measured for this material
        (:mod:`granular_dating.physics.laws`, with its source and measured speed range), next
        to the viscoelastic ``A`` calibrated on it; None if none is known.  A
        :class:`granular_dating.Cloud` uses it with ``law="measured"``.
    """

    name: str
    young_modulus: Any
    poisson_ratio: float
    density: Any
    dissipative_constant: Any = None
    sources: dict[str, str] = field(default_factory=dict)
    dissipative_constant_err: Any = None
    yield_speed: Any = None
    surface_energy: Any = None
    law: Any = None

    def __post_init__(self) -> None:
        if self.law is not None and not (hasattr(self.law, "restitution")
                                         and hasattr(self.law, "kind")):
            raise InputError(f"law must be a restitution law (granular_dating.physics.laws) "
                             f"or None, got {type(self.law).__name__}")
        object.__setattr__(
            self, "young_modulus", as_quantity("young_modulus", self.young_modulus, "Pa")
        )
        nu = check_scalar(
            "poisson_ratio",
            self.poisson_ratio,
            low=-1.0,
            high=0.5,
            low_inclusive=False,
            high_inclusive=False,
        )
        object.__setattr__(self, "poisson_ratio", nu)
        object.__setattr__(self, "density", as_quantity("density", self.density, "kg / m3"))
        for name, unit, positive in (
            ("dissipative_constant", "s", False),
            ("dissipative_constant_err", "s", True),
            ("yield_speed", "m / s", True),
            ("surface_energy", "J / m2", False),
        ):
            val = getattr(self, name)
            if val is not None:
                object.__setattr__(self, name, as_quantity(name, val, unit, positive=positive))

    @property
    def A_err(self) -> Any:
        """One-sigma uncertainty of ``A`` (s), alias of ``dissipative_constant_err``."""
        return self.dissipative_constant_err

    # -- derived ------------------------------------------------------------------
    def grain_mass(self, radius: Any):
        """Mass ``(4/3) pi R^3 rho`` of a sphere of the given radius (kg)."""
        r = as_quantity("grain_radius", radius, "m")
        return (4 / 3 * math.pi * r**3 * self.density).to(_u().kg)

    def alpha(self, radius: Any, radius2: Any = None):
        """``alpha`` of [BP01] for two spheres of this material (m^(-1/2) s^(-2)).

        ``radius2`` defaults to ``radius`` (identical grains); ``radius2 = inf`` (a Quantity)
        is a massive flat target of the same material (``R_eff = R``, ``m_eff = m``).
        """
        from ..physics.restitution import alpha  # deferred: physics.restitution, 3.0 s

        r1 = as_quantity("grain_radius", radius, "m")
        if radius2 is not None and np.isinf(
            as_quantity("radius2", radius2, "m", allow_inf=True).value
        ):
            y = self.young_modulus
            a = 1.5**1.5 * y * np.sqrt(r1) / (self.grain_mass(r1) * (1 - self.poisson_ratio**2))
            return a.to(_u().m ** -0.5 / _u().s ** 2)
        r2 = r1 if radius2 is None else as_quantity("radius2", radius2, "m")
        return alpha(
            self.young_modulus,
            self.poisson_ratio,
            r1,
            self.grain_mass(r1),
            radius2=r2,
            mass2=self.grain_mass(r2),
        )

    def A_alpha25(self, radius: Any):
        """``A alpha^(2/5)`` for identical grains of this radius, in (s/m)^(1/5)."""
        if self.dissipative_constant is None:
            raise InputError(
                f"material {self.name!r} has no dissipative constant A; give a Material with "
                "dissipative_constant= (e.g. from calibrate_dissipative_constant)"
            )
        u = _u()
        return (self.dissipative_constant * self.alpha(radius) ** 0.4).to((u.s / u.m) ** 0.2)

    def sticking_speed(self, radius: Any):
        """Impact speed below which identical grains stick (adhesion), m/s; None if unknown.

        Chokshi, Tielens & Hollenbach, ApJ 407, 806 (1993), eq. (21):
        ``v_cr = 3.86 gamma^(5/6) / (E*^(1/3) R^(5/6) rho^(1/2))`` with the reduced radius
        ``R = R1 R2/(R1+R2) = R/2`` and ``1/E* = 2 (1 - nu^2)/Y`` for identical grains.
        (Dominik & Tielens 1997 and experiments find thresholds up to ~10 times larger;
        the warning uses this as an order of magnitude.)
        """
        if self.surface_energy is None:
            return None
        r = as_quantity("grain_radius", radius, "m")
        e_star = self.young_modulus / (2 * (1 - self.poisson_ratio**2))
        v = (
            3.86
            * self.surface_energy ** (5 / 6)
            / (e_star ** (1 / 3) * (r / 2) ** (5 / 6) * self.density**0.5)
        )
        return v.to(_u().m / _u().s)

    def with_values(self, **changes: Any) -> Material:
        """A copy with some fields replaced (e.g. a calibrated ``dissipative_constant``)."""
        return dataclasses.replace(self, **changes)


# --------------------------------------------------------------------------- calibration
def calibrate_dissipative_constant(
    eps_of_speed: Callable[[np.ndarray], np.ndarray],
    speeds: Any,
    young_modulus: Any,
    poisson_ratio: float,
    density: Any,
    radius: Any,
    radius2: Any = None,
) -> tuple[Any, float]:
    """Fit ``A`` so that the exact viscoelastic eps matches a measured law ``eps(v)``.

    For each speed ``v_i`` the measured ``eps_i`` is inverted, ``x_i = exact^-1(eps_i)``
    (:func:`granular_dating.physics.restitution.invert_exact`), giving ``A_i = x_i / (alpha^(2/5)
    v_i^(1/5))``; then ``A`` minimises ``sum_i (exact(A alpha^(2/5) v_i^(1/5)) - eps_i)^2``
    (bounded scalar minimisation in ``ln A`` between the smallest and largest ``A_i``).

    Parameters
    ----------
    eps_of_speed : callable
        Measured restitution law: array of normal impact speeds in m/s -> eps in (0, 1).
    speeds : Quantity
        Impact speeds inside the measured range (velocity units), at least one.
    young_modulus, poisson_ratio, density :
        Of the tested material (Pa, dimensionless, kg/m3).
    radius : Quantity
        Radius of the tested sphere.
    radius2 : Quantity, optional
        Radius of the target: None = an identical sphere, ``inf`` = a massive flat target.

    Returns
    -------
    (Quantity, float)
        ``A`` in seconds, and the rms of ``exact - eps_measured`` at the fitted ``A``.
    """
    from scipy.optimize import minimize_scalar  # deferred: scipy.optimize, 1.5 s

    from ..physics.restitution import (  # deferred: physics.restitution, 3.0 s
        exact,
        invert_exact,
    )

    mat = Material("calibration", young_modulus, poisson_ratio, density)
    v = np.atleast_1d(as_quantity("speeds", speeds, "m / s").value)
    eps = np.asarray(eps_of_speed(v), dtype=float)
    if np.any((eps <= 0) | (eps >= 1)):
        raise InputError("eps_of_speed must give values in (0, 1) at the calibration speeds")
    a25 = mat.alpha(radius, radius2).value ** 0.4
    a_i = invert_exact(eps) / (a25 * v**0.2)
    if np.ptp(a_i) == 0:
        a_fit = float(a_i[0])
    else:

        def cost(ln_a: float) -> float:
            return float(np.sum((exact(np.exp(ln_a) * a25 * v**0.2) - eps) ** 2))

        res = minimize_scalar(
            cost,
            bounds=(math.log(a_i.min()), math.log(a_i.max())),
            method="bounded",
            options={"xatol": 1e-12},
        )
        a_fit = math.exp(res.x)
    rms = float(np.sqrt(np.mean((exact(a_fit * a25 * v**0.2) - eps) ** 2)))
    logger.debug(
        "calibrated A = %.6g s (rms %.3g; pointwise A %.3g..%.3g)", a_fit, rms, a_i.min(), a_i.max()
    )
    return a_fit * _u().s, rms


# --------------------------------------------------------------------------- calibration data
def bridges1984_ice(v_m_s: np.ndarray) -> np.ndarray:
    """Restitution of frost-covered ice, Bridges, Hatzes & Lin, Nature 309, 333 (1984).

    ``eps = (v / v_c)^(-0.234)`` with ``v_c = 0.0077 cm/s`` (``eps = 1`` below ``v_c``);
    equivalently ``0.32 (v / 1 cm/s)^(-0.234)``, the form used e.g. by the REBOUND
    shearing-sheet examples.  Argument in m/s.
    """
    v_cm = np.asarray(v_m_s, dtype=float) * 100.0
    return np.minimum((v_cm / 0.0077) ** -0.234, 1.0)


def durda2011_granite(v_m_s: np.ndarray) -> np.ndarray:
    """Durda et al., Icarus 211, 849 (2011): eps = 0.83 +- 0.06 for 1-m granite spheres,
    speeds up to 1.5 m/s, no trend with speed.  Argument in m/s."""
    return np.full(np.shape(v_m_s), 0.83)


def foerster1994_glass(v_m_s: np.ndarray) -> np.ndarray:
    """Foerster, Louge, Chang & Allia, Phys. Fluids 6, 1108 (1994): normal restitution
    0.97 +- 0.01 for 3-mm soda-lime glass spheres, no clear speed dependence.  m/s."""
    return np.full(np.shape(v_m_s), 0.97)


#: How each calibrated preset's A is made: (law, speeds in m/s, sphere radius in m,
#: target radius in m or inf for a flat, citation).  Rerun by tests/test_materials.py.
CALIBRATIONS: dict[str, tuple[Callable, tuple[float, ...], float, float | None, str]] = {
    "water_ice": (
        bridges1984_ice,
        tuple(np.geomspace(5e-4, 2e-2, 9).tolist()),
        0.025,
        math.inf,
        "least-squares fit of exact eps(A alpha^(2/5) v^(1/5)) to the Bridges et al. (1984) "
        "law over 0.05-2 cm/s (9 log-spaced speeds), ice sphere of radius of curvature "
        "2.5 cm on a flat ice target (R_eff = R, m_eff = m); fit rms 0.05: the measured "
        "law falls faster with v than the viscoelastic v^(1/5) form",
    ),
    "basalt": (
        durda2011_granite,
        (0.3, 0.6, 0.9, 1.2, 1.5),
        0.5,
        None,
        "exact eps = 0.83 at 0.3-1.5 m/s for two spheres of radius 0.5 m (Durda et al. 2011), "
        "with the basalt elastic constants and density (granite as the measured proxy)",
    ),
    "glass": (
        foerster1994_glass,
        (0.5, 1.0, 2.0),
        1.5e-3,
        None,
        "exact eps = 0.97 at 0.5-2 m/s for two spheres of radius 1.5 mm (Foerster et al. 1994)",
    ),
}

#: Stored results of CALIBRATIONS (seconds); tests recompute them.
_CALIBRATED_A: dict[str, float] = {
    "water_ice": 1.4362085477e-4,
    "basalt": 1.2498493900e-4,
    "glass": 4.8649036457e-8,
}


#: The stated one-sigma error of each calibrating measurement of eps (0: none stated), and
#: where it is stated; :func:`dissipative_constant_error` propagates it to ``A``.
CALIBRATION_ERRORS: dict[str, tuple[float, str]] = {
    "water_ice": (0.0, "Bridges et al. (1984) give the law without an error"),
    "basalt": (0.06, "eps = 0.83 +- 0.06, Durda et al. (2011)"),
    "glass": (0.01, "eps = 0.97 +- 0.01, Foerster et al. (1994)"),
}


def dissipative_constant_error(name: str) -> tuple[float, float, float]:
    """One-sigma relative error of a calibrated preset's ``A``, from its calibration.

    Two parts, added in quadrature in ``ln A``:

    * the measurement: the calibration (:data:`CALIBRATIONS`) rerun with the measured eps
      shifted by its stated error (:data:`CALIBRATION_ERRORS`) up and down, half the
      difference of ``ln A``;
    * the scatter of the pointwise ``A_i = exact^-1(eps_i) / (alpha^(2/5) v_i^(1/5))`` over
      the calibration speeds (sample standard deviation of ``ln A_i``): how far the
      viscoelastic form is from the measured law across its range.

    Parameters
    ----------
    name : str
        A key of :data:`CALIBRATIONS`.

    Returns
    -------
    (float, float, float)
        ``sigma_ln_A`` (total), its measurement part, its scatter part (dimensionless).
    """
    from ..physics.restitution import invert_exact  # deferred: scipy.integrate, astropy

    check_choice("material", name, tuple(CALIBRATIONS))
    law, speeds, radius, radius2, _ = CALIBRATIONS[name]
    base = get(name)
    u = _u()
    r2 = None if radius2 is None else radius2 * u.m
    v = np.asarray(speeds, dtype=float)
    eps_err = CALIBRATION_ERRORS[name][0]
    measured = 0.0
    if eps_err > 0:
        a_shift = [calibrate_dissipative_constant(
            lambda x, s=s: law(x) + s * eps_err, v * u.m / u.s, base.young_modulus,
            base.poisson_ratio, base.density, radius * u.m, r2)[0].to_value(u.s)
            for s in (1.0, -1.0)]
        measured = 0.5 * abs(math.log(a_shift[0] / a_shift[1]))
    a25 = base.alpha(radius * u.m, r2).value ** 0.4
    ln_ai = np.log(invert_exact(np.asarray(law(v), dtype=float)) / (a25 * v**0.2))
    scatter = float(np.std(ln_ai, ddof=1)) if v.size > 1 else 0.0
    return math.hypot(measured, scatter), measured, scatter


#: Stored ``sigma_ln_A`` of :func:`dissipative_constant_error` (the tests recompute them);
#: a preset's ``A_err`` is ``A sigma_ln_A``.
_CALIBRATED_LN_A_ERR: dict[str, float] = {
    "water_ice": 0.198383,
    "basalt": 0.438749,
    "glass": 0.379668,
}


def _a_err_source(name: str, measured: float, scatter: float) -> str:
    """The source string of a preset's ``A_err``: how it was obtained."""
    what, where = CALIBRATION_ERRORS[name][0], CALIBRATION_ERRORS[name][1]
    stated = (f"the stated error of the calibrating measurement ({where}) propagated through "
              f"the calibration ({measured:.3g} in ln A)" if what > 0 else
              f"no measurement error ({where})")
    return (f"1-sigma A_err = A x {_CALIBRATED_LN_A_ERR[name]:.3g}: {stated}, in quadrature "
            f"with the scatter of the pointwise calibrated A over the calibration speeds "
            f"({scatter:.3g} in ln A; dissipative_constant_error)")


#: ``(measurement, scatter)`` parts of :data:`_CALIBRATED_LN_A_ERR` (for the sources).
_LN_A_ERR_PARTS: dict[str, tuple[float, float]] = {
    "water_ice": (0.0, 0.198383),
    "basalt": (0.419936, 0.127102),
    "glass": (0.353454, 0.138629),
}


def _calibrated(name: str) -> dict[str, Any]:
    """``dissipative_constant``, its error and their sources for a calibrated preset."""
    u = _u()
    a = _CALIBRATED_A[name]
    return {"dissipative_constant": a * u.s,
            "dissipative_constant_err": a * _CALIBRATED_LN_A_ERR[name] * u.s}


def _calibrated_sources(name: str) -> dict[str, str]:
    return {"dissipative_constant": CALIBRATIONS[name][4],
            "dissipative_constant_err": _a_err_source(name, *_LN_A_ERR_PARTS[name])}


def _chokshi_gamma(value_j_m2: float) -> str:
    return (
        f"gamma = {value_j_m2:g} J/m2 as tabulated by Chokshi, Tielens & Hollenbach, "
        "ApJ 407, 806 (1993), Table 1"
    )


def _elastic_from_moduli(bulk_gpa: float, shear_gpa: float) -> tuple[float, float]:
    """Isotropic Young modulus (GPa) and Poisson ratio from bulk and shear moduli."""
    y = 9 * bulk_gpa * shear_gpa / (3 * bulk_gpa + shear_gpa)
    nu = (3 * bulk_gpa - 2 * shear_gpa) / (2 * (3 * bulk_gpa + shear_gpa))
    return y, nu


def _build_presets() -> dict[str, Material]:
    from ..physics import laws  # deferred: physics.laws, 3.4 s

    u = _u()
    y_fo, nu_fo = _elastic_from_moduli(128.6, 81.6)
    y_ba, nu_ba = _elastic_from_moduli(26.7, 22.7)
    presets = [
        Material(
            "water_ice",
            9.33 * u.GPa,
            0.325,
            917.0 * u.kg / u.m**3,
            sources={
                "young_modulus": "polycrystalline ice at -16 C, Gammon, Kiefte, Clouter & "
                "Denner, J. Glaciol. 29, 433 (1983); also Petrenko & Whitworth, Physics of "
                "Ice (OUP 1999), ch. 3",
                "poisson_ratio": "same as young_modulus (Gammon et al. 1983)",
                "density": "ice Ih near 0 C, Petrenko & Whitworth (1999), ch. 1",
                **_calibrated_sources("water_ice"),
                "yield_speed": "upper end (~5 cm/s) of the low-speed range of Bridges et al. "
                "(1984) and Hatzes, Bridges & Lin, MNRAS 231, 1091 (1988) in which the "
                "calibrating law was measured; faster impacts are extrapolation",
                "surface_energy": _chokshi_gamma(0.37),
                "law": "measured law of frost-covered ice on which A is calibrated: "
                "Bridges, Hatzes & Lin, Nature 309, 333 (1984)",
            },
            yield_speed=0.05 * u.m / u.s,
            surface_energy=0.37 * u.J / u.m**2,
            law=laws.bridges1984_frost(),
            **_calibrated("water_ice"),
        ),
        Material(
            "basalt",
            y_ba * u.GPa,
            nu_ba,
            2700.0 * u.kg / u.m**3,
            sources={
                "young_modulus": "from the bulk modulus 26.7 GPa and shear modulus 22.7 GPa of "
                "basalt, Benz & Asphaug, Icarus 142, 5 (1999), Table II "
                "(Y = 9 K G/(3K + G))",
                "poisson_ratio": "from the same moduli, nu = (3K - 2G)/(2(3K + G))",
                "density": "Benz & Asphaug (1999), Table II",
                **_calibrated_sources("basalt"),
                "yield_speed": "largest speed (1.5 m/s) of the Durda et al. (2011) "
                "measurement used for A",
                "surface_energy": _chokshi_gamma(0.025) + " (value for quartz)",
                "law": "measured constant restitution of granite on which A is calibrated: "
                "Durda et al., Icarus 211, 849 (2011)",
            },
            yield_speed=1.5 * u.m / u.s,
            surface_energy=0.025 * u.J / u.m**2,
            law=laws.durda2011_granite(),
            **_calibrated("basalt"),
        ),
        Material(
            "forsterite",
            y_fo * u.GPa,
            nu_fo,
            3222.0 * u.kg / u.m**3,
            None,
            sources={
                "young_modulus": "from the Hill-averaged K_S = 128.6 GPa and G = 81.6 GPa of "
                "single-crystal forsterite at 300 K, Isaak, Anderson, Goto & Suzuki, JGR 94, "
                "5895 (1989)",
                "poisson_ratio": "from the same moduli",
                "density": "Isaak et al. (1989)",
                "dissipative_constant": "not tabulated; calibrate with "
                "calibrate_dissipative_constant",
                "surface_energy": _chokshi_gamma(0.025) + " (value for quartz)",
            },
            surface_energy=0.025 * u.J / u.m**2,
        ),
        Material(
            "glass",
            70.0 * u.GPa,
            0.22,
            2500.0 * u.kg / u.m**3,
            sources={
                "young_modulus": "soda-lime silicate glass, typical value, J. E. Shelby, "
                "Introduction to Glass Science and Technology (RSC, 2nd ed. 2005), ch. 8",
                "poisson_ratio": "Shelby (2005), typical soda-lime value",
                "density": "Shelby (2005), typical soda-lime value",
                **_calibrated_sources("glass"),
                "yield_speed": "upper end (~2 m/s) of the speeds of Foerster et al. (1994)",
                "surface_energy": _chokshi_gamma(0.025) + " (value for quartz)",
                "law": "measured constant restitution on which A is calibrated: Foerster, "
                "Louge, Chang & Allia, Phys. Fluids 6, 1108 (1994)",
            },
            yield_speed=2.0 * u.m / u.s,
            surface_energy=0.025 * u.J / u.m**2,
            law=laws.foerster1994_glass(),
            **_calibrated("glass"),
        ),
        Material(
            "fused_quartz",
            72.7 * u.GPa,
            0.16,
            2201.0 * u.kg / u.m**3,
            None,
            sources={
                "young_modulus": "fused silica, Corning HPFS 7980 product data sheet",
                "poisson_ratio": "Corning HPFS 7980 product data sheet",
                "density": "Corning HPFS 7980 product data sheet",
                "dissipative_constant": "not tabulated; calibrate with "
                "calibrate_dissipative_constant",
                "surface_energy": _chokshi_gamma(0.025),
            },
            surface_energy=0.025 * u.J / u.m**2,
        ),
    ]
    return {m.name: m for m in presets}


#: Names of the presets accepted by :func:`get`.
PRESETS: tuple[str, ...] = ("water_ice", "basalt", "forsterite", "glass", "fused_quartz")


def get(name: str | Material) -> Material:
    """A preset :class:`Material` by name (a :class:`Material` is returned unchanged).

    Parameters
    ----------
    name : str or Material
        One of :data:`PRESETS`.
    """
    if isinstance(name, Material):
        return name
    check_choice("material", name, PRESETS)
    return _build_presets()[name]


__all__ = [
    "Material",
    "PRESETS",
    "get",
    "calibrate_dissipative_constant",
    "CALIBRATIONS",
    "CALIBRATION_ERRORS",
    "dissipative_constant_error",
    "bridges1984_ice",
    "durda2011_granite",
    "foerster1994_glass",
    "as_quantity",
]
