"""What a fit says about itself: goodness of fit, prior edges, validity (``docs/dating.md``).

A posterior is only as good as the model that made it.  These checks turn the questions a
reader of a result would ask into numbers and warnings of ``summary.json``:

* :func:`goodness_of_fit` - can the model make these data at all?  ``chi2`` at the best
  fit (the smallest ``chi2`` over the prior's support, started from the posterior's best
  draws) against ``chi2(n_data - n_parameters)``;
* :func:`prior_edges` - does a parameter's posterior pile up against a bound of its prior
  (so that the bound, not the data, decides it)?
* :func:`validity_warnings` - is the posterior inside the range where the physics holds
  (the model's validated ``delta``, the material's impact-speed thresholds)?
"""

from __future__ import annotations

import logging
import math
from typing import Any

import astropy.units as u
import numpy as np
from scipy import optimize, stats

from ..base.validation import InputError
from ..cloud.materials import Material
from ..cloud.scene import impact_speed_warnings
from ..kinetics import MODELS
from ..kinetics.auto import model_error_prefix, model_error_warnings, physics_error
from .likelihood import LogPosterior

log = logging.getLogger(__name__)

#: Below this p-value the data are a misfit: the model cannot make them (a warning).
MISFIT_P: float = 1e-3

#: A posterior piles up against a prior bound when its density at the bound is at least
#: ``EDGE_DENSITY`` times its mean density over its central 90 % (``0.9 / (q95 - q05)``), the
#: density at the bound measured over the band within ``EDGE_BAND`` times its 90 % width
#: (sampling scale) of the bound.
EDGE_DENSITY: float = 0.5
EDGE_BAND: float = 0.02

#: Best posterior draws (by log likelihood) whose chi2 is evaluated before the polish.
N_CANDIDATES: int = 32

#: Residual given to the optimiser where the model cannot be evaluated (outside its domain).
_FAR: float = 1e6


# --------------------------------------------------------------------------------------
# Goodness of fit
# --------------------------------------------------------------------------------------


def _n_parameters(logpost: LogPosterior) -> int:
    """Parameters the likelihood depends on (T0 only through measured temperatures)."""
    names = list(logpost.space.names)
    if "initial_temperature" in names and not np.any(logpost.data.has_temperature):
        names.remove("initial_temperature")
    return len(names)


def whitened_residuals(logpost: LogPosterior, theta: np.ndarray) -> np.ndarray:
    """Residuals ``r`` with ``sum(r^2) = chi2 = -2 (ln L - const)`` at ``theta (W, d)``
    (plain sampling variables), shape ``(W, n_data)``; NaN where the model cannot be
    evaluated.

    Single measurements are divided by their errors; a measured ``(a2, T)`` pair with a
    covariance ``C`` is whitened by the Cholesky factor ``L`` of ``C^-1`` (``r = L^T d``).
    With the model's error in the likelihood (``model_error = "include"``) the residuals are
    whitened by the full covariance ``D + S S^T`` (:mod:`granular_dating.inference.modelerror`),
    so that ``chi2`` is the quadratic form of the likelihood that was sampled.
    """
    g = logpost.data.gauss_terms
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    par = logpost.space.to_physical(theta)
    try:
        with np.errstate(all="ignore"):
            a2m, tm = logpost.predict(par)
    except InputError:
        return np.full((theta.shape[0], g.ia.size + g.it.size + 2 * g.ib.size), np.nan)
    out = _whiten(g, a2m[:, g.ia] - g.a2, tm[:, g.it] - g.t, a2m[:, g.ib] - g.a2_b,
                  tm[:, g.ib] - g.t_b)
    me = logpost.data.model_error
    if me is not None:
        with np.errstate(all="ignore"):
            sa, st = me.envelopes(par["delta"], a2m, tm)
            zero = np.zeros_like(sa)
            u_a = _whiten(g, sa[:, g.ia], zero[:, g.it], sa[:, g.ib], zero[:, g.ib])
            u_t = _whiten(g, zero[:, g.ia], st[:, g.it], zero[:, g.ib], st[:, g.ib])
            ok = np.all(np.isfinite(out) & np.isfinite(u_a) & np.isfinite(u_t), axis=1)
            u_mat = np.stack([np.where(ok[:, None], u_a, 0.0),
                              np.where(ok[:, None], u_t, 0.0)], axis=2)
            cov = np.eye(out.shape[1]) + u_mat @ np.swapaxes(u_mat, 1, 2)
            chol = np.linalg.cholesky(cov)
            z = np.linalg.solve(chol, np.where(ok[:, None], out, 0.0)[..., None])[..., 0]
        out = np.where(ok[:, None], z, np.nan)
    out[~np.isfinite(out)] = np.nan
    return out


