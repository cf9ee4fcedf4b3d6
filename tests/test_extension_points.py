"""The four extension points of ``docs/architecture.md``, each checked for every entry.

A new forward model, material preset, kind of raw velocity sample or CLI command is picked up
by the registry it is added to; these tests run every entry of each registry against an
independent truth (the Maxwellian start of every model, the hand formula of ``delta``, the
injected temperature of synthetic samples, the documentation page of every command).
"""

from __future__ import annotations

import importlib
import math
from pathlib import Path

import astropy.units as u
import numpy as np
import pytest

from granular_dating import cli, kinetics
from granular_dating.base.validation import InputError
from granular_dating.cloud import materials
from granular_dating.cloud.scene import Cloud
from granular_dating.observations import SAMPLE_KINDS, estimate_moments, sample_velocities

DOCS = Path(__file__).resolve().parent.parent / "docs"

#: Models evaluated here (``table`` builds a cache of minutes; ``auto`` chooses among these).
EVOLVED = sorted(set(kinetics.MODELS) - {"table", "auto"})


@pytest.mark.parametrize("name", sorted(kinetics.MODELS))
def test_every_model_names_a_solver_and_is_documented(name):
    spec = kinetics.MODELS[name]
    module, _, function = spec.target.partition(":")
    assert callable(getattr(importlib.import_module(module), function))
    documented = "\n".join(p.read_text() for p in DOCS.glob("*.md"))
    assert f"`{name}`" in documented or f'"{name}"' in documented, name


@pytest.mark.parametrize("name", EVOLVED)
def test_every_model_starts_maxwellian_and_cools(name):
    opts = {"epsilon": 0.8} if name == "haff" else {}
    delta = None if name == "haff" else 0.05
    ev = kinetics.evolve([0.0, 1.0, 10.0], delta, name, **opts)
    assert ev.u[0] == pytest.approx(1.0, abs=1e-9)
    if name != "haff":  # the homogeneous cooling state keeps its constant a2 from the start
        assert abs(ev.a2[0]) < 1e-3
    assert np.all(np.diff(ev.u) < 0) and np.all(np.isfinite(ev.a2))


@pytest.mark.parametrize("name", materials.PRESETS)
def test_every_material_makes_a_cloud_with_the_hand_delta(name):
    if materials.get(name).dissipative_constant is None:  # no measured A: a named refusal
        with pytest.raises(InputError, match="dissipative constant"):
            Cloud(name, 0.5 * u.m, 1e-4 / u.m**3, 5 * u.mm / u.s)
        return
    cloud = Cloud(name, 0.5 * u.m, 1e-4 / u.m**3, 5 * u.mm / u.s)
    t0 = cloud.initial_temperature.to_value("m2 / s2")
    a25 = cloud.A_alpha25.to_value("s(1/5) / m(1/5)")
    assert 0 < cloud.delta < 1
    assert cloud.delta == pytest.approx(a25 * t0**0.1, rel=1e-12)  # docs/theory.md


@pytest.mark.parametrize(("kind", "ncomp"), sorted(SAMPLE_KINDS.items()))
def test_every_sample_kind_recovers_the_injected_temperature(kind, ncomp):
    v = sample_velocities(20000, -0.02, 2.0, kind, rng=1)
    assert v.shape == ((20000,) if ncomp == 1 else (20000, ncomp))
    a2, T, cov = estimate_moments(v, kind)  # cov in the same order, [a2, T]
    assert abs(T - 2.0) < 5 * math.sqrt(cov[1, 1])
    assert abs(a2 + 0.02) < 5 * math.sqrt(cov[0, 0])
    # T = <|w|^2>/d: var = T^2 ((1 + a2) (d + 2)/d - 1) / n, with <|w|^4> = d (d+2) T^2 (1+a2)
    var_t = 2.0**2 * ((1 - 0.02) * (ncomp + 2) / ncomp - 1) / 20000
    assert cov[1, 1] == pytest.approx(var_t, rel=0.15)


@pytest.mark.parametrize("name", cli.COMMANDS)
def test_every_command_is_wired_and_documented(name):
    module = importlib.import_module(f"granular_dating.commands.{name}")
    assert callable(module.add_parser) and callable(module.run)
    with pytest.raises(SystemExit) as done:
        cli.build_parser().parse_args([name, "--help"])
    assert done.value.code == 0
    assert f"## `granular-dating {name}`" in (DOCS / "cli.md").read_text()


def test_a_new_cheap_model_in_the_registry_is_tried_by_auto(monkeypatch):
    """``auto`` reads its candidates, costs and references from ``ModelSpec``: a model added
    to the registry with a cost below the reference's is tried, and chosen when it is the
    cheapest within the tolerance (here: the reference itself under another name, so its
    deviation is exactly 0)."""
    from granular_dating.kinetics import auto

    ref = auto.reference_model()
    spec = kinetics.MODELS[ref]
    twin = kinetics.ModelSpec("twin", spec.target, "the reference under another name",
                              options=spec.options, delta_range=spec.delta_range, cost=0.5)
    monkeypatch.setitem(kinetics.MODELS, "twin", twin)
    monkeypatch.setitem(auto.COST, "twin", 0.5)
    names = [m for m, _ in auto._candidates(ref)]
    assert names[0] == "twin" and "linear" in names
    choice = auto.choose((0.01, 0.05), 100.0, tolerance_a2=1e-12)
    assert choice.model == "twin" and choice.considered[0][1:3] == (0.0, 0.0)


def test_registry_facts_agree_with_the_models():
    """Every table base is a model a table can be built on, every law model takes a
    restitution, and the references are ranked without ties."""
    from granular_dating.kinetics import auto, table

    assert set(table.BASES) == set(kinetics.TABLE_BASES)
    for name in kinetics.LAW_MODELS:
        assert "restitution" in kinetics.MODELS[name].options
    ranks = [kinetics.MODELS[n].reference_rank for n in auto.REFERENCES]
    assert ranks == sorted(set(ranks))
    assert all(n in auto.COST for n in auto.REFERENCES)
