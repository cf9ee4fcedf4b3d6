"""``granular-dating forward``: print a forward-model solution."""

from __future__ import annotations

import argparse
import json
import math
import sys

from ..base.validation import InputError
from ..kinetics import MODELS, evolve

#: The model a fit dates with by default ("auto" chooses the table of this model).
DEFAULT_MODEL = "boltzmann"

EXAMPLE = "example:\n  granular-dating forward --delta 0.16 --times 0,1,10,100,1000 --json"


def parse_times(text: str) -> list[float]:
    """``"0,1,10"`` -> ``[0.0, 1.0, 10.0]``; anything else is an argparse error naming it."""
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        values = []
    if not values:
        raise argparse.ArgumentTypeError(f"must be comma-separated numbers, e.g. 0,1,10, got "
                                         f"{text!r}")
    bad = [x for x in values if not 0 <= x < math.inf]
    if bad:
        raise argparse.ArgumentTypeError(f"times are counted from the impact in units of "
                                         f"tau_c(0) and must be finite and >= 0, got {bad[0]:g}")
    return values


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the sub-command."""
    p = sub.add_parser(
        "forward",
        help="solve a forward model a2(t), T(t)/T0",
        description="Solve a forward model at given times (units of tau_c(0)).",
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--delta", type=float, help="dissipation parameter delta (dimensionless, > 0)")
    p.add_argument("--times", required=True, type=parse_times,
                   help="comma-separated times, units of tau_c(0) (e.g. 0,1,10)")
    p.add_argument("--model", default=DEFAULT_MODEL,
                   help=f"forward model (default: {DEFAULT_MODEL}, the dating model, through its "
                        "certified table; sonine2 is the paper's theory)")
    p.add_argument("--epsilon", type=float, help="constant restitution (model haff)")
    p.add_argument("--rtol", type=float, help="relative tolerance (ODE models)")
    p.add_argument("--json", action="store_true", help="print JSON (the default is a table)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the sub-command."""
    options = {}
    if args.epsilon is not None:
        options["epsilon"] = args.epsilon
    if args.rtol is not None:
        options["rtol"] = args.rtol
    if args.model in MODELS and args.model != "haff" and args.delta is None:
        raise InputError("--delta is required for model " + repr(args.model))
    ev = evolve(args.times, args.delta, model=args.model, **options)
    if args.json:
        out = {"t": ev.t.tolist(), "u": ev.u.tolist(), "a2": ev.a2.tolist(), "model": ev.model,
               "method": ev.method}
        json.dump(out, sys.stdout)
        sys.stdout.write("\n")
    else:
        what = (f"epsilon={options['epsilon']:g}" if args.model == "haff"
                else f"delta={ev.delta:g}")
        print(f"# model={ev.model} {what} method={ev.method}")
        print(f"{'t/tau_c0':>14} {'T/T0':>22} {'a2':>22}")
        for t, u, a2 in zip(ev.t.ravel(), ev.u.ravel(), ev.a2.ravel(), strict=True):
            print(f"{t:14.6g} {u:22.15e} {a2:22.15e}")
    return 0
