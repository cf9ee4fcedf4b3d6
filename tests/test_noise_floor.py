"""The shipped high-statistics DSMC runs (``scripts/validation_floor.py``): provenance, the
held-out split, and the stated bound of ``boltzmann`` on the held-out runs."""

from __future__ import annotations

import json
import math
from importlib import resources

import numpy as np

from granular_dating.kinetics import boltzmann, evolve
from granular_dating.kinetics.validity import Z_MAX, validity

from ._dating_cases import script_module


def _shipped() -> tuple[dict, dict]:
    root = resources.files("granular_dating").joinpath("data")
    with root.joinpath("boltzmann_floor.npz").open("rb") as f, np.load(f) as z:
        runs = {k: z[k] for k in z.files}
    return runs, json.loads(root.joinpath("boltzmann_floor.json").read_text())


def test_provenance_and_held_out_split():
    runs, meta = _shipped()
    prov = meta["provenance"]
    assert prov["git"]["commit"] and prov["restitution"] == "exact"
    assert prov["reduced"] is True  # said plainly: not the budgeted campaign
    for key, case in prov["cases"].items():
        n = runs[key + "_a2"].shape[0]
        assert case["runs"] == n == sum(case["runs_per_seed"])
        assert len(set(case["seeds"])) == len(case["seeds"]) and case["cpu_s"] > 0
        assert int(runs[key + "_n"]) == case["n_particles"]
        hold = runs[key + "_holdout"]
        assert hold.shape == (n,) and np.array_equal(hold, np.arange(n) % 3 == 2)
    assert meta["budget"]["total_cpu_h"] > 1


def test_boltzmann_stated_bound_on_the_held_out_runs():
    """No held-out record exceeds the stated bound by more than Z_MAX of its noise, nor does
    the held-out deviation smoothed as the certification smooths it (a stricter test: its
    noise is smaller)."""
    runs, _ = _shipped()
    t = runs["t"]
    sel = t > 0
    b = validity("boltzmann").stated_bound
    assert "certified" in b.source
    keys = [k[:-3] for k in runs if k.endswith("_a2")]
    assert sorted(float(k[1:]) for k in keys) == list(b.delta)
    floor = script_module("validation_floor")
    for key in keys:
        hold = runs[key + "_holdout"]
        a2, u = runs[key + "_a2"][hold], runs[key + "_u"][hold]
        ev = evolve(t, float(key[1:]), model="boltzmann", accelerate=False)
        m = math.sqrt(hold.sum())
        e_a2 = a2.std(0, ddof=1)[sel] / m
        e_u = (u.std(0, ddof=1) / u.mean(0))[sel] / m
        da2 = np.abs(ev.a2[sel] - a2.mean(0)[sel])
        du = np.abs(ev.u[sel] / u.mean(0)[sel] - 1)
        a2_rel, a2_abs, u_rel = b.at(float(key[1:]))
        bound_a2 = a2_rel * np.abs(ev.a2[sel]) + a2_abs
        assert np.max((da2 - bound_a2) / np.hypot(e_a2, 1e-5)) <= Z_MAX, key
        assert np.max((du - u_rel) / e_u) <= Z_MAX, key
        # smoothed as the certification smooths, run by run, so that its noise is measured
        sm_a2 = floor.smooth(ev.a2[sel] - a2[:, sel])
        sm_u = floor.smooth(ev.u[sel] / u.mean(0)[sel] - u[:, sel] / u.mean(0)[sel])
        for dev, bnd in ((sm_a2, bound_a2), (sm_u, u_rel)):
            noise = np.hypot(dev.std(0, ddof=1) / m, 1e-5)
            assert np.max((np.abs(dev.mean(0)) - bnd) / noise) <= Z_MAX, key


def test_certified_bound_is_tighter_than_the_fit_estimate_and_the_finite_n_bias_scales():
    """The certified bound is below the correction fit's one-for-all estimate at every
    delta, and within the a2 target of 3e-4 where the campaign has its budgeted runs; the
    O(1/N) bias of u it allows for was measured at two N and agrees between them (one
    c = N du)."""
    runs, meta = _shipped()
    budget = {round(c["delta"], 6): c["runs"] for c in meta["budget"]["cases"]}
    b = validity("boltzmann").stated_bound
    c = boltzmann.correction()
    t = np.concatenate([[0.0], np.logspace(-2, 4, 61)])
    at_budget = 0
    for d in b.delta:
        a2_rel, a2_abs, u_rel = b.at(d)
        a2 = np.abs(evolve(t, d, model="boltzmann", accelerate=False).a2)
        stated = np.max(a2_rel * a2 + a2_abs)
        assert stated < np.max(c.a2_rel * a2 + c.a2_abs), d
        assert 0 < u_rel < c.u_rel, d
        if runs[f"d{d:g}_a2"].shape[0] >= budget[round(d, 6)]:
            assert stated <= TARGET_A2, d
            at_budget += 1
    assert at_budget >= 2
    bias = meta["certified_bound"]["finite_n_bias"]
    assert bias["cases"]
    for case in bias["cases"].values():
        assert len([k for k in case if k.isdigit()]) >= 2 and case["chi2"] < 6.6  # chi2(1) 1 %
        assert case["c"] < 0  # the finite gas cools faster
    assert meta["certified_bound"]["u_finite_n_allowance"] >= max(
        abs(v["c"]) / v["n_big"] for v in bias["cases"].values())


#: The dating model's targets at the noise floor: max |da2| and max |du/u| over the records
#: (docs/validation.md, "Noise floor").
TARGET_A2, TARGET_U = 3e-4, 2e-4  # the script's TARGET_A2_MODEL, TARGET_U_MODEL


