"""Figures of a result (granular_dating.outputs.plots) and the ``plot`` command, on synthetic
results.

The results are built by hand (no fit): posterior draws with known values, data from the
closed-form ``"linear"`` model, so that what the figures show can be compared with an
independent evaluation of the model through :func:`granular_dating.evolve`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from granular_dating import evolve
from granular_dating.cli import main
from granular_dating.outputs import plots
from granular_dating.outputs.results import Result

TRUTH = {"impact_time": -5.0, "delta": 0.08, "tau_c0": 1.5, "initial_temperature": 20.0}
TIMES = np.linspace(0.0, 40.0, 11)


def _tree(posterior: dict[str, np.ndarray], mode: np.ndarray, model: str = "linear") -> object:
    import arviz_base

    ev = evolve((TIMES - TRUTH["impact_time"]) / TRUTH["tau_c0"], TRUTH["delta"], model=model)
    a2_err = np.full(TIMES.size, 5e-4)
    t_err = 0.01 * ev.u * TRUTH["initial_temperature"]
    nc, nd = mode.shape
    rng = np.random.default_rng(3)
    pp_a2 = ev.a2[None, None, :] + a2_err * rng.standard_normal((nc, nd, TIMES.size))
    pp_t = (ev.u * TRUTH["initial_temperature"])[None, None, :] + t_err * rng.standard_normal(
        (nc, nd, TIMES.size))
    dt = arviz_base.from_dict(
        {
            "posterior": posterior,
            "sample_stats": {"lp": np.zeros(mode.shape), "mode": mode},
            "observed_data": {"a2": ev.a2, "temperature": ev.u * TRUTH["initial_temperature"],
                              "time": TIMES},
            "constant_data": {"a2_err": a2_err, "temperature_err": t_err, "time": TIMES},
            "posterior_predictive": {"a2": pp_a2, "temperature": pp_t},
        },
        dims={"a2": ["epoch"], "temperature": ["epoch"], "time": ["epoch"],
              "a2_err": ["epoch"], "temperature_err": ["epoch"]},
    )
    dt.attrs.update({"model": model, "model_options": "{}"})
    return dt


def _summary(modes: list[dict], multimodal: bool = False) -> dict:
    units = {"impact_time": "d", "delta": "", "tau_c0": "d", "initial_temperature": "mm2 / s2",
             "A_alpha25": "s(1/5) / m(1/5)", "age": "d"}
    return {
        "scene": "synthetic", "model": "linear", "time_unit": "d",
        "temperature_unit": "mm2 / s2", "last_epoch": float(TIMES[-1]),
        "sampled_parameters": ["impact_time", "delta", "tau_c0", "initial_temperature"],
        "parameters": {k: {"unit": v, "prior_dominated": False} for k, v in units.items()},
        "modes": modes, "multimodal": multimodal,
        "convergence": {"converged": True, "warnings": []},
    }


def _mode_entry(ti: np.ndarray, p: float) -> dict:
    q05, med, q95 = np.quantile(ti, [0.05, 0.5, 0.95])
    age = TIMES[-1] - ti
    return {"probability": p, "probability_err": 0.0, "impact_time_median": med,
            "impact_time_q05": q05, "impact_time_q95": q95, "age_median": np.median(age),
            "age_q05": np.quantile(age, 0.05), "age_q95": np.quantile(age, 0.95),
            "delta_median": TRUTH["delta"]}


def unimodal_result(spread: float = 0.02, chains: int = 4, draws: int = 300) -> Result:
    """Posterior = truth times log-normal noise of relative width ``spread``."""
    rng = np.random.default_rng(0)
    post = {}
    for k, v in TRUTH.items():
        z = rng.standard_normal((chains, draws))
        post[k] = v + spread * z if k == "impact_time" else v * np.exp(spread * z)
    post["age"] = TIMES[-1] - post["impact_time"]
    post["A_alpha25"] = post["delta"] / (post["initial_temperature"] * 1e-6) ** 0.1
    mode = np.zeros((chains, draws), dtype=int)
    return Result(_tree(post, mode), _summary([_mode_entry(post["impact_time"].ravel(), 1.0)]))


def bimodal_result() -> Result:
    """Impact time in two modes (-5 d with p = 0.7 and -600 d with p = 0.3)."""
    rng = np.random.default_rng(1)
    chains, draws = 4, 500
    mode = (rng.random((chains, draws)) < 0.3).astype(int)
    ti = np.where(mode == 1, -600.0, -5.0) + rng.standard_normal(mode.shape)
    post = {k: v * np.exp(0.01 * rng.standard_normal(mode.shape)) for k, v in TRUTH.items()
            if k != "impact_time"}
    post["impact_time"] = ti
    post["age"] = TIMES[-1] - ti
    entries = [_mode_entry(ti[mode == 0], 0.7), _mode_entry(ti[mode == 1], 0.3)]
    return Result(_tree(post, mode), _summary(entries, multimodal=True))


def _labelled_axes(fig) -> list:
    return [ax for ax in fig.axes if ax.axison and (ax.get_xlabel() or ax.get_ylabel())]


def test_write_all_writes_every_figure_as_png(tmp_path):
    res = unimodal_result()
    written = plots.write_all(res, tmp_path, truths=TRUTH, n_curves=50)
    assert [p.name for p in written] == list(plots.FIGURES)
    for p in written:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", p
        assert p.stat().st_size > 10_000, p


@pytest.mark.parametrize("maker", ["fit_a2", "fit_T", "impact", "corner", "trace", "rank"])
def test_every_labelled_axis_has_a_unit(maker):
    res = unimodal_result()
    fig = {
        "fit_a2": lambda: plots.plot_fit(res, "a2", n_curves=30),
        "fit_T": lambda: plots.plot_fit(res, "temperature", n_curves=30),
        "impact": lambda: plots.plot_impact_time(res),
        "corner": lambda: plots.plot_corner(res, truths=TRUTH),
        "trace": lambda: plots.plot_trace(res),
        "rank": lambda: plots.plot_rank(res),
    }[maker]()
    axes = _labelled_axes(fig)
    assert axes
    for ax in axes:
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            if label:
                assert "[" in label and label.rstrip().endswith("]"), (maker, label)
    # every axis of the figure that shows tick labels on its x axis is labelled (corner:
    # only the bottom row shows them)
    for ax in fig.axes:
        if ax.axison and any(t.get_text() for t in ax.get_xticklabels()):
            assert ax.get_xlabel(), (maker, ax)


def test_backward_trace_is_the_model_and_reaches_zero_at_the_impact():
    """With a (nearly) sharp posterior the plotted median curve is evolve() at the truth."""
    res = unimodal_result(spread=1e-9)
    grid = np.linspace(-8.0, 40.0, 97)
    a2, temp, ti = plots._model_curves(res.data, res.summary(), grid, 20,
                                       np.random.default_rng(0))
    after = grid > TRUTH["impact_time"]
    expect = evolve((grid[after] - TRUTH["impact_time"]) / TRUTH["tau_c0"], TRUTH["delta"],
                    model="linear")
    np.testing.assert_allclose(np.median(a2[:, after], axis=0), expect.a2, rtol=1e-6,
                               atol=1e-12)
    np.testing.assert_allclose(np.median(temp[:, after], axis=0),
                               expect.u * TRUTH["initial_temperature"], rtol=1e-6)
    assert np.all(np.isnan(a2[:, grid < TRUTH["impact_time"] - 1e-6]))
    # the trace ends at a2 = 0, T = T0 at the impact (the Maxwellian initial state)
    near = np.argmin(np.abs(grid - TRUTH["impact_time"]) + np.where(after, 0, 1e9))
    assert abs(np.median(a2[:, near])) < abs(expect.a2[-1])
    assert abs(np.median(a2[:, near])) < 0.1 * TRUTH["delta"]


def test_rank_counts_flat_for_mixed_chains_and_not_for_stuck_ones():
    rng = np.random.default_rng(5)
    x = rng.standard_normal((4, 2000))
    c = plots.rank_counts(x, bins=10)
    assert c.shape == (4, 10) and np.all(c.sum(axis=1) == 2000)
    expected = 200.0
    chi2 = np.sum((c - expected) ** 2 / expected)  # 36 degrees of freedom
    assert chi2 < 80, chi2
    x[0] += 1.0  # one chain off to the side: its ranks pile up at the top
    c = plots.rank_counts(x, bins=10)
    assert c[0, -1] > 3 * c[0, 0]
    assert np.sum((c - expected) ** 2 / expected) > 500


def test_impact_time_figure_marks_every_mode_with_its_probability():
    res = bimodal_result()
    fig = plots.plot_impact_time(res)
    texts = [t.get_text() for ax in fig.axes for t in
             (ax.get_legend().get_texts() if ax.get_legend() else [])]
    assert any("mode 1: p = 0.7" in t for t in texts), texts
    assert any("mode 2: p = 0.3" in t for t in texts), texts
    # the modes' ages (45 d and 640 d: a factor > 5 apart) are shown on a log axis
    assert fig.axes[0].get_xscale() == "log"
    cells = [c.get_text().get_text() for ax in fig.axes for tbl in ax.tables
             for c in tbl.get_celld().values()]
    assert any(c.startswith("-600") or c.startswith("-599") or c.startswith("-601")
               for c in cells), cells


def test_plot_command_regenerates_figures_from_a_saved_result(tmp_path, capsys):
    res = unimodal_result()
    res.save(tmp_path / "r", figures=False)
    (tmp_path / "r" / "truth.json").write_text(json.dumps(TRUTH))
    assert main(["plot", str(tmp_path / "r"), "--curves", "20"]) == 0
    out = capsys.readouterr().out
    assert "wrote 6 figures" in out
    for name in plots.FIGURES:
        assert (tmp_path / "r" / name).is_file()


def test_plot_command_errors_are_one_line(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "nowhere")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "not a directory" in err
    Path(tmp_path / "empty").mkdir()
    assert main(["plot", str(tmp_path / "empty")]) == 1
    err = capsys.readouterr().err.strip()
    assert "missing posterior.nc" in err


def _collections(ax) -> list:
    from matplotlib.collections import LineCollection

    return [c for c in ax.collections if isinstance(c, LineCollection)]


def test_trace_panels_show_every_chain_over_the_posterior_range():
    """One line per chain; the lines span every draw and each chain's whole range."""
    res = unimodal_result(spread=0.05, chains=6, draws=1000)
    fig = plots.plot_trace(res, max_points=200)
    names = res.summary()["sampled_parameters"]
    assert len(fig.axes) == len(names)
    for ax, name in zip(fig.axes, names, strict=True):
        x = res.data["posterior"][name].values
        (lines,) = _collections(ax)
        segs = lines.get_segments()
        assert len(segs) == x.shape[0]
        for seg, chain in zip(segs, x, strict=True):
            assert len(seg) <= 200
            assert seg[0, 0] < 10 and seg[-1, 0] > x.shape[1] - 10  # every draw's span
            assert seg[:, 1].min() == chain.min() and seg[:, 1].max() == chain.max()
            np.testing.assert_array_equal(seg[:, 1], chain[seg[:, 0].astype(int)])
        lo, hi = ax.get_ylim()
        assert lo <= x.min() and hi >= x.max(), name


