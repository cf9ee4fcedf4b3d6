"""Property-based tests of the posterior density (:mod:`granular_dating.inference.likelihood`).

For random observations (1-8 epochs, a2 and/or temperature, gaps), random priors and any
sampling-variable vector (finite, huge, infinite or NaN), ``LogPosterior`` returns a value
that is finite or ``-inf`` - never NaN, never an exception; vectorised and row-by-row
evaluations agree; and inside the support the value equals the Gaussian log likelihood
plus the log prior written out independently (``kinetics.evolve`` + ``scipy.stats``).

``scripts/fuzz.py`` multiplies ``max_examples`` by ``GD_FUZZ_SCALE``.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy import stats

from granular_dating.inference.likelihood import DataArrays, LogPosterior, make_space
from granular_dating.inference.priors import LogUniform, PriorSet, Uniform
from granular_dating.kinetics import T_MAX, evolve
from granular_dating.observations import Observations

SCALE = int(os.environ.get("GD_FUZZ_SCALE", "1"))
MODELS = ["linear", "table"]


@st.composite
def observations(draw):
    n = draw(st.integers(min_value=1, max_value=8))
    gaps = draw(hnp.arrays(np.float64, n, elements=st.floats(0.01, 10.0)))
    t0 = draw(st.floats(-1e3, 1e3))
    time = t0 + np.cumsum(gaps)
    kind = draw(st.sampled_from(["a2", "T", "both"]))
    a2 = draw(hnp.arrays(np.float64, n, elements=st.floats(-0.3, 0.3)))
    a2e = draw(hnp.arrays(np.float64, n, elements=st.floats(1e-5, 0.1)))
    T = draw(hnp.arrays(np.float64, n, elements=st.floats(1e-6, 1e3)))
    Te = T * draw(hnp.arrays(np.float64, n, elements=st.floats(1e-4, 0.5)))
    mask_a = np.ones(n, bool) if kind != "T" else np.zeros(n, bool)
    mask_t = np.ones(n, bool) if kind != "a2" else np.zeros(n, bool)
    if kind == "both" and n > 1:  # some gaps, but every epoch keeps one measurement
        drop = draw(hnp.arrays(np.bool_, n))
        mask_a &= ~drop
    nan = np.nan
    return Observations(
        time=time,
        a2=np.where(mask_a, a2, nan), a2_err=np.where(mask_a, a2e, nan),
        temperature=np.where(mask_t, T, nan), temperature_err=np.where(mask_t, Te, nan),
        time_unit="yr", temperature_unit="m2 / s2",
    )


@st.composite
def posteriors(draw):
    obs = draw(observations())
    first = float(obs.time[0])
    span = draw(st.floats(1e-2, 1e4))
    high = first - draw(st.floats(0.0, 1.0)) * span * 0.5
    d_lo = 10.0 ** draw(st.floats(-8, -2))
    tc_lo = 10.0 ** draw(st.floats(-6, 1))
    pri = {
        "impact_time": Uniform(high - span, high, unit="yr", name="impact_time"),
        # 0.3: the upper end of every model's validated range (the table/sonine2 refuse
        # more; test_one_refused_walker_does_not_poison_the_batch covers (0.3, 0.5])
        "delta": LogUniform(d_lo, min(0.3, d_lo * 10.0 ** draw(st.floats(0.5, 6))), unit="",
                            name="delta"),
        "tau_c0": LogUniform(tc_lo, tc_lo * 10.0 ** draw(st.floats(0.5, 6)), unit="yr",
                             name="tau_c0"),
    }
    if obs.has_temperature:
        tmax = float(np.nanmax(obs.temperature))
        pri["initial_temperature"] = LogUniform(0.5 * tmax, 1e3 * tmax, unit="m2 / s2",
                                                name="initial_temperature")
    model = draw(st.sampled_from(MODELS))
    return obs, PriorSet(pri), LogPosterior(make_space(PriorSet(pri)),
                                            DataArrays.from_observations(obs), model)


any_float = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=60 * SCALE, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(post=posteriors(), data=st.data())
def test_log_posterior_never_nan_never_raises(post, data):
    _, _, lp = post
    d = lp.space.ndim
    theta = data.draw(hnp.arrays(np.float64, (data.draw(st.integers(1, 6)), d),
                                 elements=any_float))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        out = lp(theta)
    assert out.shape == (theta.shape[0],)
    assert not np.any(np.isnan(out))
    assert np.all(np.isfinite(out) | (out == -np.inf))
    # vectorised == one row at a time
    rows = np.array([lp(row) for row in theta])
    np.testing.assert_array_equal(out, rows)


def _independent(obs: Observations, pri: PriorSet, par: dict, model: str) -> float:
    """ln prior (in sampling variables) + Gaussian ln likelihood, written out directly."""
    lp = stats.uniform(pri["impact_time"].low, pri["impact_time"].high
                       - pri["impact_time"].low).logpdf(par["impact_time"])
    for name in ("delta", "tau_c0", "initial_temperature"):
        if name in pri:
            p = pri[name]
            x = par[name]
            # density of ln x under a log-uniform prior: 1/ln(high/low) on its support
            lp += -math.log(math.log(p.high / p.low)) if p.low <= x <= p.high else -math.inf
    tau = (obs.time - par["impact_time"]) / par["tau_c0"]
    ev = evolve(tau, par["delta"], model=model, accelerate=False)  # as the likelihood
    for k in range(obs.time.size):
        if not math.isnan(obs.a2[k]):
            lp += stats.norm(ev.a2[k], obs.a2_err[k]).logpdf(obs.a2[k])
        if not math.isnan(obs.temperature[k]):
            lp += stats.norm(ev.u[k] * par["initial_temperature"],
                             obs.temperature_err[k]).logpdf(obs.temperature[k])
    return float(lp)


@settings(max_examples=40 * SCALE, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(post=posteriors(), q=hnp.arrays(np.float64, 4, elements=st.floats(0.001, 0.999)))
def test_inside_support_equals_independent_formula(post, q):
    obs, pri, lp = post
    par = {name: float(pri[name].ppf(q[i])) for i, name in enumerate(lp.space.names)}
    tau = (obs.time - par["impact_time"]) / par["tau_c0"]
    if np.any(tau > T_MAX) or par["impact_time"] > obs.time[0]:
        return  # outside the model's time domain: -inf is the documented answer
    theta = lp.space.from_physical(par)
    got = lp(theta)
    want = _independent(obs, pri, par, lp.model)
    assert math.isfinite(got)
    assert got == pytest.approx(want, rel=1e-9, abs=1e-6)


@settings(max_examples=30 * SCALE, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(post=posteriors(), after=st.floats(1e-9, 1e6))
def test_impact_after_first_epoch_has_zero_density(post, after):
    obs, pri, lp = post
    par = {name: float(pri[name].ppf(0.5)) for name in lp.space.names}
    par["impact_time"] = float(obs.time[0]) + after
    assert lp(lp.space.from_physical(par)) == -np.inf


def _simple_posterior(model: str) -> LogPosterior:
    obs = Observations(time=np.array([1.0, 2.0, 3.0]), a2=np.array([-0.02, -0.03, -0.03]),
                       a2_err=np.full(3, 0.01), temperature=np.full(3, np.nan),
                       temperature_err=np.full(3, np.nan), time_unit="yr",
                       temperature_unit="m2 / s2")
    pri = PriorSet({
        "impact_time": Uniform(-10.0, 1.0, unit="yr", name="impact_time"),
        "delta": LogUniform(1e-3, 0.5, unit="", name="delta"),
        "tau_c0": LogUniform(0.01, 10.0, unit="yr", name="tau_c0"),
    })
    return LogPosterior(make_space(pri), DataArrays.from_observations(obs), model)


@pytest.mark.parametrize("model", ["linear", "table"])
def test_one_refused_walker_does_not_poison_the_batch(model):
    lp = _simple_posterior(model)
    good = lp.space.from_physical({"impact_time": -1.0, "delta": 0.1, "tau_c0": 1.0})
    edge = lp.space.from_physical({"impact_time": -1.0, "delta": 0.4, "tau_c0": 1.0})
    alone = lp(good)
    assert math.isfinite(alone)
    batch = lp(np.stack([good, edge]))
    # delta = 0.4 is inside the domain of "linear" (0.5) but outside that of the table of
    # "sonine2" (0.3, its base model's range, which LogPosterior takes as its own): the other
    # walker's density must not depend on it, and the edge walker gets what it gets alone
    assert batch[0] == alone
    assert batch[1] == lp(edge)
    assert math.isfinite(batch[1]) == (model == "linear")
    # and a forward model refusing one walker inside a batch refuses it alone
    wide = LogPosterior(lp.space, lp.data, model, delta_range=(0.0, 0.5))
    both = wide(np.stack([good, edge]))
    assert both[0] == alone and (math.isfinite(both[1]) == (model == "linear"))


@settings(max_examples=60 * SCALE, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(post=posteriors(), origin=st.booleans(), data=st.data())
def test_compiled_table_posterior_equals_the_numpy_path(post, origin, data):
    """The fused kernel (granular_dating.inference.fastlike) against the reference numpy path, for
    any observations, priors and sampling-variable vectors (prior draws and arbitrary floats)."""
    _, _, lp = post
    lp = LogPosterior(lp.space.with_origin(origin), lp.data, "table")
    d = lp.space.ndim
    wild = data.draw(hnp.arrays(np.float64, (data.draw(st.integers(1, 6)), d),
                                elements=st.floats(allow_nan=True, allow_infinity=True)))
    seed = data.draw(st.integers(0, 2**32 - 1))
    theta = np.concatenate([wild, lp.space.sample_prior(np.random.default_rng(seed), 8)])
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        fast = lp.log_prob(theta)
    ref = lp.log_prob_numpy(theta)
    np.testing.assert_array_equal(np.isfinite(fast), np.isfinite(ref))
    fin = np.isfinite(ref)
    np.testing.assert_allclose(fast[fin], ref[fin], rtol=1e-11, atol=1e-9)
