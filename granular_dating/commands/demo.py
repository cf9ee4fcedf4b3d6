"""``granular-dating demo``: the default impact analysis, end to end (granular_dating.apps.demo)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from .fit import check_results_dir, summary_lines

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
    from ..apps import demo  # deferred: apps.demo, 8.6 s; not for --help

    out = Path(args.out)
    check_results_dir(out, overwrite=args.force)
    seed = demo.SEED if args.seed is None else args.seed
    start = time.perf_counter()
    print(f"granular-dating demo: {demo.SCENE} cloud, campaign of "
          f"{demo.epochs().size} epochs, seed {seed}; writing {out}/", flush=True)
    result, truth = demo.run(out, seed=seed, quick=args.quick,
                             progress=False if args.no_progress else None)
    elapsed = time.perf_counter() - start
    lines = summary_lines(result, truth=truth.to_dict(), elapsed=elapsed)
    if args.quick:
        lines.append("  (--quick: tiny sampler, relaxed convergence criteria: a pipeline check)")
    lines.append(f"results in {out}/: summary.json, posterior.nc, truth.json, scene.toml, "
                 "observations.csv")
    from ..outputs.plots import FIGURES  # deferred: outputs.plots, 0.2 s, not to parse arguments

    lines.append(f"posterior plot: {out / FIGURES[0]} (also {', '.join(FIGURES[1:])})")
    print("\n".join(lines))
    return 0
