"""Tests of the DSMC of the homogeneous Boltzmann equation (granular_dating.simulation).

Every check compares with independent truth: the hard-sphere collision frequency
4 sqrt(pi) g2 sigma^2 n sqrt(T0) (= 1 per tau_c(0)), Haff's law, and the initial slope
da2/dt(0) computed here by one-dimensional quadrature of the collision integral of a
Maxwellian (no Sonine truncation; derivation in docs/validation.md), within statistical
errors estimated from independent seeds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from granular_dating.base.validation import InputError
from granular_dating.simulation import monodisperse as dsmc

RATE_C = math.sqrt(math.pi) / 4.0


def slope_quadrature(eps_of_s) -> float:
    """Exact da2/dt(0) (per tau_c(0)) of a Maxwellian at T0 = 1 for eps(g_n).

    With s = g_n the normal relative speed (flux-weighted: s ~ N(0, 2) restricted to s > 0,
    times 4 s), D(s) = (1 - eps^2) s^2:
    d<v^2>/dt = -C E[s+ D], d<v^4>/dt = 2 C E[s+ (-D (7/2 + s^2/4) + D^2/8)],
    da2/dt = (d<v^4>/dt - 10 d<v^2>/dt) / 15, C = sqrt(pi)/4.
    """

    def pdf(s):
        return math.exp(-s * s / 4.0) / math.sqrt(4.0 * math.pi)

    def dd(s):
        return (1.0 - eps_of_s(s) ** 2) * s * s

    d2 = -RATE_C * quad(lambda s: s * dd(s) * pdf(s), 0.0, np.inf)[0]
    d4 = 2 * RATE_C * quad(
        lambda s: s * (-dd(s) * (3.5 + s * s / 4.0) + dd(s) ** 2 / 8.0) * pdf(s), 0.0, np.inf
    )[0]
    return (d4 - 10.0 * d2) / 15.0


def van_noije_ernst_a2(eps: float) -> float:
    """a2 of van Noije & Ernst, d = 3 (docs/theory.md item 5, corrected sign of 41 eps)."""
    return 16 * (1 - eps) * (1 - 2 * eps**2) / (81 - 17 * eps + 30 * eps**2 * (1 - eps))


def test_slope_quadrature_constant_eps_closed_form():
    # independent closed form for constant eps (derivation: d<v^2>/dt = -k, d<v^4>/dt =
    # -11 k + 2 k^2, k = 1 - eps^2): da2/dt(0) = k (2k - 1) / 15; and the Haff cooling rate
    for eps in (0.5, 0.8, 0.95):
        k = 1 - eps**2
        assert slope_quadrature(lambda s, e=eps: e) == pytest.approx(k * (2 * k - 1) / 15, 1e-9)


def test_slope_quadrature_reproduces_physics_note():
    # docs/theory.md: untruncated slope at delta = 0.1 is -0.0103 per tau_c(0) (two-term eps)
    from granular_dating.physics import restitution

    law = restitution.get("series2")
    assert slope_quadrature(lambda s: law(0.1 * s**0.2)) == pytest.approx(-0.0103, abs=5e-5)


def test_initial_collision_rate_is_one_per_tau_c0():
    # elastic gas: T stays T0, each particle collides 4 sqrt(pi) g2 sigma^2 n sqrt(T0) times
    # per unit time = 1 per tau_c(0)
    n, t = 100_000, 1.0
    r = dsmc.simulate(n, [t], epsilon=1.0, seed=11, n_runs=2, progress=False)
    per_particle = r.collisions_per_particle[0] / t
    n_coll = r.collisions[0] * r.n_runs
    sigma = 1.0 / math.sqrt(n_coll)  # Poisson-like counting error (an upper bound)
    assert abs(per_particle - 1.0) < 4 * sigma
    assert r.u[0] == pytest.approx(1.0, abs=1e-9)  # energy conserved exactly


def test_collision_rate_scales_with_sqrt_temperature():
    # constant eps: the collision rate is sqrt(u) per tau_c(0); integrated,
    # collisions per particle = int_0^t sqrt(u) dt  (trapezoid on the measured u)
    t = np.linspace(0.0, 40.0, 41)
    r = dsmc.simulate(50_000, t, epsilon=0.7, seed=3, progress=False)
    expected = np.concatenate([[0.0], np.cumsum(np.diff(t) * 0.5 * (np.sqrt(r.u[1:]) +
                                                                     np.sqrt(r.u[:-1])))])
    got = r.collisions_per_particle
    assert np.all(np.abs(got[1:] - expected[1:]) / expected[1:] < 0.01)


def test_haff_law_and_constant_eps_a2():
    eps = 0.8
    t = np.array([0.0, 5.0, 10.0, 20.0, 30.0, 50.0, 70.0, 100.0])
    r = dsmc.simulate(50_000, t, epsilon=eps, seed=7, n_runs=4, progress=False)
    a2_ref = van_noije_ernst_a2(eps)
    tau_h = 6.0 / ((1 - eps**2) * (1 + 3 * a2_ref / 16))
    haff = (1 + t / tau_h) ** -2
    # Haff's law: the a2 correction of tau_H is 0.2 %; the a2-Sonine error of a2 (about
    # 0.002, docs/theory.md) changes u(100) by < 0.1 %: allowed as 0.001 relative
    rel = np.abs(r.u / haff - 1)
    assert np.all(rel[1:] < 4 * r.u_err[1:] / haff[1:] + 1e-3), rel
    # the scaled distribution is steady after a few collisions: a2 near van Noije-Ernst
    # (which is known to be ~15 % too small in magnitude at eps = 0.8: allow 0.004)
    late = r.runs_a2[:, t >= 10].mean(axis=1)
    a2_mean = late.mean()
    a2_err = late.std(ddof=1) / math.sqrt(late.size)
    assert a2_mean < 0
    assert abs(a2_mean - a2_ref) < 0.004 + 3 * a2_err
    # a2 does not drift (no age for constant eps): early and late windows agree
    early = r.runs_a2[:, (t >= 10) & (t <= 30)].mean(axis=1)
    later = r.runs_a2[:, t >= 50].mean(axis=1)
    diff = later - early
    assert abs(diff.mean()) < 4 * diff.std(ddof=1) / 2 + 1e-3


def _measured_slope(n, n_runs, seed, **kw):
    t = np.linspace(0.0, 0.6, 13)
    r = dsmc.simulate(n, t, seed=seed, n_runs=n_runs, progress=False, **kw)
    d = r.runs_a2 - r.runs_a2[:, :1]  # change since the impact, per run (noise cancels)
    design = np.stack([t[1:], t[1:] ** 2], axis=1)
    slopes = np.linalg.lstsq(design, d[:, 1:].T, rcond=None)[0][0]
    return slopes.mean(), slopes.std(ddof=1) / math.sqrt(n_runs)


@pytest.mark.parametrize(
    ("kw", "law"),
    [
        ({"epsilon": 0.5}, None),
        ({"delta": 0.2, "restitution": "exact"}, "exact"),
    ],
)
def test_initial_slope_matches_quadrature(kw, law):
    from granular_dating.physics import restitution

    if law is None:
        expected = slope_quadrature(lambda s: kw["epsilon"])
    else:
        f = restitution.get(law)
        expected = slope_quadrature(lambda s: f(kw["delta"] * s**0.2))
    got, err = _measured_slope(100_000, 48, 21, **kw)
    assert abs(got - expected) < 4 * err, (got, err, expected)
    assert err < 0.004  # the test has power


@pytest.mark.slow
@pytest.mark.parametrize("delta", [0.05, 0.1, 0.15, 0.2, 0.3])
def test_initial_slope_several_delta_precise(delta):
    from granular_dating.physics import restitution

    f = restitution.get("exact")
    expected = slope_quadrature(lambda s: f(delta * s**0.2))
    got, err = _measured_slope(200_000, 200, 100 + int(1000 * delta), delta=delta)
    assert abs(got - expected) < 4 * err, (got, err, expected)
    assert err < 0.001


def test_table_interpolation_accuracy():
    from granular_dating.physics import restitution

    law = restitution.get("exact")
    for delta in (0.01, 0.3):
        table, i_lo, shift = dsmc._eps_table(law, delta, 40.0)
        rng = np.random.default_rng(0)
        x = np.concatenate([
            rng.uniform(0, delta * 40.0**0.2, 3000),
            delta * 10.0 ** rng.uniform(-12, 0, 1000),
            [0.0, 1e-13, 1e-6, 1e-4],
        ])
        err = np.abs(dsmc.eps_interpolated(table, i_lo, shift, delta, x) - law(x))
        assert err.max() < 1e-8, (delta, err.max())


def test_impact_parameter_forms_agree():
    delta, u = 0.17, 0.013
    g_phys = np.array([0.01, 0.5, 2.0, 7.0])  # units sqrt(T0)
    v0 = math.sqrt(2 * u)  # thermal speed at T = u T0, units sqrt(T0)
    x1 = dsmc.impact_parameter(delta, g_phys)
    x2 = dsmc.impact_parameter(delta, g_phys / v0, u, reduced=True)
    np.testing.assert_allclose(x1, x2, rtol=1e-14)
    np.testing.assert_allclose(x1, delta * g_phys**0.2)


def test_moments_estimators_on_known_distributions():
    # Maxwellian: a2 = a3 = 0; the estimator errors are the scatter over samples
    rng = np.random.default_rng(5)
    vals = []
    for _ in range(30):
        w = rng.standard_normal((20_000, 3))
        p = np.array([np.mean(np.sum(w * w, 1) ** k) for k in range(1, 7)])
        vals.append(dsmc.moments_from_power_sums(p, w.shape[0]))
    vals = np.array(vals)
    assert abs(vals[:, 1].mean()) < 4 * vals[:, 1].std() / math.sqrt(30)
    assert abs(vals[:, 2].mean()) < 4 * vals[:, 2].std() / math.sqrt(30)
    # delta-method a2 error agrees with the scatter within 30 %
    assert vals[:, 4].mean() == pytest.approx(vals[:, 1].std(ddof=1), rel=0.3)
    # a distribution with known a2, a3: <c^4>, <c^6> by quadrature of phi (1 + a2 S2 + a3 S3)
    a2, a3 = 0.05, -0.03

    def s2(x):
        return x * x / 2 - 5 * x / 2 + 15 / 8

    def s3(x):
        return -(x**3) / 6 + 7 * x * x / 4 - 35 * x / 8 + 35 / 16

    def moment(p):
        # <c^p> with phi d^3c = (4/sqrt(pi)) c^2 exp(-c^2) dc
        def f(c):
            return (4 / math.sqrt(math.pi) * c ** (2 + p) * math.exp(-c * c)
                    * (1 + a2 * s2(c * c) + a3 * s3(c * c)))

        return quad(f, 0, np.inf)[0]

    # power sums in units where v0^2 = 2T: w = c v0 with T = 1 -> w^2 = 2 c^2
    p = np.array([moment(2 * k) * 2.0**k for k in range(1, 7)])
    u, a2_est, a3_est, _, _ = dsmc.moments_from_power_sums(p, 1)
    assert u == pytest.approx(1.0, abs=1e-9)
    assert a2_est == pytest.approx(a2, abs=1e-9)
    assert a3_est == pytest.approx(a3, abs=1e-9)


def test_seeded_runs_are_deterministic_and_seeds_differ():
    kw = dict(delta=0.1, restitution="series2", progress=False)
    r1 = dsmc.simulate(2000, [0.5, 3.0], seed=42, **kw)
    r2 = dsmc.simulate(2000, [0.5, 3.0], seed=42, **kw)
    r3 = dsmc.simulate(2000, [0.5, 3.0], seed=43, **kw)
    np.testing.assert_array_equal(r1.a2, r2.a2)
    np.testing.assert_array_equal(r1.collisions, r2.collisions)
    assert not np.array_equal(r1.a2, r3.a2)


def test_snapshots_and_combine():
    r = dsmc.simulate(3000, [0.0, 2.0], epsilon=0.9, seed=1, snapshot_times=[2.0],
                      progress=False)
    assert r.snapshots.shape == (1, 1, 3000, 3)
    w = r.snapshots[0, 0]
    assert np.sum(w * w) / (3 * 3000) == pytest.approx(r.u[1], rel=1e-12)
    r2 = dsmc.simulate(3000, [0.0, 2.0], epsilon=0.9, seed=2, progress=False)
    c = dsmc.combine([r, r2])
    assert c.n_runs == 2
    assert c.a2[1] == pytest.approx((r.a2[1] + r2.a2[1]) / 2)
    assert c.a2_err[1] == pytest.approx(abs(r.a2[1] - r2.a2[1]) / 2)
    # one run: its own sampling errors (u = <v^2>/3 over n grains: var = u^2 ((1 + a2) 5/3 - 1)
    # / n), no a3 error; combining it alone is refused by name
    assert r.u_err[1] == pytest.approx(
        r.u[1] * math.sqrt(((1 + r.a2[1]) * 5 / 3 - 1) / 3000), rel=0.1)
    assert np.all(np.isnan(r.a3_err)) and np.all(np.isfinite(c.a3_err))
    with pytest.raises(InputError, match="results must hold at least 2 runs"):
        dsmc.combine([r])


@pytest.mark.parametrize(
    ("kw", "word"),
    [
        (dict(n_particles=1, times=[1.0], epsilon=0.9), "n_particles"),
        (dict(n_particles=10.5, times=[1.0], epsilon=0.9), "n_particles"),
        (dict(n_particles=100, times=[-1.0], epsilon=0.9), "times"),
        (dict(n_particles=100, times=[1.0]), "delta"),
        (dict(n_particles=100, times=[1.0], epsilon=0.9, delta=0.1), "delta"),
        (dict(n_particles=100, times=[1.0], epsilon=1.5), "epsilon"),
        (dict(n_particles=100, times=[1.0], delta=-0.1), "delta"),
        (dict(n_particles=100, times=[1.0], delta=0.1, restitution="nope"), "nope"),
        (dict(n_particles=100, times=[1.0], epsilon=0.9, n_runs=0), "n_runs"),
    ],
)
def test_bad_input(kw, word):
    with pytest.raises(InputError, match=word):
        dsmc.simulate(**kw)


def test_maxwellian_sample_exact_moments_and_still_maxwellian():
    from scipy import stats

    v = dsmc.maxwellian_sample(20_000, np.random.default_rng(3))
    np.testing.assert_allclose(v.mean(axis=0), 0.0, atol=1e-9)
    w = v - v.mean(axis=0)
    p = np.array([np.mean(np.sum(w * w, 1) ** k) for k in range(1, 7)])
    u, a2, a3, _, _ = dsmc.moments_from_power_sums(p, w.shape[0])
    assert u == pytest.approx(1.0, abs=1e-12)
    assert abs(a2) < 1e-8
    assert abs(a3) < 5 * 3.0 / math.sqrt(w.shape[0])  # a3 untouched: sampling noise only
    # speeds still chi(3)-distributed; each component still N(0, 1)
    assert stats.kstest(np.sqrt(np.sum(v * v, 1)), stats.chi(3).cdf).pvalue > 1e-3
    assert stats.kstest(v[:, 0], stats.norm.cdf).pvalue > 1e-3
