"""Fitting a cloud with a restitution law of its own (granular_dating.inference.lawfit).

Truths: the injected parameters of clouds made with the law (closure3 with the law's
restitution callable at delta_eff, and the direct simulation); the viscoelastic table, which
a law of viscoelastic shape must reproduce (docs/theory.md, "Restitution laws": the
viscoelastic law is the one-scale law with f(z) = exact(z^(1/5))); the law table's base
model solved at a tighter tolerance on points not used to build it.
"""

from __future__ import annotations

from dataclasses import dataclass

import astropy.units as u
import numpy as np
import pytest

from granular_dating.base.validation import InputError
from granular_dating.fitting import fit
from granular_dating.inference import lawfit, parameters
from granular_dating.inference.priors import LogUniform, Uniform
from granular_dating.kinetics import evolve, lawshape, table
from granular_dating.observations import Observations, sonine_covariance
from granular_dating.physics import laws
from granular_dating.physics.restitution import exact

from ._dating_cases import FAST

#: The frost-ice law of Bridges, Hatzes & Lin (1984).
BRIDGES = laws.bridges1984_frost()
#: A power-law cloud: sqrt(T0) = 1.5 v_c, so delta_eff = 1.5^(1/5) = 1.08 and eps at the
#: thermal speed theta0 = sqrt(2) 1.5 is 0.85 (inside the law's domain; the gas turns
#: elastic as it cools below v_c, which dates it better than a stronger dissipation would).
T0_MM2 = (1.5 * 0.077) ** 2  # mm2/s2 (v_c = 0.077 mm/s)
TRUTH = {"impact_time": -0.5, "tau_c0": 1.5}
SAMPLER = dict(FAST, nwalkers=32, max_steps=2000, check_every=500)
#: The impact within 4 tau_c(0) before the first epoch: early in the cooling a strongly
#: dissipative gas ages like Haff's (an earlier impact is a hotter start), and the default
#: prior over 1000 windows would make the fast chains wander.
IMPACT_PRIOR = Uniform(-6.0, 0.0, unit="d")


def _delta_eff(law, t0_mm2: float = T0_MM2) -> float:
    return law.delta(t0_mm2 * u.mm**2 / u.s**2)


def law_cloud(law=BRIDGES, *, n_grains: float = 1e6, seed: int = 1, t0_mm2: float = T0_MM2,
              times: np.ndarray | None = None) -> Observations:
    """Observations of a cloud of ``law`` (closure3 with the law's restitution callable at
    delta_eff), with the noise of ``n_grains`` measured velocities per epoch."""
    t = np.arange(0.0, 20.1, 1.0) if times is None else times
    tau = (t - TRUTH["impact_time"]) / TRUTH["tau_c0"]
    ev = evolve(tau, _delta_eff(law, t0_mm2), "closure3", restitution=law.restitution())
    temp = ev.u * t0_mm2
    cov = sonine_covariance(ev.a2, temp, n_grains, "3d")
    noise = np.random.default_rng(seed).standard_normal((2, t.size))
    a2_err, t_err = np.sqrt(cov[:, 0, 0]), np.sqrt(cov[:, 1, 1])
    return Observations(time=t, a2=ev.a2 + a2_err * noise[0], a2_err=a2_err,
                        temperature=temp + t_err * noise[1], temperature_err=t_err,
                        time_unit=u.d, temperature_unit=u.Unit("mm2 / s2"))


def _covers(summary: dict, name: str, truth: float) -> None:
    p = summary["parameters"][name]
    assert p["q05"] <= truth <= p["q95"], (name, p["q05"], p["median"], p["q95"], truth)


@pytest.fixture(scope="module")
def sampled_fit():
    """A power-law cloud fitted with its scale sampled (a log-uniform prior over a decade)."""
    vc = BRIDGES.scale.to_value(u.m / u.s)
    priors = {"law_scale": LogUniform(vc / 4, vc * 4, unit="m / s"),
              "impact_time": IMPACT_PRIOR}
    return fit(law_cloud(), priors, law=BRIDGES, seed=4, sampler=SAMPLER)