def _whiten(g: Any, ra: np.ndarray, rt: np.ndarray, ra_b: np.ndarray, rt_b: np.ndarray
            ) -> np.ndarray:
    """Residual parts (single a2, single T, pairs) divided by the data's errors (a pair's
    by the Cholesky factor of its inverse covariance), concatenated: ``(W, n_data)``."""
    parts = [ra * g.inv_a2_err, rt * g.inv_t_err]
    if g.ib.size:
        chol = np.linalg.cholesky(g.inv_cov)  # inv = L L^T, r^T inv r = |L^T r|^2
        parts.append(chol[:, 0, 0] * ra_b + chol[:, 1, 0] * rt_b)
        parts.append(chol[:, 1, 1] * rt_b)
    return np.concatenate(parts, axis=1)


def _chi2(res: np.ndarray) -> np.ndarray:
    c = np.sum(res * res, axis=-1)
    return np.where(np.isfinite(c), c, np.inf)


def _bounds(logpost: LogPosterior) -> tuple[np.ndarray, np.ndarray]:
    """Box of the sampling variables where the density can be positive."""
    space = logpost.space
    lo, hi = (np.array(b, dtype=float) for b in zip(*space.bounds(), strict=True))
    j = space.index("impact_time")
    hi[j] = min(hi[j], float(logpost.data.time[0]), logpost.impact_range[1])
    lo[j] = max(lo[j], logpost.impact_range[0])
    k = space.index("delta")
    dlo, dhi = logpost.delta_range
    if dlo > 0:
        lo[k] = max(lo[k], math.log(dlo))
    hi[k] = min(hi[k], math.log(dhi))
    return lo, hi


def best_fit(logpost: LogPosterior, candidates: np.ndarray) -> tuple[np.ndarray, float]:
    """The smallest ``chi2`` over the prior's support, from the best of ``candidates``.

    The candidates' ``chi2`` is evaluated in one call; the best is then polished by a
    bounded trust-region least-squares fit (``scipy.optimize.least_squares``, method
    ``"trf"``) of the whitened residuals, kept if it lowers ``chi2``.  No random numbers.

    Parameters
    ----------
    logpost : LogPosterior
        The fit's posterior (plain sampling variables, ``origin`` False).
    candidates : ndarray (k, d)
        Points in the sampling variables (e.g. the best posterior draws, the mode optima).

    Returns
    -------
    (ndarray, float)
        The best point (sampling variables) and its ``chi2``.
    """
    cand = np.atleast_2d(np.asarray(candidates, dtype=float))
    chi2 = _chi2(whitened_residuals(logpost, cand))
    i = int(np.argmin(chi2))
    x0, c0 = cand[i].copy(), float(chi2[i])
    if not math.isfinite(c0):
        return x0, c0
    lo, hi = _bounds(logpost)
    span = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    inner = np.clip(x0, lo + 1e-9 * span, hi - 1e-9 * span)
    inner = np.where(np.isfinite(inner), inner, x0)

    def fun(x: np.ndarray) -> np.ndarray:
        r = whitened_residuals(logpost, x[None, :])[0]
        return np.where(np.isfinite(r), r, _FAR)

    try:
        sol = optimize.least_squares(fun, inner, bounds=(lo, hi), method="trf",
                                     x_scale="jac", max_nfev=200 * cand.shape[1])
    except (ValueError, np.linalg.LinAlgError) as err:  # degenerate Jacobian or box
        log.debug("best-fit polish failed: %s", err)
        return x0, c0
    c1 = float(_chi2(whitened_residuals(logpost, sol.x[None, :]))[0])
    return (sol.x, c1) if c1 < c0 else (x0, c0)


