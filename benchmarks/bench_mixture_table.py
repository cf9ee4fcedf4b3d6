"""Cost of the polydisperse fit's table: the compiled interpolation against numpy.

Run: ``.venv/bin/python benchmarks/bench_mixture_table.py [--walkers 32] [--rows 40]``.

Times, in one run on one machine, one call of
:meth:`granular_dating.kinetics.mixture_table.MixtureTable.evaluate` (the compiled kernel)
and of :meth:`~granular_dating.kinetics.mixture_table.MixtureTable.evaluate_numpy` (the numpy
tensor-product interpolation it replaced) for ``--walkers`` walkers and ``--rows`` rows, on a
table of the shape a four-class fit with the default priors builds (44 ``ln delta`` nodes, 13
``q`` nodes, 321 times; values random: the cost does not depend on them), and the class-0
curve's value and inverse of the polydisperse ridge variables; the best of ``--repeats``.
Checks that both interpolations agree to rounding.  Prints one JSON line per row.
"""

from __future__ import annotations

import argparse
import json
import math
import platform

import numpy as np
from bench_mixture_forward import _best  # the timing rule of the benchmarks

from granular_dating.kinetics.mixture_table import N_X, S_MAX, MixtureTable


def table(K: int = 4, nd: int = 44, n_p: int = 13, seed: int = 0) -> MixtureTable:
    """A table of the production shape with smooth random values (``ln u`` falling)."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, math.log1p(S_MAX), N_X)
    slope = rng.uniform(0.5, 2.0, (nd, n_p, K, 1))
    return MixtureTable(ln_delta=np.linspace(math.log(1e-4), math.log(0.3), nd),
                        p=np.linspace(1.5, 5.5, n_p), x_max=float(x[-1]),
                        ln_u=-slope * x, a2=rng.normal(0, 0.01, (nd, n_p, K, N_X)))


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--walkers", type=int, default=32)
    ap.add_argument("--rows", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args(argv)
    tab = table()
    rng = np.random.default_rng(1)
    W, R = a.walkers, a.rows
    d = np.exp(rng.uniform(math.log(2e-4), math.log(0.25), W))
    q = rng.uniform(2.0, 5.0, W)
    tau = 10 ** rng.uniform(-3, 5, (W, R))
    klass = np.arange(R) % tab.K
    got, want = tab.evaluate(tau, klass, d, q), tab.evaluate_numpy(tau, klass, d, q)
    agree = float(np.max(np.abs(np.log(got[0] / want[0]))))
    t_c = _best(lambda: tab.evaluate(tau, klass, d, q), a.repeats)
    t_n = _best(lambda: tab.evaluate_numpy(tau, klass, d, q), a.repeats)
    lu, _ = tab.class_log_u(tau[:, 0], d, q)
    t_v = _best(lambda: tab.class_log_u(tau[:, 0], d, q), a.repeats)
    t_i = _best(lambda: tab.invert_class_log_u(lu, d, q), a.repeats)
    rows = [{"machine": platform.platform(), "python": platform.python_version()},
            {"walkers": W, "rows": R, "classes": tab.K, "evaluate_compiled_ms": 1e3 * t_c,
             "evaluate_numpy_ms": 1e3 * t_n, "ratio_numpy_over_compiled": t_n / t_c,
             "max_abs_ln_u_difference": agree},
            {"walkers": W, "class_log_u_ms": 1e3 * t_v, "invert_class_log_u_ms": 1e3 * t_i}]
    for r in rows:
        print(json.dumps(r))
    return rows


if __name__ == "__main__":
    main()
