"""The compiled log posterior of the table model against the numpy reference path."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from granular_dating.inference.fastlike import fused_table
from granular_dating.inference.likelihood import DataArrays, LogPosterior, make_space
from granular_dating.inference.priors import LogUniform, Normal, PriorSet, Uniform
from granular_dating.kinetics import evolve
from granular_dating.observations import Observations

TRUE = {"impact_time": -3.0, "delta": 0.05, "tau_c0": 0.02, "initial_temperature": 5.0}


def _obs(*, cov: bool = False, temperature: bool = True, n: int = 12) -> Observations:
    t = np.linspace(0.0, 30.0, n)
    ev = evolve((t - TRUE["impact_time"]) / TRUE["tau_c0"], TRUE["delta"], "sonine2")
    rng = np.random.default_rng(1)
    a2e = np.full(n, 0.001)
    a2 = ev.a2 + a2e * rng.standard_normal(n)
    T = ev.u * TRUE["initial_temperature"]
    Te = 0.02 * T
    T = T + Te * rng.standard_normal(n)
    a2[3] = a2e[3] = np.nan  # one epoch without a2
    T[min(5, n - 1)] = Te[min(5, n - 1)] = np.nan  # one without T
    c = None
    if cov:
        c = np.zeros((n, 2, 2))
        c[:, 0, 0] = a2e**2
        c[:, 1, 1] = Te**2
        c[:, 0, 1] = c[:, 1, 0] = -0.4 * a2e * Te
    if not temperature:
        T = np.full(n, np.nan)
        Te = np.full(n, np.nan)
    return Observations(time=t, a2=a2, a2_err=a2e, temperature=T, temperature_err=Te,
                        time_unit="d", temperature_unit="m2 / s2", cov=c)


def _priors(*, t0: str = "loguniform", delta_low: float = 1e-3, tau_low: float = 1e-3
            ) -> PriorSet:
    pri = {
        "impact_time": Uniform(-50.0, 0.0, unit="d", name="impact_time"),
        "delta": LogUniform(delta_low, 0.3, unit="", name="delta"),
        "tau_c0": LogUniform(tau_low, 10.0, unit="d", name="tau_c0"),
    }
    if t0 == "loguniform":
        pri["initial_temperature"] = LogUniform(0.1, 100.0, unit="m2 / s2",
                                                name="initial_temperature")
    elif t0 == "normal":
        pri["initial_temperature"] = Normal(5.0, 2.0, unit="m2 / s2",
                                            name="initial_temperature")
    return PriorSet(pri)


def _post(obs: Observations, priors: PriorSet, *, origin: bool, log_age: bool = False
          ) -> LogPosterior:
    space = make_space(priors, origin=origin)
    if log_age:
        space = space.with_origin(origin, float(obs.time[0]))
    return LogPosterior(space, DataArrays.from_observations(obs), "table", {"base": "sonine2"})


def _walkers(lp: LogPosterior, n: int = 600, seed: int = 0) -> np.ndarray:
    """Prior draws, draws near the truth, and a few pathological points."""
    rng = np.random.default_rng(seed)
    prior = lp.space.sample_prior(rng, n)
    near = lp.space.from_physical({k: np.full(n, v) for k, v in TRUE.items()
                                   if k in lp.space.names})
    near = near + 0.05 * rng.standard_normal(near.shape)
    bad = np.array(near[:6])
    bad[0, 0] = np.nan
    bad[1, 1] = np.inf
    bad[2, 1] = 800.0  # exp overflows
    bad[3, 2] = -800.0  # tau_c0 underflows to 0
    bad[4, 0] = 1e300
    bad[5, 1] = np.log(0.31)  # above the prior and the table
    return np.concatenate([prior, near, bad])


def _compare(lp: LogPosterior, theta: np.ndarray) -> None:
    fast = lp.log_prob(theta)
    ref = lp.log_prob_numpy(theta)
    assert not np.any(np.isnan(fast))
    np.testing.assert_array_equal(np.isfinite(fast), np.isfinite(ref))
    fin = np.isfinite(ref)
    assert fin.sum() > 100
    np.testing.assert_allclose(fast[fin], ref[fin], rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("log_age", [False, True])
@pytest.mark.parametrize("origin", [False, True])
@pytest.mark.parametrize("cov", [False, True])
def test_equals_the_numpy_path(origin, cov, log_age):
    lp = _post(_obs(cov=cov), _priors(), origin=origin, log_age=log_age)
    assert lp._fused is not None and lp._fused.prior_in_kernel
    _compare(lp, _walkers(lp))


def test_log_age_variables_keep_the_density_of_the_impact_time():
    """The log-age density is the impact-time density times the Jacobian t_1 - x."""
    obs = _obs()
    plain = _post(obs, _priors(), origin=False)
    la = _post(obs, _priors(), origin=False, log_age=True)
    th = plain.space.sample_prior(np.random.default_rng(4), 200)
    v = la.space.from_physical(plain.space.to_physical(th))
    ok = np.isfinite(plain.log_prob(th))
    age = float(obs.time[0]) - th[:, 0]
    np.testing.assert_allclose(la.log_prob(v)[ok], plain.log_prob(th)[ok] + np.log(age[ok]),
                               rtol=1e-12, atol=1e-9)


def test_restricted_impact_range_and_a2_only():
    lp = _post(_obs(temperature=False), _priors(t0="none"), origin=True)
    assert lp._fused is not None
    _compare(lp.restricted((-10.0, -1.0)), _walkers(lp))


def test_a_non_flat_prior_is_evaluated_by_numpy_first():
    lp = _post(_obs(), _priors(t0="normal"), origin=True)
    assert lp._fused is not None and not lp._fused.prior_in_kernel
    _compare(lp, _walkers(lp))


def test_walkers_outside_the_table_take_the_ode():
    """delta below the table's grid (1e-5) and times beyond 1e12 tau_c(0) are not
    extrapolated: those walkers are solved by the base model (the numpy path)."""
    lp = _post(_obs(n=4), _priors(delta_low=1e-7, tau_low=1e-12), origin=False)
    theta = lp.space.from_physical({
        "impact_time": np.array([-3.0, -3.0, -3.0, -40.0]),
        "delta": np.array([3e-6, 0.05, 2e-5, 0.05]),
        "tau_c0": np.array([0.02, 0.02, 0.02, 1e-11]),  # last: t ~ 4e12 tau_c(0)
        "initial_temperature": np.full(4, 5.0),
    })
    fast = lp.log_prob(theta)
    ref = lp.log_prob_numpy(theta)
    assert np.all(np.isfinite(ref))
    np.testing.assert_allclose(fast, ref, rtol=1e-12)


def test_only_the_table_model_with_temperatures_and_t0_is_fused():
    obs = _obs()
    assert LogPosterior(make_space(_priors()), DataArrays.from_observations(obs),
                        "linear")._fused is None
    no_t0 = LogPosterior(make_space(_priors(t0="none")), DataArrays.from_observations(obs),
                         "table", {"base": "sonine2"})
    assert fused_table(no_t0) is None  # T measured but T0 not sampled: numpy (-inf) path
    th = no_t0.space.sample_prior(np.random.default_rng(0), 20)
    assert np.all(no_t0.log_prob(th) == -np.inf)


def test_pickles_without_the_compiled_arrays():
    lp = _post(_obs(), _priors(), origin=True)
    theta = _walkers(lp, n=50)
    before = lp.log_prob(theta)
    blob = pickle.dumps(lp)
    assert len(blob) < 50_000  # the 6 MB table is not in it
    again = pickle.loads(blob)
    np.testing.assert_array_equal(again.log_prob(theta), before)


def test_a_bad_model_option_is_refused_before_the_fit():
    """An unknown table base or option: a clear error from build_logpost (the likelihood
    itself would only see -inf everywhere)."""
    from granular_dating.base.validation import InputError
    from granular_dating.inference.sampling import build_logpost

    lp = LogPosterior(make_space(_priors()), DataArrays.from_observations(_obs()), "table",
                      {"base": "nonsense"}, delta_range=(0.0, 0.3))
    assert lp._fused is None
    with pytest.raises(InputError, match="base must be one of"):
        build_logpost(_obs(), _priors(), model="table", model_options={"base": "nonsense"})
    with pytest.raises(InputError, match="takes no option 'rtol'"):
        build_logpost(_obs(), _priors(), model="table", model_options={"rtol": 1e-3})
