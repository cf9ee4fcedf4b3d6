"""Multi-start, ensembles per mode, convergence rules, seeds
(granular_dating.inference.sampling)."""

from __future__ import annotations

import numpy as np
import pytest

from granular_dating.base.validation import InputError
from granular_dating.fitting import fit
from granular_dating.inference.sampling import SamplerSettings, diagnose

from ._dating_cases import (
    FAST,
    bimodal_case,
    impact_time_posterior_by_quadrature,
    small_delta_case,
)


def test_diagnose_accepts_independent_draws_and_rejects_a_random_walk():
    rng = np.random.default_rng(0)
    s = SamplerSettings()
    iid = rng.standard_normal((3000, 32, 2))
    d = diagnose(iid, s)
    assert d.converged, d.reasons
    assert np.all(d.tau < 2) and np.all(d.rhat < 1.01) and np.all(d.ess_bulk > 1000)
    walk = np.cumsum(rng.standard_normal((3000, 32, 2)), axis=0)
    d = diagnose(walk, s)
    assert not d.converged
    assert any("R-hat" in r for r in d.reasons)


def test_ar1_autocorrelation_time_matches_theory():
    """AR(1) with coefficient rho has tau = (1 + rho) / (1 - rho)."""
    rng = np.random.default_rng(1)
    rho, n, w = 0.8, 20000, 8
    x = np.empty((n, w, 1))
    x[0] = rng.standard_normal((w, 1))
    eps = rng.standard_normal((n, w, 1)) * np.sqrt(1 - rho**2)
    for i in range(1, n):
        x[i] = rho * x[i - 1] + eps[i]
    d = diagnose(x, SamplerSettings())
    assert d.tau[0] == pytest.approx((1 + rho) / (1 - rho), rel=0.1)


def test_settings_validation_names_the_key():
    with pytest.raises(InputError, match="nwalker"):
        SamplerSettings.from_dict({"nwalker": 3})
    with pytest.raises(InputError, match="max_steps"):
        SamplerSettings.from_dict({"max_steps": 0})
    with pytest.raises(InputError, match="variables"):
        SamplerSettings.from_dict({"variables": "polar"})


@pytest.fixture(scope="module")
def small_fit():
    obs, priors, truth = small_delta_case()
    return fit(obs, priors, model="linear", seed=11, sampler=FAST), truth


def test_injection_small_delta_recovers_truth_in_90_percent(small_fit):
    res, truth = small_fit
    s = res.summary()
    assert s["model_info"]["model"] == "linear"  # the physics (through its table)
    assert len([m for m in s["modes"] if m["probability"] > 0.01]) == 1
    for name in ("impact_time", "delta", "tau_c0", "initial_temperature"):
        p = s["parameters"][name]
        assert p["q05"] <= truth[name] <= p["q95"], (name, p, truth[name])
    a = truth["delta"] / truth["initial_temperature"] ** 0.1  # T0 in m2/s2 already
    p = s["parameters"]["A_alpha25"]
    assert p["q05"] <= a <= p["q95"]
    p = s["parameters"]["age"]
    assert p["q05"] <= 3.0 - truth["impact_time"] <= p["q95"]


def test_same_seed_same_numbers_other_seed_other_numbers():
    obs, priors, _ = small_delta_case()
    settings = dict(FAST, max_steps=100, check_every=50, n_prior_draws=100, n_starts=3)
    a = fit(obs, priors, model="linear", seed=5, sampler=settings)
    b = fit(obs, priors, model="linear", seed=5, sampler=settings)
    c = fit(obs, priors, model="linear", seed=6, sampler=settings)
    np.testing.assert_array_equal(a.draws("impact_time"), b.draws("impact_time"))
    np.testing.assert_array_equal(a.draws("tau_c0"), b.draws("tau_c0"))
    assert a.summary()["parameters"] == b.summary()["parameters"]
    assert not np.array_equal(a.draws("impact_time"), c.draws("impact_time"))


def test_multistart_finds_both_candidate_ages():
    from granular_dating.inference.likelihood import DataArrays, LogPosterior, make_space
    from granular_dating.inference.sampling import _prepare, find_modes

    obs, priors, truth = bimodal_case()
    _, pri, _ = _prepare(obs, priors, None, None)
    lp = LogPosterior(make_space(pri), DataArrays.from_observations(obs), "linear")
    modes = find_modes(lp, SamplerSettings.from_dict(FAST), np.random.default_rng(0))
    assert len(modes) == 2
    cut = modes[0].impact_range[1]
    assert -20 < cut < truth["impact_time"]
    assert modes[1].theta[0] == pytest.approx(truth["impact_time"], abs=0.3)
    assert modes[0].theta[0] < -30


