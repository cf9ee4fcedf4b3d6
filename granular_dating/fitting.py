"""The fit: a scene or observations in, a :class:`~granular_dating.outputs.results.Result` out.

:func:`fit` (``granular_dating.fit``) reads a scene if it is given one
(:mod:`granular_dating.scenefile`), runs the sampler
(:func:`granular_dating.inference.sampling.run_fit`: modes, one ensemble per mode,
convergence, checkpoint; the steps are in ``docs/dating.md``) and turns its output into a
:class:`~granular_dating.outputs.results.Result`
(:func:`granular_dating.outputs.results.build_result`).  :func:`fit_many` runs many fits on
any ``concurrent.futures.Executor`` (:mod:`granular_dating.inference.batch`).

This module sits above both the inference and the outputs (``docs/architecture.md``, layer 7),
so that neither of those packages imports the other.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterable, Iterator
from concurrent.futures import Executor
from dataclasses import replace
from typing import Any

import numpy as np

from .base.validation import FitWarning, InputError
from .inference import lawfit
from .inference.batch import as_completed_results
from .inference.expansionfit import fit_model, fit_report
from .inference.sampling import run_fit
from .inference.settings import SamplerSettings
from .outputs.results import Result, build_result
from .scenefile import SceneConfig, load_scene


def fit(observations: Any, priors: Any = None, *, model: str = "auto", seed: int | None = None,
        model_options: dict[str, Any] | None = None,
        sampler: SamplerSettings | dict[str, Any] | None = None,
        checkpoint: str | os.PathLike[str] | None = None, resume: bool = False,
        number_density: Any = None, number_density_err: Any = None,
        tolerance: float | None = None, scene: str = "", progress: bool | None = None,
        law: Any = None, law_scale: str | None = None, model_error: str | None = None,
        material: Any = None, grain_radius: Any = None, grain_radius_err: Any = None,
        A_err: Any = None) -> Result:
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
        defaults of :func:`granular_dating.inference.priors.default_priors`.  A prior on
        ``expansion_time`` (a time unit, support ``> 0``) fits an expanding cloud whose
        expansion time is sampled (``docs/dating.md``, *Expanding clouds*).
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
    law : restitution law, optional
        The grains' restitution law (:mod:`granular_dating.physics.laws`; a scene's
        ``[material] law``): the gas is solved with it (:mod:`granular_dating.inference.lawfit`,
        ``docs/dating.md``, "Restitution laws").  ``None``: the viscoelastic gas.
    law_scale : {"sampled", "fixed"}, optional
        Whether the law's speed scale ``v_c`` is sampled (reported as ``law_scale``) or the
        law's own; default sampled when ``priors`` hold ``law_scale`` (or ``v_c``), else fixed.
    model_error : {"ignore", "include"}, optional
        Whether the forward model's stated error against the Boltzmann equation, a function
        of ``(delta, t)``, enters the likelihood as a correlated systematic (``"include"``,
        ``docs/dating.md``, "The model's error") or not (``"ignore"``); default a scene's
        ``[model] model_error``, else included where the model states a bound of its error
        (``"boltzmann"``; ``"ignore"`` with the reason elsewhere).  Recorded in
        ``summary.json["model_info"]["model_error"]``.

    Returns
    -------
    Result
        ``.data`` (arviz DataTree), ``.summary()``, ``.save(dir)``.

    Warns
    -----
    FitWarning
        Each warning of ``summary()["warnings"]`` (convergence, misfit, prior edge,
        validity, model error, ...), once, when the fit ends.
    """
    obs = observations
    expansion_time = None
    if isinstance(obs, (str, os.PathLike)):
        obs = load_scene(obs)
    sc = None
    if isinstance(obs, SceneConfig):
        sc = obs
        obs = sc.observations
        priors = sc.priors if priors is None else priors
        if model == "auto" and sc.model != "auto":
            model = sc.model
        model_options = dict(sc.model_options or {}) if model_options is None \
            else model_options
        raw = dict(sc.sampler or {})
        if seed is None and raw.get("seed") is not None:
            seed = int(raw["seed"])
        if sampler is None:
            sampler = SamplerSettings.from_dict(raw, where=f"{sc.path}: [sampler]")
        number_density = sc.number_density if number_density is None else number_density
        number_density_err = (sc.number_density_err if number_density_err is None
                              else number_density_err)
        scene = scene or sc.name
        material = sc.grain_material if material is None else material
        if grain_radius is None and sc.cloud.get("grain_radius_err") is not None:
            grain_radius, grain_radius_err = (sc.cloud["grain_radius"],
                                              sc.cloud["grain_radius_err"])
        expansion_time = getattr(sc, "expansion_time", None)
        scene_law = getattr(sc, "law", None)  # [material] law: the law, and whether its
        if law is None and scene_law is not None:  # scale was given (else it is sampled)
            law = getattr(scene_law, "law", scene_law)
            if law_scale is None and hasattr(scene_law, "scale_given"):
                law_scale = "fixed" if scene_law.scale_given else "sampled"
    if model_error is not None:  # the likelihood's choice, carried with the model's options
        model_options = {**dict(model_options or {}), "model_error": model_error}
    if expansion_time is not None:  # an expanding cloud: t_e in the observations' time unit
        model, model_options = fit_model(model, model_options, expansion_time, obs)
    if law is not None or law_scale is not None:  # build_logpost reads them from the options
        model_options = {**dict(model_options or {}), "law": law,
                         **({"law_scale": law_scale} if law_scale is not None else {})}
    knowledge = _knowledge(material, grain_radius, grain_radius_err, A_err)
    if isinstance(sampler, dict) or sampler is None:
        sampler = SamplerSettings.from_dict(sampler)
    if progress is not None:
        sampler = replace(sampler, progress=bool(progress))
    run, pri, obs, nd = run_fit(obs, priors, model=model, model_options=model_options, seed=seed,
                                settings=sampler, checkpoint=checkpoint, resume=resume,
                                number_density=number_density,
                                number_density_err=number_density_err, tolerance=tolerance,
                                knowledge=knowledge)
    if expansion_time is not None or "expansion_time" in run.logpost.space.names:
        # collisions per grain and freeze-out (t_e fixed, or sampled), and what they mean
        run.model_info["expansion"], msgs = fit_report(run, obs, expansion_time)
        run.model_info.setdefault("warnings", []).extend(msgs)
    if (run.model_info.get("law") or {}).get("domain") == "measured":
        base = run.model_info.get("model", run.model)  # the posterior against the law's domain
        delta = np.concatenate([np.asarray(run.logpost.space.to_physical(c)["delta"]).ravel()
                                for c in run.chains])
        run.model_info.setdefault("warnings", []).extend(
            lawfit.domain_warnings(law, base, delta))
    result = build_result(run, pri, obs, number_density=nd, scene=scene, scene_config=sc)
    emit_warnings(result)
    return result


