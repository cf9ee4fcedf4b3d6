"""High-statistics DSMC of the fixed-volume viscoelastic gas: the models at the noise floor.

The campaign of ``scripts/validation.py`` (20 runs of 50 000 grains per delta) measures a2 to
~1e-3 per record, as large as the stated error of ``boltzmann``; this one is built for a
noise of about 1e-4 in a2 and 3e-5 in u per record (``docs/validation.md``, *Noise floor*).
Exact contact law, records 0.01 ... 1e4 tau_c(0) (the 61 log-spaced records of the
fixed-volume validation), independent runs spawned from recorded seeds.

Stages (everything goes to ``--out DIR``, default ``out/validation_floor``):

``budget``
    Measures the collision rate and the collisions per grain up to 1e4 tau_c(0) at every
    delta of the grid (one run of ``--n`` grains each), takes the single-grain scatter of
    a2 and u per record from the shipped campaign (``granular_dating/data/boltzmann_dsmc.npz``)
    and writes the CPU budget of the full campaign (``budget.json``).
``run``
    Simulates ``--runs`` runs of ``--n`` grains for every ``--deltas``, in chunks of
    ``--chunk`` runs (resumable: a case's chunks already in ``floor_dsmc.npz`` are kept).
    Every third run (run index ``r % 3 == 2``) is *held out*: no fit of a correction may
    read it (:func:`split`); the file says which.  Provenance (git commit, seeds, N, runs,
    CPU time, whether the campaign is reduced) goes to ``provenance.json``.
``merge``
    Joins the cases of several ``run`` directories (``--sources``, one process each).
``fit-u``
    Fits the temperature correction of ``boltzmann`` (:func:`fit_u`) on the runs no
    held-out check reads and writes ``granular_dating/data/boltzmann_u_correction.json``
    (the tables of ``boltzmann`` rebuild on their next use: the file is in their key).
``compare``
    The stated bound of ``boltzmann`` certified per delta on the runs no held-out check
    reads (:func:`certify`; with ``--bias DIR ...``, runs of fewer grains, the finite-N
    allowance of :func:`finite_n_bias`), and the deviations of ``boltzmann`` and
    ``closure3`` (solved directly) from the runs' means, with z-scores (statistical errors
    only, and with the u floor of docs/validation.md), on the held-out runs and on all runs,
    and whether the stated bound holds on the held-out runs (``report.json``,
    ``section.md``).

``--write-data`` copies the runs into ``granular_dating/data/boltzmann_floor.npz`` and their
provenance, the budget, the certified bound (which :mod:`granular_dating.kinetics.validity`
reads) and the comparison into ``boltzmann_floor.json``; ``--docs`` splices
``section.md`` into ``docs/validation.md``.  Neither is the default.

Usage::

    python scripts/validation_floor.py budget
    python scripts/validation_floor.py run --deltas 0.05 0.1 0.3 --runs 150 --reduced
    python scripts/validation_floor.py run --out out/n2000 --n 2000 --seed-offset 500 \\
        --deltas 0.1 0.3 --runs 2000 --chunk 200
    python scripts/validation_floor.py merge --out out/validation_floor --sources A B
    python scripts/validation_floor.py fit-u
    python scripts/validation_floor.py compare --bias out/n2000 [--docs] [--write-data]
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import platform
import subprocess
import time
from pathlib import Path

import numpy as np

from granular_dating.kinetics.validity import (
    A2_FLOOR,
    U_FLOOR,
    Z_MAX,
    splice_section,
)

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "granular_dating" / "data"
SHIPPED_RUNS = DATA / "boltzmann_dsmc.npz"
DOC = ROOT / "docs" / "validation.md"
BEGIN = "<!-- begin: noise floor (scripts/validation_floor.py) -->"
END = "<!-- end: noise floor -->"

#: The delta grid of the full campaign (the fixed-volume validation's, up to 0.3).
DELTAS = (0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3)
TIMES = np.concatenate([[0.0], np.logspace(-2, 4, 61)])
N_PARTICLES = 100_000
#: Target noise per record: absolute in a2, relative in u.
TARGET_A2 = 1e-4
TARGET_U = 3e-5
#: The dating model's targets: max |da2| and max |du/u| over delta <= 0.3, t <= 1e4.
TARGET_A2_MODEL = 3e-4
TARGET_U_MODEL = 2e-4
#: Held-out runs: run index r with r % HOLDOUT_EVERY == HOLDOUT_EVERY - 1.
HOLDOUT_EVERY = 3
SEED_BASE = 260_000
MODELS = ("boltzmann", "closure3")
#: The stated bound of ``boltzmann`` (:func:`certify`): deviations smoothed over this many
#: consecutive records (a running mean over a factor 10^0.4 = 2.5 in t at 10 records per
#: decade), a one-sided upper limit of CERT_Z bootstrap sd per record (N_BOOT resamples of
#: the runs no held-out check reads).
SMOOTH_RECORDS = 5
CERT_Z = 2.0
N_BOOT = 200
CERT_SEED = 20261224
#: Late records (t > this, tau_c(0)) where the finite-N bias of u is measured (it has
#: settled there); the runs of fewer grains have seed offsets of their own.
BIAS_T_MIN = 10.0

log = logging.getLogger("validation_floor")


def split(n_runs: int) -> np.ndarray:
    """Mask of the held-out runs among ``n_runs`` (every third run, by index)."""
    return np.arange(n_runs) % HOLDOUT_EVERY == HOLDOUT_EVERY - 1


def key_of(delta: float) -> str:
    """Name of a case in the runs file: ``d0.1``."""
    return f"d{delta:g}"


def git_commit() -> dict:
    """The commit the campaign ran from and whether the work tree differed from it."""
    def git(*args: str) -> str:
        try:
            return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                                  check=True).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return ""
    return {"commit": git("rev-parse", "HEAD") or None,
            "dirty": bool(git("status", "--porcelain", "--untracked-files=no"))}


# --------------------------------------------------------------------------- budget
def single_grain_scatter(path: Path = SHIPPED_RUNS) -> dict:
    """Scatter of one run's a2 and u/u, times sqrt(N), per record, from a runs file.

    The standard deviation over independent runs of ``N`` grains times ``sqrt(N)``: the
    noise of one grain-equivalent; ``N_total = (scatter / target)^2`` grains reach a target.
    """
    out = {}
    with np.load(path) as z:
        t = z["t"]
        sel = t > 0
        for d in DELTAS:
            k = key_of(d)
            if k + "_a2" not in z.files:
                continue
            n = int(z[k + "_n"])
            a2, u = z[k + "_a2"][:, sel], z[k + "_u"][:, sel]
            s_a2 = a2.std(axis=0, ddof=1) * math.sqrt(n)
            s_u = (u.std(axis=0, ddof=1) / u.mean(axis=0)) * math.sqrt(n)
            out[d] = {"a2_median": float(np.median(s_a2)), "a2_p90": float(np.quantile(s_a2, .9)),
                      "u_median": float(np.median(s_u)), "u_p90": float(np.quantile(s_u, .9)),
                      "runs": int(a2.shape[0]), "n": n}
    return out


def budget(out: Path, n: int) -> dict:
    """Measure collision rates and collisions per grain; estimate the full campaign's CPU."""
    from granular_dating.simulation import monodisperse as dsmc

    dsmc.simulate(2000, [1.0], delta=0.1, seed=1)  # compile outside the timing
    scatter = single_grain_scatter()
    rows = []
    for k, d in enumerate(DELTAS):
        c0 = time.process_time()
        r = dsmc.simulate(n, TIMES, delta=d, seed=SEED_BASE - 1 - k, progress=False)
        cpu = time.process_time() - c0
        coll = float(r.collisions[-1])
        cpg = 2.0 * coll / n
        s = scatter[d]
        # grains needed per record: typical (median) and nearly every (90th percentile)
        need_a2 = (s["a2_p90"] / TARGET_A2) ** 2
        need_u = (s["u_p90"] / TARGET_U) ** 2
        need = max(need_a2, need_u)
        runs = math.ceil(need / n)
        cpu_case = runs * cpu
        rows.append({"delta": d, "collisions_per_grain_1e4": cpg, "cpu_per_run_s": cpu,
                     "collisions_per_cpu_s": coll / cpu, "scatter": s,
                     "grains_for_a2": need_a2, "grains_for_u": need_u, "runs": runs,
                     "cpu_h": cpu_case / 3600.0})
        log.info("delta %g: %.4g collisions per grain, %.3g coll/CPU-s, %d runs of %d for "
                 "the targets, %.2f CPU-h", d, cpg, coll / cpu, runs, n, cpu_case / 3600)
    res = {"n_particles": n, "target_a2": TARGET_A2, "target_u": TARGET_U, "cases": rows,
           "total_cpu_h": sum(r["cpu_h"] for r in rows),
           "machine": platform.processor() or platform.machine(),
           "note": "one run per delta timed with time.process_time on a shared 2-core machine; "
                   "scatter from the shipped 20-run campaign (90th percentile over records)"}
    out.mkdir(parents=True, exist_ok=True)
    (out / "budget.json").write_text(json.dumps(res, indent=2) + "\n")
    log.info("full campaign: %.1f CPU-h", res["total_cpu_h"])
    return res


