"""Expanding clouds in units (granular_dating.cloud.freezeout, Cloud(expansion_time=)) and the
warnings of a fit whose cloud expands."""

from __future__ import annotations

import json
import math
import warnings

import astropy.units as u
import numpy as np
import pytest

from granular_dating.base.textfile import read_scene_table
from granular_dating.base.validation import InputError
from granular_dating.cloud import freezeout as fo
from granular_dating.cloud.scene import Cloud, cloud_from_table, preset_cloud, scene_path
from granular_dating.inference import expansionfit, fitcheck
from granular_dating.kinetics import evolve
from granular_dating.kinetics import expansion as ex
from granular_dating.kinetics.expansion import elastic_freeze_out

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
    pytest.param('expansion = { radius = "60 m", speed = "1 m / s" }', True,  # t_e = 60 s
                 marks=pytest.mark.slow),  # an ODE solve per step (the default suite keeps
    # the warning's rule: test_frozen_warning_from_the_posterior_probability)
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
    if frozen:  # the figures trace the expanding model back (its t_e, not a fixed volume)
        res.save(tmp_path / "out", force=True)
        assert (tmp_path / "out" / "a2_fit.png").stat().st_size > 0


@pytest.mark.slow  # the production expanding table: a minute to build on a fresh cache
def test_fit_of_a_scene_with_a_sampled_expansion_time_warns_when_frozen(tmp_path):
    """[priors] expansion_time in a scene file: t_e sampled (30 s - 5 min, much shorter than
    tau_c(0) >= 0.01 d), the cloud frozen in every draw; the warning, the posterior of t_e
    in the summary, the figures written."""
    from granular_dating.fitting import fit

    path = _prior_scene(tmp_path, '{ dist = "loguniform", low = "30 s", high = "5 min" }')
    res = fit(path, seed=2, sampler=QUICK_FIT)
    summary = res.summary()
    assert summary["model"] == "boltzmann" and summary["model_info"]["method"] == "table"
    msgs = [m for m in _warnings(summary) if "expands" in m]
    assert len(msgs) == 1 and "cannot date the impact" in msgs[0]
    info = summary["model_info"]["expansion"]
    assert info["frozen_fraction"] == 1.0 and info["expansion_time"]["sampled"] is True
    te = summary["parameters"]["expansion_time"]
    assert te["unit"] == "d" and 30 / 86400 <= te["q05"] <= te["q95"] <= 300 / 86400
    assert info["expansion_time"]["median"] == te["median"]
    from granular_dating.commands.fit import summary_lines

    row = [line for line in summary_lines(res) if line.strip().startswith("expansion_time")]
    assert len(row) == 1 and "]  d" in row[0]  # median, 90 % interval, unit (the CLI table)
    res.save(tmp_path / "out", force=True)
    assert (tmp_path / "out" / "a2_fit.png").stat().st_size > 0
    saved = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert saved["parameters"]["expansion_time"]["median"] == te["median"]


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
    model, opts = expansionfit.fit_model("auto", {}, scene.expansion_time, scene.observations)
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


# --------------------------------------------------------------------------- t_e sampled
def _te_prior(low=3.0, high=300.0):
    from granular_dating.inference.priors import LogUniform

    return LogUniform(low, high, unit="d", name="expansion_time")


def _sampled_case(prior=None):
    """The injected cloud of :func:`_expanding_case` (t_e = 30 d) with t_e sampled."""
    from dataclasses import replace

    scene, truth = _expanding_case()
    priors = scene.priors.with_prior(prior if prior is not None else _te_prior())
    return replace(scene, priors=priors, expansion_time=None), dict(truth, expansion_time=30.0)


def test_expansion_time_parameter_entry():
    from granular_dating.inference.parameters import LOG_SCALED, PARAMETERS, SAMPLED
    from granular_dating.inference.priors import parameter_units

    p = PARAMETERS["expansion_time"]
    assert (p.unit_kind, p.sampled, p.log_scaled) == ("time", True, True)
    assert "expansion_time" in SAMPLED and "expansion_time" in LOG_SCALED
    scene, _ = _expanding_case()
    assert parameter_units(scene.observations)["expansion_time"] == u.d


def _prior_scene(tmp_path, prior: str, cloud: str = ""):
    path = _scene(tmp_path, cloud)
    text = path.read_text().replace("[model]", f"expansion_time = {prior}\n[model]")
    path.write_text(text)
    return path