@pytest.fixture(scope="module")
def fixed_fit():
    """The same cloud fitted with the law's measured scale."""
    return fit(law_cloud(), {"impact_time": IMPACT_PRIOR}, law=BRIDGES, seed=4,
               sampler=SAMPLER)


def test_power_law_posterior_covers_the_injected_impact_time_and_scale(sampled_fit):
    s = sampled_fit.summary()
    assert s["sampled_parameters"] == ["impact_time", "delta", "tau_c0", "initial_temperature"]
    _covers(s, "impact_time", TRUTH["impact_time"])
    _covers(s, "law_scale", BRIDGES.scale.to_value(u.m / u.s))
    _covers(s, "delta", _delta_eff(BRIDGES))
    _covers(s, "initial_temperature", T0_MM2)
    # the scale is measured (where the cooling stops): 90 % within a few per cent, against
    # the prior's factor 16
    p = s["parameters"]["law_scale"]
    assert p["q95"] / p["q05"] < 1.1


def test_summary_reports_the_law_record_and_the_scale_with_its_unit(sampled_fit):
    s = sampled_fit.summary()
    assert s["law"]["record"] == {**BRIDGES.record(), "v_c": "sampled"}
    assert s["law"]["scale"] == "sampled" and s["law"]["parameter"] == "law_scale"
    entry = s["parameters"]["law_scale"]
    assert u.Unit(entry["unit"]) == u.m / u.s
    assert entry["label"] == parameters.PARAMETERS["law_scale"].label
    assert "A_alpha25" not in s["parameters"]  # not this law's parameter
    assert s["law"]["law_scale_prior"]["dist"] == "loguniform"
    assert sampled_fit.data["posterior"]["law_scale"].attrs["unit"] == entry["unit"]
    assert s["model_info"]["label"].startswith("table[closure3|power")
    from granular_dating.commands.fit import summary_lines

    lines = summary_lines(sampled_fit)  # what the command line prints
    assert any(ln.startswith("  law power (exponent = 0.234") and "v_c = sampled" in ln
               and ln.endswith("scale sampled") for ln in lines)
    assert any(ln.split()[:1] == ["law_scale"] and ln.rstrip().endswith("m / s") for ln in lines)


def test_a_fixed_scale_fit_has_one_parameter_fewer_and_covers_the_truth(fixed_fit, sampled_fit):
    s = fixed_fit.summary()
    assert len(s["sampled_parameters"]) == len(sampled_fit.summary()["sampled_parameters"]) - 1
    assert "initial_temperature" not in s["sampled_parameters"]
    assert s["law"]["scale"] == "fixed" and "law_scale" not in s["parameters"]
    assert s["law"]["record"] == BRIDGES.record()  # with its measured v_c
    _covers(s, "impact_time", TRUTH["impact_time"])
    _covers(s, "initial_temperature", T0_MM2)  # derived: T0 = (v_c delta^5)^2
    t0 = fixed_fit.draws("initial_temperature")
    delta = fixed_fit.draws("delta")
    vc_mm = BRIDGES.scale.to_value(u.mm / u.s)
    np.testing.assert_allclose(t0, (vc_mm * delta**5) ** 2, rtol=1e-12)


def test_the_law_table_states_a_bound_that_holds_on_a_fresh_sample():
    tab = table.load("closure3", BRIDGES)
    info = tab.info
    assert info.certified and info.base == "closure3|power"
    lo, hi = info.delta_range
    assert (lo, hi) == lawshape.law_delta_range(BRIDGES, "closure3")
    assert hi > 1.0  # the law's domain reaches beyond the viscoelastic tables' 0.5
    ea2, eu = table.measure_error(tab, "closure3", law=BRIDGES, n_delta=5, n_t=120, seed=17)
    assert ea2 <= info.max_abs_a2_error and eu <= info.max_rel_u_error
    # the edges of the domain, against the base model solved at the tight tolerance
    t = np.geomspace(1e-2, 1e8, 60)
    for d in (lo, hi):
        u_ref, a2_ref = table.reference("closure3", t, np.array([d]), rtol=table.CHECK_RTOL,
                                        law=BRIDGES)
        u_tab, a2_tab = table.solve(t, d, "closure3", law=BRIDGES)
        assert np.max(np.abs(a2_tab - a2_ref[:, 0])) <= info.max_abs_a2_error
        assert np.max(np.abs(u_tab / u_ref[:, 0] - 1)) <= info.max_rel_u_error
    # the same law at another scale is the same table (the scale is its axis)
    assert table.load("closure3", BRIDGES.with_scale(1 * u.m / u.s)) is tab


