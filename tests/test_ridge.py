"""The ridge variables of the sampler (granular_dating.inference.ridge): the inverse of the
table's cooling curve, the map and its exact Jacobian against finite differences, and the
density they give against the plain posterior."""

from __future__ import annotations

import numpy as np
import pytest

from granular_dating.inference.ridge import RidgeMap
from granular_dating.inference.sampling import (
    EnsemblePosterior,
    build_logpost,
    clock_frame,
    ridge_applies,
)
from granular_dating.observations import Observations

from ._dating_cases import fd_log_det


@pytest.fixture(scope="module")
def logpost():
    """A late cooling cloud (a2 and T over 90 d), fitted with the default model and priors."""
    t = np.linspace(0.0, 90.0, 31)
    obs = Observations(time=t, a2=np.full(t.size, -0.012), a2_err=np.full(t.size, 1e-3),
                       temperature=0.05 * (1 + t / 60.0) ** -1.7,
                       temperature_err=np.full(t.size, 5e-4), time_unit="d",
                       temperature_unit="m2 / s2")
    lp, *_ = build_logpost(obs, None, model="auto")
    lp, _ = clock_frame(lp)
    assert lp.model == "table" and ridge_applies(lp)
    return lp


@pytest.fixture(scope="module")
def draws(logpost):
    """Plain points of finite posterior density (prior draws)."""
    th = logpost.space.sample_prior(np.random.default_rng(3), 4000)
    return th[np.isfinite(logpost.log_prob(th))][:300]


def test_the_inverse_of_the_cooling_curve(logpost):
    fused = logpost._fused
    rng = np.random.default_rng(1)
    delta = rng.uniform(0.005, 0.3, 200)
    tau = 10 ** rng.uniform(-2, 9, 200)
    log_u, outside = fused.log_u(tau, delta)
    assert not outside.any()
    back, slope, out2 = fused.invert_log_u(log_u, delta)
    assert not out2.any()
    np.testing.assert_allclose(back, tau, rtol=1e-9)
    h = 1e-6 * tau
    up, _ = fused.log_u(tau + h, delta)
    dn, _ = fused.log_u(tau - h, delta)
    np.testing.assert_allclose(slope, (up - dn) / (2 * h), rtol=1e-5)
    assert np.all(slope < 0)
    # a state cooler than the table reaches, or a positive log u, is not inverted
    _, _, flag = fused.invert_log_u(np.array([-1e4, 0.5]), np.array([0.1, 0.1]))
    assert flag.all()


def test_the_map_round_trips(logpost, draws):
    rm = RidgeMap(logpost.space, float(logpost.data.time[0]), logpost._fused)
    new = rm.from_plain(draws)
    assert np.all(np.isfinite(new))
    # the impact column holds ln T(t_1), the T0 column ln T0: rho = ln(T0 / T(t_1)) >= 0
    assert np.all(new[:, 3] - new[:, 0] >= 0)
    np.testing.assert_array_equal(new[:, [1, 3]], draws[:, [1, 3]])  # ln delta, ln T0 kept
    back, logj = rm.to_plain(new)
    assert np.all(np.isfinite(logj))
    scale = 1.0 + np.abs(draws)
    assert np.max(np.abs(back - draws) / scale) < 1e-8


def test_the_jacobian_is_exact(logpost, draws):
    """ln |det d plain / d ridge| against a central finite-difference determinant."""
    rm = RidgeMap(logpost.space, float(logpost.data.time[0]), logpost._fused)
    new = rm.from_plain(draws[:12])
    _, logj = rm.to_plain(new)
    for x, lj in zip(new, logj, strict=True):
        assert fd_log_det(rm.to_plain, x) == pytest.approx(lj, abs=1e-4)


