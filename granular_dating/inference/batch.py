"""Many tasks at once on any ``concurrent.futures.Executor``: the machinery of ``fit_many``.

:func:`granular_dating.fitting.fit_many` (``granular_dating.fit_many``) and
:func:`granular_dating.fitting.iter_fits` run a list of fits - calibration runs, many
clouds, many scenes - through :func:`as_completed_results`: on local processes
(:func:`process_pool`), on a ``dask.distributed`` cluster
(``Client(address).get_executor(pure=False)``) or on MPI ranks
(``mpi4py.futures.MPIPoolExecutor()``).  A task that fails does not stop the others; each result (or
its exception) is handed back as soon as it is done, which is what
``granular-dating fit A.toml B.toml ...`` prints from.  See ``docs/dating.md`` ("Batches"). """

from __future__ import annotations

import logging
import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from typing import Any

log = logging.getLogger(__name__)


def process_pool(max_workers: int | None = None) -> Executor:
    """The default executor: local processes started by a fork server where there is one
    (Python 3.14's default on Linux; forking a process with threads - a tqdm monitor, a dask
    client - can deadlock), else the platform's default.  As with any process pool, a script
    that uses it must guard its top level with ``if __name__ == "__main__":``.

    The workers log as this process does: where its root logger has a handler (the CLI's
    ``-v``, or a user's ``logging.basicConfig``), each worker gets one at the same level and
    format (a started process does not inherit the configuration)."""
    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("forkserver" if "forkserver" in methods else None)
    return ProcessPoolExecutor(max_workers=max_workers, mp_context=context,
                               initializer=configure_worker_logging,
                               initargs=log_configuration())


def log_configuration() -> tuple[int, str | None]:
    """``(level, format)`` of this process's root logger; ``format`` is None when the root
    logger has no handler (then workers are left alone)."""
    root = logging.getLogger()
    formats = [h.formatter._fmt for h in root.handlers if h.formatter is not None]
    if not root.handlers:
        return root.level, None
    return root.level, (formats[0] if formats else logging.BASIC_FORMAT)


def configure_worker_logging(level: int, fmt: str | None) -> None:
    """Give a worker process's root logger the handler of :func:`log_configuration`."""
    if fmt is not None and not logging.getLogger().handlers:
        logging.basicConfig(level=level, format=fmt)


def stop_workers(pool: Any) -> None:
    """Terminate a process pool's workers now, not after their tasks (when the caller was
    interrupted but the workers were not, or stopped iterating early).  The checkpoints of
    their fits are left to ``--resume``."""
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()


def as_completed_results(function: Callable[[Any], Any], items: Iterable[Any], *,
                         executor: Executor | None = None, max_workers: int | None = None
                         ) -> Iterator[tuple[int, Any]]:
    """``function(item)`` for every item on ``executor``; yield ``(index, result or the
    exception it raised)`` as each ends.

    Parameters
    ----------
    function : callable
        A top-level function (executors pickle it by name).
    items : iterable
        Its arguments, one task each.
    executor : concurrent.futures.Executor, optional
        Default: :func:`process_pool` (``max_workers``), shut down at the end, and its
        workers terminated if the caller is interrupted or stops iterating.
    max_workers : int, optional
        Size of the default pool (default: the number of CPUs).
    """
    own = executor is None
    if own:
        executor = process_pool(max_workers)
    try:
        futures = {executor.submit(function, item): i for i, item in enumerate(items)}
        for future in as_completed(futures):
            i = futures[future]
            try:
                yield i, future.result()
            except Exception as exc:  # reported; the other tasks go on
                log.warning("task %d failed: %s: %s", i, type(exc).__name__, exc)
                yield i, exc
    except BaseException:  # Ctrl-C, or the caller stopped early: stop the tasks running
        if own:
            stop_workers(executor)
        raise
    finally:
        if own:
            executor.shutdown(wait=True, cancel_futures=True)


def default_workers(n_tasks: int) -> int:
    """Local processes for ``n_tasks`` tasks: one per task, at most one per CPU."""
    return max(1, min(n_tasks, os.cpu_count() or 1))


__all__ = ["as_completed_results", "process_pool", "stop_workers", "default_workers"]
