"""Expanding clouds (docs/theory.md, eqs. (E1)-(E15)): forward models and collision counts."""

from __future__ import annotations

import math

import astropy.units as u_
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from granular_dating.base.validation import InputError
from granular_dating.kinetics import evolve
from granular_dating.kinetics import expansion as ex
from granular_dating.kinetics.boltzmann import error_bound
from granular_dating.kinetics.closure3 import solve as closure3_solve
from granular_dating.kinetics.haff import a2_van_noije_ernst, inverse_haff_time

T = np.concatenate([[0.0], np.logspace(-2, 4, 25)])


def _sonine(k: int, x: np.ndarray) -> np.ndarray:
    if k == 2:
        return x * x / 2 - 2.5 * x + 15 / 8
    return -(x**3) / 6 + 1.75 * x * x - 35 / 8 * x + 35 / 16


@pytest.mark.parametrize("a2, a3", [(0.1, 0.0), (-0.2, 0.0), (0.0, 0.15), (-0.1, 0.08)])
def test_collision_factor_quadrature(a2, a3):
    """rho(a2, a3) (E10) against a direct quadrature of <|c1 - c2|> over f~ f~.

    Centre-of-mass and relative velocities C, g with angle x = cos(C, g); tensor Gauss-Legendre
    grid (independent of the exact polynomial-Gaussian algebra of the module)."""
    nc, ng, nx = 160, 160, 24
    xc, wc = np.polynomial.legendre.leggauss(nc)
    xg, wg = np.polynomial.legendre.leggauss(ng)
    xx, wx = np.polynomial.legendre.leggauss(nx)
    c = 3.0 * (xc + 1)
    wc = 3.0 * wc
    g = 6.0 * (xg + 1)
    wg = 6.0 * wg
    C, G, X = np.meshgrid(c, g, xx, indexing="ij")
    W = (wc[:, None, None] * wg[None, :, None] * wx[None, None, :]
         * C**2 * G**2 * np.exp(-2 * C**2 - G**2 / 2))
    c1 = C**2 + C * G * X + G**2 / 4
    c2 = C**2 - C * G * X + G**2 / 4

    def f(x):
        return 1 + a2 * _sonine(2, x) + a3 * _sonine(3, x)

    ratio = np.sum(W * G * f(c1) * f(c2)) / np.sum(W * G)
    assert ratio == pytest.approx(float(ex.collision_factor(a2, a3)), rel=1e-10)


def test_collision_factor_maxwell_mean_relative_speed():
    """The normalisation: <|c12|> = 2/sqrt(pi) sqrt(2)... i.e. nu tau_c(0) = 1 at t = 0."""
    evo = evolve(np.array([0.0, 1e-6, 1e-3]), 0.1, model="closure3", expansion_time=50.0)
    # N(s) = s to first order in s: one collision per tau_c(0) initially
    assert evo.collisions[1] == pytest.approx(1e-6, rel=1e-5)
    assert evo.collisions[2] == pytest.approx(1e-3, rel=1e-3)


@pytest.mark.parametrize("s_e", [0.5, 3.0, 40.0, 1e4])
@pytest.mark.parametrize("model", ["closure", "closure3"])
def test_elastic_limit_total(model, s_e):
    """Elastic gas (eps = 1): u = D^(2/3), a2 = 0, N(s) = (s_e/3)(1 - D(s)) (E12)."""
    t = np.array([0.1, 1.0, 10.0, s_e, 100 * s_e, 1e15])
    evo = evolve(t, 0.1, model=model, expansion_time=s_e, restitution=1.0, rtol=1e-10)
    d = (s_e / (t + s_e)) ** 3
    np.testing.assert_allclose(evo.collisions, (s_e / 3) * (1 - d), rtol=1e-7)
    np.testing.assert_allclose(evo.u, d ** (2 / 3), rtol=1e-7)
    np.testing.assert_allclose(evo.a2, 0.0, atol=1e-12)
    assert evo.collisions[-1] == pytest.approx(ex.elastic_total_collisions(s_e), rel=1e-7)


def test_viscoelastic_total_below_elastic_and_tends_to_it():
    """Dissipation cools the gas, so fewer collisions; as delta -> 0 the elastic total."""
    s_e = 30.0
    totals = [evolve([1e15], d, model="closure3", expansion_time=s_e).collisions[0]
              for d in (1e-6, 0.05, 0.2)]
    assert totals[0] == pytest.approx(s_e / 3, rel=1e-4)
    assert s_e / 3 > totals[1] > totals[2] > 0.5 * s_e / 3


