"""What the user knows enters the fit: the joint prior of (ln delta, ln tau_c0) from A, n, R.

Truths: the cloud relations of the scene module (``tau_c0_from_grain``, ``Material.A_alpha25``)
evaluated independently of :mod:`granular_dating.inference.known`; a brute-force Monte Carlo
of (A, n) pushed through that map; finite differences; the scene of a basalt ridge made with
``Cloud.predict`` and its injected parameters.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import astropy.units as u
import numpy as np
import pytest

from granular_dating.base.validation import InputError
from granular_dating.cloud import materials
from granular_dating.cloud.scene import Cloud, tau_c0_from_grain
from granular_dating.inference import known
from granular_dating.inference.priors import TruncatedNormal, Uniform
from granular_dating.inference.sampling import build_logpost
from granular_dating.observations import Observations

BASALT = materials.get("basalt")


def _knowledge(a_err=0.3, n_mu=2e-7, n_sig=4e-8, t0_si=1.0, time_s=86400.0):
    k = float(BASALT.alpha(1.0 * u.m).to_value(u.m**-0.5 / u.s**2)) ** 0.4
    a = float(BASALT.dissipative_constant.to_value(u.s))
    return known.GrainKnowledge(
        a_prior=TruncatedNormal(a, a_err * a, low=0.0, unit=u.s),
        n_prior=TruncatedNormal(n_mu, n_sig, low=0.0, unit=u.m**-3),
        k_alpha=k, t0_si=t0_si, time_s=time_s)


@pytest.mark.parametrize("radius", [1e-3, 1.5, 300.0])
def test_alpha_scales_as_one_over_the_radius(radius):
    """delta of the knowledge equals A alpha(R)^(2/5) T0^(1/10) of the material itself."""
    kn = _knowledge()
    a = float(BASALT.dissipative_constant.to_value(u.s))
    t0 = 0.09
    direct = float(BASALT.A_alpha25(radius * u.m).to_value(u.s**0.2 / u.m**0.2)) * t0**0.1
    assert kn.delta(a, t0, radius) == pytest.approx(direct, rel=1e-12)
    assert kn.dissipative_constant(direct, t0, radius) == pytest.approx(a, rel=1e-12)


@pytest.mark.parametrize("eta", [1e-12, 1e-3, 0.1, 0.3, 0.48])
def test_number_density_from_tau_c0_inverts_the_cloud_relation(eta):
    """n from tau_c0 (Newton) recovers the n of tau_c0_from_grain to 1e-12, g2 included."""
    kn = _knowledge()
    radius, t0 = 1.5, 0.09
    sigma = 2 * radius
    n = 6 * eta / (math.pi * sigma**3)
    tau_d = tau_c0_from_grain(sigma, t0, n) / kn.time_s
    eta_got, n_got = kn.packing(tau_d, t0, radius)
    assert n_got == pytest.approx(n, rel=1e-12)
    assert eta_got == pytest.approx(eta, rel=1e-12)
    assert kn.tau_c0(n, t0, radius) == pytest.approx(tau_d, rel=1e-13)


def test_no_gas_has_no_density():
    kn = _knowledge()
    sigma = 3.0
    n = 6 * 0.495 / (math.pi * sigma**3)
    tau_d = tau_c0_from_grain(sigma, 0.09, n) / kn.time_s
    eta, n_got = kn.packing(tau_d, 0.09, 1.5)
    assert np.isnan(n_got) and np.isnan(eta)
    assert kn.log_density(0.045, tau_d, 0.09, 1.5) == -np.inf


@pytest.mark.parametrize("eta", [1e-4, 0.05, 0.35])
def test_jacobian_against_finite_differences(eta):
    """log_density = ln p_A(A) + ln p_n(n) + ln|dA/d ln delta| + ln|dn/d ln tau_c0|, the
    derivatives from central differences of the map (A, n)(ln delta, ln tau_c0)."""
    kn = _knowledge(n_mu=6 * eta / (math.pi * 27.0), n_sig=6 * eta / (math.pi * 27.0) * 0.3)
    radius, t0 = 1.5, 0.2
    n0 = 6 * eta / (math.pi * 27.0)
    ln_tau = math.log(float(kn.tau_c0(n0, t0, radius)))
    ln_delta = math.log(0.05)
    h = 1e-5
    a_p = kn.dissipative_constant(math.exp(ln_delta + h), t0, radius)
    a_m = kn.dissipative_constant(math.exp(ln_delta - h), t0, radius)
    n_p = kn.packing(math.exp(ln_tau + h), t0, radius)[1]
    n_m = kn.packing(math.exp(ln_tau - h), t0, radius)[1]
    da = abs(a_p - a_m) / (2 * h)
    dn = abs(n_p - n_m) / (2 * h)
    a = kn.dissipative_constant(0.05, t0, radius)
    n = kn.packing(math.exp(ln_tau), t0, radius)[1]
    expected = (kn.a_prior.logpdf(a) + kn.n_prior.logpdf(n) + math.log(da) + math.log(dn))
    got = kn.log_density(0.05, math.exp(ln_tau), t0, radius)
    assert got == pytest.approx(float(expected), abs=1e-7)
    if eta > 0.1:  # g2 matters: the Jacobian is not the dilute n
        assert dn < 0.8 * n


def test_joint_density_against_monte_carlo():
    """A histogram of (A, n) prior draws pushed through the cloud relations (tau_c0_from_grain,
    Material.A_alpha25) in (ln delta, ln tau_c0) at fixed T0 and R matches the density."""
    radius, t0 = 1.5, 0.09
    sigma = 2 * radius
    n_mu = 6 * 0.2 / (math.pi * sigma**3)  # dense: g2 ~ 1.6 varies over the draws
    kn = _knowledge(a_err=0.3, n_mu=n_mu, n_sig=0.25 * n_mu)
    rng = np.random.default_rng(7)
    size = 400_000
    a = kn.a_prior.sample(rng, size)
    n = kn.n_prior.sample(rng, size)
    a25 = float(BASALT.A_alpha25(radius * u.m).to_value(u.s**0.2 / u.m**0.2)) / \
        float(BASALT.dissipative_constant.to_value(u.s))
    eta = math.pi * n * sigma**3 / 6
    keep = eta < 0.49
    x = np.log(a[keep] * a25 * t0**0.1)
    y = np.log(tau_c0_from_grain(sigma, t0, n[keep]) / kn.time_s)
    bx = np.quantile(x, [0.02, 0.98])
    by = np.quantile(y, [0.02, 0.98])
    ex = np.linspace(*bx, 13)
    ey = np.linspace(*by, 13)
    counts, _, _ = np.histogram2d(x, y, bins=[ex, ey])
    # expected counts: the density integrated over each bin (5 x 5 midpoints)
    sub = 5
    fx = (np.arange(sub) + 0.5) / sub
    gx = (ex[:-1, None] + np.diff(ex)[:, None] * fx).ravel()
    gy = (ey[:-1, None] + np.diff(ey)[:, None] * fx).ravel()
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    dens = np.exp(kn.log_density(np.exp(X), np.exp(Y), t0, radius))
    cell = np.diff(ex)[0] * np.diff(ey)[0] / sub**2
    expected = dens.reshape(12, sub, 12, sub).sum(axis=(1, 3)) * cell * size
    ok = expected > 50
    z = (counts[ok] - expected[ok]) / np.sqrt(expected[ok])
    assert ok.sum() > 40
    assert np.max(np.abs(z)) < 5
    assert np.mean(z**2) < 2.0


def test_space_samples_its_joint_prior():
    """ParameterSpace.sample_prior draws (delta, tau_c0) through A and n: their implied A
    and n follow the priors."""
    obs = _ridge_obs(seed=2)
    lp, info, pri, _, _ = build_logpost(
        obs, number_density=2e-7 / u.m**3, number_density_err=1e-8 / u.m**3,
        knowledge=_fit_knowledge())
    space = lp.space
    assert space.names[-1] == "grain_radius" and space.joint_prior
    draws = space.sample_prior(np.random.default_rng(1), 20000)
    par = space.to_physical(draws)
    q = space.known.quantities(par)
    a0 = float(BASALT.dissipative_constant.to_value(u.s))
    assert np.median(q["number_density"]) == pytest.approx(2e-7, rel=0.01)
    assert np.std(q["number_density"]) == pytest.approx(1e-8, rel=0.05)
    assert np.median(q["grain_radius"]) == pytest.approx(1.5, rel=0.01)
    assert np.median(q["dissipative_constant"]) == pytest.approx(a0, rel=0.03)
    assert np.all(np.isfinite(space.log_prior(draws)))
    assert info["grain"]["grain_radius"]["role"] == "given"
    assert info["grain"]["initial_temperature"]["role"] == "inferred"


def test_without_the_density_it_is_inferred():
    lp, info, pri, _, _ = build_logpost(_ridge_obs(seed=2), knowledge=_fit_knowledge())
    assert info["grain"]["number_density"]["role"] == "inferred"
    assert pri["number_density"].support == known.N_DEFAULT_RANGE


@pytest.mark.parametrize("change, match", [
    ({"grain_radius_err": None}, "grain_radius_err"),
    ({"material": None}, "material"),
    ({"material": materials.get("forsterite")}, "dissipative constant"),
    ({"A_err": "-1 s"}, "A_err"),
])
def test_bad_knowledge_is_refused(change, match):
    with pytest.raises(InputError, match=match):
        build_logpost(_ridge_obs(seed=2), knowledge={**_fit_knowledge(), **change})


def test_a_delta_prior_with_a_radius_is_refused():
    priors = {"delta": Uniform(0.01, 0.2, name="delta")}
    with pytest.raises(InputError, match="delta follows from the grain radius"):
        build_logpost(_ridge_obs(seed=2), priors, knowledge=_fit_knowledge())


def test_a_density_without_its_error_is_refused():
    with pytest.raises(InputError, match="number_density_err"):
        build_logpost(_ridge_obs(seed=2), number_density=2e-7 / u.m**3,
                      knowledge=_fit_knowledge())


def _fit_knowledge():
    return {"material": BASALT, "grain_radius": 1.5 * u.m, "grain_radius_err": 0.075 * u.m,
            "A_err": None}


def _ridge_obs(seed: int) -> Observations:
    """Basalt boulders: R = 1.5 m, n = 2e-7 m-3, 1-D dispersion 0.3 m/s (T0 = 0.09 m2/s2),
    impact 11 d before the first of 31 epochs over 90 d, a2 error 1e-3, T error 1 %."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cloud = Cloud("basalt", 1.5 * u.m, 2e-7 / u.m**3, (0.3 * u.m / u.s) ** 2)
        t = np.linspace(0.0, 90.0, 31)
        a2, temp = cloud.predict((t + 11.0) * u.d)
    a2 = np.asarray(a2.value, dtype=float)
    temp = temp.to_value(u.m**2 / u.s**2)
    rng = np.random.default_rng(seed)
    te = 0.01 * temp
    return Observations(time=t, a2=a2 + 1e-3 * rng.standard_normal(t.size),
                        a2_err=np.full(t.size, 1e-3),
                        temperature=temp + te * rng.standard_normal(t.size),
                        temperature_err=te, time_unit="d", temperature_unit="m2 / s2")


