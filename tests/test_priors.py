"""Priors: densities against scipy.stats and quadrature, units, specs, defaults."""

from __future__ import annotations

import math

import astropy.units as u
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate, stats

from granular_dating.base.validation import InputError
from granular_dating.inference.priors import (
    LogUniform,
    Normal,
    PriorSet,
    TruncatedNormal,
    Uniform,
    default_priors,
    from_spec,
)
from granular_dating.observations import Observations

CASES = [
    (Uniform(-3.0, 5.0, unit="yr", name="impact_time"), stats.uniform(-3, 8)),
    (LogUniform(1e-4, 0.3, name="delta"), stats.loguniform(1e-4, 0.3)),
    (Normal(2.0, 0.5, unit="m-3", name="number_density"), stats.norm(2, 0.5)),
    (TruncatedNormal(100.0, 30.0, low=0.0, unit="m-3", name="number_density"),
     stats.truncnorm(-100 / 30, np.inf, loc=100, scale=30)),
    (TruncatedNormal(0.0, 1.0, low=-1.0, high=2.0), stats.truncnorm(-1, 2)),
    (TruncatedNormal(0.0, 1.0, low=12.0, high=13.0), stats.truncnorm(12, 13)),
]


@pytest.mark.parametrize(("prior", "ref"), CASES)
def test_against_scipy(prior, ref):
    lo, hi = prior.support
    q = np.array([0.0, 1e-6, 0.1, 0.5, 0.9, 1 - 1e-6, 1.0])
    np.testing.assert_allclose(prior.ppf(q), ref.ppf(q), rtol=1e-9, atol=1e-12)
    x = ref.ppf(np.linspace(0.01, 0.99, 11))
    np.testing.assert_allclose(prior.logpdf(x), ref.logpdf(x), rtol=1e-9, atol=1e-9)
    # sampling: KS against the reference, reproducible with the seed
    s = prior.sample(np.random.default_rng(1), 5000)
    assert stats.kstest(s, ref.cdf).pvalue > 1e-3
    np.testing.assert_array_equal(s, prior.sample(np.random.default_rng(1), 5000))
    assert np.all((s >= lo) & (s <= hi))


@pytest.mark.parametrize(("prior", "ref"), CASES)
def test_normalised_and_minus_inf_outside(prior, ref):
    lo, hi = prior.support
    a, b = (ref.ppf(1e-12), ref.ppf(1 - 1e-12)) if math.isinf(lo) or math.isinf(hi) else (lo, hi)
    total = integrate.quad(lambda x: math.exp(prior.logpdf(x)), a, b, limit=200)[0]
    assert total == pytest.approx(1.0, abs=1e-8)
    out = prior.logpdf(np.array([np.nan, lo - 1.0, hi + 1.0, -np.inf, np.inf]))
    assert np.all(out == -np.inf)
    assert prior.logpdf(0.5 * (max(a, lo) + min(b, hi))).shape == ()


@settings(max_examples=60, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True))
def test_logpdf_never_nan(x):
    for prior, _ in CASES:
        assert not np.isnan(prior.logpdf(x))


@pytest.mark.parametrize(("prior", "ref"), CASES)
def test_to_dict_round_trip(prior, ref):
    d = prior.to_dict()
    back = from_spec(prior.name, d, unit=prior.unit)
    assert back == prior
    # also without telling the unit: it is read from the strings
    assert from_spec(prior.name, d) == prior


def test_in_unit_transforms_density():
    p = Uniform(-100.0, 0.0, unit="yr", name="impact_time")
    q = p.in_unit("d")
    assert q.support == pytest.approx((-36525.0, 0.0))
    assert q.logpdf(-50 * 365.25) == pytest.approx(p.logpdf(-50.0) - math.log(365.25))
    ln = LogUniform(1e-3, 10.0, unit="yr", name="tau_c0").in_unit("s")
    assert ln.low == pytest.approx((1e-3 * u.yr).to_value(u.s))
    tn = TruncatedNormal(1.0, 0.1, low=0.0, unit="cm-3").in_unit("m-3")
    assert (tn.mu, tn.sigma, tn.low) == pytest.approx((1e6, 1e5, 0.0))
    with pytest.raises(InputError, match="does not convert"):
        p.in_unit("kg")


def test_labels_and_str():
    p = from_spec("impact_time", {"dist": "uniform", "low": "-1 yr", "high": "0 yr"})
    assert p.label == "impact time"
    p = from_spec("delta", {"dist": "loguniform", "low": 1e-3, "high": 0.1, "label": "d"})
    assert p.label == "d" and p.to_dict()["label"] == "d"
    assert "loguniform" in str(p)


SPEC_ERRORS = [
    ({"dist": "gamma", "a": 1}, "unknown prior 'gamma'"),
    ({"low": 0, "high": 1}, "missing key 'dist'"),
    ({"dist": "uniform", "low": "1 yr"}, "missing key 'high'"),
    ({"dist": "uniform", "low": "1 yr", "high": "2 yr", "mu": 3}, "unknown key 'mu'"),
    ({"dist": "uniform", "low": "2 yr", "high": "1 yr"}, "low must be < high"),
    ({"dist": "uniform", "low": "1 yr", "high": "1 yr"}, "low must be < high"),
    ({"dist": "uniform", "low": "1 kg", "high": "2 kg"}, "low: unit kg does not convert"),
    ({"dist": "uniform", "low": "one year", "high": "2 yr"}, "low: 'one year' is not a"),
    ({"dist": "uniform", "low": True, "high": "2 yr"}, "low: must be a number"),
    ({"dist": "uniform", "low": "-inf yr", "high": "2 yr"}, "low: must be finite"),
    ({"dist": "loguniform", "low": 0, "high": 1}, "low > 0"),
    ({"dist": "loguniform", "low": "-1 yr", "high": "1 yr"}, "low > 0"),
    ({"dist": "normal", "mu": 1, "sigma": 0}, "sigma must be > 0"),
    ({"dist": "normal", "mu": 1, "sigma": -2}, "sigma must be > 0"),
    ({"dist": "truncnormal", "mu": 0, "sigma": 1, "low": 3, "high": 2}, "low must be < high"),
    ("uniform", "must be a table"),
]


