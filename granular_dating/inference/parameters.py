"""The parameters of a dating fit, in one table: name, unit kind, label, log scale, meaning.

Every wording of a parameter and every choice of a log scale is read from :data:`PARAMETERS`:
the priors' labels (:mod:`granular_dating.inference.priors`), the summary and the DataTree
attributes (:mod:`granular_dating.outputs.results`) and the figures' axes
(:mod:`granular_dating.outputs.plots`).  The sampled parameters come first, in the order of the fit;
the derived ones follow (``docs/dating.md``, "Parameters"; the relations are those of
``docs/theory.md``). """

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import astropy.units as u

from ..physics.constants import A_ALPHA25_UNIT

#: Unit kinds: ``"time"`` is the observer's time unit of the scene (``time_unit``),
#: ``"temperature"`` a granular temperature per unit mass (m^2/s^2), ``"number_density"``
#: 1/m^3, ``"length"`` m, ``"A_alpha25"`` (s/m)^(1/5), ``"speed"`` m/s, ``"seconds"`` s
#: (a material constant, not the observer's clock), ``"dimensionless"`` none.
UNIT_KINDS: tuple[str, ...] = ("time", "dimensionless", "temperature", "number_density",
                               "A_alpha25", "length", "speed", "seconds")

#: The unit (astropy string) of each unit kind; ``"time"`` and ``"temperature"`` are the
#: scene's ``time_unit`` and ``temperature_unit`` (:func:`unit_of`), these their defaults.
KIND_UNITS: dict[str, str] = {
    "time": "d", "dimensionless": "", "temperature": "m2 / s2", "number_density": "1 / m3",
    "A_alpha25": A_ALPHA25_UNIT, "length": "m", "speed": "m / s", "seconds": "s",
}


@dataclass(frozen=True)
class Parameter:
    """One parameter of a fit.

    Attributes
    ----------
    name : str
        Key in scene files, priors, ``summary.json`` and the DataTree.
    unit_kind : str
        One of :data:`UNIT_KINDS`.
    label : str
        Plain-text name for tables, priors and the summary.
    symbol : str
        Short plain-text axis label of the figures (no LaTeX: figures render without TeX).
    log_scaled : bool
        Positive quantity summarised and drawn on a log scale (prior widths, corner axes).
    sampled : bool
        Sampled by the fit (else derived from the sampled ones).
    description : str
        One sentence on what it is.
    """

    name: str
    unit_kind: str
    label: str
    symbol: str
    log_scaled: bool
    sampled: bool
    description: str

    def __post_init__(self) -> None:
        if self.unit_kind not in UNIT_KINDS:
            raise ValueError(f"parameter {self.name}: unit_kind must be one of {UNIT_KINDS}, "
                             f"got {self.unit_kind!r}")


#: Every parameter, sampled ones first.
PARAMETERS: dict[str, Parameter] = {p.name: p for p in (
    Parameter("impact_time", "time", "impact time", "impact time", False, True,
              "Time of the impact on the observer's clock, where a2 was last zero."),
    Parameter("delta", "dimensionless", "dissipation parameter delta", "delta", True, True,
              "delta = A alpha^(2/5) T0^(1/10), the strength of the dissipation."),
    Parameter("tau_c0", "time", "initial mean collision time tau_c(0)", "tau_c(0)", True, True,
              "Mean time between collisions of a grain at the impact."),
    Parameter("initial_temperature", "temperature",
              "initial granular temperature T0 (per unit mass)", "T0", True, True,
              "Granular temperature <v^2>/3 at the impact."),
    Parameter("number_density", "number_density", "number density n", "number density", True,
              True, "Grains per unit volume (a measured input with an error, or fixed)."),
    Parameter("expansion_time", "time", "expansion time t_e", "t_e", True, True,
              "Expansion time 1/H(0) of a homologously expanding cloud (radius over edge "
              "speed at the impact); sampled when it has a prior, else fixed or absent."),
    Parameter("size_index", "dimensionless", "size-distribution index q", "q", False, True,
              "Index of the differential size distribution dN/dR ~ R^-q that sets the "
              "number fractions of a polydisperse cloud's classes (docs/mixtures.md)."),
    Parameter("grain_radius", "length", "grain radius R", "R", True, False,
              "Radius of the grains; sampled (ln R) when it is given with its error, else "
              "descriptive (docs/dating.md, \"What the user knows\")."),
    Parameter("dissipative_constant", "seconds", "dissipative constant A", "A", True, False,
              "Viscoelastic time constant A of the material, delta R / (k T0^(1/10)) when "
              "the grain radius is given (alpha(R)^(2/5) = k / R)."),
    Parameter("A_alpha25", "A_alpha25", "A alpha^(2/5)", "A alpha^(2/5)", True, False,
              "Material constant of the restitution law, delta / T0^(1/10)."),
    Parameter("law_scale", "speed", "restitution-law speed scale v_c", "v_c", True, False,
              "Speed scale of a restitution law eps = f(v / v_c), sqrt(T0) / delta^5 "
              "(delta the law's effective dissipation parameter)."),
    Parameter("grain_diameter", "length", "grain diameter sigma", "grain diameter", True,
              False, "Grain diameter from tau_c(0), n and T0 through the contact value g2."),
    Parameter("age", "time", "age at the last epoch", "age at last epoch", False, False,
              "Time from the impact to the last observed epoch."),
    Parameter("tau_0", "time", "slow time tau_0", "tau_0", True, False,
              "Slow time 5 tau_c(0) / (16 q0 delta) of the theory."),
)}

def unit_of(name: str, time_unit: Any = None, temperature_unit: Any = None) -> str:
    """The unit string of parameter ``name``: that of its unit kind, with the scene's
    ``time_unit`` and ``temperature_unit`` (astropy units or strings) for those kinds."""
    kind = PARAMETERS[name].unit_kind
    scene = {"time": time_unit, "temperature": temperature_unit}.get(kind)
    if scene is None:
        return KIND_UNITS[kind]
    return u.Unit(scene).to_string()


def units_of(time_unit: Any, temperature_unit: Any) -> dict[str, str]:
    """``name -> unit string`` of every parameter (:func:`unit_of`)."""
    return {n: unit_of(n, time_unit, temperature_unit) for n in PARAMETERS}


#: ``name -> label`` (tables, priors, summary).
LABELS: dict[str, str] = {n: p.label for n, p in PARAMETERS.items()}

#: ``name -> symbol`` (figure axes).
SYMBOLS: dict[str, str] = {n: p.symbol for n, p in PARAMETERS.items()}

#: Names of the parameters on a log scale.
LOG_SCALED: frozenset[str] = frozenset(n for n, p in PARAMETERS.items() if p.log_scaled)

#: Names of the sampled parameters, in the order of the fit.
SAMPLED: tuple[str, ...] = tuple(n for n, p in PARAMETERS.items() if p.sampled)

__all__ = ["Parameter", "PARAMETERS", "LABELS", "SYMBOLS", "LOG_SCALED", "SAMPLED",
           "UNIT_KINDS", "KIND_UNITS", "unit_of", "units_of"]
