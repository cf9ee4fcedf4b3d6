"""``granular-dating demo``: the default impact analysis, end to end (granular_dating.demo)."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from .fit import check_results_dir

EXAMPLE = """examples:
  granular-dating demo                      # writes demo-out/
  granular-dating demo --out my-demo        # another directory
  granular-dating demo --force              # run again into an existing demo-out/
  granular-dating plot demo-out             # redraw its figures later

What it does: an icy ring-particle debris cloud (scene 'icy_impact', docs/scenes.md) is
observed every 2 days for 60 days; a2 and T at each epoch come from the forward model
plus the noise of 1e6 measured grain velocities (seeded, so always the same data). The
impact time, delta, tau_c(0), T0, A alpha^(2/5) and the grain diameter are fitted with a
progress bar, and DIR gets scene.toml + observations.csv (re-fit them with
'granular-dating fit DIR/scene.toml --out ...'), truth.json (the injected values),
summary.json, posterior.nc and the figures (a2_fit.png first).
"""

def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the sub-command."""
    p = sub.add_parser(
        "demo",
        help="the default impact analysis, end to end (about a minute)",
        description="Date a synthetic but realistic impact: make the observing campaign of "
        "an icy debris cloud, fit it, write summary.json and the posterior plots.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", default="demo-out", help="results directory (default: demo-out)")
    p.add_argument("--force", action="store_true",
                   help="overwrite the results of an earlier run in --out")
    p.add_argument("--seed", type=int, default=None,
                   help="seed of the campaign's noise and of the fit (default 2026)")
    p.add_argument("--quick", action="store_true",
                   help="tiny sampler, relaxed convergence criteria: a pipeline check only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the sub-command."""
    from .. import demo

    out = Path(args.out)
    check_results_dir(out, overwrite=args.force)
    seed = demo.SEED if args.seed is None else args.seed
    start = time.perf_counter()
    print(f"granular-dating demo: {demo.SCENE} cloud, campaign of "
          f"{demo.epochs().size} epochs, seed {seed}; writing {out}/", flush=True)
    result, truth = demo.run(out, seed=seed, quick=args.quick,
                             progress=False if args.no_progress else None)
    elapsed = time.perf_counter() - start
    s = result.summary()
    t = truth.to_dict()
    conv = s["convergence"]["converged"]
    opts = json.loads(result.data.attrs.get("model_options", "{}") or "{}")
    model = s["model"] + ("[" + ", ".join(f"{k}={v}" for k, v in opts.items()) + "]"
                          if opts else "")
    lines = [f"model {model}, converged {conv}, {elapsed:.0f} s",
             f"  {'':20s} {'median':>10s}  {'90 % interval':>23s}  {'truth':>10s}  unit"]
    for name in ("impact_time", "age", "delta", "tau_c0", "initial_temperature", "A_alpha25",
                 "grain_diameter"):
        e = s["parameters"].get(name) or {}
        if e.get("median") is None:
            continue
        flag = " (prior-dominated)" if e.get("prior_dominated") else ""
        tv = t.get(name)
        tv_s = f"{tv:10.4g}" if isinstance(tv, float) else f"{'':10s}"
        lines.append(f"  {name:20s} {e['median']:10.4g}  [{e['q05']:10.4g}, {e['q95']:10.4g}]"
                     f"  {tv_s}  {e['unit']}{flag}")
    if s.get("multimodal"):
        lines.append("  the impact time is multimodal:")
        for m in s["modes"]:
            if m.get("probability"):
                lines.append(f"    p = {m['probability']:.3f}: impact "
                             f"{m['impact_time_median']:.4g} [{m['impact_time_q05']:.4g}, "
                             f"{m['impact_time_q95']:.4g}] {s['time_unit']}")
    for w in s["convergence"]["warnings"]:
        lines.append(f"  warning: {w}")
    if args.quick:
        lines.append("  (--quick: tiny sampler, relaxed convergence criteria: a pipeline check)")
    lines.append(f"results in {out}/: summary.json, posterior.nc, truth.json, scene.toml, "
                 "observations.csv")
    from ..plots import FIGURES  # deferred: numpy, not needed to parse the arguments

    lines.append(f"posterior plot: {out / FIGURES[0]} (also {', '.join(FIGURES[1:])})")
    print("\n".join(lines))
    return 0
