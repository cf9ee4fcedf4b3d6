"""Measured velocities with errors: the deconvolved moment estimator
(``observations.estimate_moments(..., velocity_errors=)``, ``from_samples``, the samples file).

Independent truths: Gauss-Hermite quadrature over the Gaussian errors (exact for the
polynomials of degree <= 5 in the error that the 4th moment needs), the brute-force
delete-one jackknife of the deconvolved moments, and repeated synthetic samples of
``phi (1 + a2 S2)`` with injected ``a2``, ``T`` and heteroscedastic errors.
"""

from __future__ import annotations

import itertools
import math

import astropy.units as u
import numpy as np
import pytest

from granular_dating.base.validation import InputError
from granular_dating.observations import (
    SAMPLE_KINDS,
    estimate_moments,
    from_samples,
    sample_velocities,
)
from granular_dating.observations.samples import _deconvolved_powers, _moment_estimates
from granular_dating.scenefile import load_scene, write_samples_npz


@pytest.mark.parametrize("d", [1, 2, 3])
def test_the_deconvolved_powers_are_unbiased_for_each_grain_by_quadrature(d):
    """E over Gaussian errors (per-component variances s_k^2) of the deconvolved |w|^2 and
    |w|^4 is |v|^2 and |v|^4 for any fixed v: tensor Gauss-Hermite quadrature with 3 nodes
    per component (exact up to degree 5)."""
    rng = np.random.default_rng(d)
    x, wts = np.polynomial.hermite_e.hermegauss(3)  # weight exp(-x^2/2)
    wts = wts / wts.sum()
    for _ in range(5):
        v = rng.normal(size=d)
        s = rng.uniform(0.1, 1.5, size=d)  # anisotropic errors
        nodes = np.array(list(itertools.product(x, repeat=d)))
        weight = np.prod(np.array(list(itertools.product(wts, repeat=d))), axis=1)
        w = v[None, :] + nodes * s[None, :]
        q2, q4 = _deconvolved_powers(w, np.broadcast_to(s * s, w.shape))
        assert weight @ q2 == pytest.approx(v @ v, rel=1e-12)
        assert weight @ q4 == pytest.approx((v @ v) ** 2, rel=1e-12)
        # equal errors in all components: the closed forms of docs/formats.md
        s0 = float(s[0])
        w0 = v[None, :] + nodes * s0
        r2 = np.sum(w0 * w0, axis=1)
        assert weight @ (r2 - d * s0**2) == pytest.approx(v @ v, rel=1e-12)
        q4_iso = r2**2 - 2 * (d + 2) * s0**2 * r2 + d * (d + 2) * s0**4
        assert weight @ q4_iso == pytest.approx((v @ v) ** 2, rel=1e-12)


@pytest.mark.parametrize("kind", sorted(SAMPLE_KINDS))
def test_the_exact_jackknife_of_the_deconvolved_moments_is_the_brute_force_one(kind):
    d = SAMPLE_KINDS[kind]
    rng = np.random.default_rng(5 + d)
    n = 41
    v = rng.normal(size=(n, d)) * 2.0 + 0.7
    s = rng.uniform(0.05, 0.8, size=(n, d))  # per grain and component

    def est(x, s_):
        w = x - x.mean(0)
        q2, q4 = _deconvolved_powers(w, s_ * s_)
        return np.array(_moment_estimates(q2.mean(), q4.mean(), d))

    full = est(v, s)
    loo = np.array([est(np.delete(v, i, 0), np.delete(s, i, 0)) for i in range(n)])
    jk = n * full - (n - 1) * loo.mean(0)
    dev = loo - loo.mean(0)
    cov = (n - 1) / n * dev.T @ dev
    res = estimate_moments(v[:, 0] if d == 1 else v, kind,
                           velocity_errors=s[:, 0] if d == 1 else s)
    assert res.a2 == pytest.approx(jk[0], rel=1e-9)
    assert res.temperature == pytest.approx(jk[1], rel=1e-9)
    np.testing.assert_allclose(res.cov, cov, rtol=1e-7, atol=1e-14)
    # T is the unbiased variance less the mean error variance per component
    w = v - v.mean(0)
    assert res.temperature == pytest.approx(np.sum(w * w) / (d * (n - 1)) - np.mean(s * s),
                                            rel=1e-10)


