"""``granular-dating fit`` end to end, figures included, for every kind of model a scene can
name: the viscoelastic gas, a constant restitution (Haff), the measured laws (power,
exponential, tabulated) with their scale fixed or sampled, and an expanding cloud with its
``t_e`` fixed or sampled.

Truths: each cloud is made by the model the fit must choose (closure3 with the law's
restitution at its effective delta, Haff's law, the linear model of ``_dating_cases``), and
the law of the scene must come back from ``summary.json`` and ``posterior.nc`` as the law
of the scene (:func:`granular_dating.physics.laws.law_from_record`).  The sampler is the
``--quick`` one: these are tests of the pipeline (every figure drawn from the saved result),
the coverage of the truths is tested with converged fits in ``tests/test_law_fit.py``,
``tests/test_freezeout.py`` and ``tests/test_demo.py``.
"""

from __future__ import annotations

import json
from pathlib import Path

import astropy.units as u
import numpy as np
import pytest

from granular_dating.cli import main
from granular_dating.kinetics import evolve
from granular_dating.observations import Observations, sonine_covariance, write_csv
from granular_dating.outputs.plots import FIGURES
from granular_dating.physics import laws

from ._dating_cases import small_delta_case

#: The injected impact time and tau_c(0) (days) of the law and Haff clouds.
TRUTH = {"impact_time": -0.5, "tau_c0": 1.5}
#: T0 of the law clouds (mm2/s2): sqrt(T0) = 1.5 v_c of the power law, as in test_law_fit.
T0_MM2 = (1.5 * 0.077) ** 2

#: The scene-file laws (inline tables, docs/formats.md), each with its effective delta
#: inside the law's domain at T0_MM2 (power 1.08, exponential 0.50, tabulated 0.16).
LAWS: dict[str, str] = {
    "power": 'kind = "power", exponent = 0.234, v_c = "0.0077 cm / s"',
    "exponential": 'kind = "exponential", eps0 = 0.9, v_c = "0.3696 cm / s"',
    "tabulated": 'kind = "tabulated", v = ["0.01 mm / s", "0.1 mm / s", "1 mm / s"], '
                 'eps = [1.0, 0.85, 0.6]',
}
#: The constant restitution of the Haff cloud.
EPSILON = 0.83

SCENE = """name = "{name}"
[material]
preset = "water_ice"
{law}
[cloud]
{cloud}
[observations]
file = "obs.csv"
time_unit = "d"
temperature_unit = "{temperature_unit}"
[priors]
{priors}
[model]
name = "{model}"
"""


def _noisy(time: np.ndarray, a2: np.ndarray, temp: np.ndarray, temperature_unit: str,
           seed: int = 1) -> Observations:
    """The noise of 1e6 measured grain velocities per epoch on ``a2``, ``T``."""
    cov = sonine_covariance(a2, temp, 1e6, "3d")
    a2_err, t_err = np.sqrt(cov[:, 0, 0]), np.sqrt(cov[:, 1, 1])
    noise = np.random.default_rng(seed).standard_normal((2, time.size))
    return Observations(time=time, a2=a2 + a2_err * noise[0], a2_err=a2_err,
                        temperature=temp + t_err * noise[1], temperature_err=t_err,
                        time_unit=u.d, temperature_unit=u.Unit(temperature_unit))


def law_of(kind: str) -> laws.SceneLaw:
    """The scene law of ``LAWS[kind]`` as the scene reader makes it."""
    import tomllib

    return laws.law_from_table(tomllib.loads(f"law = {{ {LAWS[kind]} }}")["law"])


def law_observations(law: laws.SceneLaw | None) -> Observations:
    """A cloud of ``law`` (closure3 at its effective delta; Haff for a constant law)."""
    t = np.arange(0.0, 10.1, 1.0)
    tau = (t - TRUTH["impact_time"]) / TRUTH["tau_c0"]
    if law.law.kind == "constant":
        ev = evolve(tau, 0.05, "haff", epsilon=EPSILON)
    else:
        delta = law.law.delta(T0_MM2 * u.mm**2 / u.s**2)
        ev = evolve(tau, delta, "closure3", restitution=law.law.restitution())
    return _noisy(t, ev.a2, ev.u * T0_MM2, "mm2 / s2")


