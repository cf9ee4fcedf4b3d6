"""The closed-form linear theory: limits, stability and the scaled special functions."""

import warnings

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.special import expi

from granular_dating import evolve
from granular_dating.kinetics import linear
from granular_dating.physics import constants as c


def test_scaled_ei_is_continuous_and_exact():
    z = np.array([10.0, 30.0, 49.999, 50.0, 50.001, 200.0, 700.0])
    ref = np.exp(-z[:-1]) * expi(z[:-1])
    np.testing.assert_allclose(linear.scaled_ei(z[:-1]), ref, rtol=1e-13)
    # beyond the overflow of Ei: the asymptotic value ~ 1/z (1 + 1/z + 2/z^2)
    zz = 1e12
    assert linear.scaled_ei(np.array([zz]))[0] == pytest.approx(1 / zz * (1 + 1 / zz), rel=1e-15)


@pytest.mark.parametrize("delta", [1e-3, 0.1])
def test_a2_solves_its_ode(delta):
    """a2 = -(12/5) y with y' = 1/z - y, y(z0) = 0 (integrated independently)."""
    t = np.array([1e-3, 0.5, 3.0, 40.0, 1e3, 1e6])
    z0 = 1 / (c.q0 * delta)
    z = z0 * (1 + t / (5 / (16 * c.q0 * delta))) ** (1 / 6)
    sol = solve_ivp(lambda s, y: 1 / s - y, (z0, z[-1]), [0.0], t_eval=z, rtol=1e-12, atol=1e-15,
                    method="DOP853")
    np.testing.assert_allclose(linear.a2_linear(t, delta), -2.4 * sol.y[0], rtol=1e-8)


def test_near_and_far_branches_agree():
    delta = 0.05
    z0 = 1 / (c.q0 * delta)
    dz = np.array([1 - 1e-12, 1.0])
    y = linear._y(np.full(2, z0), dz)
    m = linear._moment_integral(np.full(2, z0), dz)
    assert y[0] == pytest.approx(y[1], rel=1e-10)
    assert m[0] == pytest.approx(m[1], rel=1e-9)
    # and the moment integral against adaptive quadrature
    for d in (0.3, 5.0, 400.0):
        ref = quad(lambda s: (s / z0) ** 5 * linear._y(np.array(z0), np.array(s - z0)) / z0,
                   z0, z0 + d, epsabs=0, epsrel=1e-12, limit=200)[0]
        assert linear._moment_integral(np.array(z0), np.array(d)) == pytest.approx(ref, rel=1e-9)


@pytest.mark.parametrize("delta", [1e-6, 1e-3])
def test_short_time_limit(delta):
    t = np.array([1e-9, 0.1, 1.0, 5.0])
    np.testing.assert_allclose(linear.a2_linear(t, delta), linear.a2_short_time(t, delta),
                               rtol=50 * delta)


def test_long_time_limits():
    delta = 0.01
    t = (5 / (16 * c.q0 * delta)) * np.array([1e6, 1e9])
    np.testing.assert_allclose(linear.a2_linear(t, delta), linear.a2_long_time(t, delta), rtol=2e-3)
    u = linear.u_linear(t, delta)
    leading = (1 + t / (5 / (16 * c.q0 * delta))) ** (-5 / 3)
    # the delta correction is there (docs/theory.md item 3) and matches the corrected law
    corr = (u - leading) / leading
    expected = (linear.u_long_time(t, delta) - leading) / leading
    np.testing.assert_allclose(corr, expected, rtol=5e-2)
    assert np.all(corr > 0)


@pytest.mark.parametrize("delta", [1e-8, 1e-4, 0.01, 0.3])
def test_stable_over_the_whole_domain(delta):
    t = np.concatenate([[0.0, 1e-12], np.logspace(-6, 15, 200)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ev = evolve(t, delta, "linear")
    assert np.all(np.isfinite(ev.a2)) and np.all(np.isfinite(ev.u))
    assert np.all(ev.a2[1:] < 0) and np.all(ev.a2 >= -c.h * delta * 1.0001)
    assert np.all(np.diff(ev.u) <= 0) and ev.u[0] == 1.0
    # t = 1e-12: a2 = -h delta (8/15) t to first order (no cancellation to zero)
    assert ev.a2[1] == pytest.approx(-c.h * delta * 8 / 15 * 1e-12, rel=1e-6)


def test_batch_equals_single():
    t = np.array([[0.0, 1.0, 1e3], [5.0, 1e9, 2.0]])
    d = np.array([0.02, 0.2])
    u, a2 = linear.solve_batch(t, d)
    for i in range(2):
        ui, ai = linear.solve(t[i], d[i])
        np.testing.assert_allclose(u[i], ui, rtol=1e-15)
        np.testing.assert_allclose(a2[i], ai, rtol=1e-15)
