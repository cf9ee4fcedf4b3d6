"""Walkers that cannot be left behind, and a convergence verdict that can fail.

Independent truths: constructed chains whose defects are known (a draw 45 nats below the
best, a walker whose median is at a known normal score), a target with a trap that no
ensemble move can leave, and injected parameters of scenes made with the package's own
forward model.
"""

from __future__ import annotations

import warnings

import astropy.units as u
import numpy as np
import pytest

from granular_dating.inference.convergence import (
    CHAIN_MEDIAN_Z,
    LP_GAP_MAX,
    diagnose,
    stuck_walkers,
)
from granular_dating.inference.sampling import SamplerSettings, run_ensemble

from ._dating_cases import script_module

# ----------------------------------------------------------------------------- the verdict


def _iid(steps: int, walkers: int, ndim: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    chain = rng.standard_normal((steps, walkers, ndim))
    return chain, -0.5 * np.sum(chain**2, axis=-1)


def test_draws_40_nats_below_the_best_flip_converged():
    s = SamplerSettings()
    chain, lp = _iid(3000, 32, 2, seed=0)
    d = diagnose(chain, s, log_prob=lp)
    assert d.converged, d.reasons
    assert np.all(d.n_below == 0) and np.max(d.lp_gap) < 20
    # one walker's draws 45 nats below the best, late in the chain (after any burn-in)
    lp[-50:, 7] = np.max(lp) - (LP_GAP_MAX + 5.0)
    d = diagnose(chain, s, log_prob=lp)
    assert not d.converged
    assert d.n_below[7] == 50 and np.sum(d.n_below) == 50
    assert d.reasons == [r for r in d.reasons if "nats below" in r] and len(d.reasons) == 1
    assert d.to_dict()["chains"][7]["n_draws_below"] == 50


def test_a_walker_median_outside_the_pooled_99_percent_flips_converged():
    """1000 walkers, so that one displaced walker leaves R-hat and ESS passing: the median
    rule alone decides."""
    s = SamplerSettings(ess_min=1000, check_every=50, tau_rtol=0.2)
    chain, lp = _iid(200, 1000, 2, seed=1)
    d = diagnose(chain, s, log_prob=lp)
    assert d.converged, d.reasons
    assert np.nanmax(np.abs(d.median_z)) < CHAIN_MEDIAN_Z
    # walker 5 sits at the pooled 99.8 % point (normal score 2.9) in parameter 1
    rng = np.random.default_rng(2)
    chain[:, 5, 1] = 2.9 + 0.05 * rng.standard_normal(200)
    d = diagnose(chain, s, log_prob=lp)
    assert not d.converged
    assert np.all(d.rhat < s.rhat_max)  # R-hat alone would have passed it
    assert len(d.reasons) == 1 and "median" in d.reasons[0]
    assert d.median_z[5, 1] == pytest.approx(2.9, abs=0.1)
    far = np.flatnonzero(np.any(np.abs(d.median_z) > CHAIN_MEDIAN_Z, axis=1))
    assert far.tolist() == [5]


def test_stuck_walkers_are_those_far_below_the_ensemble():
    rng = np.random.default_rng(3)
    lp = -0.5 * rng.chisquare(4, size=(100, 16))
    assert stuck_walkers(lp, 4).size == 0
    lp[:, 3] -= 30.0  # 30 nats below: beyond chi2_4's 1e-9 tail (22.7 nats)
    assert stuck_walkers(lp, 4).tolist() == [3]


# ------------------------------------------------------------------------ repair in the run


class _Trap:
    """A 3-D standard normal, and a trap 100 nats lower behind a gap no move can cross.

    The density is zero for 5 < x0 < 15; beyond, a narrow Gaussian bump at x0 = 20 with peak
    ln p = -100.  A walker in the trap cannot leave it: the stretch move would need a factor
    below 1/4 towards a walker near 0 (emcee draws it in [1/2, 2]), and differential
    evolution steps are the size of the ensemble's spread.
    """

    def log_prob(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(x)
        main = -0.5 * np.sum(x**2, axis=1)
        trap = -100.0 - 0.5 * ((x[:, 0] - 20.0) ** 2 + np.sum(x[:, 1:] ** 2, axis=1))
        out = np.where(x[:, 0] <= 5.0, main, np.where(x[:, 0] >= 15.0, trap, -np.inf))
        return out


_TRAP_SETTINGS = SamplerSettings(nwalkers=16, max_steps=3000, check_every=100, n_tau=20,
                                 tau_rtol=0.2, rhat_max=1.05, ess_min=300, progress=False)


def _trap_start(seed: int = 0) -> np.ndarray:
    p0 = 0.5 * np.random.default_rng(seed).standard_normal((16, 3))
    p0[4] = [20.0, 0.0, 0.0]  # a deliberately bad initialisation: one walker in the trap
    return p0


def _run(backend, settings, repair=True):
    from granular_dating.inference.sampling import _legacy_state

    ss = np.random.SeedSequence(7)
    return run_ensemble(_Trap(), _trap_start(), backend, settings, _legacy_state(ss),
                        repair_seed=ss, repair=repair)


def test_a_walker_left_in_a_trap_is_reseeded_and_the_verdict_fails_without_repair():
    import emcee

    bad = emcee.backends.Backend()
    d = _run(bad, _TRAP_SETTINGS, repair=False)
    assert not d.converged and d.repaired == 0
    assert any("nats below" in r for r in d.reasons)
    assert np.all(bad.get_chain()[:, 4, 0] >= 15.0)  # it never left the trap
    good = emcee.backends.Backend()
    d = _run(good, _TRAP_SETTINGS)
    assert d.converged, d.reasons
    assert d.repaired == 1 and d.start == _TRAP_SETTINGS.check_every
    assert d.discard >= d.start
    kept = good.get_chain()[d.discard:]
    assert np.all(kept[:, :, 0] <= 5.0)  # no kept draw in the trap
    # the kept draws are the standard normal
    flat = kept.reshape(-1, 3)
    assert np.all(np.abs(flat.mean(axis=0)) < 0.15)
    assert np.all(np.abs(flat.std(axis=0) - 1) < 0.1)


def test_repair_is_the_same_when_resumed():
    """Stopped at 200 steps (after the re-seeding at 100) and resumed to 600 = one run to 600,
    bit for bit, with the same count of re-seeded walkers."""
    from dataclasses import replace

    import emcee

    short = replace(_TRAP_SETTINGS, max_steps=200, n_tau=1e3)
    long = replace(short, max_steps=600)
    a = emcee.backends.Backend()
    _run(a, short)
    d_a = _run(a, long)
    b = emcee.backends.Backend()
    d_b = _run(b, long)
    np.testing.assert_array_equal(a.get_chain(), b.get_chain())
    np.testing.assert_array_equal(a.get_log_prob(), b.get_log_prob())
    assert d_a.repaired == d_b.repaired == 1 and d_a.start == d_b.start == 100


# ------------------------------------------------------------ the basalt scene, four seeds


def basalt_observations(shift: float = 0.0):
    """31 epochs every 3 d from 0 to 90 d of Cloud("basalt", R = 1.5 m, n = 2e-7 m-3,
    sigma = 0.3 m/s) hit at -7 d, by the package's forward model; a2 error 1e-3, T 1 %."""
    from granular_dating import Cloud
    from granular_dating.observations import Observations

    cloud = Cloud("basalt", grain_radius=1.5 * u.m, number_density=2e-7 * u.m**-3,
                  initial_temperature=0.3 * u.m / u.s)
    t = np.arange(31) * 3.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a2, temp = cloud.predict((t + 7.0) * u.d)
    temp = temp.to_value(u.m**2 / u.s**2)
    rng = np.random.default_rng(0)
    te = 0.01 * temp
    obs = Observations(time=t + shift, a2=a2.value + 1e-3 * rng.standard_normal(t.size),
                       a2_err=np.full(t.size, 1e-3),
                       temperature=temp + te * rng.standard_normal(t.size),
                       temperature_err=te, time_unit="d", temperature_unit="m2 / s2")
    return obs, cloud


def _basalt_fit(seed: int, shift: float = 0.0):
    from granular_dating import fit

    obs, cloud = basalt_observations(shift)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = fit(obs, model="auto", seed=seed, progress=False)
    return res, cloud


def _check_basalt(res, cloud, shift=0.0):
    s = res.summary()
    conv = s["convergence"]
    assert conv["converged"], conv["warnings"]
    p = s["parameters"]
    # the injected truths inside the 90 % intervals
    assert p["impact_time"]["q05"] <= -7.0 + shift <= p["impact_time"]["q95"]
    assert p["delta"]["q05"] <= cloud.delta <= p["delta"]["q95"]
    assert p["impact_time"]["q95"] - p["impact_time"]["q05"] < 8.0  # not a stuck walker's
    # no kept draw of the dominant mode far below its best
    main = int(np.argmax([m.get("probability") or 0 for m in s["modes"]]))
    k = [i for i, m in enumerate(s["modes"]) if m["sampled"]].index(main)
    assert conv["modes"][k]["n_draws_below"] == 0
    assert conv["modes"][k]["max_abs_median_z"] < CHAIN_MEDIAN_Z
    return s


@pytest.fixture(scope="module")
def basalt_seed_3():
    return _basalt_fit(3)


def test_basalt_scene_default_priors_seed_3(basalt_seed_3):
    res, cloud = basalt_seed_3
    _check_basalt(res, cloud)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 4])