def write_law_scene(tmp_path: Path, kind: str, *, scale: str) -> Path:
    """A scene of a law cloud; ``scale="sampled"``: the law without ``v_c``, a log-uniform
    prior over a factor 16 around the truth in ``[priors] v_c``."""
    table = LAWS.get(kind, f'kind = "constant", eps = {EPSILON}')
    law = law_of(kind) if kind in LAWS else laws.law_from_table(
        {"kind": "constant", "eps": EPSILON})
    write_csv(law_observations(law), tmp_path / "obs.csv")
    priors = ['impact_time = { dist = "uniform", low = "-6 d", high = "0 d" }']
    if scale == "sampled":
        vc = law.law.scale.to_value(u.mm / u.s)
        table = ", ".join(p for p in table.split(", ") if not p.startswith("v_c"))
        priors.append(f'v_c = {{ dist = "loguniform", low = "{vc / 4:.6g} mm / s", '
                      f'high = "{vc * 4:.6g} mm / s" }}')
    path = tmp_path / "scene.toml"
    path.write_text(SCENE.format(name=f"{kind} {scale}", law=f"law = {{ {table} }}", cloud="",
                                 temperature_unit="mm2 / s2", priors="\n".join(priors),
                                 model="auto"))
    return path


def write_expanding_scene(tmp_path: Path, *, t_e: str) -> Path:
    """The expanding cloud of ``tests/test_freezeout.py`` (the small-delta linear case):
    ``t_e = "fixed"``: ``[cloud] expansion_time = "1e4 d"``; ``"sampled"``: a prior on it."""
    obs, _, _ = small_delta_case()
    write_csv(obs, tmp_path / "obs.csv")
    priors = ['impact_time = { dist = "uniform", low = "-5 d", high = "0 d" }',
              'tau_c0 = { dist = "loguniform", low = "0.01 d", high = "1 d" }',
              'initial_temperature = { dist = "loguniform", low = "0.5 m2 / s2", '
              'high = "50 m2 / s2" }']
    cloud = 'number_density = "100 m-3"'
    if t_e == "fixed":
        cloud += '\nexpansion_time = "1e4 d"'
    else:
        priors.append('expansion_time = { dist = "loguniform", low = "30 s", high = "5 min" }')
    path = tmp_path / "scene.toml"
    path.write_text(SCENE.format(name=f"expanding, t_e {t_e}", law="", cloud=cloud,
                                 temperature_unit="m2 / s2", priors="\n".join(priors),
                                 model="auto"))
    return path


def fit_cli(scene: Path, *extra: str) -> tuple[Path, dict]:
    """``granular-dating fit SCENE --out DIR --quick`` with figures; ``(DIR, summary.json)``."""
    out = scene.parent / "out"
    assert main(["fit", str(scene), "--out", str(out), "--quick", "--no-progress",
                 *extra]) == 0
    return out, json.loads((out / "summary.json").read_text())


def assert_figures(out: Path, summary: dict) -> None:
    """Every figure the fit draws is written and not empty (temperature_fit.png when T0 is
    in the posterior)."""
    expected = [f for f in FIGURES if f != "temperature_fit.png"
                or "initial_temperature" in summary["parameters"]]
    for name in expected:
        assert (out / name).stat().st_size > 1000, name
    assert (out / "posterior.nc").stat().st_size > 0


def test_viscoelastic_scene(tmp_path):
    from granular_dating.apps.demo import write_scene

    scene, truth = write_scene(tmp_path, seed=3, quick=True)
    out, s = fit_cli(scene)
    assert_figures(out, s)
    assert s["law"] is None and s["model"] == "table"
    p = s["parameters"]["impact_time"]
    assert p["q05"] <= truth.impact_time <= p["q95"]
    assert "A_alpha25" in s["parameters"] and "law_scale" not in s["parameters"]


