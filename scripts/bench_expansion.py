"""Speed of a fit of an expanding cloud with ``t_e`` sampled: the expanding table against the
ODE solved at every step, side by side in one run (the numbers of docs/performance.md).

The injected cloud of ``tests/test_freezeout.py`` (``delta = 0.1``, ``tau_c(0) = 1 d``,
``t_e = 30 d``, impact at ``-0.5 d``; 21 epochs of ``a2`` and ``T``), ``t_e`` loguniform on
``[3, 300] d``.  Measured, in this order:

1. one log-posterior evaluation of 32 walkers drawn from the prior (best of ``--repeats``),
   through the table and solved directly (``model_options={"accelerate": False}``);
2. the same fit (seed, sampler settings with ``--max-steps``) through the table and solved
   directly, wall and CPU time, and the posterior medians of both;
3. the table's true error on a fresh random sample (``expansion_table.measure_error``)
   against its stated bound.

Usage::

    python scripts/bench_expansion.py                 # -> bench-expansion-out/
    python scripts/bench_expansion.py --max-steps 200 --out DIR
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import astropy.units as u
import numpy as np


def case():
    """The injected expanding cloud and its priors (t_e sampled)."""
    from granular_dating.inference.priors import LogUniform, PriorSet, Uniform
    from granular_dating.kinetics import evolve
    from granular_dating.observations import Observations

    truth = {"impact_time": -0.5, "delta": 0.1, "tau_c0": 1.0, "initial_temperature": 4.0,
             "expansion_time": 30.0}
    t = np.linspace(0.0, 20.0, 21)
    s = (t - truth["impact_time"]) / truth["tau_c0"]
    ev = evolve(s, truth["delta"], model="boltzmann", expansion_time=30.0)
    rng = np.random.default_rng(1)
    a2_err = np.full(t.size, 5e-4)
    temp = ev.u * truth["initial_temperature"]
    obs = Observations(time=t, a2=ev.a2 + a2_err * rng.standard_normal(t.size), a2_err=a2_err,
                       temperature=temp * (1 + 0.01 * rng.standard_normal(t.size)),
                       temperature_err=0.01 * temp, time_unit="d", temperature_unit="m2 / s2")
    priors = PriorSet({
        "impact_time": Uniform(-5.0, 0.0, unit="d", name="impact_time"),
        "delta": LogUniform(1e-3, 0.3, unit="", name="delta"),
        "tau_c0": LogUniform(0.1, 10.0, unit="d", name="tau_c0"),
        "initial_temperature": LogUniform(0.5, 50.0, unit="m2 / s2",
                                          name="initial_temperature"),
        "expansion_time": LogUniform(3.0, 300.0, unit="d", name="expansion_time"),
    })
    return obs, priors, truth


def _timed(fn):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("bench-expansion-out"))
    ap.add_argument("--max-steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    from granular_dating.fitting import fit
    from granular_dating.inference.sampling import build_logpost
    from granular_dating.kinetics import expansion_table

    obs, priors, truth = case()
    (tab, build_wall, build_cpu) = _timed(lambda: expansion_table.load("boltzmann"))
    fast, _, *_ = build_logpost(obs, priors)
    slow, _, *_ = build_logpost(obs, priors, model_options={"accelerate": False})
    theta = fast.space.sample_prior(np.random.default_rng(0), 32)
    fast(theta)  # compile
    per_eval = {}
    for label, lp in (("table", fast), ("direct", slow)):
        per_eval[label] = min(_timed(lambda lp=lp: lp(theta))[1] for _ in range(args.repeats))
    settings = {"nwalkers": 24, "max_steps": args.max_steps, "check_every": 100,
                "n_prior_draws": 200, "n_starts": 3, "evidence_draws": 300, "progress": False}
    fits = {}
    for label, opts in (("table", None), ("direct", {"accelerate": False})):
        res, wall, cpu = _timed(lambda opts=opts: fit(obs, priors, seed=4, sampler=settings,
                                                      model_options=opts))
        s = res.summary()
        fits[label] = {"wall_s": wall, "cpu_s": cpu, "method": s["model_info"]["method"],
                       "medians": {n: s["parameters"][n]["median"] for n in truth},
                       "q05": {n: s["parameters"][n]["q05"] for n in truth},
                       "q95": {n: s["parameters"][n]["q95"] for n in truth}}
    e_a2, e_u = expansion_table.measure_error("boltzmann", seed=20261216)
    out = {"log_posterior_32_walkers_s": per_eval,
           "log_posterior_ratio": per_eval["direct"] / per_eval["table"],
           "fit": fits, "fit_wall_ratio": fits["direct"]["wall_s"] / fits["table"]["wall_s"],
           "fit_cpu_ratio": fits["direct"]["cpu_s"] / fits["table"]["cpu_s"],
           "table_load_s": {"wall": build_wall, "cpu": build_cpu},
           "table_stated": {"a2": tab.info.max_abs_a2_error, "u": tab.info.max_rel_u_error},
           "table_fresh_sample": {"a2": e_a2, "u": e_u}, "truth": truth,
           "max_steps": args.max_steps, "t_e_unit": str(u.d)}
    (args.out / "bench_expansion.json").write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
