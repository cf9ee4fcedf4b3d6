"""The dating verdict (granular_dating.inference.dating): which ends of the impact-time interval
the data set, tested both ways on draws whose dependence on the priors is known by construction,
and end to end on a cloud that has forgotten its initial temperature."""

from __future__ import annotations

import numpy as np
import pytest

from granular_dating.inference import dating
from granular_dating.inference.dating import SHIFT, dating_verdict, end_shifts
from granular_dating.inference.likelihood import ParameterSpace
from granular_dating.inference.priors import LogUniform, Uniform

from ._dating_cases import script_module


def _space() -> ParameterSpace:
    return ParameterSpace(
        names=("impact_time", "delta", "tau_c0", "initial_temperature"),
        priors=(Uniform(-1000.0, 0.0), LogUniform(1e-3, 0.3), LogUniform(1e-3, 1e3),
                LogUniform(1e-3, 1e5)),
        log_scale=(False, True, True, True))


def _draws(n: int, seed: int, *, ridge: bool = False,
           edge_uncorrelated: bool = False) -> np.ndarray:
    """Posterior draws (n, 4) in plain sampling variables.

    Default: a well dated posterior, every parameter far from its prior bounds.  ``ridge``:
    ``ln T0`` fills its prior up to the upper bound and the impact time follows it (the older
    the hotter), so the early end of the interval is the T0 bound's.
    ``edge_uncorrelated``: ``ln T0`` piles up against its bound but the impact time does
    not depend on it.
    """
    rng = np.random.default_rng(seed)
    th = np.empty((n, 4))
    th[:, 1] = np.log(0.05) + 0.02 * rng.standard_normal(n)
    th[:, 2] = np.log(3.0) + 0.02 * rng.standard_normal(n)
    if ridge or edge_uncorrelated:
        lt = np.log(1e5) - rng.exponential(1.0, n)   # piles up against T0 <= 1e5
        th[:, 3] = lt
    else:
        th[:, 3] = np.log(0.09) + 0.05 * rng.standard_normal(n)
    if ridge:
        th[:, 0] = -11.0 - 10.0 * (th[:, 3] - np.log(1e5) + 2.0).clip(0) \
            - 0.5 * rng.standard_normal(n)
    else:
        th[:, 0] = -11.0 + 1.5 * rng.standard_normal(n)
    return th


def test_a_posterior_far_from_every_bound_is_dated():
    th = _draws(20000, 1)
    v = dating_verdict(th, th[:, 0], _space(), 0.0, time_unit="d")
    assert v["verdict"] == "dated"
    assert v["statement"].startswith("dated: the impact happened")
    assert end_shifts(th, th[:, 0], _space(), 0.0) == []  # no draw near any bound


def test_a_ridge_to_the_temperature_bound_is_bounded_and_names_the_prior():
    th = _draws(20000, 2, ridge=True)
    v = dating_verdict(th, th[:, 0], _space(), 0.0, time_unit="d")
    assert v["verdict"] == "bounded"
    (early,) = v["set_by_prior"]["early"]
    assert (early["parameter"], early["side"]) == ("initial_temperature", "upper")
    assert abs(early["shift"]) > SHIFT
    assert v["set_by_prior"]["late"] == []
    q95 = np.quantile(th[:, 0], 0.95)
    assert f"at least {-q95:.4g} d before the first epoch" in v["statement"]
    assert "initial_temperature prior" in v["statement"]
    # an unconverged fit says its verdict is provisional
    assert dating_verdict(th, th[:, 0], _space(), 0.0, converged=False)["statement"].startswith(
        "provisional")


