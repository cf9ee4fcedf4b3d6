"""Speed against error: the measurements behind ``docs/performance.md``.

``granular-dating bench [--out DIR]`` measures, in one run on
one machine, so that every comparison is a ratio of numbers taken side by side:

1. **Work-precision** of every forward model: time per :func:`granular_dating.evolve` call on
   50 log-spaced times up to 1e6 tau_c(0), and its maximum error against the same physics at
   a tight tolerance (``"table"`` against its base model, ODE models against themselves at
   ``rtol=1e-11``, ``"linear"`` against ``"sonine2"``).
2. **Likelihood cost per walker-step** of the demo scene's posterior, for the fast table and
   for the models solved directly (an ODE per walker).
3. **Time to a converged posterior** of the demo scene: the fit with ``model="table"``
   against a naive fit that solves the ``"sonine2"`` ODE in every likelihood call (same
   physics, same seed and sampler settings), with the posterior quantiles of both; and the
   production fit (``"auto"``).  Peak memory (max RSS) of the process is recorded.
4. **The headline figures** (:func:`headline`), side by side: a fit with a *named* model
   (``[model] name = "sonine2"``, 12 epochs, delta prior [1e-3, 0.3]) served by its table,
   including the table's build in an empty cache, against the same fit solved directly
   (``accelerate = false``, step-capped: a lower bound); one ``evolve()`` curve of 50 times
   through the table against one ``"sonine2"`` solve at ``rtol=1e-10`` at 12 deltas in
   [1e-4, 0.3], with the table's true error; the CLI fit (``granular-dating fit``, a
   subprocess, checkpoint and figures included) against the API fit of the same scene,
   decomposed (:func:`cli_vs_api`); and the time of
   :func:`granular_dating.outputs.plots.write_all` on its result, per figure.  Every one is
   given in wall and in CPU time (``time.process_time`` and the children's ``getrusage``)
   with the machine's load average: on a shared machine the wall time is longer by the load,
   the CPU time is what one quiet core would take.

Results go to ``DIR/performance.json`` and ``DIR/work_precision.png``.
"""

from __future__ import annotations

import json
import logging
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
import timeit
from pathlib import Path
from typing import Any

import numpy as np

from ..fitting import fit
from ..inference.priors import DELTA_RANGE
from ..inference.sampling import build_logpost
from ..kinetics import evolve, sonine2, table
from ..observations import write_csv
from ..outputs import plots
from ..scenefile import load_scene
from . import demo
from .demo import write_scene

log = logging.getLogger(__name__)

#: (model, options, reference model, reference options) of the work-precision sweep.
SWEEP: tuple[tuple[str, dict, str, dict], ...] = (
    ("linear", {}, "sonine2", {"rtol": 1e-12}),
    *(("sonine2", {"rtol": r}, "sonine2", {"rtol": 1e-12}) for r in (1e-4, 1e-6, 1e-8, 1e-10)),
    *(("closure", {"rtol": r}, "closure", {"rtol": 1e-11}) for r in (1e-6, 1e-8)),
    *(("closure3", {"rtol": r}, "closure3", {"rtol": 1e-11}) for r in (1e-6, 1e-8)),
    ("boltzmann", {}, "boltzmann", {"rtol": 1e-11}),
    ("table", {"base": "sonine2"}, "sonine2", {"rtol": 1e-12}),
    ("table", {"base": "boltzmann"}, "boltzmann", {"rtol": 1e-11}),
)


def _per_call(fn, min_time: float = 0.5, max_calls: int = 100_000) -> float:
    """Seconds per call of ``fn`` (after one warm-up call)."""
    fn()
    n, t0 = 0, time.perf_counter()
    while n < max_calls:
        fn()
        n += 1
        if time.perf_counter() - t0 > min_time:
            break
    return (time.perf_counter() - t0) / n


def _label(model: str, options: dict) -> str:
    extra = ",".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in options.items())
    return f"{model}[{extra}]" if extra else model