def test_zero_errors_change_nothing_and_one_number_is_every_grain():
    v = sample_velocities(500, 0.05, 2.0, "3d", rng=3)
    plain = estimate_moments(v, "3d")
    zero = estimate_moments(v, "3d", velocity_errors=0.0)
    np.testing.assert_allclose([zero.a2, zero.temperature], [plain.a2, plain.temperature],
                               rtol=1e-12)
    np.testing.assert_allclose(zero.cov, plain.cov, rtol=1e-9)
    one = estimate_moments(v, "3d", velocity_errors=0.3)
    every = estimate_moments(v, "3d", velocity_errors=np.full(500, 0.3))
    each = estimate_moments(v, "3d", velocity_errors=np.full((500, 3), 0.3))
    for other in (every, each):
        assert other.a2 == pytest.approx(one.a2, rel=1e-12)
        np.testing.assert_allclose(other.cov, one.cov, rtol=1e-10)


#: Injected truth and errors: a2 < 0, and per-grain errors uniform in [0.05, 1] times the
#: 1-D dispersion, so that the mixture's positive kurtosis turns the measured a2 positive.
A2, T = -0.02, 1.0
S_RANGE = (0.05, 1.0)


def _repeats(kind: str, n: int, reps: int, seed: int) -> tuple[np.ndarray, np.ndarray,
                                                                 np.ndarray]:
    """``reps`` samples of ``n`` grains with injected errors: the a2 ignoring them, the
    deconvolved (a2, T) and their stated errors."""
    rng = np.random.default_rng(seed)
    d = SAMPLE_KINDS[kind]
    ignored = np.empty(reps)
    est = np.empty((reps, 2))
    err = np.empty((reps, 2))
    for r in range(reps):
        v = sample_velocities(n, A2, T, kind, rng).reshape(n, d)
        s = math.sqrt(T) * rng.uniform(*S_RANGE, size=n)
        measured = v + s[:, None] * rng.standard_normal((n, d))
        measured = measured[:, 0] if d == 1 else measured
        ignored[r] = estimate_moments(measured, kind).a2
        res = estimate_moments(measured, kind, velocity_errors=s)
        est[r] = res.a2, res.temperature
        err[r] = np.sqrt(np.diag(res.cov))
    return ignored, est, err


@pytest.mark.parametrize("kind", sorted(SAMPLE_KINDS))
def test_ignoring_heteroscedastic_errors_biases_a2_and_deconvolving_does_not(kind):
    """100 samples of 5000 grains per kind.  Ignoring the errors: a2 is biased upward
    beyond the Sonine signal itself (the expected value follows from the error moments:
    ((1 + a2) T^2 + 2 T <s^2> + <s^4>) / (T + <s^2>)^2 - 1 = +0.037).  Deconvolved: the
    mean pull is 0 up to the jackknife's known skew (docs/formats.md, [-0.2 - 4 se, 4 se])
    and the stated errors match the scatter."""
    reps = 100
    ignored, est, err = _repeats(kind, 5000, reps, seed=11 + len(kind))
    lo, hi = S_RANGE
    m2 = (hi**3 - lo**3) / (3 * (hi - lo)) * T
    m4 = (hi**5 - lo**5) / (5 * (hi - lo)) * T**2
    expected = ((1 + A2) * T**2 + 2 * T * m2 + m4) / (T + m2) ** 2 - 1
    se_ignored = ignored.std() / math.sqrt(reps)
    assert ignored.mean() > 0 > A2 and ignored.mean() - A2 > 10 * se_ignored
    assert ignored.mean() == pytest.approx(expected, abs=4 * se_ignored + 0.002)
    pull = (est - [A2, T]) / err
    se = 1 / math.sqrt(reps)
    assert -0.2 - 4 * se < pull[:, 0].mean() < 4 * se, pull.mean(0)
    assert abs(pull[:, 1].mean()) < 4 * se, pull.mean(0)
    ratio = est.var(0) / np.mean(err**2, axis=0)  # the stated errors are the scatter
    assert np.all(np.abs(ratio - 1) < 0.3), ratio