# --------------------------------------------------------------------------- run
def _load(path: Path) -> dict:
    if not path.exists():
        return {}
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _save(path: Path, store: dict) -> None:
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **store)
    tmp.replace(path)


def run(out: Path, deltas: list[float], n: int, n_runs: int, chunk: int, reduced: bool,
        seed_offset: int = 0) -> None:
    """Simulate the cases in chunks of ``chunk`` runs (resumable), with provenance.

    Chunk ``c`` of delta ``d`` is seeded with ``SEED_BASE + 1000 * round(1000 d) +
    seed_offset + c`` (``seed_offset`` keeps the runs of another ``n`` independent of the
    main campaign's)."""
    from granular_dating.simulation import monodisperse as dsmc

    out.mkdir(parents=True, exist_ok=True)
    path, prov_path = out / "floor_dsmc.npz", out / "provenance.json"
    store = _load(path)
    prov = json.loads(prov_path.read_text()) if prov_path.exists() else {"cases": {}}
    prov.update({"git": git_commit(), "restitution": "exact", "times": "0 and 61 log-spaced "
                 "records 0.01 ... 1e4 tau_c(0)", "reduced": bool(reduced),
                 "holdout": f"run index r % {HOLDOUT_EVERY} == {HOLDOUT_EVERY - 1}",
                 "seeding": "simulate(seed=s, n_runs=chunk) per chunk: runs spawned from "
                            "numpy SeedSequence(s)"})
    store["t"] = TIMES
    for d in deltas:
        k = key_of(d)
        if k + "_n" in store and int(store[k + "_n"]) != n:
            raise SystemExit(f"{k}: the file holds runs of {int(store[k + '_n'])} grains, not {n}")
        case = prov["cases"].setdefault(k, {"delta": d, "n_particles": n, "seeds": [],
                                            "runs_per_seed": [], "cpu_s": 0.0})
        have = store[k + "_a2"].shape[0] if k + "_a2" in store else 0
        while have < n_runs:
            m = min(chunk, n_runs - have)
            seed = SEED_BASE + 1000 * int(round(d * 1000)) + seed_offset + len(case["seeds"])
            c0 = time.process_time()
            r = dsmc.simulate(n, TIMES, delta=d, restitution="exact", seed=seed, n_runs=m,
                              progress=False)
            cpu = time.process_time() - c0
            for q, arr in (("u", r.runs_u), ("a2", r.runs_a2), ("a3", r.runs_a3),
                           ("coll", r.runs_collisions)):
                store[f"{k}_{q}"] = (np.concatenate([store[f"{k}_{q}"], arr])
                                     if f"{k}_{q}" in store else arr)
            store[k + "_n"] = np.array(n)
            have += m
            store[k + "_holdout"] = split(have)
            case["seeds"].append(seed)
            case["runs_per_seed"].append(m)
            case["cpu_s"] += cpu
            case["runs"] = have
            case["collisions"] = float(np.sum(store[k + "_coll"][:, -1]))
            _save(path, store)
            prov_path.write_text(json.dumps(prov, indent=2) + "\n")
            log.info("%s: %d/%d runs, chunk %.0f CPU-s (%.3g collisions per CPU-s)", k, have,
                     n_runs, cpu, float(np.sum(r.runs_collisions[:, -1])) / cpu)


