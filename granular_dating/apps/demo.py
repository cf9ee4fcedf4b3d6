"""The default impact analysis of ``granular-dating demo``: scene, synthetic campaign, fit.

The demo dates the debris cloud of an impact among icy ring particles (the packaged scene
``icy_impact``, ``docs/scenes.md``: water-ice boulders of radius 0.5 m, number density
1e-4 m^-3, 1-D velocity dispersion 5 mm/s, so ``delta = 0.0546``, ``tau_c(0) = 3.26 d``,
``tau_0 = 108 d``).  The impact happened :data:`IMPACT_TIME` days before the cloud was
found; it is then observed every :data:`CADENCE` days for :data:`WINDOW` days.

At each epoch the observer measures the 3-D velocities of :data:`N_GRAINS` grains and
estimates ``T`` and ``a2`` from them.  The synthetic campaign is drawn **from the forward
model with noise** (not from a direct simulation, which would not fit in the demo's minute):
the true ``a2(t)`` and ``T(t)`` come from the most accurate installed base model
(:func:`demo_model`), and the noise is Gaussian with the standard deviations that
``N_GRAINS`` grain velocities drawn from ``phi (1 + a2 S2)`` give to the moment estimators
(:func:`granular_dating.observations.velocities.sonine_covariance`, the delta-method
covariance, exact to ``O(1/N)``; its ``a2``-``T`` correlation, about -0.03, is neglected).
The campaign is deterministic for a seed.

:func:`write_scene` writes the campaign as an ordinary scene (``scene.toml`` +
``observations.csv``) plus ``truth.json``, so ``granular-dating fit DIR/scene.toml`` repeats
the fit; :func:`run` does the whole analysis.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import astropy.units as u
import numpy as np

from ..base.validation import InputError, check_scalar
from ..cloud.scene import preset_cloud
from ..fitting import fit
from ..inference.parameters import unit_of
from ..kinetics import MODELS, evolve
from ..observations import Observations, sonine_covariance, write_csv
from ..outputs import plots
from ..physics.constants import A_ALPHA25_UNIT

log = logging.getLogger(__name__)

#: The packaged scene the demo cloud comes from (:func:`granular_dating.cloud.scene.preset_cloud`).
SCENE: str = "icy_impact"
#: Impact time on the observer's clock (days; the clock's zero is the discovery).
IMPACT_TIME: float = -3.0
#: Observed window (days from the discovery) and cadence (days).
WINDOW: float = 60.0
CADENCE: float = 2.0
#: Grains whose 3-D velocities are measured at each epoch.
N_GRAINS: int = 1_000_000
#: Default seed of the campaign and of the fit.
SEED: int = 2026
#: Units of the campaign's files.
TIME_UNIT: str = "d"
TEMPERATURE_UNIT: str = "mm2 / s2"
#: Relative one-sigma error of the "measured" number density (it becomes a sampled nuisance
#: parameter, and the grain diameter gets its uncertainty).
NUMBER_DENSITY_REL_ERR: float = 0.1

#: Priors of the demo scene (explicit, so the scene file documents them; units as above).
PRIORS: dict[str, dict[str, Any]] = {
    "impact_time": {"dist": "uniform", "low": "-1000 d", "high": "0 d"},
    "delta": {"dist": "loguniform", "low": 1e-4, "high": 0.3},
    "tau_c0": {"dist": "loguniform", "low": "0.01 d", "high": "100 d"},
    "initial_temperature": {"dist": "loguniform", "low": "1 mm2 / s2", "high": "1e4 mm2 / s2"},
}

#: Sampler settings of the demo: the package's convergence criteria, with a step
#: cap that keeps the demo within its minute on 2 cores.
SAMPLER: dict[str, Any] = {"nwalkers": 32, "max_steps": 12000}
#: Reduced settings for ``--quick`` (tests): not converged, a smoke test of the pipeline.
QUICK_SAMPLER: dict[str, Any] = {"nwalkers": 16, "max_steps": 300, "check_every": 100,
                                 "n_prior_draws": 300, "n_starts": 4, "ess_min": 50.0,
                                 "n_tau": 5.0, "tau_rtol": 0.5, "rhat_max": 1.2}

#: Base models of the fast table, most accurate first (the first whose module imports wins).
BASES: tuple[str, ...] = ("boltzmann", "closure3", "closure", "sonine2")


@dataclass(frozen=True)
class Truth:
    """The injected parameters of the synthetic campaign (observer's units).

    Attributes
    ----------
    impact_time : float
        Days on the observer's clock.
    delta : float
        Dimensionless.
    tau_c0 : float
        Days.
    initial_temperature : float
        ``T0`` per unit mass, mm^2/s^2.
    A_alpha25 : float
        (s/m)^(1/5).
    grain_diameter : float
        m.
    number_density : float
        m^-3.
    age : float
        Days from the impact to the last epoch.
    model : str
        Base model that made ``a2(t)`` and ``T(t)``.
    """

    impact_time: float
    delta: float
    tau_c0: float
    initial_temperature: float
    A_alpha25: float
    grain_diameter: float
    number_density: float
    age: float
    model: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (with units)."""
        d = dict(self.__dict__)
        d["units"] = {n: unit_of(n, TIME_UNIT, TEMPERATURE_UNIT) for n in (
            "impact_time", "tau_c0", "age", "initial_temperature", "A_alpha25",
            "grain_diameter", "number_density", "delta")}
        return d


@lru_cache(maxsize=1)
def _best_base() -> str:
    for base in BASES:
        if base not in MODELS:
            continue
        try:  # installed and its table builds (a model may need data not yet generated)
            evolve(np.array([0.0, 1.0]), 0.05, model="table", base=base)
        except (ImportError, InputError, OSError) as exc:
            log.info("demo: base model %r not usable: %s", base, exc)
            continue
        return base
    raise InputError("no base model for the table is installed")  # pragma: no cover


def demo_model() -> tuple[str, dict[str, Any]]:
    """The forward model of the demo: the fast table over the most accurate installed base.

    The first call builds the table if it is not cached (about 10 s, once per machine;
    ``granular_dating.kinetics.table``).

    Returns
    -------
    (str, dict)
        ``("table", {"base": name})`` for the first of :data:`BASES` whose module exists.
    """
    return "table", {"base": _best_base()}


def epochs(window: float = WINDOW, cadence: float = CADENCE) -> np.ndarray:
    """Observation epochs (days since discovery): ``0, cadence, ..., window``."""
    check_scalar("window", window, low=0.0, low_inclusive=False)
    check_scalar("cadence", cadence, low=0.0, high=window, low_inclusive=False)
    return np.arange(0.0, window + 0.5 * cadence, cadence)


def campaign(seed: int = SEED, *, impact_time: float = IMPACT_TIME,
             times: np.ndarray | None = None, n_grains: float = N_GRAINS,
             base: str | None = None) -> tuple[Any, Truth]:
    """The synthetic observing campaign of the demo cloud.

    Parameters
    ----------
    seed : int
        Seed of the noise (same seed, same data).
    impact_time : float
        Injected impact time, days on the observer's clock (< the first epoch).
    times : ndarray, optional
        Epochs (days); default :func:`epochs`.
    n_grains : float
        Grains measured per epoch (sets the error bars), >= 100.
    base : str, optional
        Model that makes the truth; default the base of :func:`demo_model`.

    Returns
    -------
    (Observations, Truth)
    """
    t_obs = epochs() if times is None else np.asarray(times, dtype=float)
    check_scalar("n_grains", n_grains, low=100.0)
    check_scalar("impact_time", impact_time, high=float(t_obs[0]), high_inclusive=False)
    base = demo_model()[1]["base"] if base is None else base
    cloud = preset_cloud(SCENE)
    tc = float(cloud.tau_c0.to_value(u.d))
    t0 = float(cloud.initial_temperature.to_value(u.Unit(TEMPERATURE_UNIT)))
    ev = evolve((t_obs - impact_time) / tc, cloud.delta, model=base)
    temp = ev.u * t0
    cov = sonine_covariance(ev.a2, temp, float(n_grains), "3d")
    a2_err = np.sqrt(cov[:, 0, 0])
    t_err = np.sqrt(cov[:, 1, 1])
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal((2, t_obs.size))
    obs = Observations(
        time=t_obs, a2=ev.a2 + a2_err * noise[0], a2_err=a2_err,
        temperature=temp + t_err * noise[1], temperature_err=t_err,
        time_unit=u.Unit(TIME_UNIT), temperature_unit=u.Unit(TEMPERATURE_UNIT),
        source=f"demo campaign (seed {seed})",
    )
    truth = Truth(
        impact_time=float(impact_time), delta=float(cloud.delta), tau_c0=tc,
        initial_temperature=t0,
        A_alpha25=float(cloud.A_alpha25.to_value(u.Unit(A_ALPHA25_UNIT))),
        grain_diameter=float(cloud.grain_diameter.to_value(u.m)),
        number_density=float(cloud.number_density.to_value(u.m**-3)),
        age=float(t_obs[-1] - impact_time), model=base,
    )
    return obs, truth


def _toml_value(v: Any) -> str:
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return repr(v)


def scene_text(truth: Truth, *, model: str, model_options: dict[str, Any],
               sampler: dict[str, Any], seed: int) -> str:
    """The demo's scene file (TOML, ``docs/formats.md``)."""
    lines = [
        "# The demo of granular_dating: debris of an impact among icy ring particles",
        "# (packaged scene 'icy_impact', docs/scenes.md), observed every "
        f"{CADENCE:g} d for {WINDOW:g} d from its discovery.",
        "# Synthetic campaign: forward model + the noise of "
        f"{N_GRAINS:.0e} measured grain velocities per epoch",
        "# (granular_dating/apps/demo.py); the injected values are in truth.json.",
        'name = "Demo: icy ring-particle debris cloud"',
        "",
        "[material]",
        'preset = "water_ice"',
        "",
        "[cloud]",
        f'number_density = "{truth.number_density:g} m-3"',
        f'number_density_err = "{NUMBER_DENSITY_REL_ERR * truth.number_density:g} m-3"',
        "",
        "[observations]",
        'file = "observations.csv"',
        f'time_unit = "{TIME_UNIT}"',
        f'temperature_unit = "{TEMPERATURE_UNIT}"',
        "",
        "[priors]",
    ]
    lines += [f"{k} = {_toml_value(v)}" for k, v in PRIORS.items()]
    lines += ["", "[model]", f"name = {_toml_value(model)}"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in model_options.items()]
    lines += ["", "[sampler]", f"seed = {int(seed)}"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in sampler.items()]
    return "\n".join(lines) + "\n"


def write_scene(out_dir: str | os.PathLike[str], seed: int = SEED, *, quick: bool = False
                ) -> tuple[Path, Truth]:
    """Write ``scene.toml``, ``observations.csv`` and ``truth.json`` of the demo.

    Parameters
    ----------
    out_dir : path
        Directory (created if needed).
    seed : int
        Seed of the campaign and of the fit (``[sampler] seed``).
    quick : bool
        Use the reduced sampler settings :data:`QUICK_SAMPLER` (a smoke test).

    Returns
    -------
    (Path, Truth)
        The scene file and the injected parameters.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model, options = demo_model()
    obs, truth = campaign(seed, base=options["base"])
    write_csv(obs, out / "observations.csv",
              comment=f"granular-dating demo campaign, seed {seed}: a2 and T from the "
                      f"{truth.model!r} model\nplus the noise of {N_GRAINS:.0e} grain "
                      "velocities per epoch (truth.json has the injected values)")
    (out / "truth.json").write_text(json.dumps(truth.to_dict(), indent=2) + "\n")
    scene = out / "scene.toml"
    # the fit chooses its model itself ("auto": the table of the most accurate model, with
    # its error bound recorded in summary.json), as a user's scene would
    scene.write_text(scene_text(truth, model="auto", model_options={},
                                sampler=QUICK_SAMPLER if quick else SAMPLER, seed=seed))
    return scene, truth


def run(out_dir: str | os.PathLike[str], *, seed: int = SEED, quick: bool = False,
        progress: bool | None = None, figures: bool = True) -> tuple[Any, Truth]:
    """The whole demo: write the scene, fit it, save the result and the figures.

    Parameters
    ----------
    out_dir : path
        Results directory (the caller decides about overwriting).
    seed : int
        Seed of the campaign and of the fit.
    quick : bool
        Reduced sampler settings (not converged; for tests).
    progress : bool, optional
        Progress bar (default: the sampler's setting, on).
    figures : bool
        Write the figures.

    Returns
    -------
    (Result, Truth)
    """
    out = Path(out_dir)
    scene, truth = write_scene(out, seed, quick=quick)
    result = fit(scene, seed=seed, progress=progress)
    result.save(out, force=True, figures=False)
    if figures:
        write_figures(result, out, truth)
    return result, truth


def write_figures(result: Any, out_dir: str | os.PathLike[str], truth: Truth | None = None
                  ) -> list[Path]:
    """The figures of the demo (all of :func:`granular_dating.outputs.plots.write_all`, with
    truths)."""
    truths = None if truth is None else {k: v for k, v in truth.to_dict().items()
                                         if isinstance(v, float)}
    return plots.write_all(result, out_dir, truths=truths)


__all__ = ["campaign", "write_scene", "run", "write_figures", "demo_model", "epochs", "Truth",
           "SCENE", "IMPACT_TIME", "WINDOW", "CADENCE", "N_GRAINS", "SEED", "PRIORS",
           "SAMPLER", "QUICK_SAMPLER"]
