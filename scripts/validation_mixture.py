"""The mixture kinetic model (``kinetics.evolve_mixture``) against the mixture DSMC.

Named cases and a random campaign over the domain real clouds need (the DSMC is the expensive
step, seconds to a minute per case)::

    python scripts/validation_mixture.py run CASE [--n 200000] [--runs 8] --out DIR
    python scripts/validation_mixture.py campaign --seed S [--cases 24] --out DIR
    python scripts/validation_mixture.py compare DIR
    python scripts/validation_mixture.py certify DIR [DIR ...] [--pack FILE.npz]

``run`` needs :mod:`granular_dating.simulation.mixture` (the mixture DSMC) and writes
``DIR/CASE.npz``.  ``campaign`` draws ``--cases`` random mixtures from :data:`DOMAIN`
(:func:`draw_cases`) plus its corners (:func:`corner_cases`) and simulates each with enough
grains that the rarest class has :data:`MIN_CLASS_GRAINS` (``--n`` at least, at most
:data:`MAX_GRAINS`).  ``compare`` solves the models of ``evolve_mixture`` at the same times and
prints, per case and class, the deviations in ``T_k/T0``, ``T_k/T_0`` and ``a2_k`` with the
simulation's standard errors (Markdown table).  ``certify`` checks the stated error of
``closure3`` (``kinetics.mixture_error``) on every case of the directories, the campaigns of
:data:`CHECK_SEEDS` apart (they did not set it), and with ``--pack`` writes the cases to the
shipped data file ``granular_dating/data/mixture_dsmc.npz``.
"""

from __future__ import annotations

import argparse
import importlib
import pathlib
import time

import numpy as np

from granular_dating.kinetics import evolve_mixture
from granular_dating.kinetics.mixture_error import DOMAIN as ERROR_DOMAIN
from granular_dating.kinetics.mixture_error import excess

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


#: Where a campaign draws its mixtures: up to the ends of the domain of the stated error
#: (``kinetics.mixture_error.DOMAIN``): number of classes, size ratio of the biggest to the
#: smallest class (log-spaced radii), size index ``q`` of the binned power law and ``delta``
#: of class 0 (log-uniform).
DOMAIN: dict[str, tuple[float, float]] = {
    "classes": (2, int(ERROR_DOMAIN["classes"][1])), "ratio": (2.0, ERROR_DOMAIN["ratio"][1]),
    "q": ERROR_DOMAIN["q"], "delta": (0.01, ERROR_DOMAIN["delta"][1])}
#: The campaigns that only check the stated error (set on the named cases and the others).
CHECK_SEEDS: tuple[int, ...] = (3, 4)
#: Grains of the rarest class a campaign run asks for, and the cap on the grains per run.
MIN_CLASS_GRAINS, MAX_GRAINS = 2000, 1_000_000


def _power_case(classes: int, ratio: float, q: float, delta: float):
    from granular_dating.cloud.sizes import power_law_fractions

    radii = np.geomspace(1.0, ratio, int(classes))
    return list(radii), list(power_law_fractions(radii, q)), float(delta)


def draw_cases(seed: int, n: int) -> dict[str, tuple[list[float], list[float], float]]:
    """``n`` random mixtures from :data:`DOMAIN`: ``K`` uniform, the size ratio and ``delta``
    log-uniform, ``q`` uniform; fractions by the binning rule of ``cloud.sizes``."""
    rng = np.random.default_rng(seed)
    lo, hi = np.log(DOMAIN["ratio"]), np.log(DOMAIN["delta"])
    out = {}
    for i in range(n):
        k = int(rng.integers(DOMAIN["classes"][0], DOMAIN["classes"][1] + 1))
        ratio = float(np.exp(rng.uniform(*lo)))
        q = float(rng.uniform(*DOMAIN["q"]))
        d = float(np.exp(rng.uniform(*hi)))
        out[f"S{seed}_{i:02d}_K{k}_R{ratio:.3g}_q{q:.3g}_d{d:.3g}"] = _power_case(k, ratio, q, d)
    return out


def corner_cases(seed: int) -> dict[str, tuple[list[float], list[float], float]]:
    """The corners of :data:`DOMAIN` at its largest size ratio: ``K``, ``q`` and ``delta`` each
    at both ends (named after the campaign's ``seed``, simulated with its own)."""
    out = {}
    for k in DOMAIN["classes"]:
        for q in DOMAIN["q"]:
            for d in DOMAIN["delta"]:
                out[f"Z{seed}_K{k}_R10_q{q:g}_d{d:g}"] = _power_case(k, DOMAIN["ratio"][1], q, d)
    return out


def simulate_case(name: str, case, n: int, runs: int, out: pathlib.Path, seed: int) -> None:
    try:
        sim = importlib.import_module("granular_dating.simulation.mixture")
    except ImportError:
        raise SystemExit("the mixture DSMC (granular_dating.simulation.mixture) is not "
                         "installed") from None
    radii, x, d = case
    t0 = time.process_time()
    res = sim.simulate_mixture(n, TIMES, radii=radii, fractions=x, delta=d, seed=seed,
                               n_runs=runs, progress=False)
    out.mkdir(parents=True, exist_ok=True)
    np.savez(out / f"{name}.npz", t=res.t, u=res.u, u_err=res.u_err, a2=res.a2,
             a2_err=res.a2_err, ratio=res.ratio, ratio_err=res.ratio_err,
             collisions=res.collisions, radii=res.radii, fractions=res.fractions,
             counts=res.counts, delta=d, n=n, runs=runs, cpu=time.process_time() - t0)


def run(case: str, n: int, runs: int, out: pathlib.Path) -> None:
    simulate_case(case, CASES[case], n, runs, out, seed=2026)


