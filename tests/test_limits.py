"""Documented limits (docs/limits.md) are enforced with clear errors, and memory stays bounded.

Enforced: ``delta`` in [DELTA_MIN, DELTA_MAX] and ``t <= T_MAX`` (kinetics), the size of
cloud and scene TOML files (scene.MAX_TOML_BYTES, scenefile.MAX_TOML_BYTES) and of CSV files
(observations.MAX_CSV_BYTES), the epochs (observations.MAX_EPOCHS) and grains per epoch
(observations.MAX_SAMPLES_PER_EPOCH), the series' x range (restitution.SERIES_X_MAX), the
sampler's sizes (sampling.MAX_WALKERS, MAX_STEPS, MAX_CHAIN, MAX_DRAWS) and the number of
stored posterior draws (``max_draws``).
"""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest

from granular_dating import evolve
from granular_dating.base.validation import InputError
from granular_dating.kinetics import DELTA_MAX, DELTA_MIN, MODELS, T_MAX

from .test_faults_support import SEED, TINY, make_scene

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


# --------------------------------------------------------------------------- kinetics
@pytest.mark.parametrize("model", ["linear", "table"])
def test_delta_limits(model):
    lo, hi = MODELS[model].delta_range
    assert (lo, hi) == (DELTA_MIN, DELTA_MAX)
    for d in (DELTA_MIN, 1e-3, DELTA_MAX if model == "linear" else 0.3):
        ev = evolve([0.0, 1.0, 1e6], d, model)
        assert np.all(np.isfinite(ev.a2)) and np.all(np.isfinite(ev.u))
    for bad in (0.0, DELTA_MIN / 2, math.nextafter(DELTA_MAX, 1.0), 1.0, -0.1):
        with pytest.raises(InputError, match=r"delta must be in \[1e-12, 0\.[35]\]"):
            evolve([1.0], bad, model)


def test_longest_time():
    ev = evolve([0.0, T_MAX], 0.1, "linear")
    assert np.all(np.isfinite(ev.u)) and ev.u[1] > 0
    with pytest.raises(InputError, match=r"t must be in \[0, 1e\+15\]"):
        evolve([0.0, math.nextafter(T_MAX, math.inf)], 0.1, "linear")
    with pytest.raises(InputError, match=r"t must be"):
        evolve([-1e-300], 0.1, "linear")


def test_times_beyond_the_model_have_zero_posterior_density():
    # the likelihood refuses (as -inf, not as an error) walkers whose times exceed T_MAX
    from granular_dating.inference.likelihood import DataArrays, LogPosterior, make_space
    from granular_dating.inference.priors import LogUniform, PriorSet, Uniform
    from granular_dating.observations import Observations

    obs = Observations(time=np.array([0.0, 1e16]), a2=np.array([-0.01, -0.02]),
                       a2_err=np.array([0.01, 0.01]), temperature=np.full(2, np.nan),
                       temperature_err=np.full(2, np.nan), time_unit="s",
                       temperature_unit="m2 / s2")
    pri = PriorSet({"impact_time": Uniform(-10.0, 0.0, unit="s", name="impact_time"),
                    "delta": LogUniform(1e-3, 0.3, unit="", name="delta"),
                    "tau_c0": LogUniform(0.1, 10.0, unit="s", name="tau_c0")})
    lp = LogPosterior(make_space(pri), DataArrays.from_observations(obs), "linear")
    theta = lp.space.from_physical({"impact_time": -1.0, "delta": 0.1, "tau_c0": 1.0})
    assert lp(theta) == -np.inf


# --------------------------------------------------------------------------- restitution
def test_series_x_limit():
    from granular_dating.physics import restitution as r

    assert math.isfinite(r.series(r.SERIES_X_MAX, 2))
    with pytest.raises(InputError, match=r"x must be in \[0, 1e\+150\]"):
        r.series(10 * r.SERIES_X_MAX, 2)


# --------------------------------------------------------------------------- file sizes
def test_scene_toml_size_limit(tmp_path):
    from granular_dating import scenefile as SF
    from granular_dating.base.textfile import MAX_TOML_BYTES, read_scene_table

    p = tmp_path / "big.toml"
    p.write_bytes(b"# " + b"x" * MAX_TOML_BYTES + b"\n")
    with pytest.raises(InputError, match="larger than"):
        read_scene_table(p)
    with pytest.raises(InputError, match="larger than"):
        SF.load_scene(p)


