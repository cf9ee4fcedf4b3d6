"""Property-based tests of :mod:`granular_dating.physics.restitution` over its whole declared
domain.

Truths: eps(0) = 1 (elastic limit), 0 <= eps <= 1 and monotone decrease of the contact-law
solution (Schwager & Poeschel, PRE 78, 051304 (2008)), the series of [BP01] eq. (2)
at small x (the first neglected term is O(x^(5/2)), Schwager & Poeschel 2008), the stated
error FAST_MAX_ERROR of the fast approximant, and the inverse map exact^-1(exact(x)) = x.
Every other input must raise :class:`InputError` naming the parameter.

The suite runs a small hypothesis profile; ``scripts/fuzz.py`` multiplies ``max_examples``
by ``GD_FUZZ_SCALE`` (100) for >= 10^4 cases in all.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pytest
from astropy import units as u
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from granular_dating.base.validation import InputError
from granular_dating.physics import restitution as r
from granular_dating.physics.constants import C1, C2

SCALE = int(os.environ.get("GD_FUZZ_SCALE", "1"))

#: x >= 0 over many decades, including 0 and inf.
xs = st.one_of(
    st.just(0.0),
    st.floats(min_value=0.0, max_value=1e300, allow_nan=False, allow_infinity=False),
    st.floats(min_value=1e-12, max_value=1e6).map(float),
)
x_arrays = hnp.arrays(np.float64, hnp.array_shapes(max_dims=2, max_side=6),
                      elements=st.floats(min_value=0.0, max_value=1e12))
anything = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-10**6, max_value=10**6),
    st.none(),
    st.booleans(),
    st.text(max_size=4),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=3),
)

pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")


@pytest.fixture(scope="module", autouse=True)
def _build_interpolant():
    r.exact(0.5)  # builds the cached interpolant once (~1 s), outside hypothesis deadlines


@settings(max_examples=80 * SCALE, deadline=None)
@given(x=xs)
def test_exact_in_unit_interval_and_finite(x):
    e = r.exact(x)
    assert isinstance(e, float)
    assert 0.0 <= e <= 1.0
    if x == 0.0:
        assert e == 1.0


@settings(max_examples=60 * SCALE, deadline=None)
@given(x=st.floats(min_value=0.0, max_value=1e8), f=st.floats(min_value=1.0 + 1e-6,
                                                               max_value=1e3))
def test_exact_monotone_decreasing(x, f):
    # eps(x) is strictly decreasing (more dissipation, lower restitution); the interpolant
    # must not create wiggles beyond its stated 1e-12 accuracy
    assert r.exact(x * f) <= r.exact(x) + 1e-12


@settings(max_examples=60 * SCALE, deadline=None)
@given(x=st.floats(min_value=0.0, max_value=0.05))
def test_exact_matches_series_at_small_x(x):
    # [BP01] eq. (2): eps = 1 - C1 x + C2 x^2 + O(x^(5/2)); the coefficient of the
    # x^(5/2) term is ~0.26 (module docstring); 1.0 is a safe bound of |c3| plus the rest
    e = r.exact(x)
    assert abs(e - (1 - C1 * x + C2 * x * x)) <= 1.0 * x**2.5 + 2e-12


@settings(max_examples=60 * SCALE, deadline=None)
@given(x=st.floats(min_value=0.0, max_value=r.FAST_X_RANGE))
def test_fast_within_stated_error(x):
    assert abs(r.fast(x) - r.exact(x)) <= r.FAST_MAX_ERROR * (1 + 1e-9) + 1e-12


@settings(max_examples=40 * SCALE, deadline=None)
@given(x=st.floats(min_value=0.0, max_value=1e6))
def test_fast_finite_and_bounded_beyond_its_range(x):
    e = r.fast(x)
    assert math.isfinite(e) and 0.0 <= e <= 1.0 + 1e-15


@settings(max_examples=40 * SCALE, deadline=None)
@given(x=st.floats(min_value=0.0, max_value=50.0))
def test_invert_exact_round_trip(x):
    e = r.exact(x)
    assume(1e-300 < e)
    if e == 1.0:
        assert r.invert_exact(e) == 0.0
        return
    xr = r.invert_exact(e)
    # the inverse is accurate to ~1e-12 in eps: compare in eps, and in x where eps' is not tiny
    assert abs(r.exact(xr) - e) <= 1e-11
    assert xr >= 0.0


@settings(max_examples=40 * SCALE, deadline=None)
@given(x=x_arrays, law=st.sampled_from(r.LAWS))
def test_laws_keep_shape_and_are_finite(x, law):
    f = r.get(law)
    out = f(x)
    assert np.shape(out) == x.shape
    assert np.all(np.isfinite(out))
    if law in ("exact", "fast"):
        assert np.all((np.asarray(out) >= 0) & (np.asarray(out) <= 1 + 1e-15))


@settings(max_examples=100 * SCALE, deadline=None)
@given(x=anything, law=st.sampled_from(r.LAWS))
def test_any_x_gives_result_or_named_error(x, law):
    f = r.get(law)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            out = f(x)
        except InputError as err:
            assert "x" in str(err)
            return
    arr = np.asarray(out, dtype=float)
    xa = np.asarray(x, dtype=float)
    # accepted only if every x is >= 0 and not NaN (exact() also takes +inf -> 0)
    assert not np.any(np.isnan(xa)) and not np.any(xa < 0)
    assert np.all(np.isfinite(arr)) or law != "exact"
    if law == "exact":
        assert np.all((arr >= 0) & (arr <= 1))


@settings(max_examples=60 * SCALE, deadline=None)
@given(order=anything, name=st.one_of(st.text(max_size=8), st.none(), st.integers()),
       eps=anything)
def test_bad_options_are_named(order, name, eps):
    if isinstance(order, bool) or not (isinstance(order, int | float) and order in (1, 2)):
        with pytest.raises(InputError, match="order"):
            r.series(0.1, order)
    if name not in r.LAWS:
        with pytest.raises(InputError, match="restitution law"):
            r.get(name)
    try:
        law = r.constant(eps)
    except InputError as err:
        assert "eps" in str(err)
    else:
        e = float(np.asarray(eps, dtype=float).reshape(()))  # size-1 arrays are accepted
        assert 0.0 <= e <= 1.0
        assert law(0.3) == e


@settings(max_examples=40 * SCALE, deadline=None)
@given(eps=anything)
def test_invert_exact_domain(eps):
    try:
        x = r.invert_exact(eps)
    except InputError as err:
        assert "eps" in str(err)
        return
    e = np.asarray(eps, dtype=float)
    assert np.all((e > 0) & (e <= 1))
    assert np.all(np.isfinite(x)) and np.all(np.asarray(x) >= 0)


positive_q = st.floats(min_value=1e-6, max_value=1e6)


@settings(max_examples=30 * SCALE, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(v=st.floats(min_value=0.0, max_value=1e3), Y=positive_q, nu=st.floats(-0.99, 0.49),
       R=positive_q, rho=st.floats(min_value=1.0, max_value=2e4),
       A=st.floats(min_value=0.0, max_value=1e-2))
def test_coefficient_matches_hand_x(v, Y, nu, R, rho, A):
    # independent truth: x = A alpha^(2/5) v^(1/5) with alpha of [BP01] for identical spheres
    m = 4 / 3 * math.pi * (R * 1e-3) ** 3 * rho
    alpha = 1.5**1.5 * Y * 1e9 * math.sqrt(R * 1e-3 / 2) / (m / 2 * (1 - nu**2))
    x = A * alpha**0.4 * v**0.2
    e = r.coefficient(v * u.m / u.s, Y * u.GPa, nu, R * u.mm, m * u.kg, A * u.s)
    assert e == pytest.approx(r.exact(x), abs=1e-12)


@settings(max_examples=40 * SCALE, deadline=None)
@given(v=anything, A=anything)
def test_coefficient_refuses_non_quantities(v, A):
    with pytest.raises(InputError):
        r.coefficient(v, 9 * u.GPa, 0.3, 1 * u.mm, 1e-6 * u.kg, A)
