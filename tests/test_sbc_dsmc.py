"""The observations of ``scripts/sbc_dsmc.py``: made from the high-statistics DSMC runs, at
a simulated delta and (``--draw-delta``) between them."""

from __future__ import annotations

from importlib import resources

import numpy as np

from ._dating_cases import script_module

RUNS = resources.files("granular_dating").joinpath("data", "boltzmann_floor.npz")


def _truth(delta: float) -> dict:
    return {"impact_time": -0.4, "tau_c0": 0.05, "initial_temperature": 3.0, "delta": delta}


def test_at_a_simulated_delta_the_drawn_observations_are_the_simulations():
    """At a simulated delta, the model plus the simulation's deviation from it is the
    simulation's own curve (the fixed-delta observations), to the splines' accuracy; noise
    switched off (a2 error 1e-15; the temperature's 2 % noise is common to both and cancels
    with the same generator)."""
    sd = script_module("sbc_dsmc")
    res = sd.residuals(RUNS, smoothed=False)
    spl = sd.curves(RUNS)
    for delta in (0.05, 0.2):
        truth = _truth(delta)
        obs = sd.observe(truth, res, 1e-15, np.random.default_rng(1))
        tau = (sd.sbc.TIMES - truth["impact_time"]) / truth["tau_c0"]
        a2, u = sd._at(spl[delta], tau)
        rng = np.random.default_rng(1)
        rng.standard_normal(tau.size)  # the a2 noise's draws
        temp = u * truth["initial_temperature"]
        temp = temp + sd.sbc.T_REL_ERR * temp * rng.standard_normal(tau.size)
        np.testing.assert_allclose(obs.a2, a2, rtol=0, atol=2e-6)
        np.testing.assert_allclose(obs.temperature, temp, rtol=2e-5)


def test_between_simulated_deltas_the_deviation_is_interpolated():
    """Between two simulated deltas the observations' deviation from the model lies between
    its values at the two (linear in delta), and it is not zero: the model's real error goes
    with the data."""
    from granular_dating import evolve

    sd = script_module("sbc_dsmc")
    res = sd.residuals(RUNS)
    lo, hi = 0.1, 0.15
    dev = {}
    for delta in (lo, 0.125, hi):
        truth = _truth(delta)
        obs = sd.observe(truth, res, 1e-15, np.random.default_rng(2))
        tau = (sd.sbc.TIMES - truth["impact_time"]) / truth["tau_c0"]
        dev[delta] = obs.a2 - evolve(tau, delta, model="boltzmann", accelerate=False).a2
    np.testing.assert_allclose(dev[0.125], 0.5 * (dev[lo] + dev[hi]), rtol=0, atol=1e-12)
    assert np.max(np.abs(dev[0.125])) > 1e-5


def test_the_default_deviation_is_the_certifications_smoothed_one():
    """By default the deviation carried by the data is the simulation's smoothed over the
    records as the stated bound's certification smooths it (its own noise averaged)."""
    sd = script_module("sbc_dsmc")
    floor = script_module("validation_floor")
    deltas, raw = sd.residuals(RUNS, smoothed=False)
    _, smoothed = sd.residuals(RUNS)
    for k in (0, 3):
        x = raw[k][0].x
        for q in (0, 1):
            np.testing.assert_allclose(smoothed[k][q](x), floor.smooth(raw[k][q](x)),
                                       rtol=0, atol=1e-12)
        assert np.std(np.diff(smoothed[k][0](x))) < np.std(np.diff(raw[k][0](x)))
