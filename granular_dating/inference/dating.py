"""Whether a fit dated the impact: which ends of the impact-time interval the data set.

A posterior interval of the impact time has two ends: the earliest plausible impact (its
5 % quantile) and the latest (its 95 % quantile).  An end is *set by the data* when moving
the prior bounds does not move it; it is *set by a prior* when the posterior piles up
against a bound of some parameter's prior and that parameter is tied to the impact time (the
ridge of a cloud that has forgotten its initial temperature: ``docs/dating.md``, "Dating
verdict").

The test (:func:`end_shifts`): for every finite bound of every sampled parameter, the prior
is truncated inward by :data:`TRUNCATION` times the posterior's 90 % width of that parameter
(in its sampling scale: ``ln`` for the positive scales; halved until it removes at most
:data:`MAX_REMOVED` of the draws), which is exact for the draws (the truncated posterior is
the posterior restricted to the rest); the interval's end is set by that prior if it then
moves by more than :data:`SHIFT` of the interval's width.  A posterior
far from every bound loses no draw and moves by nothing; one that piles up against a bound
of a parameter uncorrelated with the impact loses draws but does not move.  The first epoch
bounds the impact time by what the data are (the cloud exists then), not by a prior.

A second test (:func:`prior_dominated_splits`) catches what no bound shows: a parameter whose
posterior fills its prior and on which the impact time depends decides the impact time by its
prior's density, even where no draw piles up against a bound.  An end is also set by a prior
when the two halves of such a parameter's draws (split at its median) put that end more than
:data:`SPLIT_SHIFT` of the interval's width apart.

Both measure each shift on the impact time and on the log age (:func:`_clocks`) and take the
larger: over decades of age a prior's density can decide the young end by a small part of
the width the old tail makes long on the impact time.

The verdict: ``"dated"`` (both ends set by the data), ``"bounded"`` (one end set by a
prior: a one-sided 95 % bound on the age), ``"undated"`` (neither).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: Inward truncation of a prior bound, as a fraction of the posterior's 90 % width of that
#: parameter (in its sampling scale).
TRUNCATION: float = 0.1

#: An end of the impact-time interval is set by a prior if a truncation moves it by more than
#: this fraction of the interval's 90 % width.
SHIFT: float = 0.05

#: Fewer draws than this fraction removed by a truncation cannot move an end (Monte Carlo
#: noise of a quantile, not a dependence on the prior).
MIN_REMOVED: float = 0.005

#: A truncation is a sliver of the posterior: one that removes more than this fraction of
#: the draws is halved until it removes at most this (a sharp peak that holds most of the
#: draws, far from a bound, on a plateau that makes the 90 % width long, is not piled up
#: against that bound).
MAX_REMOVED: float = 0.5

#: A sampled parameter is prior-dominated when its posterior 90 % width (sampling scale) is
#: more than this fraction of its prior's (the summary's ``prior_dominated`` rule).
PRIOR_DOMINATED: float = 0.5

#: An end of the impact-time interval is decided by a prior-dominated parameter when the
#: draws below and above that parameter's posterior median put it this fraction of the
#: interval's width apart.
SPLIT_SHIFT: float = 0.25

#: What would close an open end, by the parameter whose prior sets it.
_FIX_T0 = ("a bound on the initial temperature (an initial_temperature prior, e.g. from the "
           "ejection speeds of the impact) or epochs earlier in the cooling; a grain radius "
           "and number density ([cloud] grain_radius, number_density, with their errors) "
           "narrow T0 only while the window still sees the early cooling, since a hotter, "
           "older cloud of the same grains looks the same late")
REMEDIES: dict[str, str] = {
    "initial_temperature": _FIX_T0,
    "tau_c0": _FIX_T0,
    "delta": _FIX_T0,
    "impact_time": "an independent bound on the impact time (a narrower impact_time "
    "prior) or an earlier first epoch",
    "number_density": "a measured number density with a smaller error",
    "grain_radius": "a measured grain radius with a smaller error",
    "expansion_time": "a measured expansion time ([cloud] expansion_time or expansion)",
    "law_scale": "a measured speed scale of the restitution law",
}


def _quantiles(x: np.ndarray) -> tuple[float, float]:
    q05, q95 = np.quantile(x, [0.05, 0.95])
    return float(q05), float(q95)


def _clocks(impact: np.ndarray, first_epoch: float | None) -> list[np.ndarray]:
    """The scales on which the tests measure the ends: the impact time, and ``-ln(age)``,
    ``age = t_1 - t_i`` (increasing with the impact time, so its 5 % quantile is the earliest
    impact) where every age is positive.  An interval narrow against the age gives the same
    shifts over widths on both (to first order); for one over decades of age, a prior's
    density can decide the young end by a shift of a few percent of a width the old tail
    makes long on the impact time, and the old end by a few percent of its logarithm."""
    out = [impact]
    if first_epoch is not None:
        age = float(first_epoch) - impact
        if np.all(age > 0):
            out.append(-np.log(age))
    return out


def _shift(clocks: list[np.ndarray], keep_a: np.ndarray, keep_b: np.ndarray | None = None
           ) -> tuple[float, float]:
    """Largest signed shift, over the clocks, of the 5 % and 95 % quantiles of the draws
    ``keep_a`` against those of ``keep_b`` (all the draws if None), over the whole
    interval's width."""
    early = late = 0.0
    for y in clocks:
        q05, q95 = _quantiles(y)
        width = q95 - q05
        if not width > 0:
            continue
        a05, a95 = _quantiles(y[keep_a])
        b05, b95 = (q05, q95) if keep_b is None else _quantiles(y[keep_b])
        e, la = (a05 - b05) / width, (a95 - b95) / width
        early = e if abs(e) > abs(early) else early
        late = la if abs(la) > abs(late) else late
    return early, late