@pytest.mark.slow
def test_ridge_scene_with_radius_density_and_a_is_dated_around_the_truth():
    """The basalt ridge with R and n given to 5 % and A with its preset error: the impact
    time's 90 % interval is finite (the data and the knowledge bound it, far inside the
    default impact prior of 1000 windows) and covers the injected -11 d; R, n and A are
    reported and cover their truths; the grain record says what was given."""
    from granular_dating import fit

    obs = _ridge_obs(seed=1)
    res = fit(obs, seed=3, progress=False, material="basalt", grain_radius=1.5 * u.m,
              grain_radius_err=0.075 * u.m, number_density=2e-7 / u.m**3,
              number_density_err=1e-8 / u.m**3, sampler={"max_steps": 6000})
    s = res.summary()
    p = s["parameters"]
    ti = p["impact_time"]
    assert ti["q05"] <= -11.0 <= ti["q95"]
    assert ti["q05"] > -200.0  # the impact prior reaches -90 000 d
    # a large share of the draws in a window about the truth as wide as the chi2 region of
    # R, n and A exact (docs/dating.md, "What the user knows")
    t = res.draws("impact_time")
    assert np.mean((t >= -16.7) & (t <= -9.1)) > 0.3
    a0 = float(BASALT.dissipative_constant.to_value(u.s))
    for name, truth in (("grain_radius", 1.5), ("number_density", 2e-7),
                        ("dissipative_constant", a0), ("delta", 0.04525), ("tau_c0", 3.023)):
        assert p[name]["q05"] <= truth <= p[name]["q95"], name
    assert p["grain_radius"]["unit"] == "m" and p["dissipative_constant"]["unit"] == "s"
    assert s["sampled_parameters"][-1] == "grain_radius"
    grain = s["grain"]
    assert {k: grain[k]["role"] for k in ("grain_radius", "number_density",
                                          "dissipative_constant", "initial_temperature")} == {
        "grain_radius": "given", "number_density": "given", "dissipative_constant": "given",
        "initial_temperature": "inferred"}
    assert grain["dissipative_constant"]["error"] == pytest.approx(
        BASALT.A_err.to_value(u.s))


