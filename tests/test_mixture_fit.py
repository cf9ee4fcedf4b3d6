"""The fit of a polydisperse cloud: the mixture table, the posterior, the scene formats.

Truths: direct solves of the mixture model between the table's nodes; injected parameters of
data made by the mixture model itself (``Cloud.predict``, not the table); the moments of the
grains of each class estimated directly.
"""

from __future__ import annotations

import logging
import math
import pickle

import astropy.units as u
import numpy as np
import pytest

import granular_dating as gd
from granular_dating.base.validation import InputError
from granular_dating.cloud.materials import get as get_material
from granular_dating.cloud.scene import Cloud
from granular_dating.cloud.sizes import power_law_fractions
from granular_dating.inference import mixturefit
from granular_dating.inference.priors import LogUniform, Uniform
from granular_dating.kinetics import evolve_mixture
from granular_dating.kinetics.mixture_table import H_LN_DELTA, _grid, build_table
from granular_dating.observations import estimate_moments, sample_velocities
from granular_dating.observations.classes import (
    ClassObservations,
    from_class_samples,
    read_class_csv,
    write_class_csv,
)
from granular_dating.scenefile import NO_SIZES_WARNING, load_scene

from ._dating_cases import fd_log_det

ICE = get_material("water_ice")

#: Stated error of the table between its nodes against evolve_mixture (docs/mixtures.md,
#: The fit's table): its interpolation and the error of the compiled mixture_forward.
TABLE_U_REL = 3e-4
TABLE_A2_ABS = 6e-5


def _table_error(tab, r, fractions_of, d, q, t, **solve):
    """Largest ``|u/u_ref - 1|`` and ``|a2 - a2_ref|`` of the table against direct solves
    (``solve``: ``law``, ``rtol`` of :func:`evolve_mixture`)."""
    klass = np.arange(t.size) % r.size
    u_t, a2_t = tab.evaluate(np.repeat(t[None, :], d.size, 0), klass, d, q)
    eu = ea = 0.0
    cols = np.arange(t.size)
    for w in range(d.size):
        ev = evolve_mixture(t, d[w], r, fractions_of(None if q is None else q[w]), **solve)
        uu, aa = ev.u, ev.a2
        eu = max(eu, float(np.max(np.abs(u_t[w] / uu[klass, cols] - 1))))
        ea = max(ea, float(np.max(np.abs(a2_t[w] - aa[klass, cols]))))
    return eu, ea


TIMES = np.concatenate([[0.0, 0.05], np.geomspace(0.3, 9e4, 24)])


def test_table_is_within_its_stated_error_between_nodes(private_cache):
    """Fixed fractions (the delta and time axes at the production spacing) against direct
    solves at random delta between the nodes, times from 0 to 9e4 tau_c(0)."""
    r = np.array([1.0, 2.5])
    x = np.array([0.7, 0.3])
    tab = build_table(r, np.zeros(1), x[None, :], (0.03, 0.3), h_ln_delta=H_LN_DELTA)
    d = np.exp(np.random.default_rng(7).uniform(math.log(0.03), math.log(0.3), 8))
    eu, ea = _table_error(tab, r, lambda q: x, d, None, TIMES)
    assert eu < TABLE_U_REL and ea < TABLE_A2_ABS, (eu, ea)
    # the check can fail: a table twice as coarse in delta is outside in u
    coarse = build_table(r, np.zeros(1), x[None, :], (0.03, 0.3), h_ln_delta=4 * H_LN_DELTA)
    assert _table_error(coarse, r, lambda q: x, d, None, TIMES)[0] > TABLE_U_REL