def merge(out: Path, sources: list[Path]) -> None:
    """Join the cases of several run directories (one process each) into ``out``: a case
    (delta) held by more than one must be the same runs in all of them."""
    store: dict = {}
    prov: dict = {"cases": {}, "git_of_each_source": {}}
    for src in sources:
        part = _load(src / "floor_dsmc.npz")
        p = json.loads((src / "provenance.json").read_text())
        for k, v in part.items():
            if k in store and not np.array_equal(store[k], v):
                raise SystemExit(f"{src}: {k} differs from the same case in an earlier source")
            store[k] = v
        for k, case in p.get("cases", {}).items():
            prov["cases"][k] = case
        prov["git_of_each_source"][src.name] = p.get("git")
        prov.update({k: v for k, v in p.items() if k not in ("cases", "git")})
    prov["git"] = git_commit()
    out.mkdir(parents=True, exist_ok=True)
    _save(out / "floor_dsmc.npz", store)
    (out / "provenance.json").write_text(json.dumps(prov, indent=2) + "\n")


# --------------------------------------------------------------------------- certify
def smooth(x: np.ndarray, w: int = SMOOTH_RECORDS) -> np.ndarray:
    """Running mean over ``w`` consecutive records along the last axis (the window shrinks
    at the ends)."""
    h, n = w // 2, x.shape[-1]
    c = np.concatenate([np.zeros(x.shape[:-1] + (1,)), np.cumsum(x, axis=-1)], axis=-1)
    lo = np.clip(np.arange(n) - h, 0, n)
    hi = np.clip(np.arange(n) + h + 1, 0, n)
    return (c[..., hi] - c[..., lo]) / (hi - lo)


def finite_n_bias(big: dict, small: dict[int, dict]) -> dict:
    """The O(1/N) bias of ``u`` of the campaign's runs, from runs of fewer grains.

    For each case and each smaller ``N``: ``c = N (u_N / u_big - 1)`` averaged over the
    records after :data:`BIAS_T_MIN`, with its standard error (records of a run are
    correlated: the error is that of the per-run average).  An O(1/N) bias gives one ``c``
    at every ``N`` (``chi2`` over the ``N`` of a case says whether it does); the bias of the
    campaign's mean is ``c / N_big`` with ``c`` the inverse-variance mean over the ``N``.
    Returns ``{"cases": {key: {N: {c, c_err, runs}, "c": ..., "c_err": ..., "chi2": ...}},
    "allowance_u"}``: the largest ``(|c| + CERT_Z c_err) / N_big`` over the cases, the part
    of the stated ``u`` bound the finite system adds.
    """
    t = big["t"]
    late = t > BIAS_T_MIN
    out: dict = {"cases": {}, "t_min": BIAS_T_MIN}
    for n, store in sorted(small.items()):
        for k in sorted(x[:-2] for x in store if x.endswith("_u")):
            if k + "_u" not in big:
                continue
            ub = big[k + "_u"].astype(float)
            us = store[k + "_u"].astype(float)
            mean_big = ub.mean(0)
            per_run = (us[:, late] / mean_big[late] - 1.0).mean(axis=1)
            big_run = (ub[:, late] / mean_big[late] - 1.0).mean(axis=1)
            c = float(n * per_run.mean())
            c_err = float(n * math.hypot(per_run.std(ddof=1) / math.sqrt(per_run.size),
                                         big_run.std(ddof=1) / math.sqrt(big_run.size)))
            a2_run = store[k + "_a2"][:, late].astype(float).mean(axis=1)
            a2_big = big[k + "_a2"][:, late].astype(float).mean(axis=1)
            c_a2 = float(n * (a2_run.mean() - a2_big.mean()))
            c_a2_err = float(n * math.hypot(a2_run.std(ddof=1) / math.sqrt(a2_run.size),
                                            a2_big.std(ddof=1) / math.sqrt(a2_big.size)))
            out["cases"].setdefault(k, {})[str(n)] = {"c": c, "c_err": c_err,
                                                      "c_a2": c_a2, "c_a2_err": c_a2_err,
                                                      "runs": int(us.shape[0])}
    allowance = a2_bias = 0.0
    for k, case in out["cases"].items():
        n_big = int(big[k + "_n"])
        for v in case.values():
            a2_bias = max(a2_bias, (abs(v["c_a2"]) + CERT_Z * v["c_a2_err"]) / n_big)
        cs = np.array([v["c"] for v in case.values()])
        w = 1.0 / np.array([v["c_err"] for v in case.values()]) ** 2
        c = float(np.sum(w * cs) / w.sum())
        case.update({"c": c, "c_err": float(w.sum() ** -0.5),
                     "chi2": float(np.sum(w * (cs - c) ** 2)), "n_big": int(big[k + "_n"])})
        allowance = max(allowance, (abs(c) + CERT_Z * case["c_err"]) / case["n_big"])
    out["allowance_u"] = allowance
    out["a2_bias_limit"] = a2_bias
    return out


