"""Validation of the forward models against direct simulation of the Boltzmann equation.

Three stages (each reads what the previous one wrote, so regeneration is cheap):

``run``
    DSMC (:func:`granular_dating.simulation.simulate`, exact contact law) for every delta of the
    grid and for constant eps = 0.9, 0.8; ``n_particles x n_runs`` >= 1e6 particle
    equivalents per point.  Writes ``granular_dating/data/boltzmann_dsmc.npz`` after each
    case (partial results are usable).  ~10-20 min on one free core.
``fit``
    Fits the correction of the ``"boltzmann"`` model (closure x (1 + kappa(delta'))) to the
    DSMC data and writes ``granular_dating/data/boltzmann_correction.json``.
``render``
    Compares every model with the DSMC data, writes ``docs/validation.md``, the figures
    ``docs/figures/validation_*.png`` and ``granular_dating/data/validity.json``.

Usage: ``.venv/bin/python scripts/validation.py [run|fit|render|all] [--force]
[--quick DIR]`` (``run`` only simulates the cases missing from the data file; ``--force``
redoes all; ``--quick DIR`` is a 1-minute smoke test writing everything into DIR).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import time
from pathlib import Path

import numpy as np

from granular_dating.kinetics.validity import (
    A2_FLOOR,
    U_FLOOR,
    Z2_MEAN_MAX,
    Z_MAX,
    compare_to_simulation,
)

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "granular_dating" / "data"
DSMC_FILE = DATA / "boltzmann_dsmc.npz"
CORRECTION_FILE = DATA / "boltzmann_correction.json"
VALIDITY_FILE = DATA / "validity.json"
DOC = ROOT / "docs" / "validation.md"
FIG = ROOT / "docs" / "figures"

#: delta of the simulations (the validation table's set plus 0.02 and 0.25 for the fit).
DELTAS = (0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3)
#: delta of the validation table of docs/validation.md.
DELTAS_DOC = (0.01, 0.05, 0.1, 0.15, 0.2, 0.3)
EPSILONS = (0.9, 0.8)
TIMES = np.concatenate([[0.0], np.logspace(-2, 4, 61)])
N_PARTICLES = 50_000
N_RUNS = 20

log = logging.getLogger("validation")


# --------------------------------------------------------------------------- run
def _load_runs() -> dict:
    if not DSMC_FILE.exists():
        return {}
    with np.load(DSMC_FILE) as z:
        return {k: z[k] for k in z.files}


def _save_runs(store: dict) -> None:
    DATA.mkdir(parents=True, exist_ok=True)
    tmp = DSMC_FILE.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **store)
    tmp.replace(DSMC_FILE)


def key_of(delta: float | None = None, epsilon: float | None = None) -> str:
    """Name of a case in the data file: ``d0.1`` or ``e0.8``."""
    return f"d{delta:g}" if delta is not None else f"e{epsilon:g}"


def run(n_particles: int = N_PARTICLES, n_runs: int = N_RUNS, times=TIMES) -> None:
    """Run the DSMC cases missing from the data file (resumable)."""
    from granular_dating.simulation import monodisperse as dsmc

    store = _load_runs()
    store["t"] = np.asarray(times)
    cases = [(None, e) for e in EPSILONS] + [(d, None) for d in DELTAS]
    for k, (delta, eps) in enumerate(cases):
        key = key_of(delta, eps)
        if key + "_a2" in store and store[key + "_a2"].shape[0] >= n_runs:
            continue
        t0 = time.time()
        r = dsmc.simulate(
            n_particles, times, delta=delta, epsilon=eps, restitution="exact",
            seed=1000 + k, n_runs=n_runs, progress=True,
        )
        store[key + "_u"] = r.runs_u
        store[key + "_a2"] = r.runs_a2
        store[key + "_a3"] = r.runs_a3
        store[key + "_coll"] = r.runs_collisions
        store[key + "_n"] = np.array(n_particles)
        _save_runs(store)
        log.info("%s: %.0f s, %.3g collisions per particle", key, time.time() - t0,
                 r.collisions_per_particle[-1])


# --------------------------------------------------------------------------- fit
def case(store: dict, key: str) -> dict:
    """Mean and standard error over runs of ``u``, ``a2``, ``a3`` for one case."""
    out = {}
    for q in ("u", "a2", "a3"):
        runs = store[f"{key}_{q}"]
        out[q] = runs.mean(axis=0)
        out[q + "_err"] = runs.std(axis=0, ddof=1) / math.sqrt(runs.shape[0])
        out[q + "_runs"] = runs
    out["n_equiv"] = int(store[f"{key}_n"]) * store[f"{key}_a2"].shape[0]
    return out


def _base_solution(t: np.ndarray, delta: float, base: str):
    from granular_dating import evolve

    ev = evolve(t, delta, model=base, accelerate=False)
    return ev.u, ev.a2


T_R_GRID = (0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)


def _fit_kappa(blocks, t_r_grid=T_R_GRID):
    """Weighted least squares of a2_dsmc - a2_c = a2_c ramp (k0 + k1 delta'); best t_r."""
    best = None
    for t_r in t_r_grid:
        rows, rhs, w = [], [], []
        for b in blocks:
            ramp = -np.expm1(-b["t"] / t_r)
            base = b["a2_c"] * ramp
            rows.append(np.stack([base, base * b["dp"]], axis=1))
            rhs.append(b["a2"] - b["a2_c"])
            w.append(1.0 / b["a2_err"])
        a = np.concatenate(rows) * np.concatenate(w)[:, None]
        y = np.concatenate(rhs) * np.concatenate(w)
        coef, *_ = np.linalg.lstsq(a, y, rcond=None)
        chi2 = float(np.sum((a @ coef - y) ** 2))
        if best is None or chi2 < best[0]:
            best = (chi2, t_r, coef, y.size)
    chi2, t_r, coef, n = best
    return float(coef[0]), float(coef[1]), float(t_r), chi2 / (n - 3)


def _blocks(store: dict, base: str, rng=None) -> list[dict]:
    t = store["t"]
    sel = t > 0
    out = []
    for d in DELTAS:
        key = key_of(d)
        if key + "_a2" not in store:
            continue
        runs = store[key + "_a2"]
        if rng is not None:
            runs = runs[rng.integers(0, runs.shape[0], runs.shape[0])]
        u_c, a2_c = _base_cached(base, d, store["t"])
        out.append({
            "delta": d, "t": t[sel], "a2": runs.mean(0)[sel],
            "a2_err": np.hypot(runs.std(0, ddof=1)[sel] / math.sqrt(runs.shape[0]), A2_FLOOR),
            "a2_c": a2_c[sel], "dp": d * (2 * u_c[sel]) ** 0.1,
        })
    return out


_BASE_CACHE: dict = {}


def _base_cached(base: str, d: float, t: np.ndarray):
    if (base, d) not in _BASE_CACHE:
        _BASE_CACHE[(base, d)] = _base_solution(t, d, base)
    return _BASE_CACHE[(base, d)]


BASES = ("closure", "closure3")


def fit(n_boot: int = 200) -> dict:
    """Fit the correction on every base; keep the base with the smallest chi2."""
    store = _load_runs()
    fits = {b: _fit_base(store, b, n_boot) for b in BASES}
    best = min(fits.values(), key=lambda f: f["chi2_per_dof"])
    best["alternatives"] = {
        b: {k: f[k] for k in ("k0", "k1", "t_r", "chi2_per_dof", "error_bound")}
        for b, f in fits.items()
    }
    CORRECTION_FILE.write_text(json.dumps(best, indent=2) + "\n")
    from granular_dating.kinetics import boltzmann

    boltzmann.correction.cache_clear()
    for b, f in fits.items():
        log.info("fit on %s: k0=%.4f k1=%.4f t_r=%.2f chi2/dof=%.2f bound a2 %.3g|a2|+%.2g "
                 "u %.2g", b, f["k0"], f["k1"], f["t_r"], f["chi2_per_dof"],
                 *f["error_bound"].values())
    log.info("chosen base: %s", best["base"])
    return best


def _fit_base(store: dict, base: str, n_boot: int) -> dict:
    """Fit the boltzmann correction on ``base`` and its error bound."""
    blocks = _blocks(store, base)
    k0, k1, t_r, chi2 = _fit_kappa(blocks)
    rng = np.random.default_rng(0)
    boot = np.array([_fit_kappa(_blocks(store, base, rng))[:3] for _ in range(n_boot)])
    dps = np.concatenate([b["dp"] for b in blocks])
    dp_lo, dp_hi = float(dps.min()), float(dps.max())
    kap = lambda c, dp: c[0] + c[1] * dp  # noqa: E731
    grid = np.linspace(0.0, dp_hi, 50)
    k_sd = np.array([kap(c, grid) for c in boot]).std(axis=0)
    # systematic error left after the correction: excess of the residual scatter over the
    # DSMC error, per delta; and the largest u error of the closure (the u of the model)
    excess, u_dev = [], []
    for b in blocks:
        ramp = -np.expm1(-b["t"] / t_r)
        a2_b = b["a2_c"] * (1 + kap((k0, k1), b["dp"]) * ramp)
        r2 = (b["a2"] - a2_b) ** 2 - b["a2_err"] ** 2
        excess.append(math.sqrt(max(float(r2.mean()), 0.0)))
    for d in DELTAS:
        key = key_of(d)
        if key + "_u" not in store:
            continue
        c = case(store, key)
        u_c, _ = _base_cached(base, d, store["t"])
        dev = u_c[1:] / c["u"][1:] - 1
        u_dev.append(float(np.sqrt(np.mean(dev**2))))  # rms, noise included (conservative)
    a2_rel = 2.0 * float(k_sd.max())
    a2_abs = float(max(excess))
    u_rel = float(max(max(u_dev), U_FLOOR))
    out = {
        "base": base,
        "restitution": "exact",
        "k0": k0,
        "k1": k1,
        "t_r": t_r,
        "delta_prime_range": [dp_lo, dp_hi],
        "bootstrap_sd": {"k0": float(boot[:, 0].std()), "k1": float(boot[:, 1].std()),
                         "kappa_max": float(k_sd.max())},
        "chi2_per_dof": chi2,
        "error_bound": {"a2_rel": a2_rel, "a2_abs": a2_abs, "u_rel": u_rel},
        "note": (f"a2 = a2_{base} (1 + (k0 + k1 delta') (1 - exp(-t/t_r))), fitted to DSMC "
                 f"(exact contact law, deltas {list(DELTAS)}, {store['t'][-1]:g} tau_c(0)); "
                 "bound |da2| <= a2_rel |a2| + a2_abs, |du/u| <= u_rel"),
        "source": "scripts/validation.py fit, data granular_dating/data/boltzmann_dsmc.npz",
    }
    return out

# --------------------------------------------------------------------------- render
MODELS_VISCO = ("sonine2", "linear", "closure", "closure3", "boltzmann")
#: The "within the simulation's error" criterion and its floors: one definition, in
#: granular_dating.kinetics.validity (docs/validation.md).


def _model(model: str, t: np.ndarray, delta: float | None, epsilon: float | None = None):
    from granular_dating import evolve

    try:
        if model == "haff":
            ev = evolve(t, None, model="haff", epsilon=epsilon)
        else:
            ev = evolve(t, delta, model=model, accelerate=False)
    except (ImportError, AttributeError, ModuleNotFoundError) as exc:
        log.warning("model %s unavailable (%s)", model, exc)
        return None
    return ev.u, ev.a2


def compare(u_m, a2_m, c: dict, sel) -> dict:
    """Errors of a model against one DSMC case at the times ``sel``."""
    return compare_to_simulation(u_m, a2_m, c, sel)


def _slope_exact(delta: float) -> float:
    """Exact da2/dt(0) by quadrature (tests/test_dsmc.py::slope_quadrature)."""
    from scipy.integrate import quad

    from granular_dating.physics import restitution

    f = restitution.get("exact")
    c = math.sqrt(math.pi) / 4

    def pdf(s):
        return math.exp(-s * s / 4) / math.sqrt(4 * math.pi)

    def dd(s):
        return (1 - f(delta * s**0.2) ** 2) * s * s

    d2 = -c * quad(lambda s: s * dd(s) * pdf(s), 0, np.inf)[0]
    d4 = 2 * c * quad(lambda s: s * (-dd(s) * (3.5 + s * s / 4) + dd(s) ** 2 / 8) * pdf(s),
                      0, np.inf)[0]
    return (d4 - 10 * d2) / 15


def render() -> dict:
    """Compare the models with the DSMC data; write the page, figures and validity.json."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    store = _load_runs()
    t = store["t"]
    sel = t > 0
    results: dict = {}
    curves: dict = {}
    for d in DELTAS_DOC:
        key = key_of(d)
        if key + "_a2" not in store:
            continue
        c = case(store, key)
        curves[d] = {"dsmc": c}
        for m in MODELS_VISCO:
            out = _model(m, t, d)
            if out is None:
                continue
            curves[d][m] = out
            results.setdefault(m, {"by_delta": {}})["by_delta"][f"{d:g}"] = compare(*out, c, sel)
    haff_curves = {}
    for e in EPSILONS:
        key = key_of(epsilon=e)
        if key + "_a2" not in store:
            continue
        c = case(store, key)
        out = _model("haff", t, None, e)
        haff_curves[e] = (c, out)
        results.setdefault("haff", {"by_delta": {}, "by_epsilon": {}})["by_epsilon"][
            f"{e:g}"] = compare(*out, c, sel)
    for r in results.values():
        bd = r["by_delta"]
        r["delta_max_within_error"] = 0.0
        for d in sorted(bd, key=float):
            if not bd[d]["within_error"]:
                break
            r["delta_max_within_error"] = float(d)
        entries = list(bd.values()) + list(r.get("by_epsilon", {}).values())
        r["max_abs_a2_error"] = max(e["max_abs_a2_error"] for e in entries)
        r["max_rel_u_error"] = max(e["max_rel_u_error"] for e in entries)
        r["note"] = (f"measured against DSMC (exact contact law) for t <= {t[-1]:g} tau_c(0); "
                     f"within error up to delta = {r['delta_max_within_error']:g}")
    results["haff"]["note"] = "constant eps only (by_epsilon); no viscoelastic delta"
    if CORRECTION_FILE.exists() and "boltzmann" in results:
        results["boltzmann"]["stated_error_bound"] = json.loads(
            CORRECTION_FILE.read_text())["error_bound"]
    VALIDITY_FILE.write_text(json.dumps(results, indent=2) + "\n")
    FIG.mkdir(parents=True, exist_ok=True)
    _figures(plt, t, curves, haff_curves)
    _page(store, results, curves)
    return results


STYLE = {"sonine2": ("C3", "--"), "linear": ("C1", ":"), "closure": ("C2", "-."),
         "closure3": ("C4", (0, (5, 1))), "boltzmann": ("k", "-"), "haff": ("C0", "-")}


def _figures(plt, t, curves, haff_curves) -> None:
    sel = t > 0

    def a2_panel(ax, d, cv):
        c = cv["dsmc"]
        ax.errorbar(t[sel], c["a2"][sel], yerr=c["a2_err"][sel], fmt=".", color="0.4",
                    ms=3, lw=0.8, label="DSMC")
        for m in MODELS_VISCO:
            if m in cv:
                col, ls = STYLE[m]
                ax.plot(t[sel], cv[m][1][sel], color=col, ls=ls, lw=1.3, label=m)
        ax.axhline(0, color="0.8", lw=0.5)

    def u_panel(ax, d, cv):
        c = cv["dsmc"]
        rel = c["u_err"][sel] / c["u"][sel]
        ax.fill_between(t[sel], -2 * rel, 2 * rel, color="0.85", label="DSMC 2 sigma")
        for m in MODELS_VISCO:
            if m in cv:
                col, ls = STYLE[m]
                ax.plot(t[sel], cv[m][0][sel] / c["u"][sel] - 1, color=col, ls=ls, lw=1.3,
                        label=m)
        ax.set_ylim(-0.03, 0.06)

    _delta_grid(plt, curves, a2_panel, "a2", "validation_a2.png")
    _delta_grid(plt, curves, u_panel, "u_model / u_DSMC - 1", "validation_u.png")

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for e, (c, out) in sorted(haff_curves.items()):
        col = "C0" if e == 0.9 else "C3"
        axes[0].errorbar(t[sel], c["a2"][sel], yerr=c["a2_err"][sel], fmt=".", color=col,
                         ms=3, lw=0.8, label=f"DSMC eps={e:g}")
        axes[0].plot(t[sel], out[1][sel], color=col, lw=1.2, label=f"haff eps={e:g} (vNE)")
        rel = c["u_err"][sel] / c["u"][sel]
        axes[1].fill_between(t[sel], -2 * rel, 2 * rel, color=col, alpha=0.2)
        axes[1].plot(t[sel], out[0][sel] / c["u"][sel] - 1, color=col, label=f"eps={e:g}")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel("t / tau_c(0)")
    axes[0].set_ylabel("a2")
    axes[1].set_ylabel("u_haff / u_DSMC - 1")
    axes[0].legend(fontsize=8)
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(FIG / "validation_haff.png", dpi=110)
    plt.close(fig)

    try:
        from granular_dating.kinetics.closure3 import solve_full
    except ImportError:  # pragma: no cover
        return

    def a3_panel(ax, d, cv):
        c = cv["dsmc"]
        ax.errorbar(t[sel], c["a3"][sel], yerr=c["a3_err"][sel], fmt=".", color="0.4",
                    ms=3, lw=0.8, label="DSMC")
        a3 = solve_full(t, d)[2]
        ax.plot(t[sel], a3[sel], color=STYLE["closure3"][0], lw=1.3, label="closure3")
        ax.axhline(0, color="0.8", lw=0.5)

    _delta_grid(plt, curves, a3_panel, "a3", "validation_a3.png")


def _delta_grid(plt, curves, panel, ylabel: str, name: str) -> None:
    """A 2 x 3 grid of log-t panels, one per delta of ``curves``, drawn by ``panel(ax, d,
    curves[d])``; labelled, with the first panel's legend, saved as ``FIG / name``."""
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5), sharex=True)
    for ax, (d, cv) in zip(axes.flat, sorted(curves.items()), strict=False):
        panel(ax, d, cv)
        ax.set_xscale("log")
        ax.set_title(f"delta = {d:g}")
    for ax in axes[-1]:
        ax.set_xlabel("t / tau_c(0)")
    for ax in axes[:, 0]:
        ax.set_ylabel(ylabel)
    axes.flat[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(FIG / name, dpi=110)
    plt.close(fig)


def _bench() -> list[dict]:
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_dsmc", ROOT / "benchmarks" /
                                                  "bench_dsmc.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return [mod.bench(n, 5e6, law, repeats=5) for n in (20_000, 100_000)
            for law in ("constant", "exact")]


