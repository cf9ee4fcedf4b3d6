"""Expanding clouds in units (granular_dating.cloud.freezeout, Cloud(expansion_time=)) and the
warnings of a fit whose cloud expands."""

from __future__ import annotations

import json
import math
import warnings

import astropy.units as u
import numpy as np
import pytest

from granular_dating.cloud import freezeout as fo
from granular_dating.cloud.scene import Cloud, cloud_from_table, preset_cloud, scene_path
from granular_dating.inference import fitcheck
from granular_dating.kinetics import evolve
from granular_dating.kinetics.expansion import elastic_freeze_out
from granular_dating.textfile import read_scene_table
from granular_dating.validation import InputError

from ._dating_cases import FAST, small_delta_case


def _cloud(expansion_time):
    base = preset_cloud("asteroid_collision")
    return Cloud(base.material, base.grain_radius, base.number_density,
                 base.initial_temperature, expansion_time=expansion_time)


def test_expansion_time_from_radius_and_speed():
    c = _cloud({"radius": "560 km", "speed": "0.3 m / s"})
    assert c.expansion_time.to_value(u.s) == pytest.approx(560e3 / 0.3)
    assert _cloud(1.2 * u.d).expansion_time.to_value(u.s) == pytest.approx(1.2 * 86400)
    assert preset_cloud("asteroid_collision").expansion_time is None


@pytest.mark.parametrize("bad", [3.0, -1 * u.s, 0 * u.s, np.nan * u.s, 2 * u.m, "abc",
                                 {"radius": "1 km"}, {"radius": "1 km", "speed": "0 m/s"},
                                 {"radius": "1 s", "speed": "1 m/s"}])
def test_bad_expansion_time_refused(bad):
    with pytest.raises(InputError, match="expansion"):
        _cloud(bad)


def test_fixed_volume_cloud_never_freezes():
    c = preset_cloud("icy_impact")
    assert c.collisions_per_grain == math.inf
    assert c.freeze_out_time == math.inf * u.s
    assert "collisions_per_grain" not in c.summary()


def test_cloud_counts_match_the_dimensionless_model():
    c = _cloud(20 * u.d)
    s_e = (c.expansion_time / c.tau_c0).to_value(u.one)
    evo = evolve([0.0, 1e15], c.delta, model="closure3", expansion_time=s_e)
    assert c.collisions_per_grain == pytest.approx(evo.collisions[1], rel=1e-9)
    assert c.collisions_per_grain < s_e / 3  # dissipation: fewer than the elastic s_e/3
    assert c.summary()["collisions_per_grain"] == c.collisions_per_grain


def test_freeze_out_time_is_where_the_collision_rate_equals_h():
    """nu(s_f) (s_f + s_e) = 1, with nu the derivative of the model's collision count."""
    c = _cloud(40 * u.d)
    s_e = (c.expansion_time / c.tau_c0).to_value(u.one)
    s_f = (c.freeze_out_time / c.tau_c0).to_value(u.one)
    h = 1e-4 * s_f
    evo = evolve([s_f - h, s_f + h], c.delta, model="closure3", expansion_time=s_e,
                 rtol=1e-11)
    nu = (evo.collisions[1] - evo.collisions[0]) / (2 * h)
    assert nu * (s_f + s_e) == pytest.approx(1.0, rel=1e-4)
    # dissipation cools the gas, so it freezes before the elastic cloud would
    assert 0.5 * elastic_freeze_out(s_e) < s_f < elastic_freeze_out(s_e)
    # a cloud with t_e < tau_c(0) is born frozen
    assert _cloud(0.5 * c.tau_c0).freeze_out_time == 0 * u.s


