"""The posterior density of a dating fit, in the sampler's variables.

The observer measures ``a2`` and/or the granular temperature ``T`` at epochs ``t_k`` of their
own clock.  For parameters (impact time ``t_i``, ``delta``, ``tau_c(0)``, ``T0``) the forward
model (:mod:`granular_dating.kinetics`) is evaluated at the dimensionless times
``(t_k - t_i) / tau_c(0)`` and compared with the data through a Gaussian likelihood (with the
per-epoch ``(a2, T)`` covariance when the observations carry one, e.g. from raw velocity
samples).

The sampler works in *sampling variables*: the impact time as it is (or the power-law origin,
and/or their log age from the first epoch, :class:`ParameterSpace`), and the logarithm of every
positive scale parameter (``delta``, ``tau_c0``, ``initial_temperature``), so that the
posterior is closer to Gaussian and ensemble moves are scale free.  The density returned by
:class:`LogPosterior` is the density of those variables (the prior includes the Jacobian
``d x / d ln x = x``).

Everything here is plain floats (times in the observations' ``time_unit``, temperatures in
their ``temperature_unit``); :class:`LogPosterior` is a picklable object (no closures) that is
vectorised over walkers: ``logpost(theta)`` with ``theta`` of shape ``(W, d)`` returns ``(W,)``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

import numpy as np

from .. import kinetics
from ..base.validation import InputError
from ..physics.timescales import tau_0
from .known import GrainKnowledge, sample_joint
from .lawfit import LawScale
from .modelerror import ModelError, correction
from .priors import LogUniform, Uniform

log = logging.getLogger(__name__)

#: Parameters sampled in log space (positive scale parameters).
LOG_PARAMETERS: frozenset[str] = frozenset({"delta", "tau_c0", "initial_temperature",
                                            "expansion_time", "grain_radius"})

#: Parameters the likelihood knows; ``number_density`` does not enter it (it is a nuisance
#: parameter for the grain size only and is drawn from its prior, see ``docs/dating.md``);
#: ``expansion_time`` (observations' time unit) only for an expanding cloud.
LIKELIHOOD_PARAMETERS: tuple[str, ...] = ("impact_time", "delta", "tau_c0", "initial_temperature",
                                          "expansion_time")

_LOG_2PI = float(np.log(2 * np.pi))


@dataclass(frozen=True)
class ParameterSpace:
    """The sampled parameters, their priors and their sampling variables.

    Attributes
    ----------
    names : tuple of str
        Sampled parameter names, in the order of the columns of ``theta``.
    priors : tuple
        One :class:`granular_dating.inference.priors.Prior` per name, in the observations' units
        (``time_unit`` for times, ``temperature_unit`` for temperatures).
    log_scale : tuple of bool
        Whether the sampling variable is ``ln x`` (else ``x``).
    origin : bool
        If True the ``impact_time`` column holds the *power-law origin*
        ``s = t_i - tau_0`` (``tau_0 = 5 tau_c(0) / (16 q0 delta)``) instead of ``t_i``.  Late
        in the cooling ``T ~ (t - s)^(-5/3)`` and ``a2 ~ delta ((t - t_i)/tau_0)^(-1/6)`` fix
        ``s``, and the remaining degeneracy between ``tau_c(0)``, ``delta`` and ``T0`` is linear
        in the logarithms, which the ensemble moves handle; with ``t_i`` it is a curved ridge.
        The map ``(s, ln delta, ln tau_c0) -> (t_i, ...)`` has unit Jacobian, so the density
        is unchanged.
    age_from : float or None
        If set (the first epoch ``t_1``), the ``impact_time`` column holds the *log age*
        ``ln(t_1 - x)`` of ``x`` = the impact time (or, with ``origin``, the power-law
        origin) instead of ``x``: scale free over default priors that span 1000 windows,
        and the same for any clock zero.  The prior density carries the Jacobian
        ``|dx / dv| = t_1 - x``.
    law : LawScale or None
        The speed scale of a restitution law (:mod:`granular_dating.inference.lawfit`): a
        fixed scale makes ``initial_temperature`` a function of ``delta`` (not a column); a
        prior on a sampled scale adds its density of ``ln delta`` given ``T0``.
    known : GrainKnowledge or None
        What the user knows of the grains (:mod:`granular_dating.inference.known`): the
        ``grain_radius`` column (``ln R``) is sampled and ``(ln delta, ln tau_c0)`` get the
        joint density of ``A`` and ``n`` at each ``(T0, R)``; their own priors are then
        their supports only.
    """

    names: tuple[str, ...]
    priors: tuple[Any, ...]
    log_scale: tuple[bool, ...]
    origin: bool = False
    age_from: float | None = None
    law: LawScale | None = None
    known: GrainKnowledge | None = None

    @property
    def ndim(self) -> int:
        """Number of sampled parameters."""
        return len(self.names)

    def index(self, name: str) -> int:
        """Column of ``name`` in ``theta``."""
        return self.names.index(name)

    def with_origin(self, origin: bool, age_from: float | None = None) -> ParameterSpace:
        """The same parameters with another choice of time variable (``origin`` and/or the
        log age from ``age_from``)."""
        return replace(self, origin=bool(origin),
                       age_from=None if age_from is None else float(age_from))

    @property
    def joint_prior(self) -> bool:
        """Whether the prior has a term beyond the columns' own (a law scale's prior, or the
        grains' known radius, density and ``A``)."""
        return (self.law is not None and self.law.prior is not None) or self.known is not None

    def _log_age_column(self, name: str) -> bool:
        return name == "impact_time" and self.age_from is not None

    def to_physical(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        """Sampling variables ``(..., d)`` -> ``{name: values in the prior's unit}``."""
        theta = np.asarray(theta, dtype=float)
        out = {}
        for j, (name, is_log) in enumerate(zip(self.names, self.log_scale, strict=True)):
            col = theta[..., j]
            if is_log:
                with np.errstate(over="ignore"):
                    out[name] = np.exp(col)
            elif self._log_age_column(name):
                with np.errstate(over="ignore"):
                    out[name] = self.age_from - np.exp(col)
            else:
                out[name] = col.copy()
        if self.origin:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                out["impact_time"] = out["impact_time"] + _tau0(out["tau_c0"], out["delta"])
        if self.law is not None and self.law.fixed is not None:
            out["initial_temperature"] = self.law.t0(out["delta"])
        return out

    def from_physical(self, values: dict[str, Any]) -> np.ndarray:
        """``{name: values}`` -> sampling variables ``(..., d)``."""
        cols = []
        for name, is_log in zip(self.names, self.log_scale, strict=True):
            x = np.asarray(values[name], dtype=float)
            if is_log:
                with np.errstate(divide="ignore", invalid="ignore"):
                    x = np.where(x > 0, np.log(np.where(x > 0, x, 1.0)), -np.inf)
            elif name == "impact_time" and self.origin:
                x = x - _tau0(np.asarray(values["tau_c0"], dtype=float),
                              np.asarray(values["delta"], dtype=float))
            if self._log_age_column(name):
                age = self.age_from - x
                with np.errstate(divide="ignore", invalid="ignore"):
                    x = np.where(age > 0, np.log(np.where(age > 0, age, 1.0)), -np.inf)
            cols.append(x)
        return np.stack(np.broadcast_arrays(*cols), axis=-1)

    @cached_property
    def _flat_columns(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, tuple[int, ...]]:
        """Columns whose prior density is constant in the sampling variable on an interval.

        A uniform prior on a plain variable, or a log-uniform one on a log variable: the
        density of the sampling variable is then a constant on ``[a, b]``.  Returns the
        column indices, ``a``, ``b``, the sum of the constants and the other columns.
        """
        cols, lows, highs, const, rest = [], [], [], 0.0, []
        for j, (name, prior, is_log) in enumerate(
            zip(self.names, self.priors, self.log_scale, strict=True)
        ):
            plain_uniform = isinstance(prior, Uniform) and not is_log
            log_uniform = isinstance(prior, LogUniform) and is_log
            if (plain_uniform or log_uniform) and not (
                    name == "impact_time" and (self.origin or self.age_from is not None)):
                lo, hi = prior.support
                a, b = (np.log(lo), np.log(hi)) if log_uniform else (lo, hi)
                cols.append(j)
                lows.append(a)
                highs.append(b)
                const -= float(np.log(b - a))
            else:
                rest.append(j)
        return np.array(cols, dtype=int), np.array(lows), np.array(highs), const, tuple(rest)

    def log_prior(self, theta: np.ndarray) -> np.ndarray:
        """Log prior density of the *sampling variables* (with the log-transform Jacobian)."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        fin = np.all(np.isfinite(theta), axis=1)
        safe = np.where(fin[:, None], theta, 0.0)
        cols, lows, highs, const, rest = self._flat_columns
        total = np.full(theta.shape[0], const)
        if cols.size:
            sub = safe[:, cols]
            total[~np.all((sub >= lows) & (sub <= highs), axis=1)] = -np.inf
        if rest:
            par = self.to_physical(safe)
            for j in rest:
                lp = np.asarray(self.priors[j].logpdf(par[self.names[j]]), dtype=float)
                jacobian = self.log_scale[j] or self._log_age_column(self.names[j])
                total = total + (lp + safe[:, j] if jacobian else lp)
        if self.joint_prior:
            par = self.to_physical(safe)
            if self.known is not None:
                total = total + self.known.log_density(par["delta"], par["tau_c0"],
                                                       par["initial_temperature"],
                                                       par["grain_radius"])
            else:
                total = total + self.law.log_density(par["delta"], par["initial_temperature"])
        total[~fin | ~np.isfinite(total)] = -np.inf
        return total

    def bounds(self) -> list[tuple[float, float]]:
        """Support of every sampling variable (``-inf``/``inf`` where unbounded).

        With ``origin`` the power-law origin is only bounded above (by the impact time's).
        """
        out = []
        for name, prior, is_log in zip(self.names, self.priors, self.log_scale, strict=True):
            lo, hi = (float(v) for v in prior.support)
            if name == "impact_time" and self.origin:
                lo = -np.inf
            if self._log_age_column(name):
                t1 = float(self.age_from)
                lo, hi = (np.log(t1 - hi) if t1 > hi else -np.inf,
                          np.log(t1 - lo) if np.isfinite(lo) else np.inf)
            if is_log:
                lo = np.log(lo) if lo > 0 else -np.inf
                hi = np.log(hi) if hi > 0 else -np.inf
            out.append((lo, hi))
        return out

    def sample_prior(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """``size`` independent prior draws in sampling variables, shape ``(size, d)``.

        With a prior on a law's scale, ``delta`` is drawn through it: ``v_c`` from its prior,
        ``delta = (sqrt(T0) / v_c)^(1/5)``, kept where inside the ``delta`` prior's support
        (the joint prior of :meth:`log_prior`; after 20 rounds the rest from the ``delta``
        prior itself).
        """
        cols = {name: np.asarray(p.sample(rng, size), dtype=float)
                for name, p in zip(self.names, self.priors, strict=True)}
        if self.known is not None:  # delta and tau_c0 from A and n at each T0 and R
            sample_joint(self.known, cols, {n: self.priors[self.index(n)].support
                                            for n in ("delta", "tau_c0")}, rng)
            return self.from_physical(cols)
        if self.joint_prior:
            lo, hi = self.priors[self.index("delta")].support
            todo = np.arange(size)
            for _ in range(20):
                vc = np.asarray(self.law.prior.sample(rng, todo.size), dtype=float)
                t0 = np.asarray(self.priors[self.index("initial_temperature")].sample(
                    rng, todo.size), dtype=float)
                with np.errstate(divide="ignore", invalid="ignore"):
                    d = (np.sqrt(t0 * self.law.t0_si) / vc) ** 0.2
                ok = (d >= lo) & (d <= hi)
                cols["delta"][todo[ok]] = d[ok]
                cols["initial_temperature"][todo[ok]] = t0[ok]
                todo = todo[~ok]
                if not todo.size:
                    break
        return self.from_physical(cols)

    def prior_quantiles(self, q: np.ndarray) -> np.ndarray:
        """Prior quantiles ``q`` of every sampling variable, shape ``(len(q), d)``."""
        q = np.asarray(q, dtype=float)
        cols = {name: np.asarray(p.ppf(q), dtype=float)
                for name, p in zip(self.names, self.priors, strict=True)}
        return self.from_physical(cols)


def _tau0(tau_c0: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """``tau_0 = 5 tau_c(0) / (16 q0 delta)`` (same unit as ``tau_c0``)."""
    return tau_0(tau_c0, delta)


def make_space(priors: Any, *, origin: bool = False, law: LawScale | None = None,
               known: GrainKnowledge | None = None) -> ParameterSpace:
    """The :class:`ParameterSpace` of a :class:`granular_dating.inference.priors.PriorSet`.

    Only the parameters the likelihood depends on are sampled (``number_density`` is drawn
    from its prior afterwards).  ``impact_time``, ``delta`` and ``tau_c0`` are required.
    ``law``: the speed scale of a restitution law (``initial_temperature`` is then not a
    column if the scale is fixed; a prior on a sampled scale needs it as one).
    ``known``: the grains' radius, density and ``A`` (:mod:`granular_dating.inference.known`;
    adds the ``grain_radius`` column after the others, from ``priors["grain_radius"]``).
    """
    names = [n for n in LIKELIHOOD_PARAMETERS if n in _keys(priors)]
    if known is not None:
        names.append("grain_radius")
    for need in ("impact_time", "delta", "tau_c0"):
        if need not in names:
            raise InputError(f"priors must include {need!r} (got {sorted(_keys(priors))})")
    unknown = sorted(set(_keys(priors)) - set(LIKELIHOOD_PARAMETERS) - {"number_density"}
                     - ({"grain_radius", "dissipative_constant"} if known is not None else set()))
    if unknown:
        raise InputError(
            f"unknown sampled parameter {unknown[0]!r} in priors (known: "
            f"{', '.join(LIKELIHOOD_PARAMETERS + ('number_density',))})"
        )
    if law is not None and law.fixed is not None and "initial_temperature" in names:
        raise InputError("a restitution law of fixed scale gives T0 from delta: no "
                         "initial_temperature prior (it becomes the delta prior)")
    if law is not None and law.prior is not None and "initial_temperature" not in names:
        raise InputError("a prior on the law's scale needs T0 (measured temperatures or an "
                         "initial_temperature prior): v_c = sqrt(T0) / delta^5")
    return ParameterSpace(
        names=tuple(names),
        priors=tuple(priors[n] for n in names),
        log_scale=tuple(n in LOG_PARAMETERS for n in names),
        origin=origin,
        law=law,
        known=known,
    )


def _keys(priors: Any) -> list[str]:
    if hasattr(priors, "keys"):
        return list(priors.keys())
    if hasattr(priors, "priors"):
        return list(priors.priors.keys())
    return list(priors)


def forward_batch(
    tau: np.ndarray, delta: np.ndarray, model: str, options: dict[str, Any] | None = None,
    s_e: Any = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``(u, a2)`` of a forward model for many walkers at once.

    Parameters
    ----------
    tau : ndarray, shape (W, N)
        Times since the impact in units of tau_c(0), >= 0.
    delta : ndarray, shape (W,)
        Dissipation parameter of each walker, dimensionless.
    model : str
        A model of :func:`granular_dating.kinetics.evolve`.
    options : dict, optional
        Model options.
    s_e : float or ndarray, shape (W,), optional
        Expansion time of each walker in units of its ``tau_c(0)``: an expanding cloud
        (:func:`granular_dating.kinetics.expansion.forward_expanding`, or with the option
        ``expansion_table`` :func:`granular_dating.kinetics.expansion_table.solve_batch`).
        ``None``: a fixed volume.

    Returns
    -------
    u, a2 : ndarray, shape (W, N)
        ``T/T0`` and the Sonine coefficient.
    """
    if s_e is not None:
        delta = np.asarray(delta, dtype=float)
        s_e = np.broadcast_to(s_e, delta.shape)
        if (options or {}).get("expansion_table"):
            from ..kinetics.expansion_table import solve_batch  # deferred: expansion_table, 3.4 s

            return solve_batch(tau, delta, s_e, model)
        from ..kinetics.expansion import forward_expanding  # deferred: kinetics.expansion, 3.6 s

        return forward_expanding(tau, delta, s_e, model, options)
    options = dict(options or {})
    tau = np.asarray(tau, dtype=float)
    delta = np.asarray(delta, dtype=float)
    if tau.shape[0] == 0:
        return np.empty_like(tau), np.empty_like(tau)
    u, a2 = kinetics.evolve_batch(tau, delta, model=model, **options)
    return np.asarray(u, dtype=float), np.asarray(a2, dtype=float)


@dataclass(frozen=True)
class DataArrays:
    """The observations as plain float arrays (the likelihood's view of them).

    Attributes
    ----------
    time : ndarray (N,)
        Epochs on the observer's clock, in ``time_unit``, increasing.
    a2, a2_err : ndarray (N,)
        Measured ``a2`` and its standard error (NaN where not measured).
    temperature, temperature_err : ndarray (N,)
        Measured ``T`` and its error in ``temperature_unit`` (NaN where not measured).
    cov : ndarray (N, 2, 2) or None
        Covariance of ``(a2, T)`` per epoch (overrides the errors where both are measured).
    model_error : ModelError or None
        The forward model's error, a correlated systematic of the residuals
        (:mod:`granular_dating.inference.modelerror`, ``model_error = "include"``); None:
        the data's errors alone.
    """

    time: np.ndarray
    a2: np.ndarray
    a2_err: np.ndarray
    temperature: np.ndarray
    temperature_err: np.ndarray
    cov: np.ndarray | None = None
    model_error: ModelError | None = None

    @classmethod
    def from_observations(cls, obs: Any) -> DataArrays:
        """Take the arrays of a :class:`granular_dating.observations.Observations`."""
        n = len(obs.time)

        def arr(name: str) -> np.ndarray:
            v = getattr(obs, name, None)
            return np.full(n, np.nan) if v is None else np.asarray(v, dtype=float).copy()

        cov = getattr(obs, "cov", None)
        return cls(
            time=np.asarray(obs.time, dtype=float).copy(),
            a2=arr("a2"),
            a2_err=arr("a2_err"),
            temperature=arr("temperature"),
            temperature_err=arr("temperature_err"),
            cov=None if cov is None else np.asarray(cov, dtype=float).copy(),
        )

    @cached_property
    def has_a2(self) -> np.ndarray:
        """Mask of epochs where ``a2`` is measured."""
        return np.isfinite(self.a2) & np.isfinite(self.a2_err) & (self.a2_err > 0)

    @cached_property
    def has_temperature(self) -> np.ndarray:
        """Mask of epochs where ``T`` is measured."""
        return (
            np.isfinite(self.temperature)
            & np.isfinite(self.temperature_err)
            & (self.temperature_err > 0)
        )

    @cached_property
    def gauss_terms(self) -> _GaussTerms:
        """Index arrays and normalisation constants of the Gaussian likelihood (cached)."""
        ma, mt = self.has_a2, self.has_temperature
        both = ma & mt if self.cov is not None else np.zeros_like(ma)
        ia = np.flatnonzero(ma & ~both)
        it = np.flatnonzero(mt & ~both)
        ib = np.flatnonzero(both)
        const = -(np.sum(np.log(self.a2_err[ia])) + 0.5 * _LOG_2PI * ia.size)
        const -= np.sum(np.log(self.temperature_err[it])) + 0.5 * _LOG_2PI * it.size
        inv = np.zeros((ib.size, 2, 2))
        if ib.size:
            cov = self.cov[ib]
            inv = np.linalg.inv(cov)
            const -= 0.5 * float(np.sum(np.linalg.slogdet(cov)[1])) + _LOG_2PI * ib.size
        return _GaussTerms(ia, 1.0 / self.a2_err[ia], self.a2[ia], it,
                           1.0 / self.temperature_err[it], self.temperature[it], ib,
                           self.a2[ib], self.temperature[ib], inv, float(const))


@dataclass(frozen=True)
class _GaussTerms:
    """Precomputed pieces of the Gaussian log likelihood (see ``DataArrays.gauss_terms``)."""

    ia: np.ndarray
    inv_a2_err: np.ndarray
    a2: np.ndarray
    it: np.ndarray
    inv_t_err: np.ndarray
    t: np.ndarray
    ib: np.ndarray
    a2_b: np.ndarray
    t_b: np.ndarray
    inv_cov: np.ndarray
    const: float


@dataclass(frozen=True)
class LogPosterior:
    """``ln p(theta | data)`` up to a constant, in sampling variables, vectorised.

    Parameters
    ----------
    space : ParameterSpace
        Sampled parameters and priors.
    data : DataArrays
        The observations.
    model : str
        Forward model name (a concrete model, not ``"auto"``).
    model_options : dict
        Options of the forward model.
    impact_range : (float, float)
        Restrict the impact time to this interval (``-inf, inf`` = no restriction); used to
        sample one mode of a multimodal posterior at a time.
    delta_range : (float, float)
        Domain of the forward model in ``delta`` (open); outside it the density is ``-inf``.
    t_max : float
        Largest dimensionless time the model accepts.

    Call it with ``theta`` of shape ``(d,)`` or ``(W, d)``; returns a float or ``(W,)``.
    Outside the support (impact after the first epoch, ``delta`` outside the model's domain,
    zero prior density) the value is ``-inf``; it is never NaN.
    """

    space: ParameterSpace
    data: DataArrays
    model: str
    model_options: dict[str, Any] = field(default_factory=dict)
    impact_range: tuple[float, float] = (-np.inf, np.inf)
    delta_range: tuple[float, float] | None = None
    t_max: float = 1e15

    def __post_init__(self) -> None:
        if self.delta_range is None:  # the model's own domain (with the table's base)
            object.__setattr__(self, "delta_range",
                               model_delta_range(self.model, self.model_options))

    def __call__(self, theta: np.ndarray) -> np.ndarray | float:
        theta = np.asarray(theta, dtype=float)
        single = theta.ndim == 1
        lp = self.log_prob(np.atleast_2d(theta))
        return float(lp[0]) if single else lp

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("_fused", None)  # rebuilt on demand (keeps pickles small for pools)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    @cached_property
    def _fused(self) -> Any:
        from .fastlike import fused_table  # deferred: inference.fastlike, 3.8 s, table model only

        return fused_table(self)

    def log_prob(self, theta: np.ndarray) -> np.ndarray:
        """Vectorised log posterior, ``theta`` of shape ``(W, d)`` -> ``(W,)``.

        The ``"table"`` model runs as one compiled loop (:mod:`granular_dating.inference.fastlike`);
        every other model, and walkers outside the table, take :meth:`log_prob_numpy`.
        """
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        fused = self._fused
        if fused is not None and theta.ndim == 2 and theta.shape[1] == self.space.ndim:
            return fused.log_prob(self, theta)
        return self.log_prob_numpy(theta)

    def log_prob_numpy(self, theta: np.ndarray) -> np.ndarray:
        """The reference (numpy) log posterior, ``theta`` of shape ``(W, d)`` -> ``(W,)``."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        lp = self.space.log_prior(theta)
        out = np.full(theta.shape[0], -np.inf)
        ok = np.isfinite(lp) & np.all(np.isfinite(theta), axis=1)
        if not np.any(ok):
            return out
        par = self.space.to_physical(theta[ok])
        ti = par["impact_time"]
        lo, hi = self.impact_range
        keep = (ti >= lo) & (ti < hi) & (ti <= self.data.time[0])
        dlo, dhi = self.delta_range
        keep &= (par["delta"] > dlo) & (par["delta"] < dhi)
        if not np.any(keep):
            return out
        idx = np.flatnonzero(ok)[keep]
        sub = par if keep.all() else {k: v[keep] for k, v in par.items()}
        res = lp[idx] + self.log_likelihood_physical(sub)
        res[~np.isfinite(res)] = -np.inf
        out[idx] = res
        return out

    def predict(self, par: dict[str, np.ndarray], times: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """Model ``a2`` and ``T`` (``temperature_unit``; NaN without T0) at observer times.

        Parameters
        ----------
        par : dict
            Physical parameter values, arrays of shape (W,).
        times : ndarray, optional
            Observer times (``time_unit``); default the observed epochs.  Times before the
            impact give ``a2 = 0``, ``T = T0`` (the cloud did not exist; plotting only).

        Returns
        -------
        a2, T : ndarray, shape (W, N)
        """
        times = self.data.time if times is None else np.asarray(times, dtype=float)
        ti = np.asarray(par["impact_time"], dtype=float)
        tau = (times[None, :] - ti[:, None]) / np.asarray(par["tau_c0"], dtype=float)[:, None]
        tau = np.clip(tau, 0.0, self.t_max)
        t_e = par.get("expansion_time", self.model_options.get("expansion_time"))
        # an expanding cloud: t_e (sampled or fixed, in time_unit) over each tau_c0
        s_e = None if t_e is None else (np.asarray(t_e, dtype=float)
                                        / np.asarray(par["tau_c0"], dtype=float))
        u, a2 = forward_batch(tau, np.asarray(par["delta"], dtype=float), self.model,
                              self.model_options, s_e=s_e)
        if "initial_temperature" in par:
            temp = u * np.asarray(par["initial_temperature"], dtype=float)[:, None]
        else:
            temp = np.full_like(u, np.nan)
        return a2, temp

    def log_likelihood_physical(self, par: dict[str, np.ndarray]) -> np.ndarray:
        """Gaussian log likelihood for physical parameters (arrays (W,)); ``-inf`` if invalid."""
        d = self.data
        ti = par["impact_time"]
        w = ti.shape[0]
        # tau is monotone in the epochs: its extremes are at the first and last epoch
        tau_first = (d.time[0] - ti) / par["tau_c0"]
        tau_last = (d.time[-1] - ti) / par["tau_c0"]
        good = (tau_first >= 0) & (tau_last <= self.t_max)
        out = np.full(w, -np.inf)
        if not np.any(good):
            return out
        sub = par if good.all() else {k: v[good] for k, v in par.items()}
        try:
            a2m, tm = self.predict(sub)
        except InputError as exc:  # a model refusing a point: find which, refuse it alone
            log.debug("forward model refused a batch: %s", exc)
            idx = np.flatnonzero(good)
            for k, i in enumerate(idx):
                one = {key: v[k:k + 1] for key, v in sub.items()}
                try:
                    a2m, tm = self.predict(one)
                except InputError:
                    continue
                out[i] = self._gauss(a2m, tm, one["delta"])[0]
            return out
        out[good] = self._gauss(a2m, tm, sub["delta"])
        return out

    def _gauss(self, a2m: np.ndarray, tm: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """Gaussian log likelihood of model ``a2``, ``T`` (W, N) of walkers' ``delta`` (W,),
        with the model's error as a correlated systematic when the data carry one
        (:mod:`granular_dating.inference.modelerror`)."""
        g = self.data.gauss_terms
        total = np.full(a2m.shape[0], g.const)
        ra, rt = a2m[:, g.ia] - g.a2, tm[:, g.it] - g.t
        if g.ia.size:
            r = ra * g.inv_a2_err
            total -= 0.5 * np.einsum("ij,ij->i", r, r)
        if g.it.size:
            r = rt * g.inv_t_err
            total -= 0.5 * np.einsum("ij,ij->i", r, r)
        if g.ib.size:
            ra_b = a2m[:, g.ib] - g.a2_b
            rt_b = tm[:, g.ib] - g.t_b
            inv = g.inv_cov
            chi2 = (inv[:, 0, 0] * ra_b * ra_b + 2 * inv[:, 0, 1] * ra_b * rt_b
                    + inv[:, 1, 1] * rt_b * rt_b)
            total -= 0.5 * np.sum(chi2, axis=1)
        me = self.data.model_error
        if me is not None:
            with np.errstate(invalid="ignore"):
                sa, st = me.envelopes(np.asarray(delta, dtype=float), a2m, tm)
            pair = None if not g.ib.size else (ra_b, rt_b, sa[:, g.ib], st[:, g.ib], g.inv_cov)
            quad, logdet = correction(ra, sa[:, g.ia], g.inv_a2_err**2, rt, st[:, g.it],
                                      g.inv_t_err**2, pair)
            total += 0.5 * quad - 0.5 * logdet
        total[~np.isfinite(total)] = -np.inf
        return total

    def restricted(self, impact_range: tuple[float, float]) -> LogPosterior:
        """The same density restricted to an impact-time interval."""
        return LogPosterior(self.space, self.data, self.model, dict(self.model_options),
                            (float(impact_range[0]), float(impact_range[1])),
                            self.delta_range, self.t_max)

    def with_space(self, space: ParameterSpace) -> LogPosterior:
        """The same density in other sampling variables."""
        return LogPosterior(space, self.data, self.model, dict(self.model_options),
                            self.impact_range, self.delta_range, self.t_max)


def model_delta_range(model: str, options: dict[str, Any] | None = None
                      ) -> tuple[float, float]:
    """The ``delta`` domain of a forward model (its :class:`ModelSpec`; for ``"table"`` also
    that of its base model, so that a walker outside it is refused alone)."""
    spec = kinetics.MODELS.get(model)
    if spec is None:
        return (0.0, 0.5)
    lo, hi = spec.delta_range
    base = (options or {}).get("base")
    if model == "table":
        base_spec = kinetics.MODELS.get(base or "sonine2")
        if base_spec is not None:
            lo, hi = max(lo, base_spec.delta_range[0]), min(hi, base_spec.delta_range[1])
    return float(lo), float(hi)


__all__ = [
    "ParameterSpace",
    "make_space",
    "forward_batch",
    "DataArrays",
    "LogPosterior",
    "model_delta_range",
    "LOG_PARAMETERS",
    "LIKELIHOOD_PARAMETERS",
]