def test_a_prior_dominated_parameter_the_impact_follows_decides_both_ends():
    """ln T0 fills most of its prior with no pile-up at a bound, and the impact time follows
    it (a cloud that has forgotten T0): where the interval lies is the prior's density's
    choice, so neither end is the data's."""
    rng = np.random.default_rng(7)
    th = _draws(20000, 7)
    th[:, 3] = rng.uniform(np.log(1e-2), np.log(1e4), th.shape[0])
    th[:, 0] = -11.0 - 2.0 * (th[:, 3] - np.log(1e-2)) - 0.5 * rng.standard_normal(th.shape[0])
    assert end_shifts(th, th[:, 0], _space(), 0.0) == []  # no draw near a bound
    v = dating_verdict(th, th[:, 0], _space(), 0.0, time_unit="d")
    assert v["verdict"] == "undated"
    assert v["set_by_prior"]["early"][0]["prior_dominated"]
    # each end named once, with the bound of the prior on its side
    st = v["statement"]
    assert "at its early end by the prior of initial_temperature" in st
    assert "at its late end by the prior of initial_temperature" in st
    assert st.count("the prior of initial_temperature") == 2
    assert "upper bound" in st.split("at its late end")[0]
    assert "lower bound" in st.split("at its late end")[1]
    # the same impact times with T0 narrow (data-dominated, same correlation): dated
    th[:, 3] = np.log(1.0) + 0.05 * (th[:, 3] - th[:, 3].mean())
    assert dating_verdict(th, th[:, 0], _space(), 0.0)["verdict"] == "dated"


def test_a_bound_of_a_parameter_the_impact_does_not_depend_on_sets_no_end():
    """T0 piles up against its bound (draws are removed by the truncation), but the impact
    time is independent of it: the verdict stays dated."""
    th = _draws(20000, 3, edge_uncorrelated=True)
    shifts = end_shifts(th, th[:, 0], _space(), 0.0)
    assert any(s["parameter"] == "initial_temperature" and s["removed"] > 0.01 for s in shifts)
    assert dating_verdict(th, th[:, 0], _space(), 0.0)["verdict"] == "dated"


def test_a_sharp_peak_on_a_plateau_to_the_temperature_bound_is_bounded(monkeypatch):
    """The shape of a late cloud whose window still sees its transient (docs/dating.md, "What
    the user knows"): 80 % of the draws in a sharp peak at the data's T0 (0.09, ln width 0.02,
    twenty widths above the prior's lower bound 0.04), 20 % on a plateau of T0 up to the
    prior's upper bound, the impact older the hotter.  The young end is the data's (the peak),
    the old end the T0 prior's: "bounded", naming the upper bound of T0.  A truncation by a
    tenth of the 90 % width of ln T0 (long: the plateau) would cut through the peak at the
    lower bound and move the young end: it is halved until it is a sliver."""
    rng = np.random.default_rng(11)
    n = 20000
    space = ParameterSpace(names=_space().names,
                           priors=_space().priors[:3] + (LogUniform(0.04, 1e5),),
                           log_scale=_space().log_scale)
    th = _draws(n, 11)
    peak = rng.random(n) < 0.8
    lt = np.where(peak, np.log(0.09) + 0.02 * rng.standard_normal(n),
                  rng.uniform(np.log(0.3), np.log(1e5), n))
    th[:, 3] = lt
    th[:, 0] = np.where(peak, -11.0 + 1.5 * rng.standard_normal(n),
                        -30.0 - 9.0 * (lt - np.log(0.3)) + 1.5 * rng.standard_normal(n))
    v = dating_verdict(th, th[:, 0], space, 0.0, time_unit="d")
    assert v["verdict"] == "bounded"
    assert v["set_by_prior"]["late"] == []
    early = {(s["parameter"], s.get("side")) for s in v["set_by_prior"]["early"]}
    assert ("initial_temperature", "upper") in early
    assert "upper bound 1e+05" in v["statement"] and "initial_temperature" in v["statement"]
    assert all(s["bound"] == 1e5 for s in v["set_by_prior"]["early"])
    # without the halving, the cut through the peak at the lower bound takes the young end
    monkeypatch.setattr(dating, "MAX_REMOVED", 1.0)
    late = dating_verdict(th, th[:, 0], space, 0.0)["set_by_prior"]["late"]
    assert ("initial_temperature", "lower") in {(s["parameter"], s.get("side")) for s in late}