@pytest.mark.slow
def test_the_known_radius_ridge_converges_and_is_bounded_by_the_t0_prior():
    """R and n given to 5 %, A with its preset error (docs/dating.md, "What the user knows",
    the table's second row), default sampler: converged within the default cap with no
    walker re-seeded or lagging, and the verdict is "bounded": the young end is the data's,
    the old end the upper bound of the T0 prior (at fixed A, n and R, tau_0 ~ T0^(-3/5) and
    a hotter, older cloud of the same grains looks the same late), named in the statement;
    the one-sided bound holds the injected age of 11 d."""
    from granular_dating import fit
    from granular_dating.inference.sampling import MAX_STEPS

    res = fit(_ridge_obs(seed=1), seed=3, progress=False, material="basalt",
              grain_radius=1.5 * u.m, grain_radius_err=0.075 * u.m,
              number_density=2e-7 / u.m**3, number_density_err=1e-8 / u.m**3)
    s = res.summary()
    conv = s["convergence"]
    assert conv["converged"], conv["warnings"]
    assert conv["repaired_walkers"] == 0
    assert all(m["n_draws_below"] == 0 and m["max_abs_median_z"] <= 2.576
               for m in conv["modes"])
    assert all(m["diagnostics"]["steps"] < MAX_STEPS for m in s["modes"] if m["sampled"])
    d = s["dating"]
    assert d["verdict"] == "bounded"
    assert d["set_by_prior"]["late"] == []
    t0_high = u.Quantity(s["priors"]["initial_temperature"]["high"]).to_value(u.m**2 / u.s**2)
    early = [e for e in d["set_by_prior"]["early"] if e["parameter"] == "initial_temperature"]
    assert early and all(e["side"] == "upper" for e in early)
    assert all(e["bound"] == pytest.approx(t0_high) for e in early)
    assert "initial_temperature" in d["statement"] and "upper bound" in d["statement"]
    assert d["age_interval"][0] < 11.0  # "at least X before the first epoch" holds the truth


