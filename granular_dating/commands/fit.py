"""``granular-dating fit``: date the impact of a scene file; write the posterior and figures."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from ..validation import InputError

EXAMPLE = """examples:
  granular-dating fit scene.toml --out results/            # fit, write results/
  granular-dating fit scene.toml --out results/ --seed 7   # another seed
  granular-dating fit scene.toml --out results/ --resume   # continue an interrupted fit
  granular-dating fit scene.toml --out results/ --force    # start again, overwrite

outputs in DIR: posterior.nc (arviz DataTree), summary.json, a2_fit.png, corner.png
(temperature_fit.png with temperatures), checkpoint.h5 (the sampler's state; --resume).
"""

#: Files of a results directory (an existing one is not overwritten without --force).
OUTPUTS: tuple[str, ...] = ("posterior.nc", "summary.json")
CHECKPOINT: str = "checkpoint.h5"


def check_results_dir(out: Path, *, overwrite: bool) -> None:
    """Refuse an ``--out`` that is not a directory, or that already holds results
    (:data:`OUTPUTS`) unless ``overwrite`` (``--force``, or ``--resume`` of a fit)."""
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a directory")
    existing = [n for n in OUTPUTS if (out / n).exists()]
    if existing and not overwrite:
        raise InputError(f"{out} already holds results ({', '.join(existing)}); use --force to "
                         "overwrite or another --out")


#: Rows of the results table, in order.
TABLE_ROWS: tuple[str, ...] = ("impact_time", "age", "delta", "tau_c0", "initial_temperature",
                               "A_alpha25", "grain_diameter")


def summary_lines(result: Any, *, truth: dict[str, Any] | None = None,
                  elapsed: float | None = None) -> list[str]:
    """The results table that ``fit`` and ``demo`` print, one layout for both.

    A header line (model with its options, seed, convergence, time), one row per quantity
    (median, 90 % interval, the injected value when ``truth`` is given, unit, flags), a row
    saying why a quantity is not available, the goodness of fit, the modes of a multimodal
    fit, and every warning of ``summary.json["warnings"]`` on its own line beginning
    ``warning:``.
    """
    from ..fitcheck import format_p  # deferred: scipy, astropy, ~3 s; not for --help

    s = result.summary()
    opts = json.loads(result.data.attrs.get("model_options", "{}") or "{}")
    model = s["model"] + ("[" + ", ".join(f"{k}={v}" for k, v in opts.items()) + "]"
                          if opts else "")
    head = f"model {model}, seed {s['seed']}, converged {s['convergence']['converged']}"
    if elapsed is not None:
        head += f", {elapsed:.0f} s"
    truth_col = f"  {'truth':>10s}" if truth is not None else ""
    lines = [head, f"  {'':20s} {'median':>10s}  {'90 % interval':>24s}{truth_col}  unit"]
    for name in TABLE_ROWS:
        e = s["parameters"].get(name)
        if not e:
            continue
        if e.get("median") is None:
            lines.append(f"  {name:20s} {e.get('note') or 'not available'}")
            continue
        flags = [f for f, on in (("prior-dominated", e.get("prior_dominated")),
                                 (f"at the {e.get('prior_edge')} prior bound",
                                  e.get("prior_edge"))) if on]
        flag = f" ({', '.join(flags)})" if flags else ""
        tv = (truth or {}).get(name)
        tv_s = (f"  {tv:10.4g}" if isinstance(tv, float) else f"  {'':10s}") if truth_col else ""
        lines.append(f"  {name:20s} {e['median']:10.4g}  [{e['q05']:10.4g}, {e['q95']:10.4g}]"
                     f"{tv_s}  {e['unit']}{flag}")
    gof = s.get("goodness_of_fit") or {}
    if gof.get("chi2") is not None:
        p = gof.get("p_value")
        lines.append(f"  goodness of fit: chi2 = {gof['chi2']:.4g} for {gof['dof']} degrees of "
                     f"freedom, {format_p(p)}" if p is not None else
                     f"  goodness of fit: chi2 = {gof['chi2']:.4g} ({gof['dof']} degrees of "
                     "freedom: no p-value)")
    if s.get("multimodal"):
        lines.append("  the impact time is multimodal:")
        for m in s["modes"]:
            if m.get("probability"):
                lines.append(f"    p = {m['probability']:.3f}: impact "
                             f"{m['impact_time_median']:.4g} [{m['impact_time_q05']:.4g}, "
                             f"{m['impact_time_q95']:.4g}] {s['time_unit']}")
    warnings = s.get("warnings", s["convergence"]["warnings"])
    lines += [f"warning: {w}" for w in warnings]
    return lines


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the sub-command."""
    p = sub.add_parser(
        "fit",
        help="date the impact of a scene (posterior, summary, figures)",
        description="Fit a scene file: posterior of the impact time, delta, tau_c(0), T0, "
        "A alpha^(2/5), the grain diameter and the age, with diagnostics.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scene", help="scene file (TOML, see docs/formats.md)")
    p.add_argument("--out", required=True, help="results directory")
    p.add_argument("--seed", type=int, help="random seed (default: the scene's [sampler] seed)")
    p.add_argument("--resume", action="store_true",
                   help="continue from DIR/checkpoint.h5 of an interrupted fit")
    p.add_argument("--force", action="store_true",
                   help="overwrite an existing results directory (and its checkpoint)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=run, interrupt_hint=interrupt_hint)


def interrupt_hint(args: argparse.Namespace) -> str:
    """What Ctrl-C (or SIGTERM) tells the user (the checkpoint is written on the way out)."""
    ck = Path(args.out) / CHECKPOINT
    return (f"the checkpoint {ck} is saved; continue with: "
            f"granular-dating fit {args.scene} --out {args.out} --resume")


def run(args: argparse.Namespace) -> int:
    """Run the sub-command."""
    from ..sampling import fit  # deferred: the sampler, seconds; not for --help

    out = Path(args.out)
    if args.resume and args.force:
        raise InputError("--resume and --force exclude each other")
    check_results_dir(out, overwrite=args.force or args.resume)
    checkpoint = out / CHECKPOINT
    if args.resume and not checkpoint.exists():
        raise InputError(f"--resume: no checkpoint {checkpoint} (run without --resume first)")
    if checkpoint.exists() and not (args.resume or args.force):
        raise InputError(f"{checkpoint} exists (an interrupted fit?): use --resume to continue "
                         "it or --force to start again")
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(f"{CHECKPOINT}.tmp"):
        stale.unlink()
    result = fit(args.scene, seed=args.seed, checkpoint=checkpoint, resume=args.resume,
                 progress=False if args.no_progress else None)
    result.save(out, force=True)
    lines = summary_lines(result)
    lines.append(f"results in {out}/ (summary.json, posterior.nc, figures)")
    print("\n".join(lines))
    return 0
