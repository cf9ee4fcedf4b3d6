"""Collision moments and forward models for the measured restitution laws.

Independent truth: adaptive quadrature (scipy.integrate.quad, split at the kink) of the same
one-dimensional integrals; the direct quadrature for the piecewise tables; Haff's law and
the van Noije-Ernst a2 for a constant law; the exact theta0 scaling of a one-scale law.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from astropy import units as u
from scipy.integrate import IntegrationWarning, quad

from granular_dating.base.validation import InputError
from granular_dating.kinetics import evolve
from granular_dating.kinetics.closure import moment_table
from granular_dating.kinetics.haff import a2_van_noije_ernst
from granular_dating.physics import laws as L
from granular_dating.physics import moments

SQ = math.sqrt(2 * math.pi)
CM_S = u.cm / u.s

SHAPES = {
    "bridges": L.bridges1984_frost().restitution(),
    "power_steep": L.PowerLaw(1.5, "1 m/s").restitution(),
    "exponential": L.Exponential(0.9, "1 m/s").restitution(),
    "tabulated": L.Tabulated([0.1, 0.5, 2.0, 5.0] * CM_S, [0.95, 0.8, 0.6, 0.5]).restitution(),
}


def _reference(p: int, dp: float, eps, breaks) -> np.ndarray:
    """mu_p by adaptive quadrature in s, split at the breaks s = (x_b / delta')^5."""
    groups: dict[tuple[int, int], list] = {}
    for (n2, n3, j, k), c in moments.exact_terms()[p].items():
        groups.setdefault((n2, n3), []).append((j, k, float(c)))
    cuts = [(b / dp) ** 5 for b in breaks if (b / dp) ** 5 < 40]
    pts = sorted({0.0, 1.0, 3.0, 6.0, 10.0, 40.0, *cuts})
    out = np.zeros((3, 3))
    for (n2, n3), lst in groups.items():

        def f(s, lst=lst):
            w = 1.0 - float(eps(dp * s**0.2))
            return sum(c * s**k * math.exp(-s * s / 2) * w**j for j, k, c in lst)

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", IntegrationWarning)
            val = sum(quad(f, a, b, epsabs=0, epsrel=1e-13, limit=400)[0]
                      for a, b in zip(pts[:-1], pts[1:], strict=True))
        out[n2, n3] = -SQ * val
    return out


@pytest.mark.parametrize("name", list(SHAPES))
@pytest.mark.parametrize("dp", [0.3, 0.8, 1.0, 1.7, 4.0])
def test_moments_of_laws_against_adaptive_quadrature(name, dp):
    eps = SHAPES[name]
    coef = moments.coefficients(dp, eps)
    for p in moments.ORDERS:
        ref = _reference(p, dp, eps, eps.breaks_x)
        mask = np.abs(ref) > 1e-12 * np.abs(ref).max()
        np.testing.assert_allclose(coef.mu[p][mask], ref[mask], rtol=2e-10)


def test_without_the_split_a_kinked_law_loses_accuracy():
    """The same power law as a plain callable (one Gauss-Legendre piece) is 2e-4 off in
    mu_2 at delta' = 1: the split is what makes the kinked law accurate (the test can fail)."""
    eps = SHAPES["bridges"]

    def plain(x):
        return np.maximum(np.asarray(x, float), 1.0) ** (-5 * 0.234)

    ref = _reference(2, 1.0, eps, eps.breaks_x)[0, 0]
    assert abs(moments.coefficients(1.0, plain).mu[2][0, 0] / ref - 1) > 1e-5
    assert abs(moments.coefficients(1.0, eps).mu[2][0, 0] / ref - 1) < 1e-10


def test_constant_shape_is_the_exact_constant_path():
    c = moments.coefficients(0.7, L.Constant(0.8).restitution())
    m2 = c.mu[2]
    np.testing.assert_allclose(m2[0, 0], SQ * (1 - 0.8**2), rtol=1e-14)


def test_law_range_limits():
    eps = SHAPES["bridges"]
    with pytest.raises(InputError, match=r"delta_prime must be in \[0, 4\]"):
        moments.coefficients(4.5, eps)
    # the viscoelastic law keeps its limit
    with pytest.raises(InputError, match=r"delta_prime must be in \[0, 2\]"):
        moments.coefficients(2.5, "exact")


@pytest.mark.parametrize("name", list(SHAPES))
def test_law_table_against_direct_quadrature(name):
    eps = SHAPES[name]
    table = moment_table(eps, (2, 4, 6))
    rng = np.random.default_rng(11)
    dps = np.concatenate([rng.uniform(0.0, 4.0, 40), [0.0, 1e-3, 0.58, 1.0, 4.0]])
    direct = moments.coefficients(dps, eps)
    ref = np.stack([direct.inelastic[p] for p in (2, 4, 6)], axis=1)
    got = table.many(dps) - table.elastic[None]
    scale = np.abs(ref).reshape(dps.size, -1).max(axis=0)
    err = np.abs(got - ref).reshape(dps.size, -1)
    bound = 1e-9 * np.abs(ref).reshape(dps.size, -1) + 1e-11 * scale
    assert np.all(err <= bound)
    one = np.stack([table(float(d)) for d in dps])
    np.testing.assert_allclose(one, table.many(dps), rtol=1e-14, atol=1e-13)


# ----------------------------------------------------------------------------- forward models
def test_evolve_with_a_law_is_evolve_with_delta_eff_and_its_restitution():
    law = L.bridges1984_frost()
    T0 = (0.5 * u.mm / u.s) ** 2
    t = np.geomspace(1e-2, 1e5, 25)
    a = evolve(t, law=law, initial_temperature=T0, model="closure3")
    b = evolve(t, law.delta(T0), model="closure3", restitution=law.restitution())
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.a2, b.a2)
    assert a.delta == pytest.approx((5e-4 / 7.7e-5) ** 0.2, rel=1e-14)
    # the gas cools, and ever more slowly as impacts fall below v_c (elastic)
    assert np.all(np.diff(a.u) < 0)
    assert a.u[-1] > 0 and abs(a.a2).max() < 0.1


