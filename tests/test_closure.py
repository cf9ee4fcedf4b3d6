"""Tests of the "closure" model (a2 truncation, collision moments not expanded in delta').

Independent truth: the linear theory of [BP01] (steady a2 = -h delta', relaxation rate 8/15;
docs/theory.md items 2-4), the exact initial slope (docs/theory.md: -0.0103 per tau_c(0) at
delta = 0.1 for the two-term eps), Haff's law and the van Noije-Ernst a2 for constant eps,
and the truncated theory of [BP01] ("sonine2") approached as delta -> 0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.polynomial import chebyshev

from granular_dating.base.validation import InputError
from granular_dating.kinetics import evolve
from granular_dating.kinetics.closure import TABLE_DELTA_PRIME_MAX, moment_table
from granular_dating.physics import moments
from granular_dating.physics.constants import C1, C2, h, q0, r0

pytestmark = pytest.mark.filterwarnings("error")


def series2(x):
    return 1.0 - C1 * x + C2 * x * x


def test_table_matches_direct_quadrature():
    rng = np.random.default_rng(3)
    base = np.concatenate([[TABLE_DELTA_PRIME_MAX], rng.uniform(0.01, 0.6, 20)])
    # restitution.exact is accurate to 1e-12 absolute, i.e. only ~1e-12/x relative in
    # 1 - eps: direct quadrature itself carries that noise at small delta'
    for law, extra, tol in (("exact", [1e-2], 1e-9), ("series2", [1e-5, 1e-3], 1e-9)):
        dps = np.concatenate([base, extra])
        table = moment_table(law, (2, 4))
        direct = moments.coefficients(dps, law, orders=(2, 4))
        for i, dp in enumerate(dps):
            got = table(float(dp))
            for k, p in enumerate((2, 4)):
                inel = got[k] - direct.elastic[p]
                ref = direct.inelastic[p][i]
                # relative to the size of the inelastic part (which vanishes like delta')
                scale = np.max(np.abs(ref))
                assert np.max(np.abs(inel - ref)) <= tol * scale, (law, dp, p)


@pytest.mark.parametrize("law", ["exact", "series2", "series1", "fast"])
def test_table_first_order_limit(law):
    """mu_p / delta' -> A_1n, B_1n as delta' -> 0 for every law with eps = 1 - C1 x + o(x)."""
    tables = moments.sonine2_tables()
    lim = chebyshev.chebval(-1.0, moment_table(law, (2, 4)).cheb)  # F_p(delta' = 0)
    np.testing.assert_allclose(lim[0, :, 0], tables["A"][1], rtol=1e-6)
    np.testing.assert_allclose(lim[1, :, 0], tables["B"][1], rtol=1e-6)


@pytest.mark.parametrize("delta", [0.05, 0.1, 0.2])
def test_exact_initial_slope(delta):
    t = np.array([1e-7, 2e-7])
    ev = evolve(t, delta, model="closure", restitution="series2", rtol=1e-10)
    slope = ev.a2[0] / t[0]
    dp = delta * 2**0.1
    want = r0 * (moments.mu2(dp, 0, series2) - moments.mu4(dp, 0, series2) / 5)
    assert slope == pytest.approx(want, rel=1e-5)
    assert slope < 0
    if delta == 0.1:
        assert slope == pytest.approx(-0.0103, abs=1e-4)  # docs/theory.md


def test_small_delta_linear_theory_short_times():
    delta = 1e-4
    t = np.array([0.5, 2.0, 5.0, 20.0])
    ev = evolve(t, delta, model="closure", accelerate=False)
    lin = -h * delta * (1 - np.exp(-8 * t / 15))  # [BP01] eq. (31), rate 8/15
    np.testing.assert_allclose(ev.a2, lin, rtol=3e-3)
    # steady a2 = -h delta' with the running delta' (quasi-static, t << tau_0 not needed)
    t_mid = np.array([200.0, 1e3])
    ev = evolve(t_mid, delta, model="closure", accelerate=False)
    dprime = delta * (2 * ev.u) ** 0.1
    np.testing.assert_allclose(ev.a2, -h * dprime / 2**0.1, rtol=3e-3)


def test_relative_difference_to_linear_and_sonine2_shrinks_with_delta():
    t = np.logspace(-1, 12, 40)
    diffs_lin, diffs_s2, diffs_u = [], [], []
    deltas = (0.005, 0.01, 0.02)
    for delta in deltas:
        clo = evolve(t, delta, model="closure", restitution="series2")
        lin = evolve(t, delta, model="linear")
        s2 = evolve(t, delta, model="sonine2")
        amp = np.max(np.abs(clo.a2))
        diffs_lin.append(np.max(np.abs(clo.a2 - lin.a2)) / amp)
        diffs_s2.append(np.max(np.abs(clo.a2 - s2.a2)) / amp)
        diffs_u.append(np.max(np.abs(clo.u / s2.u - 1)))
    for d in (diffs_lin, diffs_s2):
        assert d[0] < 0.1
        assert d[1] < 0.75 * d[2] and d[0] < 0.75 * d[1]  # shrinking at least ~ delta
    # sonine2 = this model with moments truncated at delta'^2: agreement is much closer
    assert diffs_s2[0] < 0.2 * diffs_lin[0]
    assert max(diffs_u) < 1e-3


@pytest.mark.parametrize("eps", [0.6, 0.8, 0.95])
def test_constant_eps_haff_and_van_noije_ernst(eps):
    t = np.array([1e4, 2e4, 4e4])
    ev = evolve(t, 0.1, model="closure", restitution=eps, rtol=1e-10)
    a2 = ev.a2[-1]
    np.testing.assert_allclose(ev.a2, a2, rtol=1e-8)  # time-independent after transient
    vne = 16 * (1 - eps) * (1 - 2 * eps**2) / (81 - 17 * eps + 30 * eps**2 * (1 - eps))
    # the closure keeps the a2^2 terms: vNE is its linearisation
    assert a2 == pytest.approx(vne, rel=0.05)
    assert abs(a2 - vne) < 0.1 * abs(vne) ** 1.5 + 1e-12
    # Haff's law: d u^(-1/2)/dt = (1 - eps^2)(1 + 3 a2/16 + 9 a2^2/1024)/6 (van Noije-Ernst)
    rate = np.diff(ev.u**-0.5) / np.diff(t)
    want = (1 - eps**2) * (1 + 3 * a2 / 16 + 9 * a2**2 / 1024) / 6
    np.testing.assert_allclose(rate, want, rtol=1e-7)


@pytest.mark.parametrize("delta", [1e-8, 0.3, 0.5])
def test_hard_cases_finite_and_monotone(delta):
    t = np.array([0.0, 1e-12, 1e-3, 1.0, 1e3, 1e6, 1e9, 1e12, 1e15])
    ev = evolve(t, delta, model="closure", accelerate=False)
    assert ev.u[0] == 1.0 and ev.a2[0] == 0.0
    assert np.all(np.isfinite(ev.u)) and np.all(np.isfinite(ev.a2))
    assert np.all(np.diff(ev.u) <= 0) and np.all(np.diff(ev.u[2:]) < 0) and np.all(ev.u > 0)
    assert abs(ev.a2[1]) < 1e-12
    # late times: u -> (t/tau_0)^(-5/3) (linear theory, leading term of [BP01] eq. (33);
    # corrections are relative O(delta (t/tau_0)^(-1/6))), so the local exponent tends to -5/3
    slope = np.log(ev.u[-1] / ev.u[-2]) / np.log(t[-1] / t[-2])
    assert slope == pytest.approx(-5 / 3, abs=0.01)
    if delta < 1e-6:
        tau0 = 5 / (16 * q0 * delta)
        late = t > 1e3 * tau0
        np.testing.assert_allclose(ev.u[late] * (1 + t[late] / tau0) ** (5 / 3), 1.0, rtol=1e-5)


def test_rtol_convergence():
    t = np.logspace(-2, 14, 30)
    lo = evolve(t, 0.1, model="closure", rtol=1e-6)
    hi = evolve(t, 0.1, model="closure", rtol=1e-11)
    assert np.max(np.abs(lo.a2 - hi.a2)) < 1e-4 * np.max(np.abs(hi.a2))
    np.testing.assert_allclose(lo.u, hi.u, rtol=1e-4)
    mid = evolve(t, 0.1, model="closure", rtol=1e-9)
    assert np.max(np.abs(mid.a2 - hi.a2)) < 1e-6 * np.max(np.abs(hi.a2))


def test_exact_vs_series2_differ_little_at_small_delta():
    t = np.logspace(-1, 8, 20)
    ex = evolve(t, 0.05, model="closure", accelerate=False)
    s2 = evolve(t, 0.05, model="closure", restitution="series2")
    assert np.max(np.abs(ex.a2 - s2.a2)) < 0.05 * np.max(np.abs(s2.a2))
    assert not np.allclose(ex.a2, s2.a2, rtol=1e-6)


def test_bad_options():
    with pytest.raises(InputError, match="rtol"):
        evolve([1.0], 0.1, model="closure", rtol=0.5)
    with pytest.raises(InputError, match="restitution"):
        evolve([1.0], 0.1, model="closure", restitution=1.5)
    with pytest.raises(InputError):
        evolve([1.0], 0.1, model="closure", restitution="nonsense")
    with pytest.raises(InputError, match="delta"):
        evolve([1.0], 0.0, model="closure")
    assert math.isfinite(float(evolve(1.0, 0.1, model="closure", accelerate=False).a2))