def test_csv_size_limit(tmp_path, monkeypatch):
    from granular_dating import observations as O

    monkeypatch.setattr(O.data, "MAX_CSV_BYTES", 1000)
    p = tmp_path / "big.csv"
    p.write_text("time,a2,a2_err\n" + "".join(f"{i},0.0,0.01\n" for i in range(200)))
    with pytest.raises(InputError, match="larger than"):
        O.read_csv(p, time_unit="yr")


# --------------------------------------------------------------------------- data sizes
def _obs(n: int):
    from granular_dating.observations import Observations

    return Observations(time=np.arange(n, dtype=float), a2=np.zeros(n), a2_err=np.ones(n),
                        temperature=np.full(n, np.nan), temperature_err=np.full(n, np.nan),
                        time_unit="yr", temperature_unit="m2 / s2")


def test_most_epochs(monkeypatch):
    from granular_dating import observations as O

    assert O.MAX_EPOCHS == 10_000
    monkeypatch.setattr(O.data, "MAX_EPOCHS", 50)
    assert _obs(50).n_epochs == 50
    with pytest.raises(InputError, match="epochs"):
        _obs(51)


def test_most_samples_per_epoch(monkeypatch):
    from granular_dating import observations as O

    assert O.MAX_SAMPLES_PER_EPOCH == 10**7
    monkeypatch.setattr(O.data, "MAX_SAMPLES_PER_EPOCH", 100)
    v = O.sample_velocities(101, 0.0, kind="los", rng=1)
    with pytest.raises(InputError, match="grains"):
        O.from_samples([1.0], [v], kind="los", time_unit="yr", velocity_unit="m/s")


def test_fewest_samples_per_epoch():
    from granular_dating import observations as O

    v = O.sample_velocities(O.MIN_SAMPLES - 1, 0.0, kind="3d", rng=1)
    with pytest.raises(InputError, match=f"at least {O.MIN_SAMPLES} grains"):
        O.from_samples([1.0], [v], kind="3d", time_unit="yr", velocity_unit="m/s")


# --------------------------------------------------------------------------- sampler sizes
@pytest.mark.parametrize("key,value", [("nwalkers", 10**30), ("max_steps", 10**30),
                                       ("max_draws", 10**12), ("n_prior_draws", 10**12)])
def test_sampler_settings_upper_limits(key, value):
    from granular_dating.inference.sampling import SamplerSettings

    with pytest.raises(InputError, match=key):
        SamplerSettings.from_dict({key: value})


def test_stored_draws_are_capped(tmp_path):
    from granular_dating.fitting import fit

    scene = make_scene(tmp_path / "s", settings=dict(TINY, max_draws=50))
    r = fit(scene, seed=SEED, progress=False)
    assert 0 < r.summary()["n_draws"] <= 50
    assert r.draws("impact_time").size <= 50


def _peak_bytes(scene, ck, steps: int) -> int:
    from granular_dating.fitting import fit

    tracemalloc.start()
    try:
        fit(scene, checkpoint=ck, seed=SEED, progress=False,
            sampler=dict(TINY, nwalkers=32, max_steps=steps, check_every=40, max_draws=200))
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.slow
def test_peak_memory_does_not_grow_with_the_chain(tmp_path):
    # chains stream to the HDF5 checkpoint; the only O(steps) arrays are the transient
    # copies of the chain read back for the diagnostics, so 16x the steps may add at most a
    # few chain sizes (steps * walkers * (d + 1) * 8 bytes) to the peak (measured: 40 -> 640
    # steps of 32 walkers adds 0.85 MiB for a 0.6 MiB chain; docs/limits.md)
    from granular_dating.fitting import fit

    scene = make_scene(tmp_path / "s")
    fit(scene, seed=SEED, progress=False, sampler=dict(TINY, max_steps=20))  # warm caches
    short = _peak_bytes(scene, tmp_path / "a.h5", 40)
    long = _peak_bytes(scene, tmp_path / "b.h5", 640)
    chain_bytes = 640 * 32 * (3 + 1) * 8
    assert long - short < 3 * chain_bytes + 2**19, (short, long)


def test_kept_steps_respect_the_cap_and_end_at_the_last_step():
    from granular_dating.base.validation import InputError
    from granular_dating.inference.sampling import SamplerSettings, _kept_steps

    for steps, walkers, cap in [(53, 8, 50), (1900, 32, 20000), (10, 8, 1000), (7, 4, 10)]:
        keep = _kept_steps(steps, walkers, cap)
        assert keep.size * walkers <= cap and keep[-1] == steps - 1
        assert np.all(np.diff(keep) > 0)
    with pytest.raises(InputError, match="max_draws must be at least nwalkers"):
        SamplerSettings(nwalkers=32, max_draws=16).validated()
