"""Tests of the DSMC of a mixture of grain sizes (granular_dating.simulation.mixture).

Independent truths:

* the monodisperse simulation (``simulate``) for one class, for two classes of identical
  grains, with a law object and in an expanding cloud;
* exact conservation laws: the energy of an elastic mixture (round-off), its equipartition
  ``T_k -> sum_j x_j T_j(0)``, the elastic expansion ``T = T(0) (t_e/(t + t_e))^2``;
* the hard-sphere collision frequencies of Maxwellian classes, ``n_b pi sigma_ab^2 <|g_ab|>``;
* the initial rates ``dT_a/dt(0)`` of Maxwellian classes, by one-dimensional quadrature of the
  energy exchange of a pair (derived in :func:`maxwellian_rates`), which for a constant
  restitution is the cooling rate ``zeta_i`` of Garzó & Dufty, PRE 60, 5706 (1999)
  (Maxwellian approximation; checked here in closed form);
* the Garzó & Dufty homogeneous cooling state ``zeta_1 = zeta_2`` for constant restitution;
* independent DSMC reference values of the viscoelastic mixture (slow).

Alpha of a pair is computed here from the material formula ``alpha = (3/2)^(3/2) Y
sqrt(R_eff) / (m_eff (1 - nu^2))`` with physical masses, not from the module.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from astropy import units as u
from scipy.integrate import quad
from scipy.optimize import brentq

from granular_dating.base.validation import InputError
from granular_dating.physics import laws, restitution
from granular_dating.simulation import (
    combine_mixtures,
    pair_x_scale,
    simulate,
    simulate_mixture,
)


# --------------------------------------------------------------------------- theory
def alpha_ratio(radii) -> np.ndarray:
    """``alpha_ab / alpha_00`` from the viscoelastic constant of a pair of one material."""
    young, nu, rho = 7.0e9, 0.3, 900.0  # any material: the ratio does not depend on it
    r = np.asarray(radii, dtype=float) * 0.37  # any length unit
    m = 4.0 / 3.0 * math.pi * rho * r**3
    r_eff = np.outer(r, r) / np.add.outer(r, r)
    m_eff = np.outer(m, m) / np.add.outer(m, m)
    alpha = 1.5**1.5 * young * np.sqrt(r_eff) / (m_eff * (1.0 - nu**2))
    return alpha / alpha[0, 0]


def rate_coefficients(radii, counts, temps0) -> np.ndarray:
    """``K_ab``: collisions per unit time (``tau_c(0)``) of one grain of ``a`` with class ``b``
    per unit ``|g|`` (velocities in ``sqrt(T0/m_0)``).

    Hard spheres: ``n_b pi sigma_ab^2 |g|`` with ``sigma_ab = R_a + R_b``; the time unit makes
    the mean over grains of ``sum_b n_b pi sigma_ab^2 <|g_ab|>_0`` equal to 1.  Finite-N
    fractions ``(N_b - [a == b]) / (N - 1)`` as in the Kac process.
    """
    r = np.asarray(radii, dtype=float)
    c = np.asarray(counts, dtype=float)
    n = c.sum()
    m = r**3
    th = np.asarray(temps0, dtype=float)
    sigma2 = np.add.outer(r, r) ** 2
    mean_g = np.sqrt(8.0 * np.add.outer(th / m, th / m) / math.pi)
    xb = (c[None, :] - np.eye(r.size)) / (n - 1.0)
    per_grain = np.sum(xb * sigma2 * mean_g, axis=1)
    return xb * sigma2 / (np.sum(c * per_grain) / n)


def maxwellian_rates(temps, masses, coef, eps_pair) -> np.ndarray:
    """``dT_a/dt`` of Maxwellian classes at temperatures ``temps`` (units T0, tau_c(0)).

    A collision of ``a`` with ``b`` along ``e`` (``g_n = g . e > 0``) changes the energy of
    ``a`` by ``m_a mu_ba (1 + eps) g_n [-(G . e) - mu_ba (1 - eps) g_n / 2]``
    (``mu_ba = m_b/(m_a + m_b)``, ``G`` the centre-of-mass velocity, ``v_a = G + mu_ba g``).
    For Maxwellian classes ``G`` and ``g`` are jointly Gaussian with
    ``E[G | g] = g (T_a - T_b) / (M s)``, ``s = T_a/m_a + T_b/m_b``, ``M = m_a + m_b``; the
    normal speed of colliding pairs has the rate density ``4 K_ab g_n phi_s(g_n)`` on
    ``g_n > 0`` (``phi_s`` the centred normal density of variance ``s``), so

        dT_a/dt = (2/3) sum_b 4 K_ab int_0^inf g^3 phi_s(g) m_a mu_ba (1 + eps_ab(g))
                  [-(T_a - T_b)/(M s) - mu_ba (1 - eps_ab(g))/2] dg.

    ``eps_pair[a][b]`` is a function of ``g_n`` (velocity units ``sqrt(T0/m_0)``).
    """
    k = len(temps)
    out = np.zeros(k)
    for a in range(k):
        for b in range(k):
            ma, mb = masses[a], masses[b]
            big_m, mu = ma + mb, mb / (ma + mb)
            s = temps[a] / ma + temps[b] / mb
            drift = (temps[a] - temps[b]) / (big_m * s)
            e_ab = eps_pair[a][b]

            def integrand(g, e_ab=e_ab, s=s, mu=mu, drift=drift, ma=ma):
                eps = e_ab(g)
                phi = math.exp(-g * g / (2 * s)) / math.sqrt(2 * math.pi * s)
                return g**3 * phi * ma * mu * (1 + eps) * (-drift - mu * (1 - eps) / 2)

            hi = 12.0 * math.sqrt(s)
            out[a] += 2.0 / 3.0 * 4.0 * coef[a, b] * quad(integrand, 0.0, hi, limit=200)[0]
    return out


def garzo_dufty_zeta(temps, masses, n_sigma2, alpha) -> np.ndarray:
    """Cooling rates ``zeta_i = -d ln T_i / dt`` of Maxwellian classes with constant
    restitution ``alpha_ij``, in the form of Garzó & Dufty, PRE 60, 5706 (1999):

        zeta_i = (8 sqrt(pi) / 3) v0 sum_j n_j sigma_ij^2 mu_ji (1 + alpha_ij)
                 ((theta_i + theta_j)/(theta_i theta_j))^(1/2)
                 [1 - (mu_ji / 2)(1 + alpha_ij)(theta_i + theta_j)/theta_j],

    ``theta_i = m_i v0^2 / (2 T_i)`` (``v0`` arbitrary), ``n_sigma2[i, j] = n_j sigma_ij^2``.
    """
    v0 = 1.3
    th = np.asarray(masses) * v0**2 / (2.0 * np.asarray(temps))
    k = len(temps)
    z = np.zeros(k)
    for i in range(k):
        for j in range(k):
            mu = masses[j] / (masses[i] + masses[j])
            z[i] += (8 * math.sqrt(math.pi) / 3 * v0 * n_sigma2[i, j] * mu * (1 + alpha[i][j])
                     * math.sqrt((th[i] + th[j]) / (th[i] * th[j]))
                     * (1 - mu / 2 * (1 + alpha[i][j]) * (th[i] + th[j]) / th[j]))
    return z


def hcs_ratio(radii, fractions, eps) -> float:
    """``T_2 / T_1`` of the homogeneous cooling state of two Maxwellian classes with constant
    restitution (Garzó & Dufty 1999: ``zeta_1 = zeta_2``), Boltzmann limit."""
    r = np.asarray(radii, dtype=float)
    m = r**3
    n_sigma2 = np.asarray(fractions)[None, :] * np.add.outer(r, r) ** 2
    alpha = [[eps, eps], [eps, eps]]

    def diff(gamma):
        z = garzo_dufty_zeta([1.0, gamma], m, n_sigma2, alpha)
        return z[0] - z[1]

    return brentq(diff, 0.05, 20.0, xtol=1e-13)


def const(e):
    return lambda g: e


def _initial_slopes(result, which="u"):
    """Per-run quadratic fits ``T_k(t) - T_k(0) = s t + c t^2``: mean slope and its error."""
    t = result.t
    runs = getattr(result, "runs_" + which)  # (n_runs, K, n)
    design = np.stack([t[1:], t[1:] ** 2], axis=1)
    k = runs.shape[1]
    mean, err = np.zeros(k), np.zeros(k)
    for a in range(k):
        d = runs[:, a, 1:] - runs[:, a, :1]
        slopes = np.linalg.lstsq(design, d.T, rcond=None)[0][0]
        mean[a] = slopes.mean()
        err[a] = slopes.std(ddof=1) / math.sqrt(slopes.size)
    return mean, err


# --------------------------------------------------------------------------- theory checks
def test_energy_exchange_quadrature_is_the_garzo_dufty_cooling_rate():
    # the quadrature of maxwellian_rates, for constant alpha_ij, against the closed form
    r = np.array([1.0, 1.7, 2.9])
    m = r**3
    temps = np.array([1.0, 1.4, 0.6])
    alpha = np.array([[0.9, 0.7, 0.8], [0.7, 0.6, 0.95], [0.8, 0.95, 1.0]])
    coef = rate_coefficients(r, [400, 300, 300], [1.0, 1.0, 1.0])
    rates = maxwellian_rates(temps, m, coef, [[const(alpha[a, b]) for b in range(3)]
                                             for a in range(3)])
    # n_j pi sigma^2 = K_ij (the rate of a pair per unit |g|)
    zeta = garzo_dufty_zeta(temps, m, coef / math.pi, alpha)
    np.testing.assert_allclose(-rates / temps, zeta, rtol=1e-9)


def test_pair_x_scale_is_the_viscoelastic_alpha_ratio():
    radii = [1.0, 2.0, 0.5, 4.0]
    np.testing.assert_allclose(pair_x_scale(radii), alpha_ratio(radii) ** 0.4, rtol=1e-12)
    np.testing.assert_allclose(pair_x_scale([2.0, 2.0]), np.ones((2, 2)), rtol=1e-15)
    # radii are relative to class 0
    np.testing.assert_allclose(pair_x_scale([3.0, 6.0]), pair_x_scale([1.0, 2.0]), rtol=1e-12)


# --------------------------------------------------------------------------- input errors
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"radii": [1.0, -2.0], "fractions": [0.5, 0.5]}, "radii"),
        ({"radii": [1.0, 0.0], "fractions": [0.5, 0.5]}, "radii"),
        ({"radii": [[1.0, 2.0]], "fractions": [0.5, 0.5]}, "radii"),
        ({"radii": [1.0, float("nan")], "fractions": [0.5, 0.5]}, "radii"),
        ({"radii": [1.0, 2.0], "fractions": [0.6, 0.6]}, "fractions must sum to 1"),
        ({"radii": [1.0, 2.0], "fractions": [1.2, -0.2]}, "fractions"),
        ({"radii": [1.0, 2.0], "fractions": [1.0]}, "fractions must have one"),
        ({"radii": [1.0, 2.0, 3.0], "fractions": [0.5, 0.5]}, "fractions must have one"),
        ({"radii": [1.0, 2.0], "fractions": [0.5, 0.5], "initial_temperatures": [1.0]},
         "initial_temperatures"),
        ({"radii": [1.0, 2.0], "fractions": [0.5, 0.5], "initial_temperatures": [1.0, -1]},
         "initial_temperatures"),
        ({"radii": [1.0, 2.0], "fractions": [0.999, 0.001]}, "n_particles"),
        ({"radii": [1.0, 2.0], "fractions": [0.5, 0.5], "epsilon": [[1.0, 0.9], [0.8, 1.0]]},
         "epsilon"),
        ({"radii": [1.0, 2.0], "fractions": [0.5, 0.5], "epsilon": 1.2}, "epsilon"),
        ({"radii": [1.0, 2.0], "fractions": [0.5, 0.5], "epsilon": 0.9, "delta": 0.1},
         "exactly one"),
        ({"radii": [1.0, 2.0], "fractions": [0.5, 0.5], "delta": 0.1,
          "initial_temperature": 1.0 * u.m**2 / u.s**2}, "initial_temperature"),
        ({"radii": [1.0, 2000.0], "fractions": [0.5, 0.5]}, "size ratio"),
    ],
)
def test_bad_input_is_a_one_line_input_error(kwargs, match):
    kw = dict(kwargs)
    if "delta" not in kw and "epsilon" not in kw:
        kw["epsilon"] = 0.9
    with pytest.raises(InputError, match=match) as info:
        simulate_mixture(1000, [1.0], progress=False, **kw)
    assert "\n" not in str(info.value)


def test_bad_counts_and_times():
    kw = {"radii": [1.0, 2.0], "fractions": [0.5, 0.5], "epsilon": 0.9}
    for n, t in ((1.5e3, [1.0]), (1, [1.0]), (1000, [-1.0]), (1000, [])):
        with pytest.raises(InputError):
            simulate_mixture(n, t, **kw)


# --------------------------------------------------------------------------- monodisperse limit
def _within(a, a_err, b, b_err, k=5.0):
    return np.all(np.abs(a - b) <= k * np.hypot(a_err, b_err))


T_MONO = (1.0, 5.0, 20.0)


@pytest.fixture(scope="module")
def mono_reference():
    """The monodisperse gas at delta = 0.15 (10 runs of 10^4 grains)."""
    return simulate(10_000, T_MONO, delta=0.15, seed=3, n_runs=10, progress=False)


def test_one_class_is_the_monodisperse_gas(mono_reference):
    mono = mono_reference
    mix = simulate_mixture(10_000, T_MONO, radii=[1.0], fractions=[1.0], delta=0.15, seed=4,
                           n_runs=10, progress=False)
    assert mix.u.shape == (1, 3) and mix.rate_normalisation == pytest.approx(1.0, abs=1e-15)
    assert _within(mix.u[0], mix.u_err[0], mono.u, mono.u_err)
    assert _within(mix.a2[0], mix.a2_err[0], mono.a2, mono.a2_err)
    assert _within(mix.collisions, 0.01 * mix.collisions, mono.collisions_per_particle, 0.0)
    assert mono.u[-1] < 0.9 and mono.a2[-1] < -0.01  # the gas did cool and drift


def test_two_classes_of_identical_grains_are_the_monodisperse_gas(mono_reference):
    mono = mono_reference
    mix = simulate_mixture(10_000, T_MONO, radii=[1.0, 1.0], fractions=[0.3, 0.7],
                           delta=0.15, seed=6, n_runs=10, progress=False)
    np.testing.assert_array_equal(mix.counts, [3000, 7000])
    for k in range(2):
        assert _within(mix.u[k], mix.u_err[k], mono.u, mono.u_err)
        assert _within(mix.a2[k], mix.a2_err[k], mono.a2, mono.a2_err)
    assert _within(mix.ratio[1], mix.ratio_err[1], 1.0, 0.0)


def test_law_object_one_class_is_the_monodisperse_law_gas():
    law = laws.bridges1984_frost()
    t0 = ((10.0 * law.scale) ** 2 / 2.0).to(u.m**2 / u.s**2)  # theta0 = 10
    t = [0.5, 2.0, 8.0]
    mono = simulate(10_000, t, law=law, initial_temperature=t0, seed=7, n_runs=10,
                    progress=False)
    mix = simulate_mixture(10_000, t, radii=[2.0], fractions=[1.0], law=law,
                           initial_temperature=t0, seed=8, n_runs=10, progress=False)
    assert mix.theta0 == pytest.approx(10.0, rel=1e-12) and mix.restitution == "power"
    assert _within(mix.u[0], mix.u_err[0], mono.u, mono.u_err)
    assert _within(mix.a2[0], mix.a2_err[0], mono.a2, mono.a2_err)
    assert mono.u[-1] < 0.7


def test_viscoelastic_law_object_is_the_delta_path_bit_for_bit():
    law = laws.Viscoelastic(0.15 * u.s**0.2 / u.m**0.2)
    t0 = 1.0 * u.m**2 / u.s**2  # delta = 0.15
    kw = {"radii": [1.0, 2.0], "fractions": [0.6, 0.4], "seed": 9, "n_runs": 2,
          "progress": False}
    a = simulate_mixture(5000, [0.5, 3.0], law=law, initial_temperature=t0, **kw)
    b = simulate_mixture(5000, [0.5, 3.0], delta=law.delta(t0), **kw)
    np.testing.assert_array_equal(a.runs_u, b.runs_u)
    np.testing.assert_array_equal(a.runs_a2, b.runs_a2)
    c = simulate_mixture(5000, [0.5, 3.0], law=laws.Constant(0.8), **kw)
    d = simulate_mixture(5000, [0.5, 3.0], epsilon=0.8, **kw)
    np.testing.assert_array_equal(c.runs_u, d.runs_u)


@pytest.mark.slow
def test_one_class_expanding_cloud_is_the_monodisperse_one():
    t = [1.0, 5.0, 30.0]
    mono = simulate(20_000, t, delta=0.2, expansion_time=4.0, seed=10, n_runs=10,
                    progress=False)
    mix = simulate_mixture(20_000, t, radii=[1.0], fractions=[1.0], delta=0.2,
                           expansion_time=4.0, seed=11, n_runs=10, progress=False)
    assert _within(mix.u[0], mix.u_err[0], mono.u, mono.u_err)
    assert _within(mix.a2[0], mix.a2_err[0], mono.a2, mono.a2_err)


# --------------------------------------------------------------------------- elastic mixtures
def test_elastic_mixture_conserves_energy_to_round_off():
    r = simulate_mixture(20_000, [0.0, 1.0, 10.0, 40.0], radii=[1.0, 2.0, 0.5],
                         fractions=[0.5, 0.2, 0.3], epsilon=1.0,
                         initial_temperatures=[1.0, 2.0, 0.4], seed=12, progress=False)
    u_mix0 = float(np.sum(r.fractions * r.initial_temperatures))
    np.testing.assert_allclose(r.u_mix, u_mix0, rtol=1e-12)
    assert r.collisions[-1] > 30  # many collisions happened
    # equipartition: each class at the conserved mixture temperature, within sampling noise
    tol = 5.0 * np.sqrt(2.0 / (3.0 * r.counts)) * u_mix0
    assert np.all(np.abs(r.u[:, -1] - u_mix0) < tol), (r.u[:, -1], u_mix0)


def test_elastic_expansion_cools_every_class_as_lambda_squared():
    t_e = 3.0
    t = np.array([0.5, 2.0, 10.0, 100.0])
    r = simulate_mixture(20_000, t, radii=[1.0, 3.0], fractions=[0.8, 0.2], epsilon=1.0,
                         expansion_time=t_e, seed=13, progress=False)
    lam2 = (t_e / (t + t_e)) ** 2
    np.testing.assert_allclose(r.u_mix, lam2, rtol=1e-12)
    # equal temperatures stay equal and Maxwellian: collisions per grain = theta(t)
    theta = t_e / 3.0 * (1.0 - (t_e / (t + t_e)) ** 3)
    n_coll = r.collisions * r.n_particles / 2
    assert np.all(np.abs(r.collisions - theta) < 5 * theta / np.sqrt(n_coll))


def test_collision_frequencies_of_maxwellian_classes():
    radii, counts = np.array([1.0, 3.0]), np.array([14_000, 6_000])
    r = simulate_mixture(20_000, [2.0], radii=radii, fractions=counts / counts.sum(),
                         epsilon=1.0, seed=14, n_runs=2, progress=False)
    m = radii**3
    coef = rate_coefficients(radii, counts, [1.0, 1.0])
    mean_g = np.sqrt(8.0 * np.add.outer(1.0 / m, 1.0 / m) / math.pi)
    per_class = np.sum(coef * mean_g, axis=1)  # collisions per grain per tau_c(0)
    assert float(np.sum(counts * per_class) / counts.sum()) == pytest.approx(1.0, rel=1e-12)
    got = r.class_collisions[:, 0] / 2.0
    n_events = r.class_collisions[:, 0] * counts * r.n_runs
    assert np.all(np.abs(got - per_class) < 4.5 * per_class / np.sqrt(n_events)), (got,
                                                                                 per_class)
    assert r.collisions[0] / 2.0 == pytest.approx(1.0, abs=4.5 / math.sqrt(2e4 * 2 * 2))
    assert per_class[1] > 1.5 * per_class[0]  # the big grains collide more: the test has power


def test_elastic_initial_energy_exchange_rate():
    """dT_k/dt(0) of an elastic mixture started at unequal temperatures."""
    radii, temps = np.array([1.0, 1.5]), np.array([2.0, 0.5])
    t = np.linspace(0.0, 0.3, 7)
    r = simulate_mixture(40_000, t, radii=radii, fractions=[0.6, 0.4], epsilon=1.0,
                         initial_temperatures=temps, seed=15, n_runs=8, progress=False)
    coef = rate_coefficients(radii, r.counts, temps)
    want = maxwellian_rates(temps, radii**3, coef, [[const(1.0)] * 2] * 2)
    got, err = _initial_slopes(r)
    assert np.all(np.abs(got - want) < 4.5 * err), (got, err, want)
    assert np.all(err < 0.03 * np.abs(want))  # the test has power
    # energy flows from the hot class to the cold one at the rate of the number ratio
    assert want[0] * r.counts[0] == pytest.approx(-want[1] * r.counts[1], rel=1e-9)


@pytest.mark.slow
def test_elastic_relaxation_to_equipartition():
    radii, temps = np.array([1.0, 2.0]), np.array([1.6, 0.4])
    t = np.array([0.5, 2.0, 5.0, 10.0, 40.0])
    r = simulate_mixture(100_000, t, radii=radii, fractions=[0.5, 0.5], epsilon=1.0,
                         initial_temperatures=temps, seed=16, n_runs=4, progress=False)
    gap = r.u[0] - r.u[1]
    assert np.all(np.diff(gap) < 0) and gap[0] > 0.5 and abs(gap[-1]) < 6 * r.u_err[0, -1]
    np.testing.assert_allclose(r.u[:, -1], 1.0, atol=6 * float(r.u_err[:, -1].max()))


# --------------------------------------------------------------------------- dissipative
@pytest.mark.parametrize("law", ["viscoelastic", "power"])
def test_initial_rates_with_per_pair_restitution(law):
    """dT_k/dt(0) with the pair scaling of a speed-dependent law, at unequal temperatures."""
    radii, temps = np.array([1.0, 2.0]), np.array([1.0, 1.5])
    ratio = alpha_ratio(radii) ** 2  # v_c,ab = v_c / ratio_ab
    if law == "viscoelastic":
        delta = 0.5
        kw = {"delta": delta}

        def eps_of(a, b):
            return lambda g: float(restitution.exact(delta * (ratio[a, b] * g) ** 0.2))
    else:
        obj = laws.bridges1984_frost()
        t0 = ((20.0 * obj.scale) ** 2 / 2.0).to(u.m**2 / u.s**2)  # theta0 = 20 for class 0
        k = 20.0 / math.sqrt(2.0)  # z = v_n / v_c = k g_n for class-0 pairs
        kw = {"law": obj, "initial_temperature": t0}

        def eps_of(a, b):
            return lambda g: float(obj.shape(np.array([k * ratio[a, b] * g]))[0])
    t = np.linspace(0.0, 0.3, 7)
    r = simulate_mixture(50_000, t, radii=radii, fractions=[0.5, 0.5],
                         initial_temperatures=temps, seed=17, n_runs=8, progress=False, **kw)
    coef = rate_coefficients(radii, r.counts, temps)
    want = maxwellian_rates(temps, radii**3, coef, [[eps_of(a, b) for b in range(2)]
                                                    for a in range(2)])
    no_scaling = maxwellian_rates(temps, radii**3, coef, [[eps_of(0, 0)] * 2] * 2)
    got, err = _initial_slopes(r)
    assert np.all(np.abs(got - want) < 4.5 * err), (got, err, want)
    # the pair scaling is resolved: without it the rates differ by many errors
    assert np.max(np.abs(no_scaling - want) / err) > 10


def _hcs_measurement(radii, fractions, eps, n, n_runs, seed):
    t = np.geomspace(30.0, 300.0, 6)
    r = simulate_mixture(n, t, radii=radii, fractions=fractions, epsilon=eps, seed=seed,
                         n_runs=n_runs, progress=False)
    late = r.collisions > 15  # the transient to the HCS lasts a few collisions per grain
    per_run = r.runs_u[:, 1, late] / r.runs_u[:, 0, late]
    per_run = per_run.mean(axis=1)
    return per_run.mean(), per_run.std(ddof=1) / math.sqrt(n_runs), r


def test_homogeneous_cooling_temperature_ratio_garzo_dufty():
    # mass ratio 2 at eps = 0.9: Maxwellian theory (a2 corrections neglected) within 1.5 %
    want = hcs_ratio([1.0, 2.0 ** (1 / 3)], [0.5, 0.5], 0.9)
    got, err, r = _hcs_measurement([1.0, 2.0 ** (1 / 3)], [0.5, 0.5], 0.9, 10_000, 6, 18)
    assert abs(got / want - 1) < 0.015 + 4 * err, (got, err, want)
    assert want > 1.03  # non-equipartition is resolved
    assert r.collisions[-1] > 25


@pytest.mark.slow
@pytest.mark.parametrize(("radii", "fractions", "eps"), [
    ([1.0, 2.0 ** (1 / 3)], [0.5, 0.5], 0.8),
    ([1.0, 2.0], [0.5, 0.5], 0.9),
    ([1.0, 2.0], [0.8, 0.2], 0.8),
])
def test_homogeneous_cooling_temperature_ratio_garzo_dufty_slow(radii, fractions, eps):
    want = hcs_ratio(radii, fractions, eps)
    got, err, _ = _hcs_measurement(radii, fractions, eps, 100_000, 6, 19)
    assert abs(got / want - 1) < 0.02 + 4 * err, (got, err, want)


@pytest.mark.slow
def test_viscoelastic_mixture_reference_values():
    """R = 1, 2 (equal numbers, delta_00 = 0.1) and R = 1, 2, 4 (numbers ~ R^-2.5,
    delta_00 = 0.15) against independent DSMC reference values of the same mixtures."""
    t = np.array([1.0, 5.0, 16.0, 45.0])
    r = simulate_mixture(100_000, t, radii=[1.0, 2.0], fractions=[0.5, 0.5], delta=0.1,
                         seed=20, n_runs=4, progress=False)
    ref_ratio = np.array([1.058, 1.173, 1.223, 1.212])
    ref_a2 = np.array([-0.017, -0.037, -0.032, -0.031])
    assert np.all(np.abs(r.ratio[1] - ref_ratio) < 5 * r.ratio_err[1] + 2e-3), r.ratio[1]
    assert np.all(np.abs(r.a2[0] - ref_a2) < 5 * r.a2_err[0] + 2e-3), r.a2[0]
    w = np.array([1.0, 2.0, 4.0]) ** -2.5
    r3 = simulate_mixture(200_000, t, radii=[1.0, 2.0, 4.0], fractions=w / w.sum(),
                          delta=0.15, seed=21, n_runs=4, progress=False)
    ref3 = np.array([1.094, 1.375, 1.719, 1.848])
    assert np.all(np.abs(r3.ratio[2] - ref3) < 5 * r3.ratio_err[2] + 3e-3), r3.ratio[2]


def test_combine_mixtures_merges_runs():
    kw = {"radii": [1.0, 2.0], "fractions": [0.5, 0.5], "epsilon": 0.9, "progress": False}
    a = simulate_mixture(2000, [1.0, 2.0], seed=1, **kw)
    b = simulate_mixture(2000, [1.0, 2.0], seed=2, n_runs=2, **kw)
    c = combine_mixtures([a, b])
    assert c.n_runs == 3 and c.runs_u.shape == (3, 2, 2)
    np.testing.assert_allclose(c.u, np.concatenate([a.runs_u, b.runs_u]).mean(axis=0))
    assert c.T is c.u and c.n_classes == 2
    with pytest.raises(InputError):
        combine_mixtures([a])
    with pytest.raises(InputError):
        combine_mixtures([a, simulate_mixture(2000, [1.0, 3.0], seed=3, **kw)])


def test_snapshots_hold_every_grain_with_its_class():
    r = simulate_mixture(3000, [1.0], radii=[1.0, 2.0], fractions=[0.5, 0.5], epsilon=0.8,
                         snapshot_times=[0.0, 1.0], seed=4, progress=False)
    assert r.snapshots.shape == (1, 2, 3000, 3) and r.classes.shape == (3000,)
    v0 = r.snapshots[0, 0]
    for k in range(2):
        vk = v0[r.classes == k]
        assert r.masses[k] * np.mean(np.sum(vk**2, axis=1)) / 3 == pytest.approx(1.0, rel=1e-9)
