"""Tests of the fit's mixture forward model ``kinetics.mixture.mixture_forward``.

Independent truth: ``evolve_mixture(model="closure3", rtol=1e-8)`` (LSODA on the exact
kernel, the model's own definition) on mixtures drawn from the domain fits need - a sample
independent of the one that set the stated error (other seed; same distribution,
``benchmarks/bench_mixture_forward.py``) - and its edges; the direct quadrature of the pair
moments (``physics.mixture_moments.pair_moment``) for the tables.
"""

from __future__ import annotations

import logging
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from granular_dating.base.validation import InputError
from granular_dating.kinetics import evolve_mixture
from granular_dating.kinetics import mixture as mix
from granular_dating.kinetics.mixture import mixture_forward
from granular_dating.physics import mixture_moments as mm
from granular_dating.physics.laws import Constant, Exponential, PowerLaw, Viscoelastic

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import bench_mixture_forward as bench  # noqa: E402

#: The stated error of ``mixture_forward`` against ``evolve_mixture(rtol=1e-10)``
#: (docs/mixtures.md): relative on ``T_k/T0`` and on the collisions, absolute on ``a2_k``.
STATED_U = 1e-4
STATED_A2 = 1e-5
STATED_COLLISIONS = 1e-4

T = bench.TIMES


def _check(case: dict) -> dict:
    err = bench.errors(case)
    assert err["max_rel_u"] <= STATED_U, (case, err)
    assert err["max_abs_a2"] <= STATED_A2, (case, err)
    assert err["max_rel_collisions"] <= STATED_COLLISIONS, (case, err)
    return err


# ----------------------------------------------------------------------------- stated error
@pytest.mark.parametrize("seed", [101, 102, 103])
def test_a_fresh_random_mixture_is_within_the_stated_error(seed):
    """One draw per seed from the fits' domain (K = 1-5, ratios to 10, delta 1e-3 - 0.3,
    power-law or Dirichlet fractions, t to 1e6), seeds the certification did not use."""
    _check(bench.draw_case(np.random.default_rng(seed)))


@pytest.mark.parametrize("case", [c for c in bench.edge_cases() if len(c["radii"]) == 2],
                         ids=lambda c: f"d{c['delta']:g}-x{c['fractions'][1]:.3g}")
def test_domain_edges_are_within_the_stated_error(case):
    """Ratio 10, delta 1e-3 and 0.3, rare / equal / dominant big grains."""
    _check(case)


@pytest.mark.slow
def test_a_fresh_sample_is_within_the_stated_error():
    """30 fresh draws (seed 7, not the certification's) and every edge case, K up to 5."""
    rng = np.random.default_rng(7)
    worst = {"max_rel_u": 0.0, "max_abs_a2": 0.0}
    for case in bench.edge_cases() + [bench.draw_case(rng) for _ in range(30)]:
        err = _check(case)
        for key in worst:
            worst[key] = max(worst[key], err[key])
    # the bound is not loose by orders of magnitude either (it is a measured one)
    assert worst["max_rel_u"] > STATED_U / 100


def test_same_model_as_evolve_mixture_at_its_defaults_and_for_every_time_layout():
    t = np.r_[0.0, 0.0, 0.5, 3.0, 3.0, 40.0, 1e3]
    u, a2, n = mixture_forward(t, 0.1, [1.0, 2.0, 4.0], [0.83, 0.15, 0.02], collisions=True)
    ref = evolve_mixture(t, 0.1, [1.0, 2.0, 4.0], [0.83, 0.15, 0.02], rtol=1e-8)
    assert u.shape == a2.shape == (3, t.size) and n.shape == (t.size,)
    assert np.all(u[:, :2] == 1.0) and np.all(a2[:, :2] == 0.0) and np.all(n[:2] == 0.0)
    assert np.max(np.abs(u / ref.u - 1)) <= STATED_U
    assert np.max(np.abs(a2 - ref.a2)) <= STATED_A2
    assert np.max(np.abs(n[2:] / ref.collisions[2:] - 1)) <= STATED_COLLISIONS
    # duplicates are equal, one time alone is the same curve's value
    assert np.array_equal(u[:, 3], u[:, 4])
    u1, _ = mixture_forward([40.0], 0.1, [1.0, 2.0, 4.0], [0.83, 0.15, 0.02])
    assert u1[:, 0] == pytest.approx(u[:, 5], rel=STATED_U)
    e0, _ = mixture_forward(np.zeros(0), 0.1, [1.0, 2.0], [0.5, 0.5])
    assert e0.shape == (2, 0)


def test_radii_are_relative_and_the_result_is_deterministic():
    a = mixture_forward(T, 0.05, [1.0, 3.0], [0.7, 0.3])
    b = mixture_forward(T, 0.05, [2.0, 6.0], [0.7, 0.3])
    c = mixture_forward(T, 0.05, [1.0, 3.0], [0.7, 0.3])
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    for x, y in zip(a, c, strict=True):
        np.testing.assert_array_equal(x, y)


# ----------------------------------------------------------------------------- laws
@pytest.mark.parametrize("law", [Viscoelastic("0.05 s(1/5) / m(1/5)"),
                                 Exponential(0.9, v_c="3 m/s"), Constant(0.8)],
                         ids=["viscoelastic", "exponential", "constant"])
