"""Bayesian dating of a dust cloud: multi-start optimisation, one ensemble per mode, checkpoints.

:func:`run_fit` runs the sampler for :func:`granular_dating.fitting.fit` (``granular_dating.fit``,
which turns its output into a ``Result``).  The steps, documented in ``docs/dating.md``:

1. **Multi-start.**  Many prior draws are evaluated (vectorised); the best in each bin of
   ``ln(first epoch - impact time)`` and the best overall start bounded L-BFGS-B runs on the
   negative log posterior (central finite-difference gradients, evaluated as one vectorised
   batch).  The optima are clustered into *modes of the impact time*: two optima are one mode
   unless the profile of the log posterior over the impact time between them dips by more than
   ``valley_depth`` nats; the impact-time axis is cut at the bottom of each valley.
2. **Sampling.**  One ``emcee`` ensemble per mode, restricted to its impact-time interval (an
   ensemble sampler mixes poorly between well separated modes, so it is not asked to), started
   from the mode (Laplace draws within reach of the optimum), in log-age variables
   (:func:`sampling_space`, or the ridge variables), with a mix of differential-evolution,
   snooker and stretch moves (and, in the ridge variables, a jump along the ridge),
   run in chunks; at each check, stuck walkers are re-seeded from good ones and the chain
   before is discarded; until converged: more than ``n_tau`` autocorrelation times, the
   autocorrelation estimate stable to ``tau_rtol``, rank-normalised split R-hat below
   ``rhat_max``, bulk ESS at least ``ess_min`` for every sampled parameter, no kept draw 40
   nats below the best and no walker median outside the pooled 99 % - or until
   ``max_steps``, with a warning.
3. **Weights.**  Each mode's evidence (the integral of the posterior over its interval) is
   estimated by importance sampling with a multivariate Student-t fitted to its samples; the
   modes' probabilities are the normalised evidences, and the reported posterior is the mixture.

The sampler's state is checkpointed to HDF5 as it runs (:mod:`granular_dating.inference.checkpoint`,
one group per mode, plus the multi-start result), so a fit with ``resume=True`` continues
without losing or duplicating samples; the same seed gives the same numbers, interrupted or not.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import os
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import emcee
import numpy as np

from ..base.progress import progress_bar as tqdm
from ..base.validation import InputError, as_quantity
from ..kinetics import T_MAX, check_model_options
from ..kinetics.auto import resolve
from ..physics.timescales import tau_0
from . import known, lawfit, mixturefit
from . import priors as priors_mod
from .checkpoint import CHECKPOINT_FORMAT, Checkpoint
from .convergence import (
    VERDICT_WEIGHT,
    Diagnostics,
    autocorr_time,
    diagnose,
    stuck_walkers,
)
from .ensemble import EnsembleSampler
from .fitrun import FitRun  # re-exported: granular_dating.inference.sampling.FitRun
from .likelihood import DataArrays, LogPosterior, make_space, model_delta_range
from .modelerror import check_choice as check_model_error
from .modelerror import with_model_error
from .modes import Mode, find_modes, mode_log_evidence
from .moves import CoolingJumpMove, DEMove, RidgeJumpMove, SnookerMove, StretchMove
from .ridge import MixtureRidgeMap, RidgeMap
from .settings import (  # re-exported: granular_dating.inference.sampling.SamplerSettings
    MAX_CHAIN,
    MAX_DRAWS,
    MAX_STARTS,
    MAX_STEPS,
    MAX_WALKERS,
    TIME_VARIABLES,
    SamplerSettings,
)

log = logging.getLogger(__name__)


#: Identity of the move mix of :func:`default_moves` (part of a checkpoint's fingerprint, so
#: that a chain is never continued with other moves).  2: granular_dating.inference.moves (the
#: corrected snooker move); 1 was emcee 3.1.6's moves; 3: the ridge jump in the mix of the
#: ridge variables (:func:`ensemble_moves`); 4: and in that of a polydisperse fit; 5: the
#: cooling jump beside the ridge jump in the ridge variables with ``T0``.
MOVES_VERSION: int = 5

#: Share of :class:`~granular_dating.inference.moves.RidgeJumpMove` in the move mix of an
#: ensemble in the ridge variables (taken from the differential-evolution share; measured
#: against 0.1 and 0.3 in docs/dating.md, "Ridge variables").
RIDGE_JUMP_WEIGHT: float = 0.2

#: Shares of the ridge jump and of
#: :class:`~granular_dating.inference.moves.CoolingJumpMove` in the mix of an ensemble in the
#: ridge variables that samples ``T0`` (docs/dating.md, "Ridge variables": together they
#: replace 0.3 of differential evolution; measured against the ridge jump alone on the
#: default-prior SBC, and against 0.1/0.2 on its two fits that still cap).
RIDGE_T0_JUMP_WEIGHTS: tuple[float, float] = (0.15, 0.15)


# Mode finding (granular_dating.inference.modes) and convergence
# (granular_dating.inference.convergence) are re-exported here: sampling composes them.

def default_moves() -> list[tuple[Any, float]]:
    """The move mix: differential evolution, DE snooker and the stretch move.

    The moves of :mod:`granular_dating.inference.moves`: emcee's DE and stretch moves with a
    vectorised acceptance step, and a snooker move written there because emcee's
    ``DESnookerMove`` (3.1.6) does not sample its target.
    """

    return [(DEMove(), 0.7), (SnookerMove(), 0.1), (StretchMove(), 0.2)]


def ensemble_moves(posterior: Any) -> list[tuple[Any, float]]:
    """The move mix of an ensemble sampling ``posterior``: :func:`default_moves`, and jumps in
    place of as much differential evolution:

    * ridge variables with ``T0`` sampled: :data:`RIDGE_T0_JUMP_WEIGHTS` of
      :class:`~granular_dating.inference.moves.RidgeJumpMove` along ``ln T0`` and of
      :class:`~granular_dating.inference.moves.CoolingJumpMove` along ``ln rho``;
    * ridge variables without ``T0`` (the impact column holds ``rho``) and a polydisperse fit
      that samples ``T0``: :data:`RIDGE_JUMP_WEIGHT` of the ridge jump along that column.
    """
    moves = default_moves()
    ridge = getattr(posterior, "ridge", None)
    # a polydisperse fit samples T0 in its plain variables: the same jump along ln T0
    polydisperse = isinstance(getattr(posterior, "base", None),
                              mixturefit.MixtureLogPosterior) \
        and "initial_temperature" in posterior.space.names
    if ridge is None and not polydisperse:
        return moves
    names = posterior.space.names
    (de, w_de), *rest = moves
    if ridge is not None and "initial_temperature" in names:
        w_ridge, w_cool = RIDGE_T0_JUMP_WEIGHTS
        col = names.index("initial_temperature")
        jumps = [(RidgeJumpMove(col), w_ridge),
                 (CoolingJumpMove(names.index("impact_time"), col), w_cool)]
    else:
        col = names.index("initial_temperature" if "initial_temperature" in names
                          else "impact_time")
        jumps = [(RidgeJumpMove(col), RIDGE_JUMP_WEIGHT)]
    jumps = [(m, w) for m, w in jumps if w > 0]
    return [(de, w_de - sum(w for _, w in jumps)), *rest, *jumps]


# Checkpoint: granular_dating.inference.checkpoint (Checkpoint is re-exported here)


# --------------------------------------------------------------------------------------
# Running one ensemble
# --------------------------------------------------------------------------------------


#: Walkers start at most this many nats below their mode's optimum: half the 99.9 %
#: quantile of chi2_d (9.2 nats for d = 4), where a draw of the Laplace Gaussian lies.
def init_window(ndim: int) -> float:
    """Largest drop below the optimum (nats) of an initial walker: ``chi2_d.ppf(0.999) / 2``."""
    from scipy.stats import chi2  # deferred: scipy.stats, 3.4 s, needed only by a fit

    return 0.5 * float(chi2.ppf(0.999, max(int(ndim), 1)))


def _support_box(logpost: LogPosterior) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of every sampling variable of ``logpost`` (impact-time column:
    the prior's support, the restriction to the mode, and the first epoch; ``delta``: the
    model's domain), strictly inside by ``1e-12 (1 + |bound|)``."""
    space = logpost.space
    b = np.array(space.bounds(), dtype=float)
    lower, upper = b[:, 0].copy(), b[:, 1].copy()
    if not space.origin:
        j = space.index("impact_time")
        lo, hi = logpost.impact_range
        lower[j] = max(lower[j], lo)
        upper[j] = min(upper[j], hi, float(logpost.data.time[0]))
    k = space.index("delta")
    dlo, dhi = logpost.delta_range
    with np.errstate(divide="ignore"):
        lower[k] = max(lower[k], math.log(dlo) if dlo > 0 else -np.inf)
        upper[k] = min(upper[k], math.log(dhi))
    with np.errstate(invalid="ignore"):
        lower = np.where(np.isfinite(lower), lower + 1e-12 * (1 + np.abs(lower)), lower)
        upper = np.where(np.isfinite(upper), upper - 1e-12 * (1 + np.abs(upper)), upper)
    return lower, upper