@pytest.mark.parametrize(("spec", "needle"), SPEC_ERRORS)
def test_spec_errors_name_where(spec, needle):
    where = "scene.toml: [priors] impact_time"
    with pytest.raises(InputError) as err:
        from_spec("impact_time", spec, unit="yr", where=where)
    msg = str(err.value)
    assert msg.startswith(where), msg
    assert needle in msg, msg


def test_truncnormal_deep_in_the_tail():
    """Far in the tail the truncated normal is ~ low + Exponential(rate = a) (Mills ratio):
    median ~ a + ln2/a, mean ~ a + 1/a for a = 50 sigma."""
    p = TruncatedNormal(0.0, 1.0, low=50.0, high=60.0)
    assert p.ppf(0.5) == pytest.approx(50 + math.log(2) / 50, rel=1e-6)
    assert np.mean(p.sample(np.random.default_rng(0), 20000)) == pytest.approx(
        50 + 1 / 50, abs=3e-4)
    total = integrate.quad(lambda x: math.exp(p.logpdf(x)), 50, 51)[0]
    assert total == pytest.approx(1.0, abs=1e-8)


def test_bare_numbers_are_in_the_parameter_unit():
    p = from_spec("impact_time", {"dist": "uniform", "low": -5, "high": "1 d"}, unit="yr")
    assert p.low == -5.0 and p.high == pytest.approx(1 / 365.25)
    assert p.unit == u.yr


def _obs(T=True, t=(10.0, 12.0, 20.0)):
    n = len(t)
    return Observations(np.array(t), np.full(n, -0.01), np.full(n, 0.001),
                        np.linspace(5, 3, n) if T else np.full(n, np.nan),
                        np.full(n, 0.1) if T else np.full(n, np.nan), "yr", "km2/s2")


def test_default_priors():
    ps = default_priors(_obs(), has_number_density=False)
    assert ps.names == ("impact_time", "delta", "tau_c0", "initial_temperature")
    W = 10.0
    it = ps["impact_time"]
    assert it.dist == "uniform" and it.support == (10.0 - 1000 * W, 10.0)  # ends at 1st epoch
    assert it.unit == u.yr
    assert (ps["delta"].low, ps["delta"].high) == (1e-4, 0.3)
    assert (ps["tau_c0"].low, ps["tau_c0"].high) == pytest.approx((1e-5 * W, 1e2 * W))
    T0 = ps["initial_temperature"]
    assert T0.unit == u.km**2 / u.s**2 and T0.low == pytest.approx(2.5)
    # no temperatures: no T0 prior; number density: truncated normal at n >= 0
    ps = default_priors(_obs(T=False), has_number_density=True,
                        number_density=100 * u.cm**-3, number_density_err=10 * u.cm**-3)
    assert ps.names == ("impact_time", "delta", "tau_c0", "number_density")
    nd = ps["number_density"]
    assert (nd.mu, nd.sigma, nd.low) == pytest.approx((1e8, 1e7, 0.0))
    # a number density without error is a fixed input, not a sampled parameter
    ps = default_priors(_obs(), has_number_density=True, number_density=100 * u.m**-3)
    assert "number_density" not in ps
    with pytest.raises(InputError, match="single epoch"):
        default_priors(_obs(t=(1.0,)), has_number_density=False)


def test_prior_set_vectorised():
    ps = default_priors(_obs(), has_number_density=False)
    rng = np.random.default_rng(3)
    theta = ps.sample(rng, 50)
    assert theta.shape == (50, 4)
    lp = ps.logpdf(theta)
    ref = sum(p.logpdf(theta[:, i]) for i, p in enumerate(ps.values()))
    np.testing.assert_allclose(lp, ref)
    assert ps.logpdf(theta[0]).shape == ()
    bad = theta.copy()
    bad[3, 1] = 0.5  # delta outside [1e-4, 0.3]
    assert ps.logpdf(bad)[3] == -np.inf and ps.in_support(bad).sum() == 49
    np.testing.assert_allclose(ps.ppf(np.full((2, 4), 0.5))[0],
                               [p.ppf(0.5) for p in ps.values()])
    assert ps.index("tau_c0") == 2
    assert PriorSet.from_dict(ps.to_dict(), units={k: p.unit for k, p in ps.items()}) == ps
    with pytest.raises(InputError, match="last axis"):
        ps.logpdf(np.zeros(3))
    assert ps.without("delta").names == ("impact_time", "tau_c0", "initial_temperature")
    ps2 = ps.with_prior(LogUniform(1e-3, 0.1, name="delta"))
    assert ps2.names == ps.names and ps2["delta"].low == 1e-3
    with pytest.raises(InputError, match=r"ppf needs q in \[0, 1\]"):
        ps["delta"].ppf(1.5)


def test_unitless_string_is_in_parameter_unit_and_pickle():
    import pickle

    p = from_spec("tau_c0", {"dist": "loguniform", "low": "0.5", "high": "2 yr"}, unit="d")
    assert p.low == 0.5 and p.high == pytest.approx(730.5)
    for prior, _ in CASES:
        assert pickle.loads(pickle.dumps(prior)) == prior
    tn = pickle.loads(pickle.dumps(CASES[3][0]))
    assert tn.logpdf(100.0) == CASES[3][0].logpdf(100.0)