@pytest.mark.parametrize("prior, match", [
    ('{ dist = "loguniform", low = 1, high = 100 }', "needs a time with its unit"),
    ('{ dist = "loguniform", low = "1 d", high = 100 }', "high: needs a time with its unit"),
    ('{ dist = "uniform", low = "-1 d", high = "3 d" }', "must be > 0"),
    ('{ dist = "uniform", low = "0 d", high = "3 d" }', "must be > 0"),
    ('{ dist = "normal", mu = "3 d", sigma = "1 d" }', "must be > 0"),
    ('{ dist = "loguniform", low = "1 m", high = "3 m" }', "convert"),
])
def test_expansion_time_prior_refused(tmp_path, prior, match):
    from granular_dating.scenefile import load_scene as load_fit_scene

    with pytest.raises(InputError, match=match) as err:
        load_fit_scene(_prior_scene(tmp_path, prior))
    assert "expansion_time" in str(err.value) and "\n" not in str(err.value)


def test_expansion_time_prior_and_fixed_refused_together(tmp_path):
    from granular_dating.scenefile import load_scene as load_fit_scene

    prior = '{ dist = "loguniform", low = "1 h", high = "3 d" }'
    ok = load_fit_scene(_prior_scene(tmp_path, prior))
    assert ok.expansion_time is None and ok.priors["expansion_time"].support == (
        pytest.approx(1 / 24), pytest.approx(3.0))
    with pytest.raises(InputError, match="give one of them"):
        load_fit_scene(_prior_scene(tmp_path, prior, cloud='expansion_time = "2 h"'))


def test_expansion_time_prior_refused_in_the_api():
    from granular_dating.inference.priors import LogUniform, Normal, Uniform
    from granular_dating.inference.sampling import build_logpost

    scene, _ = _sampled_case()
    for bad, match in [(LogUniform(1.0, 10.0, name="expansion_time"), "needs a time unit"),
                       (Uniform(0.0, 10.0, unit="d", name="expansion_time"), "must be > 0"),
                       (Normal(10.0, 1.0, unit="d", name="expansion_time"), "must be > 0")]:
        with pytest.raises(InputError, match=match):
            build_logpost(scene.observations, scene.priors.with_prior(bad))
    with pytest.raises(InputError, match="give one of them"):
        build_logpost(scene.observations, scene.priors, model="boltzmann",
                      model_options={"expansion_time": 30.0})
    with pytest.raises(InputError, match="cannot fit an expanding cloud"):
        build_logpost(scene.observations, scene.priors, model="sonine2")


@pytest.mark.slow  # the production expanding table: a minute to build on a fresh cache
def test_sampled_expansion_time_likelihood():
    """The likelihood at a sampled t_e: through the expanding table within its stated bound
    of single solves (evolve), the ODE outside the table's box, and with accelerate = false
    bit for bit the fixed-t_e likelihood."""
    from granular_dating.inference.sampling import build_logpost
    from granular_dating.kinetics import expansion_table

    scene, _ = _sampled_case(_te_prior(1.0, 1e12))
    logpost, info, *_ = build_logpost(scene.observations, scene.priors)
    assert logpost.model == "boltzmann" and logpost.model_options == {"expansion_table": True}
    assert info["method"] == "table" and info["label"] == "expansion_table[boltzmann]"
    bound = expansion_table.info("boltzmann")
    assert info["numerical_error_a2"] == bound.max_abs_a2_error
    par = {"impact_time": np.array([-0.5, -2.0, -0.1, -0.3]),
           "delta": np.array([0.1, 0.03, 0.25, 0.1]), "tau_c0": np.array([1.0, 0.3, 4.0, 1.0]),
           "initial_temperature": np.array([4.0] * 4),
           "expansion_time": np.array([30.0, 5.0, 200.0, 3e8])}  # the last: s_e beyond the box
    a2, temp = logpost.predict(par)
    for w in range(4):
        s = (scene.observations.time - par["impact_time"][w]) / par["tau_c0"][w]
        ev = evolve(s, par["delta"][w], model="boltzmann",
                    expansion_time=par["expansion_time"][w] / par["tau_c0"][w])
        # outside the box: the batched ODE (rtol 1e-9) against a single solve (rtol 1e-8)
        tol = (1e-8, 1e-6) if w == 3 else (bound.max_abs_a2_error, bound.max_rel_u_error)
        np.testing.assert_allclose(a2[w], ev.a2, rtol=0, atol=tol[0])
        np.testing.assert_allclose(temp[w], 4.0 * ev.u, rtol=tol[1])
    # accelerate = false: the direct path, identical to the fixed-t_e likelihood
    direct, info_d, *_ = build_logpost(scene.observations, scene.priors,
                                       model_options={"accelerate": False})
    assert direct.model_options == {} and info_d["method"] == "direct"
    fixed_scene, _ = _expanding_case()
    model, opts = expansionfit.fit_model("auto", {}, fixed_scene.expansion_time,
                                         fixed_scene.observations)
    fixed, info_f, *_ = build_logpost(fixed_scene.observations, fixed_scene.priors, model=model,
                                      model_options=opts)
    assert fixed.model_options == {"expansion_time": 30.0} and info_f["method"] == "direct"
    one = {k: v[:1] for k, v in par.items()}
    a2_d, t_d = direct.predict(one)
    a2_f, t_f = fixed.predict({k: v for k, v in one.items() if k != "expansion_time"})
    assert np.array_equal(a2_d, a2_f) and np.array_equal(t_d, t_f)
    # the fixed path is the batched ODE at s_e = t_e / tau_c0, as it always was
    tau = (scene.observations.time[None, :] + 0.5) / 1.0
    u_ode, a2_ode = ex.forward_expanding(tau, np.array([0.1]), np.array([30.0]), "boltzmann")
    assert np.array_equal(a2_f, a2_ode) and np.array_equal(t_f, 4.0 * u_ode)