@pytest.mark.slow
def test_a_scene_with_grain_radius_err_samples_the_radius(tmp_path):
    """[cloud] grain_radius with grain_radius_err and [material] A_err reach the fit: the
    radius is a column, A's prior has the scene's error (a short run: the wiring only)."""
    from granular_dating import fit
    from granular_dating.observations import write_csv

    write_csv(_ridge_obs(seed=4), tmp_path / "obs.csv")
    (tmp_path / "scene.toml").write_text(
        '[material]\npreset = "basalt"\nA_err = "2e-5 s"\n'
        '[cloud]\ngrain_radius = "1.5 m"\ngrain_radius_err = "0.075 m"\n'
        'number_density = "2e-7 m-3"\nnumber_density_err = "1e-8 m-3"\n'
        '[observations]\nfile = "obs.csv"\ntime_unit = "d"\n'
        '[sampler]\nseed = 2\nnwalkers = 16\nmax_steps = 200\nn_prior_draws = 200\n'
        'n_starts = 4\n')
    res = fit(tmp_path / "scene.toml", progress=False)
    s = res.summary()
    assert s["sampled_parameters"] == ["impact_time", "delta", "tau_c0",
                                       "initial_temperature", "grain_radius"]
    assert s["grain"]["dissipative_constant"]["error"] == pytest.approx(2e-5)
    assert s["grain"]["dissipative_constant"]["source"] == "given in the scene file"
    assert s["material"]["dissipative_constant_err"] == "2e-05 s"
    assert s["grain"]["material"] == s["material"]
    assert s["parameters"]["grain_radius"]["median"] == pytest.approx(1.5, rel=0.2)
    res.save(tmp_path / "out")  # the figures draw the radius's column too
    assert (tmp_path / "out" / "corner.png").is_file()


