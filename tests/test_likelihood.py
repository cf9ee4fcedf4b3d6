"""The posterior density of a dating fit (granular_dating.inference.likelihood)."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from scipy import stats
from scipy.integrate import quad

from granular_dating.base.validation import InputError
from granular_dating.inference.likelihood import DataArrays, LogPosterior, make_space
from granular_dating.inference.priors import LogUniform, Normal, PriorSet, Uniform
from granular_dating.kinetics import evolve
from granular_dating.observations import Observations


def _obs(cov: bool = False) -> Observations:
    t = np.array([0.0, 1.0, 2.5, 4.0])
    a2 = np.array([-0.010, -0.012, np.nan, -0.013])
    a2e = np.array([0.002, 0.001, np.nan, 0.002])
    T = np.array([1.0, np.nan, 0.7, 0.6])
    Te = np.array([0.05, np.nan, 0.04, 0.03])
    c = None
    if cov:
        c = np.zeros((4, 2, 2))
        c[:, 0, 0] = a2e**2
        c[:, 1, 1] = Te**2
        c[:, 0, 1] = c[:, 1, 0] = 0.6 * a2e * Te
        c[np.isnan(c)] = 0.0
    return Observations(time=t, a2=a2, a2_err=a2e, temperature=T, temperature_err=Te,
                        time_unit="yr", temperature_unit="m2 / s2", cov=c)


def _priors() -> PriorSet:
    return PriorSet({
        "impact_time": Uniform(-50.0, 0.0, unit="yr", name="impact_time"),
        "delta": LogUniform(1e-3, 0.3, unit="", name="delta"),
        "tau_c0": LogUniform(1e-3, 10.0, unit="yr", name="tau_c0"),
        "initial_temperature": LogUniform(0.1, 100.0, unit="m2 / s2",
                                          name="initial_temperature"),
    })


def _post(cov: bool = False) -> LogPosterior:
    obs = _obs(cov)
    return LogPosterior(make_space(_priors()), DataArrays.from_observations(obs), "linear")


PAR = {"impact_time": -3.0, "delta": 0.05, "tau_c0": 0.02, "initial_temperature": 5.0}


def _independent_loglike(obs: Observations, par: dict, cov: bool) -> float:
    """Log likelihood written out independently with scipy.stats and kinetics.evolve."""
    tau = (obs.time - par["impact_time"]) / par["tau_c0"]
    ev = evolve(tau, par["delta"], model="linear", accelerate=False)
    T = ev.u * par["initial_temperature"]
    ll = 0.0
    for k in range(obs.time.size):
        ha, ht = np.isfinite(obs.a2[k]), np.isfinite(obs.temperature[k])
        if cov and ha and ht:
            ll += stats.multivariate_normal(mean=[ev.a2[k], T[k]], cov=obs.cov[k]).logpdf(
                [obs.a2[k], obs.temperature[k]])
            continue
        if ha:
            ll += stats.norm(ev.a2[k], obs.a2_err[k]).logpdf(obs.a2[k])
        if ht:
            ll += stats.norm(T[k], obs.temperature_err[k]).logpdf(obs.temperature[k])
    return ll


def _independent_logprior(par: dict) -> float:
    """Prior density of the sampling variables (t_i, ln delta, ln tau_c0, ln T0) by hand."""
    lp = -np.log(50.0)
    lp += -np.log(np.log(0.3 / 1e-3))  # loguniform -> uniform in ln delta
    lp += -np.log(np.log(10.0 / 1e-3))
    lp += -np.log(np.log(100.0 / 0.1))
    return lp


@pytest.mark.parametrize("cov", [False, True])
def test_log_posterior_matches_independent_formula(cov):
    post = _post(cov)
    theta = post.space.from_physical(PAR)
    expected = _independent_loglike(_obs(cov), PAR, cov) + _independent_logprior(PAR)
    assert post(theta) == pytest.approx(expected, rel=1e-10, abs=1e-9)


def test_vectorised_equals_loop_and_pickles():
    post = _post(True)
    rng = np.random.default_rng(1)
    theta = post.space.sample_prior(rng, 40)
    vec = post(theta)
    loop = np.array([post(th) for th in theta])
    np.testing.assert_array_equal(vec, loop)
    clone = pickle.loads(pickle.dumps(post))
    np.testing.assert_array_equal(clone(theta), vec)
    assert not np.any(np.isnan(vec))


def test_outside_support_is_minus_inf_never_nan():
    post = _post()
    sp = post.space
    base = dict(PAR)
    after = dict(base, impact_time=0.5)  # impact after the first epoch
    outside_prior = dict(base, impact_time=-60.0)
    big_delta = dict(base, delta=0.6)  # outside the model domain (0, 0.5) and the prior
    theta = sp.from_physical({k: np.array([base[k], after[k], outside_prior[k], big_delta[k]])
                              for k in base})
    lp = post(theta)
    assert np.isfinite(lp[0])
    assert np.all(lp[1:] == -np.inf)
    bad = np.array([[np.nan, 0.0, 0.0, 0.0], [0.0, np.inf, 0.0, 0.0], [-1.0, -3, 1e300, 0.0]])
    out = post(bad)
    assert np.all(out == -np.inf)


def test_impact_at_first_epoch_is_allowed():
    """t_i = first epoch gives a2 = 0 there (Maxwellian at the impact), a finite density."""
    post = _post()
    th = post.space.from_physical(dict(PAR, impact_time=0.0))
    assert np.isfinite(post(th))


def test_restricted_density_is_the_same_inside_and_minus_inf_outside():
    post = _post()
    r = post.restricted((-10.0, -2.0))
    th_in = post.space.from_physical(dict(PAR, impact_time=-3.0))
    th_out = post.space.from_physical(dict(PAR, impact_time=-1.0))
    assert r(th_in) == post(th_in)
    assert r(th_out) == -np.inf and np.isfinite(post(th_out))


def test_log_prior_of_sampling_variables_is_normalised():
    """The Jacobian: the density of ln(x) for a loguniform / normal x integrates to 1."""
    priors = PriorSet({
        "impact_time": Uniform(-5.0, 0.0, unit="yr", name="impact_time"),
        "delta": LogUniform(1e-3, 0.3, unit="", name="delta"),
        "tau_c0": Normal(2.0, 0.3, unit="yr", name="tau_c0"),
    })
    sp = make_space(priors)

    def marginal(j, y):
        th = sp.from_physical({"impact_time": -1.0, "delta": 0.01, "tau_c0": 2.0})
        th = np.array(th, dtype=float)
        th[j] = y
        # the prior is a product: subtract the other two factors' log density
        ref = np.array(th)
        return np.exp(sp.log_prior(th)[0] - _others(sp, ref, j))

    def _others(sp, th, j):
        total = 0.0
        for i, (p, lg) in enumerate(zip(sp.priors, sp.log_scale, strict=True)):
            if i == j:
                continue
            x = np.exp(th[i]) if lg else th[i]
            total += float(p.logpdf(x)) + (th[i] if lg else 0.0)
        return total

    assert quad(lambda y: marginal(1, y), np.log(1e-3), np.log(0.3))[0] == pytest.approx(1.0)
    assert quad(lambda y: marginal(2, y), np.log(0.5), np.log(5.0), limit=200)[0] == \
        pytest.approx(1.0, abs=1e-6)


def test_make_space_needs_the_core_parameters():
    with pytest.raises(InputError, match="tau_c0"):
        make_space(PriorSet({"impact_time": Uniform(-1.0, 0.0, unit="yr", name="impact_time"),
                             "delta": LogUniform(1e-3, 0.3, unit="", name="delta")}))
