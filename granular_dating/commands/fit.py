"""``granular-dating fit``: date the impact of a scene file; write the posterior and figures."""

from __future__ import annotations

import argparse
from pathlib import Path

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
    from ..sampling import fit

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
    s = result.summary()
    p = s["parameters"]
    lines = [f"model {s['model']}, seed {s['seed']}, converged {s['convergence']['converged']}"]
    for name in ("impact_time", "age", "delta", "tau_c0", "initial_temperature", "A_alpha25",
                 "grain_diameter"):
        e = p.get(name)
        if e and e.get("median") is not None:
            flag = " (prior-dominated)" if e.get("prior_dominated") else ""
            lines.append(f"  {name:20s} {e['median']:.5g}  [{e['q05']:.5g}, {e['q95']:.5g}] "
                         f"{e['unit']}{flag}")
    if s.get("multimodal"):
        lines.append("  impact time is multimodal:")
        for m in s["modes"]:
            if m.get("probability"):
                lines.append(f"    p={m['probability']:.3f}  impact {m['impact_time_median']:.5g}"
                             f" [{m['impact_time_q05']:.5g}, {m['impact_time_q95']:.5g}]")
    for w in s["convergence"]["warnings"]:
        lines.append(f"  warning: {w}")
    lines.append(f"results in {out}/ (summary.json, posterior.nc, figures)")
    print("\n".join(lines))
    return 0