@pytest.mark.slow
def test_production_table_is_within_its_stated_error(private_cache):
    """The table of a default fit (R = 1, 2, 4; q on [2, 5]; delta on [1e-4, 0.3]) at random
    (delta, q) between the nodes (about 3 CPU minutes: 572 solves)."""
    r = np.array([1.0, 2.0, 4.0])
    qn = _grid(2.0, 5.0, mixturefit.H_Q)
    fr = np.array([power_law_fractions(r, q) for q in qn])
    tab = build_table(r, qn, fr, (1e-4, 0.3))
    rng = np.random.default_rng(11)
    d = np.exp(rng.uniform(math.log(1e-4), math.log(0.3), 16))
    q = rng.uniform(2.0, 5.0, 16)
    eu, ea = _table_error(tab, r, lambda qq: power_law_fractions(r, qq), d, q, TIMES)
    assert eu < TABLE_U_REL and ea < TABLE_A2_ABS, (eu, ea)


def _ice_with_delta(delta, radius, t0):
    a25 = ICE.A_alpha25(radius)
    factor = float((delta / (t0 * u.m**2 / u.s**2) ** 0.1 / a25).decompose().value)
    return ICE.with_values(dissipative_constant=ICE.dissipative_constant * factor)


def _synthetic(delta=0.12, fractions=(0.8, 0.2), radii=("1 m", "2 m"), t0=1e-4,
               impact=-2.0, n_epochs=10, rel_err=0.01, a2_err=None):
    """Noise-free per-class data of a Cloud (the mixture model solved directly), days."""
    mat = _ice_with_delta(delta, u.Quantity(radii[0]), t0)
    cloud = Cloud(mat, number_density="1e-3 m-3", initial_temperature=f"{t0} m2/s2",
                  size_classes={"grain_radius": list(radii),
                                "number_fraction": list(fractions)})
    tc = float(cloud.tau_c0.to_value("day"))
    times = np.linspace(0.0, 60 * tc, n_epochs)
    a2, temp = cloud.predict((times - impact * tc) * u.day)
    tv = temp.to_value("m2/s2")
    a2v = a2.value if a2_err is not None else np.full_like(tv, np.nan)
    a2e = np.full_like(tv, a2_err if a2_err is not None else np.nan)
    obs = ClassObservations(times, cloud.sizes.radius_m, a2v, a2e, tv, rel_err * tv, "day",
                            "m2/s2", "m", source="synthetic")
    truth = {"impact_time": impact * tc, "tau_c0": tc, "delta": delta,
             "initial_temperature": t0, "number_density": 1e-3}
    return obs, truth, cloud


SMALL = {"nwalkers": 16, "ess_min": 300, "n_starts": 4, "n_prior_draws": 300, "n_tau": 30.0,
         "progress": False}


def test_polydisperse_fit_recovers_injected_parameters(private_cache):
    """Fixed fractions, K = 2: the injected impact time, delta, tau_c0, T0 and number
    density inside the 90 % intervals of a converged fit."""
    obs, truth, _ = _synthetic()
    priors = {"delta": LogUniform(0.05, 0.25, unit="", name="delta")}
    res = gd.fit(obs, priors, model_options={"size": "fixed", "fractions": [0.8, 0.2]},
                 seed=3, sampler=SMALL)
    s = res.summary()
    assert s["convergence"]["converged"], s["warnings"]
    assert s["model_info"]["polydisperse"]["size"] == "fixed"
    for name, value in truth.items():
        p = s["parameters"][name]
        assert p["q05"] <= value <= p["q95"], (name, p, value)
    # and a fit that cannot: the temperatures of class 1 taken for class 0's
    assert s["dating"]["verdict"] == "dated"


def test_the_fit_notes_classes_beyond_the_stated_error(private_cache):
    """Five classes to a size ratio of 10 are inside the domain of the mixture model's stated
    error (kinetics.mixture_error); six classes, or a ratio of 12, are noted."""
    priors = {"delta": LogUniform(0.05, 0.2, unit="", name="delta")}
    for radii, noted in (((1, 10), False), ((1, 12), True),
                         ((1, 1.5, 2, 3, 4.5, 7), True), ((1, 1.5, 2, 3, 4.5), False)):
        x = power_law_fractions(np.array(radii, float), 3.5)
        obs, _, _ = _synthetic(fractions=tuple(x), radii=tuple(f"{r} m" for r in radii),
                               n_epochs=3)
        opts = {"size": "fixed", "fractions": list(x)}
        _, info, *_ = mixturefit.build_logpost(obs, priors, model_options=opts)
        hit = [w for w in info["warnings"] if w.startswith("validity:") and "classes" in w]
        assert bool(hit) == noted, (radii, info["warnings"])


