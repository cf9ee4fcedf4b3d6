"""What a fit says about itself (granular_dating.inference.fitcheck, results.ResultConverter, the
CLI table): goodness of fit, prior edges, the warnings list, scene-file checks like Cloud."""

from __future__ import annotations

import re
import warnings

import astropy.units as u
import numpy as np
import pytest
from scipy import stats

from granular_dating import kinetics, scenefile
from granular_dating.base.validation import InputError
from granular_dating.cloud.scene import Cloud, ValidityWarning
from granular_dating.commands.fit import summary_lines
from granular_dating.fitting import fit
from granular_dating.inference import fitcheck
from granular_dating.inference.priors import LogUniform, from_spec
from granular_dating.inference.sampling import build_logpost, run_fit
from granular_dating.kinetics import evolve
from granular_dating.observations import Observations, read_csv
from granular_dating.outputs.results import build_result
from granular_dating.scenefile import load_scene

from ._dating_cases import FAST, simulate, small_delta_case

TINY = {"nwalkers": 16, "max_steps": 300, "check_every": 100, "n_prior_draws": 300,
        "n_starts": 4, "n_tau": 5.0, "tau_rtol": 0.5, "rhat_max": 1.2, "ess_min": 50.0,
        "progress": False}


# --------------------------------------------------------------------------- goodness of fit
def test_p_values_of_data_the_model_makes_are_uniform():
    """150 data sets drawn from the linear model at known parameters: the best-fit p-values
    are uniform (Kolmogorov-Smirnov), while the chi2 at the truth itself (n_data degrees of
    freedom, not n_data - 4) would not be: so the fit of the 4 parameters is what makes them
    uniform."""
    obs, priors, truth = small_delta_case()
    t = np.asarray(obs.time)
    p_best, p_truth = [], []
    for i in range(150):
        o = simulate(truth, t, a2_err=4e-4, t_rel_err=0.01, rng=np.random.default_rng(100 + i))
        lp = build_logpost(o, priors, model="linear")[0]
        x = lp.space.from_physical(truth)[None, :]
        g = fitcheck.goodness_of_fit(lp, x)
        chi2_truth = float(np.sum(fitcheck.whitened_residuals(lp, x) ** 2))
        assert g["chi2"] <= chi2_truth + 1e-9
        assert g["n_data"] == 18 and g["dof"] == 14
        p_best.append(g["p_value"])
        p_truth.append(stats.chi2.sf(chi2_truth, g["dof"]))
    assert stats.kstest(p_best, "uniform").pvalue > 1e-3
    assert stats.kstest(p_truth, "uniform").pvalue < 1e-3
    # 10 % of the p-values below 0.1, within 3 binomial standard deviations
    assert abs(np.mean(np.array(p_best) < 0.1) - 0.1) < 3 * np.sqrt(0.1 * 0.9 / 150)


def _misfit_observations() -> Observations:
    """a2 = +0.06 ... +0.09 from sonine2 at delta = 0.27 (the default model cannot make it)."""
    t = np.linspace(0.0, 10.0, 11)
    ev = evolve((t + 2.0) / 1.0, 0.27, model="sonine2")
    assert 0.06 < ev.a2.min() and ev.a2.max() < 0.09
    rng = np.random.default_rng(3)
    temp = 4.0 * ev.u
    return Observations(time=t, a2=ev.a2 + 1e-3 * rng.standard_normal(t.size),
                        a2_err=np.full(t.size, 1e-3),
                        temperature=temp * (1 + 0.01 * rng.standard_normal(t.size)),
                        temperature_err=0.01 * temp, time_unit="d",
                        temperature_unit="m2 / s2")


@pytest.fixture(scope="module")
def misfit():
    # data the model cannot make, fitted as the model states them (its error left out)
    return fit(_misfit_observations(), seed=1, sampler=TINY, model_error="ignore")


def test_a_misfit_is_flagged_in_summary_and_cli(misfit):
    s = misfit.summary()
    gof = s["goodness_of_fit"]
    assert gof["p_value"] < fitcheck.MISFIT_P
    assert gof["per_observable"]["a2"]["max_abs_pull"] > 20
    assert any(w.startswith("misfit:") for w in s["warnings"])
    # the prior bound, not the data, holds delta: a prior-edge warning and flag
    assert s["parameters"]["delta"]["prior_edge"] == "lower"
    assert any(w.startswith("prior edge: delta") for w in s["warnings"])
    lines = summary_lines(misfit)
    assert sum(ln.startswith("warning: misfit") for ln in lines) == 1
    assert sum(ln.startswith("warning: ") for ln in lines) == len(s["warnings"])


