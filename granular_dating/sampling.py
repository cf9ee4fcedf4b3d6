"""Bayesian dating of a dust cloud: multi-start optimisation, one ensemble per mode, checkpoints.

:func:`fit` is the public entry point (``granular_dating.fit``).  The steps, documented in
``docs/dating.md``:

1. **Multi-start.**  Many prior draws are evaluated (vectorised); the best in each bin of
   ``ln(first epoch - impact time)`` and the best overall start bounded L-BFGS-B runs on the
   negative log posterior (central finite-difference gradients, evaluated as one vectorised
   batch).  The optima are clustered into *modes of the impact time*: two optima are one mode
   unless the profile of the log posterior over the impact time between them dips by more than
   ``valley_depth`` nats; the impact-time axis is cut at the bottom of each valley.
2. **Sampling.**  One ``emcee`` ensemble per mode, restricted to its impact-time interval (an
   ensemble sampler mixes poorly between well separated modes, so it is not asked to), with a
   mix of differential-evolution, snooker and stretch moves, run in chunks until converged:
   more than ``n_tau`` autocorrelation times, the autocorrelation estimate stable to
   ``tau_rtol``, rank-normalised split R-hat below ``rhat_max`` and bulk ESS at least
   ``ess_min`` for every sampled parameter - or until ``max_steps``, with a warning.
3. **Weights.**  Each mode's evidence (the integral of the posterior over its interval) is
   estimated by importance sampling with a multivariate Student-t fitted to its samples; the
   modes' probabilities are the normalised evidences, and the reported posterior is the mixture.

The sampler's state is checkpointed to HDF5 as it runs (:mod:`granular_dating.checkpoint`, one
group per mode, plus the multi-start result), so :func:`fit` with ``resume=True`` continues without
losing or duplicating samples; the same seed gives the same numbers, interrupted or not.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import os
from collections.abc import Iterable
from concurrent.futures import Executor
from typing import TYPE_CHECKING, Any

import numpy as np

from .checkpoint import CHECKPOINT_FORMAT, Checkpoint
from .convergence import Diagnostics, autocorr_time, diagnose
from .fitrun import FitRun  # re-exported: granular_dating.sampling.FitRun
from .likelihood import DataArrays, LogPosterior, make_space, model_delta_range
from .modes import Mode, find_modes, mode_log_evidence
from .settings import (  # re-exported: granular_dating.sampling.SamplerSettings
    MAX_CHAIN,
    MAX_DRAWS,
    MAX_STARTS,
    MAX_STEPS,
    MAX_WALKERS,
    SamplerSettings,
)
from .validation import InputError

if TYPE_CHECKING:
    from .results import Result

log = logging.getLogger(__name__)


#: Identity of the move mix of :func:`default_moves` (part of a checkpoint's fingerprint, so
#: that a chain is never continued with other moves).  2: granular_dating.moves (the
#: corrected snooker move); 1 was emcee 3.1.6's moves.
MOVES_VERSION: int = 2


# Mode finding (granular_dating.modes) and convergence (granular_dating.convergence) are
# re-exported here: sampling composes them.

def default_moves() -> list[tuple[Any, float]]:
    """The move mix: differential evolution, DE snooker and the stretch move.

    The moves of :mod:`granular_dating.moves`: emcee's DE and stretch moves with a
    vectorised acceptance step, and a snooker move written there because emcee's
    ``DESnookerMove`` (3.1.6) does not sample its target.
    """
    from .moves import DEMove, SnookerMove, StretchMove

    return [(DEMove(), 0.7), (SnookerMove(), 0.1), (StretchMove(), 0.2)]


# Checkpoint: granular_dating.checkpoint (Checkpoint is re-exported here)


# --------------------------------------------------------------------------------------
# Running one ensemble
# --------------------------------------------------------------------------------------


def _initial_walkers(logpost: LogPosterior, mode: Mode, nwalkers: int,
                     rng: np.random.Generator) -> np.ndarray:
    """Walkers around the mode's optimum from its Laplace Gaussian (finite density, in range)."""
    d = mode.theta.size
    out: list[np.ndarray] = []
    scale = 1.0
    for _ in range(200):
        draws = rng.multivariate_normal(mode.theta, scale**2 * mode.cov, size=4 * nwalkers,
                                        method="eigh")
        lp = logpost.log_prob(draws)
        out.extend(draws[np.isfinite(lp)])
        if len(out) >= nwalkers:
            return np.array(out[:nwalkers])
        scale *= 0.5
    # last resort: a tiny ball at the optimum
    ball = mode.theta + 1e-8 * (1 + np.abs(mode.theta)) * rng.standard_normal((nwalkers, d))
    return ball