def test_boltzmann_meets_the_targets_where_the_campaign_has_its_budget():
    """Where a case holds the runs its budget asks for (noise ~1e-4 in a2 and 3e-5 in u per
    record), ``boltzmann`` is within the targets at every record: on all runs, its deviation
    smoothed as the certification smooths it plus two of its standard errors (the
    certification's limit, here on every run); on the held-out runs alone (a third of the
    runs, their noise larger), the smoothed deviation within the target up to Z_MAX of its
    noise."""
    runs, meta = _shipped()
    budget = {round(c["delta"], 6): c["runs"] for c in meta["budget"]["cases"]}
    t = runs["t"]
    sel = t > 0
    floor = script_module("validation_floor")
    full = [k for k in (k[:-3] for k in runs if k.endswith("_a2"))
            if runs[k + "_a2"].shape[0] >= budget[round(float(k[1:]), 6)]]
    assert len(full) >= 3, "fewer than three cases of the shipped campaign have their budget"
    for key in full:
        ev = evolve(t, float(key[1:]), model="boltzmann", accelerate=False)
        for mask, z in ((np.ones(runs[key + "_a2"].shape[0], bool), -2.0),
                        (runs[key + "_holdout"], Z_MAX)):
            a2, u = runs[key + "_a2"][mask].astype(float), runs[key + "_u"][mask].astype(float)
            m = math.sqrt(a2.shape[0])
            mean_u = u.mean(0)[sel]
            for dev, target in ((floor.smooth(ev.a2[sel] - a2[:, sel]), TARGET_A2),
                                (floor.smooth(ev.u[sel] / mean_u - u[:, sel] / mean_u),
                                 TARGET_U)):
                limit = np.abs(dev.mean(0)) - z * dev.std(0, ddof=1) / m
                assert limit.max() <= target, (key, z, limit.max())


def test_stated_temperature_bound_meets_the_target_at_every_delta():
    """With the temperature correction, the certified ``u_rel`` (finite-N allowance
    included) is within the target of 2e-4 at every simulated delta."""
    b = validity("boltzmann").stated_bound
    assert max(b.u_rel) <= TARGET_U, b.u_rel


def test_temperature_correction_beats_its_base_on_the_held_out_runs():
    """On runs no fit read, the corrected temperature is closer to the DSMC than the base's
    (``closure3``, the u of ``boltzmann`` before its correction) where the base's offset is
    resolved (delta >= 0.1: the mean squared z of the smoothed deviation, summed, falls by
    a fifth or more), and no worse anywhere beyond the noise."""
    runs, _ = _shipped()
    t = runs["t"]
    sel = t > 0
    floor = script_module("validation_floor")
    resolved = {"boltzmann": 0.0, "closure3": 0.0}
    for key in (k[:-3] for k in runs if k.endswith("_a2")):
        d = float(key[1:])
        u = runs[key + "_u"][runs[key + "_holdout"]].astype(float)
        e = (u.std(0, ddof=1) / u.mean(0))[sel] / math.sqrt(u.shape[0])
        chi2 = {}
        for model in ("boltzmann", "closure3"):
            um = evolve(t, d, model=model, accelerate=False).u[sel]
            chi2[model] = float(np.mean(floor.smooth(um / u.mean(0)[sel] - 1) ** 2 / e**2))
        assert chi2["boltzmann"] <= chi2["closure3"] + 1.0, (key, chi2)
        if d >= 0.1:
            resolved = {m: v + chi2[m] for m, v in resolved.items()}
    assert resolved["boltzmann"] < 0.8 * resolved["closure3"], resolved


def test_temperature_correction_is_the_fit_of_the_shipped_runs_and_vanishes_at_its_limits():
    """The shipped correction is what ``fit-u`` gives on the shipped runs; it is exact at
    ``t = 0`` and vanishes as ``delta -> 0`` (the closures' limit)."""
    runs, _ = _shipped()
    refit = script_module("validation_floor").fit_u(runs, n_boot=0, path=None)
    c = boltzmann.u_correction()
    assert math.isclose(refit["e_inf"], c.e_inf, rel_tol=1e-3)
    assert math.isclose(refit["delta_c"], c.delta_c, rel_tol=1e-3)
    assert math.isclose(refit["t_u"], c.t_u, rel_tol=1e-2)
    u = np.array([1.0, 0.5, 0.01])
    assert np.array_equal(boltzmann.apply_u(np.zeros(3), u, 0.3), u)
    assert np.allclose(boltzmann.apply_u(np.full(3, 1e4), u, 1e-4), u, rtol=1e-9, atol=0)
    late = boltzmann.apply_u(np.array([1e15]), np.array([1.0]), 0.3)[0]
    assert math.isclose(math.log(late), float(c.epsilon(0.3)), rel_tol=1e-9)
    assert 0 < c.epsilon(0.3) < 3e-4  # a small correction, of the size measured


def test_the_readme_quotes_the_certified_bound():
    """The README's model table quotes the largest stated error of ``boltzmann`` as shipped."""
    from pathlib import Path

    b = validity("boltzmann").stated_bound
    t = np.concatenate([[0.0], np.logspace(-2, 4, 61)])
    a2 = max(float(np.max(b.at(d)[0] * np.abs(evolve(t, d, model="boltzmann",
                                                        accelerate=False).a2) + b.at(d)[1]))
             for d in b.delta)
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    def short(x: float) -> str:
        return f"{x:.1e}".replace("e-0", "e-")

    assert f"at most {short(a2)} in `a2` and {short(max(b.u_rel))} in `T/T0`" in readme