# --------------------------------------------------------------------------- prior edges
@pytest.mark.parametrize(("draws", "flagged"), [
    (np.abs(np.random.default_rng(1).standard_normal(20000)), True),        # half-normal at 0
    (np.random.default_rng(2).uniform(0, 1, 20000), True),                  # fills the prior
    (np.random.default_rng(3).exponential(1.0, 20000), True),
    (3.0 + np.random.default_rng(4).standard_normal(20000), False),         # 3 sigma inside
    (2.0 + np.random.default_rng(5).standard_normal(20000), False),
])
def test_edge_density_rule(draws, flagged):
    """The rule of docs/dating.md: the density at the bound at least half the mean density
    over the central 90 %."""
    x = draws[draws > 0]
    assert (fitcheck.edge_density(x, 0.0) >= fitcheck.EDGE_DENSITY) is flagged


def test_a_long_tail_that_ends_before_the_bound_does_not_pile_up():
    """A posterior whose tail reaches far but whose density at the bound is zero (an impact
    time 8 d or more before the first epoch, spread over a century) is not at the bound;
    the band of a tenth of the 90 % width would have counted 9 % of its draws near it."""
    x = -(8.0 + np.random.default_rng(6).exponential(40.0, 20000))
    q05, q95 = np.quantile(x, [0.05, 0.95])
    assert np.mean(np.abs(x) <= 0.1 * (q95 - q05)) > 0.05  # the old rule would warn
    assert fitcheck.edge_density(x, 0.0) == 0.0
    # the same tail moved to touch the bound piles up
    assert fitcheck.edge_density(x + 8.0, 0.0) >= fitcheck.EDGE_DENSITY


@pytest.fixture(scope="module")
def good_run():
    obs, priors, _ = small_delta_case()
    st = dict(FAST, max_steps=200, check_every=100, n_prior_draws=100, n_starts=3)
    return run_fit(obs, priors, model="linear", seed=1, settings=st,
                   number_density=100 * u.m**-3)


def test_a_good_fit_pins_no_bound_and_fits(good_run):
    run, pri, obs, nd = good_run
    s = build_result(run, pri, obs, number_density=nd).summary()
    for name in s["sampled_parameters"]:
        assert s["parameters"][name]["prior_edge"] is None, name
    assert not any(w.startswith(("prior edge", "misfit")) for w in s["warnings"])
    assert s["goodness_of_fit"]["p_value"] > fitcheck.MISFIT_P


def test_a_prior_cut_at_the_posterior_is_flagged(good_run):
    """The same fit with the delta prior's lower bound moved to the posterior median."""
    run, pri, obs, nd = good_run
    s0 = build_result(run, pri, obs, number_density=nd).summary()
    lo = s0["parameters"]["delta"]["median"]
    priors = dict(pri, delta=LogUniform(lo, 0.3, name="delta"))
    run2 = run_fit(obs, priors, model="linear", seed=1,
                   settings=dict(FAST, max_steps=200, check_every=100, n_prior_draws=100,
                                 n_starts=3), number_density=100 * u.m**-3)[0]
    s = build_result(run2, priors, obs, number_density=nd).summary()
    assert s["parameters"]["delta"]["prior_edge"] == "lower"
    assert any(w.startswith("prior edge: delta piles up against the lower bound")
               for w in s["warnings"])


# --------------------------------------------------------------------------- warnings list
def test_every_source_of_warnings_ends_in_the_list(good_run, tmp_path):
    run, pri, obs, nd = good_run
    run.warnings.append("mode 0: not converged (a test)")
    run.model_info["warnings"] = ["model choice: a test"]
    try:
        sc = _scene_config(tmp_path, '[material]\npreset = "basalt"\n[cloud]\n'
                           'number_density = "1e-6 m-3"\ngrain_radius = "1 m"\n'
                           'velocity_dispersion = "2 m / s"\n')
        # a number density no gas of grains can have with this tau_c0 and T0
        s = build_result(run, pri, obs, number_density=1e-30, scene_config=sc).summary()
    finally:
        run.warnings.pop()
        del run.model_info["warnings"]
    w = s["warnings"]
    assert "mode 0: not converged (a test)" in w and "model choice: a test" in w
    assert any("exceeds the basalt threshold" in x for x in w)  # the scene's cloud
    assert any(x.startswith("grain size:") for x in w)
    gd = s["parameters"]["grain_diameter"]
    assert gd["median"] is None and "packing fraction" in gd["note"]
    assert s["material"]["name"] == "basalt" and s["cloud"]["grain_radius"] == "1 m"
    assert any("grain_diameter" in ln and "packing fraction" in ln
               for ln in summary_lines(_Wrapped(s)))