def test_theta0_scaling_same_curves_for_same_theta0():
    """Two gases of different T0 and v_c with the same theta0 give the same (u, a2) in
    t / tau_c(0) (to rounding of delta_eff)."""
    t = np.geomspace(1e-2, 1e5, 30)
    law1 = L.PowerLaw(0.234, "0.0077 cm/s")
    T1 = (0.3 * u.mm / u.s) ** 2
    law2 = L.PowerLaw(0.234, "0.4 m/s")
    T2 = (0.3e-3 * 0.4 / 7.7e-5 * u.m / u.s) ** 2
    assert law1.theta0(T1) == pytest.approx(law2.theta0(T2), rel=1e-13)
    a = evolve(t, law=law1, initial_temperature=T1, model="closure3")
    b = evolve(t, law=law2, initial_temperature=T2, model="closure3")
    np.testing.assert_allclose(a.u, b.u, rtol=1e-7)
    np.testing.assert_allclose(a.a2, b.a2, rtol=1e-6, atol=1e-9)
    # and a different theta0 gives a different curve (the test can fail)
    c = evolve(t, law=law1, initial_temperature=4 * T1, model="closure3")
    assert np.max(np.abs(c.u / a.u - 1)) > 0.1


def test_constant_law_through_closure3_is_haff():
    law = L.Constant(0.83)
    t = np.geomspace(1e-2, 1e6, 30)
    haff = evolve(t, law=law, model="haff")
    c3 = evolve(t, law=law, model="closure3")
    cl = evolve(t, law=law, model="closure")
    # Haff's u is within 2e-3 of the simulation (docs/validation.md); the closures too
    assert np.max(np.abs(c3.u / haff.u - 1)) < 2e-3
    assert np.max(np.abs(cl.u / haff.u - 1)) < 2e-3
    # late a2 of the a2 closure: the van Noije-Ernst value (the linearised steady state)
    assert cl.a2[-1] == pytest.approx(a2_van_noije_ernst(0.83), rel=2e-3)
    assert math.isnan(c3.delta)


def test_law_argument_refusals():
    law = L.bridges1984_frost()
    with pytest.raises(InputError, match="needs initial_temperature"):
        evolve([1.0], law=law, model="closure3")
    with pytest.raises(InputError, match="knows only the viscoelastic law"):
        evolve([1.0], law=law, initial_temperature=1e-8, model="sonine2")
    with pytest.raises(InputError, match="not both"):
        evolve([1.0], 0.1, law=law, initial_temperature=1e-8, model="closure3")
    with pytest.raises(InputError, match=r"theta0 = 9.183e\+04 of the power law is above 1024"):
        evolve([1.0], law=law, initial_temperature=(5 * u.m / u.s) ** 2, model="closure3")


def test_viscoelastic_law_through_evolve_is_the_old_path():
    vis = L.Viscoelastic(0.05 * (u.s / u.m) ** 0.2)
    t = np.geomspace(1e-2, 1e4, 10)
    T0 = 1.0 * u.m**2 / u.s**2
    a = evolve(t, law=vis, initial_temperature=T0, model="closure3", accelerate=False)
    b = evolve(t, 0.05, model="closure3", accelerate=False)
    np.testing.assert_array_equal(a.u, b.u)


def test_grid_solver_and_expanding_limit_with_a_law():
    """The banded many-delta solver (tables) and the expanding solver (t_e -> inf) agree with
    the single fixed-volume solve for a power law."""
    from granular_dating.kinetics import closure3

    law = L.bridges1984_frost()
    T0 = (0.3 * u.mm / u.s) ** 2
    t = np.geomspace(1e-2, 1e4, 15)
    deltas = np.array([law.delta(T0 * k) for k in (0.5, 2.0)])
    ug, a2g, _ = closure3.solve_grid(t, deltas, restitution=law.restitution())
    for i, k in enumerate((0.5, 2.0)):
        ev = evolve(t, law=law, initial_temperature=T0 * k, model="closure3", rtol=1e-11)
        np.testing.assert_allclose(ug[:, i], ev.u, rtol=1e-9)
        np.testing.assert_allclose(a2g[:, i], ev.a2, rtol=0, atol=1e-10)
    fixed = evolve(t, law=law, initial_temperature=T0, model="closure3")
    wide = evolve(t, law=law, initial_temperature=T0, model="closure3", expansion_time=1e12)
    np.testing.assert_allclose(wide.u, fixed.u, rtol=1e-7)
    np.testing.assert_allclose(wide.a2, fixed.a2, rtol=0, atol=1e-8)