def _initial_walkers(logpost: LogPosterior, mode: Mode, nwalkers: int,
                     rng: np.random.Generator, samp: EnsemblePosterior | None = None
                     ) -> np.ndarray:
    """Walkers from the mode itself: its optimum and Laplace covariance, clipped to the support.

    Draws of ``N(theta, s^2 cov)`` (``s = 1, 1/2, 1/4, ...``), clipped to the support, are
    kept when their log posterior is within :func:`init_window` nats of the optimum's (and,
    given the ensemble's posterior ``samp``, finite in its variables: the ridge variables'
    domain is the table's); a Laplace covariance that is too broad (a non-Gaussian mode) is
    thus narrowed until the walkers start in the mode, never in its far tails.  Never prior
    draws.
    """
    d = mode.theta.size
    lower, upper = _support_box(logpost)
    floor = float(mode.log_post) - init_window(d)
    out: list[np.ndarray] = []
    scale = 1.0
    for _ in range(40):
        draws = rng.multivariate_normal(mode.theta, scale**2 * mode.cov, size=4 * nwalkers,
                                        method="eigh")
        draws = np.clip(draws, lower, upper)
        lp = logpost.log_prob(draws)
        ok = np.isfinite(lp) & (lp >= floor)
        if samp is not None and samp.ridge is not None and np.any(ok):
            ok[ok] = np.isfinite(samp.log_prob(samp.from_plain(draws[ok])))
        out.extend(draws[ok])
        if len(out) >= nwalkers:
            return np.array(out[:nwalkers])
        scale *= 0.5
    # last resort: a tiny ball at the optimum
    ball = mode.theta + 1e-8 * (1 + np.abs(mode.theta)) * rng.standard_normal((nwalkers, d))
    return np.clip(ball, lower, upper)


def _legacy_state(seed_seq: np.random.SeedSequence) -> tuple:
    """A numpy RandomState state tuple for emcee, from a SeedSequence."""
    return np.random.RandomState(np.random.MT19937(seed_seq)).get_state()


def _repair_rng(seed_seq: np.random.SeedSequence, step: int) -> np.random.Generator:
    """The generator of the re-seeding at ``step`` (a pure function of the seed and step, so
    a resumed fit re-seeds exactly as an uninterrupted one)."""
    return np.random.default_rng(np.random.SeedSequence(
        seed_seq.entropy, spawn_key=(*seed_seq.spawn_key, 0x5EED, int(step))))


