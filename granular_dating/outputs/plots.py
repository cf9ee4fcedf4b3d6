"""Figures of a dating result, drawn headless (matplotlib's Agg backend) from a saved result.

:func:`write_all` writes every figure of a :class:`granular_dating.outputs.results.Result` into a
directory; ``granular-dating plot DIR`` calls it on a saved result.  The figures:

``a2_fit.png``
    The paper's Fig. 3 (a-c) for real: the measured ``a2`` with the posterior band of the
    noise-free model traced backwards from the observed window to the impact (top), the
    impact-time posterior with its modes under it, and the observed window with the
    posterior-predictive band (model plus noise) and the normalised residuals (bottom).
``temperature_fit.png``
    The same for ``T(t)`` (log scale), when ``T0`` is part of the posterior.
``impact_time.png``
    The posterior of the impact time (and the age at the last epoch), each mode coloured
    and marked with its median, 90 % interval and probability; the truth when known.
``corner.png``
    One- and two-dimensional marginals of the sampled parameters and the derived
    ``A alpha^(2/5)`` and grain diameter (log10 axes for positive quantities), with truths:
    the lower triangle of a pair plot (Foreman-Mackey 2016, JOSS 1, 24), each 2-D panel one
    image of a histogram shaded by its 39 % and 86 % highest-density regions.
``trace.png``, ``rank.png``
    Per-chain traces and rank histograms (Vehtari et al. 2021, Bayesian Anal. 16, 667:
    every chain's ranks are uniform when the chains mix) of each sampled parameter, per mode.

Every axis carries its unit.  The functions take the result's DataTree and ``summary()``
only, so they work on a result read back with :meth:`Result.load`.  The domain figures
(``a2_fit``, ``temperature_fit``, ``impact_time``) are drawn here; ``docs/cli.md`` (the
``plot`` command) says which library draws which figure, and why.  :func:`write_all` evaluates
the posterior's model curves once for both fit figures, reduces long chains to their
envelope for the trace (at most :data:`TRACE_POINTS` points per chain, :func:`decimate`),
draws each 2-D panel of the corner plot as one image, puts at most about
:data:`TICK_BINS` ticks on a linear axis and lays the figures out with fixed margins: the six
figures of the demo take about 1.3 s of CPU time once matplotlib is imported
(``docs/performance.md``).
"""

from __future__ import annotations

import gc
import logging
import math
import os
import time
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..base.cache import atomic_write_path
from ..inference.parameters import KIND_UNITS, LOG_SCALED, PARAMETERS, SYMBOLS

log = logging.getLogger(__name__)

#: File names written by :func:`write_all`, in order.
FIGURES: tuple[str, ...] = ("a2_fit.png", "temperature_fit.png", "impact_time.png",
                            "corner.png", "trace.png", "rank.png")

#: Plain-text axis labels (no LaTeX: the figures must render without a TeX installation).
LABELS: dict[str, str] = SYMBOLS

#: Quantities shown on a log10 axis in the corner plot.
_LOG = LOG_SCALED

_MODE_COLORS = ("C0", "C1", "C2", "C4", "C5", "C6", "C8", "C9")
_TRUTH = {"color": "C3", "lw": 1.2, "ls": "--"}
DPI: int = 100
#: zlib level of the PNG files (1: about 10-30 % larger files than the default 6, written in
#: half the time).
PNG_COMPRESSION: int = 1
#: At most this many points per chain in the trace plot (longer chains are thinned evenly).
TRACE_POINTS: int = 250


# --------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------


def _pyplot() -> Any:
    import matplotlib  # deferred: matplotlib, 0.5 s, only when a figure is drawn

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo"):
        matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt  # deferred: matplotlib.pyplot, 2.0 s, after the backend is set

    return plt


def _unit(summary: Mapping[str, Any], name: str) -> str:
    p = summary.get("parameters", {}).get(name) or {}
    unit = p.get("unit")
    if unit is None:  # a summary without the parameter: its fixed unit, if it has one
        kind = PARAMETERS[name].unit_kind if name in PARAMETERS else "dimensionless"
        unit = "" if kind in ("time", "temperature") else KIND_UNITS[kind]
    return str(unit)


def axis_label(name: str, summary: Mapping[str, Any], *, log10: bool = False) -> str:
    """Axis label of a quantity with its unit, e.g. ``"log10 tau_c(0) [d]"``.

    Dimensionless quantities are marked ``[dimensionless]`` so that no axis lacks a unit.
    """
    unit = _unit(summary, name) or "dimensionless"
    text = LABELS.get(name, name.replace("_", " "))
    return f"{'log10 ' if log10 else ''}{text} [{unit}]"


def _draws(dt: Any, name: str, group: str = "posterior") -> np.ndarray:
    """Draws (chain, draw) of a variable."""
    return np.asarray(dt[group][name].values, dtype=float)


def _mode_groups(dt: Any) -> list[tuple[int, Any]]:
    """``[(mode index, group)]`` of the per-mode chains; the posterior itself if unimodal."""
    groups = sorted((int(k.split("_", 1)[1]), k) for k in dt.children if k.startswith("mode_"))
    if not groups:
        return [(0, dt["posterior"])]
    return [(i, dt[k]) for i, k in groups]


#: Modes less probable than this are listed (legend, table) but not marked on the axes.
MARK_MODES_ABOVE: float = 0.01


def _sampled_modes(summary: Mapping[str, Any], min_p: float = 0.0
                   ) -> list[tuple[int, dict[str, Any]]]:
    return [(i, m) for i, m in enumerate(summary.get("modes", []))
            if m.get("probability") and m["probability"] >= min_p
            and m.get("impact_time_median") is not None]


