"""The mixture kinetic model (``kinetics.evolve_mixture``) against the mixture DSMC.

Two steps (the DSMC is the expensive one, ~1-2 CPU minutes per case at the defaults)::

    python scripts/validation_mixture.py run CASE [--n 200000] [--runs 8] --out DIR
    python scripts/validation_mixture.py compare DIR

``run`` needs :mod:`granular_dating.simulation.mixture` (the mixture DSMC) and writes
``DIR/CASE.npz``; ``compare`` solves the models of ``evolve_mixture`` at the same times and
prints, per case and class, the deviations in ``T_k/T0``, ``T_k/T_0`` and ``a2_k`` with the
simulation's standard errors (Markdown table).
"""

from __future__ import annotations

import argparse
import importlib
import pathlib
import time

import numpy as np

from granular_dating.kinetics import evolve_mixture

TIMES = [1.0, 5.0, 16.0, 45.0, 150.0, 1000.0]


#: name -> (radii, number fractions, delta).
CASES: dict[str, tuple[list[float], list[float], float]] = {
    "A_R12_eq_d0.1": ([1, 2], [0.5, 0.5], 0.1),
    "B_R124_q2.5_d0.15": ([1, 2, 4], list(np.array([1, 2, 4.0]) ** -2.5
                                          / np.sum(np.array([1, 2, 4.0]) ** -2.5)), 0.15),
    "C_R14_d0.3": ([1, 4], [0.9, 0.1], 0.3),
    "D_R124_q3.5_d0.3": ([1, 2, 4], list(np.array([1, 2, 4.0]) ** -3.5
                                         / np.sum(np.array([1, 2, 4.0]) ** -3.5)), 0.3),
    # the independent check of the stated error (not used to set it)
    "E_R1248_q3_d0.2": ([1, 2, 4, 8], list(np.array([1, 2, 4, 8.0]) ** -2.0
                                           / np.sum(np.array([1, 2, 4, 8.0]) ** -2.0)), 0.2),
    # the edges of the domain a fit needs: five log-spaced classes to a size ratio of 10
    # (numbers of log-spaced bins of q = 2.5, x_k ~ R_k^(1 - q)), and two classes 1 and 10
    "F_K5_R1-10_q2.5_d0.1": (list(np.geomspace(1.0, 10.0, 5)),
                             list(np.geomspace(1.0, 10.0, 5) ** -1.5
                                  / np.sum(np.geomspace(1.0, 10.0, 5) ** -1.5)), 0.1),
    "G_R1_10_d0.3": ([1, 10], [0.97, 0.03], 0.3),
}


def run(case: str, n: int, runs: int, out: pathlib.Path) -> None:
    try:
        sim = importlib.import_module("granular_dating.simulation.mixture")
    except ImportError:
        raise SystemExit("the mixture DSMC (granular_dating.simulation.mixture) is not "
                         "installed") from None
    radii, x, d = CASES[case]
    t0 = time.process_time()
    res = sim.simulate_mixture(n, TIMES, radii=radii, fractions=x, delta=d, seed=2026,
                               n_runs=runs, progress=False)
    out.mkdir(parents=True, exist_ok=True)
    np.savez(out / f"{case}.npz", t=res.t, u=res.u, u_err=res.u_err, a2=res.a2,
             a2_err=res.a2_err, ratio=res.ratio, ratio_err=res.ratio_err,
             collisions=res.collisions, radii=res.radii, fractions=res.fractions,
             counts=res.counts, delta=d, n=n, runs=runs, cpu=time.process_time() - t0)


def _worst(dev: np.ndarray, err: np.ndarray) -> str:
    """``max |dev|`` over the times and the largest ``|dev|/err`` (z-score)."""
    z = np.abs(dev) / np.maximum(err, 1e-12)
    return f"{np.max(np.abs(dev)):.4f} ({np.max(z):.1f})"


def compare(directory: pathlib.Path) -> None:
    print("| case | class | model | T_k/T0: max rel. dev. (z) | T_k/T_0: max rel. dev. (z) | "
          "a2_k: max abs. dev. (z) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for path in sorted(directory.glob("*.npz")):
        d = np.load(path)
        t, fr = d["t"], d["fractions"]  # the simulated fractions (integer counts)
        for model in ("closure3", "closure", "maxwell"):
            ev = evolve_mixture(t, float(d["delta"]), d["radii"], fr / fr.sum(), model=model)
            for k in range(ev.u.shape[0]):
                du = _worst(ev.u[k] / d["u"][k] - 1, d["u_err"][k] / d["u"][k])
                dr = (_worst(ev.ratio[k] / d["ratio"][k] - 1, d["ratio_err"][k] / d["ratio"][k])
                      if k else "-")
                da = _worst(ev.a2[k] - d["a2"][k], d["a2_err"][k])
                print(f"| {path.stem} | {k} | {model} | {du} | {dr} | {da} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("case", choices=sorted(CASES))
    r.add_argument("--n", type=float, default=2e5)
    r.add_argument("--runs", type=int, default=8)
    r.add_argument("--out", type=pathlib.Path, required=True)
    c = sub.add_parser("compare")
    c.add_argument("directory", type=pathlib.Path)
    args = ap.parse_args()
    if args.cmd == "run":
        run(args.case, int(args.n), args.runs, args.out)
    else:
        compare(args.directory)


if __name__ == "__main__":
    main()