def certify_case(store: dict, k: str) -> dict:
    """The stated bound of ``boltzmann`` at one delta, from the runs no held-out check reads.

    Per record, the smoothed deviation (:func:`smooth`) plus :data:`CERT_Z` bootstrap sd
    over the runs is an upper limit ``U(t)`` of the true deviation.  ``u_rel`` is the
    largest ``U_u``; the ``a2`` part is the envelope ``a2_rel |a2_model(t)| + a2_abs`` that
    covers every ``U_a2(t)`` with the least mean over the records (a linear program in two
    unknowns), so that the likelihood's envelope keeps the model's shape: exact at
    ``t = 0``, where the gas is Maxwellian.
    """
    from scipy.optimize import linprog

    from granular_dating import evolve

    t = store["t"]
    sel = t > 0
    d = float(k[1:])
    rng = np.random.default_rng([CERT_SEED, int(round(d * 1e6))])  # one stream per case
    ev = evolve(t, d, model="boltzmann", accelerate=False)
    a2m, um = ev.a2[sel], ev.u[sel]
    fit = ~store[k + "_holdout"]
    a2_runs = store[k + "_a2"][fit][:, sel].astype(float)
    u_runs = store[k + "_u"][fit][:, sel].astype(float)
    n = a2_runs.shape[0]

    def dev(idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (smooth(a2m - a2_runs[idx].mean(0)), smooth(um / u_runs[idx].mean(0) - 1.0))

    s_a2, s_u = dev(np.arange(n))
    boot = [dev(rng.integers(0, n, n)) for _ in range(N_BOOT)]
    up_a2 = np.abs(s_a2) + CERT_Z * np.std([b[0] for b in boot], axis=0)
    up_u = np.abs(s_u) + CERT_Z * np.std([b[1] for b in boot], axis=0)
    aa = np.abs(a2m)
    lp = linprog(c=[aa.mean(), 1.0], A_ub=-np.stack([aa, np.ones_like(aa)], axis=1),
                 b_ub=-up_a2, bounds=[(0, None), (0, None)], method="highs")
    a2_rel, a2_abs = (float(x) for x in lp.x)
    return {"delta": d, "fit_runs": int(n), "a2_rel": a2_rel, "a2_abs": a2_abs,
            "u_rel_deviation": float(up_u.max()),
            "max_a2": float(np.max(a2_rel * aa + a2_abs))}


def certify(store: dict, bias: dict | None) -> dict:
    """The stated bound of ``boltzmann`` per simulated delta (:func:`certify_case`), with the
    finite-N allowance of :func:`finite_n_bias` added to ``u_rel``."""
    keys = sorted((x[:-3] for x in store if x.endswith("_a2")), key=lambda s: float(s[1:]))
    cases = [certify_case(store, k) for k in keys]
    allow = bias["allowance_u"] if bias else U_FLOOR
    for c in cases:
        c["u_rel"] = c["u_rel_deviation"] + allow
    return {"delta": [c["delta"] for c in cases], "a2_rel": [c["a2_rel"] for c in cases],
            "a2_abs": [c["a2_abs"] for c in cases], "u_rel": [c["u_rel"] for c in cases],
            "u_finite_n_allowance": allow, "cases": cases, "finite_n_bias": bias,
            "rule": (f"per delta, on the runs no held-out check reads: deviations smoothed over "
                     f"{SMOOTH_RECORDS} records plus {CERT_Z:g} bootstrap sd ({N_BOOT} "
                     "resamples of the runs) per record; u_rel their largest plus the finite-N "
                     "allowance; a2 the least-mean envelope a2_rel |a2| + a2_abs covering them")}


# --------------------------------------------------------------------------- fit-u
U_FILE = DATA / "boltzmann_u_correction.json"
#: Starting point of the temperature correction's fit: (e_inf, delta_c, ln t_u).
U_START = (1e-4, 0.07, math.log(10.0))


def _base_u(store: dict) -> dict[str, np.ndarray]:
    """``u`` of the base of ``boltzmann`` (uncorrected) per case, at the records ``t > 0``."""
    from granular_dating.kinetics import boltzmann, get_solver

    c = boltzmann.correction()
    base = get_solver(c.base)
    t = store["t"]
    return {x[:-3]: base(t, float(x[1:-3]), restitution=c.restitution)[0][t > 0]
            for x in store if x.endswith("_a2")}


def _u_offsets(store: dict, u_base: dict[str, np.ndarray],
               idx: dict[str, np.ndarray] | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(deltas, t, y, e)``: ``y = ln <u>_DSMC - ln u_base`` per case and record ``t > 0``
    over the runs no held-out check reads (``idx``: which of them, for a bootstrap), ``e``
    its standard error; ``u_base`` from :func:`_base_u`."""
    t = store["t"]
    sel = t > 0
    keys = sorted(u_base, key=lambda q: float(q[1:]))
    deltas, ys, es = [], [], []
    for k in keys:
        runs = store[k + "_u"][~store[k + "_holdout"]][:, sel].astype(float)
        if idx is not None:
            runs = runs[idx[k]]
        mean = runs.mean(0)
        deltas.append(float(k[1:]))
        ys.append(np.log(mean / u_base[k]))
        es.append(runs.std(0, ddof=1) / math.sqrt(runs.shape[0]) / mean)
    return np.array(deltas), t[sel], np.array(ys), np.array(es)


def _fit_offsets(deltas: np.ndarray, t: np.ndarray, y: np.ndarray, e: np.ndarray
                 ) -> tuple[np.ndarray, float]:
    """Weighted least squares of ``epsilon(delta) (1 - exp(-t/t_u))`` (the form of
    :class:`granular_dating.kinetics.boltzmann.UCorrection`) to ``y``: the parameters
    ``(e_inf, delta_c, t_u)`` and the chi-square (records taken as independent)."""
    from scipy.optimize import least_squares

    from granular_dating.kinetics.boltzmann import UCorrection

    def resid(p: np.ndarray) -> np.ndarray:
        uc = UCorrection(p[0], abs(p[1]), math.exp(p[2]))
        m = uc.epsilon(deltas)[:, None] * -np.expm1(-t / uc.t_u)[None, :]
        return ((y - m) / e).ravel()

    r = least_squares(resid, np.array(U_START), x_scale=[1e-4, 0.05, 1.0])
    return np.array([r.x[0], abs(r.x[1]), math.exp(r.x[2])]), float(np.sum(r.fun**2))


def fit_u(store: dict, n_boot: int = N_BOOT, path: Path | None = U_FILE) -> dict:
    """Fit the temperature correction of ``boltzmann`` on the runs no held-out check reads,
    with bootstrap errors over the runs, and write it to ``path`` (default
    ``granular_dating/data/boltzmann_u_correction.json``; None: write nothing)."""
    u_base = _base_u(store)
    deltas, t, y, e = _u_offsets(store, u_base)
    p, chi2 = _fit_offsets(deltas, t, y, e)
    rng = np.random.default_rng([CERT_SEED, 1])
    n_fit = {k[:-3]: int((~store[k[:-3] + "_holdout"]).sum()) for k in store
             if k.endswith("_a2")}
    boot = []
    for _ in range(n_boot):
        idx = {k: rng.integers(0, n, n) for k, n in n_fit.items()}
        boot.append(_fit_offsets(*_u_offsets(store, u_base, idx))[0])
    sd = np.std(boot, axis=0) if boot else np.full(3, np.nan)
    out = {"e_inf": float(p[0]), "delta_c": float(p[1]), "t_u": float(p[2]),
           "bootstrap_sd": {"e_inf": float(sd[0]), "delta_c": float(sd[1]), "t_u": float(sd[2])},
           "chi2": chi2, "records": int(y.size),
           "fit_runs": {k: n_fit[k] for k in sorted(n_fit, key=lambda q: float(q[1:]))},
           "note": ("u = u_base exp(epsilon(delta) (1 - exp(-t/t_u))), epsilon = e_inf delta^2 "
                    "/ (delta^2 + delta_c^2); ln <u>_DSMC - ln u_base fitted by weighted least "
                    "squares over the records t > 0 of the runs no held-out check reads"),
           "source": "scripts/validation_floor.py fit-u, data "
                     "granular_dating/data/boltzmann_floor.npz"}
    if path is None:
        return out
    path.write_text(json.dumps(out, indent=2) + "\n")
    from granular_dating.kinetics import boltzmann

    boltzmann.u_correction.cache_clear()
    log.info("u correction: e_inf %.3g +- %.2g, delta_c %.3g +- %.2g, t_u %.3g +- %.2g "
             "(chi2 %.0f over %d records)", p[0], sd[0], p[1], sd[1], p[2], sd[2], chi2, y.size)
    return out


# --------------------------------------------------------------------------- compare
def moments(store: dict, k: str, mask: np.ndarray | None = None) -> dict:
    """Means and standard errors over the selected runs of one case."""
    out = {}
    for q in ("u", "a2"):
        runs = store[f"{k}_{q}"] if mask is None else store[f"{k}_{q}"][mask]
        out[q] = runs.mean(axis=0)
        out[q + "_err"] = runs.std(axis=0, ddof=1) / math.sqrt(runs.shape[0])
    out["runs"] = int((store[k + "_a2"] if mask is None else store[k + "_a2"][mask]).shape[0])
    return out


def deviations(model: str, delta: float, t: np.ndarray, sim: dict,
               bound: tuple[float, float, float] | None = None) -> dict:
    """Errors of ``model`` against ``sim`` at ``t > 0`` with z-scores, and how they stand to
    ``bound = (a2_rel, a2_abs, u_rel)`` when given."""
    from granular_dating import evolve

    ev = evolve(t, delta, model=model, accelerate=False)
    sel = t > 0
    da2 = ev.a2[sel] - sim["a2"][sel]
    du = ev.u[sel] / sim["u"][sel] - 1.0
    e_a2 = sim["a2_err"][sel]
    e_u = sim["u_err"][sel] / sim["u"][sel]
    z_a2, z_u = np.abs(da2) / e_a2, np.abs(du) / e_u
    z_u_floor = np.abs(du) / np.hypot(e_u, U_FLOOR / Z_MAX)
    rec = {"max_abs_a2_error": float(np.max(np.abs(da2))),
           "max_rel_u_error": float(np.max(np.abs(du))),
           "t_of_max_a2": float(t[sel][np.argmax(np.abs(da2))]),
           "t_of_max_u": float(t[sel][np.argmax(np.abs(du))]),
           "max_z_a2": float(z_a2.max()), "max_z_u": float(z_u.max()),
           "mean_z2_a2": float(np.mean(z_a2**2)), "mean_z2_u": float(np.mean(z_u**2)),
           "max_z_u_with_floor": float(z_u_floor.max()),
           "median_a2_noise": float(np.median(e_a2)), "median_u_noise": float(np.median(e_u))}
    if bound is not None:
        a2_rel, a2_abs, u_rel = bound
        b_a2 = a2_rel * np.abs(ev.a2[sel]) + a2_abs
        ok_a2, ok_u = np.abs(da2) <= b_a2, np.abs(du) <= u_rel
        # a deviation beyond the bound by more than Z_MAX of its noise violates it (the
        # family-wise criterion of docs/validation.md); within the noise it is not resolved
        ex_a2 = float(np.max((np.abs(da2) - b_a2) / np.hypot(e_a2, A2_FLOOR)))
        ex_u = float(np.max((np.abs(du) - u_rel) / e_u))
        rec["fraction_within_bound"] = [float(ok_a2.mean()), float(ok_u.mean())]
        rec["bound_excess_z"] = [ex_a2, ex_u]
        rec["stated_bound_holds"] = bool(max(ex_a2, ex_u) <= Z_MAX)
    return rec


def _interpolation_check(store: dict, cert: dict) -> list[dict]:
    """At each inner simulated delta, the bound interpolated linearly from its two neighbours
    against that delta's held-out runs: does a bound linear in delta hold between nodes?"""
    t = store["t"]
    out = []
    d = cert["delta"]
    for j in range(1, len(d) - 1):
        w = (d[j] - d[j - 1]) / (d[j + 1] - d[j - 1])
        bound = tuple((1 - w) * cert[q][j - 1] + w * cert[q][j + 1]
                      for q in ("a2_rel", "a2_abs", "u_rel"))
        k = key_of(d[j])
        sim = moments(store, k, store[k + "_holdout"])
        r = deviations("boltzmann", d[j], t, sim, bound)
        out.append({"delta": d[j], "bound": list(bound), "bound_excess_z": r["bound_excess_z"],
                    "fraction_within_bound": r["fraction_within_bound"]})
    return out


def _small_n_stores(dirs: list[Path]) -> dict[int, dict]:
    """The runs of fewer grains (``run --n N --seed-offset ...`` into each of ``dirs``)."""
    out = {}
    for d in dirs:
        store = _load(d / "floor_dsmc.npz")
        ns = {int(store[k]) for k in store if k.endswith("_n")}
        if len(ns) != 1:
            raise SystemExit(f"{d}: expected runs of one N, found {sorted(ns)}")
        out[ns.pop()] = store
    return out


def compare(out: Path, bias_dirs: list[Path] | None = None) -> dict:
    """The certified bound of ``boltzmann`` and the deviations of the models on the
    held-out runs and on all runs of every case."""
    store = _load(out / "floor_dsmc.npz")
    prov_path = out / "provenance.json"
    prov = json.loads(prov_path.read_text()) if prov_path.exists() else {}
    t = store["t"]
    bias = finite_n_bias(store, _small_n_stores(bias_dirs)) if bias_dirs else None
    cert = certify(store, bias)
    report: dict = {"reduced": prov.get("reduced"), "certified_bound": cert, "cases": {}}
    for i, k in enumerate(sorted((x[:-3] for x in store if x.endswith("_a2")),
                                 key=lambda s: float(s[1:]))):
        d = float(k[1:])
        hold = store[k + "_holdout"]
        entry = {"delta": d, "n_particles": int(store[k + "_n"]), "runs": int(hold.size),
                 "held_out_runs": int(hold.sum())}
        bound = (cert["a2_rel"][i], cert["a2_abs"][i], cert["u_rel"][i])
        for part, mask in (("held_out", hold), ("all", None)):
            sim = moments(store, k, mask)
            entry[part] = {m: deviations(m, d, t, sim, bound if m == "boltzmann" else None)
                           for m in MODELS}
        report["cases"][k] = entry
        for m in MODELS:
            a, h = entry["all"][m], entry["held_out"][m]
            log.info("%s %s: all runs |da2| %.2e (z %.1f), |du/u| %.2e (z %.1f); held out "
                     "|da2| %.2e (z %.1f), |du/u| %.2e (z %.1f)", k, m, a["max_abs_a2_error"],
                     a["max_z_a2"], a["max_rel_u_error"], a["max_z_u"], h["max_abs_a2_error"],
                     h["max_z_a2"], h["max_rel_u_error"], h["max_z_u"])
        c = cert["cases"][i]
        log.info("%s certified: a2 <= %.3g |a2| + %.2e (at most %.2e), u <= %.2e", k,
                 c["a2_rel"], c["a2_abs"], c["max_a2"], c["u_rel"])
    report["interpolation_check"] = _interpolation_check(store, cert)
    if bias_dirs:
        report["finite_n_provenance"] = {
            str(p): json.loads((p / "provenance.json").read_text()) for p in bias_dirs}
    (out / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    (out / "section.md").write_text(section(report, prov, _budget_or_none(out)))
    return report


def ship(src: Path, dst: Path) -> None:
    """Copy the runs into the package, their floats as float32: 6e-8 relative, far below
    the noise of a record (1e-4 in a2, 3e-5 in u), at half the size (the times stay float64)."""
    store = _load(src)
    _save(dst, {k: v.astype(np.float32) if v.dtype == np.float64 and k != "t" else v
                for k, v in store.items()})


def _budget_or_none(out: Path) -> dict | None:
    p = out / "budget.json"
    return json.loads(p.read_text()) if p.exists() else None


def section(report: dict, prov: dict, bud: dict | None) -> str:
    """The *Noise floor* section of docs/validation.md."""
    lines = [BEGIN, "", "## Noise floor: the models against a high-statistics campaign", "",
             "*Generated by `scripts/validation_floor.py compare --docs`.* Exact contact law, "
             "records 0.01 ... 1e4 tau_c(0) (61 log-spaced), independent runs from recorded "
             "seeds; every third run is held out from any fit of a correction. Target noise "
             f"per record: {TARGET_A2:g} in a2, {TARGET_U:g} in u/u.", ""]
    if bud:
        lines += ["### CPU budget of the full campaign", "",
                  f"Measured with one run of {bud['n_particles']} grains per delta "
                  "(`time.process_time`, shared 2-core machine); single-grain scatter "
                  "(std over runs times sqrt(N), 90th percentile over the records) from the "
                  "shipped 20-run campaign. Grains per delta = max over a2 and u of "
                  "(scatter / target)^2.", "",
                  "| delta | collisions per grain to 1e4 | collisions per CPU-s | scatter a2 "
                  "| scatter u/u | grains for a2 | grains for u | runs | CPU-h |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for r in bud["cases"]:
            s = r["scatter"]
            lines.append(f"| {r['delta']:g} | {r['collisions_per_grain_1e4']:.4g} | "
                         f"{r['collisions_per_cpu_s']:.3g} | {s['a2_p90']:.2f} | "
                         f"{s['u_p90']:.2f} | {r['grains_for_a2']:.2g} | "
                         f"{r['grains_for_u']:.2g} | {r['runs']} | {r['cpu_h']:.2f} |")
        lines += ["", f"**Total: about {bud['total_cpu_h']:.0f} CPU-hours** "
                  f"({bud['total_cpu_h'] / 2:.0f} h on both cores of a free 2-core machine). "
                  "The temperature target dominates at delta >= 0.05 (the run-to-run scatter "
                  "of the accumulated energy loss grows with delta), the a2 target at small "
                  "delta, where each grain collides most often. At a noise of 3e-5 in u the "
                  "O(1/N) bias of the finite Kac system (docs/validation.md, *What is "
                  "simulated*) must be measured too, not assumed: a quarter of the runs again "
                  "at N/4 grains (bias four times larger) adds about a quarter to the budget.",
                  ""]
    reduced = report.get("reduced")
    cases = report["cases"]
    cert = report.get("certified_bound")
    if cert:
        lines += _certified_lines(cert, report.get("interpolation_check"),
                                  {round(r["delta"], 6): r["runs"] for r in bud["cases"]}
                                  if bud else None)
    lines += _u_correction_lines(cases)
    lines += ["### Deviations" + (" (REDUCED campaign)" if reduced else ""), ""]
    if reduced:
        runs = ", ".join(f"delta = {c['delta']:g}: {c['runs']} runs of {c['n_particles']}"
                         for c in cases.values())
        lines += [f"**This is a reduced campaign** ({runs}), not the full one budgeted above: "
                  "its noise per record is larger than the targets (the `noise` columns), "
                  "and only these deltas are covered.", ""]
    git = prov.get("git", {})
    cpu = sum(c.get("cpu_s", 0.0) for c in prov.get("cases", {}).values())
    lines += [f"Provenance: commit `{git.get('commit')}`"
              f"{' (work tree modified)' if git.get('dirty') else ''}, "
              f"{cpu / 60:.0f} CPU-minutes; seeds per case in the provenance file.", "",
              "z: deviation over the standard error of the mean over the runs (statistical "
              "only; `z(u) floor` adds the finite-N floor of the table above). Stated bound of "
              "`boltzmann`: the fraction of records within it (a2, u), and the largest excess "
              "over it in units of the noise, `(|dev| - bound) / sigma`; the bound is violated "
              f"where that exceeds {Z_MAX:g}.", "",
              "| delta | runs | model | max abs a2 error | max rel u error | max z(a2) | "
              "max z(u) | z(u) floor | mean z2 (a2, u) | noise a2, u | within stated bound | "
              "excess z (a2, u) |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for part, label in (("held_out", "held out"), ("all", "all")):
        for c in cases.values():
            for m, r in c[part].items():
                runs = c["held_out_runs"] if part == "held_out" else c["runs"]
                fr = r.get("fraction_within_bound")
                lines.append(
                    f"| {c['delta']:g} | {runs} ({label}) | {m} | {r['max_abs_a2_error']:.2g} | "
                    f"{r['max_rel_u_error']:.2g} | {r['max_z_a2']:.1f} | {r['max_z_u']:.1f} | "
                    f"{r['max_z_u_with_floor']:.1f} | {r['mean_z2_a2']:.1f}, "
                    f"{r['mean_z2_u']:.1f} | {r['median_a2_noise']:.1e}, "
                    f"{r['median_u_noise']:.1e} | "
                    + (f"{100 * fr[0]:.0f} %, {100 * fr[1]:.0f} % | "
                       f"{r['bound_excess_z'][0]:.1f}, {r['bound_excess_z'][1]:.1f}" if fr
                       else "- | -") + " |")
    lines += ["", *_verdict(cases), "", END, ""]
    return "\n".join(lines)


def _u_correction_lines(cases: dict) -> list[str]:
    """The temperature correction of ``boltzmann`` (``fit-u``) and what it changed: the
    held-out u deviation of its base (``closure3``, the u before the correction) beside the
    corrected one."""
    if not U_FILE.exists():
        return []
    uc = json.loads(U_FILE.read_text())
    sd = uc["bootstrap_sd"]
    runs = ", ".join(f"{k[1:]}: {n}" for k, n in uc["fit_runs"].items())
    lines = ["### The temperature's correction", "",
             "`boltzmann`'s u is its base's times `exp(epsilon(delta) (1 - exp(-t/t_u)))`, "
             "`epsilon = e_inf delta^2 / (delta^2 + delta_c^2)` (`fit-u`, weighted least "
             "squares of `ln <u>_DSMC - ln u_base` over every record of every delta, on the "
             f"runs no held-out check reads; {runs}): e_inf = {uc['e_inf']:.3g} +- "
             f"{sd['e_inf']:.2g}, delta_c = {uc['delta_c']:.3g} +- {sd['delta_c']:.2g}, "
             f"t_u = {uc['t_u']:.3g} +- {sd['t_u']:.2g} tau_c(0) (bootstrap over the runs). "
             "The base cools slightly too fast while the distribution relaxes (t ~ 1-100 "
             "tau_c(0)) and keeps the offset; the form vanishes at t = 0 and as delta -> 0 and "
             "is constant once the gas is quasi-steady. On the held-out runs, before (the "
             "base) and after:", "",
             "| delta | held-out runs | max abs du/u before | after | max z(u) before | after |",
             "| --- | --- | --- | --- | --- | --- |"]
    for c in cases.values():
        b, a = c["held_out"]["closure3"], c["held_out"]["boltzmann"]
        lines.append(f"| {c['delta']:g} | {c['held_out_runs']} | {b['max_rel_u_error']:.2g} | "
                     f"{a['max_rel_u_error']:.2g} | {b['max_z_u']:.1f} | {a['max_z_u']:.1f} |")
    return [*lines, ""]


def _verdict(cases: dict) -> list[str]:
    """What the comparison resolves, in one paragraph per model."""
    out = []
    for m in MODELS:
        rows = [(c["delta"], c["all"][m]) for c in cases.values()]
        za = max(r["max_z_a2"] for _, r in rows)
        zu = max(r["max_z_u"] for _, r in rows)
        ea = max(r["max_abs_a2_error"] for _, r in rows)
        eu = max(r["max_rel_u_error"] for _, r in rows)
        na = max(r["median_a2_noise"] for _, r in rows)
        nu = max(r["median_u_noise"] for _, r in rows)
        resolved = [f"{q} at delta = {d:g} (max z {r[k]:.1f})" for d, r in rows
                    for q, k in (("a2", "max_z_a2"), ("u", "max_z_u")) if r[k] > Z_MAX]
        out.append(f"* `{m}` over all runs: max |da2| = {ea:.2g} (max z {za:.1f}), max |du/u| = "
                   f"{eu:.2g} (max z {zu:.1f}), at a noise of up to {na:.1e} in a2 and "
                   f"{nu:.1e} in u/u per record; " + (
                       "deviations resolved beyond the noise (|z| > " + f"{Z_MAX:g}): "
                       + "; ".join(resolved) if resolved else
                       f"no deviation is resolved beyond the noise (|z| <= {Z_MAX:g}): the "
                       f"model's error is below about {Z_MAX:g} sigma, i.e. "
                       f"{Z_MAX * na:.1g} in a2 and {Z_MAX * nu:.1g} in u/u, here."))
    rows = [c["all"]["boltzmann"] for c in cases.values()]
    ea = max(r["max_abs_a2_error"] for r in rows)
    eu = max(r["max_rel_u_error"] for r in rows)
    within = ea <= TARGET_A2_MODEL and eu <= TARGET_U_MODEL
    out += ["", f"Over all runs the largest deviations of `boltzmann` are {ea:.2g} in a2 and "
            f"{eu:.2g} in u/u, {'within' if within else 'beyond'} the targets "
            f"({TARGET_A2_MODEL:g} and {TARGET_U_MODEL:g}). Its a2 correction is the fit of "
            "the 20-run campaign (`scripts/validation.py`), its temperature correction this "
            "campaign's (`fit-u`, above); its stated bound is the certified one above."]
    return out


def _certified_lines(cert: dict, report_interp: list[dict] | None = None,
                     budget_runs: dict[float, int] | None = None) -> list[str]:
    """The certified bound's table and how it was made."""
    lines = ["### The stated bound of `boltzmann`", "",
             f"Certified per delta on the runs no held-out check reads "
             f"(`kinetics.validity.StatedBound`): the deviation of `boltzmann` from the runs' "
             f"mean, smoothed over {SMOOTH_RECORDS} consecutive records (a factor "
             f"{10 ** ((SMOOTH_RECORDS - 1) / 10):.2g} in t), plus {CERT_Z:g} standard "
             f"deviations of it over {N_BOOT} bootstrap resamples of the runs, is an upper "
             "limit of the model's error at each record. `u_rel` is the largest of them plus "
             "the finite-N allowance below; for a2, `a2_rel |a2(t)| + a2_abs` is the envelope "
             "of the model's shape (exact at t = 0, where the gas is Maxwellian) that covers "
             "every record's limit with the least mean (a linear program). Between the "
             "simulated deltas the bound is linear in delta (the likelihood's envelope and the "
             "model-bias warning).", "",
             "| delta | runs read (of the budget's two thirds) | a2_rel | a2_abs | stated max abs "
             "a2 error | u_rel |",
             "| --- | --- | --- | --- | --- | --- |"]
    budget_runs = budget_runs or {}
    for c in cert["cases"]:
        full = budget_runs.get(round(c["delta"], 6))
        of = f" ({(2 * full) // 3})" if full else ""
        lines.append(f"| {c['delta']:g} | {c['fit_runs']}{of} | {c['a2_rel']:.2g} | "
                     f"{c['a2_abs']:.2g} | {c['max_a2']:.2g} | {c['u_rel']:.2g} |")
    stated_a2 = max(c["max_a2"] for c in cert["cases"])
    stated_u = max(c["u_rel"] for c in cert["cases"])
    lines += ["", f"Over the simulated deltas: at most {stated_a2:.2g} in a2 and {stated_u:.2g} "
              f"in u/u, against the targets {TARGET_A2_MODEL:g} and {TARGET_U_MODEL:g}"
              + (" (met)." if stated_a2 <= TARGET_A2_MODEL and stated_u <= TARGET_U_MODEL else
                 " (" + "; ".join(
                     [f"a2 above at delta = {c['delta']:g}" for c in cert["cases"]
                      if c["max_a2"] > TARGET_A2_MODEL]
                     + [f"u above at delta = {c['delta']:g}" for c in cert["cases"]
                        if c["u_rel"] > TARGET_U_MODEL]) + ")."), ""]
    short = [f"{c['delta']:g}" for c in cert["cases"]
             if budget_runs.get(round(c["delta"], 6), 0) * 2 // 3 > c["fit_runs"]]
    if short:
        lines += ["Each limit is the model's error plus the noise of the runs read: where they "
                  "are fewer than budgeted (delta = " + ", ".join(short) + ") the bound is "
                  "looser than the model need be. Where the model's own deviation is resolved "
                  "(the `max z` columns below) it is the model's.", ""]
    interp = report_interp
    if interp:
        lines += ["**Between the simulated deltas.** At each inner delta, the bound interpolated "
                  "from its two neighbours against that delta's held-out runs (largest excess "
                  "over it in noise units, a2 and u; it is violated beyond "
                  f"{Z_MAX:g}): " + "; ".join(
                      f"{c['delta']:g}: {c['bound_excess_z'][0]:.1f}, "
                      f"{c['bound_excess_z'][1]:.1f}" for c in interp) + ".", ""]
    bias = cert.get("finite_n_bias")
    if bias:
        parts = [f"{k}: c = {v['c']:.2f} +- {v['c_err']:.2f} (" + ", ".join(
            f"N = {n}: {w['c']:.2f} +- {w['c_err']:.2f}, {w['runs']} runs"
            for n, w in v.items() if n.isdigit()) + f"; chi2 {v['chi2']:.1f})"
            for k, v in bias["cases"].items()]
        lines += [f"**Finite-N bias.** The simulated T(t) of N grains differs from the "
                  f"Boltzmann equation's by O(1/N) (docs/validation.md, *What is simulated*). "
                  f"Runs of fewer grains measure `c = N (u_N / u - 1)` over the records after "
                  f"t = {bias['t_min']:g} tau_c(0), where it has settled: "
                  + "; ".join(parts) + ". One c at both N is the 1/N law; the finite gas "
                  f"cools faster. The allowance `(|c| + {CERT_Z:g} sd) / N` is "
                  f"{cert['u_finite_n_allowance']:.2g} at the campaign's N, added to every "
                  "`u_rel`. The same runs put the bias of a2 at the campaign's N below "
                  f"{bias['a2_bias_limit']:.1g} (late records, `(|c_a2| + {CERT_Z:g} sd) / N`), "
                  "far below the a2 bound.", ""]
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stage", choices=["budget", "run", "merge", "fit-u", "compare"])
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "validation_floor")
    ap.add_argument("--deltas", type=float, nargs="+", default=list(DELTAS))
    ap.add_argument("--n", type=int, default=N_PARTICLES, help="grains per run")
    ap.add_argument("--runs", type=int, default=None,
                    help="runs per delta (default: the budget's, else 400)")
    ap.add_argument("--chunk", type=int, default=30, help="runs per saved chunk")
    ap.add_argument("--seed-offset", type=int, default=0,
                    help="added to every chunk's seed (runs of another --n: 500, 700)")
    ap.add_argument("--reduced", action="store_true",
                    help="mark the campaign as reduced (fewer runs or deltas than budgeted)")
    ap.add_argument("--docs", action="store_true", help="splice section.md into the docs")
    ap.add_argument("--sources", type=Path, nargs="+", default=[],
                    help="merge: the run directories whose cases go into --out")
    ap.add_argument("--bias", type=Path, nargs="*", default=None,
                    help="compare: run directories of fewer grains (the finite-N bias of u)")
    ap.add_argument("--write-data", action="store_true",
                    help="ship the runs and provenance in granular_dating/data")
    a = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    if a.stage == "budget":
        budget(a.out, a.n)
    elif a.stage == "run":
        run(a.out, a.deltas, a.n, a.runs or 400, a.chunk, a.reduced, a.seed_offset)
    elif a.stage == "merge":
        merge(a.out, a.sources)
    elif a.stage == "fit-u":
        fit_u(_load(a.out / "floor_dsmc.npz"))
    else:
        report = compare(a.out, a.bias)
        if a.docs:
            DOC.write_text(splice_section(DOC.read_text(), (a.out / "section.md").read_text()
                                          .rstrip("\n"), BEGIN, END))
        if a.write_data:
            ship(a.out / "floor_dsmc.npz", DATA / "boltzmann_floor.npz")
            shipped = {"provenance": json.loads((a.out / "provenance.json").read_text()),
                       "budget": _budget_or_none(a.out),
                       "certified_bound": report.pop("certified_bound"),
                       "report": report}
            (DATA / "boltzmann_floor.json").write_text(json.dumps(shipped, indent=1) + "\n")


if __name__ == "__main__":
    main()