@dataclass(frozen=True)
class _ViscoShape:
    """``x -> exact(x)``: the viscoelastic law as a one-scale law's restitution callable."""

    def __call__(self, x):
        return exact(np.asarray(x, dtype=float))


@dataclass(frozen=True)
class _ViscoelasticShapedLaw:
    """A one-scale law of viscoelastic shape, ``f(z) = exact(z^(1/5))`` (not the
    ``Viscoelastic`` class, so it takes the law-table path)."""

    v_c: float
    kind = "viscoshape"
    free_scale = True

    @property
    def scale(self):
        return self.v_c * u.m / u.s

    def shape(self, z):
        return exact(np.asarray(z, dtype=float) ** 0.2)

    def restitution(self):
        return _ViscoShape()

    def with_scale(self, v_c):
        return _ViscoelasticShapedLaw(float(u.Quantity(v_c).to_value(u.m / u.s)))

    def record(self):
        return {"kind": self.kind, "v_c": f"{self.v_c!r} m / s"}


def test_a_law_of_viscoelastic_shape_has_the_viscoelastic_table():
    law = _ViscoelasticShapedLaw(1.0)
    mine, ref = table.load("closure3", law), table.load("closure3")
    lo, hi = mine.info.delta_range
    deltas = np.geomspace(lo, min(hi, ref.info.delta_range[1]), 7)
    t = np.tile(np.geomspace(1e-2, 1e9, 80), (deltas.size, 1))
    u1, a1 = table.solve_batch(t, deltas, "closure3", law=law)
    u2, a2 = table.solve_batch(t, deltas, "closure3")
    assert np.max(np.abs(a1 - a2)) <= mine.info.max_abs_a2_error + ref.info.max_abs_a2_error
    assert np.max(np.abs(u1 / u2 - 1)) <= mine.info.max_rel_u_error + ref.info.max_rel_u_error


def test_a_constant_law_is_haffs_case():
    obs = law_cloud(times=np.arange(0.0, 8.1, 2.0))
    setup = lawfit.setup(laws.Constant(0.8), "auto", {}, "fixed")
    assert (setup.model, setup.options, setup.scale) == ("haff", {"epsilon": 0.8}, "none")
    with pytest.raises(InputError, match="Haff"):
        fit(obs, law=laws.Constant(0.8), model="closure3", sampler=SAMPLER)


def test_bad_law_priors_are_refused():
    obs = law_cloud(times=np.arange(0.0, 8.1, 2.0))
    vc = BRIDGES.scale.to_value(u.m / u.s)
    cases = [
        ({"law_scale": Uniform(-1.0, 1.0, unit="m / s")}, {}, "law_scale.*> 0"),
        ({"law_scale": LogUniform(1.0, 2.0, unit="s")}, {}, "law_scale.*speed"),
        ({"law_scale": LogUniform(vc, 2 * vc, unit="m / s"),
          "v_c": LogUniform(vc, 2 * vc, unit="m / s")}, {}, "law_scale or v_c"),
        ({"law_scale": LogUniform(vc, 2 * vc, unit="m / s"),
          "delta": LogUniform(0.5, 1.0)}, {}, "law_scale or on delta"),
        ({"law_scale": LogUniform(vc, 2 * vc, unit="m / s")}, {"law_scale": "fixed"},
         "not sampled"),
        ({}, {"law_scale": "sometimes"}, "law_scale must be one of"),
    ]
    for priors, kw, match in cases:
        with pytest.raises(InputError, match=match):
            fit(obs, priors, law=BRIDGES, sampler=SAMPLER, **kw)
    tab = laws.Tabulated([0.001, 0.01, 0.1] * u.m / u.s, [0.9, 0.8, 0.6])
    with pytest.raises(InputError, match="fixed scale"):
        fit(obs, {"law_scale": LogUniform(0.1, 1.0, unit="m / s")}, law=tab, sampler=SAMPLER)
    with pytest.raises(InputError, match="without a restitution law"):
        fit(obs, {"law_scale": LogUniform(0.1, 1.0, unit="m / s")}, sampler=SAMPLER)
    with pytest.raises(InputError, match="cannot solve"):
        fit(obs, law=BRIDGES, model="sonine2", sampler=SAMPLER)