def test_from_samples_deconvolves_per_epoch_and_per_grain():
    rng = np.random.default_rng(2)
    times = [1.0, 2.0, 3.0]
    samples = [sample_velocities(400, 0.0, 4.0, "2d", rng) for _ in times]
    per_grain = [rng.uniform(0.1, 0.5, size=400) for _ in times]
    obs = from_samples(times, samples, kind="2d", time_unit="d", velocity_unit="m / s",
                       velocity_errors=per_grain)
    for i in range(3):
        res = estimate_moments(samples[i], "2d", velocity_errors=per_grain[i])
        assert obs.a2[i] == pytest.approx(res.a2, rel=1e-12)
        assert obs.temperature[i] == pytest.approx(res.temperature, rel=1e-12)
        np.testing.assert_allclose(obs.cov[i], res.cov, rtol=1e-12)
    assert obs.n_samples is None and obs.sample_kind is None  # not sonine-covariance data
    # one number per epoch, as a Quantity in another unit
    epoch = from_samples(times, samples, kind="2d", time_unit="d", velocity_unit="m / s",
                         velocity_errors=[20, 30, 40] * u.cm / u.s)
    res = estimate_moments(samples[1], "2d", velocity_errors=0.3)
    assert epoch.a2[1] == pytest.approx(res.a2, rel=1e-12)
    with pytest.raises(InputError, match=r"one entry per epoch: 3 times but 2"):
        from_samples(times, samples, kind="2d", time_unit="d", velocity_unit="m / s",
                     velocity_errors=[0.1, 0.2])
    with pytest.raises(InputError, match=r"epoch 1 .*velocity_errors: need one number, or one "
                                          r"per grain \(n,\) or \(n, 2\) with n = 400"):
        from_samples(times, samples, kind="2d", time_unit="d", velocity_unit="m / s",
                     velocity_errors=[0.1, np.ones(3), 0.1])
    with pytest.raises(InputError, match=r"velocity_errors must be finite and >= 0"):
        estimate_moments(samples[0], "2d", velocity_errors=-0.1)
    with pytest.raises(InputError, match=r"leaves no dispersion"):
        estimate_moments(samples[0], "2d", velocity_errors=3.0)
    with pytest.raises(InputError, match=r"errors='sonine' does not model velocity errors"):
        estimate_moments(samples[0], "2d", errors="sonine", velocity_errors=0.1)


@pytest.mark.parametrize("layout", ["per grain", "per grain and component", "per epoch"])
def test_the_samples_file_carries_the_velocity_errors(tmp_path, layout):
    rng = np.random.default_rng(9)
    times = [0.0, 1.0]
    samples = [sample_velocities(300, 0.02, 1.0, "3d", rng) for _ in times]
    if layout == "per grain":
        errs = [rng.uniform(0.1, 0.4, size=300) for _ in times]
        arr = np.concatenate(errs)
    elif layout == "per grain and component":
        errs = [rng.uniform(0.1, 0.4, size=(300, 3)) for _ in times]
        arr = np.concatenate(errs)
    else:
        errs = [0.2, 0.3]
        arr = np.array(errs)
    write_samples_npz(tmp_path / "v.npz", times, samples, velocity_errors=arr)
    (tmp_path / "scene.toml").write_text(
        '[observations]\nsamples = "v.npz"\nkind = "3d"\nvelocity_unit = "km / s"\n'
        'time_unit = "d"\n')
    obs = load_scene(tmp_path / "scene.toml").observations
    ref = from_samples(times, samples, kind="3d", time_unit="d", velocity_unit="km / s",
                       velocity_errors=errs)
    np.testing.assert_allclose(obs.a2, ref.a2, rtol=1e-12)
    np.testing.assert_allclose(obs.temperature, ref.temperature, rtol=1e-12)
    assert obs.temperature_unit == u.km**2 / u.s**2


def test_a_samples_file_with_misshapen_errors_is_refused(tmp_path):
    samples = [sample_velocities(50, 0.0, 1.0, "los", 1)]
    np.savez(tmp_path / "v.npz", time=np.array([0.0]), velocity=samples[0],
             epoch=np.zeros(50, dtype=np.int64), velocity_error=np.ones(7))
    (tmp_path / "scene.toml").write_text(
        '[observations]\nsamples = "v.npz"\nkind = "los"\nvelocity_unit = "m / s"\n'
        'time_unit = "d"\n')
    with pytest.raises(InputError, match=r"velocity_error.*shape \(7,\).*\(50,\).*\(1,\)"):
        load_scene(tmp_path / "scene.toml")
