"""Validation of the closures against direct simulation for every restitution-law family.

For each family of :mod:`granular_dating.physics.laws` (power law with the Bridges exponent
0.234 and with 0.5, exponential, a tabulated law, the viscoelastic law beyond the delta of
``scripts/validation.py``, and constant eps) the script simulates the gas by DSMC
(:func:`granular_dating.simulation.simulate` with ``law=``, ``initial_temperature=``) on a grid in
``theta0 = sqrt(2 T0) / v_c`` (constant eps: a grid in eps), and compares ``closure3`` and
``closure`` run with ``restitution=law.restitution()`` at ``delta_eff = law.delta(T0)``
(``docs/theory.md``, "Restitution laws") with the simulation, with the criterion of
``docs/validation.md``: within the simulation's error when, for a2 and for u, every
``|z| <= 4`` and the mean ``z^2 <= 2``.  The boundary is found, not assumed: each case also
carries ``eps_T``, the constant restitution with the same initial cooling rate
(:func:`granular_dating.kinetics.law_validity.thermal_eps`), so the families can be put on
one axis.

Stages: ``run`` simulates the cases missing from ``DIR/runs.npz`` (resumable, saved after
each case; each case's seed is the CRC-32 of its name, so a rerun gives the same numbers);
``compare`` writes ``DIR/summary.json``, ``DIR/section.md`` and ``DIR/validation_laws.png``.
``--write-data`` (deliberate) also writes the shipped measurement
``granular_dating/data/law_validity.json``, the figure ``docs/figures/validation_laws.png``
and the *Restitution-law families* section of ``docs/validation.md``.

Usage: ``python scripts/validation_laws.py [run|compare|all] [--out DIR] [--write-data]
[--quick]`` (``all``: about 10 CPU-minutes; ``--quick``: tiny runs, a smoke test).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import time
import zlib
from pathlib import Path

import numpy as np
from astropy import units as u

from granular_dating.kinetics import closure, closure3
from granular_dating.kinetics.law_validity import DATA_FILE, domain_summary, thermal_eps
from granular_dating.kinetics.validity import (
    A2_FLOOR,
    U_FLOOR,
    Z2_MEAN_MAX,
    Z_MAX,
    compare_to_simulation,
    splice_section,
)
from granular_dating.physics import laws
from granular_dating.simulation import monodisperse as dsmc

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "validation.md"
FIG_NAME = "validation_laws.png"
BEGIN = "<!-- begin: restitution-law families (scripts/validation_laws.py) -->"
END = "<!-- end: restitution-law families -->"

#: Records (units of tau_c(0)): log-spaced to 1e4, where the viscoelastic validation ends.
TIMES = np.logspace(-2, 4, 37)
N_PARTICLES = 25_000
N_RUNS = 24
MODELS = ("closure3", "closure")

#: A synthetic table (not a measurement): eps falling from 0.95 to 0.45 over three decades
#: of speed, the shape of laboratory compilations of ice and silicate impacts.
TABLE_V = (0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0)
TABLE_EPS = (0.95, 0.93, 0.88, 0.80, 0.68, 0.55, 0.45)


def families() -> dict[str, dict]:
    """Every family: its reference law and its grid (``theta0``, or eps for ``constant``)."""
    vc = 0.0077 * u.cm / u.s
    return {
        "power": {
            "law": laws.bridges1984_frost(),
            "label": "power law, exponent 0.234 (Bridges et al. 1984)",
            "grid": (0.5, 1.0, 2.0, 3.0, 5.0, 10.0, 30.0, 50.0, 100.0, 1000.0),
        },
        "power_0.5": {
            "law": laws.PowerLaw(0.5, vc),
            "label": "power law, exponent 0.5",
            "grid": (1.0, 2.0, 3.0, 5.0, 10.0, 30.0, 100.0),
        },
        "exponential": {
            "law": laws.Exponential(0.9, vc),
            "label": "exponential, eps0 = 0.9",
            "grid": (0.01, 0.03, 0.1, 0.2, 0.3, 0.5, 1.0),
        },
        "tabulated": {
            "law": laws.Tabulated(np.array(TABLE_V) * u.m / u.s, TABLE_EPS,
                                  source="synthetic table (validation only)"),
            "label": "tabulated (synthetic table, scale 1 m/s)",
            "grid": (0.003, 0.01, 0.03, 0.1, 0.3, 1.0),
        },
        "viscoelastic": {
            "law": laws.Viscoelastic(1.0 * (u.s / u.m) ** 0.2),
            "label": "viscoelastic (delta = 0.3, 0.4, 0.5)",
            "grid": tuple(math.sqrt(2.0) * d**5 for d in (0.3, 0.4, 0.5)),
        },
        "constant": {
            "law": laws.Constant(0.5),
            "label": "constant eps",
            "grid": (0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2),
        },
    }


def case_law(fam: dict, family: str, x: float):
    """``(law, T0)`` of one grid point (``T0`` a Quantity in m2/s2; None for constant)."""
    if family == "constant":
        return laws.Constant(x), None
    law = fam["law"]
    t0 = (x * law.scale) ** 2 / 2.0
    return law, t0.to(u.m**2 / u.s**2)


def key_of(family: str, x: float) -> str:
    return f"{family}/{x:.6g}"


def seed_of(key: str) -> int:
    """The seed of a case, from its name (a grid can grow without reseeding the others)."""
    return zlib.crc32(key.encode())


log = logging.getLogger("validation_laws")


# --------------------------------------------------------------------------- run
def _load(path: Path) -> dict:
    if not path.exists():
        return {}
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def run(out: Path, n: int, n_runs: int) -> dict:
    """Simulate every case missing from ``out/runs.npz`` (saved after each case)."""
    path = out / "runs.npz"
    store = _load(path)
    store["t"] = TIMES
    for family, fam in families().items():
        for x in fam["grid"]:
            key = key_of(family, x)
            if key + "/a2" in store and store[key + "/a2"].shape == (n_runs, TIMES.size):
                continue
            law, t0 = case_law(fam, family, x)
            c0 = time.process_time()
            r = dsmc.simulate(n, TIMES, law=law, initial_temperature=t0, seed=seed_of(key),
                              n_runs=n_runs, progress=False)
            for q in ("u", "a2", "a3"):
                store[f"{key}/{q}"] = getattr(r, "runs_" + q)
            store[key + "/coll"] = r.runs_collisions
            store[key + "/n"] = np.array(n)
            store[key + "/cpu_s"] = np.array(time.process_time() - c0)
            tmp = path.with_suffix(".tmp.npz")
            np.savez_compressed(tmp, **store)
            tmp.replace(path)
            log.info("%s: %.1f CPU-s, %.0f collisions per particle", key,
                     float(store[key + "/cpu_s"]), r.collisions_per_particle[-1])
    return store


# --------------------------------------------------------------------------- compare
def dsmc_case(store: dict, key: str) -> dict:
    """Mean and standard error over the runs of ``u``, ``a2``, ``a3``."""
    out = {}
    for q in ("u", "a2", "a3"):
        runs = store[f"{key}/{q}"]
        out[q] = runs.mean(axis=0)
        out[q + "_err"] = runs.std(axis=0, ddof=1) / math.sqrt(runs.shape[0])
    out["collisions"] = 2.0 * store[key + "/coll"].mean(axis=0) / float(store[key + "/n"])
    return out


def model_curve(model: str, law, t0, family: str, x: float):
    """``(u, a2)`` of ``model`` for one case (raises what the model raises)."""
    if family == "constant":
        delta, rest = 0.1, float(x)
    else:
        delta, rest = law.delta(t0), law.restitution()
    if model == "closure3":
        u_m, a2_m, _ = closure3.solve_full(TIMES, delta, restitution=rest)
    else:
        u_m, a2_m = closure.solve(TIMES, delta, restitution=rest)
    return u_m, a2_m


def compare(store: dict) -> tuple[dict, dict]:
    """Every model on every simulated case; returns ``(results, curves)``."""
    results: dict = {}
    curves: dict = {}
    for family, fam in families().items():
        ref = fam["law"]
        entry = {"label": fam["label"], "law": ref.record(),
                 "grid_variable": "eps" if family == "constant" else "theta0", "cases": []}
        for x in fam["grid"]:
            key = key_of(family, x)
            if key + "/a2" not in store:
                continue
            law, t0 = case_law(fam, family, x)
            c = dsmc_case(store, key)
            eps_t = float(x) if family == "constant" else thermal_eps(law, x)
            row = {"x": float(x), "eps_T": eps_t, "seed": seed_of(key),
                   "delta_eff": None if t0 is None else float(law.delta(t0)),
                   "dsmc_a2_range": [float(c["a2"].min()), float(c["a2"].max())],
                   "dsmc_max_a2_err": float(c["a2_err"].max()),
                   "collisions_per_particle": float(c["collisions"][-1]),
                   "models": {}}
            curves[key] = {"dsmc": c}
            for model in MODELS:
                try:
                    u_m, a2_m = model_curve(model, law, t0, family, x)
                except Exception as exc:  # noqa: BLE001 - a model that cannot run is a result
                    row["models"][model] = {"failed": f"{type(exc).__name__}: {exc}",
                                            "within_error": False}
                    log.warning("%s %s failed: %s", key, model, exc)
                    continue
                curves[key][model] = (u_m, a2_m)
                row["models"][model] = compare_to_simulation(u_m, a2_m, c)
            entry["cases"].append(row)
        results[family] = entry
    return results, curves


# --------------------------------------------------------------------------- outputs
STYLE = {"closure3": "-", "closure": ":"}


def figure(results: dict, curves: dict, path: Path) -> None:
    """a2(t) per family (DSMC points, closure3 lines) and max z(a2) against eps_T."""
    import matplotlib  # deferred: matplotlib, only for the figure

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # deferred: matplotlib, only for the figure

    fams = list(results)
    fig, axes = plt.subplots(2, 4, figsize=(17, 7.5))
    for ax, family in zip(axes.flat, fams, strict=False):
        entry = results[family]
        for j, row in enumerate(entry["cases"]):
            cv = curves[key_of(family, row["x"])]
            col = f"C{j % 10}"
            c = cv["dsmc"]
            ax.errorbar(TIMES, c["a2"], yerr=c["a2_err"], fmt=".", color=col, ms=3, lw=0.7)
            name = "eps" if family == "constant" else "theta0"
            for model in MODELS:
                if model in cv:
                    ax.plot(TIMES, cv[model][1], color=col, ls=STYLE[model], lw=1.1,
                            label=f"{name} = {row['x']:.3g}" if model == "closure3" else None)
        ax.set_xscale("log")
        ax.set_title(entry["label"], fontsize=9)
        ax.set_xlabel("t / tau_c(0)")
        ax.set_ylabel("a2")
        ax.axhline(0, color="0.8", lw=0.5)
        ax.legend(fontsize=6)
    for ax, q in zip(axes.flat[len(fams):len(fams) + 2], ("a2", "u"), strict=False):
        for i, family in enumerate(fams):
            for model, mk in (("closure3", "o"), ("closure", "x")):
                pts = [(r["eps_T"], r["models"][model][f"max_z_{q}"]) for r in
                       results[family]["cases"] if "max_z_a2" in r["models"].get(model, {})]
                if pts:
                    e, z = zip(*pts, strict=True)
                    ax.plot(e, z, mk, color=f"C{i}", ms=5, mfc="none" if mk == "o" else None,
                            label=f"{family} {model}" if q == "a2" else None)
        ax.axhline(Z_MAX, color="k", lw=0.8, ls="--")
        ax.set_yscale("log")
        ax.set_xlabel("eps_T (constant eps of the same initial cooling)")
        ax.set_ylabel(f"max |z({q})| over t")
        if q == "a2":
            ax.legend(fontsize=6, ncol=2)
    fig.suptitle("DSMC (points) against closure3 (solid) and closure (dotted), per law family")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _fmt_row(cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def section(data: dict, n: int, n_runs: int) -> str:
    """The docs section, every number from ``data`` (the content of law_validity.json)."""
    w = [BEGIN, "", "## Restitution-law families", "",
         "*Generated by `scripts/validation_laws.py --write-data` from "
         "`granular_dating/data/law_validity.json`; do not edit by hand.* DSMC "
         "(`dsmc.simulate(n, t, law=..., initial_temperature=T0)`) of each family of "
         "`granular_dating.physics.laws` on a grid in `theta0 = sqrt(2 T0)/v_c` (constant: "
         "in eps), against `closure3` and `closure` run with `restitution=law.restitution()` "
         "at `delta_eff = law.delta(T0)` (`docs/theory.md`, \"Restitution laws\"). "
         f"{n_runs} independent runs of {n} particles per case; {TIMES.size} records from "
         f"{TIMES[0]:g} to {TIMES[-1]:g} tau_c(0). *Within error* is the criterion of the "
         f"viscoelastic table above (max |z| <= {data['criterion']['z_max']:g} and mean "
         f"z^2 <= {data['criterion']['z2_mean_max']:g} for a2 and for u; u floor "
         f"{data['criterion']['u_floor']:g} relative). `eps_T` is the constant restitution "
         "with the same initial cooling rate, `1 - eps_T^2 = <(1 - eps^2) g^3> / <g^3>` over "
         "the initial Maxwellian's collisions: the strength of the dissipation at thermal "
         "speeds, on one axis for every family.", "",
         f"![law families against DSMC](figures/{FIG_NAME})", ""]
    for entry in data["families"].values():
        if not entry["cases"]:
            continue
        var = entry["grid_variable"]
        w += [f"### {entry['label']}", ""]
        w.append(f"Law: `{json.dumps({k: v for k, v in entry['law'].items() if k != 'source'})}`"
                 f" ({entry['law'].get('source', '')}).")
        w.append("")
        w.append(_fmt_row([var, "eps_T", "DSMC a2 range", "model", "max abs a2 error",
                           "max rel u error", "max z (a2, u)", "mean z2 (a2, u)", "within"]))
        w.append(_fmt_row(["---"] * 9))
        for row in entry["cases"]:
            for model, m in row["models"].items():
                if "failed" in m:
                    w.append(_fmt_row([f"{row['x']:.3g}", f"{row['eps_T']:.3f}",
                                       "", model, "failed", "", "", "", "no"]))
                    continue
                w.append(_fmt_row([
                    f"{row['x']:.3g}", f"{row['eps_T']:.3f}",
                    f"{row['dsmc_a2_range'][0]:+.3f} ... {row['dsmc_a2_range'][1]:+.3f}",
                    model, f"{m['max_abs_a2_error']:.2g}", f"{m['max_rel_u_error']:.2g}",
                    f"{m['max_z_a2']:.1f}, {m['max_z_u']:.1f}",
                    f"{m['mean_z2_a2']:.1f}, {m['mean_z2_u']:.1f}",
                    "yes" if m["within_error"] else "no"]))
        w.append("")
        for model, d in entry["domain"].items():
            if d["max_within"] is None:
                w.append(f"* `{model}`: not within the simulation's error even at the "
                         f"weakest dissipation simulated ({var} = "
                         f"{entry['cases'][0]['x']:.3g}).")
                continue
            stop = ("" if d["first_outside"] is None else
                    f"; outside from {var} = {d['first_outside']:.3g} (eps_T = "
                    f"{d['eps_T_first_outside']:.3f}, max abs a2 error "
                    f"{d['max_abs_a2_error_outside']:.2g})")
            w.append(f"* `{model}`: **within error up to {var} = {d['max_within']:.3g}** "
                     f"(eps_T = {d['eps_T_at_max_within']:.3f}; largest errors inside: abs a2 "
                     f"{d['max_abs_a2_error_within']:.2g}, rel u "
                     f"{d['max_rel_u_error_within']:.2g}){stop}.")
        w.append("")
    w += ["### One axis for all families", ""]
    ends = [f"{e['label']}: {_end(e['domain']['closure3'])}"
            for e in data["families"].values() if e["cases"]]
    w += ["Where `closure3` stops, in eps_T (last case within error, first outside): "
          + "; ".join(ends) + ".", "",
          "A velocity-dependent law relaxes towards weaker dissipation as the gas cools "
          "(theta falls with sqrt(T)), so its early strong dissipation leaves less of a trace "
          "than a constant eps of the same eps_T, which never relaxes: compare the constant "
          "family's end with the others'. Beyond the ends the errors grow with the "
          "dissipation (tables above; far outside, closure3 falls short of the simulated "
          "|a2| at its extreme): the breakdown of the truncated Sonine expansion at strong "
          "dissipation.", ""]
    for model, g in data["eps_T_domain"].items():
        w.append(f"* `{model}` is within the simulation's error in every simulated case with "
                 f"eps_T >= {g['eps_T_min_within']:.3f}; the first case outside (largest "
                 f"eps_T) is {g['first_outside']} at eps_T = {g['eps_T_first_outside']:.3f}.")
    w += ["", "`granular_dating.kinetics.law_validity.check_law_domain(law, theta0, model)` "
          "warns outside these domains: for a law of a simulated family and shape, beyond the "
          "family's largest theta0 within error; for another shape, where its eps_T (taken "
          "over the cooling from theta0 down to zero speed) falls below the smallest eps_T of "
          "the all-family domain. It refuses a model that has no law form, and a theta0 "
          "beyond the collision-moment tables.", "", END]
    return "\n".join(w)


def _end(d: dict) -> str:
    """``eps_T`` of the last case within error and of the first outside, as text."""
    inside = "none" if d["eps_T_at_max_within"] is None else f"{d['eps_T_at_max_within']:.2f}"
    out = ("beyond the grid" if d["eps_T_first_outside"] is None
           else f"{d['eps_T_first_outside']:.2f}")
    return f"{inside} / {out}"


def splice(doc: str, text: str) -> str:
    """Replace (or append) the law-families section of ``docs/validation.md``."""
    return splice_section(doc, text, BEGIN, END)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stage", choices=["run", "compare", "all"], default="all", nargs="?")
    ap.add_argument("--out", type=Path, default=Path("out") / "validation_laws")
    ap.add_argument("--write-data", action="store_true",
                    help="write granular_dating/data/law_validity.json, the docs figure and "
                    "the section of docs/validation.md")
    ap.add_argument("--quick", action="store_true", help="tiny runs (smoke test)")
    a = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    n, n_runs = (2000, 3) if a.quick else (N_PARTICLES, N_RUNS)
    a.out.mkdir(parents=True, exist_ok=True)
    store = run(a.out, n, n_runs) if a.stage in ("run", "all") else _load(a.out / "runs.npz")
    if a.stage == "run":
        return
    results, curves = compare(store)
    data = {
        "criterion": {"z_max": Z_MAX, "z2_mean_max": Z2_MEAN_MAX, "u_floor": U_FLOOR,
                      "a2_floor": A2_FLOOR},
        "times": {"t_min": float(TIMES[0]), "t_max": float(TIMES[-1]), "records": TIMES.size},
        "simulation": {"n_particles": n, "n_runs": n_runs},
        **domain_summary(results),
        "source": "scripts/validation_laws.py",
    }
    (a.out / "summary.json").write_text(json.dumps(data, indent=2) + "\n")
    figure(results, curves, a.out / FIG_NAME)
    text = section(data, n, n_runs)
    (a.out / "section.md").write_text(text + "\n")
    if a.write_data:
        DATA_FILE.write_text(json.dumps(data, indent=2) + "\n")
        figure(results, curves, ROOT / "docs" / "figures" / FIG_NAME)
        DOC.write_text(splice(DOC.read_text(), text))
    log.info("wrote %s%s", a.out, " and the shipped data, figure and docs" if a.write_data
             else "")


if __name__ == "__main__":
    main()