@pytest.mark.slow
def test_bimodal_impact_time_reports_both_modes_with_quadrature_probabilities():
    """Two candidate ages; their probabilities agree with 1-D quadrature of the posterior."""
    obs, priors, truth = bimodal_case()
    res = fit(obs, priors, model="linear", seed=3, sampler=dict(FAST, max_steps=400))
    s = res.summary()
    modes = [m for m in s["modes"] if m["sampled"]]
    assert len(modes) == 2
    early = max(modes, key=lambda m: m["impact_time_median"])
    late = min(modes, key=lambda m: m["impact_time_median"])
    # the injected impact is inside the early mode's 90 % interval
    assert early["impact_time_q05"] <= truth["impact_time"] <= early["impact_time_q95"]
    assert late["impact_time_q95"] < -20 < early["impact_time_q05"]
    # independent truth: quadrature over the impact time with delta and tau_c0 fixed
    grid = np.linspace(-200.0, 0.0, 40001)
    dens = impact_time_posterior_by_quadrature(obs, truth, grid)
    cut = early["impact_time_low"]
    p_early = dens[grid > cut].sum() / dens.sum()
    assert early["probability"] == pytest.approx(p_early, abs=0.2 * p_early + 3 * (
        early["probability_err"] or 0))
    # every posterior draw of the mixture lies in one of the two modes' intervals
    ti = res.draws("impact_time")
    frac_early = np.mean(ti > cut)
    assert frac_early == pytest.approx(early["probability"], abs=0.02)


class _Gauss:
    """An unnormalised Gaussian density with known integral."""

    def __init__(self, sd):
        self.sd = np.asarray(sd, dtype=float)

    def log_prob(self, x):
        return -0.5 * np.sum((x / self.sd) ** 2, axis=1) + 3.0


def test_mode_evidence_by_importance_sampling_matches_gaussian_integral():
    """Widths 10 and 1e-5 side by side (a broad impact time next to a sharp delta)."""
    from granular_dating.inference.sampling import mode_log_evidence

    sd = np.array([10.0, 1e-5, 3e-5])
    rng = np.random.default_rng(0)
    x = rng.standard_normal((5000, 3)) * sd
    exact = 3.0 + float(np.sum(np.log(np.sqrt(2 * np.pi) * sd)))
    log_z, rel = mode_log_evidence(_Gauss(sd), x, 4000, rng)
    assert log_z == pytest.approx(exact, abs=max(4 * rel, 0.01))
    assert rel < 0.05


def test_resume_from_checkpoint_continues_without_losing_or_duplicating(tmp_path):
    """A fit stopped by its step cap and resumed with a larger cap equals one long fit."""
    import h5py

    obs, priors, _ = small_delta_case()
    st = dict(FAST, max_steps=100, check_every=50, n_prior_draws=100, n_starts=3,
              n_tau=1e3)
    ck = tmp_path / "ck.h5"
    fit(obs, priors, model="linear", seed=2, sampler=st, checkpoint=ck)
    res_b = fit(obs, priors, model="linear", seed=2, sampler=dict(st, max_steps=200),
                checkpoint=ck, resume=True)
    ref = tmp_path / "ref.h5"
    res_a = fit(obs, priors, model="linear", seed=2, sampler=dict(st, max_steps=200),
                checkpoint=ref)
    with h5py.File(ck, "r") as b, h5py.File(ref, "r") as a:
        assert b["mode_0"].attrs["iteration"] == 200
        np.testing.assert_array_equal(a["mode_0"]["chain"][...], b["mode_0"]["chain"][...])
    np.testing.assert_array_equal(res_a.draws("delta"), res_b.draws("delta"))
    with pytest.raises(InputError, match="different fit"):
        fit(obs, priors, model="linear", seed=3, sampler=st, checkpoint=ck, resume=True)
    with pytest.raises(InputError, match="no checkpoint"):
        fit(obs, priors, model="linear", seed=2, sampler=st, checkpoint=tmp_path / "x.h5",
            resume=True)