def test_freeze_out_leaves_one_third_collision():
    """At s_f = s_e^(4/3) - s_e (nu = H) an elastic grain has 1/3 collision left (E13)."""
    for s_e in (8.0, 1e3):
        s_f = ex.elastic_freeze_out(s_e)
        evo = evolve(np.array([s_f, 1e15]), 0.1, model="closure3", expansion_time=s_e,
                     restitution=1.0, rtol=1e-10)
        assert evo.collisions[1] - evo.collisions[0] == pytest.approx(1 / 3, rel=1e-6)
        assert ex.elastic_collisions_left(s_f, s_e) == pytest.approx(1 / 3, rel=1e-12)
    assert ex.elastic_freeze_out(0.5) == 0.0


@pytest.mark.parametrize("model", [pytest.param("closure", marks=pytest.mark.slow), "closure3"])
def test_constant_eps_collapse(model):
    """Constant eps: a2 against collisions is the fixed-volume curve, and
    u = D^(2/3) u_fixed(N) (E14)."""
    s_e, eps = 15.0, 0.8
    t = np.logspace(-2, 3, 30)
    e = evolve(t, 0.1, model=model, expansion_time=s_e, restitution=eps, rtol=1e-10)
    n_exp = e.collisions
    # the fixed-volume curve on a fine grid, with its own collision count (quadrature)
    tf = np.concatenate([[0.0], np.logspace(-4, 2, 3000)])
    f = evolve(tf, 0.1, model=model, restitution=eps, rtol=1e-10)
    a2_at_n = np.interp(n_exp, f.collisions, f.a2)
    u_at_n = np.interp(n_exp, f.collisions, f.u)
    np.testing.assert_allclose(e.a2, a2_at_n, atol=2e-6)
    np.testing.assert_allclose(e.u, ex.dilution(t, s_e) ** (2 / 3) * u_at_n, rtol=2e-5)
    # and the viscoelastic gas does not collapse (delta' falls with the expansion cooling)
    v = evolve(t, 0.2, model=model, expansion_time=s_e)
    fv = evolve(tf, 0.2, model=model)
    assert np.max(np.abs(v.a2 - np.interp(v.collisions, fv.collisions, fv.a2))) > 1e-3


def test_haff_expanding_closed_form():
    """E15 against a numerical integration of Haff's law with drag and dilution."""
    eps, s_e = 0.7, 12.0
    gamma = inverse_haff_time(eps)
    rho = float(ex.collision_factor(a2_van_noije_ernst(eps)))

    def rhs(s, y):
        uu = math.exp(y[0])
        d = (s_e / (s + s_e)) ** 3
        return [-2 / (s + s_e) - 2 * gamma * math.sqrt(uu) * d, rho * math.sqrt(uu) * d]

    t = np.array([0.3, 3.0, 30.0, 300.0, 3e4])
    sol = solve_ivp(rhs, (0, t[-1]), [0.0, 0.0], t_eval=t, rtol=1e-12, atol=1e-14,
                    method="DOP853")
    evo = evolve(t, None, model="haff", epsilon=eps, expansion_time=s_e)
    np.testing.assert_allclose(evo.u, np.exp(sol.y[0]), rtol=1e-8)
    np.testing.assert_allclose(evo.collisions, sol.y[1], rtol=1e-8)
    # fixed volume: N = (rho/gamma) ln(1 + gamma s), against the generic Simpson quadrature
    fixed = evolve(t, None, model="haff", epsilon=eps)
    np.testing.assert_allclose(fixed.collisions, rho / gamma * np.log1p(gamma * t), rtol=1e-12)