def end_shifts(theta: np.ndarray, impact: np.ndarray, space: Any, first_epoch: float
               ) -> list[dict[str, Any]]:
    """How far each prior bound moves the impact-time interval's ends (the larger shift of
    the impact time's and the log age's quantiles, :func:`_clocks`).

    Parameters
    ----------
    theta : ndarray (n, d)
        Posterior draws in the plain sampling variables of ``space``.
    impact : ndarray (n,)
        The same draws' impact times (any clock; only differences matter).
    space : ParameterSpace
        The fit's sampled parameters and priors.
    first_epoch : float
        The first epoch on the clock of ``theta``'s impact-time column.

    Returns
    -------
    list of dict
        One per finite bound: ``parameter``, ``side`` ("lower"/"upper"), ``bound`` (prior's
        unit), ``removed`` (fraction of draws), ``early``/``late`` (shift of the 5 % / 95 %
        quantile over the interval's width, signed).
    """
    clocks = _clocks(impact, first_epoch)
    q05, q95 = _quantiles(impact)
    out: list[dict[str, Any]] = []
    if not q95 - q05 > 0:
        return out
    for j, (name, prior) in enumerate(zip(space.names, space.priors, strict=True)):
        lo, hi = (float(v) for v in prior.support)
        col = theta[:, j]
        log_scale = bool(space.log_scale[j])
        if name == "impact_time" and space.age_from is None and not space.origin:
            hi = hi if hi < first_epoch else math.inf  # the first epoch is the data's bound
        c05, c95 = np.quantile(col, [0.05, 0.95])
        cut = TRUNCATION * float(c95 - c05)
        if not cut > 0:
            continue
        for side, b in (("lower", lo), ("upper", hi)):
            if not math.isfinite(b) or (log_scale and not b > 0):
                continue
            bs = math.log(b) if log_scale else b
            c = cut
            for _ in range(60):
                keep = col >= bs + c if side == "lower" else col <= bs - c
                removed = 1.0 - float(np.mean(keep))
                if removed <= MAX_REMOVED:
                    break
                c *= 0.5
            if removed < MIN_REMOVED or keep.sum() < 20:
                continue
            early, late = _shift(clocks, keep)
            out.append({"parameter": name, "side": side, "bound": b, "removed": removed,
                        "early": early, "late": late})
    return out


