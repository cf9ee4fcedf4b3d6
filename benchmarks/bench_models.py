"""Time per evolve() call and its error, for every forward model.

Usage::

    .venv/bin/python benchmarks/bench_models.py [--deltas 0.01,0.1,0.3] [--out FILE.json]

For each model and tolerance it prints the time per call on 50 log-spaced times up to
1e6 tau_c(0) and the maximum error against the same model at a tight tolerance (for ODE
models) or against "sonine2" at rtol=1e-12 (for "linear" and "table", which approximate it).
Ratios are measured in one run on one machine.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from granular_dating import evolve
from granular_dating.kinetics import MODELS


def _time(fn, min_time: float = 0.3) -> float:
    fn()  # warm up (imports, caches, compilation)
    n, t0 = 0, time.perf_counter()
    while True:
        fn()
        n += 1
        elapsed = time.perf_counter() - t0
        if elapsed > min_time:
            return elapsed / n


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--deltas", default="0.01,0.1,0.3")
    parser.add_argument("--out", default=None, help="write the results as JSON here")
    args = parser.parse_args(argv)
    deltas = [float(x) for x in args.deltas.split(",")]
    t = np.logspace(-2, 6, 50)
    runs: list[tuple[str, dict]] = [("linear", {}), ("haff", {"epsilon": 0.9})]
    runs += [("sonine2", {"rtol": r}) for r in (1e-6, 1e-8, 1e-10)]
    for name in ("closure", "closure3", "boltzmann", "table"):
        try:
            evolve([1.0], 0.1, name, accelerate=False)
        except (ImportError, ModuleNotFoundError, NotImplementedError):
            continue
        runs.append((name, {}))
    rows = []
    for delta in deltas:
        ref = evolve(t, delta, "sonine2", rtol=1e-12)
        for name, opts in runs:
            if name == "haff":
                err_a2 = err_u = float("nan")
            else:
                ev = evolve(t, delta, name, accelerate=False, **opts)
                own_ref = ref
                if name in ("closure", "closure3", "boltzmann"):
                    own_ref = evolve(t, delta, name, **({"rtol": 1e-11} if
                                     "rtol" in MODELS[name].options else {}))
                err_a2 = float(np.max(np.abs(ev.a2 - own_ref.a2)))
                err_u = float(np.max(np.abs(ev.u / own_ref.u - 1)))
            d = None if name == "haff" else delta
            cost = _time(lambda n=name, o=opts, d=d: evolve(t, d, n, accelerate=False, **o))
            rows.append(dict(model=name, options=opts, delta=delta, seconds_per_call=cost,
                             max_abs_a2_error=err_a2, max_rel_u_error=err_u))
            print(f"delta={delta:<5g} {name:<9} {json.dumps(opts):<18} "
                  f"{cost * 1e3:9.3f} ms/call  |da2|={err_a2:.2e}  |du/u|={err_u:.2e}")
    result = {"machine": platform.platform(), "processor": platform.processor(),
              "python": platform.python_version(), "rows": rows}
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(result, fh, indent=1)
    return result


if __name__ == "__main__":
    main()
