"""The fast "table" model against fresh ODE solves, its fallback and its cache."""

import numpy as np
import pytest

from granular_dating import evolve
from granular_dating.kinetics import table


def test_table_error_within_stated_bound_at_random_points():
    rng = np.random.default_rng(12345)
    worst_a2 = worst_u = 0.0
    for delta in np.exp(rng.uniform(np.log(1e-4), np.log(0.3), 8)):
        t = np.concatenate([[0.0], np.expm1(rng.uniform(0, np.log1p(1e12), 60))])
        ref = evolve(t, delta, "sonine2", rtol=1e-11)
        ev = evolve(t, delta, "table")
        worst_a2 = max(worst_a2, np.max(np.abs(ev.a2 - ref.a2)))
        worst_u = max(worst_u, np.max(np.abs(ev.u / ref.u - 1)))
    assert worst_a2 <= 1e-6 and worst_u <= 1e-6
    info = table.info("sonine2")
    assert info.max_abs_a2_error <= 1e-6 and info.max_rel_u_error <= 1e-6


def test_outside_the_grid_falls_back_to_the_ode():
    t = np.array([1.0, 1e13, 1e15])
    for delta in (1e-7, 0.1):
        ev = evolve(t, delta, "table")
        ref = evolve(t, delta, "sonine2", rtol=table.BASE_RTOL)
        if delta < table.DELTA_MIN:
            np.testing.assert_allclose(ev.a2, ref.a2, rtol=1e-12, atol=0)
        else:
            np.testing.assert_allclose(ev.a2[1:], ref.a2[1:], rtol=1e-6)
        assert np.all(np.isfinite(ev.u))


def test_batch_mixed_inside_and_outside():
    t = np.array([[1.0, 10.0], [1.0, 2e12]])
    d = np.array([0.1, 0.1])
    u, a2 = table.solve_batch(t, d)
    ref = evolve([1.0, 10.0, 2e12], 0.1, "sonine2", rtol=1e-11)
    np.testing.assert_allclose(a2[0], ref.a2[:2], atol=1e-6)
    np.testing.assert_allclose(a2[1], ref.a2[[0, 2]], atol=1e-6)


