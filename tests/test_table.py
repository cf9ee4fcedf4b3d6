"""The fast "table" model against fresh ODE solves, its fallback and its cache."""

import numpy as np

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