def test_mixture_posterior_pickles_and_refuses_what_it_cannot_do(private_cache):
    obs, truth, _ = _synthetic(n_epochs=6)
    priors = {"delta": LogUniform(0.05, 0.25, unit="", name="delta")}
    opts = {"size": "fixed", "fractions": [0.8, 0.2]}
    logpost, info, pri, _, _ = mixturefit.build_logpost(obs, priors, model_options=opts)
    theta = logpost.space.from_physical(truth | {"delta": 0.12})[None, :]
    lp = logpost(theta)
    again = pickle.loads(pickle.dumps(logpost))
    assert "table" not in again.__dict__
    assert again(theta) == lp and np.isfinite(lp)
    # the data are the model at the truth: the residuals vanish
    a2m, tm = logpost.predict(logpost.space.to_physical(theta))
    np.testing.assert_allclose(tm[0], logpost.data.temperature, rtol=TABLE_U_REL)
    for kwargs, text in [
        ({"model": "sonine2", "model_options": opts}, "identical grains"),
        ({"model_options": {"size": "fixed"}}, "fractions"),
        ({"model_options": {"size": "fixed", "fractions": [0.5, 0.6]}}, "summing to 1"),
        ({"model_options": opts | {"model_error": "both"}}, "model_error"),
        ({"model_options": {"size": "power"}, "priors":
          {"size_index": Uniform(2, 9, unit="", name="size_index")}}, "within"),
    ]:
        kwargs.setdefault("priors", priors)
        with pytest.raises(InputError, match=text) as err:
            mixturefit.build_logpost(obs, **kwargs)
        assert "\n" not in str(err.value)


CSV = """# two classes at three epochs
time,grain_radius,temperature,temperature_err,a2,a2_err
0,1.0,1.0e-4,1e-6,,
0,2.0,1.3e-5,1.3e-7,,
1,1.0,8.0e-5,8e-7,-0.02,0.005
1,2.0,1.1e-5,1.1e-7,,
2,2.0,9.5e-6,1e-7,,
"""


def _scene(tmp_path, cloud_extra, obs_extra='radius_unit = "m"', data=CSV,
           data_name="obs.csv"):
    (tmp_path / data_name).write_text(data) if isinstance(data, str) else None
    key = "file" if data_name.endswith(".csv") else "samples"
    text = f"""name = "poly"
[material]
preset = "water_ice"
[cloud]
number_density = "1e-3 m-3"
{cloud_extra}
[observations]
{key} = "{data_name}"
time_unit = "day"
{obs_extra}
"""
    path = tmp_path / "scene.toml"
    path.write_text(text)
    return path


def test_scene_reads_size_classes_and_the_class_csv(tmp_path):
    path = _scene(tmp_path, 'size_classes = { grain_radius = ["1 m", "2 m"], '
                            'number_fraction = [0.85, 0.15] }')
    sc = load_scene(path)
    obs = sc.observations
    assert isinstance(obs, ClassObservations)
    assert obs.radius.tolist() == [1.0, 2.0] and obs.time.tolist() == [0.0, 1.0, 2.0]
    assert np.isnan(obs.temperature[0, 2]) and obs.temperature[1, 2] == 9.5e-6
    assert obs.a2[0, 1] == -0.02 and np.isnan(obs.a2[1, 1])
    assert sc.sizes.fraction.tolist() == [0.85, 0.15]
    assert "size_index" in sc.priors
    assert sc.record()["cloud"]["sizes"]["number_fraction"] == [0.85, 0.15]
    # round trip of the CSV
    out = write_class_csv(obs, tmp_path / "again.csv")
    back = read_class_csv(out, time_unit="day", radius_unit="m")
    np.testing.assert_array_equal(back.temperature, obs.temperature)
    # one class alone, for a monodisperse fit
    one = obs.of_class(1)
    assert one.time.tolist() == [0.0, 1.0, 2.0] and one.temperature[2] == 9.5e-6
    sd = 'size_distribution = { kind = "power", q = 3.5, r_min = "0.7 m", r_max = "2.8 m", ' \
         'classes = 2 }'
    assert load_scene(_scene(tmp_path, sd)).sizes.K == 2