def test_both_ends_at_prior_bounds_is_undated():
    """An impact time that fills its whole prior: both ends are the prior's."""
    rng = np.random.default_rng(4)
    th = _draws(20000, 4)
    space = ParameterSpace(names=_space().names,
                           priors=(Uniform(-1000.0, -100.0),) + _space().priors[1:],
                           log_scale=_space().log_scale)
    th[:, 0] = rng.uniform(-1000.0, -100.0, th.shape[0])
    v = dating_verdict(th, th[:, 0], space, 0.0, time_unit="d")
    assert v["verdict"] == "undated"
    assert {s["parameter"] for s in v["set_by_prior"]["early"] + v["set_by_prior"]["late"]} \
        == {"impact_time"}


def test_the_first_epoch_is_the_datas_bound_not_a_prior():
    """A posterior that piles up against the first epoch (a very young cloud) is dated at its
    late end by the data: the cloud exists at the first epoch."""
    rng = np.random.default_rng(5)
    th = _draws(20000, 5)
    th[:, 0] = -rng.exponential(2.0, th.shape[0])
    assert dating_verdict(th, th[:, 0], _space(), 0.0)["verdict"] == "dated"


@pytest.mark.slow
def test_a_late_cloud_without_its_size_converges_and_is_bounded():
    """The basalt boulders seen 11 d after the impact, fitted with the default priors and
    sampler: a ridge from the data's T0 to the prior's; the fit converges with no walker
    left behind and says the impact is not dated (bounded or undated: the T0 prior, or with
    the model's error in the likelihood the upper bound of delta along the ridge, decides
    where the interval lies), naming what would date it."""
    import warnings

    from granular_dating import fit

    campaign = script_module("campaign")
    scene = next(s for s in campaign.SCENES if s.name.startswith("basalt boulders"))
    task, truth = campaign.make_task(scene, 5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = fit(task.pop("observations"), **task).summary()
    assert s["convergence"]["converged"]
    assert s["convergence"].get("repaired_walkers", 0) == 0
    d = s["dating"]
    assert d["verdict"] in ("bounded", "undated")
    deciding = d["set_by_prior"]["early"] + d["set_by_prior"]["late"]
    assert deciding and {e["parameter"] for e in deciding} <= {"initial_temperature", "delta"}
    assert "initial_temperature prior" in d["statement"]
    lo, hi = d["interval"]
    assert lo < truth["impact_time"] - 5.0  # the interval reaches far back along the ridge


def test_a_young_end_decided_by_a_prior_density_is_not_dated(monkeypatch):
    """A late window that fixes the age in collision times, ``s = age / tau_c0``, only within
    decades, with ``tau_c0`` free: the age is then the uniform impact-time prior's,
    and ``tau_c0 = age / s`` fills decades of its prior (a polydisperse basalt cloud fitted
    from a2 alone, 300 d old, was once called "bounded: at least 830 d", the 5 % quantile of
    that uniform prior).  On the log age the two halves of ``tau_c0`` put the young end far
    apart: the verdict names tau_c0's prior there; on the impact time alone (the test
    before) the shift is a small part of the width the old tail makes long."""
    rng = np.random.default_rng(4)
    space = ParameterSpace(
        names=("impact_time", "delta", "tau_c0", "initial_temperature"),
        priors=(Uniform(-2e4, 0.0), LogUniform(1e-3, 0.3), LogUniform(2e-4, 2e3),
                LogUniform(1e-3, 1e5)),
        log_scale=(False, True, True, True))
    n = 60000
    age = rng.uniform(0.0, 2e4, n)
    lt = np.log(age) - (np.log(140.0) + 2.5 * rng.standard_normal(n))
    keep = (lt > np.log(2e-4)) & (lt < np.log(2e3))
    th = np.column_stack([-age, np.log(0.1) + 0.3 * rng.standard_normal(n), lt,
                          np.log(1.0) + 0.1 * rng.standard_normal(n)])[keep]
    v = dating_verdict(th, th[:, 0], space, 0.0, time_unit="d")
    assert v["verdict"] == "undated", v["statement"]
    assert "tau_c0" in [e["parameter"] for e in v["set_by_prior"]["late"]]
    monkeypatch.setattr(dating, "_clocks", lambda impact, first_epoch: [impact])
    old = dating_verdict(th, th[:, 0], space, 0.0, time_unit="d")
    assert not old["set_by_prior"]["late"], old["statement"]