@pytest.mark.parametrize("model", ["closure", "closure3", "boltzmann"])
def test_huge_expansion_time_is_fixed_volume(model):
    """s_e -> infinity gives back the fixed-volume models; None is the fixed-volume code."""
    f = evolve(T, 0.15, model=model)
    e = evolve(T, 0.15, model=model, expansion_time=1e14)
    if model == "boltzmann":
        # its corrections ramp in collisions N instead of t: a change well inside the
        # model's stated error (N = t (1 + O(1 - u)) while the ramps are on)
        bound, u_rel = error_bound(f.a2, 0.15)
        assert np.all(np.abs(e.a2 - f.a2) <= 0.2 * bound)
        assert np.all(np.abs(e.u / f.u - 1) <= 0.2 * u_rel)
    else:
        np.testing.assert_allclose(e.u, f.u, rtol=1e-6)
        np.testing.assert_allclose(e.a2, f.a2, rtol=1e-5, atol=1e-7)
    # the fixed-volume count (Simpson over the model's own solution, rho with a3 = 0)
    np.testing.assert_allclose(e.collisions, f.collisions, rtol=2e-4)
    assert f.expansion_time is None and e.expansion_time == 1e14


def test_none_is_bit_identical_to_fixed_volume_solver():
    u, a2 = closure3_solve(np.unique(T), 0.1)
    evo = evolve(T, 0.1, model="closure3", expansion_time=None, accelerate=False)
    assert np.array_equal(evo.u, u) and np.array_equal(evo.a2, a2)


def test_fixed_volume_collisions_quadrature_against_ode():
    """Fixed-volume N(s) (Simpson over a dense solve) against N integrated in the ODE."""
    t = np.array([0.5, 5.0, 50.0, 5e3, 5e6])
    f = evolve(t, 0.1, model="closure")
    e = evolve(t, 0.1, model="closure", expansion_time=1e15, rtol=1e-10)
    np.testing.assert_allclose(ex.quadrature_collisions(f), e.collisions, rtol=1e-6)
    np.testing.assert_allclose(f.collisions, e.collisions, rtol=1e-6)
    # at late times N grows like int u^(1/2) ~ s^(1/6): far below s
    assert f.collisions[-1] < 0.01 * t[-1]
    # shape and order of t are kept, repeats allowed; every model has a count
    g = evolve([50.0, 0.5, 50.0], 0.1, model="closure")
    np.testing.assert_allclose(g.collisions, f.collisions[[2, 0, 2]], rtol=1e-8)
    s2 = evolve(t, 0.01, model="sonine2")
    np.testing.assert_allclose(s2.collisions, evolve(t, 0.01, model="closure").collisions,
                               rtol=1e-3)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "abc", True,
                                 3.0 * u_.s, 3.0 * u_.dimensionless_unscaled])
def test_refuses_bad_expansion_time(bad):
    with pytest.raises(InputError, match="expansion_time"):
        evolve([1.0], 0.1, model="closure3", expansion_time=bad)


@pytest.mark.parametrize("model", ["sonine2", "linear", "table", "auto"])
def test_models_without_expansion_refuse(model):
    with pytest.raises(InputError, match="cannot describe an expanding cloud"):
        evolve([1.0], 0.1, model=model, expansion_time=10.0)


def test_collisions_left_and_frozen():
    s_e = 6.0
    assert ex.collisions_left(0.0, None) == math.inf
    assert ex.collisions_left(0.0, s_e) == pytest.approx(2.0)
    model_left = ex.collisions_left(0.0, s_e, delta=0.1)
    assert 1.5 < model_left < 2.0
    assert not ex.is_frozen(0.0, s_e)
    assert ex.is_frozen(10.0, s_e)  # (6/3) (6/16)^3 = 0.105
    assert ex.collisions_left(10.0, s_e) == pytest.approx(2 * (6 / 16) ** 3)


def test_solve_batch_rows_are_single_solves():
    """Many clouds at once (own delta, s_e and times per row) against one solve per row."""
    rng = np.random.default_rng(3)
    w = 6
    delta = rng.uniform(0.01, 0.3, w)
    s_e = np.exp(rng.uniform(np.log(0.5), np.log(1e4), w))
    t = np.exp(rng.uniform(np.log(0.01), np.log(1e5), (w, 7)))
    t[0, 0] = 0.0
    b = ex.solve_batch(t, delta, s_e)
    for i in range(w):
        order = np.argsort(t[i])
        one = ex.solve_closure(t[i][order], delta[i], s_e[i], model="closure3", rtol=1e-11)
        for key in ("u", "a2", "a3", "collisions"):
            np.testing.assert_allclose(b[key][i][order], one[key], rtol=1e-6, atol=1e-10)
    assert b["u"][0, 0] == 1.0 and b["collisions"][0, 0] == 0.0