@pytest.mark.parametrize("cloud_extra, obs_extra, data, text", [
    ("", "", CSV, "radius_unit"),
    ("", 'radius_unit = "m"', "time,temperature,temperature_err\n0,1,0.1\n",
     "no grain_radius column"),
    ("", 'radius_unit = "m"', CSV + "1,1.0,7e-5,7e-7,,\n", "appear twice"),
    ("", 'radius_unit = "m"', CSV + "3,,7e-5,7e-7,,\n", "grain_radius"),
    ('grain_radius = "1 m"\nsize_classes = { grain_radius = ["1 m"], number_fraction = [1] }',
     'radius_unit = "m"', CSV, "not both"),
    ('size_distribution = { kind = "power", q = 3.5, r_min = "2 m", r_max = "1 m", '
     'classes = 2 }', 'radius_unit = "m"', CSV, "r_min < r_max"),
])
def test_scene_errors_are_one_line(tmp_path, cloud_extra, obs_extra, data, text):
    with pytest.raises(InputError, match=text) as err:
        load_scene(_scene(tmp_path, cloud_extra, obs_extra, data))
    assert "\n" not in str(err.value)


def _samples(rng, n_per_class, radii, sigmas, a2s):
    vs, rs = [], []
    for r, s, a in zip(radii, sigmas, a2s, strict=True):
        vs.append(sample_velocities(n_per_class, a2=a, T=s**2, rng=rng))
        rs.append(r * np.exp(rng.uniform(-0.3, 0.3, n_per_class)))  # spread inside a bin
    return np.concatenate(vs), np.concatenate(rs)


def test_raw_samples_with_radii_are_binned_into_the_classes(tmp_path, caplog):
    rng = np.random.default_rng(4)
    radii, sigmas = [1.0, 2.0, 4.0], [1.0, 0.4, 0.15]
    times = [0.0, 1.0]
    v, r = zip(*[_samples(rng, 800, radii, sigmas, [-0.02, 0.0, 0.01]) for _ in times],
               strict=True)
    obs = from_class_samples(times, list(v), list(r), class_radius=radii, time_unit="day",
                             velocity_unit="m/s", radius_unit="m")
    for j in range(2):
        edges = np.sqrt([1 * 2, 2 * 4])
        k_of = np.searchsorted(edges, r[j], side="right")
        for k in range(3):
            est = estimate_moments(v[j][k_of == k], "3d")
            assert obs.temperature[k, j] == pytest.approx(est.temperature, rel=1e-12)
            assert obs.a2[k, j] == pytest.approx(est.a2, abs=1e-12)
        np.testing.assert_allclose(obs.temperature[:, j], np.square(sigmas), rtol=0.1)
    # the npz layout with a radius per grain, through a scene
    t = np.array(times)
    vel = np.concatenate(v)
    ep = np.concatenate([np.full(len(x), i) for i, x in enumerate(v)])
    np.savez(tmp_path / "s.npz", time=t, velocity=vel, epoch=ep, radius=np.concatenate(r))
    sizes = 'size_classes = { grain_radius = ["1 m", "2 m", "4 m"], ' \
            'number_fraction = [0.8, 0.15, 0.05] }'
    sc = load_scene(_scene(tmp_path, sizes, 'velocity_unit = "m/s"\nradius_unit = "m"',
                           data=None, data_name="s.npz"))
    np.testing.assert_allclose(sc.observations.temperature, obs.temperature, rtol=1e-12)
    # without radii: identical-grain observations, and the warning
    np.savez(tmp_path / "s.npz", time=t, velocity=vel, epoch=ep)
    with caplog.at_level(logging.WARNING):
        sc = load_scene(_scene(tmp_path, sizes, 'velocity_unit = "m/s"', data=None,
                               data_name="s.npz"))
    assert NO_SIZES_WARNING in sc.warnings
    assert not isinstance(sc.observations, ClassObservations)


