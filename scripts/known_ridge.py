"""The basalt-boulder ridge scene fitted with and without what the user knows of the grains.

The scene of ``docs/dating.md`` ("What the user knows") and ``tests/test_known.py``: basalt
boulders (``R = 1.5 m``, ``n = 2e-7 m-3``, 1-D dispersion 0.3 m/s, so ``T0 = 0.09 m2/s2``),
impact 11 d before the first of 31 epochs over 90 d, ``a2`` error 1e-3, ``T`` error 1 %,
data from ``Cloud.predict`` plus noise.  Each row is one ``granular_dating.fit`` with the
default priors and sampler, told more each time: nothing; ``R`` and ``n`` to 5 %; to 1 %;
``R``, ``n`` and ``A`` to 1 %.  Recorded per fit: the impact time's 90 % interval and
median, the share of draws in [-16.7, -9.1] d and before -30 d, the ``T0`` quantiles,
converged, steps, wall time and the dating verdict.

Usage::

    python scripts/known_ridge.py --out known_out [--noise-seed 1] [--seed 3]

Writes ``known_ridge.json`` into ``--out`` and prints a markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import astropy.units as u  # noqa: E402
import numpy as np  # noqa: E402

#: The rows: (label, fractional error of R and n or None, fractional error of A or None).
ROWS: tuple[tuple[str, float | None, float | None], ...] = (
    ("nothing (defaults)", None, None),
    ("R and n to 5 %, A with its preset error", 0.05, None),
    ("R and n to 1 %, A with its preset error", 0.01, None),
    ("R, n and A to 1 %", 0.01, 0.01),
)

RADIUS_M, DENSITY_M3, SPEED_MS = 1.5, 2e-7, 0.3


def observations(seed: int):
    """The scene's observations (noise drawn with ``seed``; a2's noise first, then T's)."""
    from granular_dating import Cloud
    from granular_dating.observations import Observations

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cloud = Cloud("basalt", RADIUS_M * u.m, DENSITY_M3 / u.m**3, (SPEED_MS * u.m / u.s) ** 2)
        t = np.linspace(0.0, 90.0, 31)
        a2, temp = cloud.predict((t + 11.0) * u.d)
    a2 = np.asarray(a2.value, dtype=float)
    temp = temp.to_value(u.m**2 / u.s**2)
    rng = np.random.default_rng(seed)
    te = 0.01 * temp
    return Observations(time=t, a2=a2 + 1e-3 * rng.standard_normal(t.size),
                        a2_err=np.full(t.size, 1e-3),
                        temperature=temp + te * rng.standard_normal(t.size),
                        temperature_err=te, time_unit="d", temperature_unit="m2 / s2")


def run_row(obs, label: str, rn_err: float | None, a_err: float | None, seed: int) -> dict:
    from granular_dating import fit
    from granular_dating.cloud.materials import get as get_material

    kw: dict = {}
    if rn_err is not None:
        kw = dict(material="basalt", grain_radius=RADIUS_M * u.m,
                  grain_radius_err=rn_err * RADIUS_M * u.m,
                  number_density=DENSITY_M3 / u.m**3,
                  number_density_err=rn_err * DENSITY_M3 / u.m**3)
        if a_err is not None:
            a0 = get_material("basalt").dissipative_constant
            kw["A_err"] = a_err * a0
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = fit(obs, seed=seed, progress=False, **kw)
    wall = time.perf_counter() - t0
    s = res.summary()
    ti = res.draws("impact_time")
    t0d = res.draws("initial_temperature")
    modes = [m for m in s["modes"] if m["sampled"]]
    dating = s.get("dating") or {}
    return {"row": label, "wall_s": wall, "converged": s["convergence"]["converged"],
            "steps": [m["diagnostics"]["steps"] for m in modes],
            "r_hat": [max(m["diagnostics"]["r_hat"]) for m in modes],
            "impact_q05": float(np.quantile(ti, 0.05)), "impact_q95": float(np.quantile(ti, 0.95)),
            "impact_median": float(np.median(ti)),
            "in_window": float(np.mean((ti >= -16.7) & (ti <= -9.1))),
            "before_30": float(np.mean(ti < -30.0)),
            "T0_q05": float(np.quantile(t0d, 0.05)), "T0_q95": float(np.quantile(t0d, 0.95)),
            "verdict": dating.get("verdict"), "statement": dating.get("statement"),
            "warnings": s["convergence"]["warnings"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="known_out")
    ap.add_argument("--noise-seed", type=int, default=1)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--only", type=int, nargs="*", help="indices of the rows to run")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    obs = observations(args.noise_seed)
    recs = []
    print("| what the fit is told | impact 90 % (d) | median (d) | in [-16.7, -9.1] d | "
          "before -30 d | T0 90 % (m2/s2) | converged (steps) | wall | verdict |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for i in args.only if args.only else range(len(ROWS)):
        r = run_row(obs, *ROWS[i], args.seed)
        recs.append(r)
        print(f"| {r['row']} | [{r['impact_q05']:.1f}, {r['impact_q95']:.1f}] | "
              f"{r['impact_median']:.1f} | {100 * r['in_window']:.0f} % | "
              f"{100 * r['before_30']:.0f} % | [{r['T0_q05']:.3g}, {r['T0_q95']:.3g}] | "
              f"{'yes' if r['converged'] else 'no'} ({', '.join(map(str, r['steps']))}) | "
              f"{r['wall_s']:.0f} s | {r['verdict']} |", flush=True)
        (out / "known_ridge.json").write_text(json.dumps(recs, indent=2, default=float))
    for r in recs:
        print(f"{r['row']}: {r['statement']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
