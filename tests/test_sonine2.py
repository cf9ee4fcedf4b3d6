"""The corrected second-order theory ("sonine2") against independent forms and limits."""

import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from granular_dating import evolve
from granular_dating.kinetics import linear, sonine2
from granular_dating.physics import constants as c


def seed_form_rhs(t, y, delta):
    """[BP01] eqs. (26)/(27) written with tau_0 (time in tau_c(0)), corrected signs.

    Independent of the module: it transcribes the printed polynomials of eq. (26)
    (5/3 + 2/5 a2 + 7/500 a2^2 and 5/3 + 119/240 a2 + 1547/128000 a2^2, with the q1 term as
    printed) and evaluates mu2, mu4 of eq. (27) from the tables.
    """
    u, a2 = y
    tau0 = 5 / (16 * c.q0 * delta)
    du = -(u**1.6) * (5 / 3 + 2 / 5 * a2 + 7 / 500 * a2**2) / tau0 + c.q1 * delta * u**1.7 * (
        5 / 3 + 119 / 240 * a2 + 1547 / 128000 * a2**2
    ) / tau0
    r0 = 1 / (24 * np.sqrt(2 * np.pi) / 5 * c.q0 * delta * tau0)
    mu2, mu4 = sonine2.moments(delta * (2 * u) ** 0.1, a2)
    da2 = r0 * u**0.5 * mu2 * (1 + a2) - r0 * u**0.5 * mu4 / 5
    return [du, da2]


@pytest.mark.parametrize("delta", [0.02, 0.1, 0.2])
def test_seed_form_agrees_with_per_collision_form(delta):
    t = np.array([0.5, 2.0, 10.0, 50.0, 300.0])
    ref = solve_ivp(seed_form_rhs, (0, t[-1]), [1.0, 0.0], args=(delta,), t_eval=t,
                    method="Radau", rtol=1e-11, atol=1e-13)
    ev = evolve(t, delta, "sonine2", rtol=1e-11)
    np.testing.assert_allclose(ev.u, ref.y[0], rtol=1e-8)
    np.testing.assert_allclose(ev.a2, ref.y[1], rtol=0, atol=1e-10)


def test_tables_have_the_settled_signs():
    A, B = sonine2.coefficient_tables()
    assert np.all(A[2] < 0) and np.all(A[1] > 0)
    assert B[2, 0] < 0 and B[2, 1] < 0 and B[2, 2] > 0 and B[1, 2] < 0
    assert B[0, 1] == pytest.approx(4 * np.sqrt(2 * np.pi))


def _early_max(delta):
    t = np.linspace(0.01, 5, 200)
    return evolve(t, delta, "sonine2").a2.max()


def test_early_positive_maximum_appears_at_delta_015():
    """[BP01] Sec. 4: for delta >= 0.15 the early maximum of a2 is positive."""
    assert _early_max(0.15) > 0
    assert _early_max(0.14) < 0


def test_steady_state_and_relaxation_rate_at_small_delta():
    delta = 1e-6  # small enough that the slow drift of delta'(t) is negligible up to t = 40
    t = np.linspace(1, 12, 40)
    a2 = evolve(t, delta, "sonine2", rtol=1e-12).a2
    steady = -c.h * delta  # "steady state" of [BP01] eq. (31)
    late = evolve([40.0], delta, "sonine2", rtol=1e-12).a2[0]
    assert late == pytest.approx(steady, rel=2e-3)
    slope = np.polyfit(t, np.log(np.abs(a2 - late)), 1)[0]
    assert slope == pytest.approx(-8 / 15, rel=1e-3)


def test_late_time_power_law():
    """a2 -> -h delta (t/tau_0)^(-1/6) for t >> tau_0 ([BP01] eq. (32))."""
    delta = 1e-3
    tau0 = 5 / (16 * c.q0 * delta)  # [BP01] eq. (28)
    t = tau0 * np.array([1e4, 1e6])
    a2 = evolve(t, delta, "sonine2", rtol=1e-10).a2
    np.testing.assert_allclose(a2, linear.a2_long_time(t, delta), rtol=1e-2)
    ratio = a2[1] / a2[0]
    assert ratio == pytest.approx(100 ** (-1 / 6), rel=2e-3)


