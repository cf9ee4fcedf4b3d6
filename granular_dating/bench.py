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

Results go to ``DIR/performance.json`` and ``DIR/work_precision.png``.
"""

from __future__ import annotations

import json
import logging
import platform
import resource
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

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
    from .kinetics import evolve

    t = np.logspace(-2, np.log10(t_max), n_times)
    rows = []
    refs: dict[tuple, Any] = {}
    for delta in deltas:
        for model, opts, ref_model, ref_opts in SWEEP:
            key = (delta, ref_model, tuple(sorted(ref_opts.items())))
            if key not in refs:
                refs[key] = evolve(t, delta, ref_model, **ref_opts)
            ref = refs[key]
            ev = evolve(t, delta, model, **opts)
            cost = _per_call(lambda m=model, o=opts, d=delta: evolve(t, d, m, **o), min_time)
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
    from .kinetics import sonine2, table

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
    from .demo import write_scene

    scene, _ = write_scene(workdir, quick=False)
    return scene


def likelihood_cost(scene: Path, nwalkers: int = 32, min_time: float = 0.5
                    ) -> list[dict[str, Any]]:
    """Seconds per walker-step of the demo posterior for the table and direct ODE models."""
    from .sampling import build_logpost
    from .scenefile import load_scene

    sc = load_scene(scene)
    rows = []
    for model, opts in (("table", {"base": "sonine2"}), ("table", {"base": "boltzmann"}),
                        ("linear", {}), ("sonine2", {}), ("boltzmann", {})):
        logpost, *_ = build_logpost(sc.observations, sc.priors, model=model, model_options=opts,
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
    from .sampling import fit
    from .scenefile import load_scene

    sc = load_scene(scene)
    out: dict[str, Any] = {}
    runs = [("auto", {}, None, repeats), ("table", {"base": "sonine2"}, None, repeats)]
    if naive:
        runs.append(("sonine2", {}, naive_max_steps, 1))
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
    slow = out.get("sonine2")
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


def plot_work_precision(rows: list[dict[str, Any]], path: Path) -> None:
    """Time per call against max |a2 error|, one panel per delta."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
        naive_max_steps: int | None = None) -> dict[str, Any]:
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
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result: dict[str, Any] = {
        "machine": {"platform": platform.platform(), "processor": platform.processor(),
                    "python": platform.python_version(), "cpus": _cpus()},
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    deltas = (0.1,) if quick else (0.01, 0.1, 0.3)
    result["work_precision"] = work_precision(deltas, min_time=0.05 if quick else 0.5)
    plot_work_precision(result["work_precision"], out / "work_precision.png")
    result["model_level"] = model_level(deltas, min_time=0.05 if quick else 0.5)
    with tempfile.TemporaryDirectory() as tmp:
        scene = _demo_scene(Path(tmp))
        result["likelihood"] = likelihood_cost(scene, min_time=0.05 if quick else 0.5)
        if not quick:
            result["fits"] = fit_speed(scene, naive=naive, naive_max_steps=naive_max_steps)
    (out / "performance.json").write_text(json.dumps(result, indent=1, default=str))
    return result


def _cpus() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


__all__ = ["run", "work_precision", "likelihood_cost", "fit_speed", "plot_work_precision",
           "SWEEP"]
