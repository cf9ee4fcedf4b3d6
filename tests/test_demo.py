"""``granular-dating demo`` and its campaign (granular_dating.apps.demo)."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from granular_dating import evolve
from granular_dating.apps import demo
from granular_dating.cli import main
from granular_dating.kinetics import MODELS
from granular_dating.scenefile import load_scene


def test_campaign_is_deterministic_and_seeded():
    a, ta = demo.campaign(7, base="linear")
    b, tb = demo.campaign(7, base="linear")
    c, _ = demo.campaign(8, base="linear")
    np.testing.assert_array_equal(a.a2, b.a2)
    np.testing.assert_array_equal(a.temperature, b.temperature)
    assert ta == tb
    assert not np.array_equal(a.a2, c.a2)


def test_campaign_truth_is_the_documented_icy_scene():
    """docs/scenes.md / icy_impact.toml: delta = 0.0545, tau_c0 = 3.26 d, T0 = (5 mm/s)^2
    (the scene file's comment rounds delta = 0.05463 to 0.0545)."""
    _, t = demo.campaign(base="linear")
    assert t.delta == pytest.approx(0.0545, rel=5e-3)
    assert t.tau_c0 == pytest.approx(3.26, rel=2e-3)
    assert t.initial_temperature == pytest.approx(25.0, rel=1e-12)  # mm2/s2
    assert t.grain_diameter == pytest.approx(1.0) and t.number_density == pytest.approx(1e-4)
    # A alpha^(2/5) = delta / T0^(1/10), T0 in m2/s2 (docs/theory.md)
    assert t.A_alpha25 == pytest.approx(t.delta / (25e-6) ** 0.1, rel=1e-12)
    assert t.age == pytest.approx(demo.WINDOW - demo.IMPACT_TIME)


def test_campaign_errors_are_those_of_n_grain_velocities():
    """For a Maxwellian sample of N 3-D velocities the delta method gives exactly
    Var(a2) = 8 / (15 N) and Var(T)/T^2 = 2 / (3 N) (chi-square moments of |v|^2)."""
    times = np.array([0.0, 1.0])
    obs, t = demo.campaign(impact_time=-1e-7, times=times, n_grains=1e6, base="linear")
    # at the first epoch the gas is 1e-7 d old: Maxwellian to 1e-9 in a2
    assert obs.a2_err[0] * math.sqrt(1e6) == pytest.approx(math.sqrt(8 / 15), rel=1e-3)
    rel_t = obs.temperature_err[0] / t.initial_temperature
    assert rel_t * math.sqrt(1e6) == pytest.approx(math.sqrt(2 / 3), rel=1e-3)


def test_campaign_noise_has_unit_pulls():
    """(data - model) / error over many seeds: mean 0, standard deviation 1."""
    pulls = []
    for seed in range(40):
        obs, t = demo.campaign(seed, base="linear")
        ev = evolve((obs.time - t.impact_time) / t.tau_c0, t.delta, model="linear")
        pulls.append((obs.a2 - ev.a2) / obs.a2_err)
        pulls.append((obs.temperature - ev.u * t.initial_temperature) / obs.temperature_err)
    p = np.concatenate(pulls)
    assert abs(p.mean()) < 4 / math.sqrt(p.size)
    assert abs(p.std() - 1) < 4 / math.sqrt(2 * p.size)


def test_written_scene_reads_back_with_the_documented_settings(tmp_path):
    scene, truth = demo.write_scene(tmp_path, seed=3, quick=True)
    sc = load_scene(scene)
    assert sc.model == "auto" and not sc.model_options  # the fit chooses, as a user's would
    assert sc.sampler["seed"] == 3
    assert sc.observations.n_epochs == demo.epochs().size
    assert sc.number_density.value == pytest.approx(truth.number_density)
    assert sc.priors["impact_time"].support == (-1000.0, 0.0)
    saved = json.loads((tmp_path / "truth.json").read_text())
    assert saved["impact_time"] == demo.IMPACT_TIME and saved["units"]["tau_c0"] == "d"


def test_demo_quick_end_to_end_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "d"
    assert main(["demo", "--out", str(out), "--quick", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert str(out / "a2_fit.png") in text
    for name in ("summary.json", "posterior.nc", "truth.json", "scene.toml",
                 "observations.csv", "a2_fit.png", "temperature_fit.png", "impact_time.png",
                 "corner.png", "trace.png", "rank.png"):
        assert (out / name).is_file(), name
    s = json.loads((out / "summary.json").read_text())
    for name in ("impact_time", "delta", "tau_c0", "initial_temperature", "A_alpha25",
                 "grain_diameter", "age"):
        assert s["parameters"][name]["median"] is not None, name
    # the scene's material is recorded; the fit checks itself; each warning is printed
    assert s["material"]["name"] == "water_ice"
    assert s["goodness_of_fit"]["p_value"] > 1e-3
    assert sum(ln.startswith("warning: ") for ln in text.splitlines()) == len(s["warnings"])
    assert "goodness of fit: chi2 = " in text
    # validity is judged for the physics the table serves, whose measured range holds the
    # demo's delta (the table's default base, sonine2, would warn from delta 0.01 on)
    physics = s["model_info"]["model"]
    lo, hi = MODELS[physics].valid_delta
    inside = lo <= s["parameters"]["delta"]["median"] <= hi
    assert inside == (not any("validity: the posterior median delta" in w
                              for w in s["warnings"])), (physics, s["warnings"])
    assert main(["demo", "--out", str(out), "--quick"]) == 1
    err = capsys.readouterr().err
    assert "--force" in err and err.strip().count("\n") == 0


@pytest.mark.slow
def test_full_demo_recovers_the_injected_impact_within_a_minute(tmp_path):
    """The default demo (as `sh bootstrap.sh demo` runs it): converged, truth inside every
    90 % interval, under a minute (table cache warm)."""
    demo.demo_model()  # warm the table cache: its one-time build is not the fit
    start = time.perf_counter()
    res, truth = demo.run(tmp_path, progress=False)
    elapsed = time.perf_counter() - start
    s = res.summary()
    assert s["convergence"]["converged"], s["convergence"]
    for name in ("impact_time", "delta", "tau_c0", "initial_temperature", "A_alpha25",
                 "grain_diameter", "age"):
        p = s["parameters"][name]
        assert p["q05"] <= getattr(truth, name) <= p["q95"], (name, p)
    assert elapsed < 60, elapsed