class _Wrapped:
    """A result-like object around a summary (for the table printer)."""

    def __init__(self, s):
        self._s = s
        self.data = type("D", (), {"attrs": {}})()

    def summary(self):
        return self._s


def _scene_config(tmp_path, tables: str):
    (tmp_path / "obs.csv").write_text("time,a2,a2_err\n0,-0.01,0.002\n1,-0.012,0.002\n")
    p = tmp_path / "scene.toml"
    p.write_text(tables + '[observations]\nfile = "obs.csv"\ntime_unit = "d"\n')
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return load_scene(p)


# --------------------------------------------------------------------------- scene files
@pytest.mark.parametrize(("material", "needles"), [
    ('preset = "basalat"', ["'basalat'", "known presets: water_ice, basalt"]),
    ('name = "basalt"', ["preset = 'basalt'", "young_modulus"]),
    ('preset = "basalt"\ncolour = "grey"', ["unknown key 'colour'", "allowed: preset"]),
    ('preset = "basalt"\nname = "glass"', ["contradicts preset"]),
])
def test_unknown_material_is_refused_in_one_line(tmp_path, material, needles):
    with pytest.raises(InputError) as err:
        _scene_config(tmp_path, f"[material]\n{material}\n")
    msg = str(err.value)
    assert "\n" not in msg and "[material]" in msg and "scene.toml" in msg
    for n in needles:
        assert n in msg, msg


def test_scene_cloud_checked_like_cloud(tmp_path):
    sc = _scene_config(tmp_path, '[material]\npreset = "water_ice"\n[cloud]\n'
                       'number_density = "1e-4 m-3"\ngrain_radius = "0.5 m"\n'
                       'velocity_dispersion = "5 mm / s"\n')
    with warnings.catch_warnings():
        warnings.simplefilter("error", ValidityWarning)
        cloud = Cloud("water_ice", 0.5 * u.m, 1e-4 * u.m**-3, 5 * u.mm / u.s)
    assert sc.cloud["delta"] == pytest.approx(cloud.delta, rel=1e-12)
    assert sc.warnings == () and sc.record()["material"]["name"] == "water_ice"
    # the same warnings as Cloud for a cloud beyond the ice's measured speeds
    hot = _scene_config(tmp_path, '[material]\npreset = "water_ice"\n[cloud]\n'
                        'number_density = "1e-4 m-3"\ngrain_radius = "0.5 m"\n'
                        'velocity_dispersion = "5 cm / s"\n')
    with pytest.warns(ValidityWarning) as rec:
        Cloud("water_ice", 0.5 * u.m, 1e-4 * u.m**-3, 5 * u.cm / u.s)
    assert list(hot.warnings) == [str(r.message) for r in rec]
    # not a gas: refused, naming the key's table
    with pytest.raises(InputError, match=r"\[cloud\] packing fraction .* not a gas"):
        _scene_config(tmp_path, '[cloud]\nnumber_density = "1 m-3"\ngrain_radius = "1 m"\n')
    with pytest.raises(InputError, match=r"\[cloud\] grain_radius: unit s does not convert"):
        _scene_config(tmp_path, '[cloud]\ngrain_radius = "1 s"\n')


def test_known_models_come_from_kinetics():
    assert scenefile.KNOWN_MODELS == tuple(kinetics.MODELS)