def campaign(seed: int, cases: int, n: int, runs: int, out: pathlib.Path) -> None:
    """Simulate :func:`draw_cases` and :func:`corner_cases` (DSMC seed ``1000 seed + i``); a
    case already in ``out`` is skipped (a rerun resumes)."""
    todo = {**draw_cases(seed, cases), **corner_cases(seed)}
    for i, (name, case) in enumerate(todo.items()):
        if (out / f"{name}.npz").exists():
            continue
        grains = int(min(MAX_GRAINS, max(n, MIN_CLASS_GRAINS / min(case[1]))))
        t0 = time.time()
        simulate_case(name, case, grains, runs, out, seed=1000 * seed + i)
        print(f"{name}: N = {grains}, {time.time() - t0:.0f} s", flush=True)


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


def _load(paths: list[pathlib.Path]) -> dict[str, dict[str, np.ndarray]]:
    cases = {}
    for directory in paths:
        for path in sorted(directory.glob("*.npz")):
            with np.load(path) as d:
                cases[path.stem] = {k: d[k] for k in d.files}
    return cases


def _role(name: str) -> str:
    seed = name[1:].split("_")[0]
    return "check" if name[0] in "SZ" and seed.isdigit() and int(seed) in CHECK_SEEDS else "set"


def certify(paths: list[pathlib.Path], pack: pathlib.Path | None) -> None:
    """The stated error (``kinetics.mixture_error``) on every case: per case the largest
    excess (deviation over bound) of ``closure3`` and where; a summary per role; with
    ``pack``, the cases written to one ``.npz`` (``CASE__field`` keys, ``role`` of each)."""
    cases = _load(paths)
    worst = {"set": [], "check": []}
    regions: dict[tuple[str, str, str], list[np.ndarray]] = {}
    print("| case | role | K | ratio | delta | worst excess | where |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, d in cases.items():
        fr = d["fractions"] / d["fractions"].sum()
        ev = evolve_mixture(d["t"], float(d["delta"]), d["radii"], fr, model="closure3")
        ex = excess({"u": ev.u, "ratio": ev.ratio, "a2": ev.a2}, d)
        key = max(ex, key=lambda q: ex[q].max())
        k, j = np.unravel_index(np.argmax(ex[key]), ex[key].shape)
        role = _role(name)
        worst[role].append(float(ex[key].max()))
        print(f"| {name} | {role} | {d['radii'].size} | {d['radii'][-1]:.3g} | "
              f"{float(d['delta']):.3g} | {ex[key].max():.2f} | {key}, class {k}, "
              f"t = {d['t'][j]:g} |")
        reg = ("delta <= 0.1" if d["delta"] <= 0.1 else "delta > 0.1",
               "ratio <= 5" if d["radii"][-1] <= 5 else "ratio > 5")
        dev = np.stack([np.abs(ev.u / d["u"] - 1).max(axis=1),
                        np.abs(ev.ratio / d["ratio"] - 1).max(axis=1),
                        np.abs(ev.a2 - d["a2"]).max(axis=1),
                        np.max([v.max(axis=1) for v in ex.values()], axis=0)], axis=1)
        for kk in range(fr.size):
            tag = "x >= 5 %" if fr[kk] >= 0.05 else "x < 5 %"
            regions.setdefault((*reg, tag), []).append(dev[kk])
    for role, w in worst.items():
        if w:
            print(f"\n{role}: {len(w)} cases, worst excess {max(w):.2f}, "
                  f"{sum(x > 1 for x in w)} beyond the bound")
    print("\n| delta | size ratio | classes | n | T_k/T0 | T_k/T_0 | a2_k | worst excess |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for (dr, rr, tag), rows in sorted(regions.items()):
        m = np.max(rows, axis=0)
        print(f"| {dr} | {rr} | {tag} | {len(rows)} | {100 * m[0]:.2f} % | "
              f"{100 * m[1]:.2f} % | {m[2]:.4f} | {m[3]:.2f} |")
    if pack is not None:
        fields = ("t", "u", "u_err", "ratio", "ratio_err", "a2", "a2_err", "collisions",
                  "radii", "fractions", "counts", "delta", "n", "runs")
        out = {f"{name}__{f}": d[f] for name, d in cases.items() for f in fields}
        out.update({f"{name}__role": np.array(_role(name)) for name in cases})
        np.savez_compressed(pack, **out)
        print(f"\nwrote {len(cases)} cases to {pack}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("case", choices=sorted(CASES))
    r.add_argument("--n", type=float, default=2e5)
    r.add_argument("--runs", type=int, default=8)
    r.add_argument("--out", type=pathlib.Path, required=True)
    m = sub.add_parser("campaign")
    m.add_argument("--seed", type=int, required=True)
    m.add_argument("--cases", type=int, default=24)
    m.add_argument("--n", type=float, default=2e5)
    m.add_argument("--runs", type=int, default=8)
    m.add_argument("--out", type=pathlib.Path, required=True)
    c = sub.add_parser("compare")
    c.add_argument("directory", type=pathlib.Path)
    f = sub.add_parser("certify")
    f.add_argument("directories", type=pathlib.Path, nargs="+")
    f.add_argument("--pack", type=pathlib.Path, default=None)
    args = ap.parse_args()
    if args.cmd == "run":
        run(args.case, int(args.n), args.runs, args.out)
    elif args.cmd == "campaign":
        campaign(args.seed, args.cases, int(args.n), args.runs, args.out)
    elif args.cmd == "certify":
        certify(args.directories, args.pack)
    else:
        compare(args.directory)


if __name__ == "__main__":
    main()
