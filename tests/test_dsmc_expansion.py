"""DSMC of an expanding cloud (granular_dating.simulation, expansion_time=) against exact limits and
the expanding closures (docs/theory.md, eqs. (E1)-(E15))."""

from __future__ import annotations

import numpy as np
import pytest

from granular_dating.base.validation import InputError
from granular_dating.kinetics import evolve
from granular_dating.simulation import monodisperse as dsmc


def _count_sd(per_particle: np.ndarray, n: int, runs: int = 1) -> np.ndarray:
    """Counting noise of the collisions per particle: the accepted candidates are binomial,
    relative sd below 1/sqrt(pairs collided) (pairs = per_particle n/2, over all runs)."""
    pairs = np.maximum(per_particle * n / 2 * runs, 1.0)
    return per_particle / np.sqrt(pairs)


def test_elastic_expansion_exact_cooling_and_collision_count():
    """eps = 1: energy is conserved by collisions, so u = D^(2/3) to rounding, and the
    collisions per grain are (s_e/3)(1 - D) (E12) within their counting noise."""
    s_e = 12.0
    t = np.array([0.5, 3.0, 12.0, 120.0, 1e6])
    r = dsmc.simulate(4000, t, epsilon=1.0, seed=3, expansion_time=s_e)
    d = (s_e / (t + s_e)) ** 3
    np.testing.assert_allclose(r.u, d ** (2 / 3), rtol=1e-10)
    expected = (s_e / 3) * (1 - d)
    sd = _count_sd(expected, 4000)
    assert np.all(np.abs(r.collisions_per_particle - expected) < 5 * sd)
    assert abs(r.collisions_per_particle[-1] - s_e / 3) < 0.02 * s_e / 3


def test_dsmc_collision_count_fixed_volume():
    """Fixed volume: the simulated collisions per particle against Evolution.collisions
    (E11 with the exact rho(a2, a3))."""
    t = np.array([1.0, 10.0, 100.0])
    r = dsmc.simulate(20000, t, delta=0.2, seed=11)
    evo = evolve(t, 0.2, model="closure3")
    sd = _count_sd(evo.collisions, 20000)
    assert np.all(np.abs(r.collisions_per_particle - evo.collisions) < 5 * sd)


@pytest.mark.parametrize("delta, s_e", [(0.1, 5.0), (0.3, 40.0)])
def test_dsmc_expanding_against_closure3(delta, s_e):
    """Small runs: u, a2 and the collision count of the expanding closure within 5 sigma."""
    t = np.array([0.5, 2.0, 8.0, 50.0, 1e4])
    r = dsmc.simulate(20000, t, delta=delta, seed=7, expansion_time=s_e, n_runs=4)
    evo = evolve(t, delta, model="closure3", expansion_time=s_e)
    assert np.all(np.abs(r.u - evo.u) <= 5 * r.u_err + 2e-4 * evo.u)
    assert np.all(np.abs(r.a2 - evo.a2) <= 5 * r.a2_err + 1e-3)
    sd = _count_sd(evo.collisions, 20000, runs=4)
    assert np.all(np.abs(r.collisions_per_particle - evo.collisions) < 5 * sd)
    # after freeze-out the simulated a2 is frozen too
    assert abs(r.a2[-1] - r.a2[-2]) < 5 * np.hypot(r.a2_err[-1], r.a2_err[-2])


def test_expansion_time_refused():
    for bad in (0.0, -2.0, float("nan")):
        with pytest.raises(InputError, match="expansion_time"):
            dsmc.simulate(100, [1.0], delta=0.1, expansion_time=bad)


def test_same_seed_same_numbers_with_expansion():
    a = dsmc.simulate(2000, [1.0, 5.0], delta=0.2, seed=4, expansion_time=3.0)
    b = dsmc.simulate(2000, [1.0, 5.0], delta=0.2, seed=4, expansion_time=3.0)
    assert np.array_equal(a.runs_a2, b.runs_a2) and np.array_equal(a.runs_u, b.runs_u)