@pytest.mark.slow
def test_a_cloud_made_by_the_mixture_dsmc_is_dated():
    """Three classes (R = 1, 2, 4, numbers ~ R^-2.5: q = 3.5), delta_00 = 0.15, simulated by
    the mixture DSMC (2e6 grains; T_k/m_k to 1 %, a2_k to 0.005, plus the simulation's own
    error): a converged fit whose 95 % intervals hold the impact time, delta, tau_c0, T0 and
    q (scripts/sbc_mixture.py, the priors of its SBC; about 2 CPU minutes)."""
    from ._dating_cases import script_module

    sbc = script_module("sbc_mixture")
    truth = {"impact_time": -0.4, "delta": 0.15, "tau_c0": 0.05,
             "initial_temperature": 1e-4, "size_index": 3.5}
    obs = sbc.dsmc_observations(truth, seed=6)
    res = gd.fit(obs, sbc.priors(), seed=7, sampler={"progress": False})
    s = res.summary()
    assert s["convergence"]["converged"], s["warnings"]
    assert s["dating"]["verdict"] == "dated"
    for name, value in truth.items():
        lo, hi = np.quantile(res.draws(name), [0.025, 0.975])
        assert lo <= value <= hi, (name, lo, hi, value)


@pytest.mark.parametrize("delta, radii", [(0.12, ("1 m", "2 m")), (0.25, ("0.1 m", "1 m"))])
def test_the_model_error_of_each_class_is_the_dense_gaussian(private_cache, delta, radii):
    """``model_error = "include"``: the log likelihood equals the Gaussian with covariance
    ``D + sum_k s_k s_k^T`` (one systematic per class and quantity), by dense algebra; the
    a2 systematic is never below the stated bound at the walker's delta (above A2_ABS in
    the corner of a size ratio of 10 at delta = 0.25)."""
    from granular_dating.kinetics import mixture_error

    obs, truth, _ = _synthetic(delta=delta, radii=radii, n_epochs=5, a2_err=0.004)
    priors = {"delta": LogUniform(0.05, 0.3, unit="", name="delta")}
    opts = {"size": "fixed", "fractions": [0.8, 0.2]}
    inc, *_ = mixturefit.build_logpost(obs, priors, model_options=opts)
    ign, *_ = mixturefit.build_logpost(obs, priors, model_options=opts | {
        "model_error": "ignore"})
    assert inc.class_error == (mixturefit.U_REL, mixturefit.A2_ABS) and ign.class_error is None
    rng = np.random.default_rng(2)
    base = inc.space.from_physical(truth)
    theta = base + rng.normal(0, 0.01, (4, base.size))
    par = inc.space.to_physical(theta)
    a2m, tm = inc.predict(par)
    d = inc.data
    got = inc.log_likelihood_physical(par)
    for w in range(theta.shape[0]):
        total = 0.0
        for model, data, err, is_t in ((tm[w], d.temperature, d.temperature_err, True),
                                       (a2m[w], d.a2, d.a2_err, False)):
            ok = np.isfinite(data)
            r = (model - data)[ok]
            cov = np.diag(err[ok] ** 2)
            ratio = float(u.Quantity(radii[1]) / u.Quantity(radii[0]))
            s_a2 = max(mixturefit.A2_ABS, mixture_error.bound(par["delta"][w], ratio).a2)
            if delta > 0.2:
                assert s_a2 > 1.5 * mixturefit.A2_ABS
            for k in range(2):
                s = np.where(inc.klass[ok] == k, 1.0, 0.0)
                s *= mixturefit.U_REL * np.abs(model[ok]) if is_t else s_a2
                cov += np.outer(s, s)
            total += -0.5 * (r @ np.linalg.solve(cov, r) + np.linalg.slogdet(cov)[1]
                             + r.size * math.log(2 * math.pi))
        assert got[w] == pytest.approx(total, rel=1e-10, abs=1e-8)
    assert np.all(ign.log_likelihood_physical(par) != got)


