"""Benchmark: a fit with a restitution law against today's viscoelastic fit, in one run.

Run: ``.venv/bin/python benchmarks/bench_law_fit.py [--seed 2026]``.  Both fits are of the
demo's size (``granular-dating demo``: its epochs, its noise model of 1e6 grains per epoch,
its sampler settings): the demo campaign itself (viscoelastic, ``"auto"``), and the same
epochs of a cloud with the frost-ice power law of Bridges, Hatzes & Lin (1984)
(``sqrt(T0) = 1.5 v_c``), fitted with that law (fixed scale, through the law's table), once
more with its scale sampled.  The tables are loaded (built if missing) before the clock
starts; their build time is reported apart.  Prints one JSON line: wall and CPU seconds of
each fit, its sampler steps and the wall time per step (the cost of the likelihood, apart
from how many steps the posterior needs), and their ratios to the viscoelastic fit.
"""

from __future__ import annotations

import argparse
import json
import time

from granular_dating.cli import single_threaded_blas

single_threaded_blas()  # as the command line runs fits: set before numpy loads

import astropy.units as u  # noqa: E402
import numpy as np  # noqa: E402

from granular_dating.apps import demo  # noqa: E402
from granular_dating.fitting import fit  # noqa: E402
from granular_dating.inference.priors import LogUniform  # noqa: E402
from granular_dating.kinetics import evolve, table  # noqa: E402
from granular_dating.observations import Observations, sonine_covariance  # noqa: E402
from granular_dating.physics import laws  # noqa: E402


def power_law_campaign(seed: int) -> Observations:
    """The demo's epochs and noise model for a cloud of the frost-ice law
    (``sqrt(T0) = 1.5 v_c``, ``tau_c(0) = 3 d``, impact 3 d before the first epoch)."""
    law = laws.bridges1984_frost()
    t = demo.epochs()
    t0 = (1.5 * 0.077) ** 2  # mm2/s2
    ev = evolve((t + 3.0) / 3.0, law.delta(t0 * u.mm**2 / u.s**2), "closure3",
                restitution=law.restitution())
    temp = ev.u * t0
    cov = sonine_covariance(ev.a2, temp, demo.N_GRAINS, "3d")
    noise = np.random.default_rng(seed).standard_normal((2, t.size))
    return Observations(time=t, a2=ev.a2 + np.sqrt(cov[:, 0, 0]) * noise[0],
                        a2_err=np.sqrt(cov[:, 0, 0]),
                        temperature=temp + np.sqrt(cov[:, 1, 1]) * noise[1],
                        temperature_err=np.sqrt(cov[:, 1, 1]), time_unit=u.d,
                        temperature_unit=u.Unit("mm2 / s2"))


def _timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=demo.SEED)
    args = ap.parse_args()
    law = laws.bridges1984_frost()
    _, build_wall, _ = _timed(lambda: table.load("closure3", law))
    obs_v, _ = demo.campaign(args.seed)
    obs_p = power_law_campaign(args.seed)
    vc = law.scale.to_value(u.m / u.s)
    runs = {
        "viscoelastic": lambda: fit(obs_v, seed=args.seed, progress=False),
        "power_fixed": lambda: fit(obs_p, law=law, seed=args.seed, progress=False),
        "power_sampled": lambda: fit(obs_p, {"law_scale": LogUniform(vc / 10, vc * 10,
                                                                     unit="m / s")},
                                     law=law, seed=args.seed, progress=False),
    }
    fit(obs_v, seed=args.seed, progress=False, sampler={"max_steps": 100})  # warm-up (JIT)
    out: dict = {"epochs": int(obs_v.time.size), "law_table_load_s": round(build_wall, 2)}
    for name, fn in runs.items():
        res, wall, cpu = _timed(fn)
        s = res.summary()
        steps = sum(m["steps"] for m in s["convergence"]["modes"])
        out[name] = {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2), "steps": steps,
                     "ms_per_step": round(1e3 * wall / max(steps, 1), 3),
                     "model": s["model_info"]["label"],
                     "converged": bool(s["convergence"]["converged"])}
    for name in ("power_fixed", "power_sampled"):
        for key in ("wall_s", "ms_per_step"):
            out[name][f"{key}_ratio"] = round(out[name][key] / out["viscoelastic"][key], 2)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