def _legacy_state(seed_seq: np.random.SeedSequence) -> tuple:
    """A numpy RandomState state tuple for emcee, from a SeedSequence."""
    return np.random.RandomState(np.random.MT19937(seed_seq)).get_state()


def run_ensemble(logpost: LogPosterior, p0: np.ndarray, backend: Any, settings: SamplerSettings,
                 random_state: tuple, *, label: str = "") -> Diagnostics:
    """Run (or continue) one ensemble until converged or ``max_steps``.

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

    Returns
    -------
    Diagnostics
        Of the final chain.
    """
    import emcee
    from tqdm.auto import tqdm

    from .ensemble import EnsembleSampler

    nwalkers, ndim = p0.shape
    fresh = (not backend.initialized) or backend.iteration == 0
    if fresh:
        backend.reset(nwalkers, ndim)
    sampler = EnsembleSampler(nwalkers, ndim, logpost.log_prob, vectorize=True,
                              moves=default_moves(), backend=backend)
    state = emcee.State(p0, random_state=random_state) if fresh else None
    diag = None
    it = backend.iteration
    if it > 0:
        diag = diagnose(backend.get_chain(), settings)
        if diag.converged or it >= settings.max_steps:
            return diag
    with tqdm(total=settings.max_steps, initial=it, desc=label or "sampling",
              disable=not settings.progress, leave=False) as bar:
        while True:
            n = min(settings.check_every - it % settings.check_every, settings.max_steps - it)
            start = backend.get_last_sample() if state is None else state
            state = None  # later chunks continue from the backend's last sample and rng state
            for _ in sampler.sample(start, iterations=n, store=True):
                bar.update(1)
            it = backend.iteration
            diag = diagnose(backend.get_chain(), settings, full=it >= settings.max_steps,
                            previous=diag)
            bar.set_postfix_str(f"tau={np.max(diag.tau):.3g}")
            if diag.converged or it >= settings.max_steps:
                break
    return diag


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
    meta = {
        "priors": {k: _prior_dict(p) for k, p in priors.items()},
        "settings": settings.fingerprint_dict(),
        "seed": int(seed),
        "model": model,
        "model_options": logpost.model_options,
        "format": CHECKPOINT_FORMAT,
        "moves": MOVES_VERSION,
    }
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
    from .kinetics.auto import resolve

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
    import astropy.units as u

    from . import priors as priors_mod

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
        try:
            nd = float(u.Quantity(number_density).to_value(u.m**-3))
        except (u.UnitConversionError, TypeError, ValueError):
            raise InputError(f"number_density must be a number density (m-3), got "
                             f"{number_density!r}") from None
    return obs, out, nd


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