def test_a_polydisperse_ensemble_jumps_along_ln_t0(private_cache):
    """The ensembles of a polydisperse fit that samples T0 carry the ridge jump along the
    ``initial_temperature`` column, with or without ``a2`` data, in place of as much
    differential evolution; an ensemble of another posterior in the plain variables keeps
    the default mix."""
    from types import SimpleNamespace

    from granular_dating.inference.moves import RidgeJumpMove
    from granular_dating.inference.sampling import (
        RIDGE_JUMP_WEIGHT,
        default_moves,
        ensemble_moves,
    )

    opts = {"size": "fixed", "fractions": [0.8, 0.2]}
    priors = {"delta": LogUniform(0.05, 0.25, unit="", name="delta")}
    for a2_err, jumps in ((None, True), (2e-3, True)):
        obs, _, _ = _synthetic(n_epochs=6, a2_err=a2_err)
        logpost, *_ = mixturefit.build_logpost(obs, priors, model_options=opts)
        moves = ensemble_moves(SimpleNamespace(base=logpost, space=logpost.space, ridge=None))
        jump = [m for m, _ in moves if isinstance(m, RidgeJumpMove)]
        assert bool(jump) == jumps
        assert jump[0].column == logpost.space.names.index("initial_temperature")
        assert sum(w for _, w in moves) == pytest.approx(sum(w for _, w in default_moves()))
        assert dict((type(m), w) for m, w in moves)[RidgeJumpMove] == RIDGE_JUMP_WEIGHT
    plain = SimpleNamespace(base=object(), space=logpost.space, ridge=None)
    assert not any(isinstance(m, RidgeJumpMove) for m, _ in ensemble_moves(plain))


@pytest.fixture(scope="module")
def power_logpost(private_cache):
    """A two-class posterior with the size index sampled (the power-law family's table)."""
    from granular_dating.inference.sampling import clock_frame

    obs, truth, _ = _synthetic(n_epochs=6, a2_err=2e-3)
    logpost, *_ = mixturefit.build_logpost(
        obs, {"delta": LogUniform(0.05, 0.25, unit="", name="delta")})
    logpost, t1 = clock_frame(logpost)
    assert "size_index" in logpost.space.names
    truth = {**truth, "impact_time": truth["impact_time"] - t1, "size_index": 3.0}
    return logpost, logpost.space.from_physical({k: np.array([v]) for k, v in truth.items()
                                                 if k in logpost.space.names})[0]


def test_the_class_cooling_curve_and_its_inverse(power_logpost):
    """class_log_u is the table's own interpolant (evaluate), its slope the derivative, and
    invert_class_log_u its inverse to 1e-9; beyond the table it says outside."""
    tab = power_logpost[0].table
    rng = np.random.default_rng(4)
    n = 60
    d = np.exp(rng.uniform(np.log(0.06), np.log(0.24), n))
    q = rng.uniform(*tab.p_range, n)
    tau = 10 ** rng.uniform(-2, 4, n)
    lu, slope = tab.class_log_u(tau, d, q)
    want = np.log(np.diagonal(tab.evaluate(tau[:, None] * np.ones(n), np.zeros(n, int), d,
                                           q)[0]))
    np.testing.assert_allclose(lu, want, rtol=0, atol=1e-12)
    h = 1e-6 * tau
    up, _ = tab.class_log_u(tau + h, d, q)
    dn, _ = tab.class_log_u(tau - h, d, q)
    np.testing.assert_allclose(slope, (up - dn) / (2 * h), rtol=1e-4)
    assert np.all(slope < 0)
    back, s2, out = tab.invert_class_log_u(lu, d, q)
    assert not out.any()
    np.testing.assert_allclose(back, tau, rtol=1e-9)
    np.testing.assert_allclose(s2, slope, rtol=1e-9)
    _, _, flag = tab.invert_class_log_u(np.array([0.5, -1e4]), d[:2], q[:2])
    assert flag.all()


