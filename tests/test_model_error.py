"""The model's error in the likelihood (``model_error = "include"``): its math against a dense
Gaussian, the compiled path against numpy, and the coverage it restores."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from scipy import stats

from granular_dating.base.validation import InputError
from granular_dating.inference import fitcheck
from granular_dating.inference.likelihood import DataArrays, LogPosterior, make_space
from granular_dating.inference.modelerror import (
    ModelError,
    check_choice,
    from_model_info,
    with_model_error,
)
from granular_dating.inference.priors import LogUniform, PriorSet, Uniform
from granular_dating.inference.sampling import build_logpost
from granular_dating.kinetics import evolve
from granular_dating.kinetics.auto import model_error_prefix, resolve
from granular_dating.kinetics.validity import validity
from granular_dating.observations import Observations

TRUE = {"impact_time": -3.0, "delta": 0.05, "tau_c0": 0.02, "initial_temperature": 5.0}
#: An envelope with every part non-zero and varying over delta (not a model's: the math).
ENVELOPE = ModelError("boltzmann", np.array([0.03, 0.05, 0.08]), np.array([0.01, 0.1, 0.3]),
                      np.array([4e-4, 6e-4, 1e-3]), np.array([1e-3, 2e-3, 3e-3]), "test")


def _obs(*, cov: bool, n: int = 10) -> Observations:
    t = np.linspace(0.0, 30.0, n)
    ev = evolve((t - TRUE["impact_time"]) / TRUE["tau_c0"], TRUE["delta"], "boltzmann")
    rng = np.random.default_rng(3)
    a2e = np.full(n, 0.001)
    temp = ev.u * TRUE["initial_temperature"]
    te = 0.01 * temp
    a2 = ev.a2 + a2e * rng.standard_normal(n)
    temp = temp + te * rng.standard_normal(n)
    a2[2] = a2e[2] = np.nan  # an epoch with T only
    temp[4] = te[4] = np.nan  # one with a2 only
    c = None
    if cov:
        c = np.zeros((n, 2, 2))
        c[:, 0, 0], c[:, 1, 1] = a2e**2, te**2
        c[:, 0, 1] = c[:, 1, 0] = 0.3 * a2e * te
    return Observations(time=t, a2=a2, a2_err=a2e, temperature=temp, temperature_err=te,
                        time_unit="d", temperature_unit="m2 / s2", cov=c)


def _priors() -> PriorSet:
    return PriorSet({
        "impact_time": Uniform(-50.0, 0.0, unit="d", name="impact_time"),
        "delta": LogUniform(1e-3, 0.3, unit="", name="delta"),
        "tau_c0": LogUniform(1e-3, 10.0, unit="d", name="tau_c0"),
        "initial_temperature": LogUniform(0.1, 100.0, unit="m2 / s2",
                                          name="initial_temperature"),
    })


def _post(obs: Observations, me: ModelError | None = ENVELOPE) -> LogPosterior:
    data = DataArrays.from_observations(obs)
    if me is not None:
        data = DataArrays(**{**data.__dict__, "model_error": me})
    return LogPosterior(make_space(_priors()), data, "table", {"base": "boltzmann"})


def _walkers(lp: LogPosterior, n: int = 40, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    near = lp.space.from_physical({k: np.full(n, v) for k, v in TRUE.items()})
    return near + 0.03 * rng.standard_normal(near.shape)


def _dense_loglike(lp: LogPosterior, theta: np.ndarray) -> np.ndarray:
    """``ln N(data; model, D + S S^T)`` with the covariance written out in full."""
    d, me = lp.data, lp.data.model_error
    par = lp.space.to_physical(theta)
    a2m, tm = lp.predict(par)
    out = []
    for w in range(theta.shape[0]):
        delta = par["delta"][w]
        a_abs, u_rel, a_rel = (float(np.interp(delta, me.delta_grid, x))
                               for x in (me.a2_abs, me.u_rel, me.a2_rel))
        res, cols, blocks = [], [], []
        for k in range(d.time.size):
            has_a, has_t = bool(d.has_a2[k]), bool(d.has_temperature[k])
            if has_a and has_t and d.cov is not None:
                res += [a2m[w, k] - d.a2[k], tm[w, k] - d.temperature[k]]
                blocks.append(d.cov[k])
                cols += [(a_rel * abs(a2m[w, k]) + a_abs, 0.0), (0.0, u_rel * abs(tm[w, k]))]
                continue
            if has_a:
                res.append(a2m[w, k] - d.a2[k])
                blocks.append(np.array([[d.a2_err[k] ** 2]]))
                cols.append((a_rel * abs(a2m[w, k]) + a_abs, 0.0))
            if has_t:
                res.append(tm[w, k] - d.temperature[k])
                blocks.append(np.array([[d.temperature_err[k] ** 2]]))
                cols.append((0.0, u_rel * abs(tm[w, k])))
        n = len(res)
        cov = np.zeros((n, n))
        i = 0
        for b in blocks:
            m = b.shape[0]
            cov[i:i + m, i:i + m] = b
            i += m
        s = np.array(cols)
        out.append(stats.multivariate_normal(np.zeros(n), cov + s @ s.T).logpdf(res))
    return np.array(out)


@pytest.mark.parametrize("cov", [False, True])
def test_correlated_model_error_is_the_dense_gaussian(cov):
    """The Woodbury-marginalised likelihood equals the Gaussian of covariance D + S S^T."""
    lp = _post(_obs(cov=cov))
    theta = _walkers(lp)
    par = lp.space.to_physical(theta)
    ll = lp.log_likelihood_physical(par)
    assert np.allclose(ll, _dense_loglike(lp, theta), rtol=0, atol=1e-8)
    # and it is not the plain likelihood: the term matters at these errors
    assert np.max(np.abs(ll - _post(_obs(cov=cov), None).log_likelihood_physical(par))) > 1.0


def test_one_epoch_correlated_is_quadrature():
    """With one a2 value, the correlated offset is the error added in quadrature."""
    obs = _obs(cov=False, n=10)
    keep = np.zeros(10, bool)
    keep[6] = True
    one = Observations(time=obs.time[keep], a2=obs.a2[keep], a2_err=obs.a2_err[keep],
                       temperature=np.full(1, np.nan), temperature_err=np.full(1, np.nan),
                       time_unit="d", temperature_unit="m2 / s2")
    lp = _post(one)
    theta = _walkers(lp)[:, :3]
    lp = LogPosterior(make_space(PriorSet({k: v for k, v in _priors().items()
                                           if k != "initial_temperature"})),
                      lp.data, "table", {"base": "boltzmann"})
    par = lp.space.to_physical(theta)
    a2m, _ = lp.predict(par)
    a_abs, _, a_rel = ENVELOPE.at(par["delta"])
    s = a_rel * np.abs(a2m[:, 0]) + a_abs
    direct = stats.norm.logpdf(one.a2[0], a2m[:, 0], np.hypot(one.a2_err[0], s))
    assert np.allclose(lp.log_likelihood_physical(par), direct, atol=1e-10)


@pytest.mark.parametrize("cov", [False, True])
def test_compiled_and_numpy_paths_agree_with_model_error(cov):
    lp = _post(_obs(cov=cov))
    assert lp._fused is not None
    rng = np.random.default_rng(5)
    theta = np.concatenate([_walkers(lp, 200), lp.space.sample_prior(rng, 200)])
    fast, ref = lp.log_prob(theta), lp.log_prob_numpy(theta)
    assert np.array_equal(np.isfinite(fast), np.isfinite(ref))
    ok = np.isfinite(ref)
    assert ok.sum() > 200
    # far from the data r^T D^-1 r and v^T M^-1 v are large and cancel: round-off up to
    # ~2e-9 relative where ln p ~ -5e5
    np.testing.assert_allclose(fast[ok], ref[ok], rtol=1e-8, atol=1e-9)
    near = slice(0, 200)
    np.testing.assert_allclose(fast[near], ref[near], rtol=1e-11, atol=1e-9)
    # the term changes the compiled result too (not silently dropped)
    plain = _post(_obs(cov=cov), None)
    assert np.max(np.abs(plain.log_prob(theta[ok]) - fast[ok])) > 1.0


def test_log_probability_pickles_with_model_error():
    lp = _post(_obs(cov=True))
    theta = _walkers(lp, 8)
    again = pickle.loads(pickle.dumps(lp))
    assert again.data.model_error.record() == lp.data.model_error.record()
    assert np.allclose(again(theta), lp(theta), rtol=0, atol=1e-12)


def test_envelope_from_the_models_measurement():
    """boltzmann: its stated bound plus the table's numerical error; a measured model without
    a bound: its deviations per delta; an unmeasured one is refused."""
    _, _, info = resolve("boltzmann", {}, delta_range=(0.01, 0.3), t_max=1e5,
                         tolerance_a2=2e-4)
    me = from_model_info(info)
    b = validity("boltzmann").stated_bound
    assert np.array_equal(me.delta_grid, b.delta) and np.allclose(me.a2_rel, b.a2_rel)
    assert np.allclose(me.a2_abs, np.array(b.a2_abs) + info["numerical_error_a2"])
    assert np.allclose(me.u_rel, np.array(b.u_rel) + info["numerical_error_u"])
    c3 = from_model_info({"model": "closure3"})
    assert np.all(c3.a2_rel == 0.0)
    assert c3.at(np.array([0.1]))[0][0] == pytest.approx(validity("closure3").by_delta[0.1][0])
    with pytest.raises(InputError, match="no measured error"):
        from_model_info({"model": "nonesuch"})
    with pytest.raises(InputError, match="model_error must be one of"):
        check_choice("yes")
    data = DataArrays.from_observations(_obs(cov=False))
    assert with_model_error(data, info, "ignore") == (data, {"mode": "ignore"})


def test_build_logpost_records_the_choice():
    obs = _obs(cov=False)
    lp, info, *_ = build_logpost(obs, _priors(), model="boltzmann",
                                 model_options={"model_error": "include"})
    assert lp.data.model_error is not None
    assert info["model_error"]["mode"] == "include" and info["model_error"]["model"] == "boltzmann"
    lp0, info0, *_ = build_logpost(obs, _priors(), model="boltzmann",
                                   model_options={"model_error": "ignore"})
    assert lp0.data.model_error is None and info0["model_error"] == {"mode": "ignore"}
    # a2 errors of 1e-3: ignored, warned of exactly when the stated bound over the prior's
    # delta range exceeds a third of them; included, never
    warned = any(w.startswith("model boltzmann:") for w in info0["warnings"])
    assert warned == (info0["physics_error_a2"] > 1e-3 / 3)
    assert not any(w.startswith("model boltzmann:") for w in info["warnings"])
    # the default: included, and said to be the default
    lpd, infod, *_ = build_logpost(obs, _priors(), model="boltzmann")
    assert infod["model_error"] == info["model_error"] | {"default": True}
    assert lpd.data.model_error.record() == lp.data.model_error.record()
    assert not any(w.startswith("model boltzmann:") for w in infod["warnings"])
    with pytest.raises(InputError, match="model_error"):
        build_logpost(obs, _priors(), model="boltzmann", model_options={"model_error": 1})


def test_the_default_says_why_it_leaves_the_error_out():
    """The default includes the error where the model states a bound (boltzmann); for a law
    of its own, an unmeasured model or one without a stated bound it is left out with the
    reason, and the model-bias warning stays."""
    data = DataArrays.from_observations(_obs(cov=False))
    _, _, info = resolve("boltzmann", {}, delta_range=(0.01, 0.3), t_max=1e5,
                         tolerance_a2=2e-4)
    warned = dict(info, warnings=[model_error_prefix("haff") + "[0.1, 0.2] ..."])
    for inf, law, why in ((dict(warned, model="haff"), False, "not measured"),
                          (dict(warned, model="closure3"), False, "states no bound"),
                          (dict(warned), True, "law of its own")):
        out, rec = with_model_error(data, inf, None, law_of_its_own=law)
        assert out is data and rec["mode"] == "ignore" and rec["default"] is True
        assert why in rec["reason"]
        assert inf["warnings"] == warned["warnings"]
    out, rec = with_model_error(data, dict(info), None)
    assert out.model_error is not None and rec["mode"] == "include" and rec["default"]


def test_model_bias_warning_says_what_to_do_and_is_quiet_when_included():
    """At delta = 0.1 the stated bound (~2e-4 in a2) is below a third of a2 errors of 1e-3:
    no warning; against errors of 4e-4 it is not, and the warning says what to do."""
    info = {"model": "boltzmann", "delta_range": [0.01, 0.3], "smallest_a2_error": 1e-3,
            "smallest_temperature_error": None, "model_error": {"mode": "ignore"}}
    delta = np.full(100, 0.1)
    record, msgs = fitcheck.posterior_model_error(info, delta)
    assert msgs == [] and record["physics_error_a2"] <= 1e-3 / 3
    info["smallest_a2_error"] = 4e-4
    _, msgs = fitcheck.posterior_model_error(info, delta)
    assert len(msgs) == 1 and 'model_error = "include"' in msgs[0]
    included = dict(info, model_error={"mode": "include"})
    record, msgs = fitcheck.posterior_model_error(included, delta)
    assert msgs == [] and record["physics_error_a2"] is not None


# --------------------------------------------------------------------------------------
# Coverage with a systematic of the size of the stated error
# --------------------------------------------------------------------------------------

def _coverage(n_sets: int = 120, n_epochs: int = 30) -> dict[str, float]:
    """Coverage of the 90 % interval of delta (the other parameters known), over data made by
    the model plus ``b s(t)`` (``b ~ N(0, 1)``, ``s`` the envelope) plus noise, with the
    likelihood ignoring the error, including it, and adding it in quadrature per epoch."""
    rng = np.random.default_rng(11)
    t = np.geomspace(1.0, 200.0, n_epochs)
    tau = (t - TRUE["impact_time"]) / TRUE["tau_c0"]
    ev = evolve(tau, TRUE["delta"], "boltzmann")
    me = ENVELOPE
    a_abs, _, a_rel = me.at(TRUE["delta"])
    s_true = a_rel * np.abs(ev.a2) + a_abs
    noise = 2e-4
    grid = np.geomspace(0.015, 0.15, 600)
    hits = {"ignore": 0, "include": 0, "quadrature": 0}
    for _ in range(n_sets):
        a2 = ev.a2 + rng.standard_normal() * s_true + noise * rng.standard_normal(n_epochs)
        nan = np.full(n_epochs, np.nan)
        obs = Observations(time=t, a2=a2, a2_err=np.full(n_epochs, noise), temperature=nan,
                           temperature_err=nan, time_unit="d", temperature_unit="m2 / s2")
        par = {"impact_time": np.full(grid.size, TRUE["impact_time"]), "delta": grid,
               "tau_c0": np.full(grid.size, TRUE["tau_c0"])}
        for mode in hits:
            lp = _post(obs, me if mode == "include" else None)
            if mode == "quadrature":
                a2m, _ = lp.predict(par)
                a_abs, _, a_rel = me.at(grid)
                s = a_rel[:, None] * np.abs(a2m) + a_abs[:, None]
                ll = np.sum(stats.norm.logpdf(a2, a2m, np.hypot(noise, s)), axis=1)
            else:
                ll = lp.log_likelihood_physical(par)
            w = np.exp(ll - ll.max()) * grid  # flat in ln delta on a geometric grid
            cdf = np.cumsum(w) / w.sum()
            q = float(np.interp(TRUE["delta"], grid, cdf))
            hits[mode] += 0.05 <= q <= 0.95
    return {k: v / n_sets for k, v in hits.items()}


def test_including_the_model_error_restores_coverage():
    """A systematic of the size of the stated error: the 90 % intervals of delta cover the
    truth far too rarely without the model's error, and about 90 % of the time with it
    (binomial sd 2.7 % for 120 sets; 85 % with 400: the offset is nearly degenerate with
    delta, whose interval then rests on the offset's prior, so fixed-truth coverage is close
    to, not exactly, nominal); per-epoch quadrature, which lets 30 epochs average the
    systematic down, stays overconfident."""
    cov = _coverage()
    assert cov["ignore"] < 0.5
    assert 0.78 <= cov["include"] <= 0.97
    assert cov["quadrature"] < cov["include"] - 0.1


@pytest.mark.parametrize("cov", [False, True])
def test_goodness_of_fit_uses_the_full_covariance(cov):
    """chi2 of the whitened residuals = r^T (D + S S^T)^-1 r, the likelihood's quadratic form
    (the dense Gaussian's log density plus its normalisation)."""
    lp = _post(_obs(cov=cov))
    theta = _walkers(lp, 6)
    chi2 = np.sum(fitcheck.whitened_residuals(lp, theta) ** 2, axis=1)
    plain = np.sum(fitcheck.whitened_residuals(_post(_obs(cov=cov), None), theta) ** 2, axis=1)
    assert np.all(chi2 < plain)
    par = lp.space.to_physical(theta)
    a2m, tm = lp.predict(par)
    d = lp.data
    me = d.model_error
    sa, st = me.envelopes(par["delta"], a2m, tm)
    for w in range(theta.shape[0]):
        rows, s_rows, blocks = [], [], []
        for k in range(d.time.size):
            if d.has_a2[k] and d.has_temperature[k] and d.cov is not None:
                rows += [a2m[w, k] - d.a2[k], tm[w, k] - d.temperature[k]]
                s_rows += [(sa[w, k], 0.0), (0.0, st[w, k])]
                blocks.append(d.cov[k])
                continue
            if d.has_a2[k]:
                rows.append(a2m[w, k] - d.a2[k])
                s_rows.append((sa[w, k], 0.0))
                blocks.append(np.array([[d.a2_err[k] ** 2]]))
            if d.has_temperature[k]:
                rows.append(tm[w, k] - d.temperature[k])
                s_rows.append((0.0, st[w, k]))
                blocks.append(np.array([[d.temperature_err[k] ** 2]]))
        n = len(rows)
        c = np.zeros((n, n))
        i = 0
        for b in blocks:
            c[i:i + b.shape[0], i:i + b.shape[0]] = b
            i += b.shape[0]
        s = np.array(s_rows)
        r = np.array(rows)
        assert chi2[w] == pytest.approx(float(r @ np.linalg.solve(c + s @ s.T, r)), rel=1e-9)


def test_scene_file_model_error(tmp_path):
    """``[model] model_error`` reaches the likelihood; a bad value is one clear error."""
    from granular_dating.scenefile import load_scene

    from .test_scenefile import SCENE, _scene

    sc = load_scene(_scene(tmp_path, SCENE.replace('name = "auto" ',
                                                   'model_error = "include"\nname = "auto" ')))
    assert sc.model_options == {"model_error": "include"}
    lp, info, *_ = build_logpost(sc.observations, sc.priors, model=sc.model,
                                 model_options=sc.model_options)
    assert info["model_error"]["mode"] == "include" and lp.data.model_error is not None
    with pytest.raises(InputError, match=r"\[model\] model_error must be one of 'ignore', "
                                         r"'include', got 'yes'"):
        load_scene(_scene(tmp_path, SCENE.replace('name = "auto" ',
                                                  'model_error = "yes"\nname = "auto" '),
                          sub="bad"))


@pytest.mark.slow
def test_fit_records_model_error_in_the_summary():
    from granular_dating.fitting import fit

    obs = _obs(cov=False)
    sampler = {"nwalkers": 16, "max_steps": 200, "check_every": 100, "n_prior_draws": 100,
               "n_starts": 2, "progress": False}
    res = fit(obs, _priors(), model="boltzmann", seed=2, sampler=sampler,
              model_error="include")
    info = res.summary()["model_info"]
    assert info["model_error"]["mode"] == "include"
    assert not any(w.startswith("model boltzmann:") for w in res.summary()["warnings"])