def test_decimate_keeps_a_single_excursion():
    y = np.zeros((2, 10_000))
    y[1, 4321] = 7.0  # one walker jumps once
    idx, v = plots.decimate(y, 100)
    assert v.shape[1] <= 100 and v[1].max() == 7.0 and 4321 in idx[1]
    assert np.all(np.diff(idx, axis=1) >= 0)  # in draw order


def test_trace_and_rank_have_one_column_per_mode():
    import xarray as xr

    res = bimodal_result()
    rng = np.random.default_rng(2)
    for k, (centre, draws) in enumerate(((-5.0, 300), (-600.0, 200))):  # own chain lengths
        post = {n: v * np.exp(0.01 * rng.standard_normal((3, draws))) for n, v in TRUTH.items()}
        post["impact_time"] = centre + rng.standard_normal((3, draws))
        res.data[f"mode_{k}"] = xr.DataTree(xr.Dataset(
            {n: (("chain", "draw"), v) for n, v in post.items()}))
    names = res.summary()["sampled_parameters"]
    for fig in (plots.plot_trace(res), plots.plot_rank(res)):
        assert len(fig.axes) == 2 * len(names)
    fig = plots.plot_trace(res)
    for col, centre in enumerate((-5.0, -600.0)):  # row 0 is the impact time
        lo, hi = fig.axes[col].get_ylim()
        assert lo < centre < hi and hi - lo < 20


