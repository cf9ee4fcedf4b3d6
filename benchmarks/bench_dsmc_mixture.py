"""Benchmark of the mixture DSMC kernel against the monodisperse kernel, in one run.

Run: ``.venv/bin/python benchmarks/bench_dsmc_mixture.py [--n 100000] [--collisions 2e7]``.
Measures the compiled kernels only (compilation, the initial sample and the restitution table
excluded), in collisions per CPU second of this process (best of ``--repeats``), for the
constant and the exact (tabulated, ``delta = 0.1``) restitution law, for the monodisperse
kernel and for mixtures of K = 1, 2, 3 and 5 classes (radii ``2^k``, number fractions
``~ R^-2.5``; K = 2 equal numbers), and prints one JSON line per case with the ratio
``mixture / monodisperse`` of the same law and ``N``.  Target: ratio ~ 1.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from granular_dating.physics import restitution
from granular_dating.simulation import mixture as mix
from granular_dating.simulation import monodisperse as mono

#: Mixtures benchmarked: name -> (radii, fractions).
CASES: dict[str, tuple[list[float], list[float]]] = {
    "K1": ([1.0], [1.0]),
    "K2_equal": ([1.0, 2.0], [0.5, 0.5]),
    "K3_q2.5": ([1.0, 2.0, 4.0], [0.8234, 0.1456, 0.0310]),
    "K5_q2.5": ([1.0, 2.0, 4.0, 8.0, 16.0], [0.8234, 0.1456, 0.0257, 0.00455, 0.00080]),
}


def _cpu_rate(step, repeats: int) -> tuple[float, float]:
    """Best collisions per CPU second of ``step() -> (accepted, candidates)``."""
    best, ratio = 0.0, 0.0
    for _ in range(repeats):
        c0 = time.process_time()
        acc, cand = step()
        cpu = time.process_time() - c0
        if acc / cpu > best:
            best, ratio = acc / cpu, cand / acc
    return best, ratio


def bench_mono(n: int, collisions: float, law: str, repeats: int) -> dict:
    """The monodisperse kernel (as ``benchmarks/bench_dsmc.py``)."""
    v0 = mono.maxwellian_sample(n, np.random.default_rng(0))
    if law == "constant":
        args = (0, 0.8, np.ones(2), 0, 52 - mono.TABLE_BITS, 0.0)
    else:
        table, i_lo, shift = mono._eps_table(restitution.get("exact"), 0.1, 40.0)
        args = (1, 1.0, table, i_lo, shift, 0.0)
    rng = np.random.SeedSequence(1).generate_state(4, dtype=np.uint64)
    mono._advance(v0.copy(), 0.0, 1e-3, 10**9, rng, *args)  # compile / load the cache
    t_end = 2.0 * collisions / n

    def step():
        _, acc, cand, _ = mono._advance(v0.copy(), 0.0, t_end, 10**12, rng, *args)
        return acc, cand

    rate, cpc = _cpu_rate(step, repeats)
    return {"kernel": "monodisperse", "n_particles": n, "law": law,
            "collisions_per_cpu_s": rate, "candidates_per_collision": cpc}


def bench_mixture(n: int, collisions: float, law: str, case: str, repeats: int) -> dict:
    """The mixture kernel for the mixture ``case`` of :data:`CASES`."""
    radii, fractions = (np.asarray(a) for a in CASES[case])
    counts = mix._class_counts(n, fractions / fractions.sum())
    masses = radii**3
    temps = np.ones(radii.size)
    eps = np.full((radii.size, radii.size), 0.8)
    pairs, _ = mix._pair_tables(radii, counts, temps, eps)
    off = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    v0 = mix._initial_state(counts, masses, temps, np.random.SeedSequence(0))
    if law == "constant":
        tab = (0, np.ones(2), 0, 52 - mono.TABLE_BITS)
    else:
        # pair speeds c_ab g_n stay below 40 here (c_ab <= 1, near T0): no clamping
        tab = (1, *mono._eps_table(restitution.get("exact"), 0.1, 40.0))
    kargs = (pairs["pa"], pairs["pb"], pairs["weight"], pairs["rate"], pairs["cfac"],
             pairs["eps"], pairs["fi"], pairs["fj"])
    rng = np.random.SeedSequence(1).generate_state(4, dtype=np.uint64)
    hits = np.zeros(radii.size, dtype=np.int64)
    mix._advance_mixture(v0.copy(), off, *kargs, 0.0, 1e-3, 10**9, rng, tab[0], *tab[1:],
                         0.0, hits)  # compile / load the cache
    t_end = 2.0 * collisions / n

    def step():
        _, acc, cand, _ = mix._advance_mixture(v0.copy(), off, *kargs, 0.0, t_end, 10**12, rng,
                                               tab[0], *tab[1:], 0.0, hits)
        return acc, cand

    rate, cpc = _cpu_rate(step, repeats)
    return {"kernel": "mixture", "case": case, "n_particles": n, "law": law,
            "collisions_per_cpu_s": rate, "candidates_per_collision": cpc}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[100_000])
    ap.add_argument("--collisions", type=float, default=2e7)
    ap.add_argument("--laws", nargs="+", default=["constant", "exact"])
    ap.add_argument("--cases", nargs="+", default=list(CASES))
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    for n in a.n:
        for law in a.laws:
            ref = bench_mono(n, a.collisions, law, a.repeats)
            print(json.dumps(ref))
            for case in a.cases:
                row = bench_mixture(n, a.collisions, law, case, a.repeats)
                row["ratio_to_monodisperse"] = (row["collisions_per_cpu_s"]
                                                / ref["collisions_per_cpu_s"])
                print(json.dumps(row))


if __name__ == "__main__":
    main()
