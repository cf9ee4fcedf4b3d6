"""Synthetic dating problems shared by the sampling/results/fit tests (model "linear")."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import numpy as np

from granular_dating.inference.priors import LogUniform, PriorSet, Uniform
from granular_dating.kinetics import evolve
from granular_dating.observations import Observations

#: Fast sampler settings for the default suite (convergence thresholds relaxed: the tests
#: check correctness, not the production stopping rule).
FAST = {"nwalkers": 16, "max_steps": 600, "check_every": 200, "n_prior_draws": 300,
        "n_starts": 6, "n_tau": 10.0, "tau_rtol": 0.2, "rhat_max": 1.05, "ess_min": 200.0,
        "evidence_draws": 2000, "progress": False}


def simulate(truth: dict, t: np.ndarray, *, a2_err: float | None, t_rel_err: float | None,
             rng: np.random.Generator | None = None, time_unit: str = "d") -> Observations:
    """Observations of the linear model at ``truth``; noise-free when ``rng`` is None."""
    tau = (t - truth["impact_time"]) / truth["tau_c0"]
    ev = evolve(tau, truth["delta"], model="linear")
    n = t.size
    nan = np.full(n, np.nan)
    if a2_err is not None:
        ae = np.full(n, a2_err)
        a2 = ev.a2 + (0 if rng is None else ae * rng.standard_normal(n))
    else:
        ae, a2 = nan, nan
    if t_rel_err is not None:
        T = ev.u * truth["initial_temperature"]
        Te = t_rel_err * T
        T = T + (0 if rng is None else Te * rng.standard_normal(n))
    else:
        T, Te = nan, nan
    return Observations(time=t, a2=a2, a2_err=ae, temperature=T, temperature_err=Te,
                        time_unit=time_unit, temperature_unit="m2 / s2")


def small_delta_case() -> tuple[Observations, PriorSet, dict]:
    """delta = 0.02: a2 seen rising from 0 within a few tau_c(0) of the impact; one age."""
    truth = {"impact_time": -0.02, "delta": 0.02, "tau_c0": 0.05, "initial_temperature": 4.0}
    t = np.array([0.0, 0.02, 0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 3.0])
    obs = simulate(truth, t, a2_err=4e-4, t_rel_err=0.01)
    priors = PriorSet({
        "impact_time": Uniform(-5.0, 0.0, unit="d", name="impact_time"),
        "delta": LogUniform(1e-3, 0.3, unit="", name="delta"),
        "tau_c0": LogUniform(0.01, 1.0, unit="d", name="tau_c0"),
        "initial_temperature": LogUniform(0.5, 50.0, unit="m2 / s2",
                                          name="initial_temperature"),
    })
    return obs, priors, truth


def bimodal_case(halfwidth: float = 1e-4) -> tuple[Observations, PriorSet, dict]:
    """delta = 0.2 known, tau_c0 known: a short window of a2 alone is reached twice.

    The linear theory's a2 falls to a minimum (-0.074 at t = 9 tau_c(0) for delta = 0.2) and
    relaxes back; data near -0.062 fit an impact 3 tau_c(0) before the window (on the way
    down) and about 45 tau_c(0) before it (on the slow way back).
    """
    truth = {"impact_time": -3.0, "delta": 0.2, "tau_c0": 1.0}
    t = np.linspace(0.0, 0.5, 6)
    obs = simulate(truth, t, a2_err=4e-3, t_rel_err=None)
    lo, hi = 1 - halfwidth, 1 + halfwidth
    priors = PriorSet({
        "impact_time": Uniform(-200.0, 0.0, unit="d", name="impact_time"),
        "delta": LogUniform(0.2 * lo, 0.2 * hi, unit="", name="delta"),
        "tau_c0": LogUniform(lo, hi, unit="d", name="tau_c0"),
    })
    return obs, priors, truth


def impact_time_posterior_by_quadrature(obs: Observations, truth: dict, grid: np.ndarray
                                        ) -> np.ndarray:
    """Unnormalised posterior of the impact time on ``grid`` (delta, tau_c0 fixed; flat prior)."""
    out = np.empty(grid.size)
    ma = np.isfinite(obs.a2)
    for i, ti in enumerate(grid):
        ev = evolve((obs.time - ti) / truth["tau_c0"], truth["delta"], model="linear")
        r = (ev.a2[ma] - obs.a2[ma]) / obs.a2_err[ma]
        out[i] = -0.5 * np.sum(r * r)
    return np.exp(out - out.max())


def script_module(name: str) -> ModuleType:
    """The repository's ``scripts/<name>.py`` as a module (registered in ``sys.modules``:
    its dataclasses look their module up)."""
    path = Path(__file__).resolve().parents[1] / "scripts" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"{name}_script", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def fd_log_det(to_plain, x: np.ndarray) -> float:
    """``ln |det d to_plain / d x|`` at one point ``x`` (d,) by central differences (steps
    ``1e-6 max(1, |x_j|)``); ``to_plain`` maps rows ``(W, d)`` to ``(plain rows, ...)``."""
    jac = np.empty((x.size, x.size))
    for j in range(x.size):
        h = 1e-6 * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        jac[:, j] = (to_plain(xp[None])[0][0] - to_plain(xm[None])[0][0]) / (2 * h)
    return float(np.log(abs(np.linalg.det(jac))))