# --------------------------------------------------------------------------- small fixes
def test_a_speed_warning_prints_distinct_numbers():
    """Just above the basalt threshold (1.5 m/s): the two numbers must not both read 1.5."""
    q99 = np.sqrt(-2 * np.log(0.01))
    sigma = 1.5 * (1 + 1e-4) / (q99 * np.sqrt(2))  # 99th-percentile speed = 1.50015 m/s
    with pytest.warns(ValidityWarning) as rec:
        Cloud("basalt", 1 * u.m, 1e-6 * u.m**-3, sigma * u.m / u.s)
    msg = next(str(r.message) for r in rec if "threshold" in str(r.message))
    a, b = (float(x) for x in re.findall(r"speed ([\d.]+) m / s exceeds .* threshold "
                                         r"([\d.]+) m / s", msg)[0])
    assert a > b


def test_a_velocity_unit_for_temperatures_is_refused_clearly(tmp_path):
    (tmp_path / "obs.csv").write_text("time,temperature,temperature_err\n0,1,0.1\n1,0.9,0.1\n")
    p = tmp_path / "scene.toml"
    p.write_text('[observations]\nfile = "obs.csv"\ntime_unit = "d"\n'
                 'temperature_unit = "m / s"\n')
    with pytest.raises(InputError) as err:
        load_scene(p)
    msg = str(err.value)
    assert "temperature_unit: unit m / s does not convert to m2 / s2" in msg
    assert "a velocity is not a temperature" in msg and "T = sigma^2" in msg
    assert "ionizing" not in msg


def test_a_cloud_beyond_the_theory_warns_at_construction():
    from granular_dating.cloud.scene import DELTA_VALID_MAX

    assert DELTA_VALID_MAX == max(m.valid_delta[1] for m in kinetics.MODELS.values())
    with pytest.warns(ValidityWarning, match=rf"delta = 2\.73\d* is outside \(0, "
                                             rf"{DELTA_VALID_MAX:g}\]"):
        c = Cloud("water_ice", 1 * u.cm, 1e-4 * u.m**-3, 5 * u.mm / u.s)
    assert c.delta > 0.3
    with pytest.raises(InputError, match="delta must be in"), warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityWarning)
        c.predict([1.0, 2.0] * u.d)  # as the warning says


def test_one_wording_for_a_unit_of_the_wrong_kind(tmp_path):
    """Observations, the CSV reader, the scene file and the priors: one message."""
    (tmp_path / "obs.csv").write_text("time,a2,a2_err\n0,-0.01,0.002\n")
    needle = "unit kg does not convert to s (need a unit of time)"
    calls = [
        lambda: read_csv(tmp_path / "obs.csv", time_unit="kg"),
        lambda: Observations(time=[0.0], a2=[0.0], a2_err=[1.0], temperature=[np.nan],
                             temperature_err=[np.nan], time_unit="kg",
                             temperature_unit="m2 / s2"),
        lambda: load_scene(_write(tmp_path, '[observations]\nfile = "obs.csv"\n'
                                  'time_unit = "kg"\n')),
        lambda: from_spec("impact_time", {"dist": "uniform", "low": "1 kg", "high": "2 kg"},
                          unit="s"),
    ]
    for call in calls:
        with pytest.raises(InputError) as err:
            call()
        assert needle in str(err.value), str(err.value)


def _write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_a_material_without_A_is_checked_as_far_as_it_goes(tmp_path):
    """forsterite has no dissipative constant: no Cloud (no delta), but the packing fraction
    and the impact speeds (here below its sticking speed) are still checked."""
    sc = _scene_config(tmp_path, '[material]\npreset = "forsterite"\n[cloud]\n'
                       'number_density = "1 m-3"\ngrain_radius = "1 mm"\n'
                       'velocity_dispersion = "1 um / s"\n')
    assert "delta" not in sc.cloud and sc.cloud["packing_fraction"] > 0
    assert len(sc.warnings) == 1 and "below the forsterite sticking speed" in sc.warnings[0]


@pytest.mark.slow
def test_p_values_of_whole_fits_are_uniform():
    """The whole pipeline (best draws + polish): 40 fits of data drawn from the model."""
    obs, priors, truth = small_delta_case()
    t = np.asarray(obs.time)
    st = dict(FAST, max_steps=400, check_every=200, n_prior_draws=200, n_starts=3)
    p = []
    for i in range(40):
        o = simulate(truth, t, a2_err=4e-4, t_rel_err=0.01, rng=np.random.default_rng(500 + i))
        p.append(fit(o, priors, model="linear", seed=i, sampler=st)
                 .summary()["goodness_of_fit"]["p_value"])
    assert stats.kstest(p, "uniform").pvalue > 1e-3