def goodness_of_fit(logpost: LogPosterior, candidates: np.ndarray) -> dict[str, Any]:
    """``chi2``, degrees of freedom and p-value at the best fit, with per-observable parts.

    ``chi2`` is the smallest over the prior's support (:func:`best_fit`); ``dof = n_data -
    n_parameters`` (the parameters the likelihood depends on); ``p_value = P(chi2_dof >=
    chi2)``.  For data the model makes, with parameters the data determine, ``chi2`` then
    follows ``chi2(dof)`` and the p-value is uniform (tested); ``docs/dating.md`` says why
    this and not a posterior-predictive p-value.

    ``per_observable``: for ``a2`` and ``temperature`` separately, ``chi2`` of the pulls
    with each value's own error (marginal, so with an ``(a2, T)`` covariance the two do not
    add up to the total), the number of values, the largest ``|pull|`` and its epoch.

    Returns
    -------
    dict
        ``{"method", "chi2", "dof", "n_data", "n_parameters", "p_value", "best_fit",
        "per_observable"}``; ``p_value`` is None when ``dof < 1``.
    """
    d = logpost.data
    theta, chi2 = best_fit(logpost, candidates)
    par = logpost.space.to_physical(theta[None, :])
    a2m, tm = logpost.predict(par)
    n_data = int(np.sum(d.has_a2) + np.sum(d.has_temperature))
    k = _n_parameters(logpost)
    dof = n_data - k
    p = float(stats.chi2.sf(chi2, dof)) if dof >= 1 and math.isfinite(chi2) else None
    per: dict[str, Any] = {}
    for name, model, value, err, mask in (
        ("a2", a2m[0], d.a2, d.a2_err, d.has_a2),
        ("temperature", tm[0], d.temperature, d.temperature_err, d.has_temperature),
    ):
        if not np.any(mask):
            continue
        pull = (value[mask] - model[mask]) / err[mask]
        j = int(np.argmax(np.abs(pull)))
        per[name] = {"chi2": float(np.sum(pull * pull)), "n": int(mask.sum()),
                     "max_abs_pull": float(abs(pull[j])),
                     "time_of_max_pull": float(d.time[mask][j])}
    return {
        "method": "best fit (least chi2 over the prior's support)",
        "chi2": chi2,
        "dof": dof,
        "n_data": n_data,
        "n_parameters": k,
        "p_value": p,
        "best_fit": {n: float(v[0]) for n, v in par.items()},
        "per_observable": per,
    }


def format_p(p: float) -> str:
    """``"p = 0.57"``, or ``"p < 1e-300"`` where the float underflows."""
    return f"p = {p:.2g}" if p > 0 else "p < 1e-300"


def misfit_warning(gof: dict[str, Any], time_unit: str) -> str | None:
    """The warning for ``p_value < MISFIT_P``, naming the worst residual; else None."""
    p = gof.get("p_value")
    if p is None or p >= MISFIT_P:
        return None
    worst = max(gof["per_observable"].items(), key=lambda kv: kv[1]["max_abs_pull"])
    name, w = worst
    return (f"misfit: chi2 = {gof['chi2']:.4g} for {gof['dof']} degrees of freedom "
            f"({format_p(p)}, below {MISFIT_P:g}): the model cannot make these data, so the "
            f"posterior is not to be trusted; worst residual {name} at t = "
            f"{w['time_of_max_pull']:.6g} {time_unit} ({w['max_abs_pull']:.3g} sigma)")