def emit_warnings(result: Result, prefix: str = "", stacklevel: int = 3) -> None:
    """Each warning of ``result.summary()["warnings"]`` as a :class:`FitWarning` (by default
    attributed to the caller of :func:`fit`)."""
    for message in result.summary().get("warnings") or []:
        warnings.warn(f"{prefix}{message}", FitWarning, stacklevel=stacklevel)


def _knowledge(material: Any, grain_radius: Any, grain_radius_err: Any, A_err: Any
               ) -> dict[str, Any] | None:
    """What the user knows of the grains, for the fit (``None``: no grain radius given)."""
    if grain_radius is None:
        if grain_radius_err is not None:
            raise InputError("grain_radius_err given without grain_radius")
        if A_err is not None:
            raise InputError("A_err enters the fit with a grain radius (grain_radius and "
                             "grain_radius_err); without one delta is sampled as it is")
        return None
    if grain_radius_err is None:
        raise InputError("grain_radius enters the fit with its error: give grain_radius_err "
                         "too (m)")
    if material is None:
        raise InputError("grain_radius enters the fit with the grains' material: give "
                         "material= (e.g. 'basalt') or a scene's [material]")
    from .cloud.materials import get as get_material  # deferred: the presets

    return {"material": get_material(material), "grain_radius": grain_radius,
            "grain_radius_err": grain_radius_err, "A_err": A_err}