@pytest.mark.slow
@pytest.mark.parametrize("delta, s_e", [(0.05, 3.0), (0.2, 10.0), (0.3, 100.0)])
def test_dsmc_expanding_against_closure3_precise(delta, s_e):
    """1e6 particle-equivalents per point: the expanding closure3 within 4 sigma in a2 and u
    (it is within the simulation's error in a fixed volume, docs/validation.md)."""
    t = np.logspace(-1, 4, 16)
    r = dsmc.simulate(100_000, t, delta=delta, seed=21, expansion_time=s_e, n_runs=10)
    evo = evolve(t, delta, model="closure3", expansion_time=s_e)
    z_a2 = (r.a2 - evo.a2) / r.a2_err
    z_u = (r.u - evo.u) / np.hypot(r.u_err, 5e-5 * evo.u)
    assert np.max(np.abs(z_a2)) < 4.0 and np.max(np.abs(z_u)) < 4.0
    assert np.mean(z_a2**2) < 2.0


def test_constant_eps_collapse_in_the_simulation_itself():
    """E14 with no model: an expanding and a fixed-volume simulation at constant eps have the
    same a2 at the same collision count, and u_exp = D^(2/3) u_fixed(N); Haff's law with
    expansion (E15) follows the simulated u."""
    s_e, eps, n = 10.0, 0.7, 20000
    t = np.array([0.3, 1.0, 3.0, 10.0, 1e3])
    e = dsmc.simulate(n, t, epsilon=eps, seed=8, expansion_time=s_e, n_runs=4)
    tf = np.concatenate([np.linspace(0.02, 1.0, 50), np.linspace(1.05, 6.0, 100)])
    f = dsmc.simulate(n, tf, epsilon=eps, seed=9, n_runs=4)
    a2_f = np.interp(e.collisions_per_particle, f.collisions_per_particle, f.a2)
    u_f = np.interp(e.collisions_per_particle, f.collisions_per_particle, f.u)
    err = np.hypot(e.a2_err, np.interp(e.collisions_per_particle, f.collisions_per_particle,
                                       f.a2_err))
    assert np.all(np.abs(e.a2 - a2_f) < 5 * err)
    d23 = ((s_e / (t + s_e)) ** 3) ** (2 / 3)
    u_err = np.hypot(e.u_err, d23 * np.interp(e.collisions_per_particle,
                                              f.collisions_per_particle, f.u_err))
    assert np.all(np.abs(e.u - d23 * u_f) < 5 * u_err)
    haff = evolve(t, None, model="haff", epsilon=eps, expansion_time=s_e)
    assert np.all(np.abs(e.u - haff.u) < 5 * e.u_err + 2e-3 * haff.u)  # Haff's a2 from t=0


def _script():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "validation_expansion.py"
    spec = importlib.util.spec_from_file_location("validation_expansion", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_validation_section_in_the_docs_is_replaced_not_duplicated():
    mod = _script()
    doc = mod.DOC.read_text()
    assert doc.count(mod.BEGIN) == 1 and doc.count(mod.END) == 1
    new = mod.BEGIN + "\nX\n" + mod.END
    once = mod.splice(doc, new)
    assert mod.splice(once, new) == once and once.count(mod.BEGIN) == 1
    assert mod.splice("# title\n", new) == "# title\n\n" + new + "\n"


@pytest.mark.slow
def test_validation_script_quick(tmp_path):
    import json
    import subprocess
    import sys

    script = _script().__file__
    proc = subprocess.run([sys.executable, script, "--quick", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = json.loads((tmp_path / "summary.json").read_text())["rows"]
    assert len(rows) == 36 and (tmp_path / "validation_expansion.png").is_file()


def test_snapshots_are_physical_velocities():
    """Snapshots of an expanding run are the peculiar velocities, rescaled by lambda(t)."""
    r = dsmc.simulate(3000, [5.0], delta=0.2, seed=1, expansion_time=3.0, snapshot_times=[5.0])
    v = r.snapshots[0, 0]
    assert np.sum(v * v) / (3 * 3000) == pytest.approx(r.u[0], rel=1e-12)
