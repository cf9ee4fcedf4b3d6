"""Dating a cloud with the restitution law of its material (docs/dating.md, "Restitution laws").

For a one-scale law ``eps = f(v / v_c)`` the gas depends on the effective dissipation
parameter ``delta = (sqrt(T0) / v_c)^(1/5)`` alone (docs/theory.md, "Restitution laws"), and
the forward models solve it with the law's ``restitution`` callable ``x -> f(x^5)`` at that
``delta``.  A fit with a law therefore samples the usual variables (impact time, ``delta``,
``tau_c(0)``, ``T0``) and:

* **free scale** (the scale is sampled): the speed scale ``law_scale = v_c = sqrt(T0) /
  delta^5`` (m/s) is derived from ``delta`` and ``T0`` and reported in place of
  ``A_alpha25``.  A prior on it (``[priors] law_scale`` or ``v_c``, :func:`scale_prior`) enters
  as the density of ``ln delta`` given ``T0`` (:class:`LawScale`); without one, ``delta`` is
  log-uniform over the law's domain, i.e. ``v_c`` log-uniform on
  ``[sqrt(T0) / delta_max^5, sqrt(T0) / delta_min^5]`` at each ``T0`` (the documented default);
* **fixed scale** (given with the law, or a tabulated law): ``T0 = (v_c delta^5)^2`` follows
  from ``delta``, so ``initial_temperature`` is no longer sampled (one parameter fewer) and its
  prior becomes that of ``delta`` (:class:`DeltaFromT0`);
* **no scale** (a constant law): Haff's case, model ``"haff"`` with ``epsilon``.

The forward model is ``closure3`` with the law (``"auto"`` or ``"closure3"``; ``"closure"``
may be named), through the law's certified table (:mod:`granular_dating.kinetics.table`)
when it is within the fit's tolerance; a viscoelastic law is today's models and tables.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import astropy.units as u
import numpy as np

from ..base.validation import InputError
from ..kinetics import lawshape
from . import derived
from .priors import DELTA_RANGE, LogUniform, Prior, from_spec

#: The parameter of a law's speed scale, and the scene-file names of its prior.
LAW_SCALE: str = "law_scale"
SCALE_PRIOR_NAMES: tuple[str, ...] = ("law_scale", "v_c")
#: Unit of ``law_scale``.
LAW_SCALE_UNIT: str = derived.LAW_SCALE_UNIT

#: ``model_options["law_scale"]``: whether the law's scale is sampled or fixed.
SCALE_CHOICES: tuple[str, ...] = ("sampled", "fixed")

_SI_TEMPERATURE = u.m**2 / u.s**2


@dataclass(frozen=True)
class LawScale:
    """The speed scale of a fit's restitution law: ``delta = (sqrt(T0) / v_c)^(1/5)``.

    Attributes
    ----------
    t0_si : float
        ``1 temperature_unit`` in m^2/s^2.
    fixed : float or None
        ``v_c`` in m/s when the scale is fixed (then ``T0`` follows from ``delta``), else
        ``None`` (then ``v_c`` follows from ``delta`` and ``T0``).
    prior : Prior or None
        Prior of ``v_c`` (m/s) when the scale is sampled and a prior was given.
    """

    t0_si: float
    fixed: float | None = None
    prior: Prior | None = None

    def v_c(self, delta: np.ndarray, t0: np.ndarray) -> np.ndarray:
        """``v_c = sqrt(T0) / delta^5`` in m/s (``T0`` in the temperature unit)."""
        d = np.asarray(delta, dtype=float)
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            return np.sqrt(np.asarray(t0, dtype=float) * self.t0_si) / d**5

    def t0(self, delta: np.ndarray) -> np.ndarray:
        """``T0 = (v_c delta^5)^2`` in the temperature unit (fixed scale)."""
        d = np.asarray(delta, dtype=float)
        with np.errstate(over="ignore", invalid="ignore"):
            return (self.fixed * d**5) ** 2 / self.t0_si

    @property
    def t0_coefficient(self) -> float:
        """``c`` of ``T0 = c delta^10`` (fixed scale; NaN otherwise)."""
        return math.nan if self.fixed is None else self.fixed**2 / self.t0_si

    def log_density(self, delta: np.ndarray, t0: np.ndarray) -> np.ndarray:
        """Log density of ``ln delta`` given ``T0`` from the prior of ``v_c``:
        ``ln p(v_c) + ln v_c + ln 5`` (``|d ln v_c / d ln delta| = 5``); 0 without a prior."""
        if self.prior is None:
            return np.zeros(np.shape(delta))
        vc = self.v_c(delta, t0)
        with np.errstate(divide="ignore", invalid="ignore"):
            out = np.asarray(self.prior.logpdf(vc), dtype=float) + np.log(vc) + math.log(5.0)
        return np.where(np.isfinite(out), out, -np.inf)


@dataclass(frozen=True)
class DeltaFromT0(Prior):
    """The prior of ``delta`` that a prior of ``T0`` gives when ``T0 = c delta^10`` (a law of
    fixed scale): ``p(delta) = p_T0(c delta^10) 10 c delta^9``.

    A log-uniform ``T0`` prior maps to a log-uniform ``delta`` (:func:`delta_prior_from_t0`
    returns that directly); this class serves the others.
    """

    base: Prior = None  # type: ignore[assignment]
    coefficient: float = 1.0
    unit: u.UnitBase = u.dimensionless_unscaled
    name: str = "delta"
    label: str = ""
    dist: ClassVar[str] = "from_initial_temperature"

    def __post_init__(self) -> None:
        self._init_common()
        if not isinstance(self.base, Prior):
            raise InputError("delta from T0: base must be the initial_temperature prior")
        if not (self.coefficient > 0 and math.isfinite(self.coefficient)):
            raise InputError(f"delta from T0: coefficient must be > 0, got {self.coefficient}")

    def _logpdf_inside(self, x: np.ndarray) -> np.ndarray:
        c = self.coefficient
        with np.errstate(divide="ignore"):
            return (np.asarray(self.base.logpdf(c * x**10), dtype=float)
                    + math.log(10.0 * c) + 9.0 * np.log(x))

    def ppf(self, q: Any) -> np.ndarray:
        q = self._check_q(q)
        t0 = np.maximum(np.asarray(self.base.ppf(q), dtype=float), 0.0)
        return (t0 / self.coefficient) ** 0.1

    @property
    def support(self) -> tuple[float, float]:
        lo, hi = self.base.support
        return ((max(lo, 0.0) / self.coefficient) ** 0.1, (hi / self.coefficient) ** 0.1
                if math.isfinite(hi) else math.inf)

    def _params(self) -> dict[str, float]:
        return {"coefficient": self.coefficient}

    def to_dict(self) -> dict[str, Any]:
        return {"dist": self.dist, "initial_temperature": self.base.to_dict(),
                "coefficient": self.coefficient}

    def in_unit(self, unit: Any) -> Prior:
        if u.Unit(unit) != u.dimensionless_unscaled:
            raise InputError("the delta prior of a law of fixed scale is dimensionless")
        return self


def delta_prior_from_t0(t0_prior: Prior, coefficient: float) -> Prior:
    """The ``delta`` prior of a fixed-scale law from the ``T0`` prior (``T0 = c delta^10``):
    log-uniform stays log-uniform (flat in the sampler's ``ln delta``), others
    :class:`DeltaFromT0`."""
    if isinstance(t0_prior, LogUniform):
        lo, hi = t0_prior.support
        return LogUniform((lo / coefficient) ** 0.1, (hi / coefficient) ** 0.1, name="delta")
    return DeltaFromT0(base=t0_prior, coefficient=coefficient)


def scale_prior(spec: Any, where: str = "[priors] law_scale") -> Prior:
    """The prior of a law's speed scale from its scene-file entry, in m/s.

    Raises
    ------
    InputError
        As :func:`granular_dating.inference.priors.from_spec`; also when its support is not
        positive (a speed scale is > 0).
    """
    prior = spec if isinstance(spec, Prior) else from_spec(LAW_SCALE, spec, unit=LAW_SCALE_UNIT,
                                                           where=where)
    try:
        prior = replace(prior.in_unit(LAW_SCALE_UNIT), name=LAW_SCALE, label="")
    except InputError:
        raise InputError(f"{where}: must be a speed (m/s), got unit {prior.unit}") from None
    if not prior.support[0] >= 0:
        raise InputError(f"{where}: a speed scale is > 0; the prior's support starts at "
                         f"{prior.support[0]:g} {LAW_SCALE_UNIT} (use loguniform or "
                         "truncnormal with low > 0)")
    if not prior.support[1] > 0:
        raise InputError(f"{where}: the prior's support must reach speeds > 0")
    return prior


def _check_law(law: Any) -> None:
    for attr in ("kind", "record", "shape", "restitution"):
        if not hasattr(law, attr):
            raise InputError(f"law must be a restitution law of granular_dating.physics.laws "
                             f"(no {attr!r}), got {type(law).__name__}")


@dataclass(frozen=True)
class LawSetup:
    """How a fit solves a restitution law: the model, its options, the domain and the scale.

    Attributes
    ----------
    law : law object
    model : str
        The model the fit resolves (``"closure3"``, ``"closure"``, ``"haff"``, or any model
        for a viscoelastic law).
    options : dict
        Its options (``restitution=`` the law's callable; ``epsilon=`` for ``"haff"``).
    table : dict or None
        Options of the law's table (``{"base": ..., "law": law}``) when it may serve.
    delta_range : (float, float) or None
        The law's domain in ``delta`` (``None``: the model's own).
    scale : str
        ``"sampled"``, ``"fixed"`` or ``"none"`` (constant law).
    domain : str
        How the domain's upper end is known: ``"measured"`` against direct simulation,
        ``"provisional"`` (:mod:`granular_dating.kinetics.lawshape`), or ``""`` (the model's
        own domain).
    """

    law: Any
    model: str
    options: dict[str, Any]
    table: dict[str, Any] | None
    delta_range: tuple[float, float] | None
    scale: str
    domain: str = ""

    def record(self) -> dict[str, Any]:
        """The summary's ``law`` entry (a sampled scale is recorded as ``v_c = "sampled"``,
        as a scene file's law without its scale: the law's own is a placeholder)."""
        rec = dict(self.law.record())
        if self.scale == "sampled":
            rec["v_c"] = "sampled"
            rec.pop("A_alpha25", None)
        out = {"record": rec, "scale": self.scale,
               "delta_range": None if self.delta_range is None else list(self.delta_range),
               "domain": self.domain or None}
        if self.scale == "sampled":
            out["parameter"] = LAW_SCALE
            out["unit"] = LAW_SCALE_UNIT
        return out


def setup(law: Any, model: str, options: dict[str, Any], scale: str) -> LawSetup:
    """The :class:`LawSetup` of ``law`` for a requested ``model``.

    Raises
    ------
    InputError
        A model that cannot solve the law, a model option that clashes with it, or a scale
        that a law cannot have (a sampled scale for a law whose scale is fixed).
    """
    _check_law(law)
    if scale not in SCALE_CHOICES:
        raise InputError(f"law_scale must be one of {', '.join(SCALE_CHOICES)}, got {scale!r}")
    kind = str(law.kind)
    opts = dict(options)
    if kind == "constant":
        if model not in ("auto", "haff"):
            raise InputError(f"a constant restitution law is Haff's case: model must be 'auto' "
                             f"or 'haff', got {model!r}")
        eps = float(np.asarray(law.shape(np.ones(1)), dtype=float).reshape(-1)[0])
        return LawSetup(law, "haff", {**opts, "epsilon": eps}, None, None, "none")
    if scale == "sampled" and not bool(getattr(law, "free_scale", False)):
        raise InputError(f"the {kind} law has a fixed scale: it cannot be sampled "
                         "(no [priors] law_scale, no law_scale = 'sampled')")
    if kind == "viscoelastic":  # today's models, on today's default delta range
        return LawSetup(law, model, opts, None, DELTA_RANGE, scale)
    if "restitution" in opts:
        raise InputError("model option restitution clashes with the law: give one of them")
    name = "closure3" if model == "auto" else model
    if name not in lawshape.LAW_BASES:
        raise InputError(f"model {model!r} cannot solve a {kind} restitution law; use "
                         f"{' or '.join(map(repr, ('auto',) + lawshape.LAW_BASES))}")
    how = lawshape.law_domain(law, name)[2]
    d_range = lawshape.law_delta_range(law, name)
    table = {"base": name, "law": law} if not opts else None
    return LawSetup(law, name, {**opts, "restitution": lawshape.restitution_of(law)}, table,
                    d_range, scale, how)


def law_scale(setup_: LawSetup, t0_si: float, prior: Prior | None) -> LawScale:
    """The :class:`LawScale` of a fit (``t0_si``: 1 temperature unit in m^2/s^2)."""
    fixed = None
    if setup_.scale == "fixed":
        scale = setup_.law.scale
        fixed = float(u.Quantity(scale).to_value(u.m / u.s))
    return LawScale(float(t0_si), fixed, prior)


def default_delta_prior(setup_: LawSetup) -> Prior:
    """The documented default ``delta`` prior of a law: log-uniform over its domain."""
    lo, hi = setup_.delta_range
    return LogUniform(lo, hi, name="delta")


def is_default(prior: Prior, default: Prior) -> bool:
    """Whether ``prior`` is the documented default (a scene file fills it in)."""
    return type(prior) is type(default) and prior.to_dict() == default.to_dict()


def fit_priors(setup_: LawSetup, pri: dict[str, Prior], explicit: set[str],
               scale_prior_: Prior | None, temperature_unit: Any
               ) -> tuple[dict[str, Prior], LawScale | None]:
    """The priors of a law's fit and its :class:`LawScale` (``None`` without a scale).

    ``pri``: the fit's priors with the defaults filled in (the observations' units);
    ``explicit``: the names given by the user (not defaults).  A fixed scale turns the
    ``T0`` prior into the ``delta`` prior; a law's default ``delta`` prior is its domain
    (:func:`default_delta_prior`); a log-uniform ``delta`` prior is cut to the domain.

    Raises
    ------
    InputError
        Priors that say the same thing twice (``delta`` and ``T0`` for a fixed scale,
        ``delta`` and ``law_scale`` for a sampled one), a scale prior without a sampled
        scale, or a ``delta`` prior outside the law's domain.
    """
    if scale_prior_ is not None and setup_.scale != "sampled":
        raise InputError(f"[priors] law_scale: the {setup_.law.kind} law's scale is "
                         f"{setup_.scale}, not sampled")
    if setup_.scale == "none":
        return dict(pri), None
    t0_si = float(u.Unit(temperature_unit).to(_SI_TEMPERATURE))
    scale = law_scale(setup_, t0_si, scale_prior_)
    out = dict(pri)
    if setup_.scale == "fixed":
        if "delta" in explicit and "initial_temperature" in explicit:
            raise InputError("a law of fixed scale gives T0 from delta (T0 = (v_c delta^5)^2): "
                             "give a prior on delta or on initial_temperature, not both")
        t0_prior = out.pop("initial_temperature", None)
        if t0_prior is not None and "delta" not in explicit:
            out["delta"] = delta_prior_from_t0(t0_prior, scale.t0_coefficient)
        elif "delta" not in explicit and setup_.delta_range is not None:
            out["delta"] = default_delta_prior(setup_)
    else:
        if scale_prior_ is not None and "delta" in explicit:
            raise InputError("give a prior on law_scale or on delta, not both (delta = "
                             "(sqrt(T0) / v_c)^(1/5))")
        if "delta" not in explicit and setup_.delta_range is not None:
            out["delta"] = default_delta_prior(setup_)
    if "delta" not in explicit or setup_.law.kind != "viscoelastic":  # (a law's domain
        out["delta"] = _within(out["delta"], setup_.delta_range)  # bounds its likelihood)
    return out, scale


def _within(prior: Prior, d_range: tuple[float, float] | None) -> Prior:
    """A log-uniform ``delta`` prior cut to the law's domain (others are left to the
    likelihood's domain, which refuses the walkers outside)."""
    if d_range is None:
        return prior
    lo, hi = prior.support
    new_lo, new_hi = max(lo, d_range[0]), min(hi, d_range[1])
    if not new_lo < new_hi:
        raise InputError(f"the delta prior [{lo:.4g}, {hi:.4g}] (with a fixed law scale: the "
                         f"T0 prior mapped to delta) lies outside the law's domain "
                         f"[{d_range[0]:.4g}, {d_range[1]:.4g}]")
    if isinstance(prior, LogUniform) and (new_lo, new_hi) != (lo, hi):
        return LogUniform(new_lo, new_hi, name="delta")
    return prior