# --------------------------------------------------------------------------------------
# Many fits (the executor machinery: granular_dating.inference.batch)
# --------------------------------------------------------------------------------------


def run_task(task: dict[str, Any]) -> Result:
    """One fit of :func:`fit_many` (top level, so that executors can pickle it).

    Parameters
    ----------
    task : dict
        Keywords of :func:`fit` with ``observations``; optionally ``summary`` (entries added
        to the result's summary, :meth:`Result.annotate`), ``out`` (a results directory,
        written here with ``Result.save(out, force=True)``) and ``figures`` (whether that
        writes the figures too; default True).

    Returns
    -------
    Result
    """
    kwargs = dict(task)
    obs = kwargs.pop("observations")
    out = kwargs.pop("out", None)
    extra = kwargs.pop("summary", None)
    figures = bool(kwargs.pop("figures", True))
    with warnings.catch_warnings():  # they are in the summary; a worker has no one to tell
        warnings.simplefilter("ignore", FitWarning)
        result = fit(obs, **kwargs)
    if extra:
        result.annotate(**extra)
    if out is not None:
        result.save(out, force=True, figures=figures)
    return result


def iter_fits(tasks: Iterable[dict[str, Any]], *, executor: Executor | None = None,
              max_workers: int | None = None) -> Iterator[tuple[int, Result | Exception]]:
    """Run the fits of ``tasks`` and yield ``(index, Result or exception)`` as each ends.

    Parameters and executors as in :func:`fit_many`.  A task that raises yields its
    exception (the other tasks go on); the progress bars of the fits are off.
    """
    tasks = [dict(t, progress=False) for t in tasks]
    for i, t in enumerate(tasks):
        if "observations" not in t:
            raise InputError(f"fit_many: task {i} has no 'observations'")
    yield from as_completed_results(run_task, tasks, executor=executor,
                                    max_workers=max_workers)


def fit_many(tasks: Iterable[dict[str, Any]], *, executor: Executor | None = None,
             max_workers: int | None = None, return_exceptions: bool = False
             ) -> list[Result | Exception]:
    """Run many fits (calibration runs, many clouds) on any ``concurrent.futures.Executor``.

    Parameters
    ----------
    tasks : iterable of dict
        Keyword arguments of :func:`fit`, each with ``observations`` (an
        :class:`~granular_dating.observations.Observations`, a
        :class:`~granular_dating.scenefile.SceneConfig` or the path of a scene file, readable
        where the fit runs).  Give each its own ``seed`` (and ``checkpoint`` path) for
        reproducible, resumable batches.  Optional keys (:func:`run_task`): ``out``, a
        results directory the worker writes (on a cluster it must be on a file system the
        workers share), ``figures`` (False: ``out`` without the figures) and ``summary``, a
        dict of entries added to the result's summary.
    executor : concurrent.futures.Executor, optional
        Where to run them: default local processes
        (:func:`granular_dating.inference.batch.process_pool`, shut down afterwards); on a cluster
        ``dask.distributed.Client(address).get_executor(pure=False)`` or
        ``mpi4py.futures.MPIPoolExecutor()`` (the caller shuts those down).
    max_workers : int, optional
        Size of the default process pool (default: the number of CPUs).
    return_exceptions : bool
        A failed fit's exception takes its place in the list.  Otherwise (default) every fit
        still runs to its end, and then the exception of the first failed task is raised.

    Returns
    -------
    list of Result
        In the order of ``tasks``.

    Warns
    -----
    FitWarning
        The warnings of each fit (its ``summary()["warnings"]``), ``"task I: "`` before each,
        in the order of ``tasks`` once all have ended.
    """
    tasks = list(tasks)
    results: list[Any] = [None] * len(tasks)
    for i, res in iter_fits(tasks, executor=executor, max_workers=max_workers):
        results[i] = res
    for i, res in enumerate(results):
        if isinstance(res, Result):
            emit_warnings(res, prefix=f"task {i}: ", stacklevel=3)
    if not return_exceptions:
        for res in results:
            if isinstance(res, BaseException):
                raise res
    return results


__all__ = ["fit", "fit_many", "iter_fits", "run_task", "emit_warnings"]