# --------------------------------------------------------------------------------------
# Prior edges
# --------------------------------------------------------------------------------------


def edge_density(x: np.ndarray, bound: float) -> float:
    """The density of the draws ``x`` at ``bound``, relative to their mean density over their
    central 90 %: the fraction within ``EDGE_BAND`` times their 90 % width of the bound over
    ``0.9 EDGE_BAND`` (NaN if the draws have no width).  A long tail that ends before the bound
    has density 0 there, however far it reaches."""
    x = np.asarray(x, dtype=float).ravel()
    x = x[np.isfinite(x)]
    if x.size < 2:
        return math.nan
    q05, q95 = np.quantile(x, [0.05, 0.95])
    band = EDGE_BAND * (q95 - q05)
    if not band > 0:
        return math.nan
    return float(np.mean(np.abs(x - bound) <= band)) / (0.9 * EDGE_BAND)


def prior_edges(logpost: LogPosterior, draws: dict[str, np.ndarray]
                ) -> dict[str, dict[str, float]]:
    """The sampled parameters whose posterior piles up against a bound of the prior.

    In the sampling scale of each parameter (``ln`` for ``delta``, ``tau_c0``, ``T0``), a
    posterior piles up against a finite bound when its density there is at least
    :data:`EDGE_DENSITY` times its mean density over its central 90 % (:func:`edge_density`).
    The impact time's upper bound is the first epoch where that is lower than the prior's.

    Returns
    -------
    dict
        ``{name: {"side": "lower" | "upper", "bound": value (prior's unit),
        "density": r}}`` for each parameter that piles up (the side of higher density; ``r``
        relative to the mean density over the central 90 %).
    """
    out: dict[str, dict[str, float]] = {}
    space = logpost.space
    for j, name in enumerate(space.names):
        lo, hi = (float(v) for v in space.priors[j].support)
        if name == "impact_time":
            hi = min(hi, float(logpost.data.time[0]))
        x = np.asarray(draws[name], dtype=float).ravel()
        log_scale = space.log_scale[j]
        if log_scale:
            with np.errstate(divide="ignore", invalid="ignore"):
                x = np.log(x)
        found = []
        for side, b in (("lower", lo), ("upper", hi)):
            if not math.isfinite(b) or (log_scale and not b > 0):
                continue
            r = edge_density(x, math.log(b) if log_scale else b)
            if r >= EDGE_DENSITY:
                found.append((r, side, b))
        if found:
            r, side, b = max(found)
            out[name] = {"side": side, "bound": b, "density": r}
    return out


def prior_edge_warning(name: str, edge: dict[str, float], unit: str) -> str:
    """The warning for a posterior piling up against a prior bound."""
    bound = f"{edge['bound']:.6g} {unit}".rstrip()
    return (f"prior edge: {name} piles up against the {edge['side']} bound {bound} of its "
            f"prior (posterior density there {edge['density']:.2g} times its mean over the "
            "central 90 %): the bound, not the data, decides this parameter; "
            "widen the prior or check the model")


# --------------------------------------------------------------------------------------
# Validity
# --------------------------------------------------------------------------------------


