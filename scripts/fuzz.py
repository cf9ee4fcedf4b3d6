"""Run the property-based tests with a large hypothesis profile (>= 10^4 cases in all).

Usage::

    .venv/bin/python scripts/fuzz.py [--scale 100] [pytest args...]

Every ``tests/test_properties*.py`` multiplies its ``max_examples`` by ``GD_FUZZ_SCALE``;
the default suite runs them with scale 1.
"""

from __future__ import annotations

import argparse
import glob
import os
import subprocess
import sys


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scale", type=int, default=100)
    args, rest = parser.parse_known_args()
    env = dict(os.environ, GD_FUZZ_SCALE=str(args.scale))
    files = sorted(glob.glob("tests/test_properties*.py"))
    files += sorted(glob.glob("tests/test_fuzz*.py"))
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
           "--hypothesis-show-statistics", *files, *rest]
    return subprocess.call(cmd, env=env)


if __name__ == "__main__":
    sys.exit(main())