def build_logpost(observations: Any, priors: Any = None, *, model: str = "auto",
                  model_options: dict[str, Any] | None = None, number_density: Any = None,
                  number_density_err: Any = None, tolerance: float | None = None
                  ) -> tuple[LogPosterior, dict[str, Any], dict[str, Any], Any, float | None]:
    """The posterior of a fit: ``(logpost, model_info, priors, observations, n)``.

    The model is resolved here (:func:`resolve_model`: ``"auto"``, or a named model through
    its table) with the tolerance a fifth of the smallest ``a2`` error unless given;
    ``model_options["accelerate"] = False`` solves a named model directly.
    """
    obs, pri, nd = _prepare(observations, priors, number_density, number_density_err)
    space = make_space(pri)
    data = DataArrays.from_observations(obs)
    if not (np.any(data.has_a2) or np.any(data.has_temperature)):
        raise InputError("observations: nothing measured")
    if tolerance is None and np.any(data.has_a2):
        tolerance = 0.2 * float(np.min(data.a2_err[data.has_a2]))
    prior_delta = pri["delta"].support
    t_window = data.time[-1] - min(pri["impact_time"].support[0], data.time[0])
    tc_lo = max(pri["tau_c0"].support[0], 1e-300)
    from .kinetics import T_MAX

    t_max = float(min(T_MAX, t_window / tc_lo)) if np.isfinite(t_window) else T_MAX
    model_options = dict(model_options or {})
    accelerate = model_options.pop("accelerate", True)
    if not isinstance(accelerate, bool):
        raise InputError(f"model option accelerate must be true or false, got {accelerate!r}")
    errors = _smallest_errors(data)
    t_err = errors["smallest_temperature_error"]
    name, info = resolve_model(model, {"delta_range": tuple(float(x) for x in prior_delta),
                                       "t_max": t_max, "model_options": model_options,
                                       "accelerate": accelerate, **errors,
                                       "tolerance_u": None if t_err is None else 0.2 * t_err},
                                 tolerance)
    # the choice may set options too (e.g. the table's base model); explicit ones win
    model_options = {**dict(info.get("options") or {}), **model_options}
    from .kinetics import check_model_options

    check_model_options(name, model_options)
    dlo, dhi = model_delta_range(name, model_options)
    logpost = LogPosterior(space, data, name, dict(model_options or {}),
                           delta_range=(dlo, dhi), t_max=T_MAX)
    return logpost, info, pri, obs, nd


def run_fit(observations: Any, priors: Any = None, *, model: str = "auto",
            model_options: dict[str, Any] | None = None, seed: int | None = None,
            settings: SamplerSettings | dict[str, Any] | None = None,
            checkpoint: str | os.PathLike[str] | None = None, resume: bool = False,
            number_density: Any = None, number_density_err: Any = None,
            tolerance: float | None = None) -> tuple[FitRun, dict[str, Any], Any, float | None]:
    """The numerical part of :func:`fit`; returns ``(run, priors, observations, n)``."""
    if isinstance(settings, dict) or settings is None:
        settings = SamplerSettings.from_dict(settings)
    settings = settings.validated()
    logpost, info, pri, obs, nd = build_logpost(
        observations, priors, model=model, model_options=model_options,
        number_density=number_density, number_density_err=number_density_err,
        tolerance=tolerance)
    name = logpost.model
    space = logpost.space
    # seed
    if seed is None:
        if checkpoint is not None and resume and Checkpoint(checkpoint).exists():
            seed = Checkpoint(checkpoint).read_meta()["seed"]
        else:
            seed = int(np.random.SeedSequence().generate_state(1, dtype=np.uint64)[0] >> 1)
    seed = int(seed)
    ss_multi, ss_init, ss_emcee, ss_post = np.random.SeedSequence(seed).spawn(4)
    fp = _fingerprint(logpost, pri, settings, seed, name)
    ck = Checkpoint(checkpoint) if checkpoint is not None else None
    space_args = dict(nwalkers=settings.nwalkers, max_steps=settings.max_steps,
                      ndim=space.ndim, max_draws=settings.max_draws,
                      n_epochs=int(np.asarray(obs.time).size))
    if ck is not None:  # refuse early (one mode) if the disk cannot even hold that
        ck.ensure_space(**space_args)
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
    # sample each mode
    import emcee

    warnings_out: list[str] = []
    chains, lps, diags, acc, sampled_idx = [], [], [], [], []
    init_seeds = ss_init.spawn(len(modes))
    emcee_seeds = ss_emcee.spawn(len(modes))
    nsampled = sum(m.sampled for m in modes)
    samp = logpost.with_space(space.with_origin(settings.variables == "origin"))
    for k, mode in enumerate(modes):
        if not mode.sampled:
            continue
        p0_plain = _initial_walkers(logpost.restricted(mode.impact_range), mode,
                                    settings.nwalkers, np.random.default_rng(init_seeds[k]))
        p0 = samp.space.from_physical(space.to_physical(p0_plain))
        lpk = samp.restricted(mode.impact_range)
        backend = ck.backend(k) if ck is not None else emcee.backends.Backend()
        label = f"mode {k + 1}/{nsampled}" if nsampled > 1 else "sampling"
        with ck.writing(backend) if ck is not None else contextlib.nullcontext():
            diag = run_ensemble(lpk, p0, backend, settings, _legacy_state(emcee_seeds[k]),
                                label=label)
        if not diag.converged:
            msg = (f"mode {k}: not converged after {diag.steps} steps (max_steps="
                   f"{settings.max_steps}): {'; '.join(diag.reasons)}")
            log.warning(msg)
            warnings_out.append(msg)
        chain = backend.get_chain()[diag.discard:]
        lp = backend.get_log_prob()[diag.discard:]
        keep = _kept_steps(chain.shape[0], chain.shape[1], settings.max_draws)
        # back to the plain variables (unit Jacobian: the log density is the same)
        chain = space.from_physical(samp.space.to_physical(chain[keep]))
        chains.append(np.swapaxes(chain, 0, 1))
        lps.append(np.swapaxes(lp[keep], 0, 1))
        diags.append(diag)
        acc.append(np.asarray(backend.accepted, dtype=float) / max(backend.iteration, 1))
        sampled_idx.append(k)
    if ck is not None:
        ck.close()  # the writer lock
    # weights
    post_rng = np.random.default_rng(ss_post)
    if len(chains) == 1:
        weights = np.array([1.0])
        errs = np.array([0.0])
        logz = np.array([np.nan])
    else:
        logz, rel = [], []
        for k, ch in zip(sampled_idx, chains, strict=True):
            flat = ch.reshape(-1, ch.shape[-1])
            lz, r = mode_log_evidence(samp.restricted(modes[k].impact_range),
                                      samp.space.from_physical(space.to_physical(flat)),
                                      settings.evidence_draws, post_rng)
            logz.append(lz)
            rel.append(r)
        logz = np.array(logz)
        weights = np.exp(logz - np.max(logz))
        weights /= weights.sum()
        rel = np.array(rel)
        # error of w_k = Z_k / sum Z from independent relative errors of the Z's
        errs = weights * np.sqrt(rel**2 * (1 - weights) ** 2
                                 + np.sum((weights * rel) ** 2) - (weights * rel) ** 2)
    run = FitRun(logpost=logpost, modes=modes, chains=chains, log_prob=lps, diagnostics=diags,
                 weights=weights, weight_errors=errs, log_evidence=logz, acceptance=acc,
                 seed=seed, settings=settings, model=name, model_info=info,
                 warnings=warnings_out, sampled_index=sampled_idx, post_rng=post_rng)
    return run, pri, obs, nd