def test_basalt_scene_default_priors_other_seeds(seed):
    res, cloud = _basalt_fit(seed)
    _check_basalt(res, cloud)


def test_a_clock_whose_zero_is_not_the_first_epoch_gives_the_same_draws(basalt_seed_3):
    """The same scene with every epoch 50 d later (whole days: the shifted epochs and prior
    bounds are exact floating-point numbers), same seed: the impact times differ by exactly
    the offset, every sampled parameter is identical bit for bit, and the age (the last
    epoch minus the shifted impact time) to the rounding of that shift."""
    a, cloud = basalt_seed_3
    b, _ = _basalt_fit(3, shift=50.0)
    _check_basalt(b, cloud, shift=50.0)
    ta, tb = a.draws("impact_time"), b.draws("impact_time")
    assert ta.shape == tb.shape and ta.size > 1000
    np.testing.assert_allclose(tb - ta, 50.0, rtol=1e-12, atol=0)
    for name in ("delta", "tau_c0", "initial_temperature", "A_alpha25"):
        np.testing.assert_array_equal(a.draws(name), b.draws(name), err_msg=name)
    np.testing.assert_allclose(a.draws("age"), b.draws("age"), rtol=0,
                               atol=4 * np.spacing(50.0 + np.max(np.abs(ta))))
    sa, sb = a.summary(), b.summary()
    assert [m["diagnostics"]["steps"] for m in sa["modes"] if m["sampled"]] == \
        [m["diagnostics"]["steps"] for m in sb["modes"] if m["sampled"]]
    for ma, mb in zip(sa["modes"], sb["modes"], strict=True):
        assert mb["impact_time_best"] - ma["impact_time_best"] == pytest.approx(50.0, rel=1e-12)