def test_one_scene_reader(tmp_path):
    """scene.load_scene is the deprecated name of textfile.read_scene_table, which both the
    scene files and the packaged clouds read through (one size limit)."""
    from granular_dating.base import textfile
    from granular_dating.cloud import scene

    p = _write(tmp_path, '[material]\npreset = "glass"\n')
    with pytest.warns(DeprecationWarning, match="read_scene_table"):
        assert scene.load_scene(p) == textfile.read_scene_table(p) == {
            "material": {"preset": "glass"}}
    assert scene.MAX_TOML_BYTES is textfile.MAX_TOML_BYTES
    assert not hasattr(scenefile, "MAX_TOML_BYTES")


def test_whitened_residuals_are_the_likelihood():
    """sum r^2 = -2 (ln L - const) at any point: raw-sample observations, whose (a2, T) pairs
    carry a covariance, and observations with independent errors."""
    from granular_dating.observations import from_samples, sample_velocities

    rng = np.random.default_rng(7)
    t = np.array([0.5, 1.0, 2.0, 4.0])
    samples = [sample_velocities(3000, -0.01 * (i + 1), 2.0 / (1 + i), rng=rng)
               for i in range(t.size)]
    raw = from_samples(t, samples, time_unit="d", velocity_unit="m / s")
    csv, priors, _ = small_delta_case()
    assert raw.cov is not None and csv.cov is None
    for o in (raw, csv):
        lp = build_logpost(o, dict(priors), model="linear")[0]
        theta = lp.space.from_physical({"impact_time": np.array([-0.3, -1.0]),
                                        "delta": np.array([0.05, 0.1]),
                                        "tau_c0": np.array([0.2, 0.5]),
                                        "initial_temperature": np.array([3.0, 5.0])})
        r = fitcheck.whitened_residuals(lp, theta)
        loglike = lp.log_likelihood_physical(lp.space.to_physical(theta))
        np.testing.assert_allclose(np.sum(r * r, axis=1),
                                   -2 * (loglike - lp.data.gauss_terms.const), rtol=1e-10)


def test_validity_is_that_of_the_physics_a_table_serves():
    """A fit through ``table[boltzmann]`` is judged by boltzmann's measured range, not by the
    range of the table's default base (sonine2, valid only to delta ~ 0.01)."""
    from granular_dating.kinetics import MODELS

    draws = {"delta": np.full(100, 0.055)}
    lo, hi = MODELS["boltzmann"].valid_delta
    assert lo <= 0.055 <= hi and not MODELS["table"].valid_delta[1] >= 0.055
    assert fitcheck.validity_warnings("table", draws, material=None, temperature_si=None,
                                      coldest_si=None)  # the method alone would warn
    assert fitcheck.validity_warnings("boltzmann", draws, material=None, temperature_si=None,
                                      coldest_si=None) == []


def test_model_error_is_judged_again_over_the_posterior_delta():
    """After a fit the physics error is that over the delta the posterior holds: never more
    than over the prior's range, and the warning names the posterior's range."""
    from granular_dating.kinetics.auto import physics_error

    prior = (1e-3, 0.3)
    wide_a2, wide_u, _ = physics_error("sonine2", prior)
    info = {"model": "sonine2", "delta_range": list(prior), "smallest_a2_error": 1e-6,
            "smallest_temperature_error": 1e-6}
    delta = np.random.default_rng(0).normal(0.01, 0.001, 4000)
    record, msgs = fitcheck.posterior_model_error(info, delta)
    lo, hi = record["delta_range"]
    assert 0.007 < lo < 0.0085 and 0.0115 < hi < 0.013  # the central 99 % of the draws
    assert record["physics_error_a2"] <= wide_a2 and record["physics_error_u"] <= wide_u
    assert len(msgs) == 1 and fitcheck.is_model_error_warning(msgs[0], info)
    assert f"[{lo:.3g}, {hi:.3g}]" in msgs[0]
    # data far coarser than the model's error: nothing to say
    loose = dict(info, smallest_a2_error=1.0, smallest_temperature_error=1.0)
    assert fitcheck.posterior_model_error(loose, delta)[1] == []
    # a model without a measured error, or no delta draws: no record
    assert fitcheck.posterior_model_error(dict(info, model="nonesuch"), delta) == (None, [])
    assert fitcheck.posterior_model_error(info, np.zeros(0)) == (None, [])