def _reseed(chain: np.ndarray, log_prob: np.ndarray, stuck: np.ndarray,
            rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """New positions and log probabilities for the ``stuck`` walkers of the last interval.

    Each takes the position (and stored log probability) of a good walker at a step of the
    interval ``chain (steps, W, d)``, distinct (step, walker) pairs drawn uniformly: points
    of the ensemble's current distribution, never copies of a walker's current position.
    """
    steps, nw, _ = chain.shape
    good = np.setdiff1d(np.arange(nw), stuck)
    pairs = rng.choice(steps * good.size, size=stuck.size, replace=stuck.size > steps * good.size)
    st, gw = np.divmod(pairs, good.size)
    return chain[st, good[gw]].copy(), log_prob[st, good[gw]].copy()


def _replay_repairs(log_prob: np.ndarray, ndim: int, every: int, upto: int) -> tuple[int, int]:
    """``(walkers re-seeded, step of the last re-seeding)`` at the checks before ``upto``.

    The detection is a function of the stored log probabilities alone, so a resumed run
    recovers the count of an uninterrupted one from its checkpoint.
    """
    count, last = 0, 0
    for n in range(every, upto, every):
        stuck = stuck_walkers(log_prob[max(n - every, last):n], ndim)
        if stuck.size:
            count += int(stuck.size)
            last = n
    return count, last


def run_ensemble(logpost: LogPosterior, p0: np.ndarray, backend: Any, settings: SamplerSettings,
                 random_state: tuple, *, label: str = "",
                 repair_seed: np.random.SeedSequence | None = None,
                 repair: bool = True) -> Diagnostics:
    """Run (or continue) one ensemble until converged or ``max_steps``.

    At every check that does not stop the run, walkers stuck over the last interval
    (:func:`granular_dating.inference.convergence.stuck_walkers`) are re-seeded from the good ones
    (:func:`_reseed`, generator :func:`_repair_rng`), and the diagnostics use only the chain
    after the last re-seeding.

    Parameters
    ----------
    logpost : LogPosterior
        The (restricted) posterior, vectorised.
    p0 : ndarray (W, d)
        Initial walkers (used only when the backend is empty).
    backend : emcee backend
        Where the chain lives (an ``HDFBackend`` for a checkpoint); continued if not empty.
    settings : SamplerSettings
        Stopping rules and progress.
    random_state : tuple
        numpy ``RandomState`` state used when the backend is empty (else the stored one).
    label : str
        Progress-bar label.
    repair_seed : SeedSequence, optional
        Seed of the re-seeding (default: derived from nothing, ``SeedSequence(0)``).
    repair : bool
        Re-seed stuck walkers (False: only for tests of the verdict).

    Returns
    -------
    Diagnostics
        Of the final chain (``repaired``: walkers re-seeded; ``start``: the last re-seeding).
    """
    nwalkers, ndim = p0.shape
    every = settings.check_every
    repair_seed = np.random.SeedSequence(0) if repair_seed is None else repair_seed
    fresh = (not backend.initialized) or backend.iteration == 0
    if fresh:
        backend.reset(nwalkers, ndim)
    sampler = EnsembleSampler(nwalkers, ndim, logpost.log_prob, vectorize=True,
                              moves=ensemble_moves(logpost), backend=backend)
    state = emcee.State(p0, random_state=random_state) if fresh else None
    diag = None
    it = backend.iteration
    repaired, last = 0, 0
    if it > 0:
        lp_all = backend.get_log_prob()
        if repair:
            repaired, last = _replay_repairs(lp_all, ndim, every, it)
        diag = diagnose(backend.get_chain(), settings, full=it >= settings.max_steps,
                        start=last, log_prob=lp_all, repaired=repaired)
        if diag.converged or it >= settings.max_steps:
            return diag
    with tqdm(total=settings.max_steps, initial=it, desc=label or "sampling",
              disable=not settings.progress) as bar:
        while True:
            if state is None and it % every == 0 and repair:
                state, n_stuck = _repair(backend, ndim, every, last, repair_seed)
                if n_stuck:
                    repaired += n_stuck
                    last = it
                    log.info("%s: re-seeded %d stuck walker(s) at step %d", label or "sampling",
                             n_stuck, it)
            n = min(every - it % every, settings.max_steps - it)
            start = backend.get_last_sample() if state is None else state
            state = None  # later chunks continue from the backend's last sample and rng state
            for _ in sampler.sample(start, iterations=n, store=True):
                bar.update(1)
            it = backend.iteration
            diag = diagnose(backend.get_chain(), settings, full=it >= settings.max_steps,
                            previous=diag, start=last, log_prob=backend.get_log_prob(),
                            repaired=repaired)
            bar.set_postfix_str(f"tau={np.max(diag.tau):.3g}")
            if diag.converged or it >= settings.max_steps:
                break
        # end at 100 %, saying why it stopped (an early convergence is not an abort)
        bar.total = it
        bar.set_postfix_str(f"{'converged' if diag.converged else 'step cap reached'} after "
                            f"{it} steps, tau={np.max(diag.tau):.3g}")
    return diag


def _repair(backend: Any, ndim: int, every: int, last: int,
            seed_seq: np.random.SeedSequence) -> tuple[Any, int]:
    """``(state, n)``: the state to continue from after re-seeding the ``n`` stuck walkers of
    the last interval (the backend's last sample with them moved, its random state kept), or
    ``(None, 0)`` when none is stuck."""

    it = backend.iteration
    first = max(it - every, last)
    lp = backend.get_log_prob(discard=first)
    stuck = stuck_walkers(lp, ndim)
    if not stuck.size:
        return None, 0
    chain = backend.get_chain(discard=first)
    last_sample = backend.get_last_sample()
    coords = np.array(last_sample.coords, copy=True)
    log_prob = np.array(last_sample.log_prob, copy=True)
    coords[stuck], log_prob[stuck] = _reseed(chain, lp, stuck, _repair_rng(seed_seq, it))
    return emcee.State(coords, log_prob=log_prob, random_state=last_sample.random_state), \
        int(stuck.size)


# --------------------------------------------------------------------------------------
# The fit
# --------------------------------------------------------------------------------------


def _fingerprint(logpost: LogPosterior, priors: dict[str, Any], settings: SamplerSettings,
                 seed: int, model: str) -> str:
    d = logpost.data
    h = hashlib.sha256()
    for arr in (d.time, d.a2, d.a2_err, d.temperature, d.temperature_err):
        h.update(np.ascontiguousarray(arr, dtype=float).tobytes())
    if d.cov is not None:
        h.update(np.ascontiguousarray(d.cov, dtype=float).tobytes())
    if d.model_error is not None:  # the likelihood's model-error term
        h.update(json.dumps(d.model_error.record(), sort_keys=True).encode())
    meta = {
        "priors": {k: _prior_dict(p) for k, p in priors.items()},
        "settings": settings.fingerprint_dict(),
        "seed": int(seed),
        "model": model,
        "model_options": logpost.model_options,
        "format": CHECKPOINT_FORMAT,
        "moves": MOVES_VERSION,
        "clock": "first epoch",  # modes and chains are stored on the first epoch's clock
    }
    if logpost.space.law is not None:  # a restitution law's scale (and its prior)
        meta["law_scale"] = repr(logpost.space.law)
    h.update(json.dumps(meta, sort_keys=True, default=str).encode())
    return h.hexdigest()


def _prior_dict(p: Any) -> Any:
    try:
        return p.to_dict()
    except Exception:  # pragma: no cover - a prior without to_dict
        return repr(p)


def resolve_model(model: str, logpost_args: dict[str, Any], tolerance: float | None
                  ) -> tuple[str, dict[str, Any]]:
    """The forward model the likelihood evaluates, and why: ``(name, model_info)``.

    :func:`granular_dating.kinetics.auto.resolve`: ``"auto"`` becomes a concrete model, and
    a named model a table can serve runs through its certified table unless
    ``logpost_args["accelerate"]`` is false or the table is not accurate enough.
    ``model_info["options"]`` holds the options so chosen (e.g. ``{"base": "sonine2"}``).
    """
    name, opts, info = resolve(
        model, dict(logpost_args.get("model_options") or {}),
        delta_range=logpost_args["delta_range"], t_max=logpost_args["t_max"],
        tolerance_a2=tolerance, tolerance_u=logpost_args.get("tolerance_u"),
        accelerate=logpost_args.get("accelerate", True),
        smallest_a2_error=logpost_args.get("smallest_a2_error"),
        smallest_temperature_error=logpost_args.get("smallest_temperature_error"))
    info["options"] = opts
    return name, info


def _prepare(observations: Any, priors: Any, number_density: Any, number_density_err: Any
             ) -> tuple[Any, dict[str, Any], float | None]:
    """Observations + priors (defaults filled in, converted to the observations' units)."""
    obs = observations
    if not hasattr(obs, "time_unit"):
        raise InputError("observations must be an Observations object, a SceneConfig or the "
                         f"path of a scene file, got {type(obs).__name__}")
    given = {k: priors[k] for k in _names(priors)} if priors is not None else {}
    wanted = ["impact_time", "delta", "tau_c0"]
    if obs.has_temperature or "initial_temperature" in given:
        wanted.append("initial_temperature")
    if number_density is not None and number_density_err is not None:
        wanted.append("number_density")
    merged: dict[str, Any] = {}
    for k in wanted:
        merged[k] = given[k] if k in given else priors_mod.default_prior(
            k, obs, number_density=number_density, number_density_err=number_density_err)
    for k in given:
        merged.setdefault(k, given[k])
    units = priors_mod.parameter_units(obs)
    out = {}
    for k, p in merged.items():
        if k not in units:
            raise InputError(f"priors: unknown parameter {k!r} (known: {', '.join(units)})")
        out[k] = p.in_unit(units[k])
    nd = None
    if number_density is not None:
        nd = float(as_quantity("number_density", number_density, "1 / m3", scalar=True).value)
    return obs, out, nd


def _scale_prior(priors: Any) -> tuple[Any, Any]:
    """``(priors without the law scale's, its prior or None)``: ``law_scale`` or ``v_c``."""
    if priors is None:
        return None, None
    names = _names(priors)
    found = [k for k in lawfit.SCALE_PRIOR_NAMES if k in names]
    if not found:
        return priors, None
    if len(found) > 1:
        raise InputError("priors: give law_scale or v_c, not both (the same speed scale)")
    return {k: priors[k] for k in names if k != found[0]}, priors[found[0]]


def _explicit(priors: Any, obs: Any, n: Any, n_err: Any) -> set[str]:
    """The names of the priors given that are not the documented defaults (a scene file
    fills those in)."""
    out = set()
    for k in _names(priors) if priors is not None else []:
        try:
            default = priors_mod.default_prior(k, obs, number_density=n, number_density_err=n_err)
        except (InputError, AttributeError):
            out.add(k)
            continue
        if not lawfit.is_default(priors[k], default):
            out.add(k)
    return out


def _names(ps: Any) -> list[str]:
    if hasattr(ps, "keys"):
        return list(ps.keys())
    return list(ps)


def _smallest_errors(data: DataArrays) -> dict[str, float | None]:
    """Smallest ``a2`` error (absolute) and temperature error (relative) of the data."""
    a2 = data.a2_err[data.has_a2]
    has_t = data.has_temperature
    rel_t = np.abs(data.temperature_err[has_t] / data.temperature[has_t])
    return {"smallest_a2_error": float(np.min(a2)) if a2.size else None,
            "smallest_temperature_error": float(np.min(rel_t)) if rel_t.size else None}


def _law_step(law: Any, law_choice: Any, scale_spec: Any, model: str,
              model_options: dict[str, Any], pri: dict[str, Any], explicit: set[str],
              obs: Any, sampled_te: bool) -> tuple[Any, dict[str, Any], Any, Any, Any, str,
                                                   dict[str, Any]]:
    """A restitution law's part of :func:`build_logpost`: ``(setup, priors, law_scale,
    law_record, scale_prior, model, model_options)`` (``setup`` ``None`` without a law of
    its own: a viscoelastic or constant law is today's models)."""
    setup = law_scale = law_record = scale_prior = None
    if law is not None:
        choice = law_choice or ("sampled" if scale_spec is not None else "fixed")
        setup = lawfit.setup(law, model, model_options, choice)
        scale_prior = None if scale_spec is None else lawfit.scale_prior(scale_spec)
        pri, law_scale = lawfit.fit_priors(setup, pri, explicit, scale_prior,
                                           obs.temperature_unit)
        law_record = setup.record()
        if setup.scale == "none" or setup.law.kind == "viscoelastic":
            model, model_options = setup.model, dict(setup.options)
            setup = setup if setup.scale != "none" else None
    elif law_choice is not None or scale_spec is not None:
        raise InputError("law_scale (a prior or a choice) given without a restitution law")
    if setup is not None and setup.law.kind != "viscoelastic" and (
            sampled_te or "expansion_time" in model_options):
        raise InputError(f"an expanding cloud is dated with the viscoelastic or a constant "
                         f"restitution law only, not with the {setup.law.kind} law (its "
                         f"expanding model is not built); give [cloud] a fixed volume or "
                         f"drop [material] law")
    return setup, pri, law_scale, law_record, scale_prior, model, model_options


def _expanding_method(info: dict[str, Any], name: str, model_options: dict[str, Any],
                      accelerate: bool) -> None:
    """An expanding model with ``t_e`` sampled: through its table (over ``delta``,
    ``t_e/tau_c0``, ``t``) when it may; its error in ``info`` (updated in place, as is
    ``model_options``)."""
    from ..kinetics.expansion_table import fit_method  # deferred: expansion_table, 3.4 s

    use_table, method = fit_method(name, accelerate and not model_options,
                                   info.get("tolerance_a2"), info.get("tolerance_u"))
    info.update(method)
    if info.get("physics_error_a2") is not None:
        info["error_a2"] = info["physics_error_a2"] + method["numerical_error_a2"]
    if info.get("physics_error_u") is not None:
        info["error_u"] = info["physics_error_u"] + method["numerical_error_u"]
    if use_table:
        model_options["expansion_table"] = True


def build_logpost(observations: Any, priors: Any = None, *, model: str = "auto",
                  model_options: dict[str, Any] | None = None, number_density: Any = None,
                  number_density_err: Any = None, tolerance: float | None = None,
                  knowledge: dict[str, Any] | None = None
                  ) -> tuple[LogPosterior, dict[str, Any], dict[str, Any], Any, float | None]:
    """The posterior of a fit: ``(logpost, model_info, priors, observations, n)``.

    The model is resolved here (:func:`resolve_model`: ``"auto"``, or a named model through
    its table) with the tolerance a fifth of the smallest ``a2`` error unless given;
    ``model_options["accelerate"] = False`` solves a named model directly.
    ``model_options["law"]``: a restitution law (:mod:`granular_dating.inference.lawfit`), its
    scale ``"sampled"`` or ``"fixed"`` by ``model_options["law_scale"]`` (default: sampled
    when the priors hold ``law_scale`` or ``v_c``, else fixed).
    ``knowledge``: the grains' material, radius and errors
    (:func:`granular_dating.inference.known.fit_knowledge`).
    """
    model_options = dict(model_options or {})
    law = model_options.pop("law", None)
    law_choice = model_options.pop("law_scale", None)
    error_choice = check_model_error(model_options.pop("model_error", None))
    priors, scale_spec = _scale_prior(priors)
    explicit = _explicit(priors, observations, number_density, number_density_err)
    sampled_te = priors is not None and "expansion_time" in _names(priors)
    if sampled_te:  # an expanding cloud whose t_e is sampled
        from .expansionfit import check_expansion_prior, fit_model  # deferred: expansion, 1.4 s

        if "expansion_time" in model_options:
            raise InputError("expansion_time is both fixed (model option, or [cloud] "
                             "expansion_time) and sampled (a prior); give one of them")
        check_expansion_prior(priors["expansion_time"])
        model, model_options = fit_model(model, model_options, None, None)
    obs, pri, nd = _prepare(observations, priors, number_density, number_density_err)
    setup, pri, law_scale, law_record, scale_prior, model, model_options = _law_step(
        law, law_choice, scale_spec, model, model_options, pri, explicit, obs, sampled_te)
    grains = None
    if knowledge is not None:  # the grains' radius, density and A: a joint prior
        if law is not None:
            raise InputError("a grain radius enters the fit with the material's A and the "
                             "viscoelastic law (delta = A alpha^(2/5) T0^(1/10)); drop "
                             "[material] law")
        pri, grains = known.fit_knowledge(knowledge, pri, explicit, obs, nd)
    space = make_space(pri, law=law_scale, known=grains)
    data = DataArrays.from_observations(obs)
    if not (np.any(data.has_a2) or np.any(data.has_temperature)):
        raise InputError("observations: nothing measured")
    if tolerance is None and np.any(data.has_a2):
        tolerance = 0.2 * float(np.min(data.a2_err[data.has_a2]))
    prior_delta = pri["delta"].support
    t_window = data.time[-1] - min(pri["impact_time"].support[0], data.time[0])
    tc_lo = max(pri["tau_c0"].support[0], 1e-300)
    t_max = float(min(T_MAX, t_window / tc_lo)) if np.isfinite(t_window) else T_MAX
    accelerate = model_options.pop("accelerate", True)
    if not isinstance(accelerate, bool):
        raise InputError(f"model option accelerate must be true or false, got {accelerate!r}")
    errors = _smallest_errors(data)
    t_err = errors["smallest_temperature_error"]
    tol_u = None if t_err is None else 0.2 * t_err
    if setup is not None and setup.law.kind != "viscoelastic":  # a law of its own
        name, model_options, info = lawfit.resolve(
            setup, accelerate=accelerate, tolerance_a2=tolerance, tolerance_u=tol_u,
            delta_range=prior_delta)
        info.update(smallest_a2_error=errors["smallest_a2_error"],
                    smallest_temperature_error=t_err)
    else:
        name, info = resolve_model(model, {"delta_range": tuple(float(x) for x in prior_delta),
                                           "t_max": t_max, "model_options": model_options,
                                           "accelerate": accelerate and not sampled_te, **errors,
                                           "tolerance_u": tol_u}, tolerance)
        # the choice may set options too (e.g. the table's base model); explicit ones win
        model_options = {**dict(info.get("options") or {}), **model_options}
        if law_record is not None:  # a viscoelastic or constant law: today's models
            info["law"] = law_record
    if grains is not None:
        info["grain"] = grains.record
    if setup is not None and setup.scale == "sampled":
        info["law"]["law_scale_prior"] = (
            scale_prior.to_dict() if scale_prior is not None else
            "none of its own: delta log-uniform over the law's domain (docs/dating.md)")
    check_model_options(name, model_options)
    if sampled_te:  # the expanding model through its table (over delta, t_e/tau_c0, t)
        _expanding_method(info, name, model_options, accelerate)
    dlo, dhi = model_delta_range(name, model_options)
    if setup is not None and setup.law.kind != "viscoelastic":  # the law's domain (its table's)
        dlo, dhi = setup.delta_range
    data, info["model_error"] = with_model_error(data, info, error_choice,
                                                 law_of_its_own=setup is not None
                                                 and setup.law.kind != "viscoelastic")
    logpost = LogPosterior(space, data, name, dict(model_options or {}),
                           delta_range=(dlo, dhi), t_max=T_MAX)
    return logpost, info, pri, obs, nd


#: ``variables = "auto"``: the power-law origin when the window reaches this fraction of the
#: slow time ``tau_0`` after the impact, else the impact time.
LATE_FRACTION: float = 0.1

#: ``variables = "auto"``: the power-law origin whatever the width when the first epoch is at
#: least this many ``tau_0`` after the impact (deep in the power-law cooling).
DEEP_FRACTION: float = 3.0

#: ``variables = "auto"``: the log age of the time variable when its Laplace standard
#: deviation exceeds this fraction of its age at the first epoch.
LOG_WIDTH: float = 0.1


def sampling_space(logpost: LogPosterior, variables: str, mode: Mode | None = None) -> Any:
    """The ensembles' :class:`granular_dating.inference.likelihood.ParameterSpace` for
    ``variables``.

    :data:`TIME_VARIABLES`; logarithms of ages are measured from the first epoch ``t_1``.
    ``"auto"`` (needs ``mode``, plain variables) chooses from the mode's optimum and Laplace
    covariance:

    * the power-law origin ``s = t_i - tau_0`` where the first epoch is at least
      :data:`DEEP_FRACTION` ``tau_0`` after the impact, or where the last epoch is at least
      :data:`LATE_FRACTION` ``tau_0`` after it and the Laplace standard deviation of ``s``
      is at most :data:`LOG_WIDTH` ``(t_1 - s)`` (data that see the power-law cooling fix
      ``s``, and leave a degeneracy linear in the logarithms);
    * otherwise the impact time ``t_i`` (long before ``tau_0`` the age is a vanishing part
      of ``t_1 - s``; and for a broad posterior near ``tau_0`` being late at the optimum
      says little about its bulk);
    * of that variable ``x``, its log age ``ln(t_1 - x)`` where its Laplace standard
      deviation exceeds :data:`LOG_WIDTH` ``(t_1 - x)`` (a posterior spread over decades of
      age), else ``x`` itself.
    """
    choice = TIME_VARIABLES[variables]
    t1 = float(logpost.data.time[0])
    if choice is None:
        space = logpost.space
        par = space.to_physical(mode.theta)
        ti = float(par["impact_time"])
        tau0 = tau_0(float(par["tau_c0"]), float(par["delta"]))
        late = (float(logpost.data.time[-1]) - ti) >= LATE_FRACTION * tau0

        def sd(grad: np.ndarray) -> float:
            return math.sqrt(max(float(grad @ mode.cov @ grad), 0.0))

        g_ti = np.zeros(space.ndim)
        g_ti[space.index("impact_time")] = 1.0
        g_s = g_ti.copy()  # s = t_i - tau_0(ln tau_c0 - ln delta)
        g_s[space.index("tau_c0")] = -tau0
        g_s[space.index("delta")] = tau0
        deep = (t1 - ti) >= DEEP_FRACTION * tau0
        broad_s = sd(g_s) > LOG_WIDTH * (t1 - (ti - tau0))
        if deep or (late and not broad_s):
            choice = (True, bool(broad_s))
        else:  # a broad posterior near tau_0: being late at the optimum says little
            choice = (False, bool(sd(g_ti) > LOG_WIDTH * (t1 - ti)))
    origin, log_age = choice
    return logpost.space.with_origin(origin, t1 if log_age else None)


@dataclass(frozen=True)
class EnsemblePosterior:
    """The posterior in the variables of one mode's ensemble.

    ``base`` is the posterior in the ensemble's time variable (:func:`sampling_space`).  With
    ``first_temperature`` its ``ln T0`` column holds instead ``ln T(t_1)``, the log of the
    model temperature at the first epoch ``t_1``: ``ln T0 = ln T(t_1) - ln u(t_1)`` with
    ``u = T / T0`` of the forward model at ``(t_1 - t_i) / tau_c0`` and ``delta``, which do
    not depend on this column, so the map is triangular with unit diagonal (unit Jacobian:
    the density is unchanged).  Measured temperatures fix ``T(t_1)`` to their errors whatever
    the other parameters, while ``T0`` is tied to them by the cooling before the first
    epoch, a curved ridge of width ~ the temperature error when the data leave the age,
    ``delta`` and ``tau_c0`` prior-dominated (``docs/dating.md``).

    ``plain`` is the fit's space (:func:`granular_dating.inference.likelihood.make_space`);
    :meth:`to_plain` and :meth:`from_plain` map between the two.
    """

    base: LogPosterior
    plain: Any
    first_temperature: bool = False
    ridge: RidgeMap | None = None

    @property
    def space(self) -> Any:
        """The base posterior's :class:`~granular_dating.inference.likelihood.ParameterSpace`."""
        return self.base.space

    def restricted(self, impact_range: tuple[float, float]) -> EnsemblePosterior:
        """The same, restricted to an impact-time interval."""
        return replace(self, base=self.base.restricted(impact_range))

    def __call__(self, theta: np.ndarray) -> np.ndarray | float:
        theta = np.asarray(theta, dtype=float)
        lp = self.log_prob(np.atleast_2d(theta))
        return float(lp[0]) if theta.ndim == 1 else lp

    def log_prob(self, theta: np.ndarray) -> np.ndarray:
        """Log posterior of the ensemble's variables ``(W, d)`` -> ``(W,)``."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        if self.ridge is None:
            return self.base.log_prob(self._to_base(theta))
        plain, logj = self.ridge.to_plain(theta)
        out = np.full(theta.shape[0], -np.inf)
        ok = np.isfinite(logj)
        if np.any(ok):
            lp = self.base.log_prob(plain[ok]) + logj[ok]
            out[ok] = np.where(np.isfinite(lp), lp, -np.inf)
        return out

    def log_jacobian(self, theta: np.ndarray) -> np.ndarray:
        """``ln |d plain / d theta|`` of the ensemble's variables ``(..., d)`` (0 but for the
        ridge variables): the ensemble's log density minus the plain one."""
        theta = np.asarray(theta, dtype=float)
        if self.ridge is None:
            return np.zeros(theta.shape[:-1])
        flat = theta.reshape(-1, theta.shape[-1])
        return self.ridge.to_plain(flat)[1].reshape(theta.shape[:-1])

    def _log_u_first(self, theta: np.ndarray) -> np.ndarray:
        """``ln u(t_1)`` of the walkers ``theta (W, d)`` of the base variables (the ``T0``
        column is not used); NaN outside the likelihood's support."""
        post = self.base
        lower, upper, ti_lo, ti_hi = self._box
        par = post.space.to_physical(theta)
        t1 = float(post.data.time[0])
        ti, tc, de = par["impact_time"], par["tau_c0"], par["delta"]
        dlo, dhi = post.delta_range
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            tau1 = (t1 - ti) / tc
            # the model only where the other columns' priors and the support allow a finite
            # density (as the log posterior, which never evaluates the model elsewhere)
            ok = (np.all((theta >= lower) & (theta <= upper), axis=1) & (ti >= ti_lo)
                  & (ti <= ti_hi) & np.isfinite(tau1) & (tau1 >= 0) & (tau1 <= post.t_max)
                  & (de > dlo) & (de < dhi) & (tc > 0))
        out = np.full(theta.shape[0], np.nan)
        if not np.any(ok):
            return out
        idx = np.flatnonzero(ok)
        fused = post._fused  # the table's compiled path, where the log posterior has one
        if fused is not None:
            out[idx], outside = fused.log_u(tau1[idx], de[idx])
            idx = idx[outside]
        if idx.size:  # the model itself (the table's fallback, other models)
            out[idx] = self._log_u_model(ti[idx], tc[idx], de[idx], t1)
        return out

    def _log_u_model(self, ti: np.ndarray, tc: np.ndarray, de: np.ndarray, t1: float
                     ) -> np.ndarray:
        """``ln u(t_1)`` from the forward model (NaN where it refuses a point)."""
        post = self.base
        sub = {"impact_time": ti, "tau_c0": tc, "delta": de,
               "initial_temperature": np.ones(ti.size)}
        try:
            vals = post.predict(sub, np.array([t1]))[1][:, 0]
        except InputError:  # a point the model refuses: the others still count
            vals = np.full(ti.size, np.nan)
            for i in range(vals.size):
                one = {k: v[i:i + 1] for k, v in sub.items()}
                with contextlib.suppress(InputError):
                    vals[i] = post.predict(one, np.array([t1]))[1][0, 0]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(vals > 0, np.log(np.where(vals > 0, vals, 1.0)), np.nan)

    @cached_property
    def _box(self) -> tuple[np.ndarray, np.ndarray, float, float]:
        """Bounds of the base variables (the ``T0`` column unbounded) and of the impact time
        (its prior's support, the restriction and the first epoch)."""
        space = self.base.space
        b = np.array(space.bounds(), dtype=float)
        j = space.index("initial_temperature")
        b[j] = (-np.inf, np.inf)
        lo, hi = space.priors[space.index("impact_time")].support
        r_lo, r_hi = self.base.impact_range
        return (b[:, 0], b[:, 1], max(float(lo), r_lo),
                min(float(hi), r_hi, float(self.base.data.time[0])))

    def _to_base(self, theta: np.ndarray) -> np.ndarray:
        if self.ridge is not None:
            return self.ridge.to_plain(theta)[0]
        if not self.first_temperature:
            return theta
        j = self.base.space.index("initial_temperature")
        out = np.array(theta, dtype=float, copy=True)
        out[:, j] = theta[:, j] - self._log_u_first(theta)
        return out

    def to_plain(self, theta: np.ndarray) -> np.ndarray:
        """The ensemble's variables ``(..., d)`` -> the plain sampling variables."""
        theta = np.asarray(theta, dtype=float)
        flat = self._to_base(theta.reshape(-1, theta.shape[-1]))
        out = self.plain.from_physical(self.base.space.to_physical(flat))
        return out.reshape(theta.shape)

    def from_plain(self, theta: np.ndarray) -> np.ndarray:
        """The plain sampling variables ``(..., d)`` -> the ensemble's variables."""
        theta = np.asarray(theta, dtype=float)
        flat = self.base.space.from_physical(
            self.plain.to_physical(theta.reshape(-1, theta.shape[-1])))
        if self.ridge is not None:
            flat = self.ridge.from_plain(flat)
        elif self.first_temperature:
            j = self.base.space.index("initial_temperature")
            flat[:, j] = flat[:, j] + self._log_u_first(flat)
        return flat.reshape(theta.shape)


