"""Simulation-based calibration of the polydisperse fit with data made by the mixture DSMC.

For each of N datasets: draw the impact time, ``delta`` (``delta_00``), ``tau_c0``, ``T0``
and the size index ``q`` from the prior of :func:`priors`; simulate the cloud of three size
classes (``R = 1, 2, 4`` m, number fractions of ``q`` by
:func:`granular_dating.cloud.sizes.power_law_fractions`) with the mixture DSMC
(:func:`granular_dating.simulation.simulate_mixture`, exact contact law,
:data:`N_PARTICLES` grains, one run); measure each class's ``T_k/m_k`` and ``a2_k`` at
:data:`TIMES` with the DSMC's own sampling noise plus independent Gaussian noise of
:data:`T_REL_ERR` (relative) and :data:`A2_ERR`, errors quoted as the two in quadrature;
fit them with the package's polydisperse fit (same priors); record the ranks and 50 %/90 %
coverage of the truths, the fits that converged and that hit the step cap, and the wall
times.  Unlike ``scripts/sbc.py`` the data are not made by the fit's model: the test covers
the mixture model's error against the Boltzmann equation too (``docs/mixtures.md``).

Usage::

    python scripts/sbc_mixture.py --n 12                 # the run of docs/sbc.md
    python scripts/sbc_mixture.py --n 4 --out sbc-mix    # a quick look

Writes ``sbc_mixture.json`` (and prints a table) into ``--out`` (default ``sbc-mixture-out/``).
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

from granular_dating.cloud.sizes import power_law_fractions  # noqa: E402
from granular_dating.inference.priors import LogUniform, PriorSet, Uniform  # noqa: E402
from granular_dating.observations.classes import ClassObservations  # noqa: E402

PARAMS = ("impact_time", "delta", "tau_c0", "initial_temperature", "size_index")
RADII_M = np.array([1.0, 2.0, 4.0])
TIMES = np.linspace(0.0, 3.0, 12)  # days
N_PARTICLES = 2_000_000
T_REL_ERR = 0.01
A2_ERR = 0.005


def priors() -> PriorSet:
    """The SBC prior, also the fits' prior."""
    return PriorSet({
        "impact_time": Uniform(-1.0, 0.0, unit="d", name="impact_time"),
        "delta": LogUniform(0.03, 0.3, unit="", name="delta"),
        "tau_c0": LogUniform(0.02, 0.2, unit="d", name="tau_c0"),
        "initial_temperature": LogUniform(5e-5, 2e-4, unit="m2 / s2",
                                          name="initial_temperature"),
        "size_index": Uniform(2.5, 4.5, unit="", name="size_index"),
    })


def dsmc_observations(truth: dict, *, times: np.ndarray = TIMES, radii_m: np.ndarray = RADII_M,
                      n_particles: int = N_PARTICLES, seed: int = 0,
                      t_rel_err: float = T_REL_ERR, a2_err: float | None = A2_ERR,
                      source: str = "dsmc") -> ClassObservations:
    """Per-class observations (days, m2/s2, m) of the mixture DSMC at ``truth``
    (``impact_time``, ``tau_c0`` in days; ``delta``; ``initial_temperature`` = ``T0/m_0`` in
    m2/s2; ``size_index`` = ``q``).  ``a2_err=None``: temperatures only.  ``source="model"``:
    the fit's own model (closure3) instead of the DSMC, no simulation noise."""
    from granular_dating.kinetics.mixture_table import mixture_forward
    from granular_dating.simulation import simulate_mixture

    rng = np.random.default_rng([seed, 17])
    rel = radii_m / radii_m[0]
    x = power_law_fractions(rel, truth["size_index"])
    s = (times - truth["impact_time"]) / truth["tau_c0"]
    if source == "dsmc":
        sim = simulate_mixture(n_particles, s, radii=rel, fractions=x, delta=truth["delta"],
                               seed=seed, progress=False)
        u, u_err, a2_true, a2_sim_err = sim.u, sim.u_err, sim.a2, sim.a2_err
    elif source == "model":  # the fit's model itself (closure3, solved directly)
        u, a2_true = mixture_forward(s, truth["delta"], rel, x)
        u_err, a2_sim_err = np.zeros_like(u), np.zeros_like(u)
    else:
        raise ValueError(f"source must be 'dsmc' or 'model', got {source!r}")
    per_mass = truth["initial_temperature"] / rel[:, None] ** 3
    T = u * per_mass
    t_err = np.hypot(u_err * per_mass, t_rel_err * T)
    T_obs = T * (1 + t_rel_err * rng.standard_normal(T.shape))
    if a2_err is None:
        a2 = a2e = np.full(T.shape, np.nan)
    else:
        a2e = np.hypot(a2_sim_err, a2_err)
        a2 = a2_true + a2_err * rng.standard_normal(T.shape)
    return ClassObservations(times, radii_m, a2, a2e, T_obs, t_err, "d", "m2 / s2", "m",
                             source=f"mixture DSMC, {n_particles} grains, seed {seed}")