def test_constant_restitution_scene(tmp_path):
    out, s = fit_cli(write_law_scene(tmp_path, "constant", scale="fixed"))
    assert_figures(out, s)
    assert s["model"] == "haff"
    assert laws.law_from_record(s["law"]["record"]).shape(1.0) == pytest.approx(EPSILON)


#: Under ``slow``: the cases whose code path another case of the default suite takes too
#: (a fit and its figures take ~5 s of CPU each).
_SLOW = pytest.mark.slow


@pytest.mark.parametrize("kind, scale", [
    ("power", "fixed"), pytest.param("power", "sampled", marks=_SLOW),
    pytest.param("exponential", "fixed", marks=_SLOW), ("exponential", "sampled"),
    pytest.param("tabulated", "fixed", marks=_SLOW),
])
def test_law_scene(tmp_path, kind, scale):
    out, s = fit_cli(write_law_scene(tmp_path, kind, scale=scale))
    assert_figures(out, s)
    law = law_of(kind).law
    assert s["law"]["scale"] == scale and s["law"]["record"]["kind"] == kind
    # the law comes back from the saved result as the scene's law: its record in
    # summary.json (the scale sampled: the same shape) and the model options in posterior.nc
    back = laws.law_from_record(s["law"]["record"])
    if scale == "fixed":
        assert back == law
    else:
        assert "law_scale" in s["parameters"] and s["law"]["record"]["v_c"] == "sampled"
        assert back.with_scale(law.scale) == law
        vc = law.scale.to_value(u.m / u.s)
        draws = s["parameters"]["law_scale"]
        assert vc / 4 <= draws["q05"] <= draws["q95"] <= vc * 4  # inside its prior
    import xarray as xr

    with xr.open_datatree(out / "posterior.nc", engine="h5netcdf") as dt:
        from granular_dating.outputs import options

        opts = options.decode(dt.attrs["model_options"])
    assert opts["law"].restitution() == law.restitution()
    if (kind, scale) != ("power", "fixed"):
        return
    # the plot command redraws the figures from the saved result alone
    for name in FIGURES:
        (out / name).unlink(missing_ok=True)
    assert main(["plot", str(out)]) == 0
    assert_figures(out, s)


def test_a_tabulated_law_has_no_scale_to_sample(tmp_path, capsys):
    """A tabulated law's speeds are its scale: a ``v_c`` prior for it is a clear error."""
    path = write_law_scene(tmp_path, "tabulated", scale="fixed")
    path.write_text(path.read_text().replace(
        "[model]", 'v_c = { dist = "loguniform", low = "0.01 mm / s", high = "1 mm / s" }\n'
                   "[model]"))
    assert main(["fit", str(path), "--out", str(tmp_path / "out"), "--quick",
                 "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "tabulated" in err and err.count("\n") == 1


@pytest.mark.slow  # an ODE solve per step (the fixed-t_e boltzmann model is not tabulated)
def test_expanding_scene_with_a_fixed_expansion_time(tmp_path):
    out, s = fit_cli(write_expanding_scene(tmp_path, t_e="fixed"), "--max-steps", "60",
                     "--walkers", "12")
    assert_figures(out, s)
    assert s["model"] == "boltzmann"
    assert s["model_info"]["expansion"]["expansion_time"] == {"value": 1e4 * 86400, "unit": "s"}


@pytest.mark.slow  # the production expanding table: a minute to build on a fresh cache
def test_expanding_scene_with_a_sampled_expansion_time(tmp_path):
    out, s = fit_cli(write_expanding_scene(tmp_path, t_e="sampled"), "--max-steps", "100",
                     "--walkers", "12")
    assert_figures(out, s)
    assert s["model_info"]["method"] == "table"
    te = s["parameters"]["expansion_time"]
    assert te["unit"] == "d" and 30 / 86400 <= te["q05"] <= te["q95"] <= 300 / 86400

