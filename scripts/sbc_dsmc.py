"""Coverage of the dating fit on observations made by direct simulation, with and without the
model's error in the likelihood (``model_error = "ignore"`` / ``"include"``).

The observations of ``scripts/sbc.py`` (epochs, a2 error 1e-3, T error 2 %) but made from
the mean of a high-statistics DSMC campaign (``scripts/validation_floor.py``: exact contact
law, no Sonine model involved) instead of a forward model: ``delta`` is one of the simulated
values, the other parameters are drawn from the prior of ``scripts/sbc.py`` (``delta``'s
widened to 0.01 ... 0.3), the simulated ``a2(t)``, ``u(t)`` are interpolated to the epochs
(cubic in ``ln t``; their own noise is far below the data errors) and Gaussian noise of the
stated errors is added.  Every data set is fitted twice, with the same seed, once ignoring
and once including the model's error, with the short sampler budget of ``sbc.py --fast``.

The coverage of the 50 % and 90 % central intervals of the impact time and ``delta`` is
written to ``--out`` (``coverage.json``).  It is a coverage check at fixed ``delta`` (the
truth is not drawn from the ``delta`` prior): coverage conditional on one ``delta`` need not
be the nominal one even for a perfect model.  With ``--draw-delta`` it is an SBC of both:
``delta`` is drawn from the prior too, and the observations are those of ``boltzmann`` plus
the simulation's own deviation from it (``a2`` absolute, ``ln u``), linear in ``delta``
between the simulated values, so that the model's real error goes with the data at any
``delta``.

Usage::

    python scripts/sbc_dsmc.py --n 12
    python scripts/sbc_dsmc.py --draw-delta --n 80 --production --a2-error 2e-4
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402
from scipy.interpolate import CubicSpline  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import sbc  # noqa: E402

from granular_dating.inference.priors import LogUniform, PriorSet  # noqa: E402
from granular_dating.observations import Observations  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PARAMS = ("impact_time", "delta")
#: With ``--draw-delta``, coverage is also reported per bin of the drawn ``delta`` (the
#: lower edges).
BINS = (0.01, 0.05, 0.15)


def priors() -> PriorSet:
    """The prior of ``scripts/sbc.py`` with ``delta`` up to 0.3."""
    p = dict(sbc.priors().items())
    p["delta"] = LogUniform(0.01, 0.3, unit="", name="delta")
    return PriorSet(p)


def curves(path: Path) -> dict[float, tuple[CubicSpline, CubicSpline]]:
    """``delta -> (a2(ln t), ln u(ln t))`` splines of the campaign's means over all runs."""
    out = {}
    with np.load(path) as z:
        t = z["t"]
        sel = t > 0
        for k in (f for f in z.files if f.endswith("_a2")):
            d = float(k[1:-3])
            a2 = z[k].mean(axis=0)
            u = z[k[:-3] + "_u"].mean(axis=0)
            out[d] = (CubicSpline(np.log(t[sel]), a2[sel]),
                      CubicSpline(np.log(t[sel]), np.log(u[sel])))
    return out


