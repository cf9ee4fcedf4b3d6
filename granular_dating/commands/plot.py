"""``granular-dating plot``: redraw the figures of a saved result."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..base.diskio import POSTERIOR_FILE, SUMMARY_FILE
from ..base.validation import InputError

EXAMPLE = """examples:
  granular-dating plot demo-out                   # redraw demo-out/*.png
  granular-dating plot results/ --out figs/       # write the figures elsewhere
  granular-dating plot results/ --truth truth.json  # mark injected values

The directory must hold posterior.nc and summary.json (written by 'fit' or 'demo').
A truth.json next to them (written by 'demo') is used automatically.
"""


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the sub-command."""
    p = sub.add_parser(
        "plot",
        help="redraw the figures of a saved result (fit or demo directory)",
        description="Draw a2(t) and T(t) with the posterior bands traced back to the impact, "
        "the impact-time posterior with its modes, the corner plot, trace and rank plots.",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("dir", help="results directory (posterior.nc, summary.json)")
    p.add_argument("--out", help="where to write the PNGs (default: DIR)")
    p.add_argument("--truth", help="JSON file of injected values {name: value} in the "
                   "result's units (default: DIR/truth.json if present)")
    p.add_argument("--curves", type=int, default=300,
                   help="posterior draws behind the model bands (default 300)")
    p.add_argument("--seed", type=int, default=0, help="seed of the choice of draws")
    p.set_defaults(run=run)


def read_truths(path: Path) -> dict[str, float]:
    """``{name: float}`` from a JSON file (non-numeric entries ignored)."""
    try:
        raw = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"--truth {path}: not JSON ({exc.msg}, line {exc.lineno})") from None
    if not isinstance(raw, dict):
        raise InputError(f"--truth {path}: must be a JSON object {{name: value}}")
    return {k: float(v) for k, v in raw.items()
            if isinstance(v, (int, float)) and not isinstance(v, bool)}


def run(args: argparse.Namespace) -> int:
    """Run the sub-command."""
    from ..outputs.plots import write_all  # deferred: outputs.plots, 0.2 s
    from ..outputs.results import Result  # deferred: outputs.results, 6.5 s, not to parse arguments

    src = Path(args.dir)
    if not src.is_dir():
        raise InputError(f"{src} is not a directory")
    missing = [n for n in (POSTERIOR_FILE, SUMMARY_FILE) if not (src / n).is_file()]
    if missing:
        raise InputError(f"{src} is not a results directory: missing {', '.join(missing)}")
    if args.curves < 2:
        raise InputError(f"--curves must be >= 2, got {args.curves}")
    truth_path = Path(args.truth) if args.truth else (src / "truth.json")
    if args.truth and not truth_path.is_file():
        raise InputError(f"--truth {truth_path}: no such file")
    truths = read_truths(truth_path) if truth_path.is_file() else None
    result = Result.load(src)
    out = Path(args.out) if args.out else src
    written = write_all(result, out, truths=truths, n_curves=args.curves, seed=args.seed)
    print(f"wrote {len(written)} figures to {out}/: " + ", ".join(p.name for p in written))
    return 0