def test_rank_lines_are_the_rank_counts_of_each_chain():
    res = unimodal_result(chains=4, draws=400)
    fig = plots.plot_rank(res, bins=10)
    x = res.data["posterior"]["impact_time"].values
    (lines,) = _collections(fig.axes[0])
    counts = plots.rank_counts(x, 10)
    for seg, row in zip(lines.get_segments(), counts, strict=True):
        np.testing.assert_array_equal(seg[::2, 1], row)  # the step's level in each bin
        assert seg[0, 0] == 0 and seg[-1, 0] == 10


def _corner_panels(fig) -> dict:
    """The corner plot's panels by (row, column)."""
    out = {}
    for ax in fig.axes:
        tag, i, j = ax.get_label().split()
        assert tag == "corner"
        out[int(i), int(j)] = ax
    return out


def test_corner_marginals_cover_the_posterior_and_the_truth():
    res = unimodal_result(spread=0.05)
    names = plots.corner_names(res.summary(), res.data)
    truths = dict(TRUTH, impact_time=-4.5)  # a truth off the posterior's centre
    fig = plots.plot_corner(res, truths=truths)
    k = len(names)
    panels = _corner_panels(fig)
    assert sorted(panels) == [(i, j) for i in range(k) for j in range(i + 1)]  # lower triangle
    for i, name in enumerate(names):
        ax = panels[i, i]
        x = res.data["posterior"][name].values.ravel()
        t = truths.get(name)
        if name in plots._LOG:
            x = np.log10(x)
            t = None if t is None else np.log10(t)
        lo, hi = ax.get_xlim()
        q = np.quantile(x, [0.01, 0.99])
        assert lo <= q[0] and hi >= q[1], name
        assert hi - lo < 3 * np.ptp(x), name  # not squashed by a wide range
        if t is not None:
            assert lo <= t <= hi, name
        # the dashed lines are the 5, 50 and 95 % quantiles of the draws
        (dashed,) = [c for c in _collections(ax) if c.get_linestyle()[0][1] is not None]
        np.testing.assert_allclose(sorted(seg[0, 0] for seg in dashed.get_segments()),
                                   np.quantile(x, [0.05, 0.5, 0.95]), rtol=0, atol=1e-12)
        # the histogram holds every draw inside the range
        (stairs,) = [p for p in ax.patches if hasattr(p, "get_data")]
        assert stairs.get_data().values.sum() == np.sum((x >= lo) & (x <= hi)), name
    for j, name in enumerate(names):  # the bottom row is labelled with the unit
        assert plots.axis_label(name, res.summary(), log10=name in plots._LOG) == \
            panels[k - 1, j].get_xlabel()
    for (i, j), ax in panels.items():  # every panel of a column (row) has that column's range
        assert ax.get_xlim() == panels[j, j].get_xlim()
        if i != j:
            assert ax.get_ylim() == panels[i, i].get_xlim()