def test_requested_accuracy_is_reached():
    """rtol=1e-11 reaches 1e-9 relative in u and 1e-10 absolute in a2 (vs Radau at 1e-13)."""
    t = np.logspace(-2, 8, 30)
    for delta in (1e-3, 0.1, 0.3):
        ev = evolve(t, delta, "sonine2", rtol=1e-11)
        system = sonine2._System(delta)
        s = np.log1p(t)
        ref = solve_ivp(system.fun, (0, s[-1]), [0.0, 0.0], method="Radau", t_eval=s,
                        jac=system.jac, rtol=1e-13, atol=1e-14)
        assert np.max(np.abs(ev.u / np.exp(ref.y[0]) - 1)) < 1e-9
        assert np.max(np.abs(ev.a2 - delta * ref.y[1])) < 1e-10


@pytest.mark.parametrize("delta", [1e-8, 1e-4, 0.3])
def test_hard_cases_are_finite_and_quiet(delta):
    t = np.array([1e15, 0.0, 1e-12, 5.0, 5.0, 1e3])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ev = evolve(t, delta, "sonine2")
    assert np.all(np.isfinite(ev.u)) and np.all(np.isfinite(ev.a2))
    assert ev.u[1] == 1.0 and ev.a2[1] == 0.0
    assert ev.a2[3] == ev.a2[4]
    assert 0 < ev.u[0] < 1e-10
    scalar = evolve(5.0, delta, "sonine2")
    assert scalar.a2.shape == () and scalar.a2 == pytest.approx(ev.a2[3], rel=1e-6, abs=1e-14)


def test_linear_theory_is_the_small_delta_limit():
    """max|a2_sonine2 - a2_linear| / max|a2| shrinks in proportion to delta."""
    t = np.logspace(-1, 7, 60)
    rel = []
    deltas = [1e-4, 1e-3, 1e-2]
    for d in deltas:
        a = evolve(t, d, "sonine2", rtol=1e-11).a2
        b = evolve(t, d, "linear").a2
        rel.append(np.max(np.abs(a - b)) / np.max(np.abs(b)))
    ratios = np.array(rel[1:]) / np.array(rel[:-1])
    np.testing.assert_allclose(ratios, 10.0, rtol=0.15)
    # the temperature: linear theory includes the O(delta) correction, so the rest is O(delta^2)
    ru = [np.max(np.abs(evolve(t, d, "sonine2", rtol=1e-11).u / evolve(t, d, "linear").u - 1))
          for d in deltas]
    assert ru[2] < 1e-3 and ru[1] / ru[0] == pytest.approx(100, rel=0.3)


def test_tables_equal_the_settled_tables_of_moments():
    """The model's tables are those settled by quadrature in granular_dating.physics.moments."""
    from granular_dating.physics import moments

    A, B = sonine2.coefficient_tables()
    ref = moments.sonine2_tables()
    np.testing.assert_allclose(A, ref["A"], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(B, ref["B"], rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("a2", [-0.05, 0.0, 0.05])
def test_truncated_moments_approach_the_quadrature_to_third_order(a2):
    """|mu_sonine2 - mu_quadrature| = O(delta'^3) for the two-term eps (halving delta' -> /8)."""
    from granular_dating.physics import moments

    errs = []
    for dp in (0.02, 0.01):
        m2, m4 = sonine2.moments(dp, a2)
        errs.append((abs(m2 - moments.mu2(dp, a2, "series2")),
                     abs(m4 - moments.mu4(dp, a2, "series2"))))
    for k in range(2):
        assert errs[1][k] < errs[0][k] / 6  # ~ 8 for a cubic remainder
        assert errs[0][k] < 1e-3