def ridge_applies(logpost: LogPosterior) -> bool:
    """Whether the ridge variables (:mod:`granular_dating.inference.ridge`) can serve
    ``logpost``: the compiled table of a fixed-volume cloud, or the mixture table of a
    polydisperse fit, in plain variables."""
    space = logpost.space
    tabled = (logpost._fused is not None
              or isinstance(logpost, mixturefit.MixtureLogPosterior))
    return (tabled and not space.origin and space.age_from is None
            and "expansion_time" not in space.names)


def ridge_map(logpost: LogPosterior) -> RidgeMap:
    """The ridge map of ``logpost`` (where :func:`ridge_applies`): on the compiled table, or
    on class 0 of the mixture table."""
    t1 = float(logpost.data.time[0])
    if isinstance(logpost, mixturefit.MixtureLogPosterior):
        return MixtureRidgeMap(logpost.space, t1, logpost.table)
    return RidgeMap(logpost.space, t1, logpost._fused)


#: ``variables = "auto"``: the ridge variables where the gas at the mode's optimum has cooled
#: by at least this much in ``ln T`` before the first epoch (``rho``; a gas that has hardly
#: cooled has no ridge, and ``ln T0 - ln T(t_1)`` would be a difference of near-equal columns).
RIDGE_MIN_COOLING: float = 0.1