def _kept_steps(steps: int, nwalkers: int, max_draws: int) -> np.ndarray:
    """Steps kept of a chain of ``steps`` x ``nwalkers`` so that at most ``max_draws`` draws
    remain: every ``thin``-th step, ending at the last one (``max_draws >= nwalkers``)."""
    n_keep = max(1, min(steps, max_draws // nwalkers))
    thin = math.ceil(steps / n_keep)
    return np.arange(steps - 1, -1, -thin)[::-1][-n_keep:]


def fit(observations: Any, priors: Any = None, *, model: str = "auto", seed: int | None = None,
        model_options: dict[str, Any] | None = None,
        sampler: SamplerSettings | dict[str, Any] | None = None,
        checkpoint: str | os.PathLike[str] | None = None, resume: bool = False,
        number_density: Any = None, number_density_err: Any = None,
        tolerance: float | None = None, scene: str = "", progress: bool | None = None) -> Result:
    """Date the impact that made a dust cloud: the posterior of its parameters.

    Parameters
    ----------
    observations : Observations, SceneConfig or path
        What was measured (:class:`granular_dating.observations.Observations`), or a scene
        (a :class:`granular_dating.scenefile.SceneConfig` or the path of a scene TOML file,
        whose priors, model, number density and sampler settings are then used unless given
        here).
    priors : PriorSet or dict, optional
        Priors of the sampled parameters (``impact_time``, ``delta``, ``tau_c0``,
        ``initial_temperature``, ``number_density``); missing ones take the documented
        defaults of :func:`granular_dating.priors.default_priors`.
    model : str
        Forward model (``"auto"``: the most accurate needed, see ``docs/dating.md``).
    seed : int, optional
        Seed of every random choice (same seed, same numbers).  ``None``: a fresh seed,
        recorded in the result.
    model_options : dict, optional
        Options of the forward model.
    sampler : SamplerSettings or dict, optional
        Sampler settings (walkers, step cap, convergence thresholds, ...).
    checkpoint : path, optional
        HDF5 file written as the fit runs.
    resume : bool
        Continue from ``checkpoint`` (which must belong to the same fit).
    number_density, number_density_err : Quantity, optional
        Measured number density of grains (m^-3) and its error, for the grain diameter.
    tolerance : float, optional
        Error in ``a2`` allowed to the forward model under ``model="auto"`` (default a fifth of
        the smallest ``a2`` error).
    scene : str
        Name recorded in the summary.
    progress : bool, optional
        Override the progress-bar setting.

    Returns
    -------
    Result
        ``.data`` (arviz DataTree), ``.summary()``, ``.save(dir)``.
    """
    from .results import build_result

    obs = observations
    if isinstance(obs, (str, os.PathLike)):
        from .scenefile import load_scene

        obs = load_scene(obs)
    sc = None
    if hasattr(obs, "observations") and hasattr(obs, "priors"):  # a SceneConfig
        sc = obs
        obs = sc.observations
        priors = sc.priors if priors is None else priors
        if model == "auto" and getattr(sc, "model", "auto") != "auto":
            model = sc.model
        model_options = dict(getattr(sc, "model_options", {}) or {}) if model_options is None \
            else model_options
        raw = dict(getattr(sc, "sampler", {}) or {})
        if seed is None and raw.get("seed") is not None:
            seed = int(raw["seed"])
        if sampler is None:
            sampler = SamplerSettings.from_dict(raw, where=f"{sc.path}: [sampler]")
        number_density = sc.number_density if number_density is None else number_density
        number_density_err = (sc.number_density_err if number_density_err is None
                              else number_density_err)
        scene = scene or sc.name
    if isinstance(sampler, dict) or sampler is None:
        sampler = SamplerSettings.from_dict(sampler)
    if progress is not None:
        from dataclasses import replace

        sampler = replace(sampler, progress=bool(progress))
    run, pri, obs, nd = run_fit(obs, priors, model=model, model_options=model_options, seed=seed,
                                settings=sampler, checkpoint=checkpoint, resume=resume,
                                number_density=number_density,
                                number_density_err=number_density_err, tolerance=tolerance)
    return build_result(run, pri, obs, number_density=nd, scene=scene, scene_config=sc)


def _fit_task(kwargs: dict[str, Any]) -> Result:
    """Top-level (picklable) wrapper of :func:`fit` for executors."""
    kwargs = dict(kwargs)
    obs = kwargs.pop("observations")
    return fit(obs, **kwargs)


def fit_many(tasks: Iterable[dict[str, Any]], *, executor: Executor | None = None,
             max_workers: int | None = None) -> list[Result]:
    """Run many fits (calibration runs, many clouds) on any ``concurrent.futures.Executor``.

    Parameters
    ----------
    tasks : iterable of dict
        Keyword arguments of :func:`fit`, each with ``observations``.  Give each its own
        ``seed`` (and ``checkpoint`` path) for reproducible, resumable batches.
    executor : concurrent.futures.Executor, optional
        Where to run them: default a ``ProcessPoolExecutor(max_workers)``; on a cluster e.g.
        ``mpi4py.futures.MPIPoolExecutor()`` or ``dask.distributed.Client().get_executor()``.
    max_workers : int, optional
        Size of the default process pool.

    Returns
    -------
    list of Result
        In the order of ``tasks``.
    """
    tasks = [dict(t, progress=False) for t in tasks]
    if executor is None:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=max_workers) as pool:
            return list(pool.map(_fit_task, tasks))
    futures = [executor.submit(_fit_task, t) for t in tasks]
    return [f.result() for f in futures]


__all__ = [
    "MAX_CHAIN",
    "MAX_DRAWS",
    "MAX_STARTS",
    "MAX_STEPS",
    "MAX_WALKERS",
    "fit",
    "fit_many",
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
