"""Benchmark of the DSMC collision kernel: collisions per second on one core.

Run: ``.venv/bin/python benchmarks/bench_dsmc.py [--n 20000 100000] [--collisions 2e7]``.
Measures the compiled kernel only (compilation and the initial sample excluded; rates per
CPU second of this process, so that other load on a shared machine does not count, and per
wall second), for the
constant and the exact (tabulated) restitution law, and for the law objects of
``granular_dating.physics.laws`` (``"power"``: the Bridges ice law at theta0 = 10, table
trimmed at its kink as ``simulate(law=...)`` builds it; ``"exponential"``: eps0 = 0.9 at
theta0 = 0.3), and prints one JSON line per case.
Target: >= 1e7 collisions/s on one core.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from granular_dating.simulation import monodisperse as dsmc

#: Modes that tabulate a law object (the rest: ``"constant"``, ``"exact"``).
LAW_MODES: tuple[str, ...] = ("power", "exponential")


def bench(n: int, collisions: float, mode: str, repeats: int = 3) -> dict:
    """Best-of-``repeats`` collision rate of the kernel for ``n`` particles."""
    v0 = np.random.default_rng(0).standard_normal((n, 3))
    v0 -= v0.mean(axis=0)
    if mode == "constant":
        args = (0, 0.8, np.ones(2), 0, 42, 0.0)
    elif mode in LAW_MODES:
        from astropy import units as u

        from granular_dating.physics import laws

        law, theta0 = {"power": (laws.bridges1984_frost(), 10.0),
                       "exponential": (laws.Exponential(0.9, 1.0 * u.cm / u.s), 0.3)}[mode]
        delta = (theta0 / 2.0**0.5) ** 0.2
        table, i_lo, shift = dsmc._eps_table(law.restitution(), delta, 40.0, trim=True)
        args = (1, 1.0, table, i_lo, shift, 0.0)
    else:
        from granular_dating.physics import restitution

        table, i_lo, shift = dsmc._eps_table(restitution.get("exact"), 0.1, 40.0)
        args = (1, 1.0, table, i_lo, shift, 0.0)  # s_e = 0: fixed volume
    rng = np.random.SeedSequence(1).generate_state(4, dtype=np.uint64)
    dsmc._advance(v0.copy(), 0.0, 1e-3, 10**9, rng, *args)  # compile / load the cache
    t_end = 2.0 * collisions / n  # ~ collisions while T stays near T0 (eps mild)
    best = best_wall = cand_ratio = 0.0
    for _ in range(repeats):
        v = v0.copy()
        t0, c0 = time.perf_counter(), time.process_time()
        _, acc, cand, _ = dsmc._advance(v, 0.0, t_end, 10**12, rng, *args)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        if acc / cpu > best:
            best, best_wall, cand_ratio = acc / cpu, acc / wall, cand / acc
    return {"n_particles": n, "law": mode, "collisions_per_cpu_s": best,
            "collisions_per_wall_s": best_wall, "candidates_per_collision": cand_ratio}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[20_000, 100_000])
    ap.add_argument("--collisions", type=float, default=2e7)
    ap.add_argument("--modes", nargs="+", default=["constant", "exact", *LAW_MODES])
    a = ap.parse_args()
    for n in a.n:
        for mode in a.modes:
            print(json.dumps(bench(n, a.collisions, mode)))


if __name__ == "__main__":
    main()