def _fmt_row(cells) -> str:
    return "| " + " | ".join(cells) + " |"


def _page(store: dict, results: dict, curves: dict) -> None:
    t = store["t"]
    corr = json.loads(CORRECTION_FILE.read_text()) if CORRECTION_FILE.exists() else None
    u_file = DATA / "boltzmann_u_correction.json"
    ucorr = json.loads(u_file.read_text()) if u_file.exists() else None
    lines = []
    w = lines.append
    w("# Validation of the forward models against the Boltzmann equation")
    w("")
    w("*Generated by `scripts/validation.py` (stages `run` -> `fit` -> `render`); do not edit "
      "by hand.*  `run` simulates (about 10-20 min on one free core) and stores the runs in "
      "`granular_dating/data/boltzmann_dsmc.npz`; `fit` and `render` take about a minute.")
    w("")
    w("## What is simulated")
    w("")
    n_eq = {d: case(store, key_of(d))["n_equiv"] for d in curves}
    w(f"Direct simulation Monte Carlo (`granular_dating.simulation.simulate`) of the spatially "
      f"homogeneous Boltzmann equation for smooth viscoelastic spheres with the *exact* "
      f"contact-law restitution `eps(x)` (`restitution.exact`), initially Maxwellian, for "
      f"delta in {list(DELTAS)} and, for the reference case, constant eps in "
      f"{list(EPSILONS)}. Each case is {N_RUNS} independent runs of {N_PARTICLES} particles "
      f"({min(n_eq.values()) if n_eq else 0:.0e} particle-equivalents per point); error "
      f"bars are standard errors of the mean over the independent runs. Times "
      f"{t[1]:g} <= t <= {t[-1]:g} tau_c(0), {t.size - 1} log-spaced records.")
    w("")
    w("Every run starts from a Maxwellian sample whose momentum, temperature and a2 are "
      "exactly 0, T0 and 0 (`dsmc.maxwellian_sample`), as in the models, so that early "
      "records are not offset by the initial sampling noise.")
    w("")
    w("The scheme (module docstring of `granular_dating/simulation/monodisperse.py`): "
      "event-by-event thinning of a majorant of the hard-sphere kernel (Bird's NTC with a "
      "strict bound "
      "`g_max = 2 max|v|`, equivalently Nanbu-Babovsky with a majorant); no time step, no "
      "acceptance bias; remaining bias O(1/N) (molecular chaos of the finite Kac system), "
      "far below the statistical errors here: measured in *Noise floor* below, the finite "
      "gas cools faster, `u_N / u - 1 = c / N` with `c` about -2 late in the cooling.")
    w("")
    w("Checks of the simulation itself (`tests/test_dsmc.py`, each against independent "
      "truth, within statistical errors from independent seeds):")
    w("")
    w("* the initial collision rate per particle equals `4 sqrt(pi) g2 sigma^2 n sqrt(T0)` "
      "(= 1 per tau_c(0)), and later `sqrt(u)` per tau_c(0);")
    steady = []
    for e in EPSILONS:
        key = key_of(epsilon=e)
        if key + "_a2" in store:
            per_run = store[key + "_a2"][:, t >= 10].mean(axis=1)
            vne = 16 * (1 - e) * (1 - 2 * e**2) / (81 - 17 * e + 30 * e**2 * (1 - e))
            try:
                from granular_dating.kinetics.closure3 import solve_full

                c3 = f", closure3 {solve_full(np.array([100.0]), 0.1, restitution=e)[1][0]:.5f}"
            except ImportError:  # pragma: no cover
                c3 = ""
            steady.append(f"eps = {e:g}: DSMC {per_run.mean():.5f} +- "
                          f"{per_run.std(ddof=1) / math.sqrt(per_run.size):.5f} "
                          f"(van Noije-Ernst {vne:.5f}{c3})")
    w("* Haff's law `u = (1 + t/tau_H)^-2` for constant eps = 0.8, and a steady a2 "
      "(no age). Steady a2 here (mean over t >= 10 tau_c(0)): " + "; ".join(steady) +
      ". The a2-only theory (van Noije-Ernst) is ~10-15 % small in magnitude, as known; "
      "the a2 + a3 closure is within ~2 % of the simulation, the evidence for the "
      "truncation error in the weak-dissipation limit;")
    w("* the exactly computable initial slope `da2/dt(0) = r0 (mu2 - mu4/5)` with moments "
      "*not* expanded in delta' (one-dimensional quadrature of the collision integral of a "
      "Maxwellian, derived in the test file) for constant eps = 0.5 and for the exact law "
      "at delta = 0.05 ... 0.3 (`-m slow` for the precise ones).")
    w("")
    w("Exact initial slopes against the truncated theory (per tau_c(0); the truncated "
      "slope is the second-order tables of [BP01], model `sonine2`, evaluated numerically):")
    w("")
    w(_fmt_row(["delta", "exact da2/dt(0)", "sonine2", "closure"]))
    w(_fmt_row(["---"] * 4))
    from granular_dating import evolve

    h = 1e-6
    for d in DELTAS_DOC:
        ex = _slope_exact(d)
        s2 = evolve([h], d, model="sonine2", accelerate=False).a2[0] / h
        cl = evolve([h], d, model="closure", accelerate=False).a2[0] / h
        w(_fmt_row([f"{d:g}", f"{ex:+.5f}", f"{s2:+.5f}", f"{cl:+.5f}"]))
    w("")
    w("## a2(t) and T(t)")
    w("")
    w("![a2 against DSMC](figures/validation_a2.png)")
    w("")
    w("![u against DSMC](figures/validation_u.png)")
    w("")
    w("The third Sonine coefficient, measured from <c^6>, against the a2 + a3 closure "
      "(the initial samples fix a2 = 0 but not a3, so a run set can start off zero by its "
      "sampling noise, which then relaxes within a few tau_c(0)):")
    w("")
    w("![a3 against DSMC](figures/validation_a3.png)")
    w("")
    w("Constant restitution (model `haff`, Haff's law with the van Noije-Ernst a2):")
    w("")
    w("![haff against DSMC](figures/validation_haff.png)")
    w("")
    w("`haff` carries the steady a2 from t = 0 while the simulated gas starts Maxwellian and "
      "reaches it within a few tau_c(0), so its a2 is 'outside the error' early by "
      "construction; its u is within ~2e-3 throughout.")
    w("")
    w("## Maximum errors and the domain of validity")
    w("")
    w(f"Over all {t.size - 1} records with t > 0 (t <= {t[-1]:g} tau_c(0)). `z` is an error "
      f"in units of the simulation's standard error (for u combined in quadrature with a "
      f"floor of {U_FLOOR:g}/{Z_MAX:g} relative); a model is *within the simulation's error* "
      f"at a delta when, for a2 and for u, max |z| <= {Z_MAX:g} (family-wise false alarm "
      f"~0.4 % over the records) and mean z^2 <= {Z2_MEAN_MAX:g} (a systematic offset of "
      "about one sigma along the whole curve fails). The machine-readable copy is "
      "`granular_dating/data/validity.json` (read by `auto` and the scene's warnings).")
    w("")
    w(_fmt_row(["model", "delta", "max abs a2 error", "max rel u error", "max z(a2)",
                "max z(u)", "mean z2 (a2, u)", "within error"]))
    w(_fmt_row(["---"] * 8))
    for m, r in results.items():
        for d, e in sorted(r["by_delta"].items(), key=lambda kv: float(kv[0])):
            w(_fmt_row([m, d, f"{e['max_abs_a2_error']:.2g}", f"{e['max_rel_u_error']:.2g}",
                        f"{e['max_z_a2']:.1f}", f"{e['max_z_u']:.1f}",
                        f"{e['mean_z2_a2']:.1f}, {e['mean_z2_u']:.1f}",
                        "yes" if e["within_error"] else "no"]))
        for eps, e in sorted(r.get("by_epsilon", {}).items()):
            w(_fmt_row([m, f"eps={eps}", f"{e['max_abs_a2_error']:.2g}",
                        f"{e['max_rel_u_error']:.2g}", f"{e['max_z_a2']:.1f}",
                        f"{e['max_z_u']:.1f}", f"{e['mean_z2_a2']:.1f}, {e['mean_z2_u']:.1f}",
                        "yes" if e["within_error"] else "no"]))
    w("")
    w(_fmt_row(["model", "within error up to delta", "max abs a2 error", "max rel u error"]))
    w(_fmt_row(["---"] * 4))
    for m, r in results.items():
        if m == "haff":
            continue
        w(_fmt_row([m, f"{r['delta_max_within_error']:g}", f"{r['max_abs_a2_error']:.2g}",
                    f"{r['max_rel_u_error']:.2g}"]))
    w("")
    if corr:
        eb = corr["error_bound"]
        w("## The `boltzmann` model")
        w("")
        w("The untruncated a2 closure (`closure`, exact contact law) gets T(t) right to "
          "~1e-3 and the shape of a2(t), but its |a2| is about 10 % small once the higher "
          "Sonine modes have relaxed (the a2-only truncation; for constant eps it is the "
          "same 15 % as van Noije-Ernst's). The a2 + a3 closure (`closure3`) agrees with the "
          "simulation within its errors. `boltzmann` is a base closure with a measured "
          "correction of a2 that depends on the running delta' only, and a small "
          "correction of the temperature:")
        w("")
        w("    a2 = a2_base (1 + (k0 + k1 delta'(t)) (1 - exp(-t/t_r))),")
        w("    u  = u_base exp(epsilon(delta) (1 - exp(-t/t_u))),   "
          "epsilon = e_inf delta^2 / (delta^2 + delta_c^2)")
        w("")
        w("fitted by weighted least squares to all simulated delta, on each base; the base "
          "with the smaller chi2 is kept (bootstrap over the independent runs for the "
          "errors; records of one run are correlated in time, so chi2 is indicative):")
        w("")
        w(_fmt_row(["base", "k0", "k1", "t_r", "chi2/dof", "a2 bound", "u bound"]))
        w(_fmt_row(["---"] * 7))
        for b, f in corr.get("alternatives", {}).items():
            e = f["error_bound"]
            w(_fmt_row([b, f"{f['k0']:+.4f}", f"{f['k1']:+.3f}", f"{f['t_r']:g}",
                        f"{f['chi2_per_dof']:.2f}",
                        f"{e['a2_rel']:.3f} abs(a2) + {e['a2_abs']:.1e}", f"{e['u_rel']:.1e}"]))
        w("")
        w(f"Chosen base: **{corr['base']}**, k0 = {corr['k0']:.4f} +- "
          f"{corr['bootstrap_sd']['k0']:.4f}, k1 = {corr['k1']:.3f} +- "
          f"{corr['bootstrap_sd']['k1']:.3f}, t_r = {corr['t_r']:g} tau_c(0); delta' "
          f"covered {corr['delta_prime_range'][0]:.4f} ... {corr['delta_prime_range'][1]:.3f}.")
        w("")
        if ucorr:
            sd = ucorr["bootstrap_sd"]
            w(f"The temperature's correction is fitted on the high-statistics campaign "
              f"(*Noise floor* below; its runs no held-out check reads, "
              f"`scripts/validation_floor.py fit-u`): e_inf = {ucorr['e_inf']:.2e} +- "
              f"{sd['e_inf']:.1e}, delta_c = {ucorr['delta_c']:.3f} +- {sd['delta_c']:.3f}, "
              f"t_u = {ucorr['t_u']:.0f} +- {sd['t_u']:.0f} tau_c(0) (too small for the "
              "20-run campaign above to resolve): the base cools slightly too fast while "
              "the distribution relaxes and keeps that offset, about 1e-4 in u at delta >= "
              "0.1. It vanishes at t = 0 and as delta -> 0.")
            w("")
        w(f"**The fit's own error estimate** (delta in (0, 0.3], all t): "
          f"`|a2 - a2_Boltzmann| <= {eb['a2_rel']:.3f} |a2| + {eb['a2_abs']:.1e}` and "
          f"`|u/u_Boltzmann - 1| <= {eb['u_rel']:.1e}`; the stated bound of the model is the "
          "tighter one certified per delta on the high-statistics campaign (*Noise floor* "
          "below). The relative part is twice the "
          "bootstrap spread of the correction factor, the absolute part the residual "
          "scatter in excess of the simulation's error (largest over delta), the u part "
          "the rms deviation of the base's u from the simulation, noise included (largest "
          "over delta; conservative), at least the finite-N floor "
          f"{U_FLOOR:g}.")
        w("")
        w("Beyond the simulated times (t > 1e4 tau_c(0)) delta' keeps falling as "
          "`(2u)^(1/10)`; the correction is a function of delta' alone in the quasi-steady "
          "regime, so it carries over, tending to k0 below the smallest simulated delta' "
          "(its bootstrap spread is part of the relative bound), while the closure tends "
          "to its first-order limit (a2 proportional to delta', u ~ t^(-5/3)); |a2| there "
          "falls like delta', and the absolute error with it. The a2 + a3 truncation in "
          "the weak-dissipation limit is checked separately by constant eps (steady a2 above). "
          "For dating, use "
          "`model=\"table\"` with `base=\"boltzmann\"` (interpolation) or `auto`.")
        w("")
    w("## Speed of the simulation")
    w("")
    try:
        for b in _bench():
            w(f"* N = {b['n_particles']}, {b['law']} eps: "
              f"{b['collisions_per_cpu_s'] / 1e6:.1f} M collisions per CPU-second "
              f"({b['collisions_per_wall_s'] / 1e6:.1f} M per wall-second), "
              f"{b['candidates_per_collision']:.1f} candidates per collision")
    except Exception as exc:  # noqa: BLE001 - the page must still render
        w(f"* benchmark failed: {exc}")
    w("")
    w("Best of 5, measured while the 2-core machine was shared with other work "
      "(`benchmarks/bench_dsmc.py`; on a quiet core 1.1-1.5e7 were measured). The "
      "kernel is compiled with numba (a declared dependency): each collision is a scattered "
      "update of two random particles chosen by rejection, which vectorised numpy cannot "
      "batch without write conflicts between pairs sharing a particle.")
    w("")
    DOC.parent.mkdir(parents=True, exist_ok=True)
    old = DOC.read_text() if DOC.exists() else ""
    # kept: the sections written by scripts/validation_expansion.py, validation_laws.py and
    # validation_floor.py
    for begin, end in (("<!-- begin: expanding clouds", "<!-- end: expanding clouds -->"),
                       ("<!-- begin: restitution-law families",
                        "<!-- end: restitution-law families -->"),
                       ("<!-- begin: noise floor", "<!-- end: noise floor -->")):
        if begin in old and end in old:
            lines += ["", old[old.index(begin):old.index(end) + len(end)]]
    # and what follows the last of them (the pointer to the mixture simulation's page)
    last = "<!-- end: noise floor -->"
    if last in old and old[old.index(last) + len(last):].strip():
        lines += ["", old[old.index(last) + len(last):].strip()]
    DOC.write_text("\n".join(lines) + "\n")


# --------------------------------------------------------------------------- main
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stage", choices=["run", "fit", "render", "all"], default="all", nargs="?")
    ap.add_argument("--quick", metavar="DIR", type=Path,
                    help="tiny runs (smoke test of the script), all output into DIR")
    ap.add_argument("--force", action="store_true", help="rerun every DSMC case")
    a = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    if a.quick:
        global DSMC_FILE, CORRECTION_FILE, VALIDITY_FILE, DOC, FIG  # noqa: PLW0603
        a.quick.mkdir(parents=True, exist_ok=True)
        DSMC_FILE = a.quick / "boltzmann_dsmc.npz"
        CORRECTION_FILE = a.quick / "boltzmann_correction.json"
        VALIDITY_FILE = a.quick / "validity.json"
        DOC = a.quick / "validation.md"
        FIG = a.quick / "figures"
    if a.force and DSMC_FILE.exists():
        DSMC_FILE.unlink()
    if a.stage in ("run", "all"):
        if a.quick:
            run(n_particles=2000, n_runs=3)
        else:
            run()
    if a.stage in ("fit", "all"):
        fit()
    if a.stage in ("render", "all"):
        render()


if __name__ == "__main__":
    main()
