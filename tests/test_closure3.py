"""Tests of the "closure3" model (a2 + a3 truncation, untruncated collision moments)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from granular_dating.kinetics import evolve
from granular_dating.kinetics.closure3 import SONINE, nu, solve_full
from granular_dating.physics import moments
from granular_dating.physics.constants import C1, C2, r0

pytestmark = pytest.mark.filterwarnings("error")


def series2(x):
    return 1.0 - C1 * x + C2 * x * x


def _sonine(k, x):
    return sum(float(c) * x**i for i, c in SONINE[k].items())


def test_sonine_are_laguerre_half_and_nu_by_quadrature():
    # S_k = L_k^(1/2): orthogonal with weight phi (i.e. x^(1/2) e^-x), S_k(0) = C(k+1/2, k)
    def phi_avg(f):  # Int phi(c) f(c^2) dc = (4/sqrt(pi)) Int c^2 e^-c^2 f(c^2) dc
        return (
            4
            / math.sqrt(math.pi)
            * quad(lambda c: c * c * math.exp(-c * c) * f(c * c), 0, 30, epsabs=1e-14)[0]
        )

    for j in range(4):
        for k in range(4):
            val = phi_avg(lambda x, j=j, k=k: _sonine(j, x) * _sonine(k, x))
            if j != k:
                assert abs(val) < 1e-10
        assert _sonine(j, 0.0) == pytest.approx(
            math.gamma(j + 1.5) / (math.gamma(1.5) * math.factorial(j))
        )
    for k, p in ((0, 4), (2, 4), (3, 4), (0, 6), (2, 6), (3, 6), (2, 2)):
        ref = phi_avg(lambda x, k=k, p=p: x ** (p // 2) * _sonine(k, x))
        assert float(nu(k, p)) == pytest.approx(ref, rel=1e-10, abs=1e-10)
    assert nu(2, 4) == pytest.approx(15 / 4)  # [BP01] after eq. (22)
    assert nu(2, 2) == 0


def test_initial_slopes():
    t = np.array([1e-7])
    dp = 0.1 * 2**0.1
    u, a2, a3 = solve_full(t, 0.1, restitution=series2, rtol=1e-10)
    m2, m4, m6 = (moments.coefficients(dp, series2).mu[p][0, 0] for p in (2, 4, 6))
    # nu_34 = 0: the a2 slope is the exact one of the a2 closure (docs/theory.md: -0.0103)
    assert a2[0] / t[0] == pytest.approx(r0 * (m2 - m4 / 5), rel=1e-5)
    assert a2[0] / t[0] == pytest.approx(-0.0103, abs=1e-4)
    b = 0.75 * r0
    da2 = a2[0] / t[0]
    want3 = (b * (2 * m2 * 105 / 8 - m6) - 315 / 8 * da2) / (-105 / 8)
    assert a3[0] / t[0] == pytest.approx(want3, rel=1e-5)


@pytest.mark.parametrize("eps", [0.8, 0.9])
def test_constant_eps_steady_state(eps):
    t = np.array([1e4, 2e4, 4e4])
    u, a2, a3 = solve_full(t, 0.1, restitution=eps, rtol=1e-10)
    np.testing.assert_allclose(a2, a2[-1], rtol=1e-8)
    np.testing.assert_allclose(a3, a3[-1], rtol=1e-8)
    two = evolve(t, 0.1, model="closure", restitution=eps, rtol=1e-10).a2[-1]
    if eps == 0.8:
        # DSMC of the Boltzmann equation: a2 ~ -0.0146 at eps = 0.8 (docs/validation.md:
        # -0.01416 +- 0.00014);
        # the a3 term moves a2 from the a2-closure value towards it
        assert abs(a2[-1] - (-0.0146)) < abs(two - (-0.0146))
        assert a2[-1] == pytest.approx(-0.0146, abs=0.001)
    # a3 "of the same order as a2" (Brilliantov & Pöschel, EPL 74, 424 (2006)), smaller here
    assert 0.05 * abs(a2[-1]) < abs(a3[-1]) < abs(a2[-1])
    # Haff: d u^(-1/2)/dt = (r0/4) mu2(a2, a3) with the steady coefficients
    rate = np.diff(u**-0.5) / np.diff(t)
    mu2 = moments.mu2(0.0, a2[-1], eps, a3=a3[-1])
    np.testing.assert_allclose(rate, r0 * mu2 / 4, rtol=1e-7)


@pytest.mark.parametrize("delta", [1e-8, 0.3])
def test_hard_cases(delta):
    t = np.array([0.0, 1e-12, 1.0, 1e6, 1e15])
    ev = evolve(t, delta, model="closure3", accelerate=False)
    u, a2, a3 = solve_full(t, delta)
    np.testing.assert_array_equal(ev.a2, a2)
    assert u[0] == 1 and a2[0] == 0 and a3[0] == 0
    assert np.all(np.isfinite(u)) and np.all(np.isfinite(a2)) and np.all(np.isfinite(a3))
    assert np.all(np.diff(u[1:]) < 0)
    # close to the a2 closure (a3 shifts a2 by O(10 %) at most)
    two = evolve(t, delta, model="closure", accelerate=False)
    assert np.max(np.abs(a2 - two.a2)) < 0.2 * np.max(np.abs(two.a2))
    np.testing.assert_allclose(u, two.u, rtol=5e-3)