def test_density_levels_enclose_the_asked_fraction():
    rng = np.random.default_rng(4)
    counts = rng.poisson(50.0 * np.exp(-np.linspace(-3, 3, 41) ** 2 / 2))[:, None] * \
        np.ones((1, 7), dtype=int)
    for p in (0.1, 0.393, 0.865, 0.99):
        (lv,) = plots.density_levels(counts, [p])
        inside = counts[counts >= lv].sum() / counts.sum()
        assert inside >= p  # enough draws ...
        assert counts[counts > lv].sum() / counts.sum() < p  # ... and no more bins than needed
    assert np.all(np.isinf(plots.density_levels(np.zeros((3, 3)), [0.5])))


def test_corner_regions_of_a_gaussian_have_the_gaussian_areas():
    """The shaded 39 % and 86 % regions of independent Gaussian draws are the ellipses of
    Mahalanobis radius 1 and 2: areas pi sx sy and 4 pi sx sy (1 - exp(-r^2/2) = 0.39, 0.86)."""
    spread = 0.02
    res = unimodal_result(spread=spread, chains=8, draws=5000)
    names = ["impact_time", "delta"]  # independent: sx = spread d, sy = spread / ln 10
    fig = plots.plot_corner(res, names=names, max_points=40_000, bins=40)
    ax = _corner_panels(fig)[1, 0]
    (img,) = ax.get_images()
    counts = np.asarray(img.get_array())
    x0, x1, y0, y1 = img.get_extent()
    cell = (x1 - x0) / counts.shape[1] * (y1 - y0) / counts.shape[0]
    bounds = img.norm.boundaries  # [-1, 0.5, level 86 %, level 39 %, inf]
    sx, sy = spread, spread / np.log(10)
    for level, r in ((bounds[3], 1.0), (bounds[2], 2.0)):
        area = np.sum(counts >= level) * cell
        assert abs(area / (np.pi * r * r * sx * sy) - 1) < 0.12, (r, area)
    # the shades are ordered: darker inside
    assert np.all(np.diff(img.cmap(np.arange(4))[:, 3]) > 0)


