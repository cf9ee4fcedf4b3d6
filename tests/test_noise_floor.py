"""The shipped high-statistics DSMC runs (``scripts/validation_floor.py``): provenance, the
held-out split, and the stated bound of ``boltzmann`` on the held-out runs."""

from __future__ import annotations

import json
import math
from importlib import resources

import numpy as np

from granular_dating.kinetics import evolve
from granular_dating.kinetics.validity import Z_MAX, validity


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
    """No held-out record exceeds the stated bound by more than Z_MAX of its noise."""
    runs, _ = _shipped()
    t = runs["t"]
    sel = t > 0
    b = validity("boltzmann").stated_bound
    for key in (k[:-3] for k in runs if k.endswith("_a2")):
        hold = runs[key + "_holdout"]
        a2, u = runs[key + "_a2"][hold], runs[key + "_u"][hold]
        ev = evolve(t, float(key[1:]), model="boltzmann", accelerate=False)
        m = math.sqrt(hold.sum())
        e_a2 = a2.std(0, ddof=1)[sel] / m
        e_u = (u.std(0, ddof=1) / u.mean(0))[sel] / m
        da2 = np.abs(ev.a2[sel] - a2.mean(0)[sel])
        du = np.abs(ev.u[sel] / u.mean(0)[sel] - 1)
        bound_a2 = b["a2_rel"] * np.abs(ev.a2[sel]) + b["a2_abs"]
        assert np.max((da2 - bound_a2) / e_a2) <= Z_MAX, key
        assert np.max((du - b["u_rel"]) / e_u) <= Z_MAX, key


#: The dating model's targets at the noise floor: max |da2| and max |du/u| over the records
#: (docs/validation.md, "Noise floor").
TARGET_A2, TARGET_U = 3e-4, 2e-4


def test_boltzmann_meets_the_targets_where_the_campaign_has_its_budget():
    """Where a case holds the runs its budget asks for (noise ~1e-4 in a2 and 3e-5 in u per
    record), ``boltzmann`` is within the targets at every record, on all runs and on the
    held-out ones alone."""
    runs, meta = _shipped()
    budget = {round(c["delta"], 6): c["runs"] for c in meta["budget"]["cases"]}
    t = runs["t"]
    sel = t > 0
    full = [k for k in (k[:-3] for k in runs if k.endswith("_a2"))
            if runs[k + "_a2"].shape[0] >= budget[round(float(k[1:]), 6)]]
    assert full, "no case of the shipped campaign has its budgeted runs"
    for key in full:
        ev = evolve(t, float(key[1:]), model="boltzmann", accelerate=False)
        for mask in (np.ones(runs[key + "_a2"].shape[0], bool), runs[key + "_holdout"]):
            a2, u = runs[key + "_a2"][mask], runs[key + "_u"][mask]
            da2 = np.abs(ev.a2[sel] - a2.mean(0)[sel])
            du = np.abs(ev.u[sel] / u.mean(0)[sel] - 1)
            assert da2.max() <= TARGET_A2, (key, da2.max())
            assert du.max() <= TARGET_U, (key, du.max())