#: ``variables = "auto"``: the ridge variables also where the gas at the optimum has cooled
#: less than :data:`RIDGE_MIN_COOLING` but the mode's Laplace standard deviation of ``rho`` is
#: at least this fraction of ``rho`` and ``rho`` plus it reaches :data:`RIDGE_MIN_COOLING`
#: (the data leave open how much it cooled, and one standard deviation takes the mode onto
#: the ridge; a gas that has not cooled at all, ``rho`` ~ 1e-11 with a standard deviation of
#: 1e-10, keeps the plain variables).
RIDGE_BROAD: float = 0.5


def _rho_sd(ridge: RidgeMap, mode: Mode) -> float:
    """The Laplace standard deviation of ``rho`` in the mode (its gradient in the plain
    variables by central differences, steps a thousandth of each column's Laplace width);
    NaN where a step leaves the map's domain."""
    theta = mode.theta
    sd = np.sqrt(np.clip(np.diag(mode.cov), 0.0, None))
    h = 1e-3 * np.where(sd > 0, sd, 1e-6 * (1.0 + np.abs(theta)))
    steps = np.concatenate([theta + np.diag(h), theta - np.diag(h)])
    rho = ridge.rho(ridge.from_plain(steps))
    grad = (rho[:theta.size] - rho[theta.size:]) / (2.0 * h)
    var = float(grad @ mode.cov @ grad)
    return math.sqrt(var) if np.isfinite(var) and var >= 0 else math.nan