def test_the_polydisperse_ridge_map_is_exact(power_logpost):
    """The ridge variables of a polydisperse fit (class 0's cooling): the map round trips,
    its log Jacobian equals a finite-difference determinant, and the ensemble's density is
    the plain one times it."""
    from granular_dating.inference.ridge import MixtureRidgeMap
    from granular_dating.inference.sampling import EnsemblePosterior, ridge_applies, ridge_map

    lp, centre = power_logpost
    assert ridge_applies(lp)
    rm = ridge_map(lp)
    assert isinstance(rm, MixtureRidgeMap)
    # points about the truth (of finite density; far out, ln p ~ -4e4 is too steep for a
    # comparison at 1e-9)
    th = centre + 0.05 * np.random.default_rng(5).standard_normal((200, centre.size))
    draws = th[np.isfinite(lp.log_prob(th))][:40]
    assert draws.shape[0] >= 20
    new = rm.from_plain(draws)
    assert np.all(np.isfinite(new))
    back, logj = rm.to_plain(new)
    np.testing.assert_allclose(back, draws, rtol=1e-8, atol=1e-8)
    for x, lj in zip(new[:8], logj[:8], strict=True):
        assert fd_log_det(rm.to_plain, x) == pytest.approx(lj, abs=1e-4)
    ens = EnsemblePosterior(lp, lp.space, ridge=rm)
    np.testing.assert_allclose(ens.log_prob(new) - ens.log_jacobian(new), lp.log_prob(draws),
                               rtol=1e-9)


def test_the_compiled_table_kernel_is_the_numpy_interpolation(power_logpost):
    """MixtureTable.evaluate (compiled) equals the numpy tensor-product interpolation to
    rounding, at random rows, the impact and the table's last time included."""
    tab = power_logpost[0].table
    rng = np.random.default_rng(9)
    W, R = 12, 30
    d = np.exp(rng.uniform(np.log(0.06), np.log(0.24), W))
    q = rng.uniform(*tab.p_range, W)
    tau = 10 ** rng.uniform(-3, 5, (W, R))
    tau[0, 0], tau[1, 1] = 0.0, 1e5
    klass = np.arange(R) % tab.K
    got, want = tab.evaluate(tau, klass, d, q), tab.evaluate_numpy(tau, klass, d, q)
    np.testing.assert_allclose(got[0], want[0], rtol=1e-13)
    np.testing.assert_allclose(got[1], want[1], rtol=0, atol=1e-15)


def test_a_polydisperse_mode_takes_the_ridge_variables(power_logpost):
    """variables = "auto": a polydisperse mode's ensemble is in the ridge variables of class
    0, with the ridge and cooling jumps; "auto_plain" keeps the plain ones."""
    from granular_dating.inference.modes import find_modes
    from granular_dating.inference.moves import CoolingJumpMove, RidgeJumpMove
    from granular_dating.inference.ridge import MixtureRidgeMap
    from granular_dating.inference.sampling import ensemble_moves, ensemble_posterior
    from granular_dating.inference.settings import SamplerSettings

    lp, _ = power_logpost
    st = SamplerSettings(progress=False, n_prior_draws=200, n_starts=4)
    mode = max(find_modes(lp, st, np.random.default_rng(2)), key=lambda m: m.log_laplace)
    ens = ensemble_posterior(lp, st, mode)
    assert isinstance(ens.ridge, MixtureRidgeMap)
    kinds = {type(m) for m, _ in ensemble_moves(ens)}
    assert {RidgeJumpMove, CoolingJumpMove} <= kinds
    plain = ensemble_posterior(lp, SamplerSettings(progress=False, variables="auto_plain"),
                               mode)
    assert plain.ridge is None