def validity_warnings(model: str, draws: dict[str, np.ndarray], *,
                      material: Material | None, temperature_si: float | None,
                      coldest_si: float | None) -> list[str]:
    """Whether the posterior lies where the physics holds.

    * the posterior median of ``delta`` outside the model's ``valid_delta``;
    * with a material, the impact speeds at the posterior median ``T0`` (yield) and at the
      coldest measured temperature (sticking, for the posterior median grain radius):
      :func:`granular_dating.cloud.scene.impact_speed_warnings`.

    ``temperature_si`` and ``coldest_si`` are in m2/s2 (None when not known).
    """
    msgs = []
    spec = MODELS.get(model)
    delta = np.asarray(draws.get("delta", []), dtype=float)
    if spec is not None and delta.size:
        lo, hi = spec.valid_delta
        med = float(np.nanmedian(delta))
        if not lo <= med <= hi:
            msgs.append(f"validity: the posterior median delta = {med:.4g} is outside "
                        f"[{lo:g}, {hi:g}], where model {model!r} is valid "
                        f"({spec.error_note or 'error not stated'})")
    if material is not None and temperature_si is not None:
        temps = [temperature_si] + ([coldest_si] if coldest_si is not None else [])
        sigma = np.asarray(draws.get("grain_diameter", []), dtype=float)
        sigma = sigma[np.isfinite(sigma)]
        radius = 0.5 * float(np.median(sigma)) * u.m if sigma.size else None
        msgs += [f"validity: {m}" for m in
                 impact_speed_warnings(material, np.array(temps) * u.m**2 / u.s**2, radius)]
    return msgs


#: Central probability of the posterior's ``delta`` range over which the model's physics error
#: is judged after a fit.
POSTERIOR_DELTA_RANGE: float = 0.99


def posterior_model_error(model_info: dict[str, Any], delta: np.ndarray
                          ) -> tuple[dict[str, Any] | None, list[str]]:
    """The model's physics error over the delta the posterior holds, instead of the prior's.

    Before a fit the model is chosen, and its error judged, over the whole prior range of
    ``delta`` (``model_info["delta_range"]``); a posterior holds a much narrower range, where
    the error is often far smaller.  This judges it over the central
    :data:`POSTERIOR_DELTA_RANGE` of the ``delta`` draws.

    Returns ``(record, warnings)``: the record ``{"delta_range", "physics_error_a2",
    "physics_error_u", "source"}`` (None when the model or the data errors are not known) and
    the warnings of :func:`granular_dating.kinetics.auto.model_error_warnings` over that range;
    none when the likelihood carries the model's error (``model_info["model_error"]["mode"]
    == "include"``: the posterior is then widened by it instead of biased).
    """
    physics = model_info.get("model")
    d = np.asarray(delta, dtype=float)
    d = d[np.isfinite(d) & (d > 0)]
    if physics not in MODELS or not d.size or model_info.get("delta_range") is None:
        return None, []
    a2_err = model_info.get("smallest_a2_error")
    u_err = model_info.get("smallest_temperature_error")
    tail = 0.5 * (1.0 - POSTERIOR_DELTA_RANGE)
    lo_p, hi_p = (float(x) for x in np.quantile(d, [tail, 1.0 - tail]))
    lo_prior, hi_prior = (float(x) for x in model_info["delta_range"])
    rng = (max(lo_p, lo_prior), min(max(hi_p, lo_p), hi_prior))
    e_a2, e_u, source = physics_error(physics, rng)
    record = {"delta_range": list(rng), "physics_error_a2": e_a2 if math.isfinite(e_a2) else None,
              "physics_error_u": e_u if math.isfinite(e_u) else None, "source": source}
    if (model_info.get("model_error") or {}).get("mode") == "include":
        return record, []
    return record, model_error_warnings(physics, rng, e_a2, e_u, a2_err, u_err)


def is_model_error_warning(message: str, model_info: dict[str, Any]) -> bool:
    """Whether ``message`` is the pre-fit model-error warning of ``model_info``."""
    physics = model_info.get("model")
    return bool(physics) and message.startswith(model_error_prefix(str(physics)))


__all__ = ["goodness_of_fit", "best_fit", "whitened_residuals", "misfit_warning",
           "format_p", "prior_edges", "prior_edge_warning", "edge_density", "validity_warnings",
           "MISFIT_P", "EDGE_DENSITY", "EDGE_BAND", "posterior_model_error",
           "is_model_error_warning", "POSTERIOR_DELTA_RANGE"]