#: ``variables = "auto"``: the ridge variables also where the ridge is open, i.e. where the
#: plain log posterior one or four units of ``ln T0`` up the ridge from the mode's optimum
#: (``ln T_1``, ``ln k_1`` kept, ``ln delta`` up by a tenth as much, as the running
#: dissipation ``ln delta - rho / 10`` stays) is at most this many nats below it.  A plateau
#: that high holds a share of the posterior that the Laplace width at the optimum does not
#: see: ~e^-8 per unit of ``ln T0`` over the up to 14 units of the default ``T0`` prior,
#: against a peak ~0.05 wide (docs/dating.md, "Ridge variables").
RIDGE_OPEN_NATS: float = 8.0

#: The steps up the ridge, in ``ln T0``, of :data:`RIDGE_OPEN_NATS`.
RIDGE_OPEN_STEPS: tuple[float, ...] = (1.0, 4.0)


def _ridge_open(logpost: LogPosterior, ridge: RidgeMap, mode: Mode, new: np.ndarray) -> bool:
    """Whether the plain posterior of the mode (``logpost`` restricted to its impact range)
    stays within :data:`RIDGE_OPEN_NATS` of the optimum at one of :data:`RIDGE_OPEN_STEPS` up
    the ridge from the optimum's ridge variables ``new`` (1, d)."""
    names = logpost.space.names
    if "initial_temperature" not in names:
        return False
    lp = logpost.restricted(mode.impact_range)
    lp0 = float(np.atleast_1d(lp(mode.theta[None, :]))[0])
    up = np.repeat(new, len(RIDGE_OPEN_STEPS), axis=0)
    d = np.asarray(RIDGE_OPEN_STEPS, dtype=float)
    up[:, names.index("initial_temperature")] += d
    up[:, names.index("delta")] += d / 10.0
    plain, _ = ridge.to_plain(up)
    ok = np.all(np.isfinite(plain), axis=1)
    if not (np.isfinite(lp0) and np.any(ok)):
        return False
    vals = np.atleast_1d(lp(plain[ok]))
    return bool(np.max(vals) >= lp0 - RIDGE_OPEN_NATS)


def _ridge_suits(logpost: LogPosterior, ridge: RidgeMap, mode: Mode) -> bool:
    """``variables = "auto"``: temperatures are measured, ``T0`` is sampled or follows from
    ``delta`` (a law of fixed scale), the mode's optimum is inside the map's domain, and
    there the gas has cooled by at least :data:`RIDGE_MIN_COOLING` before the first epoch,
    or by less with a Laplace standard deviation of ``rho`` of at least :data:`RIDGE_BROAD`
    times its value and reaching :data:`RIDGE_MIN_COOLING` within one standard deviation,
    or by less with the ridge open (:func:`_ridge_open`); a polydisperse fit's mode wherever
    the map covers it (docs/mixtures.md, "The fit's sampler")."""
    space = logpost.space
    law_t0 = space.law is not None and space.law.fixed is not None
    if not (bool(np.any(logpost.data.has_temperature))
            and ("initial_temperature" in space.names or law_t0)):
        return False
    new = ridge.from_plain(mode.theta[None, :])
    if not np.all(np.isfinite(new)) or not np.isfinite(ridge.to_plain(new)[1][0]):
        return False
    rho = float(ridge.rho(new)[0])
    if rho >= RIDGE_MIN_COOLING or isinstance(ridge, MixtureRidgeMap):
        return True
    sd = _rho_sd(ridge, mode)
    if sd >= RIDGE_BROAD * rho and rho + sd >= RIDGE_MIN_COOLING:
        return True
    return _ridge_open(logpost, ridge, mode, new)


def ensemble_posterior(logpost: LogPosterior, settings: SamplerSettings, mode: Mode
                       ) -> EnsemblePosterior:
    """The posterior of a mode's ensemble.

    The ridge variables (:mod:`granular_dating.inference.ridge`) with ``variables = "ridge"``,
    or with ``"auto"`` (the default) where they suit the mode (:func:`_ridge_suits`), wherever
    they apply (:func:`ridge_applies`: the compiled table of a fixed-volume cloud).
    Otherwise the time variable by :func:`sampling_space`, and ``ln T(t_1)`` in place of
    ``ln T0`` (``settings.temperature_variable = "first_epoch"``, the default) when ``T0`` is
    sampled, temperatures are measured and the model is the compiled table (where ``u(t_1)``
    costs a fraction of the log posterior; a model solved directly would cost a second solve
    per evaluation, an expanding cloud's a second ODE run)."""
    if settings.variables in ("ridge", "auto") and ridge_applies(logpost):
        ridge = ridge_map(logpost)
        if settings.variables == "ridge" or _ridge_suits(logpost, ridge, mode):
            return EnsemblePosterior(logpost, logpost.space, ridge=ridge)
    base = logpost.with_space(sampling_space(logpost, settings.variables, mode))
    first = (settings.temperature_variable == "first_epoch"
             and "initial_temperature" in logpost.space.names
             and bool(np.any(logpost.data.has_temperature))
             and logpost._fused is not None)
    return EnsemblePosterior(base, logpost.space, first)


def _shifted_prior(prior: Any, offset: float) -> Any:
    """The prior of ``x + offset`` for a location family (uniform, normal, truncated
    normal), else ``None``."""
    if isinstance(prior, priors_mod.Uniform):
        return replace(prior, low=prior.low + offset, high=prior.high + offset)
    if isinstance(prior, priors_mod.TruncatedNormal):
        return replace(prior, mu=prior.mu + offset, low=prior.low + offset,
                       high=prior.high + offset)
    if isinstance(prior, priors_mod.Normal):
        return replace(prior, mu=prior.mu + offset)
    return None


