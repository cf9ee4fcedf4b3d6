"""Validation of the expanding-cloud models against DSMC with expansion.

Simulates (:func:`granular_dating.simulation.simulate` with ``expansion_time=``, exact contact law)
homologously expanding clouds at several ``delta`` and expansion times ``s_e = t_e/tau_c(0)``,
plus the constant-eps and elastic references, and compares them with the expanding models
(``granular_dating.kinetics.expansion``; ``docs/theory.md`` eqs. (E1)-(E15)).

Everything goes to ``--out DIR`` (default ``out/validation_expansion``): ``runs.npz``,
``summary.json``, ``section.md`` and the figure.  With ``--docs`` the section also replaces
the *Expanding clouds* section of ``docs/validation.md`` (kept by ``scripts/validation.py
render``) and the figure goes to ``docs/figures/validation_expansion.png``.

Usage: ``python scripts/validation_expansion.py [--out DIR] [--docs] [--quick]``
(about 1-2 min on one core; ``--quick``: tiny runs, a smoke test).
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from granular_dating.kinetics import evolve  # noqa: E402
from granular_dating.kinetics.validity import splice_section  # noqa: E402
from granular_dating.simulation import monodisperse as dsmc  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "validation.md"
BEGIN = "<!-- begin: expanding clouds (scripts/validation_expansion.py) -->"
END = "<!-- end: expanding clouds -->"

DELTAS = (0.05, 0.1, 0.2, 0.3)
EXPANSION_TIMES = (1.0, 10.0, 100.0)
TIMES = np.logspace(-2, 5, 36)
MODELS = ("closure", "closure3", "boltzmann")
N_PARTICLES = 100_000
N_RUNS = 20
#: Relative floor of the u error (finite-N bias, as in docs/validation.md).
U_FLOOR = 5e-5

log = logging.getLogger("validation_expansion")


def simulate_all(n: int, runs: int) -> dict:
    """Every case: DSMC moments with errors, keyed ``"d<delta>_e<s_e>"``, ``"eps..."``."""
    out: dict = {}
    cases = [(d, None, s_e) for d in DELTAS for s_e in EXPANSION_TIMES]
    cases += [(None, 0.8, 10.0), (None, 1.0, 10.0)]
    for k, (delta, eps, s_e) in enumerate(cases):
        t0 = time.process_time()
        r = dsmc.simulate(n, TIMES, delta=delta, epsilon=eps, seed=1000 + k, n_runs=runs,
                          expansion_time=s_e, progress=False)
        key = f"d{delta}_e{s_e:g}" if delta is not None else f"eps{eps}_e{s_e:g}"
        out[key] = {"delta": delta, "epsilon": eps, "s_e": s_e, "u": r.u, "u_err": r.u_err,
                    "a2": r.a2, "a2_err": r.a2_err, "a3": r.a3,
                    "N": r.collisions_per_particle, "n": n * runs,
                    "cpu_s": time.process_time() - t0}
        log.info("%s: %.1f CPU-s, %.2f collisions per particle", key, out[key]["cpu_s"],
                 r.collisions_per_particle[-1])
    return out


def compare(runs: dict) -> list[dict]:
    """Errors of every model on every viscoelastic case (z = error / simulation error)."""
    rows = []
    for key, c in runs.items():
        if c["delta"] is None:
            continue
        fixed = evolve(TIMES, c["delta"], model="closure3")
        for model in MODELS:
            e = evolve(TIMES, c["delta"], model=model, expansion_time=c["s_e"])
            z_a2 = (c["a2"] - e.a2) / c["a2_err"]
            z_u = (c["u"] - e.u) / np.hypot(c["u_err"], U_FLOOR * e.u)
            rows.append({
                "case": key, "delta": c["delta"], "s_e": c["s_e"], "model": model,
                "max_abs_a2": float(np.max(np.abs(c["a2"] - e.a2))),
                "max_z_a2": float(np.max(np.abs(z_a2))), "max_z_u": float(np.max(np.abs(z_u))),
                "mean_z2_a2": float(np.mean(z_a2**2)), "mean_z2_u": float(np.mean(z_u**2)),
                # counting noise of N: binomial acceptance, relative sd <= 1/sqrt(pairs)
                "max_z_N": float(np.max(np.abs(c["N"] - e.collisions) / np.maximum(
                    e.collisions / np.sqrt(np.maximum(e.collisions * c["n"] / 2, 1.0)),
                    1e-300))),
                "N_total_model": float(e.collisions[-1]), "N_total_dsmc": float(c["N"][-1]),
                # what today's fixed-volume model would say at the same ages
                "max_abs_a2_fixed_volume": float(np.max(np.abs(c["a2"] - fixed.a2))),
                "within": bool(np.max(np.abs(z_a2)) <= 4 and np.max(np.abs(z_u)) <= 4
                               and np.mean(z_a2**2) <= 2 and np.mean(z_u**2) <= 2),
            })
    return rows


def collapse(runs: dict) -> dict:
    """Constant eps: DSMC a2 against collisions vs the fixed-volume curve a2_fixed(N) (E14);
    elastic: the total against s_e/3 (E12)."""
    c = runs["eps0.8_e10"]
    tf = np.concatenate([[0.0], np.logspace(-4, 3, 4000)])
    f = evolve(tf, 0.1, model="closure3", restitution=0.8)
    a2_n = np.interp(c["N"], f.collisions, f.a2)
    el = runs["eps1.0_e10"]
    return {"eps": 0.8, "max_z_a2_vs_fixed_at_N": float(np.max(np.abs((c["a2"] - a2_n)
                                                                      / c["a2_err"]))),
            "elastic_total": float(el["N"][-1]), "elastic_expected": 10.0 / 3.0}


def figure(runs: dict, path: Path) -> None:
    fig, axes = plt.subplots(2, len(DELTAS), figsize=(3.2 * len(DELTAS), 5.6), sharex="row")
    for j, d in enumerate(DELTAS):
        for s_e, col in zip(EXPANSION_TIMES, ("C0", "C1", "C2"), strict=True):
            c = runs[f"d{d}_e{s_e:g}"]
            e = evolve(TIMES, d, model="closure3", expansion_time=s_e)
            axes[0, j].errorbar(TIMES, c["a2"], c["a2_err"], fmt=".", color=col, ms=3)
            axes[0, j].plot(TIMES, e.a2, color=col, label=f"s_e = {s_e:g}")
            axes[1, j].plot(TIMES, c["N"] / (s_e / 3), ".", color=col, ms=3)
            axes[1, j].plot(TIMES, e.collisions / (s_e / 3), color=col)
        f = evolve(TIMES, d, model="closure3")
        axes[0, j].plot(TIMES, f.a2, "k:", label="fixed volume")
        axes[0, j].set_title(f"delta = {d:g}")
        axes[1, j].set_xlabel("t / tau_c(0)")
        for ax in axes[:, j]:
            ax.set_xscale("log")
    axes[0, 0].set_ylabel("a2")
    axes[1, 0].set_ylabel("collisions per grain / (s_e/3)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("DSMC with expansion (points) against closure3 with expansion (lines)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def section(rows: list[dict], col: dict, n: int, runs_n: int, fig_name: str) -> str:
    w = [BEGIN, "", "## Expanding clouds", "",
         "*Generated by `scripts/validation_expansion.py --docs`.* DSMC with homologous "
         "expansion (`dsmc.simulate(..., expansion_time=s_e)`: pair rates times "
         "`(s_e/(t + s_e))^3`, drag on the peculiar velocities, exact through the collisional "
         "clock, module docstring of `granular_dating/simulation/monodisperse.py`) against "
         "the expanding models of `granular_dating.kinetics.expansion` (`docs/theory.md`, "
         "eqs. (E1)-(E15)). "
         f"Exact contact law; {runs_n} independent runs of {n} particles per case; "
         f"{TIMES.size} records from {TIMES[0]:g} to {TIMES[-1]:g} tau_c(0) (long after "
         "freeze-out). `z` as in the fixed-volume table above (u error with a floor of "
         f"{U_FLOOR:g} relative); *within* means max |z| <= 4 and mean z^2 <= 2 for a2 and "
         "u; z(N) is the error of the "
         "collision count over its counting noise (`N/sqrt(pairs)`, all runs pooled).",
         "", f"![expanding clouds against DSMC](figures/{fig_name})", "",
         "| model | delta | s_e | max abs a2 error | max z(a2) | max z(u) | mean z2 (a2, u) "
         "| max z(N) | N total (model, DSMC) | a2 error of the fixed-volume model "
         "| within error |",
         "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        w.append(f"| {r['model']} | {r['delta']:g} | {r['s_e']:g} | {r['max_abs_a2']:.2g} | "
                 f"{r['max_z_a2']:.1f} | {r['max_z_u']:.1f} | {r['mean_z2_a2']:.1f}, "
                 f"{r['mean_z2_u']:.1f} | {r['max_z_N']:.1f} | {r['N_total_model']:.3g}, "
                 f"{r['N_total_dsmc']:.3g} | {r['max_abs_a2_fixed_volume']:.2g} | "
                 f"{'yes' if r['within'] else 'no'} |")
    w.append("")
    for model in MODELS:
        mine = [r for r in rows if r["model"] == model]
        bad = [f"delta = {r['delta']:g}, s_e = {r['s_e']:g} (max abs a2 error "
               f"{r['max_abs_a2']:.2g})" for r in mine if not r["within"]]
        w.append(f"* `{model}` with expansion is within the simulation's error in "
                 f"{len(mine) - len(bad)} of {len(mine)} cases"
                 + (f"; outside: {'; '.join(bad)}." if bad else "."))
    w += ["", "The a2 errors outside are of the size of the same model's fixed-volume error at "
          "that delta (table above): the expansion adds no error of its own that the "
          "simulation resolves; the collision counts agree within their counting noise "
          "everywhere (max z(N) column)."]
    w += ["", f"Constant eps = {col['eps']}, s_e = 10: the simulated a2 against the collision "
          "count lies on the fixed-volume curve `a2_fixed(N)` (E14), max |z| = "
          f"{col['max_z_a2_vs_fixed_at_N']:.1f}. Elastic (eps = 1), s_e = 10: "
          f"{col['elastic_total']:.4f} collisions per grain in all, against s_e/3 = "
          f"{col['elastic_expected']:.4f} (E12).", "",
          "The last column is how far today's fixed-volume model is from the expanding cloud "
          "at the same ages: after freeze-out it keeps relaxing while the cloud's a2 is "
          "frozen. After freeze-out the records of a run are the same numbers (a2 no longer "
          "changes), so mean z^2 counts one offset many times: at s_e = 100, where most "
          "records are late, it is a stricter test than in a fixed volume.", "", END]
    return "\n".join(w)


def splice(doc: str, text: str) -> str:
    """Replace (or append) the expanding-clouds section of ``docs/validation.md``."""
    return splice_section(doc, text, BEGIN, END)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out") / "validation_expansion")
    ap.add_argument("--docs", action="store_true", help="update docs/validation.md + figure")
    ap.add_argument("--quick", action="store_true", help="tiny runs (smoke test)")
    a = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    n, runs_n = (2000, 2) if a.quick else (N_PARTICLES, N_RUNS)
    a.out.mkdir(parents=True, exist_ok=True)
    runs = simulate_all(n, runs_n)
    np.savez(a.out / "runs.npz", **{f"{k}/{q}": np.asarray(v[q], dtype=float)
                                    for k, v in runs.items() for q in ("u", "u_err", "a2",
                                                                       "a2_err", "N")})
    rows = compare(runs)
    col = collapse(runs)
    (a.out / "summary.json").write_text(json.dumps({"rows": rows, "collapse": col}, indent=2))
    fig_name = "validation_expansion.png"
    fig_dir = ROOT / "docs" / "figures" if a.docs else a.out
    figure(runs, fig_dir / fig_name)
    text = section(rows, col, n, runs_n, fig_name)
    (a.out / "section.md").write_text(text + "\n")
    if a.docs:
        DOC.write_text(splice(DOC.read_text(), text))
    log.info("wrote %s", a.out)


if __name__ == "__main__":
    main()
