"""The posterior of a polydisperse cloud's dating fit (``docs/mixtures.md``, *The fit*).

Data: per size class ``k`` (radius ``R_k``, class 0 the smallest) and epoch ``t_j``, the
measured ``T_k/m_k`` (velocity dispersion squared per component) and/or ``a2_k``
(:class:`granular_dating.observations.classes.ClassObservations`).  Parameters:

* ``impact_time``, ``tau_c0`` (the mixture's mean collision time per grain at the impact,
  :func:`granular_dating.cloud.scene.mixture_tau_c0`), ``delta`` (``delta_00``, class 0 with
  itself at ``T0``) and ``initial_temperature`` (``T0/m_0`` of class 0, m2/s2-like), as the
  monodisperse fit samples them (log variables but for the impact time);
* the size distribution: ``size_index`` ``q`` (``dN/dR ~ R^-q``), the number fractions of
  the observed classes by the binning rule of
  :func:`granular_dating.cloud.sizes.power_law_fractions` (default,
  ``model_options["size"] = "power"``), or fixed fractions (``model_options["fractions"]``,
  ``size = "fixed"``).

The model of a row ``(t_j, k)``: ``T_k/m_k = T0 (R_0/R_k)^3 u_k(s)`` and ``a2_k(s)`` at
``s = (t_j - t_i)/tau_c0``, ``u_k`` and ``a2_k`` of model ``"closure3"`` through the table of
:mod:`granular_dating.kinetics.mixture_table` (one per set of radii).  The likelihood is the
package's Gaussian one (:class:`granular_dating.inference.likelihood.LogPosterior`) over the
rows; the sampler, its convergence verdicts and the ``Result`` are the monodisperse fit's.
``A alpha^(2/5)`` follows as ``delta / T0^(1/10)`` (of the class-0 pair) and, with a number
density, nothing else: the grain sizes are the observed classes' (``number_density`` is
derived from ``tau_c0`` instead, :func:`granular_dating.cloud.scene.number_density_from_tau`).

A restitution law (``model_options["law"]``, a law of :mod:`granular_dating.physics.laws`
of a kind in :data:`granular_dating.kinetics.mixture_table.TABLE_LAWS`) is taken as the
monodisperse fit takes it (:mod:`granular_dating.inference.lawfit`): ``delta`` is its
``delta_eff`` of class 0 at ``T0``, the pairs scaled as the viscoelastic law's
(:func:`granular_dating.kinetics.evolve_mixture`); its scale ``v_c`` sampled (reported as
``law_scale``) or fixed (``model_options["law_scale"]``; then ``T0`` follows from ``delta``);
a constant law has no scale and its gas does not depend on ``delta``.  The table is built
with the law (``docs/mixtures.md``, *Other restitution laws*).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

import astropy.units as u
import numpy as np

from ..base.validation import InputError
from ..cloud.scene import number_density_from_tau
from ..cloud.sizes import power_law_fractions, power_law_fractions_many
from ..kinetics import lawshape, mixture_error
from ..kinetics.mixture_table import (
    H_LN_DELTA,
    S_MAX,
    MixtureTable,
    _grid,
    build_table,
    law_spacing,
    table_law,
)
from ..observations.classes import ClassObservations
from . import lawfit
from . import priors as priors_mod
from .likelihood import DataArrays, LogPosterior, ParameterSpace

log = logging.getLogger(__name__)

#: Name of the forward model of a polydisperse fit (recorded as the run's model).
MODEL_NAME: str = "mixture_table"

#: The default priors: ``delta`` the monodisperse fit's (log-uniform on
#: ``priors.DELTA_RANGE``), ``q`` uniform on ``priors.Q_PRIOR_RANGE``; a prior given by the
#: user sets the table's range (within ``DELTA_LIMITS`` and ``Q_LIMITS``).
Q_PRIOR_RANGE = priors_mod.Q_PRIOR_RANGE

#: Widest ``delta`` range of a polydisperse fit.
DELTA_LIMITS: tuple[float, float] = (1e-4, 0.3)

#: Widest ``q`` range of the table.
Q_LIMITS: tuple[float, float] = (0.0, 8.0)

#: Spacing of the table's ``q`` nodes.
H_Q: float = 0.3

#: The table of the process's current fit (:attr:`MixtureLogPosterior.table`).
_TABLES: dict[tuple, MixtureTable] = {}

#: Model options of a polydisperse fit.
OPTIONS: tuple[str, ...] = ("size", "fractions", "model_error", "law", "law_scale")

#: The mixture model's error against the direct simulation as the likelihood takes it
#: (``model_error = "include"``, the default of a polydisperse fit): a systematic of each
#: class of relative size ``U_REL`` in ``T_k/m_k`` and absolute ``A2_ABS`` in ``a2_k``, the
#: latter never below the stated bound ``b_a2`` of ``kinetics.mixture_error`` at the walker's
#: ``delta`` (viscoelastic law; it grows to 8e-3 at a size ratio of 10 and delta = 0.3).
#: From docs/mixtures.md (closure3 against the mixture DSMC): the largest deviations of
#: ``T_k/T0`` are 0.14 - 1.28 %, 0.7 % for three classes at delta = 0.15 (case B), and of
#: ``a2_k`` 0.0024 - 0.0153, 0.0037 in case B.
U_REL: float = 0.007
A2_ABS: float = 0.004


def is_polydisperse(observations: Any) -> bool:
    """Whether ``observations`` are per size class (or a scene whose observations are)."""
    obs = getattr(observations, "observations", observations)
    return isinstance(obs, ClassObservations)


@dataclass(frozen=True)
class MixtureSpace(ParameterSpace):
    """The :class:`~granular_dating.inference.likelihood.ParameterSpace` of a polydisperse
    fit, with the observed classes (for the derived quantities of the result)."""

    radius_m: tuple[float, ...] = ()
    fixed_fractions: tuple[float, ...] | None = None
    time_to_s: float = 1.0
    temperature_to_si: float = 1.0

    def fractions(self, q: np.ndarray | None) -> np.ndarray:
        """Number fractions ``(W, K)`` of walkers' ``q`` (or the fixed ones)."""
        if self.fixed_fractions is not None:
            return np.array(self.fixed_fractions)[None, :]
        return power_law_fractions_many(np.array(self.radius_m), np.ravel(q))

    def derived_quantities(self, par: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``number_density`` (m-3) from ``tau_c0`` and ``T0`` of every draw."""
        if "initial_temperature" not in par:
            return {}
        tau = np.asarray(par["tau_c0"], dtype=float) * self.time_to_s
        t0 = np.asarray(par["initial_temperature"], dtype=float) * self.temperature_to_si
        r = np.array(self.radius_m)
        shape = tau.shape
        if self.fixed_fractions is not None:
            n = number_density_from_tau(r, np.array(self.fixed_fractions), tau.ravel(),
                                        t0.ravel())
        else:
            q = np.asarray(par["size_index"], dtype=float).ravel()
            n = number_density_from_tau(r, self.fractions(q), tau.ravel(), t0.ravel())
        return {"number_density": np.asarray(n, dtype=float).reshape(shape)}


@dataclass(frozen=True)
class MixtureLogPosterior(LogPosterior):
    """The log posterior of a polydisperse fit: the monodisperse one over the rows
    ``(epoch, class)`` of the data (``data.time`` repeats an epoch once per class), with the
    mixture table as its forward model.

    Extra fields: ``klass`` (the class of each row), ``radii`` (relative to class 0),
    ``table_args`` (what :func:`granular_dating.kinetics.mixture_table.build_table` needs).
    """

    klass: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    radii: tuple[float, ...] = ()
    table_args: dict[str, Any] = field(default_factory=dict)
    class_error: tuple[float, float] | None = None

    def __getstate__(self) -> dict[str, Any]:
        state = super().__getstate__()
        state.pop("table", None)  # read back from the disk cache on demand
        return state

    @cached_property
    def _fused(self) -> Any:
        return None

    @cached_property
    def table(self) -> MixtureTable:
        """The mixture table of the fit's radii and size family (cached on disk, and kept
        in memory for the process: the restricted copies of the posterior share it)."""
        a = self.table_args
        law = a.get("law")
        key = (self.radii, tuple(np.asarray(a["p_nodes"]).tolist()),
               np.asarray(a["fractions"]).tobytes(), tuple(a["delta_range"]),
               a.get("h_ln_delta", H_LN_DELTA), None if law is None else lawshape.shape_key(law))
        if key not in _TABLES:
            _TABLES.clear()  # one table at a time (a few MB)
            _TABLES[key] = build_table(np.array(self.radii), a["p_nodes"], a["fractions"],
                                       a["delta_range"],
                                       h_ln_delta=a.get("h_ln_delta", H_LN_DELTA), law=law)
        return _TABLES[key]

    def restricted(self, impact_range: tuple[float, float]) -> MixtureLogPosterior:
        """The same density restricted to an impact-time interval."""
        return replace(self, impact_range=(float(impact_range[0]), float(impact_range[1])))

    def with_space(self, space: ParameterSpace) -> MixtureLogPosterior:
        """The same density in other sampling variables."""
        return replace(self, space=space)

    def predict_rows(self, par: dict[str, np.ndarray], times: np.ndarray, klass: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Model ``a2_k`` and ``T_k/m_k`` (``temperature_unit``) of rows ``(times, klass)``
        for walkers ``par`` (arrays (W,)): each ``(W, R)``.  Times before the impact give the
        values at the impact."""
        ti = np.asarray(par["impact_time"], dtype=float)
        tc = np.asarray(par["tau_c0"], dtype=float)
        tau = np.clip((np.asarray(times, dtype=float)[None, :] - ti[:, None]) / tc[:, None],
                      0.0, S_MAX)
        q = par.get("size_index")
        u_, a2 = self.table.evaluate(tau, np.asarray(klass, dtype=np.int64),
                                     np.asarray(par["delta"], dtype=float),
                                     None if q is None else np.asarray(q, dtype=float))
        per_mass = np.array(self.radii, dtype=float)[np.asarray(klass)] ** -3.0
        if "initial_temperature" in par:
            temp = u_ * per_mass[None, :] * np.asarray(par["initial_temperature"],
                                                       dtype=float)[:, None]
        else:
            temp = np.full_like(u_, np.nan)
        return a2, temp

    def _gauss(self, a2m: np.ndarray, tm: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """The Gaussian log likelihood of the rows, with (``class_error``) the model's error
        as one fully correlated systematic per class and quantity, marginalised: the truth
        is ``model + b_k s`` with ``b_k ~ N(0, 1)`` for the rows of class ``k``,
        ``s = u_rel T_model`` for ``T_k/m_k`` and ``s = a2_abs`` for ``a2_k`` (for the
        viscoelastic law at least the stated bound at the walker's ``delta``).  The classes'
        row blocks are disjoint and the data's errors independent, so each block is a
        Sherman-Morrison update: ``+ v_k^2/(2 M_k) - ln(M_k)/2``, ``v_k = sum s r / e^2``,
        ``M_k = 1 + sum s^2 / e^2`` over the block's rows."""
        total = super()._gauss(a2m, tm, delta)
        if self.class_error is None:
            return total
        u_rel, a2_abs = self.class_error
        g = self.data.gauss_terms
        K = len(self.radii)
        for idx, model, data, inv_err, scale in (
                (g.it, tm, g.t, g.inv_t_err, None), (g.ia, a2m, g.a2, g.inv_a2_err, a2_abs)):
            if not idx.size:
                continue
            r = model[:, idx] - data
            if scale is None:
                sd = u_rel * np.abs(model[:, idx])
            elif self.table_args.get("law") is None:  # the viscoelastic law's stated bound
                ratio = self.radii[-1] / self.radii[0]
                sd = np.broadcast_to(np.maximum(scale, mixture_error.a2_bound(delta, ratio))
                                     [:, None], r.shape)
            else:
                sd = np.full(r.shape, scale)
            w = inv_err**2
            onehot = np.eye(K)[self.klass[idx]]  # (rows, K)
            v = (sd * r * w) @ onehot
            m = 1.0 + (sd * sd * w) @ onehot
            with np.errstate(invalid="ignore", divide="ignore"):
                total = total + 0.5 * np.sum(v * v / m, axis=1) - 0.5 * np.sum(np.log(m), axis=1)
        total[~np.isfinite(total)] = -np.inf
        return total

    def predict(self, par: dict[str, np.ndarray], times: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """Model ``a2`` and ``T/m`` at the data's rows (default), or at ``times`` for
        class 0 (the smallest grains; :meth:`predict_rows` for any class)."""
        if times is None:
            return self.predict_rows(par, self.data.time, self.klass)
        times = np.asarray(times, dtype=float)
        return self.predict_rows(par, times, np.zeros(times.size, dtype=np.int64))


def _rows_data(obs: ClassObservations) -> tuple[DataArrays, np.ndarray]:
    rows = obs.rows()
    cov = rows["cov"]
    if cov is not None:
        both = np.isfinite(rows["a2"]) & np.isfinite(rows["temperature"])
        cov = np.where(both[:, None, None], cov, np.nan)
    return DataArrays(time=rows["time"], a2=rows["a2"], a2_err=rows["a2_err"],
                      temperature=rows["temperature"],
                      temperature_err=rows["temperature_err"], cov=cov), rows["klass"]


def _options(model: str, model_options: dict[str, Any] | None, K: int
             ) -> tuple[str, np.ndarray | None, str]:
    opts = {k: v for k, v in dict(model_options or {}).items()
            if k not in ("law", "law_scale")}  # (law_setup reads those)
    unknown = sorted(set(opts) - set(OPTIONS) - {"accelerate"})
    if unknown:
        raise InputError(f"a polydisperse fit: unknown model option {unknown[0]!r}; allowed: "
                         f"{', '.join(OPTIONS)}")
    if model not in ("auto", "closure3", MODEL_NAME):
        raise InputError(f"a polydisperse fit uses the mixture model closure3 (through its "
                         f"table); model {model!r} is for identical grains")
    fractions = opts.get("fractions")
    size = opts.get("size", "fixed" if fractions is not None else "power")
    if size not in ("power", "fixed"):
        raise InputError(f"model option size must be \"power\" (sample q) or \"fixed\" "
                         f"(given fractions), got {size!r}")
    if size == "fixed":
        if fractions is None:
            raise InputError("model option size = \"fixed\" needs fractions = [...] (one per "
                             "observed class)")
        x = np.asarray(fractions, dtype=float)
        if x.shape != (K,) or not np.all(np.isfinite(x) & (x > 0)) or abs(x.sum() - 1) > 1e-6:
            raise InputError(f"model option fractions: {K} number fractions > 0 summing to 1 "
                             f"(one per observed class, smallest first), got {fractions!r}")
        return size, x / x.sum(), _error_choice(opts)
    if fractions is not None:
        raise InputError("model option fractions is used only with size = \"fixed\"")
    return size, None, _error_choice(opts)


def _error_choice(opts: dict[str, Any]) -> str:
    choice = opts.get("model_error")
    if choice is None:
        return "include"
    if choice not in ("include", "ignore"):
        raise InputError(f"model_error must be \"include\" or \"ignore\", got {choice!r}")
    return choice


def _support(prior: Any, limits: tuple[float, float], name: str, where: str = ""
             ) -> tuple[float, float]:
    lo, hi = (float(v) for v in prior.support)
    if lo < limits[0] or hi > limits[1]:
        raise InputError(f"a polydisperse fit: the {name} prior's support [{lo:g}, {hi:g}] "
                         f"must lie within [{limits[0]:.4g}, {limits[1]:.4g}] (the mixture "
                         f"table's range{where})")
    return lo, hi


def law_setup(law: Any, choice: Any = None, scale_prior: Any = None) -> lawfit.LawSetup | None:
    """How a polydisperse fit takes a restitution law (``None``: the viscoelastic law of the
    default fit).

    Parameters
    ----------
    law : restitution law or None
        A law of :mod:`granular_dating.physics.laws` (or a scene file's ``SceneLaw``).
    choice : {"sampled", "fixed"} or None
        ``model_options["law_scale"]``; default sampled with a prior on the scale or for a
        scene file's law without its scale, else fixed.
    scale_prior : Prior or None
        The prior on the law's scale ``law_scale`` (m/s).

    Returns
    -------
    LawSetup or None
        ``scale`` ``"sampled"``, ``"fixed"`` or ``"none"`` (a constant law), ``delta_range``
        the law's domain in ``delta_eff`` (``None`` for a constant law: its gas does not
        depend on ``delta``), ``domain`` ``"provisional"`` for a law other than the
        viscoelastic one (the mixture model was measured against direct simulation for
        that law only).

    Raises
    ------
    InputError
        Not a law, a law the mixture table does not take (a kink in ``eps``), a scale choice
        that is not ``"sampled"``/``"fixed"``, or a scale for a law that has none.
    """
    if law is None:
        if choice is not None or scale_prior is not None:
            raise InputError("law_scale (a prior or a choice) given without a restitution law")
        return None
    if choice is None and getattr(law, "scale_given", True) is False:
        choice = "sampled"  # a scene file's law without its scale
    law = getattr(law, "law", law)  # a scene file's SceneLaw
    try:
        table_law(law)
    except InputError as err:
        raise InputError(f"a polydisperse fit: {err}") from None
    if choice is not None and choice not in lawfit.SCALE_CHOICES:
        raise InputError(f"law_scale must be one of {', '.join(lawfit.SCALE_CHOICES)}, got "
                         f"{choice!r}")
    if law.kind == "constant":
        if choice == "sampled" or scale_prior is not None:
            raise InputError("law_scale: a constant restitution law has no speed scale to "
                             "sample; drop law_scale (and its prior)")
        return lawfit.LawSetup(law, MODEL_NAME, {}, None, None, "none", "provisional")
    scale = choice or ("sampled" if scale_prior is not None else "fixed")
    if law.kind == "viscoelastic":
        return lawfit.LawSetup(law, MODEL_NAME, {}, None, DELTA_LIMITS, scale)
    lo, hi = lawshape.law_delta_range(law, "closure3")
    return lawfit.LawSetup(law, MODEL_NAME, {}, None, (lo, hi), scale, "provisional")


def _split_scale_prior(given: dict[str, Any]) -> tuple[dict[str, Any], Any]:
    """``(priors without the law scale's, its prior in m/s or None)``."""
    found = [k for k in lawfit.SCALE_PRIOR_NAMES if k in given]
    if len(found) > 1:
        raise InputError("priors: give law_scale or v_c, not both (the same speed scale)")
    if not found:
        return given, None
    rest = {k: v for k, v in given.items() if k != found[0]}
    return rest, lawfit.scale_prior(given[found[0]], where=f"priors {found[0]}")


def _explicit(given: dict[str, Any], obs: ClassObservations) -> set[str]:
    """The names of the priors given that are not the documented defaults (a scene file
    fills those in)."""
    out = set()
    for k, p in given.items():
        try:
            default = priors_mod.default_prior(k, obs)
        except (InputError, AttributeError, KeyError):
            out.add(k)
            continue
        if not lawfit.is_default(p, default):
            out.add(k)
    return out


def _law_priors(setup: lawfit.LawSetup | None, pri: dict[str, Any], given: dict[str, Any],
                scale_prior: Any, obs: ClassObservations
                ) -> tuple[dict[str, Any], lawfit.LawScale | None]:
    """The priors of a fit with a law and its :class:`~granular_dating.inference.lawfit.LawScale`
    (:func:`granular_dating.inference.lawfit.fit_priors`: a fixed scale turns the ``T0``
    prior into the ``delta`` prior; a law's default ``delta`` prior is its domain)."""
    if setup is None or setup.scale == "none":
        return pri, None
    if setup.scale == "sampled" and scale_prior is not None and not obs.has_temperature \
            and "initial_temperature" not in pri:
        raise InputError("a prior on the law's scale needs T0 (measured temperatures or an "
                         "initial_temperature prior): v_c = sqrt(T0) / delta^5")
    return lawfit.fit_priors(setup, pri, _explicit(given, obs), scale_prior,
                             obs.temperature_unit)


def _law_info(setup: lawfit.LawSetup | None, scale_prior: Any) -> tuple[dict[str, Any], list[str]]:
    """``model_info["law"]`` of a fit with a law (empty without one) and its warnings."""
    if setup is None:
        return {}, []
    rec = setup.record()
    if setup.scale == "sampled":
        rec["law_scale_prior"] = (
            scale_prior.to_dict() if scale_prior is not None else
            "none of its own: delta log-uniform over the law's domain (docs/dating.md)")
    if setup.domain != "provisional":
        return {"law": rec}, []
    where = ("its gas does not depend on delta (delta is sampled from its prior alone)"
             if setup.scale == "none" else
             f"its domain delta in [{setup.delta_range[0]:.3g}, {setup.delta_range[1]:.3g}] "
             "is the monodisperse closure3's")
    return {"law": rec}, [
        f"law {setup.law.kind}: the mixture model's error was measured against direct "
        f"simulation for the viscoelastic law and checked on four cases of constant and "
        f"exponential laws only; its included model error is the viscoelastic law's, and "
        f"{where} (docs/mixtures.md, Other restitution laws)"]


def build_logpost(observations: Any, priors: Any = None, *, model: str = "auto",
                  model_options: dict[str, Any] | None = None, number_density: Any = None,
                  number_density_err: Any = None, tolerance: float | None = None,
                  knowledge: dict[str, Any] | None = None
                  ) -> tuple[MixtureLogPosterior, dict[str, Any], dict[str, Any], Any, None]:
    """The posterior of a polydisperse fit: ``(logpost, model_info, priors, observations,
    None)`` in the form of :func:`granular_dating.inference.sampling.build_logpost`."""
    obs = observations
    if not isinstance(obs, ClassObservations):
        raise InputError("a polydisperse fit needs ClassObservations")
    if knowledge is not None:
        raise InputError("a polydisperse fit takes the grain radii from the observed classes; "
                         "drop grain_radius_err (and the material's A error)")
    if number_density is not None or number_density_err is not None:
        log.info("a polydisperse fit derives the number density from tau_c0 and the classes; "
                 "the given number density is not used")
    size, fixed, error_choice = _options(model, model_options, obs.K)
    opts = dict(model_options or {})
    given = {} if priors is None else {k: priors[k] for k in priors}
    given, scale_prior = _split_scale_prior(given)
    setup = law_setup(opts.get("law"), opts.get("law_scale"), scale_prior)
    notes = []
    if error_choice == "include" and obs.cov is not None:
        notes.append("model error: a polydisperse fit of raw samples does not include the "
                     "mixture model's error (0.7 % in T_k, 0.004 in a2_k, docs/mixtures.md); "
                     "with data errors near those the posterior is too narrow")
        error_choice = "ignore"
    wanted = ["impact_time", "delta", "tau_c0"]
    if obs.has_temperature or "initial_temperature" in given:  # as the monodisperse fit
        wanted.append("initial_temperature")
    if size == "power":
        wanted.append("size_index")
    elif "size_index" in given and given["size_index"].to_dict() == priors_mod.default_prior(
            "size_index", obs).to_dict():
        given.pop("size_index")  # the default a scene fills in; the fractions are fixed
    unknown = sorted(set(given) - set(wanted))
    if unknown:
        why = (" (the number density is derived from tau_c0 and the classes: drop "
               "number_density_err)" if unknown[0] == "number_density" else "")
        raise InputError(f"a polydisperse fit: prior on {unknown[0]!r} not used{why}; "
                         f"parameters: {', '.join(wanted)}")
    units = priors_mod.parameter_units(obs)
    pri: dict[str, Any] = {}
    for k in wanted:
        if k in given:
            p = given[k]
            pri[k] = p.in_unit(units[k]) if k in units else p
        else:
            pri[k] = priors_mod.default_prior(k, obs)
    pri, scale = _law_priors(setup, pri, given, scale_prior, obs)
    wanted = [k for k in wanted if k in pri]  # a fixed law scale: T0 follows from delta
    law = None if setup is None else table_law(setup.law)
    limits = DELTA_LIMITS if setup is None or setup.delta_range is None else setup.delta_range
    dlo, dhi = _support(pri["delta"], limits, "delta",
                        "" if law is None else f" for the {law.kind} law")
    radii_m = obs.radius_m
    rel = radii_m / radii_m[0]
    if size == "power":
        qlo, qhi = _support(pri["size_index"], Q_LIMITS, "size_index")
        p_nodes = _grid(qlo, qhi, H_Q)
        p_nodes = p_nodes[(p_nodes >= Q_LIMITS[0] - 1) & (p_nodes <= Q_LIMITS[1] + 1)]
        fractions = np.array([power_law_fractions(rel, max(q, 0.0)) for q in p_nodes])
    else:
        p_nodes = np.zeros(1)
        fractions = fixed[None, :]
    if not mixture_error.in_domain(obs.K, rel[-1]):
        dom = mixture_error.DOMAIN
        notes.append(f"validity: {obs.K} classes with a size ratio of {rel[-1]:.3g}: the "
                     "mixture model's error was measured against the direct simulation for "
                     f"at most {dom['classes'][1]:.0f} classes and size ratios to "
                     f"{dom['ratio'][1]:g} (docs/mixtures.md); beyond, its included error "
                     "is not stated")
    names = tuple(wanted)
    space = MixtureSpace(
        names=names, priors=tuple(pri[n] for n in names),
        log_scale=tuple(n in ("delta", "tau_c0", "initial_temperature") for n in names),
        law=scale, radius_m=tuple(float(r) for r in radii_m),
        fixed_fractions=None if fixed is None else tuple(float(x) for x in fixed),
        time_to_s=float(u.Unit(obs.time_unit).to(u.s)),
        temperature_to_si=float(u.Unit(obs.temperature_unit).to(u.m**2 / u.s**2)))
    data, klass = _rows_data(obs)
    table_args = {"p_nodes": p_nodes, "fractions": fractions, "delta_range": (dlo, dhi),
                  "law": law, "h_ln_delta": law_spacing(law)}
    record = {"size": size, "model_error": error_choice} | (
        {} if fixed is None else {"fractions": [float(x) for x in fixed]}) | (
        {} if law is None else {"law": lawshape.shape_key(law), "law_scale": setup.scale})
    law_info, law_notes = _law_info(setup, scale_prior)
    notes.extend(law_notes)
    logpost = MixtureLogPosterior(space, data, MODEL_NAME, record, delta_range=(dlo, dhi),
                                  t_max=S_MAX, klass=klass, radii=tuple(float(r) for r in rel),
                                  table_args=table_args,
                                  class_error=(U_REL, A2_ABS) if error_choice == "include"
                                  else None)
    logpost.table  # noqa: B018 - built (or read) before the sampler starts
    info = {
        "model": "closure3 (mixture)",  # not the monodisperse closure3 of kinetics.MODELS
        "method": "mixture table (docs/mixtures.md, The fit)" + (
            "" if law is None else f", built with the {law.kind} law"),
        "polydisperse": {
            "grain_radius": [f"{r:.10g} {obs.radius_unit}" for r in obs.radius],
            "size": size,
            "fractions": None if fixed is None else [float(x) for x in fixed],
            "size_rule": "x_k ~ integral of R^-q over log bins centred on the classes "
                         "(granular_dating.cloud.sizes.power_law_fractions)",
            "t_max_tau_c0": S_MAX,
        },
        "delta_range": [dlo, dhi],
        "smallest_temperature_error": float(np.nanmin(
            obs.temperature_err / obs.temperature)) if obs.has_temperature else None,
        "smallest_a2_error": float(np.nanmin(obs.a2_err)) if obs.has_a2 else None,
        "model_error": ({"mode": "include", "per_class": True, "u_rel": U_REL, "a2_abs": A2_ABS,
                         "a2_abs_at_least": ("the stated bound at delta" if law is None
                                             else None),
                         "source": "docs/mixtures.md (closure3 against the mixture DSMC)"}
                        if error_choice == "include" else {"mode": "ignore"}),
        "warnings": notes,
    } | law_info
    return logpost, info, pri, obs, None


__all__ = ["MixtureLogPosterior", "MixtureSpace", "build_logpost", "is_polydisperse",
           "law_setup", "MODEL_NAME", "Q_PRIOR_RANGE"]