def settings() -> dict:
    """The production convergence rules (docs/dating.md), no progress bar."""
    return {"progress": False}


def run(n: int, seed: int = 0, source: str = "dsmc") -> tuple[list[dict], dict]:
    """Rows (truth, intervals, ranks, convergence, time) and the fit statistics."""
    from granular_dating.fitting import fit

    pri = priors()
    rows, results, times = [], [], []
    for i in range(n):
        rng = np.random.default_rng([seed, i])
        truth = {k: float(p.sample(rng)) for k, p in pri.items()}
        obs = dsmc_observations(truth, seed=seed * 1000 + i, source=source)
        t0 = time.perf_counter()
        res = fit(obs, pri, seed=seed + i, sampler=settings())
        dt = time.perf_counter() - t0
        row = {"truth": truth, "time_s": dt,
               "converged": bool(res.summary()["convergence"]["converged"])}
        for p in PARAMS:
            x = res.draws(p)
            q = np.quantile(x, [0.05, 0.25, 0.75, 0.95])
            pick = x[np.linspace(0, x.size - 1, 99).astype(int)]
            row[p] = {"rank": int(np.sum(pick < truth[p])),
                      "in50": bool(q[1] <= truth[p] <= q[2]),
                      "in90": bool(q[0] <= truth[p] <= q[3])}
        rows.append(row)
        results.append(res)
        times.append(dt)
        print(f"{i}: {dt:.1f} s, converged {row['converged']}, "
              + ", ".join(f"{p} {'in' if row[p]['in90'] else 'OUT'}" for p in PARAMS),
              flush=True)
    here = Path(__file__).resolve().parent
    sys.path.insert(0, str(here))
    from sbc import fit_stats  # the monodisperse SBC's statistics of the fits

    stats = fit_stats(results, times, int(settings().get("max_steps", 20000)))
    return rows, stats


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="sbc-mixture-out", help="output directory")
    ap.add_argument("--source", default="dsmc", choices=("dsmc", "model"),
                    help="the data: the mixture DSMC (default) or the fit's model itself")
    args = ap.parse_args(argv)
    rows, stats = run(args.n, args.seed, args.source)
    table = {p: {"coverage50": float(np.mean([r[p]["in50"] for r in rows])),
                 "coverage90": float(np.mean([r[p]["in90"] for r in rows])),
                 "ranks": [r[p]["rank"] for r in rows]} for p in PARAMS}
    print(json.dumps(stats))
    for p, v in table.items():
        print(f"{p:22s} 50%: {v['coverage50']:.2f}  90%: {v['coverage90']:.2f}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "sbc_mixture.json").write_text(json.dumps(
        {"n": args.n, "seed": args.seed, "source": args.source, "n_particles": N_PARTICLES,
         "t_rel_err": T_REL_ERR, "a2_err": A2_ERR, "fits": stats, "parameters": table,
         "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
