"""Closed-form constants against the decimals printed in the paper."""

from math import gamma, pi, sqrt

import pytest

from granular_dating.physics import constants as c


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_c1_c2_match_printed_digits(name):
    """[BP01] eq. (5) prints C1 ~ 1.1534, C2 ~ 0.7982: the closed forms truncated."""
    printed = c.PRINTED[name]
    digits = len(repr(printed).split(".")[1])
    assert 0 <= getattr(c, name) - printed < 10**-digits


def test_q0_matches_printed_value():
    """q0 ~ 0.173318 ([BP01] after eq. (28)): equal to 1e-5 relative (closed form 0.1733196)."""
    assert c.q0 == pytest.approx(c.PRINTED["q0"], rel=1e-5)


def test_q1_and_h_against_the_printed_values():
    """h = 0.415964 is what the printed (slightly off) omega0 gives; the exact omega0 gives
    0.415967.  q1 is printed as 1.53445, but both the exact and the printed omegas give
    1.53450: the printed q1 is off by 3e-5 relative (docs/theory.md item 6)."""
    w0, w1 = c.PRINTED["omega0"], c.PRINTED["omega1"]
    h_printed_omegas = 2**0.1 * (5.6 - 5) * w0 / (4 * sqrt(2 * pi))
    assert abs(h_printed_omegas - c.PRINTED["h"]) < 1e-6
    assert abs(2**0.1 * w1 / w0 - c.q1) < 1e-5
    assert c.q1 == pytest.approx(c.PRINTED["q1"], rel=5e-5)
    assert c.h == pytest.approx(c.PRINTED["h"], rel=1e-5)


@pytest.mark.parametrize(("name", "closed"), [("omega0", 6.48567), ("omega1", 9.28579)])
def test_omegas_printed_slightly_off(name, closed):
    """docs/theory.md item 1: the printed 6.48562 and 9.28569 are off in the last digits."""
    value = getattr(c, name)
    assert abs(value - closed) < 5e-6
    assert abs(value - c.PRINTED[name]) > 4e-5


def test_h_needs_the_corrected_denominator():
    """docs/theory.md item 2: h with B01 = 4 sqrt(2 pi) is 0.415964; with 16 pi it is 0.0830."""
    num = 2 ** 0.1 * (5.6 * c.omega0 - 5 * c.omega0)
    assert abs(num / (4 * sqrt(2 * pi)) - 0.415964) < 5e-6
    assert abs(num / (16 * pi) - 0.0830) < 5e-4


def test_relations_between_constants():
    assert c.C2 == pytest.approx(0.6 * c.C1**2, rel=1e-15)
    assert c.q1 == pytest.approx(2**0.1 * c.omega1 / c.omega0, rel=1e-15)
    # q0 delta tau_0 relation of [BP01] eq. (28): r0^-1 = (24 sqrt(2pi)/5) q0 delta tau_0
    # with tau_0 = 5/(16 q0 delta): r0 = 2/(3 sqrt(2 pi))
    assert 1 / c.r0 == pytest.approx(24 * sqrt(2 * pi) / 5 * 5 / 16, rel=1e-14)
    assert c.C1 == pytest.approx(gamma(0.6) * sqrt(pi) / (2**0.2 * 5**0.4 * gamma(2.1)))


def test_h_equals_twelve_fifths_q0():
    """docs/theory.md item 4: the linear theory's prefactor 12/5 is h/q0 exactly."""
    assert c.h == pytest.approx(12 * c.q0 / 5, rel=1e-14)


def test_the_collision_factor_and_the_unit_of_a_alpha25():
    # docs/theory.md, "The moment equations": B tau_c(0) / u^(1/2) = sqrt(2) / (4 sqrt(pi)),
    # and (4/3) B = r0 u^(1/2); bit for bit, as the solvers used to write it
    assert c.b0 == sqrt(2) / (4 * sqrt(pi))
    assert 4 / 3 * c.b0 == pytest.approx(c.r0, rel=1e-15)
    import astropy.units as u

    assert u.Unit(c.A_ALPHA25_UNIT) == (u.s / u.m) ** 0.2
