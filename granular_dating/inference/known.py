"""What the user knows of the grains enters a dating fit (docs/dating.md, "What the user knows").

Given the grain radius ``R`` (with its error), the material's dissipative constant ``A``
(with its error) and, optionally, the number density ``n`` (with its error), the fit samples
the physical parameters (impact time, ``T0``, ``R``, ``n``, ``A``) and derives the
dimensionless ones of the kinetic theory (docs/theory.md, "Objects and normalisation"):

* ``delta = A alpha(R)^(2/5) T0^(1/10)`` with ``T0`` in m^2/s^2; for identical spheres
  ``alpha ~ R^(-5/2)``, so ``alpha(R)^(2/5) = k / R`` with ``k = alpha(1 m)^(2/5) x 1 m``
  (:class:`granular_dating.cloud.materials.Material`);
* ``tau_c(0) = 1 / (4 sqrt(pi) g2(eta) sigma^2 n sqrt(T0))``, ``sigma = 2 R``,
  ``eta = pi n sigma^3 / 6``, Carnahan-Starling ``g2``
  (:func:`granular_dating.cloud.scene.g2_carnahan_starling`).

The sampler keeps its columns (impact time, ``ln delta``, ``ln tau_c0``, ``ln T0``) and adds
``ln R`` (``grain_radius``); ``(ln delta, ln tau_c0)`` get the *joint* prior density of
:meth:`GrainKnowledge.log_density`, the densities of ``A`` and ``n`` carried through the exact
change of variables at fixed ``(T0, R)``::

    p(ln delta, ln tau_c0 | T0, R) = p_A(A) |dA / d ln delta| p_n(n) |dn / d ln tau_c0|,

with ``|dA / d ln delta| = A`` and ``|dn / d ln tau_c0| = n / (1 + eta g2'(eta) / g2(eta))``
(``n g2(eta(n))`` is inversely proportional to ``tau_c0`` at fixed ``T0`` and ``R``; ``n`` is
solved from ``tau_c0`` by Newton's method to 1e-14 in ``ln eta``).  The map is triangular
(``A`` depends on ``delta`` alone, ``n`` on ``tau_c0`` alone at fixed ``T0``, ``R``), so the
Jacobian is the product of the two.  The columns' own ``delta`` and ``tau_c0`` priors (the
log-uniform defaults) remain as the supports only (flat in the sampling variables).

Priors: ``R`` and ``A`` normal with the given value and error truncated to ``> 0``; ``n`` the
same when it is given with its error, else log-uniform on :data:`N_DEFAULT_RANGE` (flat in
``ln n``, hence in the dilute limit flat in ``ln tau_c0``: only ``A`` then constrains).
Everything here is plain floats, vectorised over walkers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import astropy.units as u
import numpy as np

from ..base.validation import InputError
from ..cloud.scene import ETA_MAX, g2_carnahan_starling, material_record
from .parameters import unit_of
from .priors import LogUniform, Prior, TruncatedNormal

#: Parameters the grain knowledge adds (``grain_radius`` a column, the others derived).
GRAIN_PARAMETERS: tuple[str, ...] = ("grain_radius", "number_density", "dissipative_constant")

#: Units of :data:`GRAIN_PARAMETERS`.
GRAIN_UNITS: dict[str, str] = {n: unit_of(n) for n in GRAIN_PARAMETERS}

#: Support (m^-3) of the default log-uniform prior of ``n`` when it is not given: wide
#: enough that the ``tau_c0`` prior's support, not this one, bounds it.
N_DEFAULT_RANGE: tuple[float, float] = (1e-40, 1e40)

#: Newton steps at most for ``eta`` from ``tau_c0`` (converges in < 10).
_NEWTON_STEPS: int = 60

_SQRT_PI4 = 4.0 * math.sqrt(math.pi)


def _dlng2(eta: np.ndarray) -> np.ndarray:
    """``d ln g2 / d eta`` of Carnahan-Starling, ``-1/(2 - eta) + 3/(1 - eta)``."""
    return -1.0 / (2.0 - eta) + 3.0 / (1.0 - eta)


#: ``eta g2(eta)`` at the freezing point: a gas needs ``eta g2 < F_MAX``.
F_MAX: float = float(ETA_MAX * g2_carnahan_starling(ETA_MAX))


@dataclass(frozen=True)
class GrainKnowledge:
    """The grains' known radius, number density and ``A``, as a joint prior of the fit.

    Attributes
    ----------
    a_prior : Prior
        Prior of ``A`` (s).
    n_prior : Prior
        Prior of ``n`` (m^-3).
    k_alpha : float
        ``alpha(R)^(2/5) R`` of the material (``alpha^(2/5) = k_alpha / R``), in
        m^(4/5) s^(-4/5).
    t0_si : float
        One temperature unit of the observations in m^2/s^2.
    time_s : float
        One time unit of the observations in s.
    record : dict
        What was given and what is inferred (``summary.json["grain"]``).
    """

    a_prior: Prior
    n_prior: Prior
    k_alpha: float
    t0_si: float
    time_s: float
    record: Any = field(default=None, compare=False, repr=False)

    def dissipative_constant(self, delta: Any, t0: Any, radius: Any) -> np.ndarray:
        """``A = delta R / (k_alpha T0^(1/10))`` in s (``T0`` in the temperature unit, R m)."""
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return (np.asarray(delta, dtype=float) * np.asarray(radius, dtype=float)
                    / (self.k_alpha * (np.asarray(t0, dtype=float) * self.t0_si) ** 0.1))

    def delta(self, a: Any, t0: Any, radius: Any) -> np.ndarray:
        """``delta = A alpha(R)^(2/5) T0^(1/10)`` (dimensionless)."""
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return (np.asarray(a, dtype=float) * self.k_alpha / np.asarray(radius, dtype=float)
                    * (np.asarray(t0, dtype=float) * self.t0_si) ** 0.1)

    def tau_c0(self, n: Any, t0: Any, radius: Any) -> np.ndarray:
        """``tau_c(0)`` in the time unit from ``n`` (m^-3), ``T0``, ``R`` (m)."""
        n = np.asarray(n, dtype=float)
        sigma = 2.0 * np.asarray(radius, dtype=float)
        eta = math.pi * n * sigma**3 / 6.0
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            tau_s = 1.0 / (_SQRT_PI4 * g2_carnahan_starling(eta) * sigma**2 * n
                           * np.sqrt(np.asarray(t0, dtype=float) * self.t0_si))
        return np.where((eta >= 0) & (eta < ETA_MAX), tau_s / self.time_s, np.nan)

    def packing(self, tau_c0: Any, t0: Any, radius: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(eta, n)`` from ``tau_c0`` (time unit), ``T0`` and ``R`` (m); NaN where no gas
        (``eta >= 0.49``) fits.

        ``eta g2(eta) = c = (pi sigma^3 / 6) / (4 sqrt(pi) sigma^2 sqrt(T0) tau_c0)``:
        Newton's method in ``y = ln eta`` from ``ln c`` (>= the root since ``g2 >= 1``;
        ``y + ln g2(e^y)`` is increasing and convex, so the iterates decrease to the root).
        """
        sigma = 2.0 * np.asarray(radius, dtype=float)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            c = (math.pi * sigma / 6.0) / (
                _SQRT_PI4 * np.sqrt(np.asarray(t0, dtype=float) * self.t0_si)
                * np.asarray(tau_c0, dtype=float) * self.time_s)
            ok = np.isfinite(c) & (c > 0) & (c < F_MAX)
            ln_c = np.log(np.where(ok, c, 1e-3))
            y = np.minimum(ln_c, math.log(ETA_MAX))
            for _ in range(_NEWTON_STEPS):
                eta = np.exp(y)
                step = (y + np.log(g2_carnahan_starling(eta)) - ln_c) / (1.0 + eta * _dlng2(eta))
                y = y - step
                if np.all(np.abs(step) < 1e-14):
                    break
            eta = np.where(ok, np.exp(y), np.nan)
            n = 6.0 * eta / (math.pi * sigma**3)
        return eta, n

    def log_density(self, delta: Any, tau_c0: Any, t0: Any, radius: Any) -> np.ndarray:
        """``ln p(ln delta, ln tau_c0 | T0, R)`` from the priors of ``A`` and ``n`` (module
        docstring); ``-inf`` where no gas fits or a prior vanishes, never NaN."""
        a = self.dissipative_constant(delta, t0, radius)
        eta, n = self.packing(tau_c0, t0, radius)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            lp = (np.asarray(self.a_prior.logpdf(a), dtype=float) + np.log(a)
                  + np.asarray(self.n_prior.logpdf(n), dtype=float) + np.log(n)
                  - np.log1p(eta * _dlng2(eta)))
        return np.where(np.isfinite(lp), lp, -np.inf)

    def sample(self, rng: np.random.Generator, t0: np.ndarray, radius: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """``(delta, tau_c0)`` of draws of ``A`` and ``n`` from their priors at the given
        ``T0`` and ``R`` (arrays of one shape); ``tau_c0`` NaN where the draw is no gas."""
        size = np.shape(t0)
        a = np.asarray(self.a_prior.sample(rng, size), dtype=float)
        n = np.asarray(self.n_prior.sample(rng, size), dtype=float)
        return self.delta(a, t0, radius), self.tau_c0(n, t0, radius)

    def quantities(self, par: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``grain_radius`` (m), ``number_density`` (m^-3), ``dissipative_constant`` (s) and
        ``grain_diameter`` (m) of physical parameter draws."""
        r = np.asarray(par["grain_radius"], dtype=float)
        t0 = par["initial_temperature"]
        _, n = self.packing(par["tau_c0"], t0, r)
        return {"grain_radius": r.copy(), "number_density": n,
                "dissipative_constant": self.dissipative_constant(par["delta"], t0, r),
                "grain_diameter": 2.0 * r}


def sample_joint(known: GrainKnowledge, cols: dict[str, np.ndarray],
                 supports: dict[str, tuple[float, float]], rng: np.random.Generator
                 ) -> None:
    """Replace ``cols["delta"]`` and ``cols["tau_c0"]`` (prior draws of the columns) by draws
    of the joint prior at each draw's ``T0`` and ``R``, kept where inside the columns'
    supports (after 20 rounds the rest keeps the columns' own draws).  In place."""
    size = cols["delta"].shape[0]
    todo = np.arange(size)
    for _ in range(20):
        d, tc = known.sample(rng, cols["initial_temperature"][todo], cols["grain_radius"][todo])
        ok = np.ones(todo.size, dtype=bool)
        for name, x in (("delta", d), ("tau_c0", tc)):
            lo, hi = supports[name]
            ok &= np.isfinite(x) & (x >= lo) & (x <= hi)
        cols["delta"][todo[ok]] = d[ok]
        cols["tau_c0"][todo[ok]] = tc[ok]
        todo = todo[~ok]
        if not todo.size:
            break


def _si(name: str, value: Any, unit: str) -> float:
    """A quantity (or a number in ``unit``) as a float in ``unit``; InputError otherwise."""
    try:
        x = float(u.Quantity(value, unit).to_value(unit))
    except (u.UnitConversionError, TypeError, ValueError):
        raise InputError(f"{name} must be a quantity in {unit} (e.g. '1.5 {unit}'), "
                         f"got {value!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise InputError(f"{name} must be finite and > 0 ({unit}), got {x:g}")
    return x


def _given(value: float, err: float, unit: str, prior: Prior, source: str = ""
           ) -> dict[str, Any]:
    out = {"role": "given", "value": value, "error": err, "unit": unit,
           "prior": prior.to_dict()}
    if source:
        out["source"] = source
    return out


def fit_knowledge(knowledge: dict[str, Any], priors: dict[str, Any], explicit: set[str],
                  obs: Any, number_density: float | None) -> tuple[dict[str, Any],
                                                                   GrainKnowledge]:
    """The fit's priors and :class:`GrainKnowledge` from what the user knows.

    Parameters
    ----------
    knowledge : dict
        ``material`` (a :class:`~granular_dating.cloud.materials.Material` with ``A``),
        ``grain_radius`` and ``grain_radius_err`` (lengths), optionally ``A_err`` (s; else
        the material's).
    priors : dict
        The fit's priors so far (observations' units); ``number_density`` is there when it
        was given with its error.
    explicit : set of str
        The priors given that are not the defaults.
    obs : Observations
    number_density : float or None
        A number density given without its error (refused: it would fix ``tau_c0``).

    Returns
    -------
    (dict, GrainKnowledge)
        The priors with ``grain_radius`` (m) and ``dissipative_constant`` (s) added and
        ``number_density`` (m^-3) always present; the knowledge.

    Raises
    ------
    InputError
        No material or no ``A``; no ``A_err``; a radius without its error; a number
        density without its error; explicit ``delta`` or ``tau_c0`` priors (they follow from
        ``A``, ``n``, ``R`` and ``T0``); no ``T0`` (no temperatures and no prior).
    """
    from ..cloud.materials import Material  # deferred: the materials' presets

    material = knowledge.get("material")
    if not isinstance(material, Material):
        raise InputError("a grain radius enters the fit with the grains' material: give "
                         "material= (a preset name or Material) or [material] preset")
    if material.dissipative_constant is None:
        raise InputError(f"material {material.name!r} has no dissipative constant A: give "
                         "[material] dissipative_constant (s) with A_err")
    r = _si("grain_radius", knowledge.get("grain_radius"), "m")
    if knowledge.get("grain_radius_err") is None:
        raise InputError("grain_radius enters the fit with its error: give grain_radius_err "
                         "(m) too ([cloud] grain_radius_err)")
    r_err = _si("grain_radius_err", knowledge["grain_radius_err"], "m")
    a = float(material.dissipative_constant.to_value(u.s))
    a_err_q = knowledge.get("A_err")
    a_err_q = material.dissipative_constant_err if a_err_q is None else a_err_q
    if a_err_q is None:
        raise InputError(f"material {material.name!r} has no A_err: give its one-sigma "
                         "error ([material] A_err = \"... s\", or A_err=)")
    a_err = _si("A_err", a_err_q, "s")
    for name in ("delta", "tau_c0"):
        if name in explicit:
            raise InputError(f"priors: {name} follows from the grain radius, number density, "
                             f"A and T0 when the grain radius is given; give their errors "
                             f"instead of a {name} prior")
    if "initial_temperature" not in priors:
        raise InputError("a grain radius needs T0 (measured temperatures or an "
                         "initial_temperature prior): delta = A alpha^(2/5) T0^(1/10)")
    if number_density is not None and "number_density" not in priors:
        raise InputError("with a grain radius give number_density_err too (a number density "
                         "without an error would fix tau_c0 from T0 and R)")
    pri = dict(priors)
    pri["grain_radius"] = TruncatedNormal(r, r_err, low=0.0, unit=u.m, name="grain_radius")
    pri["dissipative_constant"] = TruncatedNormal(a, a_err, low=0.0, unit=u.s,
                                                  name="dissipative_constant")
    record: dict[str, Any] = {
        "material": material_record(material),  # its values, A_err and their sources
        "grain_radius": _given(r, r_err, "m", pri["grain_radius"]),
        "dissipative_constant": _given(a, a_err, "s", pri["dissipative_constant"],
                                       material.sources.get("dissipative_constant_err", "")
                                       if knowledge.get("A_err") is None else "given"),
    }
    if "number_density" in pri:
        nd = pri["number_density"]
        record["number_density"] = _given(float(getattr(nd, "mu", math.nan)),
                                          float(getattr(nd, "sigma", math.nan)),
                                          "1 / m3", nd)
    else:
        pri["number_density"] = LogUniform(*N_DEFAULT_RANGE, unit=u.m**-3,
                                           name="number_density")
        record["number_density"] = {"role": "inferred", "unit": "1 / m3",
                                    "prior": pri["number_density"].to_dict()}
    record["initial_temperature"] = {"role": "inferred", "prior":
                                     pri["initial_temperature"].to_dict()}
    record["impact_time"] = {"role": "inferred"}
    record["derived"] = {"delta": "A alpha(R)^(2/5) T0^(1/10)",
                         "tau_c0": "1 / (4 sqrt(pi) g2 (2R)^2 n sqrt(T0))"}
    k_alpha = float(material.alpha(1.0 * u.m).to_value(u.m**-0.5 / u.s**2)) ** 0.4
    known = GrainKnowledge(
        a_prior=pri["dissipative_constant"], n_prior=pri["number_density"].in_unit(u.m**-3),
        k_alpha=k_alpha, t0_si=float(u.Unit(obs.temperature_unit).to(u.m**2 / u.s**2)),
        time_s=float(u.Unit(obs.time_unit).to(u.s)), record=record)
    return pri, known


__all__ = ["GrainKnowledge", "fit_knowledge", "sample_joint", "GRAIN_PARAMETERS",
           "GRAIN_UNITS", "N_DEFAULT_RANGE", "F_MAX"]