def prior_dominated_splits(theta: np.ndarray, impact: np.ndarray, space: Any,
                           first_epoch: float | None = None) -> list[dict[str, Any]]:
    """How far the impact-time interval's ends lie apart in the two halves of each
    prior-dominated parameter (on the impact time and, given ``first_epoch``, the log age:
    the larger, :func:`_clocks`).

    A parameter whose posterior fills its prior (:data:`PRIOR_DOMINATED`) is decided by its
    prior; if the impact time depends on it, so is the impact time, even where no draw piles
    up against a bound (a cloud that has forgotten ``T0`` maps decades of ``T0`` onto a few
    days of age near the power-law origin, with the prior's density, not the data, deciding
    where along them the interval lies).  The draws are split at the parameter's posterior
    median and the 5 % and 95 % quantiles of the impact time compared between the halves.

    Returns
    -------
    list of dict
        One per prior-dominated parameter: ``parameter``, ``width_ratio`` (posterior over
        prior 90 % width), ``low``/``high`` (its prior's support), ``early``/``late`` (the
        halves' difference of the 5 % / 95 % quantile over the whole interval's width, upper
        half minus lower).
    """
    clocks = _clocks(impact, first_epoch)
    q05, q95 = _quantiles(impact)
    out: list[dict[str, Any]] = []
    if not q95 - q05 > 0:
        return out
    pq = space.prior_quantiles(np.array([0.05, 0.95]))
    for j, name in enumerate(space.names):
        if name == "impact_time":
            continue
        col = theta[:, j]
        prior_width = float(pq[1, j] - pq[0, j])
        if not (np.isfinite(prior_width) and prior_width > 0):
            continue
        c05, c50, c95 = np.quantile(col, [0.05, 0.5, 0.95])
        ratio = float(c95 - c05) / prior_width
        if ratio <= PRIOR_DOMINATED:
            continue
        lower, upper = col <= c50, col > c50
        if lower.sum() < 20 or upper.sum() < 20:
            continue
        early, late = _shift(clocks, upper, lower)
        lo, hi = (float(v) for v in space.priors[j].support)
        out.append({"parameter": name, "width_ratio": ratio, "low": lo, "high": hi,
                    "early": early, "late": late})
    return out


def _open_bound(split: dict[str, Any], upper_moves_out: bool) -> tuple[str, float]:
    """``(side, bound)`` of a prior-dominated parameter's prior that decides an end: its upper
    bound when the draws above its median move that end out of the interval, else its lower
    bound."""
    return ("upper", split["high"]) if upper_moves_out else ("lower", split["low"])


