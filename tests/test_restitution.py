"""Tests of granular_dating.physics.restitution against independent truths.

Truths used: the closed-form C1, C2 of [BP01] eq. (5) (fitted from direct integration at
small x), the elastic limit eps(0) = 1, the overdamped large-x limit, tolerance refinement
of the integrator, the algebra of the truncated series (minimum 7/12 at 5/(6 C1)), and
dimensional analysis for the unit handling.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from astropy import units as u

from granular_dating.base.validation import InputError
from granular_dating.physics import restitution as r
from granular_dating.physics.constants import C1, C2


# ----------------------------------------------------------------- series
def test_series_values_and_limits():
    assert r.series(0.0) == 1.0
    assert r.series(0.1, 1) == pytest.approx(1 - 1.15345 * 0.1, abs=1e-5)
    x = np.array([0.0, 0.2, 0.5])
    np.testing.assert_allclose(r.series(x, 2), 1 - C1 * x + C2 * x**2, rtol=0, atol=1e-15)
    assert r.series(x).shape == x.shape
    assert isinstance(r.series(0.3), float)


def test_series2_minimum_is_7_12():
    # docs/theory.md: the two-term series has its minimum 7/12 at x = 5/(6 C1)
    x = np.linspace(0, 2, 200001)
    e = r.series(x, 2)
    i = np.argmin(e)
    assert e[i] == pytest.approx(7 / 12, abs=1e-9)
    assert x[i] == pytest.approx(5 / (6 * C1), abs=2e-5)
    assert r.valid_x(2) == pytest.approx((0.0, 5 / (6 * C1)))
    assert r.valid_x(1) == pytest.approx((0.0, 1 / C1))
    assert r.series(r.valid_x(1)[1], 1) == pytest.approx(0.0, abs=1e-15)


# ----------------------------------------------------------------- exact
def test_exact_direct_elastic_limit():
    # x = 0: Hertz contact is elastic, eps = 1
    assert r.exact_direct(0.0) == pytest.approx(1.0, abs=1e-10)


def test_exact_direct_tolerance_refinement():
    for x in (0.01, 0.3, 1.0, 5.0):
        coarse = r.exact_direct(x, rtol=1e-10)
        fine = r.exact_direct(x, rtol=1e-13)
        assert abs(coarse - fine) < 1e-9, x


def test_exact_recovers_C1_C2_at_small_x():
    # fit eps = 1 - c1 x + c2 x^2 + c3 x^(5/2) + c4 x^3 to direct integrations at small x
    x = np.geomspace(1e-4, 2e-2, 14)
    e = r.exact_direct(x, rtol=1e-13)
    basis = np.column_stack([x, x**2, x**2.5, x**3])
    coef, *_ = np.linalg.lstsq(basis, e - 1.0, rcond=None)
    assert -coef[0] == pytest.approx(C1, rel=1e-6)
    assert coef[1] == pytest.approx(C2, rel=2e-3)
    # the closed form itself ([BP01] eq. (5))
    assert C1 == pytest.approx(1.1534, abs=1e-4)


def test_exact_large_x_overdamped_limit():
    # overdamped limit: eps x^(5/3) -> const (inertia-free creep, z_max ~ x^(-2/3));
    # the constant must be the same at 1e4 and 1e5 (independent direct integrations)
    a = r.exact_direct(1e4) * 1e4 ** (5 / 3)
    b = r.exact_direct(1e5) * 1e5 ** (5 / 3)
    assert a == pytest.approx(b, rel=1e-5)
    assert r.exact(1e6) * 1e6 ** (5 / 3) == pytest.approx(b, rel=1e-5)
    assert r.exact(np.inf) == 0.0


def test_exact_interpolant_matches_fresh_direct_integrations():
    rng = np.random.default_rng(12345)
    x = np.concatenate([rng.uniform(0, 1, 8), rng.uniform(1, 10, 5), 10 ** rng.uniform(-7, 3, 7)])
    np.testing.assert_allclose(r.exact(x), r.exact_direct(x, rtol=1e-13), rtol=0, atol=1e-9)


def test_exact_monotone_in_unit_interval_and_shapes():
    x = np.concatenate([[0.0], np.geomspace(1e-8, 1e4, 20000)])
    e = r.exact(x)
    assert e[0] == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.diff(e) < 0)
    assert np.all((e > 0) & (e <= 1 + 1e-12))
    assert r.exact(np.ones((2, 3)) * 0.1).shape == (2, 3)
    assert isinstance(r.exact(0.1), float)
    # the exact law lies above the one-term series (C2 > 0) and below 1
    xs = np.linspace(0.01, 0.7, 50)
    assert np.all(r.exact(xs) > r.series(xs, 1))


def test_exact_vs_series_small_x_orders():
    # error of the 2-term series is O(x^(5/2)), of the 1-term O(x^2)
    x1, x2 = 1e-3, 1e-2
    d1 = abs(r.exact(x1) - r.series(x1, 1))
    d2 = abs(r.exact(x2) - r.series(x2, 1))
    assert math.log10(d2 / d1) == pytest.approx(2.0, abs=0.05)
    d1 = abs(r.exact(x1) - r.series(x1, 2))
    d2 = abs(r.exact(x2) - r.series(x2, 2))
    assert math.log10(d2 / d1) == pytest.approx(2.5, abs=0.1)


# ----------------------------------------------------------------- fast
def test_fast_max_error_as_stated():
    x = np.linspace(0, r.FAST_X_RANGE, 100001)
    err = np.abs(r.fast(x) - r.exact(x)).max()
    assert err <= r.FAST_MAX_ERROR
    assert err > r.FAST_MAX_ERROR / 3  # the stated bound is not loose
    assert r.fast(0.0) == 1.0
    xs = np.array([1e-7, 1e-6])
    np.testing.assert_allclose((1 - r.fast(xs)) / xs, C1, rtol=1e-5)
    assert np.all(np.diff(r.fast(x)) < 0)


def test_invert_exact_roundtrip():
    x = np.array([0.0, 1e-3, 0.2, 1.5, 30.0])
    np.testing.assert_allclose(r.invert_exact(r.exact(x)), x, rtol=1e-9, atol=1e-12)


# ----------------------------------------------------------------- registry
def test_get_and_constant():
    for name in r.LAWS:
        law = r.get(name)
        assert law(0.0) == pytest.approx(1.0)
        assert law(np.array([0.1, 0.2])).shape == (2,)
    assert r.get("exact")(0.3) == r.exact(0.3)
    c = r.constant(0.8)
    np.testing.assert_array_equal(c(np.zeros((2, 2))), 0.8)
    assert c(1.0) == 0.8
    with pytest.raises(InputError, match="series1"):
        r.get("hertz")
    with pytest.raises(InputError, match="eps"):
        r.constant(1.2)


@pytest.mark.parametrize("func", [r.exact, r.fast, r.series, r.exact_direct])
def test_bad_x(func):
    with pytest.raises(InputError, match="x"):
        func(-0.1)
    with pytest.raises(InputError, match="x"):
        func([0.1, float("nan")])


def test_bad_order():
    with pytest.raises(InputError, match="order"):
        r.series(0.1, 3)


# ----------------------------------------------------------------- units
ICE = dict(young_modulus=7 * u.GPa, poisson_ratio=0.25)


def test_alpha_hand_calculation():
    # alpha = (3/2)^(3/2) Y sqrt(R/2) / ((m/2)(1 - nu^2)) for identical spheres
    R, m = 1e-3, 3.8e-6
    expect = 1.5**1.5 * 7e9 * math.sqrt(R / 2) / (m / 2 * (1 - 0.25**2))
    a = r.alpha(radius=R * u.m, mass=m * u.kg, **ICE)
    assert a.unit.is_equivalent(u.m**-0.5 / u.s**2)
    assert a.to_value(u.m**-0.5 / u.s**2) == pytest.approx(expect, rel=1e-13)
    # unequal spheres: R_eff, m_eff
    a2 = r.alpha(7 * u.GPa, 0.25, 1 * u.mm, 4 * u.g, radius2=3 * u.mm, mass2=12 * u.g)
    expect2 = 1.5**1.5 * 7e9 * math.sqrt(0.75e-3) / (3e-3 * (1 - 0.0625))
    assert a2.to_value(u.m**-0.5 / u.s**2) == pytest.approx(expect2, rel=1e-13)


def test_coefficient_units_invariant():
    si = r.coefficient(2.0 * u.m / u.s, 7e9 * u.Pa, 0.25, 1e-3 * u.m, 3.8e-6 * u.kg, 1e-4 * u.s)
    other = r.coefficient(
        2e-3 * u.km / u.s, 7 * u.GPa, 0.25, 1 * u.mm, 3.8e-3 * u.g, 0.1 * u.ms, law="exact"
    )
    assert other == pytest.approx(si, rel=1e-12)
    # and equals exact(x) with x computed by hand
    al = 1.5**1.5 * 7e9 * math.sqrt(0.5e-3) / (1.9e-6 * (1 - 0.0625))
    assert si == pytest.approx(r.exact(1e-4 * al**0.4 * 2.0**0.2), rel=1e-13)
    v = np.array([0.1, 1.0, 10.0]) * u.m / u.s
    e = r.coefficient(v, 7 * u.GPa, 0.25, 1 * u.mm, 3.8 * u.mg, 0.1 * u.ms)
    assert e.shape == (3,) and np.all(np.diff(e) < 0)


def test_coefficient_bad_units_and_ranges():
    args = (7 * u.GPa, 0.25, 1 * u.mm, 3.8 * u.mg, 0.1 * u.ms)
    with pytest.raises(InputError, match="impact_speed.*m / s"):
        r.coefficient(2 * u.m, *args)
    with pytest.raises(InputError, match="impact_speed.*Quantity"):
        r.coefficient(2.0, *args)
    with pytest.raises(InputError, match="young_modulus.*Pa"):
        r.coefficient(2 * u.m / u.s, 7 * u.kg, *args[1:])
    with pytest.raises(InputError, match="poisson_ratio"):
        r.coefficient(2 * u.m / u.s, 7 * u.GPa, 0.6, *args[2:])
    with pytest.raises(InputError, match="radius"):
        r.coefficient(2 * u.m / u.s, *args[:2], -1 * u.mm, *args[3:])
    with pytest.raises(InputError, match="dissipative_constant.*s"):
        r.coefficient(2 * u.m / u.s, *args[:4], 1 * u.m)
    with pytest.raises(InputError, match="restitution law"):
        r.coefficient(2 * u.m / u.s, *args, law="nope")
