"""Simulation-based calibration (Talts et al. 2018, arXiv:1804.06788) of the dating fit.

For each of N datasets: draw the parameters from the prior, simulate observations with the
forward model and Gaussian noise, fit them, and record the rank of the true value of every
parameter among L posterior draws (thinned to be nearly independent).  A calibrated fit gives
uniform ranks and 50 % / 90 % central intervals that contain the truth 50 % / 90 % of the time.

Two setups:

* the narrow priors of :func:`priors` on one clock (the original calibration);
* ``--default-priors``: the package's *default* priors (:func:`granular_dating.inference.priors.
  default_priors`: impact time over 1000 windows, ``tau_c0`` over 7 decades, ``delta`` over
  3.5 decades; only ``T0`` gets the fixed prior of :func:`priors`, since its default scales
  with the data), each dataset on a clock shifted by a random offset, alternately table
  observations (``a2``, ``T`` with errors) and raw velocity samples of individual grains
  (:func:`granular_dating.observations.from_samples`).  The fits run through
  :func:`granular_dating.fitting.fit_many` on a process pool; the numbers of fits that
  converged, that re-seeded stuck walkers and that hit the step cap are recorded.

Usage::

    python scripts/sbc.py --n 200 --workers 2 --docs                  # the documented run
    python scripts/sbc.py --n 30 --fast                               # the test-suite size
    python scripts/sbc.py --n 60 --default-priors --workers 2 --out sbc_default

Writes ``sbc_ranks.png``, ``sbc_coverage.json`` (and prints a table) into ``--out`` (default
``sbc-out/``); ``--docs`` writes them into ``docs/figures/`` instead, for ``docs/sbc.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")  # tiny linear algebra: threads only cost (granular_dating.cli)

import numpy as np  # noqa: E402

from granular_dating.inference.priors import LogUniform, PriorSet, Uniform  # noqa: E402
from granular_dating.kinetics import evolve  # noqa: E402
from granular_dating.observations import Observations  # noqa: E402

PARAMS = ("impact_time", "delta", "tau_c0", "initial_temperature")
TIMES = np.array([0.0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 3.0])  # days
A2_ERR = 1e-3
T_REL_ERR = 0.02


def priors() -> PriorSet:
    """The SBC prior (also the fit's prior: SBC needs them equal)."""
    return PriorSet({
        "impact_time": Uniform(-1.0, 0.0, unit="d", name="impact_time"),
        "delta": LogUniform(0.01, 0.2, unit="", name="delta"),
        "tau_c0": LogUniform(0.02, 0.2, unit="d", name="tau_c0"),
        "initial_temperature": LogUniform(1.0, 10.0, unit="m2 / s2",
                                          name="initial_temperature"),
    })


#: Forward model of the simulations and of the fits (SBC needs them equal): the fast table of
#: the dating model.
MODEL: tuple[str, dict] = ("table", {"base": "boltzmann"})


def dataset(i: int, seed: int) -> tuple[dict, Observations]:
    """Truth drawn from the prior and noisy observations of :data:`MODEL`."""
    rng = np.random.default_rng([seed, i])
    truth = {k: float(p.sample(rng)) for k, p in priors().items()}
    tau = (TIMES - truth["impact_time"]) / truth["tau_c0"]
    ev = evolve(tau, truth["delta"], MODEL[0], **MODEL[1])
    T = ev.u * truth["initial_temperature"]
    te = T_REL_ERR * T  # errors known (fixed by the truth), data noisy
    obs = Observations(time=TIMES, a2=ev.a2 + A2_ERR * rng.standard_normal(TIMES.size),
                       a2_err=np.full(TIMES.size, A2_ERR),
                       temperature=T + te * rng.standard_normal(TIMES.size),
                       temperature_err=te, time_unit="d", temperature_unit="m2 / s2")
    return truth, obs


#: Largest clock offset of the default-prior setup (days): the first epoch is anywhere in
#: [-OFFSET_MAX, OFFSET_MAX] on the observer's clock.
OFFSET_MAX: float = 500.0

#: Grains per epoch of the raw-sample observations.
N_GRAINS: int = 4000


def default_prior_dataset(i: int, seed: int) -> tuple[dict, Observations, PriorSet]:
    """A truth from the default priors, its observations on a shifted clock, and the priors.

    Even ``i``: table observations (``a2`` error :data:`A2_ERR`, ``T`` error
    :data:`T_REL_ERR`); odd ``i``: :data:`N_GRAINS` raw 3-D velocities per epoch.
    """
    from granular_dating.inference.priors import default_priors
    from granular_dating.observations import from_samples, sample_velocities

    rng = np.random.default_rng([seed, i, 1])
    times = TIMES + rng.uniform(-OFFSET_MAX, OFFSET_MAX)
    t0_prior = priors()["initial_temperature"]
    nan = np.full(times.size, np.nan)
    stub = Observations(time=times, a2=np.zeros(times.size), a2_err=np.ones(times.size),
                        temperature=nan, temperature_err=nan, time_unit="d",
                        temperature_unit="m2 / s2")
    pri = default_priors(stub, has_number_density=False).with_prior(t0_prior)
    truth = {k: float(p.sample(rng)) for k, p in pri.items()}
    tau = (times - truth["impact_time"]) / truth["tau_c0"]
    ev = evolve(tau, truth["delta"], MODEL[0], **MODEL[1])
    T = ev.u * truth["initial_temperature"]
    if i % 2 == 0:
        te = T_REL_ERR * T
        obs = Observations(time=times, a2=ev.a2 + A2_ERR * rng.standard_normal(times.size),
                           a2_err=np.full(times.size, A2_ERR),
                           temperature=T + te * rng.standard_normal(times.size),
                           temperature_err=te, time_unit="d", temperature_unit="m2 / s2")
    else:
        samples = [sample_velocities(N_GRAINS, float(a), float(t), "3d", rng)
                   for a, t in zip(ev.a2, T, strict=True)]
        obs = from_samples(times, samples, kind="3d", time_unit="d", velocity_unit="m / s",
                           temperature_unit="m2 / s2")
    return truth, obs, pri


def settings(fast: bool) -> dict:
    """Sampler settings: the production rule, or a short fixed budget."""
    if fast:
        return {"nwalkers": 16, "max_steps": 600, "check_every": 200, "n_prior_draws": 200,
                "n_starts": 4, "n_tau": 10.0, "tau_rtol": 0.5, "rhat_max": 1.1,
                "ess_min": 200.0, "evidence_draws": 1000, "progress": False}
    return {"progress": False}  # the production convergence rules (docs/dating.md)


def _timed_fit(task: dict) -> tuple[object, float]:
    """One fit and its wall time (s); top level, so that process pools can pickle it."""
    import time

    from granular_dating.fitting import fit

    task = dict(task)
    t0 = time.perf_counter()
    res = fit(task.pop("observations"), **task)
    return res, time.perf_counter() - t0


def fit_stats(results: list, times: list[float], max_steps: int) -> dict:
    """Fits that converged, that re-seeded stuck walkers, that hit the step cap; wall times."""
    conv = [r.summary()["convergence"] for r in results]
    cap = [any(m["steps"] >= max_steps and not m["converged"] for m in c["modes"])
           for c in conv]
    steps = [sum(m["steps"] for m in c["modes"]) for c in conv]
    return {"fits": len(results), "converged": int(sum(c["converged"] for c in conv)),
            "repaired_fits": int(sum(c["repaired_walkers"] > 0 for c in conv)),
            "repaired_walkers": int(sum(c["repaired_walkers"] for c in conv)),
            "hit_cap": int(sum(cap)),
            "steps_median": float(np.median(steps)), "steps_max": int(np.max(steps)),
            "multimodal_fits": int(sum(len(c["modes"]) > 1 for c in conv)),
            "time_median_s": float(np.median(times)) if np.all(np.isfinite(times)) else None,
            "time_max_s": float(np.max(times)) if np.all(np.isfinite(times)) else None}


def ranks(n: int, *, seed: int = 0, fast: bool = True, workers: int | None = None,
          n_rank: int = 99, default_priors: bool = False, stats: dict | None = None
          ) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    """Ranks (N, P) in 0..n_rank, coverage flags (N, P, 2) for 50/90 %, and the truths.

    ``default_priors``: the setup of :func:`default_prior_dataset`.  ``stats``, when given,
    is filled with :func:`fit_stats`.
    """
    from concurrent.futures import ProcessPoolExecutor

    if default_priors:
        data = [default_prior_dataset(i, seed) for i in range(n)]
        # only T0's prior is given: the others take the fit's documented defaults
        tasks = [{"observations": obs, "priors": {"initial_temperature":
                                                  pri["initial_temperature"]},
                  "model": MODEL[0], "model_options": dict(MODEL[1]), "seed": seed + i,
                  "sampler": settings(fast)} for i, (_, obs, pri) in enumerate(data)]
    else:
        data = [(*dataset(i, seed), priors()) for i in range(n)]
        tasks = [{"observations": obs, "priors": priors(), "model": MODEL[0],
                  "model_options": dict(MODEL[1]), "seed": seed + i, "sampler": settings(fast)}
                 for i, (_, obs, _) in enumerate(data)]
    import time

    executor = ProcessPoolExecutor(workers) if workers and workers > 1 else None
    wall = time.perf_counter()
    if executor is None:
        out = [_timed_fit(t) for t in tasks]
    else:
        with executor:
            from granular_dating.fitting import fit_many

            # fit_many keeps the order (the per-fit times are then not measured)
            results = fit_many(tasks, executor=executor)
            out = [(r, float("nan")) for r in results]
    results = [r for r, _ in out]
    if stats is not None:
        cap = int(settings(fast).get("max_steps", 20000))
        wall = time.perf_counter() - wall
        stats.update(fit_stats(results, [t for _, t in out], cap), wall_s=wall,
                     workers=workers or 1, wall_per_fit_s=wall * (workers or 1) / n)
    r = np.zeros((n, len(PARAMS)), dtype=int)
    cov = np.zeros((n, len(PARAMS), 2), dtype=bool)
    for i, (res, (truth, _, _)) in enumerate(zip(results, data, strict=True)):
        for j, p in enumerate(PARAMS):
            x = res.draws(p)
            pick = x[np.linspace(0, x.size - 1, n_rank).astype(int)]  # thinned, spread draws
            r[i, j] = int(np.sum(pick < truth[p]))
            q = np.quantile(x, [0.25, 0.75, 0.05, 0.95])
            cov[i, j, 0] = q[0] <= truth[p] <= q[1]
            cov[i, j, 1] = q[2] <= truth[p] <= q[3]
    return r, cov, [d[0] for d in data]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--fast", action="store_true")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default="sbc-out", help="output directory (default sbc-out)")
    ap.add_argument("--docs", action="store_true",
                    help="write into docs/figures/ (the figures and numbers of docs/sbc.md)")
    ap.add_argument("--default-priors", action="store_true",
                    help="default priors, shifted clocks, table and raw-sample observations")
    args = ap.parse_args(argv)
    stats: dict = {}
    r, cov, _ = ranks(args.n, seed=args.seed, fast=args.fast, workers=args.workers,
                      default_priors=args.default_priors, stats=stats)
    print(json.dumps(stats))
    from scipy.stats import binom, chisquare

    out = Path(__file__).resolve().parents[1] / "docs" / "figures" if args.docs else Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    nb = 10
    table = {}
    for j, p in enumerate(PARAMS):
        h = np.histogram(r[:, j], bins=nb, range=(0, 100))[0]
        chi2 = chisquare(h).pvalue
        table[p] = {"coverage50": float(cov[:, j, 0].mean()),
                    "coverage90": float(cov[:, j, 1].mean()), "rank_chi2_p": float(chi2),
                    "histogram": h.tolist()}
        print(f"{p:22s} 50%: {cov[:, j, 0].mean():.2f}  90%: {cov[:, j, 1].mean():.2f}  "
              f"rank chi2 p={chi2:.3f}")
    (out / "sbc_coverage.json").write_text(json.dumps(
        {"n": args.n, "fast": args.fast, "default_priors": args.default_priors,
         "fits": stats, "parameters": table}, indent=2))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(PARAMS), figsize=(3 * len(PARAMS), 2.6))
    for ax, (j, p) in zip(axes, enumerate(PARAMS), strict=True):
        ax.hist(r[:, j], bins=nb, range=(0, 100), color="C0", alpha=0.8)
        e = args.n / nb
        ax.axhspan(*binom(args.n, 1 / nb).ppf([0.005, 0.995]), color="0.8", zorder=0)
        ax.axhline(e, color="k", lw=0.8)
        ax.set_title(p, fontsize=9)
        ax.set_xlabel("rank of truth (of 99)")
    fig.suptitle(f"SBC, {args.n} datasets (grey: 99 % band of a uniform histogram)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "sbc_ranks.png", dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main())