def test_the_scale_prior_enters_as_the_density_of_ln_delta_given_t0():
    """With delta log-uniform, the joint prior of (ln delta, ln T0) must be the v_c prior
    carried through v_c = sqrt(T0)/delta^5: its draws, mapped to v_c, follow that prior."""
    prior = LogUniform(1e-4, 1e-3, unit="m / s")
    scale = lawfit.LawScale(t0_si=1e-6, prior=prior)
    rng = np.random.default_rng(3)
    ln_d = rng.uniform(np.log(0.02), np.log(2.0), 400_000)
    ln_t = rng.uniform(np.log(1e-3), np.log(1e3), ln_d.size)
    w = np.exp(scale.log_density(np.exp(ln_d), np.exp(ln_t)))
    vc = scale.v_c(np.exp(ln_d), np.exp(ln_t))
    inside = w > 0
    assert np.all((vc[inside] >= 1e-4 * (1 - 1e-12)) & (vc[inside] <= 1e-3 * (1 + 1e-12)))
    # importance-weighted quantiles of ln v_c: uniform on [ln 1e-4, ln 1e-3] (the box of
    # (ln delta, ln T0) holds that whole band of v_c at every T0 in [1e-2, 1]: there
    # -5 ln delta = ln v_c - ln sqrt(T0 t0_si) spans [-2.3, 2.3], inside [-3.5, 19.6])
    core = inside & (ln_t > np.log(1e-2)) & (ln_t < np.log(1.0))
    x = np.log(vc[core])
    order = np.argsort(x)
    cdf = np.cumsum(w[core][order]) / np.sum(w[core])
    for q in (0.1, 0.5, 0.9):
        got = x[order][np.searchsorted(cdf, q)]
        assert got == pytest.approx(np.log(1e-4) + q * np.log(10.0), abs=0.03)


@pytest.mark.slow
def test_fit_of_a_power_law_cloud_made_by_direct_simulation_covers_its_impact_time():
    from granular_dating.simulation import monodisperse as dsmc

    t = np.arange(0.0, 30.1, 2.0)
    tau = (t - TRUTH["impact_time"]) / TRUTH["tau_c0"]
    sim = dsmc.simulate(200_000, tau, law=BRIDGES, initial_temperature=T0_MM2 * u.mm**2 / u.s**2,
                        seed=8, n_runs=4, progress=False)
    # errors no smaller than closure3's deviation from the simulation for this law (about
    # 1e-3 in a2 and 6e-4 in u at this theta0): the fit's model error stays below the noise
    err_a2 = np.maximum(sim.a2_err, 1.5e-3)
    err_u = np.maximum(sim.u_err, 8e-4)
    obs = Observations(time=t, a2=sim.a2, a2_err=err_a2, temperature=sim.u * T0_MM2,
                       temperature_err=err_u * T0_MM2, time_unit=u.d,
                       temperature_unit=u.Unit("mm2 / s2"))
    res = fit(obs, {"impact_time": IMPACT_PRIOR}, law=BRIDGES, seed=2,
              sampler=dict(SAMPLER, max_steps=6000))
    _covers(res.summary(), "impact_time", TRUTH["impact_time"])
    _covers(res.summary(), "initial_temperature", T0_MM2)