def test_the_density_is_the_plain_one_times_the_jacobian(logpost, draws):
    rm = RidgeMap(logpost.space, float(logpost.data.time[0]), logpost._fused)
    ens = EnsemblePosterior(logpost, logpost.space, ridge=rm)
    new = ens.from_plain(draws)
    got = ens.log_prob(new) - ens.log_jacobian(new)
    want = logpost.log_prob(draws)
    # the round trip of the parameters is exact to ~1e-9 (the map's Newton inverse); far in
    # the tail (ln p ~ -1e7, where the model-error term is steep) that moves ln p by 1e-6
    near = want > want.max() - 1e4
    assert near.sum() >= 10
    np.testing.assert_allclose(got[near], want[near], rtol=1e-9)
    np.testing.assert_allclose(got, want, rtol=1e-5)
    np.testing.assert_allclose(ens.to_plain(new), draws, rtol=1e-8, atol=1e-8)
    # outside the map's domain (rho < 0: a gas hotter than at the impact) the density is 0
    bad = new[:3].copy()
    bad[:, 0] = bad[:, 3] + 1.0
    assert np.all(ens.log_prob(bad) == -np.inf)


def _campaign_fit(monkeypatch, prefix: str, seed: int, **scene_changes):
    """A scene of ``scripts/campaign.py`` (its fields changed by ``scene_changes``) fitted
    with the default sampler; the result and the posteriors its ensembles sampled."""
    import warnings
    from dataclasses import replace

    from granular_dating import fit
    from granular_dating.inference import sampling

    from ._dating_cases import script_module

    campaign = script_module("campaign")
    scene = replace(next(s for s in campaign.SCENES if s.name.startswith(prefix)),
                    **scene_changes)
    task, _ = campaign.make_task(scene, seed)
    obs = task.pop("observations")
    used = []
    run = sampling.run_ensemble

    def recording(post, *args, **kwargs):
        used.append(post)
        return run(post, *args, **kwargs)

    monkeypatch.setattr(sampling, "run_ensemble", recording)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fit(obs, **task), used


def _assert_converged_clean(res, used, old_modes_in_origin: bool = False):
    """Converged within the cap in the ridge variables (with ``old_modes_in_origin``: an
    ensemble of an old-age mode may take the power-law origin's variables instead, the
    regime rule of docs/dating.md), no walker re-seeded or lagging."""
    from granular_dating.inference.moves import RidgeJumpMove
    from granular_dating.inference.sampling import MAX_STEPS, ensemble_moves

    s = res.summary()
    conv = s["convergence"]
    ridge = [p for p in used if p.ridge is not None]
    assert ridge  # the ridge variables
    if old_modes_in_origin:
        assert all(p.ridge is not None or p.base.space.origin for p in used)
    else:
        assert len(ridge) == len(used)
    assert all(any(isinstance(m, RidgeJumpMove) for m, _ in ensemble_moves(p)) for p in ridge)
    assert conv["converged"], conv["warnings"]
    assert conv["repaired_walkers"] == 0  # no walker was stuck
    for m in conv["modes"]:
        assert m["n_draws_below"] == 0  # the 40-nat rule
        assert m["max_abs_median_z"] <= 2.576  # every walker's median inside the pooled 99 %
    assert all(m["diagnostics"]["steps"] < MAX_STEPS for m in s["modes"] if m["sampled"])


def test_a_ridge_fit_converges_with_no_stuck_walker(monkeypatch):
    """The fast basalt cloud of scripts/campaign.py (impact 2 d before the first epoch, T0
    prior-dominated) with the default sampler: the ridge variables and their jump move,
    converged within the cap, no walker re-seeded, none lagging (the 40-nat rule and the
    walker medians)."""
    res, used = _campaign_fit(monkeypatch, "fast basalt cloud", 71)
    _assert_converged_clean(res, used)


@pytest.mark.slow
@pytest.mark.parametrize(("prefix", "seed"), [("basalt, 90 d, clock -50 d", 62),
                                              ("basalt boulders", 69),
                                              ("basalt, line of sight", 1073)])