def resolve(setup_: LawSetup, *, accelerate: bool, tolerance_a2: float | None,
            tolerance_u: float | None, delta_range: tuple[float, float]
            ) -> tuple[str, dict[str, Any], dict[str, Any]]:
    """The model a law's fit evaluates: its certified table when ``accelerate`` and its
    stated error is within the tolerances, else the base model solved with the law;
    ``(name, options, model_info)`` with the keys of
    :func:`granular_dating.kinetics.auto.resolve` and ``law``."""
    from ..kinetics import table  # deferred: kinetics.table, 3.1 s

    tol_a2 = 1e-3 if tolerance_a2 is None else float(tolerance_a2)
    tol_u = math.inf if tolerance_u is None else float(tolerance_u)
    name, opts = setup_.model, dict(setup_.options)
    num_a2 = num_u = 0.0
    reason = ("accelerate = false: solved directly" if not accelerate
              else f"model options {sorted(set(opts) - {'restitution'})} given: solved directly")
    label = f"{setup_.model}|{lawshape.shape_label(setup_.law)}"
    candidates = []
    if setup_.table is not None and accelerate:
        t_info = table.info(setup_.table["base"], setup_.law)
        e_a2, e_u = t_info.max_abs_a2_error, t_info.max_rel_u_error
        ok = e_a2 <= tol_a2 and e_u <= tol_u
        candidates.append({"label": f"table[{label}]", "method": "table",
                           "deviation_a2": e_a2, "deviation_u": e_u, "chosen": ok})
        if ok:
            name, opts = "table", dict(setup_.table)
            num_a2, num_u = e_a2, e_u
            reason = (f"{label} through its certified table (stated error |da2| <= "
                      f"{e_a2:.1e}, |du/u| <= {e_u:.1e}, within the fit's tolerance "
                      f"|da2| <= {tol_a2:.2g})")
        else:
            reason = (f"the table of {label} states |da2| <= {e_a2:.1e}, |du/u| <= "
                      f"{e_u:.1e}, more than the fit's tolerance: solved directly")
    candidates.append({"label": label, "method": "direct", "deviation_a2": 0.0,
                       "deviation_u": 0.0, "chosen": name != "table"})
    lo, hi = (float(v) for v in delta_range)
    lo_d, hi_d = setup_.delta_range
    info: dict[str, Any] = {
        "requested": setup_.model, "tolerance_a2": tol_a2,
        "tolerance_u": None if not math.isfinite(tol_u) else tol_u,
        "reason": reason, "candidates": candidates, "model": setup_.model,
        "method": "table" if name == "table" else "direct",
        "label": f"table[{label}]" if name == "table" else label,
        "options": {k: (lawshape.shape_record(v) if k == "law" else
                        lawshape.shape_label(setup_.law) if k == "restitution" else v)
                    for k, v in opts.items()},
        "numerical_error_a2": num_a2, "numerical_error_u": num_u,
        "numerical_error_within_tolerance": bool(num_a2 <= tol_a2 and num_u <= tol_u),
        "physics_error_a2": None, "physics_error_u": None,
        "physics_error_source": (
            "the law's domain measured against direct simulation (docs/validation.md, "
            "restitution-law families)" if setup_.domain == "measured" else
            "not measured against direct simulation for this law"),
        "error_a2": None, "error_u": None, "delta_range": [lo, hi],
        "law": setup_.record(),
        "warnings": [] if setup_.domain == "measured" else [
            f"law {setup_.law.kind}: {setup_.model} was not measured against direct "
            f"simulation for this law; its domain delta in [{lo_d:.3g}, {hi_d:.3g}] is "
            f"provisional (thermal restitution eps_T >= {lawshape.EPS_THERMAL_MIN:g})"],
    }
    return name, opts, info


def domain_warnings(law: Any, model: str, delta: np.ndarray) -> list[str]:
    """The posterior against the law's measured domain: the warning of
    :func:`granular_dating.kinetics.law_validity.check_law_domain` at the posterior median
    ``theta0 = sqrt(2) delta^5`` (none inside it, or for the viscoelastic law's own models)."""
    from ..kinetics import law_validity  # deferred: law_validity, 3.7 s, shipped data

    d = np.asarray(delta, dtype=float)
    d = d[np.isfinite(d)]
    if not d.size or model not in law_validity.LAW_MODELS:
        return []
    theta0 = math.sqrt(2.0) * float(np.median(d)) ** 5
    try:
        msg = law_validity.check_law_domain(law, theta0, model)
    except InputError as err:
        msg = str(err)
    return [] if msg is None else [f"validity: {msg}"]


__all__ = ["LAW_SCALE", "LAW_SCALE_UNIT", "SCALE_PRIOR_NAMES", "SCALE_CHOICES", "LawScale",
           "DeltaFromT0", "delta_prior_from_t0", "scale_prior", "LawSetup", "setup",
           "law_scale", "default_delta_prior", "is_default", "fit_priors", "resolve",
           "domain_warnings"]