def _fake_run(t_e: np.ndarray, tau_c0: float = 1.0, impact: float = -0.5):
    """A fit's run whose posterior draws have the given t_e (d), tau_c0 and impact time."""
    from types import SimpleNamespace

    from granular_dating.inference.likelihood import DataArrays, make_space

    scene, _ = _sampled_case()
    space = make_space(scene.priors)
    n = t_e.size
    vals = {"impact_time": np.full(n, impact), "delta": np.full(n, 0.1),
            "tau_c0": np.full(n, tau_c0), "initial_temperature": np.full(n, 4.0),
            "expansion_time": t_e}
    theta = space.from_physical(vals)
    logpost = SimpleNamespace(space=space,
                              data=DataArrays.from_observations(scene.observations))
    return SimpleNamespace(logpost=logpost, chains=[theta[None]], model="boltzmann"), scene


@pytest.mark.parametrize("frozen_share, verdict", [(0.0, None), (0.3, "may be frozen"),
                                                   (0.7, "cannot date the impact")])
def test_frozen_warning_from_the_posterior_probability(frozen_share, verdict):
    """The share of draws with fewer than 1 collision per grain left after the first epoch
    (elastic count (s_e/3) D(s1), E12) decides the warning."""
    n = 100
    k = int(round(frozen_share * n))
    t_e = np.concatenate([np.full(k, 0.3), np.full(n - k, 30.0)])  # 0.3 d: 0.03 left; 30 d: 9
    run, scene = _fake_run(t_e)
    info, msgs = expansionfit.fit_report(run, scene.observations, None)
    left_frozen = (0.3 / 3) * (0.3 / (0.5 + 0.3)) ** 3
    left_free = (30.0 / 3) * (30.0 / 30.5) ** 3
    assert left_frozen < 1 < left_free
    assert info["frozen_fraction"] == pytest.approx(k / n)
    assert info["expansion_time"]["sampled"] is True and info["expansion_time"]["unit"] == "d"
    assert info["collisions_per_grain"]["q95"] == pytest.approx(10.0)
    if verdict is None:
        assert msgs == []
    else:
        assert len(msgs) == 1 and verdict in msgs[0] and f"{100 * k // n} %" in msgs[0]
    assert json.loads(json.dumps(info)) == info


SAMPLED_FIT = dict(FAST, nwalkers=24, max_steps=1500, check_every=250, n_prior_draws=300,
                   n_starts=3, n_tau=5.0, tau_rtol=0.5, rhat_max=1.2, ess_min=50.0,
                   evidence_draws=500)


@pytest.mark.slow  # the production expanding table: a minute to build on a fresh cache
def test_fit_recovers_a_sampled_expansion_time():
    """Injected expanding cloud (t_e = 30 d, impact -0.5 d), t_e sampled on [3, 300] d through
    the expanding table: the truth inside the 90 % intervals of t_e and the impact time, the
    summary reporting the posteriors of t_e, the collisions per grain and the freeze-out."""
    from granular_dating.fitting import fit

    scene, truth = _sampled_case()
    res = fit(scene, seed=4, sampler=SAMPLED_FIT)
    summary = res.summary()
    assert summary["model"] == "boltzmann"
    assert summary["model_info"]["method"] == "table"
    for name in ("impact_time", "expansion_time"):
        p = summary["parameters"][name]
        assert p["unit"] == "d"
        assert p["q05"] <= truth[name] <= p["q95"], (name, p)
    info = summary["model_info"]["expansion"]
    te = info["expansion_time"]
    assert te["sampled"] and te["unit"] == "d" and te["q05"] <= 30.0 <= te["q95"]
    assert te["median"] == pytest.approx(summary["parameters"]["expansion_time"]["median"])
    # elastic total s_e/3 and freeze-out tau_c0 (s_e^(4/3) - s_e) at the truth: 10, 50.6 d
    assert info["collisions_per_grain"]["q05"] <= 10.0 <= info["collisions_per_grain"]["q95"]
    assert info["freeze_out_time"]["unit"] == "d"
    freeze = info["freeze_out_time"]
    assert freeze["q05"] <= 30.0 ** (4 / 3) - 30.0 <= freeze["q95"]
    assert not [m for m in _warnings(summary) if "expands" in m]