# ----------------------------------------------------- prior-dominated posteriors converge


def _sbc_default_prior_posterior(i: int):
    """Dataset ``i`` of the default-prior SBC (``scripts/sbc.py``) and its posterior."""
    from granular_dating.inference.sampling import build_logpost

    sbc = script_module("sbc")
    truth, obs, pri = sbc.default_prior_dataset(i, 0)
    logpost, *_ = build_logpost(obs, {"initial_temperature": pri["initial_temperature"]},
                                model=sbc.MODEL[0],
                                model_options=dict(sbc.MODEL[1]) | {"model_error": "ignore"})
    return sbc, truth, obs, pri, logpost


def test_the_first_epoch_temperature_is_a_unit_jacobian_map_of_the_model():
    """``ln T(t_1)`` in place of ``ln T0``: the column is the log of the forward model's
    temperature at the first epoch (``LogPosterior.predict``), the maps round-trip, the
    density is the plain one (unit Jacobian), and the table's compiled ``ln u`` is the
    model's."""
    from granular_dating.inference.sampling import EnsemblePosterior

    _, truth, obs, _, logpost = _sbc_default_prior_posterior(1)
    space = logpost.space
    rng = np.random.default_rng(0)
    centre = space.from_physical({k: np.array(truth[k]) for k in space.names})
    theta = centre + rng.normal(0.0, [0.3, 0.5, 0.5, 0.05], size=(64, 4)) * [0, 1, 1, 1]
    theta[:, 0] = truth["impact_time"] - rng.uniform(0, 500, 64)  # ages up to 2700 d
    t1 = float(obs.time[0])
    for base_space in (space.with_origin(False, t1), space.with_origin(True, t1),
                       space.with_origin(False, None)):
        base = logpost.with_space(base_space)
        samp = EnsemblePosterior(base, space, True)
        # the density of the time variable alone (its own Jacobian), in ln T0
        lp_ref = base.log_prob(base_space.from_physical(space.to_physical(theta)))
        ok = np.isfinite(lp_ref)
        assert np.sum(ok) > 40
        x = samp.from_plain(theta)
        np.testing.assert_allclose(samp.log_prob(x), lp_ref, rtol=0, atol=1e-8)
        par = space.to_physical(theta[ok])
        _, temp = logpost.predict(par, np.array([t1]))
        j = space.index("initial_temperature")
        np.testing.assert_allclose(x[ok, j], np.log(temp[:, 0]), rtol=0, atol=1e-9)
        np.testing.assert_allclose(samp.to_plain(x[ok]), theta[ok], rtol=1e-12, atol=1e-9)
        # the compiled table path against the forward model itself
        fast = samp._log_u_first(x[ok])
        slow = samp._log_u_model(par["impact_time"], par["tau_c0"], par["delta"], t1)
        np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-9)


