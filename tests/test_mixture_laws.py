"""A polydisperse fit with a restitution law other than the viscoelastic one.

Truths: the mixture model solved directly with the law (``evolve_mixture(..., law=...)``,
not the table) between the table's nodes; injected parameters of data made by that direct
solve; the viscoelastic fit of the same data (the law must change the answer).
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

import granular_dating as gd
from granular_dating.base.validation import InputError
from granular_dating.cloud.scene import Cloud
from granular_dating.cloud.sizes import power_law_fractions
from granular_dating.inference import mixturefit
from granular_dating.inference.priors import LogUniform, Uniform
from granular_dating.kinetics import evolve_mixture, mixture_error
from granular_dating.kinetics.mixture_table import H_LN_DELTA_LAW, _grid, build_table
from granular_dating.observations.classes import ClassObservations, write_class_csv
from granular_dating.physics.laws import Constant, Exponential, PowerLaw, Viscoelastic
from granular_dating.scenefile import load_scene

from .test_mixture_fit import _table_error

#: Stated error of the mixture table between its nodes (docs/mixtures.md, The fit's table;
#: the same for a law, Other restitution laws).
TABLE_U_REL = 3e-4
TABLE_A2_ABS = 6e-5

TIMES = np.concatenate([[0.0, 0.05], np.geomspace(0.3, 9e4, 24)])

SMALL = {"nwalkers": 16, "ess_min": 300, "n_starts": 4, "n_prior_draws": 300, "n_tau": 30.0,
         "progress": False}

FIXED = {"size": "fixed", "fractions": [0.8, 0.2]}


def test_exponential_law_table_is_within_its_stated_error(private_cache):
    """Fixed fractions, at random delta between the nodes where the law bends most (the top
    of its domain), against evolve_mixture with the law; the check can fail: at the spacing
    of the viscoelastic table the same points are outside in u."""
    law = Exponential(0.9, "1 cm/s")
    r, x = np.array([1.0, 2.5]), np.array([0.7, 0.3])
    d = np.exp(np.random.default_rng(21).uniform(math.log(0.25), math.log(0.8), 5))
    tab = build_table(r, np.zeros(1), x[None, :], (0.25, 0.8), h_ln_delta=H_LN_DELTA_LAW,
                      law=law)
    eu, ea = _table_error(tab, r, lambda q: x, d, None, TIMES, law=law, rtol=1e-8)
    assert eu < TABLE_U_REL and ea < TABLE_A2_ABS, (eu, ea)
    coarse = build_table(r, np.zeros(1), x[None, :], (0.25, 0.8), h_ln_delta=4 * H_LN_DELTA_LAW,
                         law=law)
    assert _table_error(coarse, r, lambda q: x, d, None, TIMES, law=law, rtol=1e-8)[0] > TABLE_U_REL


def test_constant_law_table_is_the_direct_solve(private_cache):
    """A q family with a constant law: between the q nodes within the stated error of the
    direct solve, whatever delta (the gas does not depend on it); and not the viscoelastic
    table."""
    law = Constant(0.8)
    r = np.array([1.0, 2.0, 4.0])
    qn = _grid(2.5, 4.0, mixturefit.H_Q)
    fr = np.array([power_law_fractions(r, q) for q in qn])
    tab = build_table(r, qn, fr, (1e-3, 0.3), law=law)
    rng = np.random.default_rng(4)
    d = np.exp(rng.uniform(math.log(1e-3), math.log(0.3), 4))
    q = rng.uniform(2.5, 4.0, 4)
    eu, ea = _table_error(tab, r, lambda qq: power_law_fractions(r, qq), d, q, TIMES, law=law,
                          rtol=1e-8)
    assert eu < TABLE_U_REL and ea < TABLE_A2_ABS, (eu, ea)
    visco = build_table(r, qn, fr, (1e-3, 0.3))
    assert _table_error(visco, r, lambda qq: power_law_fractions(r, qq), d, q, TIMES,
                        law=law, rtol=1e-8)[0] > 0.1


def _synthetic(law, delta, t0=1e-4, fractions=(0.8, 0.2), radii=(1.0, 2.0), impact=-2.0,
               tc=1.0, n_epochs=10, rel_err=0.01, a2_err=0.002):
    """Noise-free per-class data of the mixture model solved directly with ``law`` (days,
    m2/s2, radii in m)."""
    r, x = np.array(radii), np.array(fractions)
    times = np.linspace(0.0, 60 * tc, n_epochs)
    ev = evolve_mixture((times - impact * tc) / tc, delta, r, x, law=law, rtol=1e-9)
    temp = t0 * (r[:, None] / r[0]) ** -3 * ev.u
    obs = ClassObservations(times, r, ev.a2, np.full_like(temp, a2_err), temp, rel_err * temp,
                            "day", "m2/s2", "m", source="synthetic")
    return obs, {"impact_time": impact * tc, "tau_c0": tc, "initial_temperature": t0}


def _exponential(delta=0.5, t0=1e-4, eps0=0.9):
    """An exponential law whose delta_eff of class 0 at ``t0`` (m2/s2) is ``delta``."""
    return Exponential(eps0, f"{math.sqrt(t0) / delta**5} m/s")


def test_the_posterior_uses_the_law(private_cache):
    """At the injected parameters the law's model is the data (within the table's error),
    the viscoelastic one is not; T0 follows from delta with a fixed scale, v_c is derived
    with a sampled one; the posterior pickles with its law."""
    law = _exponential()
    obs, truth = _synthetic(law, 0.5)
    lp, info, pri, _, _ = mixturefit.build_logpost(
        obs, model_options=FIXED | {"law": law, "law_scale": "fixed"})
    assert "initial_temperature" not in lp.space.names
    assert info["law"]["scale"] == "fixed" and info["law"]["record"]["kind"] == "exponential"
    assert any("four cases" in w for w in info["warnings"])
    theta = lp.space.from_physical(truth | {"delta": 0.5})[None, :]
    par = lp.space.to_physical(theta)
    assert par["initial_temperature"][0] == pytest.approx(1e-4, rel=1e-9)
    a2m, tm = lp.predict(par)
    np.testing.assert_allclose(tm[0], lp.data.temperature, rtol=TABLE_U_REL)
    np.testing.assert_allclose(a2m[0], lp.data.a2, atol=TABLE_A2_ABS)
    again = pickle.loads(pickle.dumps(lp))
    assert again(theta) == lp(theta) and np.isfinite(lp(theta))
    # the viscoelastic posterior on the same data: another model at the same parameters
    visco, *_ = mixturefit.build_logpost(obs, {"delta": LogUniform(0.1, 0.3, unit="",
                                                                   name="delta")},
                                         model_options=FIXED)
    par_v = truth | {"delta": np.array([0.29])}
    _, tv = visco.predict({k: np.atleast_1d(v) for k, v in par_v.items()})
    assert np.max(np.abs(tv[0] / visco.data.temperature - 1)) > 0.5
    # a sampled scale: T0 is a column and v_c = sqrt(T0)/delta^5 its derived value
    _, info_d, *_ = mixturefit.build_logpost(obs, model_options=FIXED | {"law": law})
    assert info_d["law"]["scale"] == "fixed"  # no choice, no prior on the scale: the law's
    lp_s, info_s, *_ = mixturefit.build_logpost(
        obs, model_options=FIXED | {"law": law, "law_scale": "sampled"})
    assert "initial_temperature" in lp_s.space.names and lp_s.space.law.fixed is None
    assert info_s["law"]["record"]["v_c"] == "sampled"
    assert lp_s.space.law.v_c(np.array([0.5]), np.array([1e-4]))[0] == pytest.approx(
        law.v_c.to_value("m/s"))


@pytest.mark.parametrize("opts, priors, text", [
    ({"law": PowerLaw(0.234, "1 cm/s")}, None, "law of kind 'power'"),
    ({"law": "ice"}, None, "restitution law"),
    ({"law": Exponential(0.9, "1 m/s"), "law_scale": "free"}, None,
     "law_scale must be one of sampled, fixed"),
    ({"law": Constant(0.8), "law_scale": "sampled"}, None, "law_scale: a constant"),
    ({"law_scale": "sampled"}, None, "without a restitution law"),
    ({"law": Exponential(0.9, "1 m/s"), "law_scale": "sampled"},
     {"delta": LogUniform(0.9, 2.0, unit="", name="delta")},
     r"delta prior \[0.9, 2\] .* outside the law's domain \[0.02, 0.812"),
    ({"law": Exponential(0.9, "1 m/s"), "law_scale": "fixed"},
     {"law_scale": LogUniform(0.1, 1.0, unit="m/s", name="law_scale")}, "not sampled"),
])
def test_bad_law_input_is_one_line(private_cache, opts, priors, text):
    obs, _ = _synthetic(Constant(0.8), None, n_epochs=4)
    with pytest.raises(InputError, match=text) as err:
        mixturefit.build_logpost(obs, priors, model_options=FIXED | opts)
    assert "\n" not in str(err.value)


def test_a_law_without_scale_or_delta_is_refused():
    """The direct solve and the table name the parameter that is missing or out of range."""
    law = Exponential(0.9, "1 m/s")
    with pytest.raises(InputError, match="needs delta") as err:
        evolve_mixture(TIMES, None, [1.0, 2.0], [0.5, 0.5], law=law)
    assert "\n" not in str(err.value)
    with pytest.raises(InputError, match=r"delta must be in \(0, inf\)") as err:
        evolve_mixture(TIMES, -0.1, [1.0, 2.0], [0.5, 0.5], law=law)
    assert "\n" not in str(err.value)
    with pytest.raises(InputError, match="law of kind 'power'") as err:
        build_table([1.0, 2.0], np.zeros(1), [[0.5, 0.5]], (0.1, 0.3),
                    law=PowerLaw(0.234, "1 cm/s"))
    assert "\n" not in str(err.value)


def test_the_viscoelastic_law_given_is_todays_fit(private_cache):
    """A viscoelastic law given with the fit: the same table and density as without it
    (the law's scale sampled: only the derived quantity changes, law_scale for A_alpha25)."""
    obs, truth = _synthetic(None, 0.12)
    pri = {"delta": LogUniform(0.05, 0.25, unit="", name="delta")}
    base, *_ = mixturefit.build_logpost(obs, pri, model_options=FIXED)
    with_law, info, *_ = mixturefit.build_logpost(
        obs, pri, model_options=FIXED | {"law": Viscoelastic("1 s(1/5)/m(1/5)"),
                                         "law_scale": "sampled"})
    assert info["law"]["domain"] is None and info["law"]["scale"] == "sampled"
    theta = base.space.from_physical(truth | {"delta": 0.12})[None, :]
    assert with_law(theta) == base(theta)


@pytest.mark.parametrize("scale", ["fixed", pytest.param("sampled", marks=pytest.mark.slow)])
def test_a_fit_with_a_law_recovers_the_injected_parameters(private_cache, scale):
    """Exponential law, K = 2 (fixed fractions), data of the direct solve: the injected
    impact time, delta, tau_c0 and T0 (and with a sampled scale v_c) inside the 90 %
    intervals of a converged fit, and the law in model_info (6-12 CPU s)."""
    law = _exponential()
    obs, truth = _synthetic(law, 0.5)
    res = gd.fit(obs, model_options=FIXED, law=law, law_scale=scale, seed=3, sampler=SMALL)
    s = res.summary()
    assert s["convergence"]["converged"], s["warnings"]
    assert s["model_info"]["law"]["record"]["kind"] == "exponential"
    assert s["model_info"]["law"]["scale"] == scale
    if scale == "sampled":
        truth = truth | {"law_scale": law.v_c.to_value("m/s")}
    for name, value in (truth | {"delta": 0.5}).items():
        p = s["parameters"][name]
        assert p["q05"] <= value <= p["q95"], (name, p, value)


@pytest.mark.slow
def test_a_constant_law_fit_differs_from_the_viscoelastic_one(private_cache):
    """Data of a constant law (eps = 0.8) fitted with it: the injected impact time, tau_c0
    and T0 inside the 90 % intervals; fitted with the viscoelastic law (the default) the
    fit misses the data and tau_c0 (about 25 CPU s)."""
    law = Constant(0.8)
    obs, truth = _synthetic(law, None)
    pri = {"impact_time": Uniform(-20.0, 0.0, unit="day", name="impact_time")}
    res = gd.fit(obs, pri, model_options=FIXED, law=law, seed=5, sampler=SMALL)
    s = res.summary()
    assert s["convergence"]["converged"], s["warnings"]
    assert s["model_info"]["law"]["record"]["kind"] == "constant"
    for name, value in truth.items():
        p = s["parameters"][name]
        assert p["q05"] <= value <= p["q95"], (name, p, value)
    assert s["goodness_of_fit"]["p_value"] > 0.01
    assert not any(w.startswith("prior edge: delta") for w in s["warnings"])
    assert "constant restitution law" in s["parameters"]["delta"]["note"]
    visco = gd.fit(obs, pri, model_options=FIXED, seed=5, sampler=SMALL).summary()
    assert "law" not in visco["model_info"]
    assert visco["goodness_of_fit"]["p_value"] < 1e-6, visco["goodness_of_fit"]
    p = visco["parameters"]["tau_c0"]
    assert not p["q05"] <= truth["tau_c0"] <= p["q95"], p


CSV = """time,grain_radius,temperature,temperature_err,a2,a2_err
0,1.0,1.0e-4,1e-6,,
0,2.0,1.3e-5,1.3e-7,,
1,1.0,8.0e-5,8e-7,-0.02,0.005
1,2.0,1.1e-5,1.1e-7,,
2,2.0,9.5e-6,1e-7,,
"""


def _scene(tmp_path, law):
    (tmp_path / "obs.csv").write_text(CSV)
    path = tmp_path / "scene.toml"
    path.write_text(f"""name = "poly-law"
[material]
preset = "water_ice"
law = {law}
[cloud]
number_density = "1e-3 m-3"
size_classes = {{ grain_radius = ["1 m", "2 m"], number_fraction = [0.8, 0.2] }}
[observations]
file = "obs.csv"
time_unit = "day"
radius_unit = "m"
""")
    return path


def test_a_polydisperse_scene_takes_a_law(tmp_path, private_cache):
    """[material] law with [cloud] size_classes: the scene's law reaches the fit (a scale
    not given is sampled); a law the mixture table does not take is a one-line error."""
    sc = load_scene(_scene(tmp_path, '{ kind = "exponential", eps0 = 0.9 }'))
    assert isinstance(sc.observations, ClassObservations) and not sc.law.scale_given
    lp, info, *_ = mixturefit.build_logpost(
        sc.observations, sc.priors, model_options=FIXED | {"law": sc.law})
    assert info["law"]["scale"] == "sampled" and "initial_temperature" in lp.space.names
    assert info["law"]["record"]["kind"] == "exponential"
    sc = load_scene(_scene(tmp_path, '{ kind = "constant", eps = 0.8 }'))
    _, info, *_ = mixturefit.build_logpost(sc.observations, sc.priors,
                                           model_options=FIXED | {"law": sc.law.law})
    assert info["law"]["scale"] == "none" and info["law"]["record"]["eps"] == "0.8"
    with pytest.raises(InputError, match=r"\[material\] law: .*got kind 'power'") as err:
        load_scene(_scene(tmp_path, '{ kind = "power", exponent = 0.234, v_c = "1 cm/s" }'))
    assert "\n" not in str(err.value)


def _within_stated(ev, sim, delta):
    """Within the stated error of closure3 against the mixture DSMC
    (``kinetics.mixture_error``, measured for the viscoelastic law; a constant law's
    ``delta`` taken as 0, where the bound is flat)."""
    rec = {"u": sim.u, "u_err": sim.u_err, "ratio": sim.ratio, "ratio_err": sim.ratio_err,
           "a2": sim.a2, "a2_err": sim.a2_err, "counts": sim.counts, "runs": 4,
           "radii": sim.radii, "delta": 0.0 if delta is None else delta}
    ex = mixture_error.excess({"u": ev.u, "ratio": ev.ratio, "a2": ev.a2}, rec)
    return max(float(v.max()) for v in ex.values()) <= 1.0


@pytest.mark.parametrize("radii, fractions, law, delta", [
    ([1, 2], [0.5, 0.5], Constant(0.9), None),
    ([1, 2, 4], [0.83, 0.15, 0.02], Constant(0.8), None),
    ([1, 2], [0.8, 0.2], Exponential(0.9, f"{1 / 0.5**5} m/s"), 0.5),
])
def test_closure3_with_a_law_is_within_its_stated_error_of_the_direct_simulation(
        radii, fractions, law, delta):
    """The mixture model with the law against the mixture DSMC with the same law (1e5
    grains, 4 runs, 1-150 tau_c(0); 3-5 CPU s each): within the error stated for the
    viscoelastic law; the Maxwellian classes (a2_k = 0) are not."""
    from granular_dating.simulation import simulate_mixture

    times = np.array([1.0, 5.0, 16.0, 45.0, 150.0])
    kw = {} if delta is None else {"initial_temperature": "1 m2/s2"}
    sim = simulate_mixture(100_000, times, radii=radii, fractions=fractions, law=law,
                           n_runs=4, seed=11, progress=False, **kw)
    ev = evolve_mixture(times, delta, radii, fractions, law=law)
    assert _within_stated(ev, sim, delta)
    assert not _within_stated(evolve_mixture(times, delta, radii, fractions, "maxwell", law),
                              sim, delta)


@pytest.mark.slow
def test_a_scene_with_a_law_and_size_classes_is_dated(tmp_path, private_cache):
    """The scene-file path end to end: [material] law without v_c (its scale sampled) and
    [cloud] size_classes with fixed fractions; data of the direct solve with an exponential
    law; v_c = 0.32 m/s and the impact time inside the 90 % intervals (about 15 CPU s)."""
    law = _exponential()
    obs, truth = _synthetic(law, 0.5)
    write_class_csv(obs, tmp_path / "obs.csv")
    path = tmp_path / "scene.toml"
    path.write_text("""name = "poly-exp"
[material]
preset = "water_ice"
law = { kind = "exponential", eps0 = 0.9 }
[cloud]
number_density = "1e-3 m-3"
size_classes = { grain_radius = ["1 m", "2 m"], number_fraction = [0.8, 0.2] }
[observations]
file = "obs.csv"
time_unit = "day"
radius_unit = "m"
temperature_unit = "m2/s2"
[model]
size = "fixed"
fractions = [0.8, 0.2]
[sampler]
nwalkers = 16
ess_min = 300
n_starts = 4
n_prior_draws = 300
n_tau = 30.0
progress = false
""")
    s = gd.fit(str(path), seed=2).summary()
    assert s["convergence"]["converged"], s["warnings"]
    assert s["model_info"]["law"]["scale"] == "sampled"
    for name, value in (("law_scale", law.v_c.to_value("m/s")),
                        ("impact_time", truth["impact_time"])):
        p = s["parameters"][name]
        assert p["q05"] <= value <= p["q95"], (name, p, value)


def test_a_polydisperse_cloud_predicts_with_its_law():
    """Cloud.predict of size classes with a law is the mixture model solved directly with
    that law at the cloud's delta_eff (T_k/m_k = T0 (R_0/R_k)^3 u_k); a constant law's gas is
    not the material's viscoelastic one; the summary lists the classes and the law."""
    sizes = {"grain_radius": ["1 m", "2 m"], "number_fraction": [0.8, 0.2]}
    common = {"number_density": "1e-3 m-3", "initial_temperature": "1e-4 m2/s2",
              "size_classes": sizes, "warn": False}
    law = _exponential()  # delta_eff = 0.5 at T0 = 1e-4 m2/s2
    cloud = Cloud("water_ice", law=law, **common)
    assert cloud.delta == pytest.approx(0.5, rel=1e-12)
    tau = np.array([0.0, 1.0, 10.0, 100.0])
    a2, temp = cloud.predict(tau * cloud.tau_c0)
    ev = evolve_mixture(tau, 0.5, [1.0, 2.0], [0.8, 0.2], law=law)
    np.testing.assert_allclose(temp.to_value("m2/s2"),
                               1e-4 * ev.u * np.array([[1.0], [1 / 8]]), rtol=1e-6)
    np.testing.assert_allclose(a2.value, ev.a2, atol=1e-8)
    summary = cloud.summary()
    assert summary["law"]["kind"] == "exponential" and summary["number_fraction"] == [0.8, 0.2]
    _, t_const = Cloud("water_ice", law=Constant(0.8), **common).predict(tau * cloud.tau_c0)
    _, t_visco = Cloud("water_ice", **common).predict(tau * cloud.tau_c0)
    assert np.max(np.abs(t_const[:, -1] / t_visco[:, -1] - 1)) > 0.5


def test_a_polydisperse_scene_with_a_law_and_its_scale_implies_delta(tmp_path):
    """[material] law with its v_c, [cloud] size_classes and initial_temperature: the scene's
    implied delta is the law's delta_eff of class 0 at T0."""
    path = _scene(tmp_path, '{ kind = "exponential", eps0 = 0.9, v_c = "0.32 m/s" }')
    path.write_text(path.read_text().replace('number_density = "1e-3 m-3"',
                                             'number_density = "1e-3 m-3"\n'
                                             'initial_temperature = "1e-4 m2/s2"'))
    sc = load_scene(path)
    assert sc.law.scale_given
    assert sc.cloud["delta"] == pytest.approx(0.5, rel=1e-9)