def test_predict_uses_the_expansion():
    c = _cloud(10 * u.d)
    t = [0.5, 5.0, 50.0] * u.d
    a2, temp = c.predict(t, model="closure3")
    s_e = (c.expansion_time / c.tau_c0).to_value(u.one)
    evo = evolve((t / c.tau_c0).to_value(u.one), c.delta, model="closure3", expansion_time=s_e)
    np.testing.assert_allclose(a2.value, evo.a2)
    np.testing.assert_allclose(temp.value, evo.u * c.initial_temperature.value)
    with pytest.raises(InputError, match="cannot describe an expanding cloud"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            c.predict(t, model="sonine2")


def test_scene_table_expansion_keys():
    scene = read_scene_table(scene_path("asteroid_collision"))
    scene["cloud"]["expansion"] = {"radius": "560 km", "speed": "0.3 m / s"}
    assert cloud_from_table(scene).expansion_time.to_value(u.s) == pytest.approx(560e3 / 0.3)
    scene["cloud"]["expansion_time"] = "3 d"
    with pytest.raises(InputError, match="not both"):
        cloud_from_table(scene)


def test_verdict_threshold():
    v = fo.verdict(6.0, 10.0)  # elastic: (6/3)(6/16)^3 = 0.105 < 1
    assert v.frozen and v.collisions_left == pytest.approx(2 * (6 / 16) ** 3)
    assert "cannot date" in v.message
    w = fo.verdict(600.0, 10.0, delta=0.1)
    elastic = 200 * (600 / 610) ** 3
    assert not w.frozen and 10 < w.collisions_left < elastic
    # in units: t_e, tau_c(0) and the first epoch's age as times
    q = fo.verdict(6.0 * u.min, 10 * u.min, tau_c0=1 * u.min)
    assert q.collisions_left == pytest.approx(v.collisions_left) and q.frozen
    with pytest.raises(InputError, match="tau_c0"):
        fo.verdict(6.0 * u.min, 10 * u.min, tau_c0=-1 * u.min)
    # for a Cloud, with its own delta
    c = _cloud(20 * u.d)
    cv = fo.cloud_verdict(c, 1 * u.d)
    assert cv.collisions_left == pytest.approx(fo.cloud_collisions(c, after=1 * u.d), rel=1e-9)
    assert not fo.cloud_verdict(preset_cloud("icy_impact"), 1e4 * u.d).frozen


SCENE = """name = "expanding test cloud"
[cloud]
number_density = "100 m-3"
{expansion}
[observations]
file = "obs.csv"
time_unit = "d"
temperature_unit = "m2 / s2"
[priors]
impact_time = {{ dist = "uniform", low = "-5 d", high = "0 d" }}
tau_c0 = {{ dist = "loguniform", low = "0.01 d", high = "1 d" }}
initial_temperature = {{ dist = "loguniform", low = "0.5 m2 / s2", high = "50 m2 / s2" }}
[model]
name = "{model}"
"""


def _scene(tmp_path, expansion: str, model: str = "auto"):
    obs, _, _ = small_delta_case()
    lines = ["time,a2,a2_err,temperature,temperature_err"]
    for row in zip(obs.time, obs.a2, obs.a2_err, obs.temperature, obs.temperature_err,
                   strict=True):
        lines.append(",".join(f"{x:.17g}" for x in row))
    (tmp_path / "obs.csv").write_text("\n".join(lines) + "\n")
    path = tmp_path / "scene.toml"
    path.write_text(SCENE.format(expansion=expansion, model=model))
    return path


def _warnings(summary: dict) -> list[str]:
    """summary.json["warnings"], which gathers the model's (``model_info["warnings"]``; its
    model-error warning is judged again over the posterior's delta, ``posterior_check``)."""
    info = summary["model_info"]
    kept = [w for w in info.get("warnings", [])
            if not ("posterior_check" in info and fitcheck.is_model_error_warning(w, info))]
    assert set(kept) <= set(summary["warnings"])
    return list(summary["warnings"])


QUICK_FIT = dict(FAST, nwalkers=12, max_steps=60, check_every=30, n_prior_draws=60,
                 n_starts=2, evidence_draws=200)


@pytest.mark.parametrize("expansion, frozen", [
    ('expansion = { radius = "60 m", speed = "1 m / s" }', True),  # t_e = 60 s << tau_c(0)
    pytest.param('expansion_time = "1e4 d"', False, marks=pytest.mark.slow),
])
def test_fit_of_an_expanding_scene_warns_when_frozen(tmp_path, expansion, frozen):
    from granular_dating.fitting import fit

    res = fit(_scene(tmp_path, expansion), seed=2, sampler=QUICK_FIT)
    summary = res.summary()
    assert summary["model"] == "boltzmann"  # "auto" with an expansion: the dating model
    msgs = [m for m in _warnings(summary) if "expands" in m]
    assert len(msgs) == int(frozen)
    if frozen:
        assert "cannot date the impact" in msgs[0]
    info = summary["model_info"]["expansion"]
    left = info["collisions_left_after_first_epoch"]
    assert (left["median"] < 1.0) is frozen and left["q05"] <= left["median"] <= left["q95"]
    assert info["collisions_per_grain"]["median"] >= left["median"]
    assert info["expansion_time"] == {"value": 60.0 if frozen else 1e4 * 86400, "unit": "s"}
    assert info["freeze_out_time"]["unit"] == "d" and info["freeze_out_time"]["q05"] >= 0
    assert json.loads(json.dumps(info)) == info  # goes into summary.json as it is


def test_fit_of_an_expanding_scene_refuses_a_fixed_volume_model(tmp_path):
    from granular_dating.fitting import fit

    with pytest.raises(InputError, match="cannot fit an expanding cloud"):
        fit(_scene(tmp_path, 'expansion_time = "2 h"', model="linear"), seed=2,
            sampler=QUICK_FIT)


def test_fit_without_expansion_has_no_expansion_warning(tmp_path):
    from granular_dating.scenefile import load_scene as load_fit_scene

    assert load_fit_scene(_scene(tmp_path, "")).expansion_time is None
    sc = load_fit_scene(_scene(tmp_path, 'expansion_time = "2 h"'))
    assert sc.expansion_time.to_value(u.s) == pytest.approx(7200)
    with pytest.raises(InputError, match="expansion_time"):
        load_fit_scene(_scene(tmp_path, 'expansion_time = "-2 h"'))


def _free(name: str, radius):
    b = preset_cloud(name)
    return Cloud(b.material, b.grain_radius, b.number_density, b.initial_temperature,
                 expansion_time={"radius": radius, "speed": b.velocity_dispersion})


def _g(x: float) -> str:
    return f"{x:.3g}".replace("e+0", "e").replace("e+", "e")


def _escape(b, radius):
    from astropy import constants

    mass = (4 / 3 * math.pi * radius**3 * b.number_density * b.grain_mass).to(u.kg)
    return mass, np.sqrt(2 * constants.G * mass / radius).to(u.m / u.s)


def test_scenes_table():
    """The numbers of the table in docs/scenes.md (Expansion and freeze-out)."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "scenes.md").read_text()
    table = text.split("| scene | setting | t_e |")[1].split("\n\n")[0]
    rows = [r.split("|")[1:-1] for r in table.strip().splitlines()[2:]]
    assert len(rows) == 4

    def num(cell: str) -> float:
        return float(cell.strip().split()[0])

    warnings.simplefilter("ignore")
    # free clouds of radius 5 mean free paths
    for row, name in ((rows[1], "icy_impact"), (rows[3], "debris_disk")):
        b = preset_cloud(name)
        c = _free(name, 5 * b.mean_free_path)
        assert num(row[2]) == pytest.approx(c.expansion_time.to_value(u.d), rel=5e-3)
        assert num(row[3]) == pytest.approx(5 * math.sqrt(8 / math.pi), rel=5e-3)
        assert num(row[4]) == pytest.approx(c.collisions_per_grain, rel=5e-3)
        assert num(row[5]) == pytest.approx(c.freeze_out_time.to_value(u.d), rel=5e-3)
        assert num(row[6]) == pytest.approx(fo.latest_datable_age(c).to_value(u.d), rel=5e-3)
    b = preset_cloud("icy_impact")
    mass, v_esc = _escape(b, 5 * b.mean_free_path)
    assert f"{_g(mass.to_value(u.kg))} kg" in rows[0][1]
    assert f"{v_esc.to_value(u.m / u.s):.3f} m/s" in rows[0][1]
    assert v_esc > b.velocity_dispersion
    b = preset_cloud("debris_disk")
    mass, v_esc = _escape(b, 5 * b.mean_free_path)
    assert f"{_g(mass.to_value(u.kg))} kg" in rows[3][1] and v_esc < b.velocity_dispersion
    assert f"{v_esc.to_value(u.m / u.s):.3f} m/s" in rows[3][1]
    # asteroid: the boulders of a 1-km parent (density 2.7 g/cm3) at the scene's density
    b = preset_cloud("asteroid_collision")
    parent = (4 / 3 * math.pi * (500 * u.m) ** 3 * 2700 * u.kg / u.m**3).to(u.kg)
    n_grains = (parent / b.grain_mass).decompose().value
    radius = ((3 * n_grains / (4 * math.pi * b.number_density)) ** (1 / 3)).to(u.km)
    assert f"{_g(parent.to_value(u.kg))} kg" in rows[2][1]
    assert f"{_g(n_grains)} boulders" in rows[2][1] and f"R = {radius.to_value(u.km):.1f} km" \
        in rows[2][1]
    c = _free("asteroid_collision", radius)
    assert num(rows[2][2]) == pytest.approx(c.expansion_time.to_value(u.d), rel=5e-3)
    assert num(rows[2][3]) == pytest.approx((c.expansion_time / c.tau_c0).to_value(u.one),
                                            rel=5e-3)
    assert num(rows[2][4]) == pytest.approx(c.collisions_per_grain, rel=5e-3)
    assert c.freeze_out_time == 0 * u.s and fo.latest_datable_age(c) == 0 * u.s
    assert radius < preset_cloud("asteroid_collision").mean_free_path  # a Knudsen cloud


def test_latest_datable_age_leaves_the_threshold():
    c = _cloud(20 * u.d)
    age = fo.latest_datable_age(c)
    assert fo.cloud_collisions(c, after=age) == pytest.approx(1.0, rel=1e-6)
    assert fo.latest_datable_age(preset_cloud("icy_impact")) == math.inf * u.s


def test_beyond_the_count_model_the_elastic_bounds_are_used():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        b = Cloud("basalt", 1 * u.mm, 1 * u.m**-3, 1 * u.m / u.s)
        c = Cloud("basalt", 1 * u.mm, 1 * u.m**-3, 1 * u.m / u.s,
                  expansion_time=30 * b.tau_c0)
    assert c.delta > fo.COUNT_DELTA_MAX
    assert c.collisions_per_grain == pytest.approx(10.0)
    assert c.freeze_out_time.to_value(u.s) == pytest.approx(
        elastic_freeze_out(30.0) * b.tau_c0.to_value(u.s))


def _expanding_case(t_e_days: float = 30.0):
    """delta = 0.1, tau_c(0) = 1 d, t_e = 30 d: an expanding cloud observed while it still
    collides (about 9 collisions per grain left after the first epoch)."""
    from granular_dating.inference.priors import LogUniform, PriorSet, Uniform
    from granular_dating.observations import Observations
    from granular_dating.scenefile import SceneConfig

    truth = {"impact_time": -0.5, "delta": 0.1, "tau_c0": 1.0, "initial_temperature": 4.0}
    t = np.linspace(0.0, 20.0, 21)
    s = (t - truth["impact_time"]) / truth["tau_c0"]
    ev = evolve(s, truth["delta"], model="boltzmann", expansion_time=t_e_days / truth["tau_c0"])
    rng = np.random.default_rng(1)
    a2_err = np.full(t.size, 5e-4)
    temp = ev.u * truth["initial_temperature"]
    obs = Observations(time=t, a2=ev.a2 + a2_err * rng.standard_normal(t.size), a2_err=a2_err,
                       temperature=temp * (1 + 0.01 * rng.standard_normal(t.size)),
                       temperature_err=0.01 * temp, time_unit="d",
                       temperature_unit="m2 / s2")
    priors = PriorSet({
        "impact_time": Uniform(-5.0, 0.0, unit="d", name="impact_time"),
        "delta": LogUniform(1e-3, 0.3, unit="", name="delta"),
        "tau_c0": LogUniform(0.1, 10.0, unit="d", name="tau_c0"),
        "initial_temperature": LogUniform(0.5, 50.0, unit="m2 / s2",
                                          name="initial_temperature"),
    })
    from pathlib import Path

    scene = SceneConfig(name="expanding", path=Path("expanding.toml"), material=None,
                        number_density=None, number_density_err=None, observations=obs,
                        priors=priors, expansion_time=t_e_days * u.d)
    return scene, truth


def test_likelihood_forward_model_with_expansion_is_evolve():
    """The likelihood's batched expanding model (one banded ODE for all walkers) against
    evolve(expansion_time=) walker by walker."""
    from granular_dating.inference.sampling import build_logpost

    scene, _ = _expanding_case()
    model, opts = fo.fit_model("auto", {}, scene.expansion_time, scene.observations)
    logpost, *_ = build_logpost(scene.observations, scene.priors, model=model,
                                model_options=opts)
    par = {"impact_time": np.array([-0.5, -2.0, -0.1]), "delta": np.array([0.1, 0.03, 0.25]),
           "tau_c0": np.array([1.0, 0.3, 4.0]), "initial_temperature": np.array([4.0] * 3)}
    a2, temp = logpost.predict(par)
    for w in range(3):
        s = (scene.observations.time - par["impact_time"][w]) / par["tau_c0"][w]
        ev = evolve(s, par["delta"][w], model="boltzmann",
                    expansion_time=30.0 / par["tau_c0"][w])
        np.testing.assert_allclose(a2[w], ev.a2, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(temp[w], 4.0 * ev.u, rtol=1e-6)


@pytest.mark.slow
def test_fit_recovers_an_expanding_cloud():
    """Injected expanding cloud (docs/dating.md, Expanding clouds): the truth inside the 90 %
    intervals of impact time, delta and tau_c0, and no frozen warning."""
    from granular_dating.fitting import fit

    scene, truth = _expanding_case()
    res = fit(scene, seed=3, sampler=dict(FAST, max_steps=400, check_every=100,
                                           n_prior_draws=200, n_starts=3, n_tau=5.0,
                                           tau_rtol=0.5, rhat_max=1.2, ess_min=50.0))
    summary = res.summary()
    assert summary["model"] == "boltzmann"
    for name in ("impact_time", "delta", "tau_c0"):
        p = summary["parameters"][name]
        assert p["q05"] <= truth[name] <= p["q95"], (name, p)
    assert not [m for m in _warnings(summary) if "expands" in m]
    assert summary["model_info"]["expansion"]["collisions_left_after_first_epoch"][
        "median"] > 1
