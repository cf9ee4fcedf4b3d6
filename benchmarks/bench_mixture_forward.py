"""Cost and error of the fit's mixture forward model ``mixture_forward`` against ``evolve_mixture``.

Run: ``.venv/bin/python benchmarks/bench_mixture_forward.py [--sample 40] [--seed 2] [--out F]``.

Two parts, in one run on one machine:

* **cost**: time per call of ``mixture_forward`` and of ``evolve_mixture(model="closure3")``
  (its default ``rtol``) on 30 epochs ``t = logspace(-2, 6, 30)`` tau_c(0), for K = 1, 2, 3
  and 5 classes (radii ``2^k``, number fractions ``~ R^-2.5``; K = 2 equal numbers, as
  ``benchmarks/bench_dsmc_mixture.py``), ``delta = 0.1``; the pair tables warmed first (a fit
  calls the same radii ~1e5 times), best of ``--repeats``; and the ratio.
* **error**: the largest ``|u/u_ref - 1|``, ``|a2 - a2_ref|`` and collisions' relative error
  against ``evolve_mixture(..., rtol=REF_RTOL)`` on a random sample of the domain fits need
  (:func:`draw_case`), edges included (:func:`edge_cases`).

Prints one JSON line per row.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from granular_dating.kinetics import mixture as mix

#: Mixtures timed: name -> (radii, fractions) (those of ``bench_dsmc_mixture.py``).
CASES: dict[str, tuple[list[float], list[float]]] = {
    "K1": ([1.0], [1.0]),
    "K2_equal": ([1.0, 2.0], [0.5, 0.5]),
    "K3_q2.5": ([1.0, 2.0, 4.0], [0.8234, 0.1456, 0.0310]),
    "K5_q2.5": ([1.0, 2.0, 4.0, 8.0, 16.0], [0.8234, 0.1456, 0.0257, 0.00455, 0.00080]),
}

#: Epochs of the benchmark and of the error sample (tau_c(0)).
TIMES = np.logspace(-2, 6, 30)


def draw_case(rng: np.random.Generator) -> dict:
    """One random mixture of the fits' domain.

    ``K`` in 1..5; radii 1 (class 0) and ``K - 1`` log-uniform in ``[1, 10]``, sorted;
    ``delta`` of class 0 log-uniform in ``[1e-3, 0.3]``; number fractions either a power law
    ``x_k ~ R_k^-(q - 1)`` (log-spaced bins of ``dN/dR ~ R^-q``) with ``q`` uniform in
    ``[2.5, 5.5]`` (so that ``x ~ R^-q`` for ``q`` in 2.5-4.5 is inside too) or a flat
    Dirichlet draw.
    """
    K = int(rng.integers(1, 6))
    radii = np.sort(np.r_[1.0, 10.0 ** rng.uniform(0.0, 1.0, K - 1)])
    delta = float(10.0 ** rng.uniform(-3.0, np.log10(0.3)))
    if rng.uniform() < 0.5:
        q = float(rng.uniform(2.5, 5.5))
        x = radii ** -(q - 1.0)
        kind = f"power q={q:.2f}"
    else:
        x = rng.dirichlet(np.ones(K))
        kind = "dirichlet"
    return {"radii": radii.tolist(), "fractions": (x / x.sum()).tolist(), "delta": delta,
            "kind": kind}


def edge_cases() -> list[dict]:
    """The domain's corners: delta 1e-3 and 0.3, ratio 10, rare and dominant big grains."""
    out = []
    for delta in (1e-3, 0.3):
        for radii, x in (([1.0, 10.0], [0.5, 0.5]), ([1.0, 10.0], [0.999, 0.001]),
                         ([1.0, 10.0], [0.01, 0.99]),
                         (np.logspace(0, 1, 5).tolist(), (np.logspace(0, 1, 5) ** -3.5)),
                         (np.logspace(0, 1, 5).tolist(), np.full(5, 0.2))):
            x = np.asarray(x, dtype=float)
            out.append({"radii": list(radii), "fractions": (x / x.sum()).tolist(),
                        "delta": delta, "kind": "edge"})
    return out


#: Tolerance of the reference ``evolve_mixture`` solve.  ``rtol=1e-10`` can take minutes for
#: one stiff case (277 s for ``R = 1, 10``, ``x = 0.01, 0.99``, ``delta = 1e-3``); ``1e-8``
#: differs from it by 4e-7 in ``u`` there, 250 times below the stated error checked here.
REF_RTOL: float = 1e-8


def errors(case: dict, ref_rtol: float = REF_RTOL) -> dict:
    """Largest deviations of ``mixture_forward`` from ``evolve_mixture(rtol=ref_rtol)``."""
    r, x, d = case["radii"], case["fractions"], case["delta"]
    u, a2 = mix.mixture_forward(TIMES, d, r, x)  # as a fit calls it
    _, _, n = mix.mixture_forward(TIMES, d, r, x, collisions=True)
    ref = mix.evolve_mixture(TIMES, d, r, x, "closure3", rtol=ref_rtol)
    return {"max_rel_u": float(np.max(np.abs(u / ref.u - 1.0))),
            "max_abs_a2": float(np.max(np.abs(a2 - ref.a2))),
            "max_rel_collisions": float(np.max(np.abs(n[1:] / ref.collisions[1:] - 1.0)))}


def _best(fn, repeats: int, min_time: float = 0.2) -> float:
    fn()
    best = np.inf
    for _ in range(repeats):
        n, t0 = 0, time.perf_counter()
        while True:
            fn()
            n += 1
            el = time.perf_counter() - t0
            if el > min_time:
                break
        best = min(best, el / n)
    return best


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", type=int, default=40, help="random cases of the error part")
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--skip-errors", action="store_true")
    ap.add_argument("--ref-rtol", type=float, default=REF_RTOL)
    ap.add_argument("--out", default=None, help="write the rows as JSON here")
    a = ap.parse_args(argv)
    rows: list[dict] = [{"machine": platform.platform(), "python": platform.python_version()}]
    print(json.dumps(rows[0]))
    for name, (radii, raw) in CASES.items():
        fractions = (np.asarray(raw) / np.sum(raw)).tolist()
        fast = _best(lambda r=radii, x=fractions: mix.mixture_forward(TIMES, 0.1, r, x),
                     a.repeats)
        slow = _best(lambda r=radii, x=fractions: mix.evolve_mixture(TIMES, 0.1, r, x),
                     a.repeats, min_time=0.0)
        row = {"part": "cost", "case": name, "K": len(radii), "n_times": TIMES.size,
               "mixture_forward_s": fast, "evolve_mixture_s": slow, "ratio": slow / fast}
        rows.append(row)
        print(json.dumps(row), flush=True)
    if not a.skip_errors:
        rng = np.random.default_rng(a.seed)
        cases = edge_cases() + [draw_case(rng) for _ in range(a.sample)]
        worst = {"max_rel_u": 0.0, "max_abs_a2": 0.0, "max_rel_collisions": 0.0}
        for case in cases:
            row = {"part": "error", **case, **errors(case, a.ref_rtol)}
            for key in worst:
                worst[key] = max(worst[key], row[key])
            rows.append(row)
            print(json.dumps(row), flush=True)
        rows.append({"part": "error_max", "n_cases": len(cases), "seed": a.seed,
                     "ref_rtol": a.ref_rtol, **worst})
        print(json.dumps(rows[-1]))
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(rows, fh, indent=1)
    return rows


if __name__ == "__main__":
    main()
