"""The velocity sampler and the moment estimator, against quadrature and repeated draws.

Independent truths: numerical quadrature of ``phi (1 + a2 S2)`` (marginals, moments, the
CDF of c^2), brute-force delete-one jackknife, known Gaussian-sample results (the plug-in
excess kurtosis has mean ``-6/(n+1)``), and pulls over repeated synthetic samples.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, optimize, stats

from granular_dating.base.validation import InputError
from granular_dating.observations import (
    clipped_a2,
    estimate_moments,
    sample_velocities,
    sonine_covariance,
    speed_cdf,
)
from granular_dating.observations.samples import _moment_estimates
from granular_dating.observations.velocities import _sonine_cov_exact


def S2(x):
    return x * x / 2 - 5 * x / 2 + 15 / 8


def f3(c, a2):
    """phi(c) (1 + a2 S2(c^2)) in 3-D (docs/theory.md)."""
    return math.pi**-1.5 * math.exp(-c * c) * (1 + a2 * S2(c * c))


@pytest.mark.parametrize("a2", [-0.1, 0.0, 0.07, 0.3])
def test_moment_relations_by_quadrature(a2):
    """<c^2> = 3/2, a2 = (3/5)<c^4>/<c^2>^2 - 1 in 3-D, and the 1-D marginal's excess
    kurtosis is 3 a2 (derived in observations.py; checked here by direct integration,
    signed density, no clipping)."""
    def mom3(k):
        return integrate.quad(lambda c: 4 * math.pi * c * c * c**k * f3(c, a2), 0, 12)[0]

    assert mom3(0) == pytest.approx(1, abs=1e-10)
    assert mom3(2) == pytest.approx(1.5, abs=1e-10)
    assert 0.6 * mom3(4) / mom3(2) ** 2 - 1 == pytest.approx(a2, abs=1e-10)

    # 1-D marginal of c_x: integrate over the perpendicular plane in polar coordinates
    def marg(cx):
        return integrate.quad(lambda r: 2 * math.pi * r * f3(math.hypot(cx, r), a2), 0, 12)[0]

    def mom1(k):
        return 2 * integrate.quad(lambda cx: cx**k * marg(cx), 0, 12)[0]

    m2, m4 = mom1(2), mom1(4)
    assert m2 == pytest.approx(0.5, abs=1e-9)
    assert m4 / m2**2 - 3 == pytest.approx(3 * a2, abs=1e-8)
    # and the estimator's formula for d = 1 and d = 3
    assert _moment_estimates(np.array(m2), np.array(m4), 1)[0] == pytest.approx(a2, abs=1e-8)
    assert _moment_estimates(np.array(mom3(2)), np.array(mom3(4)), 3)[0] == pytest.approx(
        a2, abs=1e-10)


@pytest.mark.parametrize("a2", [0.0, 0.1, 0.5])
def test_speed_cdf_against_quadrature(a2):
    for x in (0.3, 1.5, 4.0):
        c = math.sqrt(x)
        ref = integrate.quad(lambda s: 4 * math.pi * s * s * f3(s, a2), 0, c)[0]
        assert speed_cdf(x, a2) == pytest.approx(ref, abs=1e-12)


@pytest.mark.parametrize("a2", [0.0, 0.1, 0.6])
def test_sampler_is_exact_for_positive_a2(a2):
    """Kolmogorov-Smirnov on c^2 against the exact CDF, and isotropy."""
    T = 2.0
    v = sample_velocities(40_000, a2, T, "3d", rng=np.random.default_rng(11))
    x = np.sum(v * v, axis=1) / (2 * T)
    assert stats.kstest(x, lambda y: speed_cdf(y, a2)).pvalue > 1e-3
    # isotropy: each component has variance T, mean 0 (5 sigma)
    n = len(v)
    assert np.all(np.abs(v.mean(0)) < 5 * math.sqrt(T / n))
    assert np.all(np.abs(v.var(0) / T - 1) < 5 * math.sqrt(2 / n) * 2)
    # cos(theta) of the direction is uniform on [-1, 1]
    cz = v[:, 2] / np.linalg.norm(v, axis=1)
    assert stats.kstest(cz, stats.uniform(-1, 2).cdf).pvalue > 1e-3


def test_clipped_a2_against_quadrature():
    for b in (-0.05, -0.2, -0.45):
        root = optimize.brentq(lambda x, b=b: 1 + b * S2(x), 2.5, 100.0, xtol=1e-14)

        def mom(k, b=b, root=root):
            def g(x):
                return math.sqrt(x) * math.exp(-x) * (1 + b * S2(x))
            return integrate.quad(lambda x: x**k * g(x), 0, root, limit=200,
                                  epsabs=1e-14, epsrel=1e-13)[0]
        ref = 0.6 * mom(2) * mom(0) / mom(1) ** 2 - 1
        assert clipped_a2(b) == pytest.approx(ref, abs=1e-9)
    # the clipping is not negligible: at -0.05 the clipped density has a2 = -0.0464
    assert clipped_a2(-0.05) == pytest.approx(-0.0464, abs=1e-4)


@pytest.mark.parametrize("a2", [-0.15, -0.05, -0.01])
def test_sampler_matches_moments_for_negative_a2(a2):
    T = 3.0
    n = 200_000
    v = sample_velocities(n, a2, T, "3d", rng=np.random.default_rng(12))
    r2 = np.sum(v * v, axis=1)
    T_hat = r2.mean() / 3
    a2_hat = 0.6 * np.mean(r2**2) / r2.mean() ** 2 - 1
    var = _sonine_cov_exact(a2, T, n, "3d")
    assert abs(T_hat - T) < 5 * math.sqrt(var[1, 1])
    assert abs(a2_hat - a2) < 5 * math.sqrt(var[0, 0])
    # without moment matching the draw is the plain positive part (its a2 differs)
    v = sample_velocities(n, a2, T, "3d", rng=np.random.default_rng(13), match_moments=False)
    r2 = np.sum(v * v, axis=1)
    a2_plain = 0.6 * np.mean(r2**2) / r2.mean() ** 2 - 1
    assert abs(a2_plain - clipped_a2(a2)) < 5 * math.sqrt(var[0, 0])


def test_sampler_kinds_shapes_and_seed():
    a = sample_velocities(100, 0.05, 1.0, "los", rng=3)
    b = sample_velocities(100, 0.05, 1.0, "los", rng=3)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (100,)
    assert sample_velocities(10, 0.0, 1.0, "2d", rng=1).shape == (10, 2)
    assert sample_velocities(10, 0.0, 1.0, "3d", rng=1).shape == (10, 3)
    with pytest.raises(InputError, match="a2"):
        sample_velocities(10, -0.3, 1.0)
    with pytest.raises(InputError, match="a2"):
        sample_velocities(10, 0.9, 1.0)
    with pytest.raises(InputError, match="T"):
        sample_velocities(10, 0.0, 0.0)
    with pytest.raises(InputError, match="kind"):
        sample_velocities(10, 0.0, 1.0, "xyz")


@pytest.mark.parametrize("kind", ["3d", "2d", "los"])
def test_jackknife_closed_form_equals_brute_force(kind):
    d = {"3d": 3, "2d": 2, "los": 1}[kind]
    v = sample_velocities(37, 0.1, 2.0, kind, rng=np.random.default_rng(2)) + 5.0
    vv = v.reshape(37, -1)

    def est(x):
        w = x - x.mean(0)
        r2 = np.sum(w * w, axis=1)
        return np.array(_moment_estimates(r2.mean(), np.mean(r2 * r2), d))

    n = 37
    full = est(vv)
    loo = np.array([est(np.delete(vv, i, axis=0)) for i in range(n)])
    jk = n * full - (n - 1) * loo.mean(0)
    dev = loo - loo.mean(0)
    cov = (n - 1) / n * dev.T @ dev
    a2, T, c = estimate_moments(v, kind)
    assert a2 == pytest.approx(jk[0], rel=1e-10)
    assert T == pytest.approx(jk[1], rel=1e-10)
    np.testing.assert_allclose(c, cov, rtol=1e-8, atol=1e-14)
    # the jackknife T is the unbiased variance
    w = vv - vv.mean(0)
    assert T == pytest.approx(np.sum(w * w) / (d * (n - 1)), rel=1e-12)


def test_bias_correction_on_gaussian_samples():
    """For Gaussian line-of-sight samples the plug-in excess kurtosis has mean -6/(n+1)
    (exact, classical), so the plug-in a2 has bias -2/(n+1) = -0.065 at n = 30; the
    jackknife-corrected estimate must remove it."""
    rng = np.random.default_rng(21)
    n, reps = 30, 3000
    v = rng.standard_normal((reps, n))
    w = v - v.mean(1, keepdims=True)
    plug = (np.mean(w**4, 1) / np.mean(w**2, 1) ** 2 - 3) / 3
    jk = np.array([estimate_moments(row, "los").a2 for row in v])
    se = plug.std() / math.sqrt(reps)
    assert plug.mean() == pytest.approx(-2 / (n + 1), abs=4 * se)  # sanity of the truth
    assert abs(jk.mean()) < 0.3 * 2 / (n + 1)


def _pulls(kind, a2, T, n, reps, seed, errors="jackknife"):
    rng = np.random.default_rng(seed)
    est = np.empty((reps, 2))
    err = np.empty((reps, 2))
    for r in range(reps):
        v = sample_velocities(n, a2, T, kind, rng)
        a2_hat, T_hat, c = estimate_moments(v, kind, errors=errors)
        est[r] = a2_hat, T_hat
        err[r] = np.sqrt(np.diag(c))
    return est, err


@pytest.mark.parametrize(("kind", "a2"), [("3d", -0.05), ("3d", 0.1), ("los", -0.05),
                                          ("los", 0.1), ("2d", 0.02)])
def test_estimator_unbiased_with_calibrated_error_model(kind, a2):
    """200 repetitions of 400 grains: pulls with the error model at the truth have mean 0
    (no bias) and standard deviation 1 (right error bars), within 4 standard errors."""
    T, n, reps = 2.0, 400, 200
    est, _ = _pulls(kind, a2, T, n, reps, seed=[int(1e4 * abs(a2)), len(kind)])
    sd = np.sqrt(np.diag(sonine_covariance(a2, T, n, kind)))
    pull = (est - [a2, T]) / sd
    tol_mean = 4 / math.sqrt(reps)
    tol_std = 4 / math.sqrt(2 * reps)
    assert np.all(np.abs(pull.mean(0)) < tol_mean), pull.mean(0)
    assert np.all(np.abs(pull.std(0) - 1) < tol_std + 0.05), pull.std(0)
    # correlation of the two estimates matches the model (4 standard errors of a correlation)
    rho_model = sonine_covariance(a2, T, n, kind)
    rho_model = rho_model[0, 1] / math.sqrt(rho_model[0, 0] * rho_model[1, 1])
    assert abs(np.corrcoef(est.T)[0, 1] - rho_model) < 4 / math.sqrt(reps)


@pytest.mark.parametrize(("kind", "errors"), [("3d", "jackknife"), ("los", "jackknife"),
                                              ("3d", "sonine"), ("los", "sonine")])
def test_pulls_with_estimated_errors(kind, errors):
    """Pulls with the *estimated* error bars (200 repetitions of 4000 grains): std ~1, the
    mean estimated variance equals the scatter, and the mean pull is 0 up to the known skew
    (the error bar of a2 is correlated with a2, see estimate_moments: measured -0.09 to
    -0.19 here over 600 repetitions), so the allowed mean is [-0.2 - 4 se, 4 se]."""
    a2, T, n, reps = 0.05, 1.5, 4000, 200
    est, err = _pulls(kind, a2, T, n, reps, seed=7 + len(kind), errors=errors)
    pull = (est - [a2, T]) / err
    se = 1 / math.sqrt(reps)
    assert -0.2 - 4 * se < pull[:, 0].mean() < 4 * se, pull.mean(0)
    assert abs(pull[:, 1].mean()) < 4 * se, pull.mean(0)
    assert np.all(np.abs(pull.std(0) - 1) < 4 / math.sqrt(2 * reps) + 0.05), pull.std(0)
    # the mean estimated variance agrees with the scatter (the error bars are honest)
    ratio = est.var(0) / np.mean(err**2, axis=0)
    assert np.all(np.abs(ratio - 1) < 0.3), ratio


def test_sonine_covariance_maxwellian_limits():
    """At a2 = 0 (Gaussian grains): var(excess kurtosis) = 24/n for one component, so
    var(a2) = 24/(9 n) on the line of sight; in 3-D var(a2) = 8/(15 n) (Gamma(3/2) speeds:
    var((3/5) x^2/<x>^2) with E[x^k] = (3/2)_k); var(T) = 2 T^2/(d n)."""
    n, T = 1000, 3.0
    c = sonine_covariance(0.0, T, n, "los")
    assert c[0, 0] == pytest.approx(24 / 9 / n, rel=1e-9)
    assert c[1, 1] == pytest.approx(2 * T**2 / n, rel=1e-9)
    assert c[0, 1] == pytest.approx(0.0, abs=1e-12)
    c = sonine_covariance(0.0, T, n, "3d")
    assert c[0, 0] == pytest.approx(8 / 15 / n, rel=1e-9)
    assert c[1, 1] == pytest.approx(2 * T**2 / (3 * n), rel=1e-9)
    # vectorised: broadcasting and agreement with the exact expression
    a = np.array([-0.17, 0.013, 0.42])
    got = sonine_covariance(a, [1.0, 2.0, 3.0], 500, "2d")
    for i in range(3):
        np.testing.assert_allclose(got[i], _sonine_cov_exact(a[i], i + 1.0, 500, "2d"),
                                   rtol=1e-4, atol=1e-12)