def test_a_scene_law_without_its_scale_is_fitted_with_the_scale_sampled(tmp_path):
    from granular_dating.observations import write_csv
    from granular_dating.scenefile import load_scene

    write_csv(law_cloud(times=np.arange(0.0, 10.1, 1.0)), tmp_path / "obs.csv")
    (tmp_path / "scene.toml").write_text("""
[material]
preset = "water_ice"
law = { kind = "power", exponent = 0.234 }
[observations]
file = "obs.csv"
time_unit = "d"
temperature_unit = "mm2 / s2"
[priors]
impact_time = { dist = "uniform", low = "-6 d", high = "0 d" }
v_c = { dist = "loguniform", low = "0.02 mm / s", high = "0.3 mm / s" }
""")
    scene = load_scene(tmp_path / "scene.toml")
    assert not scene.law.scale_given
    res = fit(scene, seed=1, sampler=dict(SAMPLER, max_steps=300, check_every=100))
    s = res.summary()
    assert s["law"]["scale"] == "sampled" and s["law"]["record"]["kind"] == "power"
    assert s["law"]["law_scale_prior"] == {"dist": "loguniform", "low": "2e-05 m / s",
                                           "high": "0.0003 m / s"}
    draws = res.draws("law_scale")
    assert np.all((draws >= 2e-5) & (draws <= 3e-4))  # inside its prior's support
    with pytest.raises(InputError, match=r"\[priors\] v_c.*m / s"):
        (tmp_path / "bad.toml").write_text((tmp_path / "scene.toml").read_text().replace(
            '"0.02 mm / s"', '"0.02 s"').replace('"0.3 mm / s"', '"0.3 s"'))
        load_scene(tmp_path / "bad.toml")


@pytest.mark.parametrize("scale", ["fixed", "sampled"])
def test_the_compiled_likelihood_of_a_law_fit_is_the_numpy_one(scale):
    """The compiled kernel (T0 from delta for a fixed scale; the scale prior's density
    applied by numpy) against the reference numpy path, at draws around the truth."""
    from granular_dating.inference.sampling import build_logpost

    vc = BRIDGES.scale.to_value(u.m / u.s)
    priors = {"impact_time": IMPACT_PRIOR}
    if scale == "sampled":
        priors["law_scale"] = LogUniform(vc / 4, vc * 4, unit="m / s")
    logpost, info, *_ = build_logpost(law_cloud(), priors, model_options={"law": BRIDGES})
    assert logpost.model == "table" and logpost._fused is not None
    assert logpost._fused.prior_in_kernel == (scale == "fixed")
    truth = {"impact_time": TRUTH["impact_time"], "delta": _delta_eff(BRIDGES),
             "tau_c0": TRUTH["tau_c0"], "initial_temperature": T0_MM2}
    centre = logpost.space.from_physical({k: truth[k] for k in logpost.space.names})
    rng = np.random.default_rng(9)
    theta = centre + 0.02 * rng.standard_normal((64, centre.size))
    fast, ref = logpost.log_prob(theta), logpost.log_prob_numpy(theta)
    assert np.sum(np.isfinite(ref)) > 50
    np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-9)


def test_a_fixed_scale_turns_the_t0_prior_into_the_delta_prior():
    """T0 = c delta^10: a log-uniform T0 prior is a log-uniform delta prior, any other is
    carried with its Jacobian (density integrates to 1; quantiles map onto T0's)."""
    from scipy.integrate import quad

    from granular_dating.inference.priors import TruncatedNormal

    c = 3.0
    lu = lawfit.delta_prior_from_t0(LogUniform(0.01, 10.0), c)
    assert isinstance(lu, LogUniform)
    assert lu.support == pytest.approx(((0.01 / c) ** 0.1, (10.0 / c) ** 0.1), rel=1e-14)
    base = TruncatedNormal(2.0, 0.5, low=0.5, high=4.0)
    p = lawfit.delta_prior_from_t0(base, c)
    lo, hi = p.support
    total, _ = quad(lambda d: float(np.exp(p.logpdf(d))), lo, hi, limit=200)
    assert total == pytest.approx(1.0, abs=1e-8)
    q = np.array([0.05, 0.3, 0.5, 0.9])
    np.testing.assert_allclose(c * p.ppf(q) ** 10, base.ppf(q), rtol=1e-12)
    assert p.logpdf(0.5 * lo) == -np.inf