def dating_verdict(theta: np.ndarray, impact: np.ndarray, space: Any, first_epoch: float,
                   *, time_unit: str = "", has_temperature: bool = True,
                   converged: bool = True) -> dict[str, Any]:
    """The dating block of ``summary.json``: verdict, statement and what decides it.

    Parameters
    ----------
    theta, space, first_epoch
        As :func:`end_shifts` (``impact`` on the clock of ``theta``).
    impact : ndarray (n,)
        Impact-time draws on the clock of ``theta``.
    time_unit : str
        Unit of the impact time, for the statement.
    has_temperature : bool
        Whether temperatures were measured (without them T0 has no scale).
    converged : bool
        Whether the sampler converged; if not, the statement says the verdict is provisional.

    Returns
    -------
    dict
        ``verdict`` ("dated" | "bounded" | "undated"), ``statement`` (one sentence),
        ``interval`` (5 % and 95 % quantiles of the impact time), ``age_interval`` (ages
        before the first epoch), ``set_by_prior`` (``{"early": [...], "late": [...]}``: the
        priors that set each end), ``criterion`` (the thresholds), ``converged``.
    """
    impact = np.asarray(impact, dtype=float).ravel()
    theta = np.asarray(theta, dtype=float).reshape(impact.size, -1)
    ok = np.isfinite(impact) & np.all(np.isfinite(theta), axis=1)
    impact, theta = impact[ok], theta[ok]
    q05, q95 = _quantiles(impact)
    shifts = end_shifts(theta, impact, space, first_epoch)
    splits = prior_dominated_splits(theta, impact, space, first_epoch)
    # a prior-dominated parameter decides an end through the bound of its prior on the side
    # where the end moves out (the early end earlier, the late end later)
    early = ([s for s in shifts if abs(s["early"]) > SHIFT]
             + [s | {"open_bound": _open_bound(s, s["early"] < 0)} for s in splits
                if abs(s["early"]) > SPLIT_SHIFT])
    late = ([s for s in shifts if abs(s["late"]) > SHIFT]
            + [s | {"open_bound": _open_bound(s, s["late"] > 0)} for s in splits
               if abs(s["late"]) > SPLIT_SHIFT])
    unit = f" {time_unit}" if time_unit else ""
    age_min, age_max = first_epoch - q95, first_epoch - q05

    def decided(items: list[dict[str, Any]]) -> str:
        # one phrase per parameter: the one that moves the end most
        first: dict[str, dict[str, Any]] = {}
        for s in sorted(items, key=lambda s: -abs(s["early"] + s["late"])):
            first.setdefault(s["parameter"], s)
        said = [f"the {s['side']} bound {s['bound']:.4g} of {s['parameter']}" if "side" in s
                else f"the prior of {s['parameter']} (its posterior fills "
                f"{100 * min(s['width_ratio'], 1.0):.0f} % of the prior's 90 % width; "
                f"its {s['open_bound'][0]} bound {s['open_bound'][1]:.4g})"
                for s in first.values()]
        return ", ".join(said)

    def remedy(items: list[dict[str, Any]]) -> str:
        names = list(dict.fromkeys(s["parameter"] for s in items))
        parts = [REMEDIES.get(n, f"a tighter constraint on {n}") for n in names]
        if not has_temperature and "measured temperatures" not in " ".join(parts):
            parts.append("measured temperatures give T0 a scale")
        return "; ".join(dict.fromkeys(parts))

    if not early and not late:
        verdict = "dated"
        statement = (f"dated: the impact happened {age_min:.4g} to {age_max:.4g}{unit} before "
                     "the first epoch (90 %), both ends set by the data")
    elif early and not late:
        verdict = "bounded"
        statement = (f"bounded: the impact happened at least {age_min:.4g}{unit} before the "
                     f"first epoch (95 %); how much earlier is decided by {decided(early)}, "
                     f"not by the data; {remedy(early)}")
    elif late and not early:
        verdict = "bounded"
        statement = (f"bounded: the impact happened at most {age_max:.4g}{unit} before the "
                     f"first epoch (95 %); how much later is decided by {decided(late)}, not "
                     f"by the data; {remedy(late)}")
    else:
        verdict = "undated"
        statement = (f"undated: the impact-time interval ({age_min:.4g} to {age_max:.4g}"
                     f"{unit} before the first epoch) is decided at its early end by "
                     f"{decided(early)} and at its late end by {decided(late)}, not by the "
                     f"data; {remedy(early + late)}")

    def record(items: list[dict[str, Any]], end: str) -> list[dict[str, Any]]:
        return [({"parameter": s["parameter"], "side": s["side"], "bound": s["bound"],
                  "removed": s["removed"]} if "side" in s else
                 {"parameter": s["parameter"], "prior_dominated": True,
                  "width_ratio": s["width_ratio"], "side": s["open_bound"][0],
                  "bound": s["open_bound"][1]}) | {"shift": s[end]} for s in items]

    if not converged:
        statement = ("provisional, the sampler did not converge (see the warnings): "
                     + statement)
    return {"verdict": verdict, "statement": statement, "interval": [q05, q95],
            "converged": bool(converged),
            "age_interval": [age_min, age_max],
            "set_by_prior": {"early": record(early, "early"), "late": record(late, "late")},
            "criterion": {"truncation": TRUNCATION, "shift": SHIFT,
                          "max_removed": MAX_REMOVED,
                          "prior_dominated": PRIOR_DOMINATED, "split_shift": SPLIT_SHIFT}}


__all__ = ["dating_verdict", "end_shifts", "prior_dominated_splits", "TRUNCATION", "SHIFT",
           "MAX_REMOVED", "PRIOR_DOMINATED", "SPLIT_SHIFT", "REMEDIES"]
