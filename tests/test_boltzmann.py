"""Tests of the "boltzmann" forward model (closure corrected against DSMC).

The decisive test compares it with a *fresh* direct simulation (seeds not used for the fit)
within the model's stated error bound plus the simulation's statistical error.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from granular_dating import evolve
from granular_dating.base.validation import InputError
from granular_dating.kinetics import boltzmann
from granular_dating.kinetics.validity import Z_MAX
from granular_dating.simulation import monodisperse as dsmc


def test_correction_file_is_sane():
    c = boltzmann.correction()
    assert c.base in ("closure", "closure3")
    assert 0 < c.t_r < 50
    # the correction is small: |kappa| < 0.5 over the simulated delta'
    for dp in np.linspace(0, c.delta_prime_range[1], 20):
        assert abs(c.k0 + c.k1 * dp) < 0.5
    assert 0 < c.a2_rel < 0.5 and 0 <= c.a2_abs < 0.01 and 0 < c.u_rel < 0.05


def test_initial_state_and_slope_are_the_bases():
    # at t = 0 the gas is Maxwellian: u = 1, a2 = 0, and the closure's slope (exact there)
    # is kept: the correction ramps as 1 - exp(-t/t_r)
    ev = evolve([0.0, 1e-6], 0.1, model="boltzmann", accelerate=False)
    cl = evolve([0.0, 1e-6], 0.1, model=boltzmann.correction().base, accelerate=False)
    assert ev.u[0] == 1.0 and ev.a2[0] == 0.0
    assert ev.a2[1] == pytest.approx(cl.a2[1], rel=1e-4)


def test_long_times_finite_and_tend_to_base_times_one_plus_kappa():
    c = boltzmann.correction()
    t = np.array([1e4, 1e8, 1e12, 1e15])
    for delta in (1e-4, 0.01, 0.3):
        ev = evolve(t, delta, model="boltzmann", accelerate=False)
        cl = evolve(t, delta, model=c.base, accelerate=False)
        assert np.all(np.isfinite(ev.a2)) and np.all(ev.u > 0)
        # the temperature's correction has settled to its late offset (t >> t_u)
        np.testing.assert_allclose(ev.u / cl.u, np.exp(boltzmann.u_correction().epsilon(delta)),
                                   rtol=1e-12)
        dp = delta * (2 * cl.u) ** 0.1
        np.testing.assert_allclose(ev.a2 / cl.a2, 1 + c.k0 + c.k1 * dp, rtol=1e-9)


def test_delta_range_enforced():
    with pytest.raises(InputError, match="delta"):
        boltzmann.solve(np.array([1.0]), 0.35)


def _window_means(t, runs, lo, hi):
    sel = (t >= lo) & (t <= hi)
    per_run = runs[:, sel].mean(axis=1)
    return per_run.mean(), per_run.std(ddof=1) / math.sqrt(per_run.size)


@pytest.mark.parametrize(("delta", "seed"), [(0.15, 90210), (0.05, 4242)])
def test_agrees_with_fresh_dsmc_within_stated_error(delta, seed):
    t = np.concatenate([[0.0], np.logspace(-1, math.log10(300.0), 30)])
    r = dsmc.simulate(20_000, t, delta=delta, seed=seed, n_runs=6, progress=False)
    ev = evolve(t, delta, model="boltzmann")
    bound_a2, bound_u = boltzmann.error_bound(ev.a2, delta)
    for lo, hi in ((1.0, 10.0), (10.0, 300.0)):
        m_dsmc, s_dsmc = _window_means(t, r.runs_a2, lo, hi)
        sel = (t >= lo) & (t <= hi)
        m_model = ev.a2[sel].mean()
        allowed = bound_a2[sel].max() + Z_MAX * s_dsmc
        assert abs(m_model - m_dsmc) < allowed, (lo, hi, m_model, m_dsmc, allowed)
    # temperature: pointwise within the bound plus 3 sigma
    rel = np.abs(ev.u[1:] / r.u[1:] - 1)
    assert np.all(rel < bound_u + 3 * r.u_err[1:] / r.u[1:])