def _at(spl: tuple[CubicSpline, CubicSpline], tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(a2, u)`` at ``tau`` (tau_c(0)); below the first record linear from (0, 1)."""
    a2s, lus = spl
    t0 = float(np.exp(a2s.x[0]))
    lt = np.log(np.maximum(tau, t0))
    a2, u = a2s(lt), np.exp(lus(lt))
    early = tau < t0
    a2[early] *= tau[early] / t0
    u[early] = 1.0 + (u[early] - 1.0) * tau[early] / t0
    return a2, u


def dataset(i: int, seed: int, delta: float, spl, a2_err: float = sbc.A2_ERR
            ) -> tuple[dict, Observations]:
    """Truth (``delta`` fixed, the rest from the prior) and observations from the DSMC, with
    ``a2`` errors ``a2_err``."""
    rng = np.random.default_rng([seed, i])
    truth = {k: float(p.sample(rng)) for k, p in priors().items() if k != "delta"}
    truth["delta"] = delta
    tau = (sbc.TIMES - truth["impact_time"]) / truth["tau_c0"]
    a2, u = _at(spl, tau)
    temp = u * truth["initial_temperature"]
    te = sbc.T_REL_ERR * temp
    n = sbc.TIMES.size
    obs = Observations(time=sbc.TIMES, a2=a2 + a2_err * rng.standard_normal(n),
                       a2_err=np.full(n, a2_err),
                       temperature=temp + te * rng.standard_normal(n), temperature_err=te,
                       time_unit="d", temperature_unit="m2 / s2")
    return truth, obs


def residuals(path: Path, smoothed: bool = True
              ) -> tuple[np.ndarray, list[tuple[CubicSpline, CubicSpline]]]:
    """The simulated deltas and, per delta, ``(a2_DSMC - a2_model, ln u_DSMC - ln u_model)``
    as splines in ``ln t`` (the model: ``boltzmann`` solved directly).

    ``smoothed``: the deviations smoothed over the records as the certification of the
    stated bound smooths them (``validation_floor.smooth``): the deviation of the model from
    the Boltzmann equation is smooth in ``t``, while the mean of the runs carries their own
    noise too (9e-5 per record in ``a2`` at ``delta = 0.01``, against data errors of 2e-4).
    """
    from validation_floor import smooth

    from granular_dating import evolve

    keep = smooth if smoothed else (lambda x: x)

    with np.load(path) as z:
        t = z["t"]
        sel = t > 0
        keys = sorted((f[:-3] for f in z.files if f.endswith("_a2")), key=lambda k: float(k[1:]))
        deltas = np.array([float(k[1:]) for k in keys])
        out = []
        for k, d in zip(keys, deltas, strict=True):
            ev = evolve(t, float(d), model="boltzmann", accelerate=False)
            da2 = z[k + "_a2"].mean(axis=0) - ev.a2
            dlu = np.log(z[k + "_u"].mean(axis=0)) - np.log(ev.u)
            out.append((CubicSpline(np.log(t[sel]), keep(da2[sel])),
                        CubicSpline(np.log(t[sel]), keep(dlu[sel]))))
    return deltas, out


def drawn_dataset(i: int, seed: int, res: tuple[np.ndarray, list], a2_err: float
                  ) -> tuple[dict, Observations]:
    """Truth drawn from the prior, ``delta`` included, and observations of ``boltzmann``
    plus the simulation's own deviation from it, linear in ``delta`` between the simulated
    values (so that the model's real error goes with the data, at any ``delta``)."""
    rng = np.random.default_rng([seed, i, 2])
    truth = {k: float(p.sample(rng)) for k, p in priors().items()}
    return truth, observe(truth, res, a2_err, rng)


def observe(truth: dict, res: tuple[np.ndarray, list], a2_err: float,
            rng: np.random.Generator) -> Observations:
    """The observations of :func:`drawn_dataset` for ``truth``."""
    from granular_dating import evolve

    deltas, spl = res
    tau = (sbc.TIMES - truth["impact_time"]) / truth["tau_c0"]
    ev = evolve(tau, truth["delta"], model="boltzmann", accelerate=False)
    j = int(np.clip(np.searchsorted(deltas, truth["delta"]), 1, deltas.size - 1))
    w = (truth["delta"] - deltas[j - 1]) / (deltas[j] - deltas[j - 1])
    t0 = float(np.exp(spl[0][0].x[0]))
    lt = np.log(np.maximum(tau, t0))
    ramp = np.minimum(tau / t0, 1.0)  # the deviation vanishes at t = 0 (Maxwellian start)
    da2 = sum(wk * spl[k][0](lt) for k, wk in ((j - 1, 1 - w), (j, w))) * ramp
    dlu = sum(wk * spl[k][1](lt) for k, wk in ((j - 1, 1 - w), (j, w))) * ramp
    a2, temp = ev.a2 + da2, ev.u * np.exp(dlu) * truth["initial_temperature"]
    te = sbc.T_REL_ERR * temp
    n = sbc.TIMES.size
    return Observations(time=sbc.TIMES, a2=a2 + a2_err * rng.standard_normal(n),
                        a2_err=np.full(n, a2_err),
                        temperature=temp + te * rng.standard_normal(n), temperature_err=te,
                        time_unit="d", temperature_unit="m2 / s2")


def run(path: Path, n: int, seed: int, deltas: list[float] | None, fast: bool = True,
        choices: tuple[str, ...] = ("ignore", "include"), a2_err: float = sbc.A2_ERR,
        draw_delta: bool = False, smoothed: bool = True) -> dict:
    """Fit every data set with and without the model's error; coverage per choice.

    ``fast``: the short sampler budget of ``sbc.py --fast`` (most fits stop at its cap);
    else the production convergence rules."""
    from granular_dating.fitting import fit

    if draw_delta:
        res = residuals(path, smoothed)
        data = [(BINS[int(np.searchsorted(BINS[1:], x[0]["delta"]))], *x)
                for x in (drawn_dataset(i, seed, res, a2_err) for i in range(n))]
        use = sorted({x[0] for x in data})
    else:
        spl = curves(path)
        use = sorted(spl) if deltas is None else deltas
        data = [(d, *dataset(i, seed, d, spl[d], a2_err)) for d in use for i in range(n)]
    out: dict = {"runs_file": str(path), "deltas": "drawn from the prior" if draw_delta
                 else use, "per_delta": n, "a2_err": a2_err, "sampler": sbc.settings(fast),
                 "choices": {}}
    if draw_delta:
        out["deviation"] = "smoothed" if smoothed else "raw"
    for choice in choices:
        hits = {p: np.zeros((len(data), 2), bool) for p in PARAMS}
        quant = {p: [] for p in PARAMS}
        c0, warned, converged = time.process_time(), 0, 0
        for j, (_d, truth, obs) in enumerate(data):
            res = fit(obs, priors(), model=sbc.MODEL[0], model_options=dict(sbc.MODEL[1]),
                      seed=seed + j, sampler=sbc.settings(fast), model_error=choice)
            warned += any(w.startswith("model ") for w in res.summary()["warnings"])
            converged += bool(res.summary()["convergence"]["converged"])
            for p in PARAMS:
                x = res.draws(p)
                q = np.quantile(x, [0.25, 0.75, 0.05, 0.95])
                hits[p][j] = (q[0] <= truth[p] <= q[1], q[2] <= truth[p] <= q[3])
                quant[p].append(float(np.mean(x < truth[p])))
        out["choices"][choice] = {
            "cpu_s": time.process_time() - c0, "fits_with_model_warning": warned,
            "converged": converged,
            "coverage": {p: {"50": float(hits[p][:, 0].mean()), "90": float(hits[p][:, 1].mean()),
                             "by_delta": {f"{d:g}": [float(hits[p][[k for k, x in
                                                                      enumerate(data)
                                                                      if x[0] == d], m].mean())
                                                     for m in (0, 1)] for d in use}}
                         for p in PARAMS},
            "posterior_quantile_of_truth": quant}
        print(choice, json.dumps(out["choices"][choice]["coverage"]), flush=True)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path,
                    default=ROOT / "granular_dating" / "data" / "boltzmann_floor.npz",
                    help="runs file of scripts/validation_floor.py (default: the shipped runs)")
    ap.add_argument("--n", type=int, default=12,
                    help="data sets per delta (with --draw-delta: in all)")
    ap.add_argument("--deltas", type=float, nargs="*", default=None)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "sbc_dsmc")
    ap.add_argument("--production", action="store_true",
                    help="the production convergence rules instead of the short budget")
    ap.add_argument("--choices", nargs="+", default=["ignore", "include"],
                    choices=["ignore", "include"])
    ap.add_argument("--a2-error", type=float, default=sbc.A2_ERR,
                    help="the observations' a2 error (default that of scripts/sbc.py)")
    ap.add_argument("--draw-delta", action="store_true",
                    help="draw delta from the prior too (--n data sets in all): observations "
                         "of the model plus the simulation's deviation from it, linear in "
                         "delta between the simulated values; an SBC of both parameters")
    ap.add_argument("--raw-deviation", action="store_true",
                    help="with --draw-delta: the simulation's deviation record by record, "
                         "its own noise included (default: smoothed as the certification "
                         "smooths it)")
    a = ap.parse_args(argv)
    res = run(a.runs, a.n, a.seed, a.deltas, fast=not a.production, choices=tuple(a.choices),
              a2_err=a.a2_error, draw_delta=a.draw_delta, smoothed=not a.raw_deviation)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "coverage.json").write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
