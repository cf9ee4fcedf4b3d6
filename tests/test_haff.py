"""Constant restitution: Haff's law and the van Noije-Ernst a2."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from granular_dating import evolve
from granular_dating.kinetics.haff import a2_van_noije_ernst


def test_van_noije_ernst_values():
    assert a2_van_noije_ernst(1.0) == 0.0
    # docs/theory.md item 5: -0.01258 at eps = 0.8 with the corrected denominator
    assert a2_van_noije_ernst(0.8) == pytest.approx(-0.01258, abs=5e-6)
    # a2 changes sign at eps = 1/sqrt(2) (numerator 1 - 2 eps^2)
    assert a2_van_noije_ernst(0.70) > 0 > a2_van_noije_ernst(0.72)


@pytest.mark.parametrize("eps", [0.9, 0.8, 0.5])
def test_haff_law_solves_the_temperature_equation(eps):
    a2 = a2_van_noije_ernst(eps)
    mu2 = np.sqrt(2 * np.pi) * (1 - eps**2) * (1 + 3 * a2 / 16)
    b = np.sqrt(2) / (4 * np.sqrt(np.pi))
    t = np.array([0.3, 3.0, 30.0, 3000.0])
    sol = solve_ivp(lambda s, y: [-(2 / 3) * b * y[0] ** 1.5 * mu2], (0, t[-1]), [1.0],
                    t_eval=t, rtol=1e-12, atol=1e-14)
    ev = evolve(t, None, "haff", epsilon=eps)
    np.testing.assert_allclose(ev.u, sol.y[0], rtol=1e-9)
    assert np.all(ev.a2 == a2)


def test_elastic_gas_does_not_cool():
    ev = evolve([0.0, 1e10], None, "haff", epsilon=1.0)
    np.testing.assert_array_equal(ev.u, [1.0, 1.0])