def work_precision(deltas: tuple[float, ...] = (0.01, 0.1, 0.3), n_times: int = 50,
                   t_max: float = 1e6, min_time: float = 0.5) -> list[dict[str, Any]]:
    """Time per call and max error of every model of :data:`SWEEP` at each delta."""
    t = np.logspace(-2, np.log10(t_max), n_times)
    rows = []
    refs: dict[tuple, Any] = {}
    for delta in deltas:
        for model, opts, ref_model, ref_opts in SWEEP:
            key = (delta, ref_model, tuple(sorted(ref_opts.items())))
            if key not in refs:
                refs[key] = evolve(t, delta, ref_model, accelerate=False, **ref_opts)
            ref = refs[key]
            ev = evolve(t, delta, model, accelerate=False, **opts)
            cost = _per_call(lambda m=model, o=opts, d=delta: evolve(t, d, m, accelerate=False,
                                                                      **o), min_time)
            rows.append({
                "model": model, "options": opts, "label": _label(model, opts), "delta": delta,
                "reference": _label(ref_model, ref_opts), "seconds_per_call": cost,
                "max_abs_a2_error": float(np.max(np.abs(ev.a2 - ref.a2))),
                "max_rel_u_error": float(np.max(np.abs(ev.u / ref.u - 1))),
            })
            log.info("%-28s delta=%-5g %9.3f ms/call  |da2|=%.1e", rows[-1]["label"], delta,
                     cost * 1e3, rows[-1]["max_abs_a2_error"])
    return rows


def model_level(deltas: tuple[float, ...] = (0.01, 0.1, 0.3), n_times: int = 50,
                t_max: float = 1e6, batch: int = 64, min_time: float = 0.5
                ) -> list[dict[str, Any]]:
    """The table against one ``"sonine2"`` solve at the model level (no ``evolve`` checks).

    What the likelihood calls: ``kinetics.table.solve_batch`` for one curve and per curve of
    a batch of ``batch`` walkers, next to ``kinetics.sonine2.solve`` (default tolerance) on
    the same times, with the table's error against a tight ``sonine2`` solve.
    """
    t = np.logspace(-2, np.log10(t_max), n_times)
    rows = []
    for delta in deltas:
        d1 = np.array([delta])
        tb = np.repeat(t[None, :], batch, axis=0)
        db = np.full(batch, delta)
        one = _per_call(lambda d=d1: table.solve_batch(t[None, :], d, "sonine2"), min_time)
        many = _per_call(lambda d=db, x=tb: table.solve_batch(x, d, "sonine2"), min_time) / batch
        ode = _per_call(lambda d=delta: sonine2.solve(t, d), min_time)
        u_ref, a2_ref = sonine2.solve(t, delta, rtol=1e-12)
        u_tab, a2_tab = table.solve_batch(t[None, :], d1, "sonine2")
        rows.append({
            "delta": delta, "table_one_curve_s": one, "table_per_curve_in_batch_s": many,
            "batch": batch, "sonine2_solve_s": ode, "speedup_one_curve": ode / one,
            "speedup_batch": ode / many,
            "max_abs_a2_error": float(np.max(np.abs(a2_tab[0] - a2_ref))),
            "max_rel_u_error": float(np.max(np.abs(u_tab[0] / u_ref - 1))),
        })
        log.info("model level delta=%-5g table %.1f us (batch %.2f us/curve), sonine2 %.2f ms: "
                 "%.0fx / %.0fx", delta, one * 1e6, many * 1e6, ode * 1e3, ode / one,
                 ode / many)
    return rows


def _demo_scene(workdir: Path) -> Path:
    scene, _ = write_scene(workdir, quick=False)
    return scene


def likelihood_cost(scene: Path, nwalkers: int = 32, min_time: float = 0.5
                    ) -> list[dict[str, Any]]:
    """Seconds per walker-step of the demo posterior for the table and direct ODE models."""
    sc = load_scene(scene)
    rows = []
    for model, opts in (("table", {"base": "sonine2"}), ("table", {"base": "boltzmann"}),
                        ("linear", {}), ("sonine2", {}), ("boltzmann", {})):
        logpost, *_ = build_logpost(sc.observations, sc.priors, model=model,
                                    model_options=opts or {"accelerate": False},
                                    number_density=sc.number_density,
                                    number_density_err=sc.number_density_err)
        rng = np.random.default_rng(0)
        theta = _walkers_near_truth(logpost, scene, nwalkers, rng)
        direct = model not in ("table", "linear")
        calls = 1 if direct else 10
        cost = _per_call(lambda lp=logpost, th=theta: lp.log_prob(th), min_time if not direct
                         else 0.0, max_calls=calls)
        rows.append({"model": _label(model, opts), "nwalkers": nwalkers,
                     "seconds_per_walker_step": cost / nwalkers})
        log.info("likelihood %-26s %10.2f us per walker-step", rows[-1]["model"],
                 cost / nwalkers * 1e6)
    return rows