def test_a_sharp_peak_on_a_plateau_converges_within_the_cap(monkeypatch, prefix, seed):
    """The campaign fits that stopped at the 20 000-step cap before the ridge jump
    (docs/sbc.md, "Ridge scenes"): a sharp peak at the data's T0 on a plateau of hotter,
    older clouds up to the T0 prior's bound (autocorrelation times 400-700 steps).  Each now
    converges within the default cap with no walker re-seeded or lagging; the line-of-sight
    scene's young mode, where the gas at the optimum has hardly cooled but the data leave
    open how much, takes the ridge variables too."""
    res, used = _campaign_fit(monkeypatch, prefix, seed)
    _assert_converged_clean(res, used)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [2, 3])
def test_the_line_of_sight_with_400_000_grains_converges(monkeypatch, seed):
    """The line of sight with 400 000 grains per epoch, noise seeds 2 and 3: a young mode
    whose ridge is open (:func:`sampling._ridge_open`); in the plain variables each fit once
    stopped at the cap (tau_max 818, R-hat 1.075 for seed 2), in the ridge variables each
    converges inside it with no walker re-seeded or lagging.  An old-age mode beside it (seed
    2, 134 d before the first epoch, found beside it since the temperature correction of
    ``boltzmann``) is sampled in the power-law origin's variables."""
    res, used = _campaign_fit(monkeypatch, "basalt, line of sight", seed, samples=400_000)
    _assert_converged_clean(res, used, old_modes_in_origin=True)


def _modes(prefix: str, seed: int, **scene_changes):
    """The clock-framed posterior of a campaign scene, its ridge map and the multi-start's
    modes (default settings)."""
    from dataclasses import replace

    from granular_dating.inference.modes import find_modes
    from granular_dating.inference.settings import SamplerSettings

    from ._dating_cases import script_module

    campaign = script_module("campaign")
    scene = replace(next(s for s in campaign.SCENES if s.name.startswith(prefix)),
                    **scene_changes)
    task, _ = campaign.make_task(scene, seed)
    # the posterior these rules were measured on: the model's error left out
    lp, *_ = build_logpost(task.pop("observations"), task.get("priors"), model="auto",
                           model_options={"model_error": "ignore"})
    lp, _ = clock_frame(lp)
    # the fit's own multi-start seed (run_fit: the first of five spawned from the seed)
    ss_multi = np.random.SeedSequence(task["seed"]).spawn(5)[0]
    modes = find_modes(lp, SamplerSettings(), np.random.default_rng(ss_multi))
    return lp, RidgeMap(lp.space, float(lp.data.time[0]), lp._fused), modes


def test_auto_takes_the_ridge_variables_where_the_ridge_is_open():
    """The line of sight with 400 000 grains per epoch (noise seed 2, docs/sbc.md): its
    young mode (rho ~ 0.05, Laplace sd ~ 0.02; within half a nat of an old one) is one the
    cooling and the width rules alone would keep in the plain variables, in which the fit
    once stopped at the cap (tau 818) when that mode was the optimum; the posterior four
    units of ln T0 up the ridge is within 6 nats of it, so the open ridge takes the ridge
    variables.  A young mode whose ridge closes (water ice over 30 d, 12 nats down) keeps
    the plain ones."""
    from granular_dating.inference import sampling

    lp, ridge, modes = _modes("basalt, line of sight", 2, samples=400_000)
    mode = min(modes, key=lambda m: float(ridge.rho(ridge.from_plain(m.theta[None, :]))[0]))
    new = ridge.from_plain(mode.theta[None, :])
    rho, sd = float(ridge.rho(new)[0]), sampling._rho_sd(ridge, mode)
    assert rho < sampling.RIDGE_MIN_COOLING and rho + sd < sampling.RIDGE_MIN_COOLING
    assert sampling._ridge_open(lp, ridge, mode, new)
    assert sampling._ridge_suits(lp, ridge, mode)

    lp, ridge, modes = _modes("water_ice, 30 d", 64)
    rhos = [float(ridge.rho(ridge.from_plain(m.theta[None, :]))[0]) for m in modes]
    young = [m for m, r in zip(modes, rhos, strict=True) if r < sampling.RIDGE_MIN_COOLING]
    assert young, rhos
    for m in young:
        assert not sampling._ridge_open(lp, ridge, m, ridge.from_plain(m.theta[None, :]))
