"""Tests of granular_dating.physics.moments against independent truth.

* the reduced polynomial against exact tensor Gauss-Hermite averages of the kinematics;
* the whole reduction against Monte Carlo of the original 9-D collision integral;
* constant eps: van Noije & Ernst, Phys. Rev. E 57, 4891 (1998) and Brilliantov & Pöschel,
  "Kinetic Theory of Granular Gases" (OUP 2004): mu2 = sqrt(2 pi)(1-eps^2)(1 + 3 a2/16
  + 9 a2^2/1024), mu4(a2=0) = sqrt(2 pi)(9/2 + eps^2)(1 - eps^2), the a2 of van Noije-Ernst;
* elastic terms B01 = 4 sqrt(2 pi), B02 = sqrt(2 pi)/8 ([BP01] eq. (25));
* the tables A_kn, B_kn of [BP01] eqs. (24), (25) by polynomial regression of the
  quadrature (series2) in delta';
* the exact initial slope of a2 (docs/theory.md: -0.0103 per tau_c(0) at delta = 0.1).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from granular_dating.base.validation import InputError
from granular_dating.physics import moments
from granular_dating.physics.constants import C1, C2, omega0, omega1, r0

SQ = math.sqrt(2 * math.pi)


def series2(x):
    """Two-term viscoelastic series eps = 1 - C1 x + C2 x^2 ([BP01] eq. (2))."""
    return 1.0 - C1 * x + C2 * x * x


def S2(x):
    return x * x / 2 - 5 * x / 2 + 15 / 8


def S3(x):
    return -(x**3) / 6 + 7 * x * x / 4 - 35 * x / 8 + 35 / 16


# --------------------------------------------------------------------------- reduction
def _gauss_hermite_average(p, s, eps, a2, a3, n=10):
    """<P Delta_p> over C ~ N(0, I/4), g_t ~ N(0, I_2) by tensor Gauss-Hermite (exact here)."""
    z, wz = np.polynomial.hermite_e.hermegauss(n)
    wz = wz / wz.sum()
    grids = np.meshgrid(*([z] * 5), indexing="ij")
    weight = np.prod(np.meshgrid(*([wz] * 5), indexing="ij"), axis=0)
    cx, cy, cz = (0.5 * g for g in grids[:3])
    gx, gy = grids[3], grids[4]
    C = np.stack([cx, cy, cz])
    g = np.stack([gx, gy, np.full_like(gx, -s)])
    gp = np.stack([gx, gy, np.full_like(gx, eps * s)])
    c1, c2 = C + g / 2, C - g / 2
    c1p, c2p = C + gp / 2, C - gp / 2
    sq = [np.sum(v * v, axis=0) for v in (c1, c2, c1p, c2p)]
    k = p // 2
    delta = sq[2] ** k + sq[3] ** k - sq[0] ** k - sq[1] ** k
    P = (1 + a2 * S2(sq[0]) + a3 * S3(sq[0])) * (1 + a2 * S2(sq[1]) + a3 * S3(sq[1]))
    return float(np.sum(weight * P * delta))


def _reduced_polynomial(p, s, eps, a2, a3):
    """The integrand <P Delta_p> from the stored exact coefficients (times s^-1)."""
    tot = 0.0
    for (n2, n3, j, k), c in moments.exact_terms()[p].items():
        tot += float(c) * a2**n2 * a3**n3 * s ** (k - 1) * (1 - eps) ** j
    return tot


@pytest.mark.parametrize("p", [2, 4, 6])
def test_reduced_polynomial_matches_exact_gaussian_average(p):
    rng = np.random.default_rng(p)
    for _ in range(3):
        s, eps = rng.uniform(0.2, 3.0), rng.uniform(0.2, 1.0)
        a2, a3 = rng.uniform(-0.5, 0.5, size=2)
        ref = _gauss_hermite_average(p, s, eps, a2, a3)
        got = _reduced_polynomial(p, s, eps, a2, a3)
        assert got == pytest.approx(ref, rel=1e-10, abs=1e-10 * max(1.0, s ** (p + 1)))


def _monte_carlo(p, delta_prime, n=400_000, seed=1):
    """Coefficients of a2^n2 a3^n3 in
    -(1/2) Int dc1 dc2 de Theta |c12.e| f1 f2 Delta(c1^p + c2^p), sampled directly in the
    original variables (c1, c2 from phi, e uniform on the sphere): {(n2, n3): (mean, err)}."""
    rng = np.random.default_rng(seed)
    c1 = rng.normal(scale=math.sqrt(0.5), size=(n, 3))  # phi(c) = pi^-3/2 exp(-c^2)
    c2 = rng.normal(scale=math.sqrt(0.5), size=(n, 3))
    e = rng.normal(size=(n, 3))
    e /= np.linalg.norm(e, axis=1)[:, None]
    gn = np.einsum("ij,ij->i", c1 - c2, e)
    s = np.abs(gn)
    eps = series2(delta_prime * s**0.2)
    jump = ((1 + eps) / 2 * gn)[:, None] * e
    c1p, c2p = c1 - jump, c2 + jump
    k = p // 2

    def sq(v):
        return np.einsum("ij,ij->i", v, v)

    x1, x2 = sq(c1), sq(c2)
    base = -0.5 * 4 * math.pi * (gn < 0) * s * (sq(c1p) ** k + sq(c2p) ** k - x1**k - x2**k)
    weights = {
        (0, 0): 1.0,
        (1, 0): S2(x1) + S2(x2),
        (0, 1): S3(x1) + S3(x2),
        (2, 0): S2(x1) * S2(x2),
        (1, 1): S2(x1) * S3(x2) + S3(x1) * S2(x2),
        (0, 2): S3(x1) * S3(x2),
    }
    out = {}
    for key, w in weights.items():
        sample = base * w
        out[key] = (sample.mean(), sample.std() / math.sqrt(n))
    return out


@pytest.mark.parametrize(("p", "delta_prime"), [(2, 0.3), (4, 0.5), (6, 0.2)])
def test_quadrature_matches_monte_carlo_of_full_collision_integral(p, delta_prime):
    got = moments.coefficients(delta_prime, series2).mu[p]
    for (n2, n3), (mean, err) in _monte_carlo(p, delta_prime).items():
        assert abs(got[n2, n3] - mean) < 5 * err, (n2, n3, got[n2, n3], mean, err)
        if (n2, n3) == (0, 0):
            assert err < 0.03 * abs(got[n2, n3])  # the comparison has power


# --------------------------------------------------------------------------- accuracy
def _reference_quad(p, delta_prime, eps):
    """Same 1-D integrals by adaptive quadrature in s (polynomial summed inside)."""
    groups: dict[tuple[int, int], list] = {}
    for (n2, n3, j, k), c in moments.exact_terms()[p].items():
        groups.setdefault((n2, n3), []).append((j, k, float(c)))
    out = np.zeros((3, 3))
    for (n2, n3), lst in groups.items():

        def f(s, lst=lst):
            w = 1 - eps(delta_prime * s**0.2)
            return sum(c * s**k * math.exp(-s * s / 2) * w**j for j, k, c in lst)

        pts = [0, 1, 3, 6, 10, 40]
        val = sum(
            quad(f, a, b, epsabs=0, epsrel=1e-13, limit=200)[0]
            for a, b in zip(pts[:-1], pts[1:], strict=True)
        )
        out[n2, n3] = -SQ * val
    return out


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
@pytest.mark.parametrize("delta_prime", [1e-3, 0.1, 0.55])
def test_quadrature_accuracy_against_adaptive_quad(delta_prime):
    coef = moments.coefficients(delta_prime, series2)
    for p in (2, 4):
        ref = _reference_quad(p, delta_prime, series2)
        mask = ref != 0
        np.testing.assert_allclose(coef.mu[p][mask], ref[mask], rtol=1e-10)


def test_vectorised_equals_scalar_and_plain_python_callable():
    dps = np.array([[0.01, 0.2], [0.4, 0.0]])
    vec = moments.coefficients(dps, series2)

    def scalar_only(x):  # math.* refuses arrays: exercises the fallback
        return 1.0 - C1 * float(x) + C2 * float(x) ** 2 + 0 * math.sqrt(abs(float(x)))

    for idx in np.ndindex(dps.shape):
        one = moments.coefficients(dps[idx], scalar_only)
        for p in moments.ORDERS:
            np.testing.assert_allclose(vec.mu[p][idx], one.mu[p], rtol=1e-13, atol=1e-14)
    got = moments.mu4(dps, a2=0.1, restitution=series2, a3=-0.05)
    assert got.shape == dps.shape


# --------------------------------------------------------------------------- constant eps
@pytest.mark.parametrize("eps", [0.3, 0.6, 0.8, 0.95])
def test_constant_eps_van_noije_ernst(eps):
    # both the analytic constant path and the quadrature path (callable)
    for rest in (eps, lambda x: np.full_like(x, eps)):
        c = moments.coefficients(0.2, rest)
        m2, m4 = c.mu[2], c.mu[4]
        np.testing.assert_allclose(
            [m2[0, 0], m2[1, 0], m2[2, 0]],
            SQ * (1 - eps**2) * np.array([1, 3 / 16, 9 / 1024]),
            rtol=1e-11,
        )
        assert m4[0, 0] == pytest.approx(SQ * (4.5 + eps**2) * (1 - eps**2), rel=1e-11)
        # a2 from mu2 (1 + a2) - mu4/5 = 0, linearised in a2 (docs/theory.md item 5)
        a2 = (m4[0, 0] / 5 - m2[0, 0]) / (m2[0, 0] + m2[1, 0] - m4[1, 0] / 5)
        vne = 16 * (1 - eps) * (1 - 2 * eps**2) / (81 - 17 * eps + 30 * eps**2 * (1 - eps))
        assert a2 == pytest.approx(vne, rel=1e-10)
    if eps == 0.8:
        assert vne == pytest.approx(-0.01258, abs=1e-5)  # docs/theory.md item 5


def test_elastic_terms():
    c = moments.coefficients(0.0, "series2" if _has_restitution() else series2)
    assert np.all(c.mu[2] == 0)
    assert c.mu[4][0, 0] == 0
    assert c.mu[4][1, 0] == pytest.approx(4 * SQ, rel=1e-14)  # B01, [BP01] eq. (25)
    assert c.mu[4][2, 0] == pytest.approx(SQ / 8, rel=1e-14)  # B02
    assert moments.mu4(0.0, a2=0.1, restitution=1.0) == pytest.approx(
        4 * SQ * 0.1 + SQ / 8 * 0.01, rel=1e-14
    )


# --------------------------------------------------------------------------- tables
def _fit_tables():
    """A_kn, B_kn by exact polynomial regression of the quadrature in delta'.

    With eps = 1 - C1 x + C2 x^2, mu_p is a polynomial of degree 2 jmax in delta'
    (jmax = p), so a least-squares fit of that degree on [0, 0.3] is exact up to rounding.
    """
    dps = 0.3 * (1 - np.cos(np.linspace(0, np.pi, 25))) / 2
    coef = moments.coefficients(dps, series2, orders=(2, 4))
    out = {}
    for name, p in (("A", 2), ("B", 4)):
        table = np.zeros((3, 3))
        for n in range(3):
            fit = np.polynomial.polynomial.polyfit(dps, coef.mu[p][:, n, 0], 2 * p)
            table[:, n] = fit[:3]
        out[name] = table
    return out


def test_sonine2_tables_by_regression_of_quadrature():
    fitted = _fit_tables()
    tables = moments.sonine2_tables()
    for name in ("A", "B"):
        np.testing.assert_allclose(tables[name], fitted[name], rtol=1e-8, atol=1e-9)
    A, B = fitted["A"], fitted["B"]
    # magnitudes of [BP01] eqs. (24), (25) and the corrected signs of docs/theory.md
    printed_A = {(1, 0): 1, (1, 1): 6 / 25, (1, 2): 21 / 2500}
    printed_A |= {(2, 0): 1, (2, 1): 119 / 400, (2, 2): 4641 / 640000}
    printed_B = {(1, 0): 56 / 10, (1, 1): 1806 / 250, (1, 2): 567 / 12500}
    printed_B |= {(2, 0): 77 / 10, (2, 1): 149054 / 13750, (2, 2): 348424 / 5500000}
    scale = {1: omega0, 2: omega1}
    for (k, n), f in printed_A.items():
        assert abs(A[k, n]) == pytest.approx(f * scale[k], rel=1e-8)
    for (k, n), f in printed_B.items():
        assert abs(B[k, n]) == pytest.approx(f * scale[k], rel=2e-6)
    assert np.all(A[1] > 0) and np.all(A[2] < 0)  # A_2n negative (docs/theory.md item 1)
    assert B[1, 0] > 0 and B[1, 1] > 0 and B[1, 2] < 0  # B_12 = -(567/12500) omega0
    assert B[2, 0] < 0 and B[2, 1] < 0 and B[2, 2] > 0  # B_22 = +(348424/5500000) omega1
    assert B[0, 1] == pytest.approx(4 * SQ, rel=1e-10) and B[0, 2] == pytest.approx(SQ / 8)
    # the printed B_21 is off by 4e-7 relative: the fit resolves it
    assert B[2, 1] == pytest.approx(-476973 / 44000 * omega1, rel=2e-8)
    assert abs(B[2, 1]) != pytest.approx(149054 / 13750 * omega1, rel=1e-7)


# --------------------------------------------------------------------------- initial slope
def test_exact_initial_slope_of_a2():
    def slope(delta):
        dp = delta * 2**0.1
        return r0 * (moments.mu2(dp, 0, series2) - moments.mu4(dp, 0, series2) / 5)

    assert slope(0.1) == pytest.approx(-0.0103, abs=1e-4)  # docs/theory.md
    assert np.all([slope(d) < 0 for d in np.linspace(0.01, 0.2, 20)])
    # the truncated tables give -0.0069 at delta = 0.1 (docs/theory.md)
    A, B = moments.sonine2_tables().values()
    dp = 0.1 * 2**0.1
    trunc = r0 * (A[1, 0] * dp + A[2, 0] * dp**2 - (B[1, 0] * dp + B[2, 0] * dp**2) / 5)
    assert trunc == pytest.approx(-0.0069, abs=1e-4)


# --------------------------------------------------------------------------- input
def _has_restitution():
    try:
        from granular_dating.physics import restitution

        restitution.get("series2")
    except (ImportError, AttributeError):
        return False
    return True


@pytest.mark.skipif(not _has_restitution(), reason="restitution module not yet available")
def test_named_laws_resolve():
    for name, ref in (("series2", series2), ("series1", lambda x: 1 - C1 * x)):
        got = moments.mu2(0.2, 0.01, restitution=name)
        want = moments.mu2(0.2, 0.01, restitution=ref)
        assert got == pytest.approx(want, rel=1e-12)
    # exact contact law vs two-term series at delta' = 0.2: measured 0.32 % apart (mu2)
    ex = moments.mu2(0.2, 0.0, restitution="exact")
    assert ex == pytest.approx(moments.mu2(0.2, 0.0, restitution=series2), rel=5e-3)


def test_bad_input():
    with pytest.raises(InputError, match="delta_prime"):
        moments.mu2(-0.1, 0.0, series2)
    with pytest.raises(InputError, match="delta_prime"):
        moments.mu2(np.nan, 0.0, series2)
    with pytest.raises(InputError, match="restitution"):
        moments.mu2(0.1, 0.0, 1.5)
    with pytest.raises(InputError, match="a2"):
        moments.mu2(0.1, np.inf, series2)
    with pytest.raises(InputError, match="orders"):
        moments.coefficients(0.1, series2, orders=(3,))
    with pytest.raises(InputError, match="restitution"):
        moments.mu2(0.1, 0.0, lambda x: np.full_like(x, np.nan))