# --------------------------------------------------------------------------- the table
def test_expansion_table_time_variable():
    """xi maps [0, inf) onto [0, 1]: ln(1 + s) / ln(1 + 5 s_e) while s << s_e, the frozen end
    at 1; times_of inverts it."""
    from granular_dating.kinetics import expansion_table as et

    for s_e in (1e-3, 2.0, 1e4, 1e8):
        s = np.array([0.0, 1e-4, 0.1, 1.0, 10.0, 1e3, 1e6, 1e12])
        xi = et.time_variable(s, s_e)
        assert xi[0] == 0.0 and np.all(np.diff(xi) > 0) and np.all(xi < 1)
        np.testing.assert_allclose(et.times_of(xi, s_e)[1:], s[1:], rtol=1e-6)
        assert et.times_of(np.array([1.0]), s_e)[0] == et.S_END
    early = et.time_variable(np.array([0.5]), 1e8)[0] * math.log1p(5e8)
    assert early == pytest.approx(math.log1p(0.5), rel=1e-8)
    np.testing.assert_allclose(et.elastic_count(np.array([1e-6, 1e20]), 30.0),
                               [1e-6, 10.0], rtol=1e-5)


@pytest.mark.slow  # builds the production tables: a minute each on a fresh cache
@pytest.mark.parametrize("model", ["boltzmann", "closure3"])
def test_expansion_table_bound_on_a_fresh_sample(model):
    """The stated error of the expanding table holds on a fresh random sample (inside the
    box, on its faces and at its corners, at random times and at both ends of the time
    axis) against single solves at rtol = 1e-10."""
    from granular_dating.kinetics import expansion_table as et

    info = et.info(model)
    # closure3's box reaches delta = 0.5, where a2 and its curvature in ln delta are largest
    assert info.max_abs_a2_error <= (1e-5 if model == "boltzmann" else 5e-5)
    assert info.max_rel_u_error <= 1e-4
    assert info.n_checked > 10**5
    e_a2, e_u = et.measure_error(model, seed=31, n_inside=8, n_face=1)
    assert e_a2 <= info.max_abs_a2_error and e_u <= info.max_rel_u_error
    corners = et._sample_points(model, np.random.default_rng(0), 1, 1)[-4:]
    np.testing.assert_allclose(sorted(corners[:, 0]), [1e-4, 1e-4] + [et.delta_max(model)] * 2)
    np.testing.assert_allclose(sorted(corners[:, 1]), [1e-6, 1e-6, 1e8, 1e8])


def test_a_coarse_expansion_table_states_a_true_bound(coarse_expansion_table):
    """The build and its certification on a coarse grid: the stated error (twice the largest
    measured on every cell centre and edge midpoint) holds on fresh random samples, faces and
    corners included, against single solves at rtol = 1e-10; and it is larger than the
    production grid's, as a coarser grid must be.  Rows outside the box (delta < 1e-4,
    s_e < 1e-6 or > 1e8) are the direct solve, bit for bit; rows inside are the table (the
    box is the production one)."""
    et = coarse_expansion_table
    info = et.info("boltzmann")
    assert info.n_checked > 1000
    assert 1e-5 < info.max_abs_a2_error < 0.05 and info.max_rel_u_error < 0.2
    for seed in (5, 6):
        e_a2, e_u = et.measure_error("boltzmann", seed=seed, n_inside=3, n_face=1)
        assert e_a2 <= info.max_abs_a2_error and e_u <= info.max_rel_u_error
    s = np.tile(np.array([0.0, 0.5, 3.0, 40.0, 1e3]), (4, 1))
    delta = np.array([0.1, 5e-5, 0.1, 0.1])
    s_e = np.array([30.0, 30.0, 1e-7, 1e9])
    u, a2 = et.solve_batch(s, delta, s_e)
    u_d, a2_d = ex.forward_expanding(s[1:], delta[1:], s_e[1:], "boltzmann")
    assert np.array_equal(u[1:], u_d) and np.array_equal(a2[1:], a2_d)
    u_t, a2_t = et._evaluate(et.load("boltzmann"), s[:1], delta[:1], s_e[:1])
    assert np.array_equal(u[:1], u_t) and np.array_equal(a2[:1], a2_t)
    assert u[0, 0] == 1.0 and a2[0, 0] == 0.0
    with pytest.raises(InputError, match="expanding table"):
        et.solve_batch(s, delta, s_e, model="sonine2")