def test_a_radius_without_its_error_is_refused_by_fit():
    from granular_dating import fit

    with pytest.raises(InputError, match="grain_radius_err"):
        fit(_ridge_obs(seed=2), material="basalt", grain_radius=1.5 * u.m)
    with pytest.raises(InputError, match="material"):
        fit(_ridge_obs(seed=2), grain_radius=1.5 * u.m, grain_radius_err=0.1 * u.m)


def test_the_compiled_posterior_takes_the_joint_prior_from_numpy():
    """With the radius the table's compiled log posterior adds the joint prior computed by
    numpy (prior_in_kernel False) and equals the reference numpy posterior."""
    lp, *_ = build_logpost(_ridge_obs(seed=2), number_density=2e-7 / u.m**3,
                           number_density_err=1e-8 / u.m**3, knowledge=_fit_knowledge())
    fused = lp._fused
    assert lp.model == "table" and fused is not None and not fused.prior_in_kernel
    rng = np.random.default_rng(5)
    theta = lp.space.sample_prior(rng, 400)
    theta[:, 0] = rng.uniform(-60.0, -1.0, theta.shape[0])  # impacts near the window
    got, ref = lp.log_prob(theta), lp.log_prob_numpy(theta)
    fin = np.isfinite(ref)
    assert fin.sum() > 100
    np.testing.assert_array_equal(np.isfinite(got), fin)
    # rtol 1e-8: far in the tail (ln p ~ -1e7) the model-error term subtracts two sums of
    # that size, summed in another order by the compiled kernel
    np.testing.assert_allclose(got[fin], ref[fin], rtol=1e-8, atol=1e-8)
    # and the joint prior is in it: the posterior minus the columns' own priors
    base = replace(lp.space, known=None)
    diff = lp.space.log_prior(theta[fin]) - base.log_prior(theta[fin])
    par = lp.space.to_physical(theta[fin])
    np.testing.assert_allclose(diff, lp.space.known.log_density(
        par["delta"], par["tau_c0"], par["initial_temperature"], par["grain_radius"]),
        rtol=1e-12)


def test_a_restitution_law_with_a_radius_is_refused():
    from granular_dating.physics import laws

    with pytest.raises(InputError, match="drop \\[material\\] law"):
        build_logpost(_ridge_obs(seed=2), model_options={"law": laws.durda2011_granite()},
                      knowledge=_fit_knowledge())