def clock_frame(logpost: LogPosterior) -> tuple[LogPosterior, float]:
    """``(posterior, t_1)``: the same posterior on a clock whose zero is the first epoch.

    The fit works on that clock (epochs ``t - t_1``, the impact-time prior shifted by
    ``-t_1``), so that a scene whose clock zero is not its first epoch gives the same
    numbers as one whose zero is, bit for bit where the shifted epochs and prior bounds are
    the same floating-point numbers (e.g. whole days), and the impact times differ by the
    offset alone.  An impact-time prior that is not a location family (e.g. log-uniform)
    keeps the observer's clock (``t_1 = 0`` is returned).
    """
    t1 = float(logpost.data.time[0])
    space = logpost.space
    j = space.index("impact_time")
    prior = _shifted_prior(space.priors[j], -t1)
    if t1 == 0.0 or prior is None:
        return logpost, 0.0
    priors = list(space.priors)
    priors[j] = prior
    lo, hi = logpost.impact_range
    # replace: the same class of posterior (a polydisperse one keeps its rows and table)
    return replace(logpost, space=replace(space, priors=tuple(priors)),
                   data=replace(logpost.data, time=logpost.data.time - t1),
                   model_options=dict(logpost.model_options),
                   impact_range=(lo - t1, hi - t1)), t1


def _on_clock(modes: list[Mode], chains: list[np.ndarray], column: int, t1: float
              ) -> tuple[list[Mode], list[np.ndarray]]:
    """Modes and plain-variable chains moved from the first-epoch clock to the observer's
    (``t_1`` added to the impact times)."""
    if t1 == 0.0:
        return modes, chains
    out_modes = []
    for m in modes:
        theta = m.theta.copy()
        theta[column] += t1
        out_modes.append(replace(m, theta=theta, impact_range=(m.impact_range[0] + t1,
                                                               m.impact_range[1] + t1)))
    out_chains = []
    for c in chains:
        c = c.copy()
        c[..., column] += t1
        out_chains.append(c)
    return out_modes, out_chains


def _settings(settings: SamplerSettings | dict[str, Any] | None) -> SamplerSettings:
    """Checked sampler settings from settings, a dict or ``None`` (the defaults)."""
    if isinstance(settings, dict) or settings is None:
        settings = SamplerSettings.from_dict(settings)
    return settings.validated()


def _seed(seed: int | None, ck: Checkpoint | None, resume: bool) -> int:
    """The fit's seed: given, that of the checkpoint being resumed, or a fresh one."""
    if seed is None:
        if ck is not None and resume and ck.exists():
            return int(ck.read_meta()["seed"])
        return int(np.random.SeedSequence().generate_state(1, dtype=np.uint64)[0] >> 1)
    return int(seed)


def _modes(logpost: LogPosterior, settings: SamplerSettings, ss_multi: np.random.SeedSequence,
           ck: Checkpoint | None, resume: bool, fp: str, seed: int,
           space_args: dict[str, Any]) -> list[Mode]:
    """The modes: read from the checkpoint being resumed (which must belong to this fit),
    or found (:func:`find_modes`) and written to the checkpoint."""
    modes: list[Mode] | None = None
    if ck is not None and resume:
        if not ck.exists():
            raise InputError(f"--resume: no checkpoint at {ck.path}")
        meta = ck.read_meta()
        if meta["fingerprint"] != fp:
            raise InputError(f"--resume: checkpoint {ck.path} belongs to a different fit "
                             "(data, priors, model, seed or sampler settings changed)")
        modes = meta["modes"]
        log.info("resuming from %s", ck.path)
    if modes is None:
        modes = find_modes(logpost, settings, np.random.default_rng(ss_multi))
        if ck is not None:
            ck.ensure_space(modes=[k for k, m in enumerate(modes) if m.sampled], **space_args)
            ck.write_meta(fp, seed, modes)
    elif ck is not None:
        ck.ensure_space(modes=[k for k, m in enumerate(modes) if m.sampled], **space_args)
    return modes


@dataclass
class _ModeDraws:
    """What sampling one mode gives: kept chain and log probabilities ``(W, draws, ...)``,
    diagnostics, acceptance fraction per walker."""

    chain: np.ndarray
    log_prob: np.ndarray
    diagnostics: Diagnostics
    acceptance: np.ndarray


def _sample_mode(logpost: LogPosterior, samp: EnsemblePosterior, mode: Mode, backend: Any,
                 settings: SamplerSettings, ss_init: np.random.SeedSequence,
                 ss_emcee: np.random.SeedSequence, label: str) -> _ModeDraws:
    """One mode's ensemble: walkers from the mode, run to convergence (or continued from
    ``backend``) until ``settings.max_steps``, burn-in discarded, thinned to ``max_draws``
    and mapped back to the plain sampling variables.

    ``logpost`` is the plain posterior (where the mode lives), ``samp`` the same posterior in
    the ensemble's variables.
    """
    p0_plain = _initial_walkers(logpost.restricted(mode.impact_range), mode,
                                settings.nwalkers, np.random.default_rng(ss_init),
                                samp.restricted(mode.impact_range))
    p0 = samp.from_plain(p0_plain)
    diag = run_ensemble(samp.restricted(mode.impact_range), p0, backend, settings,
                        _legacy_state(ss_emcee), label=label, repair_seed=ss_emcee)
    return _mode_draws(samp, backend, diag, settings, backend.iteration)


def _mode_draws(samp: EnsemblePosterior, backend: Any, diag: Diagnostics,
                settings: SamplerSettings, steps: int) -> _ModeDraws:
    """The kept draws of the first ``steps`` steps of ``backend`` after the burn-in of
    ``diag``, thinned to ``max_draws``, in the plain sampling variables."""
    chain = backend.get_chain()[diag.discard:steps]
    lp = backend.get_log_prob()[diag.discard:steps]
    keep = _kept_steps(chain.shape[0], chain.shape[1], settings.max_draws)
    # back to the plain variables and their density (the ensemble's minus its Jacobian)
    lp = lp[keep] - samp.log_jacobian(chain[keep])
    chain = samp.to_plain(chain[keep])
    acc = np.asarray(backend.accepted, dtype=float) / max(backend.iteration, 1)
    return _ModeDraws(np.swapaxes(chain, 0, 1), np.swapaxes(lp, 0, 1), diag, acc)


def _pilot_draws(samp: EnsemblePosterior, backend: Any, settings: SamplerSettings,
                 steps: int) -> _ModeDraws:
    """The draws of a mode's pilot: the first ``steps`` steps of its chain, diagnosed as a
    chain of that length (a function of the stored chain alone, so that a resumed fit makes
    the decisions of an uninterrupted one)."""
    n = min(int(steps), backend.iteration)
    lp = backend.get_log_prob()[:n]
    repaired, last = _replay_repairs(lp, samp.space.ndim, settings.check_every, n)
    diag = diagnose(backend.get_chain()[:n], settings, full=True, start=last, log_prob=lp,
                    repaired=repaired)
    return _mode_draws(samp, backend, diag, settings, n)