def test_a_prior_dominated_fit_converges_within_the_cap():
    """Default-prior SBC dataset 1: 8 epochs over 3 d, 2240 d after the impact, long before
    the slow time (tau_0 = 2.6e5 d), delta = 6e-4: the data fix T(t_1) and little else.  In
    ln T0 the sampler did not mix (R-hat 1.09 after 6000 steps, the 20 000-step cap
    reached); the verdict is the full rule (R-hat < 1.01, ESS >= 1000)."""
    from granular_dating.inference.sampling import run_fit

    sbc, truth, obs, pri, _ = _sbc_default_prior_posterior(1)
    run, *_ = run_fit(obs, {"initial_temperature": pri["initial_temperature"]},
                      model=sbc.MODEL[0], model_options=dict(sbc.MODEL[1]), seed=1,
                      settings={"progress": False, "max_steps": 8000})
    assert run.converged, [d.reasons for d in run.diagnostics]
    d = run.diagnostics[int(np.argmax(run.weights))]
    assert np.all(d.rhat < 1.01) and np.all(np.minimum(d.ess_bulk, d.ess_tau) >= 1000)
    assert d.steps <= 8000 and np.max(d.tau) < 100


def test_the_time_variable_follows_the_regime_of_the_mode():
    """Broad posteriors: deep in the power law (campaign "basalt, 10 d", an old-age mode more
    than 3 tau_0 after the impact) the log age of the power-law origin; near tau_0
    (default-prior SBC dataset 5, 0.9 tau_0, whose bulk lies long before tau_0) the log age
    of the impact time.  Each was measured to hit the step cap in the other variable
    (docs/dating.md).  Whether the multi-start of one noise realisation of the campaign scene
    finds an old-age mode, and whether that mode is broad in the origin (a mode hundreds of
    tau_0 old can fix it to 3 %), is a matter of the noise and of the machine's rounding: the
    first seed from 6 with a broad one (wider than ``LOG_WIDTH``) is taken, and every deep mode met
    on the way must take the origin."""
    from granular_dating.inference.sampling import (
        LOG_WIDTH,
        SamplerSettings,
        build_logpost,
        clock_frame,
        find_modes,
        sampling_space,
    )
    from granular_dating.physics.timescales import tau_0

    st = SamplerSettings(progress=False)

    def oldest(lp0, seed):
        logpost, _ = clock_frame(lp0)
        modes = find_modes(logpost, st, np.random.default_rng(
            np.random.SeedSequence(seed).spawn(5)[0]))
        m = min(modes, key=lambda m: m.theta[0])
        par = logpost.space.to_physical(m.theta)
        ti = float(par["impact_time"])
        tau0 = tau_0(float(par["tau_c0"]), float(par["delta"]))
        # the Laplace width of the power-law origin s = t_i - tau_0, relative to t_1 - s
        sp = logpost.space
        g = np.zeros(sp.ndim)
        g[sp.index("impact_time")], g[sp.index("tau_c0")], g[sp.index("delta")] = 1, -tau0, tau0
        width = np.sqrt(max(float(g @ m.cov @ g), 0.0)) / (float(logpost.data.time[0]) - ti + tau0)
        return logpost, m, -ti / tau0, width

    camp = script_module("campaign")
    for seed in range(6, 16):
        task, _ = camp.make_task(camp.SCENES[5], seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            lp_c, *_ = build_logpost(task["observations"], task["priors"], model="auto",
                                     model_options={"model_error": "ignore"})
        found = oldest(lp_c, seed)
        if found[2] > 3:  # deep in the power law: the origin, whatever its width
            assert sampling_space(found[0], "auto", found[1]).origin, (seed, found[2:])
        if found[2] > 3 and found[3] > LOG_WIDTH:  # and broad in it: its log age
            break
    else:
        pytest.fail("no noise seed in 6-15 gives the campaign scene a broad old-age mode")
    _, _, _, _, lp_s = _sbc_default_prior_posterior(5)
    for (logpost, m, ratio, _), origin in ((found, True), (oldest(lp_s, 5), False)):
        assert (ratio > 3) == origin, ratio
        space = sampling_space(logpost, "auto", m)
        assert space.origin == origin and space.age_from == 0.0