def test_cache_round_trip_and_corrupt_file(tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("GRANULAR_DATING_CACHE", str(tmp_path))
    monkeypatch.setattr(table, "N_T", 41)
    monkeypatch.setattr(table, "N_DELTA", 9)
    table.load.cache_clear()
    try:
        first = table.load("linear")
        files = list(tmp_path.glob("table-linear-*.npz"))
        assert len(files) == 1 and first.info.path == str(files[0])
        table.load.cache_clear()
        again = table.load("linear")
        np.testing.assert_array_equal(again.w, first.w)
        files[0].write_bytes(b"not a table")
        table.load.cache_clear()
        rebuilt = table.load("linear")
        np.testing.assert_array_equal(rebuilt.w, first.w)
        assert "rebuilding it" in caplog.text
    finally:
        table.load.cache_clear()


def test_grid_solver_of_the_boltzmann_base_equals_single_solves():
    """The banded all-deltas ODE used to build tables agrees with one solve per delta."""
    from granular_dating.kinetics import boltzmann

    t = np.array([0.0, 0.5, 7.0, 300.0, 1e5, 1e9])
    d = np.array([1e-4, 0.03, 0.25])
    u, a2 = boltzmann.solve_grid(t, d)
    for j, dj in enumerate(d):
        us, a2s = boltzmann.solve(t, dj, rtol=1e-11)
        np.testing.assert_allclose(a2[:, j], a2s, rtol=0, atol=1e-9)
        np.testing.assert_allclose(u[:, j], us, rtol=1e-7)


def _true_error(base, deltas, t):
    """Max |da2| and |du/u| of the table against its base at a tighter tolerance."""
    tab = table.load(base)
    u_ref, a2_ref = table.reference(base, t, np.asarray(deltas), rtol=table.CHECK_RTOL)
    tt = np.ascontiguousarray(np.broadcast_to(t, (len(deltas), t.size)))
    u, a2 = table._evaluate(tab, tt, np.asarray(deltas, dtype=float))
    return np.max(np.abs(a2 - a2_ref.T)), np.max(np.abs(u / u_ref.T - 1))


def _check_fresh_sample(base, n_delta, seed):
    info = table.info(base)
    assert info.certified and info.max_abs_a2_error <= 1e-6 and info.max_rel_u_error <= 1e-6
    ea2, eu = table.measure_error(table.load(base), base, n_delta=n_delta, seed=seed)
    assert ea2 <= info.max_abs_a2_error and eu <= info.max_rel_u_error, f"seed {seed}"
    # and the two ends of the delta range, at every decade of t
    lo, hi = info.delta_range
    t = np.unique(np.concatenate([[0.0], 10.0 ** np.arange(-2, 13), np.geomspace(0.05, 50, 40)]))
    ends = np.concatenate([np.geomspace(lo, lo * 1.2, 4), np.geomspace(hi / 1.2, hi, 6)])
    ea2, eu = _true_error(base, ends, t)
    assert ea2 <= info.max_abs_a2_error and eu <= info.max_rel_u_error


@pytest.mark.parametrize("base", ["sonine2", "linear"])
def test_stated_bound_holds_on_a_fresh_random_sample(base):
    """The stated error is a bound: a sample drawn independently of the build never exceeds
    it (the build certifies on cell midpoints and end sweeps, this draws uniformly)."""
    _check_fresh_sample(base, 6, int(np.random.SeedSequence().entropy % 2**32))


@pytest.mark.slow
@pytest.mark.parametrize("base", table.BASES)
def test_stated_bound_holds_on_a_large_fresh_sample_for_every_base(base):
    _check_fresh_sample(base, 48, int(np.random.SeedSequence().entropy % 2**32))


def test_sonine2_table_is_refined_where_a2_is_sharp():
    """At the top of the delta range sonine2's a2 has a sharp positive feature near
    t ~ 10; the uniform grid was wrong there by 5e-6 while stating 1.3e-8.  The refined
    table states at most 1e-6 and holds it at the deltas where the uniform grid failed."""
    info = table.info("sonine2")
    assert info.n_delta > table.N_DELTA  # cells were bisected
    tab = table.load("sonine2")
    assert np.all(np.diff(tab.y) > 0) and np.min(np.diff(tab.y)) < np.max(np.diff(tab.y)) / 1.5
    t = np.concatenate([[0.0], np.logspace(-1, 6, 49)])
    ea2, eu = _true_error("sonine2", [0.25, 0.28, 0.29, 0.295, 0.2999], t)
    assert ea2 <= info.max_abs_a2_error <= 1e-6 and eu <= info.max_rel_u_error <= 1e-6


def test_grid_solver_of_sonine2_equals_single_solves():
    from granular_dating.kinetics import sonine2

    t = np.array([0.0, 0.5, 7.0, 12.6, 300.0, 1e5, 1e9, 1e12])
    d = np.array([1e-5, 0.03, 0.29, 0.3])
    u, a2 = sonine2.solve_grid(t, d, rtol=1e-12)
    for j, dj in enumerate(d):
        us, a2s = sonine2.solve(t, dj, rtol=1e-13)
        np.testing.assert_allclose(a2[:, j], a2s, rtol=0, atol=1e-11)
        np.testing.assert_allclose(u[:, j], us, rtol=1e-10)


def test_evolve_fast_path_is_the_table_and_checks_its_input():
    from granular_dating.base.validation import InputError

    t = np.logspace(-2, 6, 50)
    ev = evolve(t, 0.1, "sonine2")
    assert ev.method == "table" and ev.model == "sonine2" and ev.delta == 0.1
    u, a2 = table.solve_batch(t[None, :], np.array([0.1]), "sonine2")
    np.testing.assert_array_equal(ev.a2, a2[0])
    np.testing.assert_array_equal(ev.u, u[0])
    # the slow path (a list, a strided view, the table model) gives the same numbers
    np.testing.assert_array_equal(evolve(list(t), 0.1, "sonine2").a2, ev.a2)
    np.testing.assert_array_equal(evolve(np.repeat(t, 2)[::2], 0.1, "sonine2").a2, ev.a2)
    np.testing.assert_array_equal(evolve(t, 0.1, "table", base="sonine2").a2, ev.a2)
    # bad times are refused as on the slow path; times beyond the table are solved
    for bad in (np.array([1.0, np.nan]), np.array([-1.0, 2.0]), np.array([1.0, 1e16])):
        with pytest.raises(InputError, match="t must"):
            evolve(bad, 0.1, "sonine2")
    far = evolve(np.array([1.0, 2e12]), 0.1, "sonine2")
    assert far.method == "direct"
    ref = evolve(np.array([1.0, 2e12]), 0.1, "sonine2", accelerate=False)
    np.testing.assert_allclose(far.a2, ref.a2, atol=1e-6)
    # opting out, an option, or a delta below the table: solved directly
    for kwargs, delta in (({"accelerate": False}, 0.1), ({"rtol": 1e-9}, 0.1), ({}, 1e-7)):
        assert evolve(t, delta, "sonine2", **kwargs).method == "direct"
    with pytest.raises(InputError, match="delta"):
        evolve(t, 0.4, "sonine2")