def _mode_weights(samps: list[EnsemblePosterior], logpost: LogPosterior, modes: list[Mode],
                  sampled: list[int], chains: list[np.ndarray], settings: SamplerSettings,
                  rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(weights, errors, ln Z)`` of the sampled modes (one mode: 1, 0, NaN).

    Each mode's evidence by importance sampling (:func:`mode_log_evidence`); the weights'
    errors from independent relative errors of the evidences (delta method).
    """
    if len(chains) == 1:
        return np.array([1.0]), np.array([0.0]), np.array([np.nan])
    logz, rel = [], []
    for k, ch, samp in zip(sampled, chains, samps, strict=True):
        flat = ch.reshape(-1, ch.shape[-1])
        lz, r = mode_log_evidence(samp.restricted(modes[k].impact_range),
                                  samp.from_plain(flat),
                                  settings.evidence_draws, rng)
        logz.append(lz)
        rel.append(r)
    logz = np.array(logz)
    weights = np.exp(logz - np.max(logz))
    weights /= weights.sum()
    rel = np.array(rel)
    errs = weights * np.sqrt(rel**2 * (1 - weights) ** 2
                             + np.sum((weights * rel) ** 2) - (weights * rel) ** 2)
    return weights, errs, logz


def _pilot(sample: Any, samps: list[EnsemblePosterior], backends: list[Any],
           logpost: LogPosterior, modes: list[Mode], sampled: list[int],
           settings: SamplerSettings, ss_pilot: np.random.SeedSequence
           ) -> tuple[dict[int, float], list[_ModeDraws]]:
    """The pilot of a fit of several modes: every ensemble runs ``pilot_steps`` (``sample(i,
    settings)``); a mode whose weight from its pilot draws is below ``pilot_weight`` (by two
    of its errors) is not sampled further.  Returns the pilot weight of each stopped mode
    (``{i: weight}``) and the pilot draws (``[]`` without a pilot)."""
    stopped: dict[int, float] = {}
    pilot_draws: list[_ModeDraws] = []
    pilot = min(int(settings.pilot_steps), int(settings.max_steps))
    if len(sampled) > 1 and settings.pilot_weight > 0 and pilot > 0:
        pilot_settings = replace(settings, max_steps=pilot)
        for i in range(len(sampled)):
            sample(i, pilot_settings)
        pilot_draws = [_pilot_draws(samps[i], backends[i], settings, pilot)
                       for i in range(len(sampled))]
        w_pilot, e_pilot, _ = _mode_weights(samps, logpost, modes, sampled,
                                            [md.chain for md in pilot_draws], settings,
                                            np.random.default_rng(ss_pilot))
        for i, md in enumerate(pilot_draws):
            if not md.diagnostics.converged and w_pilot[i] + 2 * e_pilot[i] < \
                    settings.pilot_weight:
                stopped[i] = float(w_pilot[i])
                md.diagnostics.note = (f"not sampled to convergence: weight "
                                       f"{w_pilot[i]:.2g} < pilot_weight "
                                       f"{settings.pilot_weight:g} after a pilot of {pilot} "
                                       "steps")
        log.info("pilot of %d steps: mode weights %s; not sampled further: %s", pilot,
                 np.array2string(w_pilot, precision=3),
                 [sampled[i] for i in stopped] or "none")
    return stopped, pilot_draws


def _mode_warnings(sampled: list[int], draws: list[_ModeDraws], weights: np.ndarray,
                   stopped: dict[int, float], settings: SamplerSettings) -> list[str]:
    """The sampler's warning of each mode sampled by the pilot only or not converged (also
    logged)."""
    warnings_out: list[str] = []
    for i, (k, md, w) in enumerate(zip(sampled, draws, weights, strict=True)):
        diag = md.diagnostics
        if i in stopped:
            verdict = ("does not decide the verdict" if w < VERDICT_WEIGHT
                       else f"at least {VERDICT_WEIGHT:g}: the fit is not converged")
            msg = (f"mode {k}: sampled by the pilot only ({diag.steps} steps): probability "
                   f"{w:.2g} (pilot {stopped[i]:.2g} < pilot_weight {settings.pilot_weight:g}"
                   f"; {verdict}; its pilot draws enter the mixture at that weight)")
            log.warning(msg)
            warnings_out.append(msg)
        elif not diag.converged:
            minor = (f" (probability {w:.2g} < {VERDICT_WEIGHT:g}: does not decide the verdict)"
                     if w < VERDICT_WEIGHT else "")
            msg = (f"mode {k}: not converged after {diag.steps} steps (max_steps="
                   f"{settings.max_steps}): {'; '.join(diag.reasons)}{minor}")
            log.warning(msg)
            warnings_out.append(msg)
    return warnings_out


def run_fit(observations: Any, priors: Any = None, *, model: str = "auto",
            model_options: dict[str, Any] | None = None, seed: int | None = None,
            settings: SamplerSettings | dict[str, Any] | None = None,
            checkpoint: str | os.PathLike[str] | None = None, resume: bool = False,
            number_density: Any = None, number_density_err: Any = None,
            tolerance: float | None = None, knowledge: dict[str, Any] | None = None
            ) -> tuple[FitRun, dict[str, Any], Any, float | None]:
    """The numerical part of :func:`granular_dating.fitting.fit`.

    Returns ``(run, priors, observations, n)``.

    The steps: settings; the posterior (:func:`build_logpost`); the seed and its streams; the
    fingerprint and the checkpoint; the modes (found, or read back on resume); one ensemble
    per sampled mode (:func:`_sample_mode`); the modes' weights (:func:`_mode_weights`).
    """
    settings = _settings(settings)
    # a polydisperse cloud (per-class observations): its own posterior, the same sampler
    build = mixturefit.build_logpost if mixturefit.is_polydisperse(observations) \
        else build_logpost
    user_logpost, info, pri, obs, nd = build(
        observations, priors, model=model, model_options=model_options,
        number_density=number_density, number_density_err=number_density_err,
        tolerance=tolerance, knowledge=knowledge)
    # everything below runs on the clock of the first epoch (clock_frame)
    logpost, t1 = clock_frame(user_logpost)
    ck = Checkpoint(checkpoint) if checkpoint is not None else None
    seed = _seed(seed, ck, resume)
    ss_multi, ss_init, ss_emcee, ss_post, ss_pilot = np.random.SeedSequence(seed).spawn(5)
    fp = _fingerprint(user_logpost, pri, settings, seed, logpost.model)
    space_args = dict(nwalkers=settings.nwalkers, max_steps=settings.max_steps,
                      ndim=logpost.space.ndim, max_draws=settings.max_draws,
                      n_epochs=int(np.asarray(obs.time).size))
    if ck is not None:  # refuse early (one mode) if the disk cannot even hold that
        ck.ensure_space(**space_args)
    modes = _modes(logpost, settings, ss_multi, ck, resume, fp, seed, space_args)
    init_seeds, emcee_seeds = ss_init.spawn(len(modes)), ss_emcee.spawn(len(modes))
    sampled = [k for k, m in enumerate(modes) if m.sampled]
    samps = [ensemble_posterior(logpost, settings, modes[k]) for k in sampled]
    backends = [ck.backend(k) if ck is not None else emcee.backends.Backend() for k in sampled]
    labels = [f"mode {k + 1}/{len(sampled)}" if len(sampled) > 1 else "sampling" for k in sampled]

    def sample(i: int, st: SamplerSettings) -> _ModeDraws:
        k, backend = sampled[i], backends[i]
        with ck.writing(backend) if ck is not None else contextlib.nullcontext():
            return _sample_mode(logpost, samps[i], modes[k], backend, st, init_seeds[k],
                                emcee_seeds[k], labels[i])

    stopped, pilot_draws = _pilot(sample, samps, backends, logpost, modes, sampled, settings,
                                  ss_pilot)
    draws: list[_ModeDraws] = []
    for i, k in enumerate(sampled):
        md = pilot_draws[i] if i in stopped else sample(i, settings)
        if md.diagnostics.repaired:
            log.info("mode %d: %d stuck walker(s) re-seeded during burn-in (last at step %d; "
                     "everything before it discarded)", k, md.diagnostics.repaired,
                     md.diagnostics.start)
        draws.append(md)
    if ck is not None:
        ck.close()  # the writer lock
    post_rng = np.random.default_rng(ss_post)
    chains = [md.chain for md in draws]
    weights, errs, logz = _mode_weights(samps, logpost, modes, sampled, chains, settings,
                                        post_rng)
    warnings_out = _mode_warnings(sampled, draws, weights, stopped, settings)
    modes, chains = _on_clock(modes, chains, logpost.space.index("impact_time"), t1)
    run = FitRun(logpost=user_logpost, modes=modes, chains=chains,
                 log_prob=[md.log_prob for md in draws],
                 diagnostics=[md.diagnostics for md in draws], weights=weights,
                 weight_errors=errs, log_evidence=logz,
                 acceptance=[md.acceptance for md in draws], seed=seed, settings=settings,
                 model=logpost.model, model_info=info, warnings=warnings_out,
                 sampled_index=sampled, post_rng=post_rng)
    return run, pri, obs, nd


def _kept_steps(steps: int, nwalkers: int, max_draws: int) -> np.ndarray:
    """Steps kept of a chain of ``steps`` x ``nwalkers`` so that at most ``max_draws`` draws
    remain: every ``thin``-th step, ending at the last one (``max_draws >= nwalkers``)."""
    n_keep = max(1, min(steps, max_draws // nwalkers))
    thin = math.ceil(steps / n_keep)
    return np.arange(steps - 1, -1, -thin)[::-1][-n_keep:]


__all__ = [
    "MAX_CHAIN",
    "MAX_DRAWS",
    "MAX_STARTS",
    "MAX_STEPS",
    "MAX_WALKERS",
    "run_fit",
    "SamplerSettings",
    "Mode",
    "find_modes",
    "Diagnostics",
    "diagnose",
    "autocorr_time",
    "run_ensemble",
    "mode_log_evidence",
    "Checkpoint",
    "FitRun",
    "resolve_model",
    "build_logpost",
    "default_moves",
]