def save_figure(fig: Any, path: Path) -> Path:
    """Write ``fig`` as a PNG at :data:`DPI` (atomically:
    :func:`granular_dating.base.cache.atomic_write_path`) and close it."""
    plt = _pyplot()
    try:
        atomic_write_path(path, lambda tmp: fig.savefig(
            tmp, dpi=DPI, format="png", pil_kwargs={"compress_level": PNG_COMPRESSION}))
    finally:
        plt.close(fig)
    return path


def _margins(fig: Any, *, left: float, right: float, bottom: float, top: float,
             hspace: float = 0.2, wspace: float = 0.2) -> None:
    """Fixed margins in inches (instead of ``tight_layout``, which lays every text out once
    more before the figure is drawn)."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=left / w, right=1.0 - right / w, bottom=bottom / h,
                        top=1.0 - top / h, hspace=hspace, wspace=wspace)


#: At most about this many intervals between the major ticks of a linear axis (matplotlib's
#: default fits ~9 on a wide axis; each tick is an object drawn with its label).
TICK_BINS: int = 5


def _fewer_ticks(fig: Any, nbins: int = TICK_BINS) -> None:
    """Linear axes of ``fig`` with matplotlib's automatic ticks get at most ``nbins + 1``."""
    from matplotlib.ticker import AutoLocator, MaxNLocator  # deferred: matplotlib, 0.5 s

    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if axis.get_scale() == "linear" and type(axis.get_major_locator()) is AutoLocator:
                axis.set_major_locator(MaxNLocator(nbins, steps=[1, 2, 2.5, 5, 10]))


def _log_y(ax: Any) -> None:
    """Log y axis; plain numbers (not 2.4x10^1) on the ticks when it spans < 2 decades."""
    from matplotlib.ticker import FuncFormatter  # deferred: matplotlib, 0.5 s, figures only

    ax.set_yscale("log")
    lo, hi = ax.get_ylim()
    if lo > 0 and hi / lo < 100:
        fmt = FuncFormatter(lambda v, _: f"{v:.3g}")
        ax.yaxis.set_major_formatter(fmt)
        ax.yaxis.set_minor_formatter(fmt)
        ax.tick_params(axis="y", which="minor", labelsize=6)


def _truth_line(ax: Any, value: float | None, *, vertical: bool = True, label: str | None = None
                ) -> None:
    if value is None or not np.isfinite(value):
        return
    (ax.axvline if vertical else ax.axhline)(value, label=label, **_TRUTH)


