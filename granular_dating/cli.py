"""The ``granular-dating`` command line.

Each sub-command is a small module in :mod:`granular_dating.commands` with
``add_parser(subparsers)`` and ``run(args) -> int``; this file only wires them up and turns
user errors into one clear line and a non-zero exit (``--debug`` shows the traceback).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import re
import sys
import warnings

from . import __version__
from .base.validation import FitWarning
from .commands import error_line

#: Sub-command modules, in the order ``--help`` lists them.
COMMANDS: tuple[str, ...] = ("demo", "fit", "forward", "plot", "bench")

log = logging.getLogger(__name__)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available sub-command."""
    parser = argparse.ArgumentParser(
        prog="granular-dating",
        description="Date catastrophic impacts from the velocity distribution of their dust cloud.",
        epilog="Run 'granular-dating COMMAND --help' for each command's options and an example.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--debug", action="store_true", help="show full tracebacks on errors")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f".commands.{name}", __package__).add_parser(sub)
    return parser


#: Single-threaded BLAS for the command line: every linear-algebra call in a fit is tiny
#: (4x4), and a multi-threaded OpenBLAS spends ~10x longer synchronising threads than
#: computing (measured: L-BFGS-B 6 ms -> 0.6 ms per optimisation, the demo fit 12 s -> 7 s
#: on 2 cores).  Set before numpy is imported; the user's own settings win.
BLAS_THREAD_VARIABLES: tuple[str, ...] = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS",
                                          "MKL_NUM_THREADS")


def single_threaded_blas() -> None:
    """Default the BLAS thread pools to one thread (only effective before numpy loads)."""
    for name in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(name, "1")


#: Options whose value may begin with a minus sign (a list of numbers, the first negative):
#: ``--times -1,10`` is read as ``--times=-1,10`` (argparse would take ``-1,10`` for an option).
NEGATIVE_VALUE_OPTIONS: tuple[str, ...] = ("--times",)


def join_negative_values(argv: list[str]) -> list[str]:
    """``[..., "--times", "-1,10", ...]`` -> ``[..., "--times=-1,10", ...]``."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        if (argv[i] in NEGATIVE_VALUE_OPTIONS and i + 1 < len(argv)
                and re.match(r"-(\d|\.\d)", argv[i + 1])):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``granular-dating`` console script."""
    single_threaded_blas()
    parser = build_parser()
    args = parser.parse_args(join_negative_values(sys.argv[1:] if argv is None else list(argv)))
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        format="%(levelname)s %(name)s: %(message)s",
    )
    if args.command is None:
        parser.print_help()
        return 2
    try:
        with warnings.catch_warnings():  # a command prints a fit's warnings with its results
            warnings.simplefilter("ignore", FitWarning)
            return int(args.run(args) or 0)
    except KeyboardInterrupt:
        hint = getattr(args, "interrupt_hint", None)
        extra = f"; {hint(args)}" if hint is not None else ""
        print(f"granular-dating {args.command}: interrupted{extra}", file=sys.stderr)
        return 130
    except (ValueError, OSError, KeyError) as exc:
        if args.debug:
            raise
        print(f"granular-dating {args.command}: error: {error_line(exc)}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
