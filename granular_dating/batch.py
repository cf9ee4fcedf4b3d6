"""Many fits at once, on any ``concurrent.futures.Executor``.

:func:`fit_many` (``granular_dating.fit_many``) runs a list of fits - calibration runs, many
clouds, many scenes - on local processes (the default ``ProcessPoolExecutor``), on a
``dask.distributed`` cluster (``Client(address).get_executor(pure=False)``) or on MPI ranks
(``mpi4py.futures.MPIPoolExecutor()``).  A fit that fails does not stop the others;
:func:`iter_fits` hands each result (or its exception) back as soon as it is done, which is
what ``granular-dating fit A.toml B.toml ...`` prints from.  See ``docs/dating.md``
("Batches").
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable, Iterator
from concurrent.futures import Executor, as_completed
from typing import Any

log = logging.getLogger("granular_dating.batch")

def run_task(task: dict[str, Any]) -> Any:
    """One fit of :func:`fit_many` (top level, so that executors can pickle it).

    Parameters
    ----------
    task : dict
        Keywords of :func:`granular_dating.sampling.fit` with ``observations``; optionally
        ``summary`` (entries added to the result's summary, :meth:`Result.annotate`),
        ``out`` (a results directory, written here with ``Result.save(out, force=True)``)
        and ``figures`` (whether that writes the figures too; default True).

    Returns
    -------
    Result
    """
    from .sampling import fit

    kwargs = dict(task)
    obs = kwargs.pop("observations")
    out = kwargs.pop("out", None)
    extra = kwargs.pop("summary", None)
    figures = bool(kwargs.pop("figures", True))
    result = fit(obs, **kwargs)
    if extra:
        result.annotate(**extra)
    if out is not None:
        result.save(out, force=True, figures=figures)
    return result


def iter_fits(tasks: Iterable[dict[str, Any]], *, executor: Executor | None = None,
              max_workers: int | None = None) -> Iterator[tuple[int, Any]]:
    """Run the fits of ``tasks`` and yield ``(index, Result or exception)`` as each finishes.

    Parameters and executors as in :func:`fit_many`.  A task that raises yields its
    exception (the other tasks go on); the progress bars of the fits are off.
    """
    tasks = [dict(t, progress=False) for t in tasks]
    for i, t in enumerate(tasks):
        if "observations" not in t:
            from .validation import InputError

            raise InputError(f"fit_many: task {i} has no 'observations'")
    own = executor is None
    if own:
        executor = process_pool(max_workers)
    try:
        futures = {executor.submit(run_task, t): i for i, t in enumerate(tasks)}
        for future in as_completed(futures):
            i = futures[future]
            try:
                yield i, future.result()
            except Exception as exc:  # reported; the other fits go on
                log.warning("fit %d failed: %s: %s", i, type(exc).__name__, exc)
                yield i, exc
    except BaseException:  # Ctrl-C, or the caller stopped early: stop the fits running
        if own:
            stop_workers(executor)
        raise
    finally:
        if own:
            executor.shutdown(wait=True, cancel_futures=True)


def fit_many(tasks: Iterable[dict[str, Any]], *, executor: Executor | None = None,
             max_workers: int | None = None, return_exceptions: bool = False) -> list[Any]:
    """Run many fits (calibration runs, many clouds) on any ``concurrent.futures.Executor``.

    Parameters
    ----------
    tasks : iterable of dict
        Keyword arguments of :func:`granular_dating.sampling.fit`, each with
        ``observations`` (an :class:`~granular_dating.observations.Observations`, a
        :class:`~granular_dating.scenefile.SceneConfig` or the path of a scene file, readable
        where the fit runs).  Give each its own ``seed`` (and ``checkpoint`` path) for
        reproducible, resumable batches.  Optional keys: ``out``, a results directory the
        worker writes (``Result.save(out, force=True)``; on a cluster it must be on a file
        system the workers share), ``figures`` (False: ``out`` without the figures) and
        ``summary``, a dict of entries added to the result's summary.
    executor : concurrent.futures.Executor, optional
        Where to run them: default local processes (:func:`process_pool`, shut down
        afterwards); on a cluster ``dask.distributed.Client(address).get_executor(pure=False)``
        or ``mpi4py.futures.MPIPoolExecutor()`` (the caller shuts those down).
    max_workers : int, optional
        Size of the default process pool (default: the number of CPUs).
    return_exceptions : bool
        A failed fit's exception takes its place in the list.  Otherwise (default) every fit
        still runs to its end, and then the exception of the first failed task is raised.

    Returns
    -------
    list of Result
        In the order of ``tasks``.
    """
    tasks = list(tasks)
    results: list[Any] = [None] * len(tasks)
    for i, res in iter_fits(tasks, executor=executor, max_workers=max_workers):
        results[i] = res
    if not return_exceptions:
        for res in results:
            if isinstance(res, BaseException):
                raise res
    return results


def process_pool(max_workers: int | None = None) -> Executor:
    """The default executor: local processes started by a fork server where there is one
    (Python 3.14's default on Linux; forking a process with threads - a tqdm monitor, a dask
    client - can deadlock), else the platform's default.  As with any process pool, a script
    that uses it must guard its top level with ``if __name__ == "__main__":``."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("forkserver" if "forkserver" in methods else None)
    return ProcessPoolExecutor(max_workers=max_workers, mp_context=context)


def stop_workers(pool: Any) -> None:
    """Terminate a process pool's workers now, not after their fits (when the caller was
    interrupted but the workers were not, or stopped iterating early).  Their checkpoints
    are left to ``--resume``."""
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()


def default_workers(n_tasks: int) -> int:
    """Local processes for ``n_tasks`` fits: one per task, at most one per CPU."""
    return max(1, min(n_tasks, os.cpu_count() or 1))


__all__ = ["fit_many", "iter_fits", "run_task", "process_pool", "default_workers"]
