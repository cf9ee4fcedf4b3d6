"""``granular-dating bench``: speed against error, measured in one run."""

from __future__ import annotations

import argparse
import json

EXAMPLE = """examples:
  granular-dating bench --out bench-out               # everything (the naive fit takes long)
  granular-dating bench --out bench-out --no-naive    # skip the naive ODE fit
  granular-dating bench --out bench-out --quick       # a smoke test (seconds)"""


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the sub-command."""
    p = sub.add_parser(
        "bench",
        help="measure speed against error (work-precision, likelihood cost, time to posterior)",
        description=(
            "Measure every forward model's time per call against its error, the likelihood "
            "cost per walker-step and the time to a converged posterior of the demo scene "
            "(fast table vs a naive fit solving the ODE in every call). Writes "
            "performance.json and work_precision.png."
        ),
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", default="bench-out", help="output directory (default: bench-out)")
    p.add_argument("--quick", action="store_true", help="short loops, no fits (smoke test)")
    p.add_argument("--no-naive", action="store_true", help="skip the naive ODE fit")
    p.add_argument("--naive-max-steps", type=int, default=None,
                   help="step cap of the naive fit (its time is then a lower bound)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the sub-command."""
    from ..bench import run as bench_run

    res = bench_run(args.out, quick=args.quick, naive=not args.no_naive,
                    naive_max_steps=args.naive_max_steps)
    fits = res.get("fits", {})
    print(f"wrote {args.out}/performance.json and {args.out}/work_precision.png")
    for row in res.get("model_level", []):
        print(f"table vs one sonine2 solve, delta={row['delta']:g}: "
              f"{row['speedup_one_curve']:.0f}x (one curve), {row['speedup_batch']:.0f}x "
              f"(per curve of {row['batch']})")
    if "speedup_table_vs_naive" in fits:
        print(f"time to posterior, table vs naive ODE fit: "
              f"{fits['speedup_table_vs_naive']:.0f}x faster")
    print(json.dumps({k: v["seconds"] for k, v in fits.items()
                      if isinstance(v, dict) and "seconds" in v}))
    return 0