def test_column_quantiles_equal_numpys_nanquantile():
    rng = np.random.default_rng(7)
    y = rng.standard_normal((301, 60))
    y[rng.random(y.shape) < 0.3] = np.nan
    y[:, 3] = np.nan  # an empty column
    y[:-1, 4] = np.nan  # a column of one value
    q = [0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0]
    with pytest.warns(RuntimeWarning):
        expect = np.nanquantile(y, q, axis=0)
    got = plots.column_quantiles(y, q)
    assert np.array_equal(np.isnan(got), np.isnan(expect))
    np.testing.assert_allclose(got, expect, rtol=0, atol=1e-14)


def test_fit_figure_reuses_the_given_curves():
    """write_all evaluates the model once: plot_fit draws the curves it is given."""
    res = unimodal_result()
    grid, a2, temp = plots.fit_curves(res, n_curves=25)
    fake = (grid, np.full_like(a2, 0.123), temp)
    fig = plots.plot_fit(res, "a2", curves=fake)
    # the single draws: the one line collection of 25 curves (the error bars are another)
    (single,) = [c for c in _collections(fig.axes[0]) if len(c.get_segments()) == 25]
    assert np.allclose(np.concatenate(single.get_segments())[:, 1], 0.123)


def test_write_all_leaves_the_garbage_collector_as_it_found_it(tmp_path, monkeypatch):
    import gc

    res = unimodal_result()
    before = gc.get_freeze_count()
    plots.write_all(res, tmp_path, n_curves=20)
    assert gc.isenabled() and gc.get_freeze_count() == before
    # and when drawing fails, too

    def broken(result):
        raise RuntimeError("drawing failed")

    monkeypatch.setattr(plots, "plot_trace", broken)
    with pytest.raises(RuntimeError, match="drawing failed"):
        plots.write_all(res, tmp_path, n_curves=20)
    assert gc.isenabled() and gc.get_freeze_count() == before
    # objects the caller froze stay frozen
    gc.freeze()
    try:
        frozen = gc.get_freeze_count()
        with pytest.raises(RuntimeError, match="drawing failed"):
            plots.write_all(res, tmp_path, n_curves=20)
        assert gc.get_freeze_count() > frozen // 2  # not unfrozen (some may be freed)
    finally:
        gc.unfreeze()


@pytest.mark.parametrize("maker", ["fit_a2", "impact", "trace", "rank"])
def test_linear_axes_carry_few_ticks(maker):
    """At most TICK_BINS + 1 major ticks inside the view of every linear axis (each tick is
    drawn as objects of its own)."""
    res = unimodal_result()
    fig = {"fit_a2": lambda: plots.plot_fit(res, "a2", n_curves=20),
           "impact": lambda: plots.plot_impact_time(res),
           "trace": lambda: plots.plot_trace(res), "rank": lambda: plots.plot_rank(res)}[maker]()
    fig.canvas.draw()
    for ax in fig.axes:
        for axis, (lo, hi) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            if axis.get_scale() != "linear":
                continue
            locs = axis.get_majorticklocs()
            inside = locs[(locs >= min(lo, hi)) & (locs <= max(lo, hi))]
            assert inside.size <= plots.TICK_BINS + 1, (maker, inside)