def test_one_scale_laws_are_those_of_evolve_mixture(law):
    kw = {} if isinstance(law, Constant) else {"initial_temperature": 2.0}
    r, x = [1.0, 2.0, 5.0], [0.6, 0.3, 0.1]
    u, a2 = mixture_forward(T, None, r, x, law=law, **kw)
    ref = evolve_mixture(T, None, r, x, law=law, rtol=1e-8, **kw)
    assert np.max(np.abs(u / ref.u - 1)) <= STATED_U
    assert np.max(np.abs(a2 - ref.a2)) <= STATED_A2


def test_laws_with_a_kink_are_refused():
    """The power law's kink at v_c: the tables would be off by 1.2 % in u (measured before
    refusing it), so it is an InputError that points to evolve_mixture."""
    with pytest.raises(InputError, match="evolve_mixture"):
        mixture_forward(T, None, [1.0, 2.0], [0.5, 0.5], law=PowerLaw(0.234, v_c="1 m/s"),
                        initial_temperature=2.0)


# ----------------------------------------------------------------------------- tables
def test_pair_tables_against_direct_quadrature():
    """The tabulated M_P of every ordered pair (ratio 10) at random (x, r), each Sonine
    product separately, against the quadrature of ``pair_moment``."""
    radii = np.array([1.0, 10.0])
    tab = mix.PairTables(radii, "exact")
    rng = np.random.default_rng(5)
    cheb = np.polynomial.chebyshev.chebvander
    for pair in range(4):
        for _ in range(6):
            x, r = rng.uniform(-5.0, 5.0), rng.uniform(0.01, 1.4)
            ix = int((x + mix.FAST_XMAX) // mix.FAST_WX)
            ir = int(r // mix.FAST_WR)
            tab.build(pair, ix, ir)
            coef = tab.coef[tab.index[pair, ix, ir]].reshape(mix.FAST_NR + 1, 4, 9,
                                                              mix.FAST_NX)
            zx = 2 * (x + mix.FAST_XMAX - ix * mix.FAST_WX) / mix.FAST_WX - 1
            zr = 2 * (r - ir * mix.FAST_WR) / mix.FAST_WR - 1
            tx, tr = cheb(zx, mix.FAST_NX - 1)[0], cheb(zr, mix.FAST_NR - 1)[0]
            g = (np.einsum("bpca,a,b->pc", coef[:-1], tx, tr) * r**2
                 + np.einsum("pca,a->pc", coef[-1], tx))
            theta = 1.0 / (1.0 + math.exp(-(x - tab.lnm[pair])))
            mu = tab.mu[pair]
            for o, order in enumerate(mm.ORDERS):
                base = float(mm.pair_moment(order, r * r, 0, 0, theta, mu))
                scale = max(abs(base), 1e-3)
                assert g[o, 0] == pytest.approx(base, abs=1e-6 * scale)
                # the a2_i product: M_P(a2_i = 1) - M_P(0) (bilinear, so exact)
                with_a = float(mm.pair_moment(order, r * r, 1.0, 0, theta, mu))
                assert g[o, 3] == pytest.approx(with_a - base, abs=1e-6 * max(scale, 1.0))


def test_out_of_table_falls_back_to_evolve_mixture(monkeypatch, caplog):
    """A state outside the tables (here: tables made narrow) is solved by evolve_mixture,
    with a warning, not extrapolated."""
    monkeypatch.setattr(mix, "FAST_XMAX", 0.5)
    monkeypatch.setattr(mix, "_PAIR_TABLES", {})
    r, x = [1.0, 10.0], [0.99, 0.01]
    with caplog.at_level(logging.WARNING, logger="granular_dating.kinetics.mixture"):
        u, a2 = mixture_forward(T, 0.3, r, x)
    assert "evolve_mixture instead" in caplog.text
    ref = evolve_mixture(T, 0.3, r, x)
    np.testing.assert_allclose(u, ref.u, rtol=1e-12)
    np.testing.assert_allclose(a2, ref.a2, rtol=1e-12)


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs, word", [
    ({"t": [1.0, 0.5]}, "sorted"),
    ({"t": [-1.0, 2.0]}, "t must"),
    ({"t": [1.0, np.nan]}, "t must"),
    ({"t": [[1.0, 2.0]]}, "t must"),
    ({"delta": 0.0}, "delta"),
    ({"delta": -0.1}, "delta"),
    ({"delta": np.nan}, "delta"),
    ({"delta": "x"}, "delta"),
    ({"delta": 2.5}, "delta"),
    ({"radii": [1.0, -2.0]}, "radii"),
    ({"radii": [0.0, 2.0]}, "radii"),
    ({"radii": [1.0, np.inf]}, "radii"),
    ({"fractions": [0.5, 0.6]}, "sum to 1"),
    ({"fractions": [1.2, -0.2]}, "fractions"),
    ({"fractions": [1.0]}, "fractions"),
])
def test_bad_input_is_a_one_line_input_error(kwargs, word):
    args = {"t": [0.5, 1.0], "delta": 0.1, "radii": [1.0, 2.0], "fractions": [0.5, 0.5]}
    args.update(kwargs)
    with pytest.raises(InputError, match=word) as info:
        mixture_forward(args["t"], args["delta"], args["radii"], args["fractions"])
    assert "\n" not in str(info.value)


def test_delta_beyond_the_table_is_refused_like_evolve_mixture():
    """Class 0 the largest grain: the small pairs' delta' exceeds the table at delta = 0.3."""
    with pytest.raises(InputError, match="delta"):
        evolve_mixture(T, 0.3, [1.0, 0.1], [0.5, 0.5])
    with pytest.raises(InputError, match="lower delta"):
        mixture_forward(T, 0.3, [1.0, 0.1], [0.5, 0.5])
