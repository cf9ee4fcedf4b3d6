"""A campaign of user-like dating fits: several materials, delta 0.01-0.2, windows from days to
years, default and user priors, clocks whose zero is not the first epoch.

Each scene is made with the package's own forward model (``Cloud.predict``, the
``"boltzmann"`` model) and Gaussian noise (``a2`` error 1e-3, ``T`` error 1 %), then fitted
as a user would: ``granular_dating.fit`` with ``model="auto"`` and the default sampler
settings.  Recorded per fit: wall and CPU time, the verdict, walkers re-seeded, steps, the worst
R-hat, ESS and autocorrelation time per mode, and whether the
truths of ``impact_time``, ``delta``, ``tau_c0``, ``initial_temperature`` and ``A_alpha25``
fall inside the posterior's 90 % intervals.

Usage::

    python scripts/campaign.py --out campaign_out            # every scene
    python scripts/campaign.py --out campaign_out --only 0 1 # some of them
    python scripts/campaign.py --out campaign_5 --only 5 --repeat 8  # 8 noise seeds

Writes ``campaign.json`` (per fit and totals) into ``--out`` and prints a table.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import astropy.units as u  # noqa: E402
import numpy as np  # noqa: E402

#: Quantities whose truth is checked against the 90 % interval.
CHECKED: tuple[str, ...] = ("impact_time", "delta", "tau_c0", "initial_temperature",
                            "A_alpha25")


@dataclass(frozen=True)
class Scene:
    """A user-like scene: a cloud, an observing window and the priors the user gives.

    ``delta``, ``t0`` (m2/s2) and ``tau_c0`` (days) are targets: the grain radius and the
    number density that give them are computed for the material (``A alpha^(2/5)`` scales
    as ``1 / R``).  The impact is ``age_first`` days before the first epoch, which is at
    ``offset`` on the clock.
    """

    name: str
    material: str
    t0: float
    delta: float
    tau_c0_d: float
    age_first_d: float
    window_d: float
    n_epochs: int
    offset_d: float = 0.0
    priors: dict = field(default_factory=dict)
    #: What is measured: "moments" (a2 and T), "a2" (a2 only), "los" (line-of-sight
    #: velocity samples, ``samples`` grains per epoch) or "law" (a2 and T of a cloud of the
    #: material's measured restitution law, fitted with that law at its fixed scale).
    data: str = "moments"
    samples: int = 0


SCENES: tuple[Scene, ...] = (
    Scene("basalt, 90 d, defaults", "basalt", 0.09, 0.0452, 3.02, 7.0, 90.0, 31),
    Scene("basalt, 90 d, clock -50 d", "basalt", 0.09, 0.0452, 3.02, 7.0, 90.0, 31, -50.0),
    Scene("basalt, 200 d, user impact prior", "basalt", 0.05, 0.10, 5.0, 12.0, 200.0, 21, 0.0,
          {"impact_time": {"dist": "uniform", "low": "-400 d", "high": "0 d"}}),
    Scene("water_ice, 30 d, defaults", "water_ice", 0.02, 0.04, 1.0, 2.0, 30.0, 16),
    Scene("water_ice, 2 yr, clock +1000 d", "water_ice", 1.0, 0.15, 20.0, 40.0, 730.0, 25,
          1000.0),
    Scene("basalt, 10 d, delta 0.01", "basalt", 0.3, 0.01, 0.3, 0.5, 10.0, 21),
    Scene("glass, 60 d, user delta prior", "glass", 0.1, 0.2, 2.0, 3.0, 60.0, 21, 0.0,
          {"delta": {"dist": "loguniform", "low": 0.05, "high": 0.3}}),
    Scene("water_ice, 5 d, clock +3 d", "water_ice", 0.5, 0.12, 0.1, 0.2, 5.0, 26, 3.0),
    # ridge scenes: late windows with no number density, a cloud that has forgotten its T0
    Scene("basalt boulders, 11 d late, defaults", "basalt", 0.09, 0.045, 3.0, 11.0, 90.0, 31),
    Scene("ice ring debris, 20 d late", "water_ice", 0.004, 0.08, 1.0, 20.0, 60.0, 25),
    Scene("fast basalt cloud, 2 d late", "basalt", 0.5, 0.12, 0.3, 2.0, 20.0, 21),
    Scene("basalt, a2 only, delta 0.18", "basalt", 0.09, 0.18, 3.0, 11.0, 90.0, 31,
          data="a2"),
    Scene("basalt, line of sight, 20 000 grains", "basalt", 0.09, 0.045, 3.0, 5.0, 90.0, 16,
          data="los", samples=20000),
    Scene("ice, measured law, fixed scale", "water_ice", 7e-8, 0.0, 1.0, 3.0, 30.0, 16,
          data="law"),
)


def make_cloud(sc: Scene):
    """The ``Cloud`` of a scene: ``R`` from the target ``delta`` and ``T0``, ``n`` from
    ``tau_c0`` (a ``"law"`` scene: the material's measured law, 1 m grains)."""
    from granular_dating import Cloud
    from granular_dating.cloud.materials import get as get_material

    mat = get_material(sc.material)
    t0 = sc.t0 * u.m**2 / u.s**2
    law = "measured" if sc.data == "law" else None
    if law:
        radius = 1.0
    else:
        a25_1m = float(mat.A_alpha25(1.0 * u.m).to_value(u.s**0.2 / u.m**0.2))
        radius = a25_1m * sc.t0**0.1 / sc.delta  # delta = A alpha^(2/5) T0^(1/10), ~ 1/R
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = Cloud(mat, radius * u.m, 1e-9 / u.m**3, t0, law=law)
        n = 1e-9 * ref.tau_c0.to_value(u.d) / sc.tau_c0_d
        return Cloud(mat, radius * u.m, n / u.m**3, t0, law=law)


def make_task(sc: Scene, seed: int) -> tuple[dict, dict]:
    """``(fit keywords, truth)`` of a scene; the noise is drawn with ``seed``."""
    from granular_dating.inference.priors import PriorSet
    from granular_dating.observations import Observations

    cloud = make_cloud(sc)
    t = np.linspace(0.0, sc.window_d, sc.n_epochs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a2, temp = cloud.predict((t + sc.age_first_d) * u.d)
    a2 = np.asarray(a2.value, dtype=float)
    temp = temp.to_value(u.m**2 / u.s**2)
    rng = np.random.default_rng(seed)
    te = 0.01 * temp
    if sc.data == "los":
        from granular_dating.observations import from_samples, sample_velocities

        samples = [sample_velocities(sc.samples, float(a), float(tk), "los", rng)
                   for a, tk in zip(a2, temp, strict=True)]
        obs = from_samples(t + sc.offset_d, samples, kind="los", time_unit="d",
                           velocity_unit="m / s", temperature_unit="m2 / s2")
    else:
        a2_obs = a2 + 1e-3 * rng.standard_normal(t.size)  # a2's noise first, then T's
        nan = np.full(t.size, np.nan)  # a2 only: no temperature measured
        measured_t = {"temperature": nan, "temperature_err": nan} if sc.data == "a2" else {
            "temperature": temp + te * rng.standard_normal(t.size), "temperature_err": te}
        obs = Observations(time=t + sc.offset_d, a2=a2_obs, a2_err=np.full(t.size, 1e-3),
                           time_unit="d", temperature_unit="m2 / s2", **measured_t)
    t0 = float(cloud.initial_temperature.to_value(u.m**2 / u.s**2))
    truth = {"impact_time": sc.offset_d - sc.age_first_d, "delta": cloud.delta,
             "tau_c0": float(cloud.tau_c0.to_value(u.d)), "initial_temperature": t0,
             "A_alpha25": float(cloud.A_alpha25.to_value(u.s**0.2 / u.m**0.2))}
    priors = (PriorSet.from_dict(sc.priors, units={"impact_time": "d", "delta": ""})
              if sc.priors else None)
    task = {"observations": obs, "priors": priors, "model": "auto", "seed": seed,
            "progress": False}
    if sc.data == "law":
        task.update(law=cloud.law, law_scale="fixed")
    return task, truth


def run_scene(sc: Scene, seed: int, sampler: dict | None = None) -> dict:
    """Fit one scene; the record of :data:`CHECKED` truths, verdict, repairs and time.
    ``sampler``: sampler settings of the fit (default: the package's)."""
    from granular_dating import fit

    task, truth = make_task(sc, seed)
    obs = task.pop("observations")
    if sampler:
        task["sampler"] = sampler
    t0, c0 = time.perf_counter(), time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = fit(obs, **task)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    s = res.summary()
    conv = s["convergence"]
    inside = {}
    for name in CHECKED:
        p = s["parameters"].get(name) or {}
        if p.get("q05") is None:
            inside[name] = None
            continue
        inside[name] = bool(p["q05"] <= truth[name] <= p["q95"])
    ti = truth["impact_time"]
    def bound(v: float | None, default: float) -> float:
        return default if v is None else float(v)  # an open end is null in summary.json

    truth_mode = [m.get("probability") for m in s["modes"]
                  if bound(m["impact_time_low"], -np.inf) <= ti
                  < bound(m["impact_time_high"], np.inf)]
    return {"scene": asdict(sc), "seed": seed, "time_s": wall, "cpu_s": cpu, "model": s["model"],
            "truth_mode_probability": truth_mode[0] if truth_mode else None,
            "converged": conv["converged"], "repaired_walkers": conv.get("repaired_walkers", 0),
            "steps": [m["diagnostics"]["steps"] for m in s["modes"] if m["sampled"]],
            "r_hat": [_worst(m["diagnostics"].get("r_hat"), max) for m in s["modes"]
                      if m["sampled"]],
            "ess": [_worst(m["diagnostics"].get("ess_bulk"), min) for m in s["modes"]
                    if m["sampled"]],
            "tau": [_worst(m["diagnostics"].get("tau"), max) for m in s["modes"]
                    if m["sampled"]],
            "n_draws_below": [m["n_draws_below"] for m in conv.get("modes", [])],
            "probabilities": [m.get("probability") for m in s["modes"] if m["sampled"]],
            "truth": truth, "inside90": inside, "warnings": conv["warnings"],
            "dating": (s.get("dating") or {}).get("verdict")}


def _worst(values: list | None, pick) -> float | None:
    """The worst of a mode's per-parameter diagnostics (``max`` or ``min``), NaN-free."""
    vals = [float(v) for v in values or [] if v is not None and np.isfinite(v)]
    return pick(vals) if vals else None


def totals(records: list[dict]) -> dict:
    """Fits, converged, walkers re-seeded, truths inside their 90 % intervals, times."""
    checks = [v for r in records for v in r["inside90"].values() if v is not None]
    times = [r["time_s"] for r in records]
    cpus = [r.get("cpu_s", np.nan) for r in records]
    verdicts = [str(r.get("dating")) for r in records]
    return {"fits": len(records), "converged": sum(r["converged"] for r in records),
            "verdicts": {v: verdicts.count(v) for v in sorted(set(verdicts))},
            "repaired_walkers": sum(r["repaired_walkers"] for r in records),
            "truths_checked": len(checks), "truths_inside90": int(sum(checks)),
            "time_median_s": float(np.median(times)), "time_max_s": float(np.max(times)),
            "cpu_median_s": float(np.median(cpus)), "cpu_max_s": float(np.max(cpus))}


def _fmt(values: list, digits: int = 3) -> str:
    return "[" + ", ".join("-" if v is None else f"{v:.{digits}f}" for v in values) + "]"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="campaign_out")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--only", type=int, nargs="*", help="indices of the scenes to run")
    ap.add_argument("--repeat", type=int, default=1,
                    help="noise realisations per scene (seeds seed + i + 1000 r)")
    ap.add_argument("--variables", default=None,
                    help="[sampler] variables of every fit (default: the package's)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    which = args.only if args.only else range(len(SCENES))
    records = []
    for i, r in ((i, r) for i in which for r in range(args.repeat)):
        rec = run_scene(SCENES[i], args.seed + i + 1000 * r,
                        {"variables": args.variables} if args.variables else None)
        records.append(rec)
        miss = [k for k, v in rec["inside90"].items() if v is False]
        p_true = rec["truth_mode_probability"]
        print(f"{SCENES[i].name:36s} {rec['time_s']:6.1f} s (cpu {rec['cpu_s']:5.1f} s)  "
              f"converged {rec['converged']!s:5s}"
              f"  repaired {rec['repaired_walkers']:2d}  steps {rec['steps']}  "
              f"R-hat {_fmt(rec['r_hat'])}  ESS {_fmt(rec['ess'], 0)}  "
              f"true mode p {p_true if p_true is None else round(p_true, 3)}  "
              f"{rec['dating']}  "
              f"outside 90 %: {', '.join(miss) or '-'}", flush=True)
        (out / "campaign.json").write_text(json.dumps(
            {"records": records, "totals": totals(records)}, indent=2, default=float))
    print(json.dumps(totals(records)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