def _model_curves(dt: Any, summary: Mapping[str, Any], grid: np.ndarray, n_curves: int,
                  rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Noise-free ``a2`` and ``T`` of ``n_curves`` posterior draws on an observer-time grid.

    Returns ``(a2 (n, G), T (n, G) or None, impact times (n,))``; NaN before each impact.
    """
    # the command line's parser imports this module (for the figures' names) at every start
    from ..inference.likelihood import forward_batch  # deferred: inference.likelihood, 2.7 s

    post = dt["posterior"]
    ti = _draws(dt, "impact_time").ravel()
    dl = _draws(dt, "delta").ravel()
    tc = _draws(dt, "tau_c0").ravel()
    t0 = _draws(dt, "initial_temperature").ravel() if "initial_temperature" in post else None
    pick = rng.choice(ti.size, size=min(n_curves, ti.size), replace=False)
    tau = (grid[None, :] - ti[pick, None]) / tc[pick, None]
    before = tau < 0
    from . import options  # deferred: astropy and scipy of the laws (~1 s), figures only

    opts = options.decode(dt.attrs.get("model_options"))  # the law rebuilt from its record
    t_e = (_draws(dt, "expansion_time").ravel()[pick] if "expansion_time" in post
           else opts.get("expansion_time"))  # an expanding cloud: t_e sampled or fixed
    s_e = None if t_e is None else np.asarray(t_e, dtype=float) / tc[pick]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        u, a2 = forward_batch(np.clip(tau, 0.0, None), dl[pick], summary["model"], opts,
                              s_e=s_e)
    a2 = np.where(before, np.nan, a2)
    temp = None if t0 is None else np.where(before, np.nan, u * t0[pick, None])
    return a2, temp, ti[pick]


def column_quantiles(y: np.ndarray, q: Sequence[float]) -> np.ndarray:
    """Quantiles ``q`` of each column of ``y (n, G)``, NaNs ignored (NaN for an all-NaN column).

    The same numbers as ``np.nanquantile(y, q, axis=0)`` (linear interpolation between
    order statistics), from one sort of the whole array instead of one per column.

    Returns
    -------
    ndarray
        ``(len(q), G)``.
    """
    ys = np.sort(np.asarray(y, dtype=float), axis=0)  # NaNs sort last
    n = np.sum(~np.isnan(ys), axis=0)
    pos = np.asarray(q, dtype=float)[:, None] * np.maximum(n - 1, 0)[None, :]
    lo = np.floor(pos).astype(np.intp)
    hi = np.minimum(lo + 1, np.maximum(n - 1, 0)[None, :])
    a, b = np.take_along_axis(ys, lo, axis=0), np.take_along_axis(ys, hi, axis=0)
    with np.errstate(invalid="ignore"):
        out = a + (b - a) * (pos - lo)
    out[:, n == 0] = np.nan
    return out


def _band(ax: Any, x: np.ndarray, y: np.ndarray, q: np.ndarray, color: str, label: str
          ) -> None:
    """50 % and 90 % bands and the median of curves ``y (n, G)``, whose 5, 25, 50, 75 and
    95 % quantiles are ``q (5, G)``.

    Drawn only where at least half of the curves exist (after their impact), so that the
    band near the impact is not a mixture of a few early curves.
    """
    q = np.where(np.mean(np.isfinite(y), axis=0) < 0.5, np.nan, q)
    ax.fill_between(x, q[0], q[4], color=color, alpha=0.18, lw=0, label=f"{label}: 90 %")
    ax.fill_between(x, q[1], q[3], color=color, alpha=0.35, lw=0, label=f"{label}: 50 %")
    ax.plot(x, q[2], color=color, lw=1.2, label=f"{label}: median")


def _observed(dt: Any, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    obs = dt["observed_data"]
    cst = dt["constant_data"]
    time = np.asarray(obs["time"].values, dtype=float)
    y = np.asarray(obs[name].values, dtype=float)
    e = np.asarray(cst[f"{name}_err"].values, dtype=float)
    m = np.isfinite(y) & np.isfinite(e)
    return time[m], y[m], e[m]


def _time_grid(dt: Any, summary: Mapping[str, Any], n: int = 500) -> np.ndarray:
    """Observer times from before the earliest plausible impact to the last epoch.

    Dense just after the impact (where ``a2`` changes on the collision time) and across the
    observed window.
    """
    ti = _draws(dt, "impact_time").ravel()
    time = np.asarray(dt["observed_data"]["time"].values, dtype=float)
    lo = float(np.quantile(ti, 0.005))
    span = time[-1] - lo
    start = lo - 0.03 * span
    tc = float(np.median(_draws(dt, "tau_c0")))
    early = lo + np.geomspace(1e-3 * tc, max(time[0] - lo, 2e-3 * tc), n // 4)
    return np.unique(np.concatenate([np.linspace(start, time[-1], n), early,
                                     np.linspace(time[0], time[-1], n // 2)]))


# --------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------


def fit_curves(result: Any, n_curves: int = 300, seed: int = 0
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The observer-time grid and the noise-free ``a2`` and ``T`` of ``n_curves`` draws.

    What :func:`plot_fit` draws, computed once for both of its figures.

    Returns
    -------
    (ndarray, ndarray, ndarray or None)
        ``grid (G,)`` in the result's time unit, ``a2 (n, G)`` and ``T (n, G)`` (``None``
        without ``T0`` in the posterior); NaN before each draw's impact.
    """
    dt = result.data
    s = result.summary()
    grid = _time_grid(dt, s)
    a2, temp, _ = _model_curves(dt, s, grid, n_curves, np.random.default_rng(seed))
    return grid, a2, temp


def plot_fit(result: Any, quantity: str = "a2", *, truths: Mapping[str, float] | None = None,
             n_curves: int = 300, seed: int = 0,
             curves: tuple[np.ndarray, np.ndarray, np.ndarray | None] | None = None) -> Any:
    """``a2(t)`` (or ``T(t)``): data, posterior bands, backward trace to the impact, residuals.

    Parameters
    ----------
    result : Result
        A fit result (fresh or loaded).
    quantity : {"a2", "temperature"}
        What to plot.
    truths : mapping, optional
        Injected values (``impact_time``, ...; the observer's units) drawn as dashed lines.
    n_curves : int
        Posterior draws whose noise-free model makes the bands.
    seed : int
        Seed of the choice of draws.
    curves : tuple, optional
        :func:`fit_curves` of this result (computed here when not given).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.collections import LineCollection  # deferred: matplotlib, 0.5 s, drawn only

    plt = _pyplot()
    dt = result.data
    s = result.summary()
    truths = dict(truths or {})
    tu = s["time_unit"]
    grid, a2c, tc_ = curves if curves is not None else fit_curves(result, n_curves, seed)
    curves = a2c if quantity == "a2" else tc_
    if curves is None:
        raise ValueError("quantity: no temperature model (T0 is not in the posterior)")
    t_obs, y, e = _observed(dt, quantity)
    time_all = np.asarray(dt["observed_data"]["time"].values, dtype=float)
    ylab = "a2 [dimensionless]" if quantity == "a2" else \
        f"T (per unit mass) [{s['temperature_unit']}]"
    fig = plt.figure(figsize=(8.0, 8.2))
    gs = fig.add_gridspec(4, 1, height_ratios=[3.0, 1.1, 2.4, 1.0], hspace=0.62)
    ax = fig.add_subplot(gs[0])
    # single draws, each traced back to its own impact (one collection: cheap to draw)
    ax.add_collection(LineCollection([np.column_stack([grid, c]) for c in curves[:40]],
                                     colors="C0", linewidths=0.3, alpha=0.35))
    qc = column_quantiles(curves, [0.05, 0.25, 0.5, 0.75, 0.95])
    _band(ax, grid, curves, qc, "C0", "model")
    if t_obs.size:
        ax.errorbar(t_obs, y, yerr=e, fmt="o", ms=3, color="k", lw=0.8, label="observed")
    ax.axvspan(time_all[0], time_all[-1], color="0.85", alpha=0.5, lw=0,
               label="observed window")
    if quantity == "a2":
        ax.axhline(0.0, color="0.4", lw=0.6)
    else:
        _log_y(ax)
    for k, m in _sampled_modes(s, MARK_MODES_ABOVE):
        ax.axvline(m["impact_time_median"], color=_MODE_COLORS[k % 8], lw=0.8, ls=":")
    _truth_line(ax, truths.get("impact_time"), label="true impact time")
    ax.set_xlabel(f"observer time [{tu}]")
    ax.set_ylabel(ylab)
    what = "a2(t)" if quantity == "a2" else "T(t)"
    ax.set_title(f"{s.get('scene') or 'fit'}: {what} traced back to the impact\n"
                 f"model {_model_name(s, dt)}", fontsize=10)
    ax.legend(fontsize=7, loc="best", ncol=2)
    # the impact-time posterior under it, same x axis
    ax2 = fig.add_subplot(gs[1], sharex=ax)
    _impact_hist(ax2, dt, s, truths, bins=np.linspace(grid[0], grid[-1], 120))
    ax2.set_xlabel(f"impact time [{tu}]")
    ax2.set_ylabel(f"density [1/{tu}]", fontsize=8)
    # the observed window: predictive band and residuals
    ax3 = fig.add_subplot(gs[2])
    pp = dt["posterior_predictive"][quantity].values if "posterior_predictive" in dt.children \
        else None
    if pp is not None:
        rep = np.asarray(pp, dtype=float).reshape(-1, pp.shape[-1])
        q = column_quantiles(rep, [0.05, 0.25, 0.75, 0.95])
        ok = np.all(np.isfinite(q), axis=0)
        ax3.fill_between(time_all[ok], q[0][ok], q[3][ok], color="C2", alpha=0.2, lw=0,
                         label="posterior predictive: 90 %")
        ax3.fill_between(time_all[ok], q[1][ok], q[2][ok], color="C2", alpha=0.4, lw=0,
                         label="posterior predictive: 50 %")
    win = (grid >= time_all[0]) & (grid <= time_all[-1])
    med = qc[2]
    ax3.plot(grid[win], med[win], color="C0", lw=1.0, label="model: median")
    if t_obs.size:
        ax3.errorbar(t_obs, y, yerr=e, fmt="o", ms=3, color="k", lw=0.8, label="observed")
    if quantity == "temperature":
        _log_y(ax3)
    ax3.set_xlabel(f"observer time [{tu}]")
    ax3.set_ylabel(ylab)
    ax3.set_title("observed window: data and replicated data (model + noise)", fontsize=9)
    ax3.legend(fontsize=7, loc="best")
    ax4 = fig.add_subplot(gs[3], sharex=ax3)
    if t_obs.size:
        med_obs = np.interp(t_obs, grid[win], med[win])
        ax4.errorbar(t_obs, (y - med_obs) / e, yerr=1.0, fmt="o", ms=3, color="k", lw=0.8)
    ax4.axhline(0.0, color="0.4", lw=0.6)
    for lvl in (-2, 2):
        ax4.axhline(lvl, color="0.7", lw=0.5, ls="--")
    ax4.set_xlabel(f"observer time [{tu}]")
    ax4.set_ylabel("residual [sigma]", fontsize=8)
    fig.subplots_adjust(left=0.12, right=0.97, top=0.93, bottom=0.06)
    _fewer_ticks(fig)
    return fig


def _model_name(s: Mapping[str, Any], dt: Any) -> str:
    name = str(s.get("model", "?"))
    from . import options  # deferred: astropy and scipy of the laws (~1 s), figures only

    opts = options.decode(dt.attrs.get("model_options"))
    if opts:
        name += "[" + options.label(opts) + "]"
    return name


def _impact_hist(ax: Any, dt: Any, s: Mapping[str, Any], truths: Mapping[str, float],
                 bins: Any, x_of: Any = None) -> None:
    """Histogram of the impact time, one colour per mode, with medians and 90 % intervals."""
    ti = _draws(dt, "impact_time").ravel()
    modes = np.asarray(dt["sample_stats"]["mode"].values).ravel() if "mode" in \
        dt["sample_stats"] else np.zeros(ti.size, dtype=int)
    x = ti if x_of is None else x_of(ti)
    labels = {k: m for k, m in _sampled_modes(s)}
    ids = sorted(set(modes.tolist()))
    data = [x[modes == k] for k in ids]
    colors = [_MODE_COLORS[k % 8] for k in ids]
    names = []
    for k in ids:
        m = labels.get(k)
        p = m.get("probability") if m else None
        names.append(f"mode {k + 1}" + (f": p = {p:.3g}" if p is not None else ""))
    # stacked by mode, one filled step patch each (cheaper to draw than ax.hist's polygons)
    edges = np.asarray(bins, dtype=float)
    scale = 1.0 / (x.size * _bin_width(bins, x))
    base: Any = 0.0
    for d, color, name in zip(data, colors, names, strict=True):
        top = base + np.histogram(d, bins=edges)[0] * scale
        ax.stairs(top, edges, baseline=base, fill=True, color=color, alpha=0.75, label=name)
        base = top
    for k in ids:
        m = labels.get(k)
        if not m or m["probability"] < MARK_MODES_ABOVE:
            continue
        lo, med, hi = m["impact_time_q05"], m["impact_time_median"], m["impact_time_q95"]
        if x_of is not None:
            lo, med, hi = x_of(np.array([lo, med, hi]))
        c = _MODE_COLORS[k % 8]
        ax.axvline(med, color=c, lw=1.2)
        ax.axvspan(min(lo, hi), max(lo, hi), color=c, alpha=0.12, lw=0)
    tv = truths.get("impact_time")
    if tv is not None:
        _truth_line(ax, tv if x_of is None else float(x_of(np.array([tv]))[0]), label="truth")
    ax.set_yticks([])
    ax.legend(fontsize=7, loc="upper left")


def _bin_width(bins: Any, x: np.ndarray) -> float:
    if np.ndim(bins) == 0:
        return float(np.ptp(x)) / int(bins) if np.ptp(x) > 0 else 1.0
    b = np.asarray(bins, dtype=float)
    return float(np.mean(np.diff(b)))


def plot_impact_time(result: Any, *, truths: Mapping[str, float] | None = None) -> Any:
    """The impact-time posterior with its modes marked, and the age at the last epoch.

    With several modes far apart (their ages differing by more than a factor 5) the age is
    shown on a log axis, so that every mode is visible.
    """
    plt = _pyplot()
    dt = result.data
    s = result.summary()
    truths = dict(truths or {})
    tu = s["time_unit"]
    last = float(s["last_epoch"])
    age = last - _draws(dt, "impact_time").ravel()
    lo, hi = np.quantile(age, [0.001, 0.999])
    log_age = bool(s.get("multimodal")) and hi > 5 * lo and lo > 0
    fig, (ax, axt) = plt.subplots(2, 1, figsize=(7.5, 5.8), height_ratios=[2.2, 1.0])
    if log_age:
        bins = np.geomspace(lo, hi, 100)

        def x_of(t: Any) -> np.ndarray:
            return last - np.asarray(t, dtype=float)

        _impact_hist(ax, dt, s, truths, bins=bins, x_of=x_of)
        ax.set_xscale("log")
        ax.set_xlabel(f"age at the last epoch = {last:g} {tu} minus impact time [{tu}] "
                      "(log scale)")
    else:  # the central 99.9 %: a negligible far mode does not squash the figure
        t_lo, t_hi = np.quantile(_draws(dt, "impact_time").ravel(), [0.0005, 0.9995])
        tv = truths.get("impact_time")
        if tv is not None and np.isfinite(tv):
            t_lo, t_hi = min(t_lo, tv), max(t_hi, tv)
        pad = 0.05 * (t_hi - t_lo) if t_hi > t_lo else 1.0
        _impact_hist(ax, dt, s, truths, bins=np.linspace(t_lo - pad, t_hi + pad, 100))
        ax.set_xlabel(f"impact time on the observer's clock [{tu}]")
        sec = ax.secondary_xaxis("top", functions=(lambda t: last - t, lambda a: last - a))
        sec.set_xlabel(f"age at the last epoch ({last:g} {tu}) [{tu}]")
    ax.set_ylabel(f"posterior density, stacked by mode [1/{tu}]")
    ax.set_title(f"{s.get('scene') or 'fit'}: when was the impact?", fontsize=10)
    axt.axis("off")
    rows = [["mode", "probability", f"impact time (90 %) [{tu}]", f"age (90 %) [{tu}]",
             "delta (median)"]]
    for k, m in _sampled_modes(s):
        pe = m.get("probability_err")
        prob = f"{m['probability']:.3g}" + (f" +- {pe:.2g}" if pe else "")
        rows.append([str(k + 1), prob,
                     f"{m['impact_time_median']:.4g} [{m['impact_time_q05']:.4g}, "
                     f"{m['impact_time_q95']:.4g}]",
                     f"{m['age_median']:.4g} [{m['age_q05']:.4g}, {m['age_q95']:.4g}]",
                     f"{m.get('delta_median', float('nan')):.3g}"])
    tbl = axt.table(cellText=rows[1:], colLabels=rows[0], loc="center", cellLoc="center")
    tbl.auto_set_font_size(False)
    tbl.set_fontsize(8)
    tbl.scale(1.0, 1.3)
    p = s["parameters"].get("impact_time", {})
    if p.get("prior_dominated"):
        axt.set_title("the impact time is prior-dominated: the data do not date this cloud",
                      fontsize=9, color="C3")
    _margins(fig, left=0.6, right=0.25, bottom=0.1, top=1.0 if not log_age else 0.55,
             hspace=0.35)
    box = axt.get_position()  # the table spans the figure's width
    axt.set_position((0.02, box.y0, 0.96, box.height))
    _fewer_ticks(fig)
    return fig


def corner_names(summary: Mapping[str, Any], dt: Any) -> list[str]:
    """Quantities of the corner plot: the sampled ones, then A alpha^(2/5) and the diameter."""
    post = dt["posterior"]
    names = [n for n in summary.get("sampled_parameters", []) if n in post]
    for extra in ("A_alpha25", "grain_diameter"):
        if extra in post and extra not in names and np.any(np.isfinite(_draws(dt, extra))):
            names.append(extra)
    return names


#: Probability enclosed by the shaded regions of the corner plot's 2-D panels: the 1- and
#: 2-sigma regions of a 2-D Gaussian, ``1 - exp(-r^2 / 2)`` at ``r = 1, 2``.
CORNER_LEVELS: tuple[float, float] = (1.0 - math.exp(-0.5), 1.0 - math.exp(-2.0))


def density_levels(counts: np.ndarray, probabilities: Sequence[float]) -> np.ndarray:
    """Count thresholds of the highest-density regions of a histogram.

    The region ``counts >= level`` of each returned level is the smallest set of bins that
    holds at least the given fraction of the draws (ties at the threshold all included).

    Parameters
    ----------
    counts : ndarray
        Histogram counts (any shape).
    probabilities : sequence of float
        Fractions in (0, 1].

    Returns
    -------
    ndarray
        One threshold per probability, in the order given.
    """
    flat = np.sort(np.asarray(counts, dtype=float).ravel())[::-1]
    cum = np.cumsum(flat)
    if cum.size == 0 or cum[-1] <= 0:
        return np.full(len(probabilities), np.inf)
    idx = np.searchsorted(cum, np.asarray(probabilities, dtype=float) * cum[-1])
    return flat[np.minimum(idx, flat.size - 1)]


def _corner_data(result: Any, names: Sequence[str], truths: Mapping[str, float],
                 max_points: int, seed: int) -> tuple[np.ndarray, list[float | None]]:
    """Draws ``(n, k)`` of the corner plot's quantities (log10 of positive ones) and truths."""
    dt = result.data
    rng = np.random.default_rng(seed)
    n_all = _draws(dt, names[0]).size
    sub = rng.choice(n_all, size=min(max_points, n_all), replace=False)
    cols, tv = [], []
    for n in names:
        x = _draws(dt, n).ravel()[sub]
        t = truths.get(n)
        if n in _LOG:
            with np.errstate(divide="ignore", invalid="ignore"):
                x = np.log10(x)
            t = math.log10(t) if t is not None and t > 0 else None
        cols.append(x)
        tv.append(t if t is not None and np.isfinite(t) else None)
    data = np.column_stack(cols)
    return data[np.all(np.isfinite(data), axis=1)], tv


def _corner_limits(data: np.ndarray, tv: Sequence[float | None]) -> list[tuple[float, float]]:
    """Axis range of each column: its central 99.6 % and the truth, padded by 5 %."""
    lims = []
    for i, t in enumerate(tv):
        lo, hi = np.quantile(data[:, i], [0.002, 0.998]) if data.size else (0.0, 1.0)
        if t is not None:
            lo, hi = min(lo, t), max(hi, t)
        pad = 0.05 * (hi - lo) if hi > lo else 0.5
        lims.append((float(lo - pad), float(hi + pad)))
    return lims


def plot_corner(result: Any, *, truths: Mapping[str, float] | None = None,
                names: Sequence[str] | None = None, max_points: int = 20000, bins: int = 40,
                seed: int = 0) -> Any:
    """Corner plot: 1-D marginals and 2-D highest-density regions at 39 % and 86 %.

    Only the lower triangle is drawn.  Each diagonal panel is the histogram of one quantity
    with dashed lines at its 5, 50 and 95 % quantiles; each panel below it is one image of
    the 2-D histogram of two quantities, shaded by region: the highest-density region
    holding 39 % of the draws (darkest), 86 % (the 1- and 2-sigma regions of a 2-D
    Gaussian, :data:`CORNER_LEVELS`, :func:`density_levels`), and any other bin holding a
    draw (lightest), interpolated bilinearly between bin centres.  Positive quantities are
    on log10 axes; truths (when given) are red lines.  At most ``max_points`` draws (chosen
    with ``seed``) make the figure.  The panel of row ``i`` and column ``j`` (the
    quantities ``names[i]`` against ``names[j]``) has the artist label ``"corner i j"``.
    """
    plt = _pyplot()
    from matplotlib.colors import (  # deferred: matplotlib, 0.5 s
        BoundaryNorm,
        ListedColormap,
        to_rgba,
    )
    from matplotlib.ticker import MaxNLocator  # deferred: matplotlib, 0.5 s, drawn only

    dt = result.data
    s = result.summary()
    truths = dict(truths or {})
    names = list(names) if names is not None else corner_names(s, dt)
    data, tv = _corner_data(result, names, truths, max_points, seed)
    lims = _corner_limits(data, tv)
    k = len(names)
    size = max(1.6, min(2.1, 12.0 / k))
    fig = plt.figure(figsize=(size * k + 0.6, size * k + 0.6))
    gs = fig.add_gridspec(k, k, left=0.09, bottom=0.08, right=0.98, top=0.95, wspace=0.06,
                          hspace=0.06)
    shades = ListedColormap([(0.0, 0.0, 0.0, 0.0), to_rgba("C0", 0.18), to_rgba("C0", 0.45),
                             to_rgba("C0", 0.85)])
    truth = {"color": _TRUTH["color"], "lw": 1.0}
    for i in range(k):
        for j in range(i + 1):
            ax = fig.add_subplot(gs[i, j])
            ax.set_label(f"corner {i} {j}")
            ax.set_xlim(*lims[j])
            if i == k - 1:
                ax.xaxis.set_major_locator(MaxNLocator(4))
            if i == j:
                counts, edges = np.histogram(data[:, i], bins=bins, range=lims[i])
                ax.stairs(counts, edges, fill=True, color="C0", alpha=0.6)
                ax.vlines(np.quantile(data[:, i], [0.05, 0.5, 0.95]) if data.size else [],
                          0.0, 1.0, transform=ax.get_xaxis_transform(), colors="C0",
                          linestyles="--", lw=1.0)
                ax.set_ylim(0.0, 1.1 * max(1, counts.max(initial=0)))
            else:
                counts, xe, ye = np.histogram2d(data[:, j], data[:, i], bins=bins,
                                                range=(lims[j], lims[i]))
                lv = density_levels(counts, CORNER_LEVELS[::-1])  # 86 %, then 39 %
                bounds = np.unique(np.concatenate([[-1.0, 0.5], lv, [np.inf]]))
                if bounds.size != 5:  # degenerate (one bin, or levels tied): plain regions
                    bounds = np.array([-1.0, 0.5, lv[0], max(lv[1], lv[0]) + 1e-9, np.inf])
                ax.imshow(counts.T, origin="lower", extent=(*lims[j], *lims[i]), aspect="auto",
                          cmap=shades, norm=BoundaryNorm(bounds, 4), interpolation="bilinear",
                          interpolation_stage="data", rasterized=True)
                ax.set_ylim(*lims[i])
                if j == 0:
                    ax.yaxis.set_major_locator(MaxNLocator(4))
                if tv[i] is not None:
                    ax.axhline(tv[i], **truth)
            if tv[j] is not None:
                ax.axvline(tv[j], **truth)
            # ticks on the outer edges only: the panels of a column (row) share its range
            if i == k - 1:
                ax.set_xlabel(axis_label(names[j], s, log10=names[j] in _LOG), fontsize=7)
            else:
                ax.set_xticks([])
            if j == 0 and i > 0:
                ax.set_ylabel(axis_label(names[i], s, log10=names[i] in _LOG), fontsize=7)
            else:
                ax.set_yticks([])
            ax.tick_params(labelsize=6)
    title = f"{s.get('scene') or 'fit'}: posterior (shaded: 39 % and 86 % regions; dashed: " \
        "5/50/95 %"
    title += "; red: truth)" if truths else ")"
    fig.suptitle(title, fontsize=10)
    return fig


def _mode_panels(plt: Any, result: Any, *, sharex: Any) -> tuple:
    """A grid of panels: one row per sampled parameter, one column per sampled mode."""
    dt = result.data
    s = result.summary()
    names = [n for n in s.get("sampled_parameters", []) if n in dt["posterior"]]
    groups = _mode_groups(dt)
    fig, axes = plt.subplots(len(names), len(groups), figsize=(4.2 * len(groups) + 2.5,
                                                              1.6 * len(names) + 0.8),
                             squeeze=False, sharex=sharex)
    return dt, s, names, groups, fig, axes


def _decades(x: np.ndarray) -> float:
    """Decades spanned by the positive finite values of ``x`` (0 when there are none)."""
    x = x[np.isfinite(x) & (x > 0)]
    return float(np.log10(x.max() / x.min())) if x.size else 0.0


def _chain_lines(ax: Any, x: np.ndarray, y: np.ndarray) -> None:
    """One line per chain (rows of ``y`` over ``x``, both ``(chains, n)`` or ``x (n,)``) as one
    collection, a colour each."""
    from matplotlib.collections import LineCollection  # deferred: matplotlib, 0.5 s, drawn only
    from matplotlib.colors import to_rgba_array  # deferred: matplotlib, 0.5 s, drawn only

    cycle = to_rgba_array(_pyplot().rcParams["axes.prop_cycle"].by_key()["color"])
    colors = cycle[np.arange(y.shape[0]) % len(cycle)]
    segments = np.stack([np.broadcast_to(x, y.shape), y], axis=-1)
    ax.add_collection(LineCollection(segments, colors=colors, linewidths=0.5, alpha=0.6))
    ax.autoscale_view()


def decimate(y: np.ndarray, max_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Each chain's draws reduced to at most ``max_points`` points that keep its envelope.

    The draws ``y (chains, n)`` are cut into blocks of ``b = ceil(2 n / max_points)``; each
    block keeps its smallest and its largest draw, in draw order, so every excursion of a
    walker stays visible (plain thinning would drop the extremes).

    Returns
    -------
    (ndarray, ndarray)
        Draw indices and values, both ``(chains, m)`` with ``m <= max_points``.
    """
    chains, n = y.shape
    if n <= max_points:
        return np.broadcast_to(np.arange(n), y.shape), y
    b = -(-2 * n // max_points)
    blocks = -(-n // b)
    pad = np.concatenate([y, np.repeat(y[:, -1:], blocks * b - n, axis=1)], axis=1)
    pad = pad.reshape(chains, blocks, b)
    lo, hi = np.argmin(pad, axis=2), np.argmax(pad, axis=2)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    start = np.arange(blocks) * b
    idx = np.stack([start + first, start + second], axis=2).reshape(chains, 2 * blocks)
    idx = np.minimum(idx, n - 1)
    return idx, np.take_along_axis(y, idx, axis=1)


def plot_trace(result: Any, *, max_chains: int = 32, max_points: int | None = None) -> Any:
    """Traces of the sampled parameters, one line per chain, one column per mode.

    Chains longer than ``max_points`` (default :data:`TRACE_POINTS`) are reduced to that
    many points by :func:`decimate`, which keeps each block's smallest and largest draw: a
    trace is read for drifts, excursions and stuck chains, which that envelope shows.
    """
    plt = _pyplot()
    max_points = TRACE_POINTS if max_points is None else int(max_points)
    dt, s, names, groups, fig, axes = _mode_panels(plt, result, sharex="col")
    thinned = False
    for c, (k, grp) in enumerate(groups):
        for r, n in enumerate(names):
            ax = axes[r, c]
            x = np.asarray(grp[n].values, dtype=float)[:max_chains]
            thinned |= x.shape[1] > max_points
            if n in _LOG and _decades(x) > 1.0:  # else linear: log ticks cost mathtext
                ax.set_yscale("log")
            _chain_lines(ax, *decimate(x, max_points))
            ax.set_ylabel(axis_label(n, s), fontsize=7)
            ax.tick_params(labelsize=6)
            if r == 0 and len(groups) > 1:
                ax.set_title(f"mode {k + 1}", fontsize=9)
        axes[-1, c].set_xlabel("draw (after burn-in and thinning) [step]", fontsize=7)
    fig.suptitle(f"{s.get('scene') or 'fit'}: chains\n(one line per walker"
                 + (f"; each block's min and max, {max_points} points per walker)" if thinned
                    else ")"),
                 fontsize=10)
    _margins(fig, left=0.85, right=0.2, bottom=0.5, top=0.7, hspace=0.15, wspace=0.22)
    _fewer_ticks(fig)
    return fig


def rank_counts(x: np.ndarray, bins: int = 20) -> np.ndarray:
    """Rank histogram of draws ``x (chain, draw)``: counts ``(chain, bins)``.

    All draws are ranked together (average ranks for ties); each chain's ranks are binned
    into ``bins`` equal bins of ``[0, n)``.  For mixed chains every row is flat up to
    multinomial noise.
    """
    from scipy.stats import rankdata  # deferred: scipy.stats, 3.4 s, rank plots only

    x = np.asarray(x, dtype=float)
    r = rankdata(x.ravel()).reshape(x.shape) - 1.0
    edges = np.linspace(0.0, x.size, bins + 1)
    return np.stack([np.histogram(row, bins=edges)[0] for row in r])


def plot_rank(result: Any, *, bins: int = 20, max_chains: int = 32) -> Any:
    """Rank plots (Vehtari et al. 2021): per chain, the histogram of its draws' pooled ranks.

    Each chain is a step line of counts per rank bin; the grey band is the central 99 %
    range of a bin count for perfectly mixed chains (binomial).
    """
    from scipy.stats import binom  # deferred: scipy.stats, 3.4 s, rank plots only

    plt = _pyplot()
    dt, s, names, groups, fig, axes = _mode_panels(plt, result, sharex=True)
    for c, (k, grp) in enumerate(groups):
        for r, n in enumerate(names):
            ax = axes[r, c]
            x = np.asarray(grp[n].values, dtype=float)[:max_chains]
            counts = rank_counts(x, bins)
            per = x.shape[1]
            p = 1.0 / bins
            lo, hi = binom.ppf([0.005, 0.995], per, p)
            ax.axhspan(lo, hi, color="0.85", lw=0)
            edges = np.repeat(np.arange(bins + 1), 2)[1:-1]  # the steps of each chain's row
            _chain_lines(ax, edges, np.repeat(counts, 2, axis=1))
            ax.set_ylabel(f"{LABELS.get(n, n)}\n[draws per bin]", fontsize=7)
            ax.set_xlim(0, bins)
            ax.tick_params(labelsize=6)
            if r == 0 and len(groups) > 1:
                ax.set_title(f"mode {k + 1}", fontsize=9)
        axes[-1, c].set_xlabel(f"rank bin (pooled ranks, {bins} bins) [dimensionless]",
                               fontsize=7)
    fig.suptitle(f"{s.get('scene') or 'fit'}: rank plots (flat inside the grey band = mixed)",
                 fontsize=10)
    _margins(fig, left=0.85, right=0.2, bottom=0.5, top=0.45, hspace=0.15, wspace=0.22)
    _fewer_ticks(fig)
    return fig


# --------------------------------------------------------------------------------------
# All at once
# --------------------------------------------------------------------------------------


def write_all(result: Any, out_dir: str | os.PathLike[str], *,
              truths: Mapping[str, float] | None = None, n_curves: int = 300, seed: int = 0,
              timings: dict[str, dict[str, float]] | None = None) -> list[Path]:
    """Write every figure of :data:`FIGURES` that applies to ``result`` into ``out_dir``.

    Parameters
    ----------
    result : Result
        A fit result (fresh or :meth:`Result.load`-ed).
    out_dir : path
        Directory (created if needed); existing figures are replaced.
    truths : mapping, optional
        Injected values in the result's units (``impact_time``, ``delta``, ``tau_c0``,
        ``initial_temperature``, ``A_alpha25``, ``grain_diameter``, ...), drawn as dashed lines.
    n_curves : int
        Posterior draws behind the model bands.
    seed : int
        Seed of the choice of draws (figures are deterministic).
    timings : dict, optional
        Filled with ``{file name: {"wall_s": ..., "cpu_s": ...}}`` of each figure drawn and
        written (``"model curves"``: the posterior's model curves of both fit figures).

    Returns
    -------
    list of Path
        The files written (``temperature_fit.png`` only when ``T0`` was fitted).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    times = {} if timings is None else timings

    def timed(name: str, make: Any) -> Any:
        w, c = time.perf_counter(), time.process_time()
        value = make()
        times[name] = {"wall_s": time.perf_counter() - w, "cpu_s": time.process_time() - c}
        return value

    # a polydisperse fit: its rows are (epoch, class) pairs; the per-class fit figures are
    # not drawn (examples/06_polydisperse.py draws the temperature ratios)
    polydisperse = "polydisperse" in (result.summary().get("model_info") or {})
    # the model once, for both fit figures
    curves = (None, None, None) if polydisperse else timed(
        "model curves", lambda: fit_curves(result, n_curves, seed))
    makers: dict[str, Any] = {
        "a2_fit.png": lambda: plot_fit(result, "a2", truths=truths, curves=curves),
        "temperature_fit.png": lambda: plot_fit(result, "temperature", truths=truths,
                                                curves=curves),
        "impact_time.png": lambda: plot_impact_time(result, truths=truths),
        "corner.png": lambda: plot_corner(result, truths=truths, seed=seed),
        "trace.png": lambda: plot_trace(result),
        "rank.png": lambda: plot_rank(result),
    }
    if curves[2] is None:
        del makers["temperature_fit.png"]
    if polydisperse:
        del makers["a2_fit.png"]
        log.info("a polydisperse fit: no a2_fit.png / temperature_fit.png (docs/mixtures.md)")
    # the objects that exist before the figures (after a fit: the sampler's and arviz's) are
    # kept out of the cyclic garbage collector's passes while drawing: a full pass over them
    # cost ~0.2 s, and the figures' own garbage is new
    freeze = gc.get_freeze_count() == 0  # objects the caller froze stay frozen
    if freeze:
        gc.freeze()
    try:
        written = [timed(name, lambda n=name, m=make: save_figure(m(), out / n))
                   for name, make in makers.items()]
    finally:
        if freeze:
            gc.unfreeze()
    log.info("wrote %d figures to %s", len(written), out)
    return written


__all__ = ["write_all", "save_figure", "column_quantiles", "density_levels", "fit_curves",
           "plot_fit", "plot_impact_time", "plot_corner",
           "plot_trace", "plot_rank", "rank_counts", "decimate", "axis_label", "corner_names",
           "FIGURES", "LABELS"]
