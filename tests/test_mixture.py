"""Tests of the mixture kinetic model (``kinetics.evolve_mixture``, ``physics.mixture_moments``).

Independent truth: the monodisperse collision moments and the ``"closure"`` model (one class,
or several identical classes); exact tensor Gauss-Hermite averages of the pair integrand (the
stored reduction); Monte Carlo sampling of pair collisions (the whole reduction, restitution
included); the closed-form energy transfer between Maxwellian classes (the elastic relaxation to
equipartition and its initial rate; the homogeneous-cooling temperature ratio of Garzó & Dufty,
PRE 60, 5706 (1999), for constant restitution); the mixture DSMC (shipped measurements,
``granular_dating/data/mixture_dsmc.npz``, docs/mixtures.md) for the stated error.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from granular_dating.base.validation import InputError
from granular_dating.kinetics import evolve, evolve_mixture, mixture_error
from granular_dating.kinetics import mixture as mix
from granular_dating.physics import mixture_moments as mm
from granular_dating.physics import moments
from granular_dating.physics.laws import Constant, PowerLaw, Viscoelastic
from granular_dating.physics.restitution import exact

from ._dating_cases import script_module

SQRT_2PI = math.sqrt(2.0 * math.pi)


# ----------------------------------------------------------------------------- pair moments
@pytest.mark.parametrize("dp", [0.0, 0.05, 0.3, 1.0])
def test_one_class_pair_moments_are_the_monodisperse_moments(dp):
    """For p = q, mu = 1/2: M2 = -mu2/(2 sqrt(2 pi)), M4 = -mu4/(2 sqrt(2 pi)) (docs/moments.md)
    and M6 likewise, and M0 the collision factor (E10) of docs/theory.md."""
    for a, b in ((0.0, 0.0), (0.12, 0.0), (-0.07, 0.0), (0.05, 0.03), (-0.02, -0.04)):
        m0, m2, m4, m6 = (mm.pair_moment(p, dp, a, a, 0.5, 0.5, a3_i=b, a3_j=b)
                          for p in (0, 2, 4, 6))
        for got, mono in ((m2, moments.mu2), (m4, moments.mu4), (m6, moments.mu6)):
            want = -mono(dp, a, a3=b) / (2 * SQRT_2PI)
            assert got == pytest.approx(want, rel=1e-11, abs=1e-14)
        rho = (1 - a / 16 - b / 64 - 15 / 1024 * a * a - 35 / 2048 * a * b
               - 105 / 16384 * b * b)
        assert m0 == pytest.approx(rho, rel=1e-13)


def _hermite_average(order, s, w, p, q, mu, ai, aj, bi, bj, n=12):
    """< F_i F_j Delta psi > over G ~ N(0, I_3), (hx, hy) ~ N(0, I_2) by tensor Gauss-Hermite
    (exact for these polynomials), at fixed s and w = 1 - eps."""
    x, wt = np.polynomial.hermite_e.hermegauss(n)
    wt = wt / wt.sum()
    grids = np.meshgrid(*([x] * 5), indexing="ij")
    weight = np.ones_like(grids[0])
    for k, _ in enumerate(grids):
        shape = [1] * 5
        shape[k] = n
        weight = weight * wt.reshape(shape)
    gx, gy, gz, hx, hy = grids
    hz = -s
    li = [q * gx + p * hx, q * gy + p * hy, q * gz + p * hz]
    lj = [p * gx - q * hx, p * gy - q * hy, p * gz - q * hz]
    ci2 = sum(v * v for v in li) / 2
    cj2 = sum(v * v for v in lj) / 2

    def s2(c):
        return c * c / 2 - 5 * c / 2 + 15 / 8

    def s3(c):
        return -(c**3) / 6 + 7 * c * c / 4 - 35 * c / 8 + 35 / 16

    ff = (1 + ai * s2(ci2) + bi * s3(ci2)) * (1 + aj * s2(cj2) + bj * s3(cj2))
    vi = [p * v for v in li]
    v2 = sum(v * v for v in vi)
    vz_new = vi[2] + mu * (2 - w) * s
    v2_new = vi[0] ** 2 + vi[1] ** 2 + vz_new**2
    delta = {0: np.ones_like(v2), 2: v2_new - v2, 4: v2_new**2 - v2**2,
             6: v2_new**3 - v2**3}[order]
    return float(np.sum(weight * ff * delta))


def test_stored_reduction_against_gauss_hermite():
    """The rational coefficients reproduce the exact Gaussian average at fixed (s, w)."""
    rng = np.random.default_rng(11)
    for _ in range(3):
        s, w = rng.uniform(0.2, 3.0), rng.uniform(0.0, 0.8)
        th, mu = rng.uniform(0.05, 0.95), rng.uniform(0.02, 0.98)
        ai, aj, bi, bj = rng.uniform(-0.2, 0.2, 4)
        p, q = math.sqrt(th), math.sqrt(1 - th)
        for order in mm.ORDERS:
            t = mm.pair_terms()[order]
            # Int s^k e^(-s^2/2) w^j ds -> the integrand per unit Rayleigh weight s e^(-s^2/2)
            point = np.array([s ** (k - 1) * w**j for j, k in t.jk])
            got = float(mm.evaluate(order, ai, aj, p, q, mu, point, bi, bj))
            want = _hermite_average(order, s, w, p, q, mu, ai, aj, bi, bj)
            assert got == pytest.approx(want, rel=1e-10, abs=1e-12), (order, s, w, th, mu)


def _sample_class(rng, n, var, a2, a3):
    """Velocities of a Maxwellian class (variance ``var`` per component) and the Sonine
    weights ``1 + a2 S2(c^2) + a3 S3(c^2)``."""
    v = rng.normal(0.0, math.sqrt(var), (n, 3))
    c = np.sum(v * v, axis=1) / (2 * var)
    return v, (1 + a2 * (c * c / 2 - 5 * c / 2 + 15 / 8)
               + a3 * (-(c**3) / 6 + 7 * c * c / 4 - 35 * c / 8 + 35 / 16))


@pytest.mark.parametrize("law", ["exact", 0.7])
def test_pair_moments_against_monte_carlo_collisions(law):
    """Pair collisions sampled in the 9-D space (v_i, v_j, e), with the collision rule of the
    mixture and eps at the normal relative speed, against the reduced 1-D quadrature."""
    rng = np.random.default_rng(5)
    n = 400_000
    s_i, s_j, mu, ai, aj, bi, bj, dp = 0.3, 0.7, 0.2, 0.15, -0.1, 0.04, -0.03, 0.45
    S = s_i + s_j
    vi, fi = _sample_class(rng, n, s_i, ai, bi)
    vj, fj = _sample_class(rng, n, s_j, aj, bj)
    e = rng.normal(size=(n, 3))
    e /= np.linalg.norm(e, axis=1)[:, None]
    gn = np.sum((vi - vj) * e, axis=1)
    approach = gn < 0
    speed = np.abs(gn)
    x = dp * (speed / math.sqrt(S)) ** 0.2
    eps = exact(x) if law == "exact" else np.full(n, law)
    vi_new = vi - (mu * (1 + eps) * gn)[:, None] * e
    v2, v2n = np.sum(vi * vi, axis=1), np.sum(vi_new * vi_new, axis=1)
    # d<psi>/dt / nu_ij = 4 pi E[F_i F_j Theta |g.e| Delta psi] / sqrt(8 pi S)
    base = fi * fj * approach * speed * 4 * math.pi / math.sqrt(8 * math.pi * S)
    for order, dpsi in ((0, np.ones(n)), (2, (v2n - v2) / S), (4, (v2n**2 - v2**2) / S**2),
                        (6, (v2n**3 - v2**3) / S**3)):
        sample = base * dpsi
        mc, err = sample.mean(), sample.std() / math.sqrt(n)
        want = float(mm.pair_moment(order, dp, ai, aj, s_i / S, mu, law, bi, bj))
        assert abs(mc - want) < 4.5 * err, (order, mc, want, err)


def test_table_against_direct_quadrature():
    """The speed-integral table agrees with the direct quadrature between its nodes."""
    rng = np.random.default_rng(2)
    dps = np.concatenate([rng.uniform(0.0, 2.0, 25), [1e-4, 0.01, 2.0]])
    for law in ("exact", PowerLaw(0.234, v_c="1 m/s").restitution()):
        table = mix.speed_table(law)
        got = table.many(dps)
        want = mm.speed_integrals(dps, law, table.jk)
        scale = np.max(np.abs(want), axis=0)
        assert np.all(np.abs(got - want) <= 1e-8 * np.abs(want) + 1e-10 * scale)


# ----------------------------------------------------------------------------- one class
@pytest.mark.parametrize(("delta", "model"), [(0.05, "closure"), (0.3, "closure"),
                                               (0.1, "closure3"), (0.3, "closure3")])
def test_one_class_is_the_monodisperse_closure(delta, model):
    t = np.array([0.0, 0.3, 1.0, 5.0, 30.0, 300.0, 1e4, 1e7])
    mixt = evolve_mixture(t, delta, [1.0], [1.0], model=model, rtol=1e-9)
    mono = evolve(t, delta, model, accelerate=False)
    assert mixt.u.shape == (1, t.size)
    np.testing.assert_allclose(mixt.u[0], mono.u, rtol=5e-7)
    np.testing.assert_allclose(mixt.a2[0], mono.a2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(mixt.collisions, mono.collisions, rtol=5e-7)


def test_identical_classes_are_one_class():
    t = np.array([0.5, 5.0, 50.0, 5e3])
    mixt = evolve_mixture(t, 0.1, [2.0, 2.0, 2.0], [0.2, 0.5, 0.3], model="closure", rtol=1e-9)
    mono = evolve(t, 0.1, "closure", accelerate=False)
    for k in range(3):
        np.testing.assert_allclose(mixt.u[k], mono.u, rtol=5e-7)
        np.testing.assert_allclose(mixt.a2[k], mono.a2, atol=1e-9)


def test_one_class_with_a_power_law_is_the_closure_of_that_law():
    law = PowerLaw(0.234, v_c="1 m/s")
    T0 = 3.0
    t = np.array([1.0, 10.0, 100.0, 1e4])
    mixt = evolve_mixture(t, None, [1.0], [1.0], model="closure", law=law, initial_temperature=T0,
                          rtol=1e-9)
    mono = evolve(t, model="closure", law=law, initial_temperature=T0, accelerate=False)
    np.testing.assert_allclose(mixt.u[0], mono.u, rtol=2e-6)
    np.testing.assert_allclose(mixt.a2[0], mono.a2, atol=1e-8)


def test_viscoelastic_law_is_the_default():
    law = Viscoelastic("0.05 s(1/5) / m(1/5)")
    t = np.array([1.0, 20.0])
    a = evolve_mixture(t, None, [1, 3], [0.7, 0.3], law=law, initial_temperature=2.0)
    b = evolve_mixture(t, law.delta(2.0), [1, 3], [0.7, 0.3])
    np.testing.assert_allclose(a.u, b.u, rtol=1e-12)


# ----------------------------------------------------------------------------- Maxwellian limits
def _maxwell_rates(u, masses, radii, x, eps):
    """Closed-form d ln T_i/dt of Maxwellian classes, constant eps, in units of 1/tau_c(0):
    with s_k = T_k/m_k, nu_ij ~ x_j (R_i + R_j)^2 sqrt(s_i + s_j) and mu = m_j/(m_i + m_j),
    d<v_i^2>/dt = nu_ij [2 mu^2 (1+eps)^2 (s_i + s_j) - 4 mu (1+eps) s_i]."""
    s = u / masses
    sig = radii[:, None] + radii[None, :]
    s0 = 1 / masses[:, None] + 1 / masses[None, :]
    z = np.sum(x[:, None] * x[None, :] * sig**2 * np.sqrt(s0))
    S = s[:, None] + s[None, :]
    nu = x[None, :] * sig**2 * np.sqrt(S) / z
    mu = masses[None, :] / (masses[:, None] + masses[None, :])
    dv2 = nu * (2 * mu**2 * (1 + eps) ** 2 * S - 4 * mu * (1 + eps) * s[:, None])
    return np.sum(dv2, axis=1) / (3 * s)


@pytest.mark.parametrize("model", ["maxwell", "closure", "closure3"])
def test_elastic_mixture_relaxes_to_equipartition(model):
    radii = np.array([1.0, 2.5])
    x = np.array([0.6, 0.4])
    setup = mix.make_setup(1.0, radii, x, 1.0)
    u0 = np.array([1.0, 3.0])
    h = 1e-5
    t = np.array([0.0, h, 2 * h, 1.0, 400.0, 4000.0])
    u, a2, _, _ = mix.solve(t, setup, model, initial_u=u0, rtol=1e-10)
    slope = (4 * u[:, 1] - u[:, 2] - 3 * u[:, 0]) / (2 * h)
    want = u0 * _maxwell_rates(u0, setup.masses, radii, x, 1.0)
    # the textbook form: dT_1/dt = (4/3) nu_12 m_1 m_2/(m_1 + m_2)^2 (T_2 - T_1)
    np.testing.assert_allclose(slope, want, rtol=1e-6)
    energy = x @ u
    np.testing.assert_allclose(energy, x @ u0, rtol=1e-8)
    np.testing.assert_allclose(u[:, -1], x @ u0, rtol=1e-7)
    if model != "maxwell":
        assert np.max(np.abs(a2[:, 3])) > 1e-4  # the transient
        assert np.max(np.abs(a2[:, -1])) < 1e-7


def _gd_ratio(radii, x, eps):
    """T_2/T_1 of the homogeneous cooling state of Maxwellian species with constant
    restitution (Garzó & Dufty 1999): the root of zeta_1 = zeta_2, with
    zeta_i ~ sum_j x_j sigma_ij^2 mu_ji (1 + eps) ((theta_i + theta_j)/(theta_i theta_j))^(1/2)
    [1 - (mu_ji/2) (1 + eps) (theta_i + theta_j)/theta_j], theta_k = m_k/T_k."""
    m = radii**3

    def zeta(T):
        th = m / T
        sig = radii[:, None] + radii[None, :]
        mu = m[None, :] / (m[:, None] + m[None, :])
        ti, tj = th[:, None], th[None, :]
        z = (x[None, :] * sig**2 * mu * (1 + eps) * np.sqrt((ti + tj) / (ti * tj))
             * (1 - 0.5 * mu * (1 + eps) * (ti + tj) / tj))
        return np.sum(z, axis=1)  # -d ln T_i/dt, up to a common factor

    return brentq(lambda r: np.subtract(*zeta(np.array([1.0, r]))), 0.2, 20.0)


@pytest.mark.parametrize(("radii", "x", "eps"), [([1.0, 1.5], [0.5, 0.5], 0.8),
                                                  ([1.0, 2.0], [0.8, 0.2], 0.9),
                                                  ([1.0, 3.0], [0.95, 0.05], 0.6)])
def test_constant_restitution_gives_the_garzo_dufty_ratio(radii, x, eps):
    radii, x = np.array(radii), np.array(x)
    want = _gd_ratio(radii, x, eps)
    t = np.array([1e10, 1e12])  # a heavy minority relaxes slowly (few collisions per grain)
    ev = evolve_mixture(t, None, radii, x, model="maxwell", law=Constant(eps))
    np.testing.assert_allclose(ev.u[1] / ev.u[0], want, rtol=1e-6)
    # and the closure's own rates at the start are the closed form
    setup = mix.make_setup(1.0, radii, x, eps)
    rates = mix._Rhs(setup, 0, mix.speed_table(eps)).rates(np.ones(2), np.zeros(2))
    np.testing.assert_allclose(rates[:2], _maxwell_rates(np.ones(2), radii**3, radii, x, eps),
                               rtol=1e-12)


def test_maxwell_model_has_no_a2_and_differs_from_the_closure():
    t = np.array([5.0, 45.0])
    m = evolve_mixture(t, 0.1, [1, 2], [0.5, 0.5], model="maxwell")
    c = evolve_mixture(t, 0.1, [1, 2], [0.5, 0.5], model="closure")
    assert np.all(m.a2 == 0)
    assert np.all(c.a2[0] < -0.02)
    assert 0.003 < abs(m.ratio[1, 1] / c.ratio[1, 1] - 1) < 0.03


def test_shapes_order_and_repeats():
    t = np.array([5.0, 0.0, 5.0, 1.0])
    ev = evolve_mixture(t, 0.1, [1, 2, 4], [0.7, 0.2, 0.1])
    assert ev.u.shape == ev.a2.shape == (3, 4) and ev.collisions.shape == (4,)
    np.testing.assert_array_equal(ev.u[:, 0], ev.u[:, 2])
    assert np.all(ev.u[:, 1] == 1) and np.all(ev.a2[:, 1] == 0) and ev.collisions[1] == 0
    # the mean collision rate is 1 per tau_c(0) at the start
    short = evolve_mixture(np.array([1e-6]), 0.1, [1, 2, 4], [0.7, 0.2, 0.1])
    assert short.collisions[0] == pytest.approx(1e-6, rel=1e-5)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"radii": [1, -2]}, "radii"),
    ({"fractions": [0.5, 0.6]}, "fractions"),
    ({"fractions": [1.0]}, "fractions"),
    ({"delta": 3.0}, "delta"),
    ({"delta": -0.1}, "delta"),
    ({"model": "sonine9"}, "model"),
    ({"t": [-1.0]}, "t"),
])
def test_bad_input_is_one_clear_error(kwargs, match):
    args = {"t": [1.0], "delta": 0.1, "radii": [1, 2], "fractions": [0.5, 0.5], **kwargs}
    with pytest.raises(InputError, match=match):
        evolve_mixture(args["t"], args["delta"], args["radii"], args["fractions"],
                       model=args.get("model", "closure"))


# ----------------------------------------------------------------------------- direct simulation
def _dsmc_cases():
    path = Path(mix.__file__).parent.parent / "data" / "mixture_dsmc.npz"
    with np.load(path) as data:
        names = sorted({k.split("__")[0] for k in data.files})
        return {c: {k.split("__")[1]: data[k] for k in data.files if k.startswith(c + "__")}
                for c in names}


def _worst_excess(case, model):
    """Largest deviation over (times, classes) in units of the stated bound (<= 1: within),
    ``kinetics.mixture_error``."""
    d = case
    fr = d["fractions"] / d["fractions"].sum()
    ev = evolve_mixture(d["t"], float(d["delta"]), d["radii"], fr, model=model)
    if model == "closure3":  # collisions per grain (mixture average) too
        np.testing.assert_allclose(ev.collisions, d["collisions"], rtol=5e-3)
    ex = mixture_error.excess({"u": ev.u, "ratio": ev.ratio, "a2": ev.a2}, d)
    return max(float(v.max()) for v in ex.values())


def test_closure3_is_within_its_stated_error_of_the_direct_simulation():
    """Every shipped case: the named ones and the random campaigns that set the bound, and
    the campaigns that only check it (fresh draws and the domain's corners, simulated after
    the bound was set)."""
    cases = _dsmc_cases()
    check = {n: c for n, c in cases.items() if str(c["role"]) == "check"}
    assert len(cases) >= 70 and len(check) >= 30
    # the check campaigns reach the ends of the domain
    dom = mixture_error.DOMAIN
    assert max(c["radii"].size for c in check.values()) == dom["classes"][1]
    assert max(c["radii"][-1] for c in check.values()) == pytest.approx(dom["ratio"][1])
    assert max(float(c["delta"]) for c in check.values()) == pytest.approx(dom["delta"][1])
    for name, case in cases.items():
        assert _worst_excess(case, "closure3") <= 1.0, name
    # the bound discriminates: the Maxwellian theory and the a2-only closure leave it
    named = [cases[n] for n in cases if n[0] in "ABCDEFG"]
    assert max(_worst_excess(c, "maxwell") for c in named) > 2.0
    assert max(_worst_excess(c, "closure") for c in named) > 1.0


def test_the_stated_error_grows_into_the_corner_only():
    """The bound is the flat 0.3 % and 3e-3 at one size or delta -> 0 and grows to 0.6 % and
    8e-3 at a size ratio of 10 and delta = 0.3; the corner cases need it (without the
    growth, the abundant small grains of a size ratio of 10 at delta = 0.3 leave it)."""
    for d, r in ((0.3, 1.0), (1e-6, 10.0)):
        b = mixture_error.bound(d, r)
        assert b.t == pytest.approx(0.003, rel=1e-4) and b.a2 == pytest.approx(0.003, rel=1e-4)
    b = mixture_error.bound(0.3, 10.0)
    assert b.t == pytest.approx(0.006) and b.a2 == pytest.approx(0.008)
    corner = _dsmc_cases()["Z1_K5_R10_q2.5_d0.3"]
    fr = corner["fractions"] / corner["fractions"].sum()
    ev = evolve_mixture(corner["t"], 0.3, corner["radii"], fr)
    flat = mixture_error.Bound(t=0.003, a2=0.003)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(mixture_error, "bound", lambda delta, ratio: flat)
        ex = mixture_error.excess({"u": ev.u, "ratio": ev.ratio, "a2": ev.a2}, corner)
    assert ex["a2"][0].max() > 1.2


def test_the_noise_floor_is_the_sampling_error_of_a_maxwellian():
    """sqrt(2/(3N)) in T and sqrt(8/(15N)) in a2, against the scatter of Maxwellian samples."""
    rng = np.random.default_rng(3)
    n, m = 400, 3000
    w = rng.normal(size=(m, n, 3))
    w2 = np.sum((w - w.mean(axis=1, keepdims=True)) ** 2, axis=2)
    t = w2.mean(axis=1)
    a2 = 0.6 * np.mean(w2 ** 2, axis=1) / t ** 2 - 1
    f_t, f_a2 = mixture_error.noise_floor([n], 1)
    assert np.std(t / t.mean()) == pytest.approx(f_t[0, 0], rel=0.05)
    assert np.std(a2) == pytest.approx(f_a2[0, 0], rel=0.08)


@pytest.mark.slow
def test_a_fresh_dsmc_mixture_is_within_the_stated_error():
    """A mixture drawn now (campaign seed 99) and the worst corner, simulated now."""
    from granular_dating.simulation.mixture import simulate_mixture

    vm = script_module("validation_mixture")
    fresh = {**vm.draw_cases(99, 1), "corner": vm._power_case(5, 10.0, 2.5, 0.3)}
    for name, (radii, x, delta) in fresh.items():
        res = simulate_mixture(200_000, vm.TIMES, radii=radii, fractions=x, delta=delta,
                               seed=99, n_runs=8, progress=False)
        case = {"t": res.t, "u": res.u, "u_err": res.u_err, "ratio": res.ratio,
                "ratio_err": res.ratio_err, "a2": res.a2, "a2_err": res.a2_err,
                "collisions": res.collisions, "radii": res.radii,
                "fractions": res.fractions, "counts": res.counts, "delta": delta, "runs": 8}
        assert _worst_excess(case, "closure3") <= 1.0, name


def test_the_readme_quotes_the_stated_error():
    """The README's numbers are those of ``kinetics.mixture_error``."""
    text = " ".join((Path(__file__).resolve().parents[1] / "README.md").read_text().split())
    dom = mixture_error.DOMAIN
    flat, corner = mixture_error.bound(0.0, 10.0), mixture_error.bound(0.3, 10.0)
    quoted = (f"up to {dom['classes'][1]:.0f} classes, size ratios to {dom['ratio'][1]:g} and "
              f"`delta` to {dom['delta'][1]:g}: {100 * flat.t:.1f} % in `T_k` and "
              f"{flat.a2:.0e} in `a2_k`, growing to {100 * corner.t:.1f} % and "
              f"{corner.a2:.0e} at a size ratio of 10")
    assert quoted.replace("e-03", "e-3") in text, quoted