def _walkers_near_truth(logpost: Any, scene: Path, n: int, rng: np.random.Generator
                        ) -> np.ndarray:
    truth = json.loads((scene.parent / "truth.json").read_text())
    values = {k: np.full(n, float(truth[k])) for k in logpost.space.names}
    theta = logpost.space.from_physical(values)
    return theta + 1e-3 * rng.standard_normal(theta.shape)


def _quantiles(result: Any) -> dict[str, list[float]]:
    out = {}
    for name, p in result.summary()["parameters"].items():
        if p.get("median") is not None:
            out[name] = [p.get("q05"), p.get("median"), p.get("q95")]
    return out


def fit_speed(scene: Path, *, naive: bool = True, naive_max_steps: int | None = None,
              repeats: int = 3) -> dict[str, Any]:
    """Wall time to a converged demo posterior: table vs the naive ODE fit, and "auto".

    The fast fits are run ``repeats`` times (same seed: the same chain each time) and their
    median wall time is reported, so that a second of machine noise does not move the ratio;
    the naive fit, minutes long, runs once.  ``"auto"`` runs first in the process and so also
    pays the one-time imports and the loading of compiled kernels.
    """
    sc = load_scene(scene)
    out: dict[str, Any] = {}
    runs = [("auto", {}, None, repeats), ("table", {"base": "sonine2"}, None, repeats)]
    if naive:
        runs.append(("sonine2", {"accelerate": False}, naive_max_steps, 1))
    for model, opts, cap, n_runs in runs:
        sampler = dict(sc.sampler or {})
        sampler.pop("seed", None)
        if cap is not None:
            sampler["max_steps"] = cap
        walls = []
        for _ in range(max(1, n_runs)):
            t0 = time.perf_counter()
            result = fit(sc, model=model, model_options=opts or None, seed=1, sampler=sampler,
                         progress=False)
            walls.append(time.perf_counter() - t0)
        wall = float(np.median(walls))
        summ = result.summary()
        out[_label(model, opts)] = {
            "seconds": wall,
            "seconds_each_run": walls,
            "model_used": summ.get("model"),
            "converged": summ.get("convergence", {}).get("converged"),
            "steps": [m.get("diagnostics", {}).get("steps") for m in summ.get("modes", [])
                      if m.get("sampled")],
            "quantiles": _quantiles(result),
            "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        }
        log.info("fit %-20s %8.1f s", _label(model, opts), wall)
    fast = out.get("table[base=sonine2]")
    slow = out.get("sonine2[accelerate=False]")
    if fast and slow:
        out["speedup_table_vs_naive"] = slow["seconds"] / fast["seconds"]
        diffs = {}
        for name, q in fast["quantiles"].items():
            qs = slow["quantiles"].get(name)
            if qs and None not in q and None not in qs:
                width = abs(q[2] - q[0]) or 1.0
                diffs[name] = max(abs(a - b) for a, b in zip(q, qs, strict=True)) / width
        out["max_quantile_difference_in_widths"] = diffs
    return out


def one_curve(deltas: np.ndarray | None = None, n_times: int = 50, t_max: float = 1e6,
              min_time: float = 0.3) -> list[dict[str, Any]]:
    """One ``evolve()`` curve through the table against one direct ``"sonine2"`` solve.

    At each delta (default 12, log-uniform in [1e-4, 0.3]): ``evolve(t, delta, "sonine2")``
    (the fast path of the certified table) and ``evolve(t, delta, "sonine2", rtol=1e-10)``
    (solved), timed next to each other (best of 5 and of 3 repeats), with the table's true
    error against ``"sonine2"`` at ``rtol=1e-12``.
    """
    deltas = np.geomspace(*DELTA_RANGE, 12) if deltas is None else np.asarray(deltas)
    t = np.logspace(-2, np.log10(t_max), n_times)
    rows = []
    for delta in (float(d) for d in deltas):
        fast = evolve(t, delta, "sonine2")
        # best of 5 repeats each: the least disturbed by other work on a shared machine
        n_fast = max(1, int(min_time / 5 / 5e-6))
        tab = min(timeit.repeat(lambda d=delta: evolve(t, d, "sonine2"), number=n_fast,
                                repeat=5)) / n_fast
        ode = min(timeit.repeat(lambda d=delta: evolve(t, d, "sonine2", rtol=1e-10), number=2,
                                repeat=3)) / 2
        u_ref, a2_ref = sonine2.solve(t, delta, rtol=1e-12)
        rows.append({"delta": delta, "method": fast.method, "table_s": tab, "sonine2_s": ode,
                     "ratio": ode / tab,
                     "max_abs_a2_error": float(np.max(np.abs(fast.a2 - a2_ref))),
                     "max_rel_u_error": float(np.max(np.abs(fast.u / u_ref - 1)))})
        log.info("one curve delta=%-8.3g table %.2f us, sonine2 %.2f ms: %.0fx", delta,
                 tab * 1e6, ode * 1e3, ode / tab)
    return rows


def table_errors(base: str = "sonine2", n_delta: int = 24, seed: int = 20261215
                 ) -> dict[str, Any]:
    """The table's stated error against its true error on a fresh random sample."""
    tab = table.load(base)
    ea2, eu = table.measure_error(tab, base, n_delta=n_delta, seed=seed)
    return {"base": base, "stated_a2": tab.info.max_abs_a2_error,
            "stated_u": tab.info.max_rel_u_error, "true_a2_random": ea2, "true_u_random": eu,
            "n_delta": tab.info.n_delta}


def named_scene(workdir: Path, *, model: str = "sonine2", n_epochs: int = 12,
                delta_low: float = 1e-3) -> Path:
    """A demo-like scene with ``[model] name = model``, ``n_epochs`` epochs over the demo's
    window and the delta prior ``[delta_low, 0.3]`` (data made by ``model``)."""
    workdir.mkdir(parents=True, exist_ok=True)
    times = np.linspace(0.0, demo.WINDOW, n_epochs)
    obs, truth = demo.campaign(demo.SEED, times=times, base=model)
    write_csv(obs, workdir / "observations.csv", comment="bench: named-model campaign")
    text = demo.scene_text(truth, model=model, model_options={}, sampler=demo.SAMPLER,
                           seed=demo.SEED)
    old = f'delta = {{ dist = "loguniform", low = {demo.PRIORS["delta"]["low"]!r}'
    if old not in text:  # pragma: no cover - the demo's prior changed
        raise RuntimeError("bench: cannot set the delta prior of the named-model scene")
    text = text.replace(old, f'delta = {{ dist = "loguniform", low = {delta_low!r}')
    (workdir / "scene.toml").write_text(text)
    return workdir / "scene.toml"


def _clocks() -> tuple[float, float, float]:
    """Wall, this process's CPU and its finished children's CPU (seconds)."""
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.perf_counter(), time.process_time(), ch.ru_utime + ch.ru_stime


def _since(start: tuple[float, float, float]) -> dict[str, float]:
    """``{"wall_s", "cpu_s"}`` since ``start`` (:func:`_clocks`); CPU of this process and of
    the children that finished meanwhile."""
    now = _clocks()
    return {"wall_s": now[0] - start[0], "cpu_s": (now[1] - start[1]) + (now[2] - start[2])}


def _load() -> float | None:
    """The machine's 1-minute load average (how many processes shared its cores)."""
    try:
        return os.getloadavg()[0]
    except OSError:  # pragma: no cover - platform without it
        return None


def named_fit(scene: Path, *, direct_max_steps: int | None = 300) -> dict[str, Any]:
    """The named-model fit through its table, the table built in an empty cache, against the
    same fit solved directly (``accelerate=False``, step-capped).

    The accelerated fit is timed in two stages, wall and CPU each: the table's build (and
    its write to the cache), then the fit with the table in memory; the sum is the fit a user
    runs first.  CPU time is what a quiet machine's wall time would be (one thread); the wall
    time of a shared machine is longer by its load (``load_average``).
    """
    sc = load_scene(scene)
    out: dict[str, Any] = {"load_average": _load()}
    old = os.environ.get("GRANULAR_DATING_CACHE")
    base = sc.model or "sonine2"
    with tempfile.TemporaryDirectory() as cache:
        os.environ["GRANULAR_DATING_CACHE"] = cache
        table.load.cache_clear()
        try:
            start = _clocks()
            table.load(base)
            out["table_build"] = _since(start)
            start = _clocks()
            res = fit(sc, progress=False)
            out["fit_with_table"] = _since(start)
        finally:
            if old is None:
                os.environ.pop("GRANULAR_DATING_CACHE", None)
            else:
                os.environ["GRANULAR_DATING_CACHE"] = old
            table.load.cache_clear()
    out["accelerated_s"] = out["table_build"]["wall_s"] + out["fit_with_table"]["wall_s"]
    out["accelerated_cpu_s"] = out["table_build"]["cpu_s"] + out["fit_with_table"]["cpu_s"]
    summ = res.summary()
    out["model_info"] = {k: summ["model_info"].get(k) for k in ("label", "method", "reason")}
    out["accelerated_steps"] = [m.get("diagnostics", {}).get("steps")
                                for m in summ.get("modes", []) if m.get("sampled")]
    sampler = dict(sc.sampler or {})
    sampler.pop("seed", None)
    if direct_max_steps is not None:
        sampler["max_steps"] = direct_max_steps
    start = _clocks()
    slow = fit(sc, model_options={"accelerate": False}, sampler=sampler, progress=False)
    direct = _since(start)
    out["direct_s"], out["direct_cpu_s"] = direct["wall_s"], direct["cpu_s"]
    out["direct_max_steps"] = direct_max_steps
    out["direct_is_lower_bound"] = direct_max_steps is not None
    out["direct_method"] = slow.summary()["model_info"].get("method")
    log.info("named-model fit: table %.1f s (%.1f s CPU; build included), direct %.1f s%s",
             out["accelerated_s"], out["accelerated_cpu_s"], out["direct_s"],
             f" (capped at {direct_max_steps} steps)" if direct_max_steps else "")
    return out


def _process(argv: list[str]) -> dict[str, Any]:
    """Run a Python subprocess (this interpreter); its wall and CPU time and exit code."""
    start = _clocks()
    proc = subprocess.run([sys.executable, *argv], capture_output=True, text=True, check=False)
    out = _since(start)
    out["returncode"] = proc.returncode
    if proc.returncode != 0:
        log.warning("bench: %s failed: %s", " ".join(argv[:4]), proc.stderr.strip()[-500:])
    return out


def figure_times(result: Any, out_dir: Path, truths: dict | None = None) -> dict[str, Any]:
    """CPU and wall time of :func:`plots.write_all`, its first call in the process (which
    imports matplotlib unless something did before: ``pyplot_imported_before``), with the
    time of each figure in that call."""
    each: dict[str, dict[str, float]] = {}
    loaded = "matplotlib.pyplot" in sys.modules  # else its import is in the time
    start = _clocks()
    written = plots.write_all(result, out_dir, truths=truths, timings=each)
    return {"write_all_first": _since(start), "n_figures": len(written), "each": each,
            "pyplot_imported_before": loaded}


def cli_vs_api(scene: Path, workdir: Path) -> dict[str, Any]:
    """The CLI fit (a subprocess) against the API fit, decomposed, with the figures' time.

    Side by side, wall and CPU each: the API fit in this process (its second run: imports
    done, compiled kernels loaded; the first is ``api_first``); the same fit in a fresh
    process through the API (``python -c``: process start, imports and the first fit's
    one-time loads); ``granular-dating fit --help`` (the CLI's start-up); the CLI fit without
    figures (plus its checkpoint and the saved result) and with them; and
    :func:`figure_times` on the API result.
    """
    truth_path = scene.parent / "truth.json"
    truths = json.loads(truth_path.read_text()) if truth_path.is_file() else None
    out: dict[str, Any] = {"load_average": _load()}
    for key in ("api_first", "api"):  # the second: warm, as a user's second fit
        start = _clocks()
        res = fit(scene, progress=False)
        out[key] = _since(start)
    out["figures"] = figure_times(res, workdir / "figures", truths)
    code = f"from granular_dating import fit; fit({str(scene)!r}, progress=False)"
    out["api_process"] = _process(["-c", code])
    out["cli_help"] = _process(["-m", "granular_dating.cli", "fit", "--help"])
    cli = ["-m", "granular_dating.cli", "fit", str(scene), "--no-progress", "--force"]
    out["cli_no_figures"] = _process([*cli, "--out", str(workdir / "cli-nofig"), "--no-figures"])
    out["cli"] = _process([*cli, "--out", str(workdir / "cli")])
    # the flat figures the summary line prints
    out["cli_s"], out["api_s"] = out["cli"]["wall_s"], out["api"]["wall_s"]
    out["ratio"] = out["cli_s"] / out["api_s"]
    out["cpu_ratio"] = out["cli"]["cpu_s"] / out["api"]["cpu_s"]
    out["figures_s"] = out["figures"]["write_all_first"]["wall_s"]
    out["figures_cpu_s"] = out["figures"]["write_all_first"]["cpu_s"]
    out["cli_returncode"] = out["cli"]["returncode"]
    log.info("CLI fit %.1f s, API fit %.1f s (x%.1f); figures %.1f s", out["cli_s"],
             out["api_s"], out["ratio"], out["figures_s"])
    return out


def headline(workdir: Path, *, quick: bool = False, direct_max_steps: int | None = 300
             ) -> dict[str, Any]:
    """The four headline figures of the performance page, measured in one run."""
    out: dict[str, Any] = {
        "one_curve": one_curve(np.geomspace(*DELTA_RANGE, 3 if quick else 12),
                               min_time=0.05 if quick else 0.3),
        "table_error": table_errors(n_delta=4 if quick else 24),
    }
    if not quick:
        out["named_fit"] = named_fit(named_scene(workdir / "named"),
                                     direct_max_steps=direct_max_steps)
        out["cli_vs_api"] = cli_vs_api(_demo_scene(workdir / "demo"), workdir / "demo")
    return out


def plot_work_precision(rows: list[dict[str, Any]], path: Path) -> None:
    """Time per call against max |a2 error|, one panel per delta."""
    import matplotlib  # deferred: matplotlib, 0.5 s, only for the figure

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # deferred: matplotlib.pyplot, 2.0 s, only for the figure

    deltas = sorted({r["delta"] for r in rows})
    fig, axes = plt.subplots(1, len(deltas), figsize=(4.2 * len(deltas), 3.8), sharey=True)
    axes = np.atleast_1d(axes)
    models = sorted({r["model"] for r in rows})
    colors = dict(zip(models, plt.cm.tab10.colors, strict=False))
    for ax, d in zip(axes, deltas, strict=True):
        for m in models:
            sel = [r for r in rows if r["delta"] == d and r["model"] == m]
            err = [max(r["max_abs_a2_error"], 1e-16) for r in sel]
            cost = [r["seconds_per_call"] * 1e3 for r in sel]
            ax.loglog(err, cost, "o-", color=colors[m], label=m)
            for r, e, c in zip(sel, err, cost, strict=True):
                if r["options"]:
                    tag = ",".join(str(v) for v in r["options"].values())
                    ax.annotate(tag, (e, c), fontsize=6, xytext=(3, 3),
                                textcoords="offset points")
        ax.set_title(f"delta = {d:g}")
        ax.set_xlabel("max |a2 - a2_reference| (dimensionless)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("time per evolve() call, 50 times (ms)")
    axes[-1].legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run(out_dir: str | Path, *, quick: bool = False, naive: bool = True,
        naive_max_steps: int | None = None, named_max_steps: int | None = 300,
        fits: bool = True) -> dict[str, Any]:
    """All measurements; writes ``performance.json`` and ``work_precision.png`` to ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Output directory (created).
    quick : bool
        Short timing loops, one delta, no fits (a smoke test).
    naive : bool
        Include the naive ODE fit (slow: tens of minutes).
    naive_max_steps : int, optional
        Step cap of the naive fit (its time is then a lower bound).
    named_max_steps : int, optional
        Step cap of the directly solved named-model fit (``None``: uncapped, ~10-20 min).
    fits : bool
        Include the demo fits of :func:`fit_speed`.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result: dict[str, Any] = {
        "machine": {"platform": platform.platform(), "processor": platform.processor(),
                    "python": platform.python_version(), "cpus": _cpus()},
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "commit": _commit(),
    }
    deltas = (0.1,) if quick else (0.01, 0.1, 0.3)
    result["work_precision"] = work_precision(deltas, min_time=0.05 if quick else 0.5)
    plot_work_precision(result["work_precision"], out / "work_precision.png")
    result["model_level"] = model_level(deltas, min_time=0.05 if quick else 0.5)
    with tempfile.TemporaryDirectory() as tmp:
        scene = _demo_scene(Path(tmp))
        result["headline"] = headline(Path(tmp) / "headline", quick=quick,
                                      direct_max_steps=named_max_steps)
        result["likelihood"] = likelihood_cost(scene, min_time=0.05 if quick else 0.5)
        if not quick and fits:
            result["fits"] = fit_speed(scene, naive=naive, naive_max_steps=naive_max_steps)
    (out / "performance.json").write_text(json.dumps(result, indent=1, default=str))
    return result


def _commit() -> str | None:
    """The git commit of the package's checkout (``None`` outside one)."""
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, cwd=Path(__file__).parent, check=False, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def _cpus() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


__all__ = ["run", "work_precision", "likelihood_cost", "fit_speed", "plot_work_precision",
           "headline", "one_curve", "table_errors", "named_fit", "named_scene", "cli_vs_api",
           "SWEEP"]