def test_settings_validation_of_the_temperature_variable_and_the_pilot():
    with pytest.raises(InputError, match="temperature_variable"):
        SamplerSettings.from_dict({"temperature_variable": "T1"})
    from granular_dating.inference.convergence import VERDICT_WEIGHT
    from granular_dating.inference.settings import MAX_PILOT_WEIGHT

    assert MAX_PILOT_WEIGHT == VERDICT_WEIGHT
    with pytest.raises(InputError, match="pilot_weight"):
        SamplerSettings.from_dict({"pilot_weight": 0.05})  # above the verdict's 1 %
    with pytest.raises(InputError, match="pilot_steps"):
        SamplerSettings.from_dict({"pilot_steps": -1})


def _minor_mode_case():
    """The two candidate ages of :func:`bimodal_case` under a normal impact-time prior
    (mean -47 d, sd 20 d, truncated to [-200, 0] d) that leaves the early mode ~0.4 %."""
    from granular_dating.inference.priors import TruncatedNormal

    obs, priors, truth = bimodal_case()
    prior = TruncatedNormal(-47.0, 20.0, low=-200.0, high=0.0, unit="d", name="impact_time")
    return obs, priors.with_prior(prior), truth, prior


PILOT = dict(FAST, max_steps=3000, check_every=100, pilot_steps=200)


@pytest.fixture(scope="module")
def minor_mode_fit():
    obs, priors, truth, prior = _minor_mode_case()
    return fit(obs, priors, model="linear", seed=3, sampler=PILOT)


def test_a_mode_below_the_pilot_weight_is_sampled_by_the_pilot_only(minor_mode_fit):
    """The early mode's weight from its pilot is below 1 %: it stops after the pilot, says
    so, and keeps its weight (1-D quadrature of the posterior, the independent truth); with
    ``pilot_weight = 0`` it runs on like the other mode."""
    obs, priors, truth, prior = _minor_mode_case()
    st = PILOT
    res = minor_mode_fit
    s = res.summary()
    modes = [m for m in s["modes"] if m["sampled"]]
    assert len(modes) == 2
    early = max(modes, key=lambda m: m["impact_time_median"])
    late = min(modes, key=lambda m: m["impact_time_median"])
    grid = np.linspace(-200.0, 0.0, 40001)
    dens = impact_time_posterior_by_quadrature(obs, truth, grid) * np.exp(prior.logpdf(grid))
    p_early = dens[grid > early["impact_time_low"]].sum() / dens.sum()
    assert 1e-3 < p_early < 6e-3
    assert early["probability"] == pytest.approx(p_early, rel=0.3)
    assert early["diagnostics"]["steps"] == 200 and not early["converged"]
    assert "not sampled to convergence" in early["note"]
    assert late["diagnostics"]["steps"] > 200 and late["converged"]
    assert s["convergence"]["converged"]  # the early mode cannot decide the verdict
    assert any("pilot only" in w for w in s["warnings"])
    # its pilot draws are in the mixture at its weight
    assert np.mean(res.draws("impact_time") > early["impact_time_low"]) == pytest.approx(
        early["probability"], abs=2e-3)
    # no pilot: the early mode is sampled past the pilot's length
    res0 = fit(obs, priors, model="linear", seed=3, sampler=dict(st, pilot_weight=0.0))
    early0 = max((m for m in res0.summary()["modes"] if m["sampled"]),
                 key=lambda m: m["impact_time_median"])
    assert early0["diagnostics"]["steps"] > 200 and "note" not in early0


def test_the_pilot_decides_the_same_when_resumed(minor_mode_fit, tmp_path):
    """Stopped by the step cap after the pilot, resumed with the full cap: the same modes
    stopped, the same chains and draws as the uninterrupted fit."""
    obs, priors, _, _ = _minor_mode_case()
    ck = tmp_path / "ck.h5"
    fit(obs, priors, model="linear", seed=3, sampler=dict(PILOT, max_steps=300),
        checkpoint=ck)
    res = fit(obs, priors, model="linear", seed=3, sampler=PILOT, checkpoint=ck, resume=True)
    ref = minor_mode_fit
    np.testing.assert_array_equal(res.draws("impact_time"), ref.draws("impact_time"))
    steps = [[m.get("diagnostics", {}).get("steps") for m in r.summary()["modes"]]
             for r in (res, ref)]
    assert steps[0] == steps[1]
