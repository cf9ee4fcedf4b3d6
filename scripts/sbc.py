"""Simulation-based calibration (Talts et al. 2018, arXiv:1804.06788) of the dating fit.

For each of N datasets: draw the parameters from the prior, simulate observations with the
forward model and Gaussian noise, fit them, and record the rank of the true value of every
parameter among L posterior draws (thinned to be nearly independent).  A calibrated fit gives
uniform ranks and 50 % / 90 % central intervals that contain the truth 50 % / 90 % of the time.

Usage::

    python scripts/sbc.py --n 200 --out docs/figures --workers 2      # the full run
    python scripts/sbc.py --n 30 --fast                               # the test-suite size

Writes ``sbc_ranks.png``, ``sbc_coverage.json`` (and prints a table) into ``--out``.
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

from granular_dating.kinetics import evolve  # noqa: E402
from granular_dating.observations import Observations  # noqa: E402
from granular_dating.priors import LogUniform, PriorSet, Uniform  # noqa: E402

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


def settings(fast: bool) -> dict:
    """Sampler settings: the production rule, or a short fixed budget."""
    if fast:
        return {"nwalkers": 16, "max_steps": 600, "check_every": 200, "n_prior_draws": 200,
                "n_starts": 4, "n_tau": 10.0, "tau_rtol": 0.5, "rhat_max": 1.1,
                "ess_min": 200.0, "evidence_draws": 1000, "progress": False}
    return {"progress": False}  # the production convergence rules (docs/dating.md)


def ranks(n: int, *, seed: int = 0, fast: bool = True, workers: int | None = None,
          n_rank: int = 99) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    """Ranks (N, P) in 0..n_rank, coverage flags (N, P, 2) for 50/90 %, and the truths."""
    from concurrent.futures import ProcessPoolExecutor

    from granular_dating.sampling import fit_many

    data = [dataset(i, seed) for i in range(n)]
    tasks = [{"observations": obs, "priors": priors(), "model": MODEL[0],
              "model_options": dict(MODEL[1]), "seed": seed + i, "sampler": settings(fast)}
             for i, (_, obs) in enumerate(data)]
    executor = ProcessPoolExecutor(workers) if workers and workers > 1 else None
    if executor is None:
        from granular_dating.sampling import fit

        results = [fit(t.pop("observations"), **t) for t in tasks]
    else:
        with executor:
            results = fit_many(tasks, executor=executor)
    r = np.zeros((n, len(PARAMS)), dtype=int)
    cov = np.zeros((n, len(PARAMS), 2), dtype=bool)
    for i, (res, (truth, _)) in enumerate(zip(results, data, strict=True)):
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
    ap.add_argument("--out", default="docs/figures")
    args = ap.parse_args(argv)
    r, cov, _ = ranks(args.n, seed=args.seed, fast=args.fast, workers=args.workers)
    from scipy import stats

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    nb = 10
    table = {}
    for j, p in enumerate(PARAMS):
        h = np.histogram(r[:, j], bins=nb, range=(0, 100))[0]
        chi2 = stats.chisquare(h).pvalue
        table[p] = {"coverage50": float(cov[:, j, 0].mean()),
                    "coverage90": float(cov[:, j, 1].mean()), "rank_chi2_p": float(chi2),
                    "histogram": h.tolist()}
        print(f"{p:22s} 50%: {cov[:, j, 0].mean():.2f}  90%: {cov[:, j, 1].mean():.2f}  "
              f"rank chi2 p={chi2:.3f}")
    (out / "sbc_coverage.json").write_text(json.dumps({"n": args.n, "fast": args.fast,
                                                       "parameters": table}, indent=2))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(PARAMS), figsize=(3 * len(PARAMS), 2.6))
    for ax, (j, p) in zip(axes, enumerate(PARAMS), strict=True):
        ax.hist(r[:, j], bins=nb, range=(0, 100), color="C0", alpha=0.8)
        e = args.n / nb
        ax.axhspan(*stats.binom(args.n, 1 / nb).ppf([0.005, 0.995]), color="0.8", zorder=0)
        ax.axhline(e, color="k", lw=0.8)
        ax.set_title(p, fontsize=9)
        ax.set_xlabel("rank of truth (of 99)")
    fig.suptitle(f"SBC, {args.n} datasets (grey: 99 % band of a uniform histogram)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "sbc_ranks.png", dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main())
