"""Regenerate the figures and the quoted numbers of ``docs/examples.md``.

The only writer of ``docs/figures/example_*.png`` and ``docs/figures/examples.json``.  It runs
every example of ``examples/`` (each into its own output directory, ``examples/out/<name>/``
by default), then copies the figures each example lists in its ``numbers.json`` to
``docs/figures/example_<n>_<name>.png`` and merges the numbers into
``docs/figures/examples.json``, which ``docs/conf.py`` hands to MyST as substitutions: the
page writes ``{{ ex2_B_median }}`` where it quotes campaign B's median impact time, so a
rerun after any change of the sampler or the models updates the page with the figures.

Usage::

    python scripts/docs_figures.py                 # every example, full runs (~15 min, 2 cores)
    python scripts/docs_figures.py --only 2        # example 2 only (the others' numbers kept)
    python scripts/docs_figures.py --check         # rerun and compare with the page; write nothing
    python scripts/docs_figures.py --quick --docs DIR   # smoke test: quick runs, into DIR

The full runs are deterministic (fixed seeds), so ``--check`` expects every quoted text to be
reproduced exactly; it exits with status 1 and lists the differences otherwise.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
DOCS_FIGURES = ROOT / "docs" / "figures"
#: The numbers file (key -> {"text", "value"}) that docs/conf.py turns into substitutions.
NUMBERS_FILE = "examples.json"


def example_scripts(only: list[int] | None = None) -> list[Path]:
    """The example scripts ``examples/NN_*.py`` (those numbered in ``only``, if given)."""
    scripts = sorted(EXAMPLES.glob("[0-9][0-9]_*.py"))
    return [p for p in scripts if only is None or int(p.name[:2]) in only]


def run_example(script: Path, out: Path, quick: bool) -> dict[str, Any]:
    """Run one example into ``out``; return its ``numbers.json`` (with its stdout added)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "numbers.json").unlink(missing_ok=True)
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("GRANULAR_DATING_QUICK", None)
    cmd = [sys.executable, str(script), "--out", str(out)] + (["--quick"] if quick else [])
    print(f"running {script.name} -> {out}", flush=True)
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
    (out / "stdout.txt").write_text(proc.stdout)
    if proc.returncode != 0:
        sys.stderr.write(proc.stderr[-4000:])
        raise SystemExit(f"{script.name} failed (exit status {proc.returncode})")
    if not (out / "numbers.json").is_file():
        raise SystemExit(f"{script.name} wrote no numbers.json: an example reports the "
                         "numbers and figures of the page through examples/_common.Numbers")
    report = json.loads((out / "numbers.json").read_text())
    report["stdout"] = proc.stdout
    return report


def load_numbers(docs: Path) -> dict[str, dict[str, Any]]:
    """The numbers quoted by the page (``{}`` when there is no numbers file yet)."""
    path = docs / NUMBERS_FILE
    return json.loads(path.read_text()) if path.is_file() else {}


def publish(reports: list[dict[str, Any]], docs: Path) -> None:
    """Copy the listed figures into ``docs`` and merge the numbers into its numbers file.

    An example's figures in ``docs`` that it no longer lists are removed, so that the
    directory holds exactly what the page can show.
    """
    docs.mkdir(parents=True, exist_ok=True)
    numbers = load_numbers(docs)
    for rep in reports:
        prefix = f"ex{rep['example']}_"
        numbers = {k: v for k, v in numbers.items() if not k.startswith(prefix)}
        numbers.update(rep["numbers"])
        for stale in docs.glob(f"example_{rep['example']}_*.png"):
            if stale.name not in rep["figures"]:  # a figure the example no longer makes
                stale.unlink()
        for name, rel in rep["figures"].items():
            shutil.copyfile(Path(rep["out"]) / rel, docs / name)
    (docs / NUMBERS_FILE).write_text(json.dumps(dict(sorted(numbers.items())), indent=1) + "\n")
    print(f"wrote {len(numbers)} numbers to {docs / NUMBERS_FILE} and the figures of "
          f"{len(reports)} example(s) to {docs}")


def compare(reports: list[dict[str, Any]], quoted: dict[str, dict[str, Any]]) -> list[str]:
    """Differences between the numbers the examples just printed and those the page quotes."""
    diffs = []
    for rep in reports:
        prefix = f"ex{rep['example']}_"
        mine = {k for k in quoted if k.startswith(prefix)}
        for key in sorted(mine | set(rep["numbers"])):
            new, old = rep["numbers"].get(key, {}).get("text"), quoted.get(key, {}).get("text")
            if new != old:
                diffs.append(f"{key}: the page quotes {old!r}, the example printed {new!r}")
    return diffs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", type=int, nargs="+", metavar="N", help="examples to run")
    ap.add_argument("--quick", action="store_true",
                    help="quick examples (a smoke test; needs --docs: never the real page)")
    ap.add_argument("--check", action="store_true",
                    help="compare with the quoted numbers instead of writing them")
    ap.add_argument("--docs", type=Path, default=DOCS_FIGURES,
                    help="figures directory of the page (default docs/figures)")
    ap.add_argument("--out", type=Path, help="where the examples write (default "
                    "examples/out/<name>; a temporary directory with --check or --quick)")
    args = ap.parse_args(argv)
    if args.quick and args.docs.resolve() == DOCS_FIGURES.resolve() and not args.check:
        ap.error("--quick: quick numbers are not the page's; give --docs DIR")
    scripts = example_scripts(args.only)
    if not scripts:
        ap.error(f"--only: no example numbered {args.only}")
    out_root = args.out or (Path(tempfile.mkdtemp(prefix="gd-docs-figures-"))
                            if args.check or args.quick else EXAMPLES / "out")
    reports = []
    for script in scripts:
        out = out_root / script.stem
        rep = run_example(script, out, args.quick)
        rep["out"] = str(out)
        reports.append(rep)
    if args.check:
        diffs = compare(reports, load_numbers(args.docs))
        for d in diffs:
            print(d)
        print(f"{len(diffs)} difference(s) between the page and the examples")
        return 1 if diffs else 0
    publish(reports, args.docs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
