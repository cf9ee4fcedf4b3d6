"""``granular-dating bench``: speed against error, measured in one run."""

from __future__ import annotations

import argparse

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
            "Measure, side by side in one run: a fit with a named model (sonine2) through its "
            "table against the same fit solved directly; one evolve() curve through the table "
            "against one sonine2 solve, with its true error; the CLI fit against the API fit "
            "and the figures' time; every forward model's time per call against its error, the "
            "likelihood cost per walker-step and the time to a converged posterior of the demo "
            "scene. Prints each figure; writes performance.json and work_precision.png."
        ),
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", default="bench-out", help="output directory (default: bench-out)")
    p.add_argument("--quick", action="store_true", help="short loops, no fits (smoke test)")
    p.add_argument("--no-naive", action="store_true", help="skip the naive ODE fit")
    p.add_argument("--naive-max-steps", type=int, default=None,
                   help="step cap of the naive fit (its time is then a lower bound)")
    p.add_argument("--named-max-steps", type=int, default=300,
                   help="step cap of the directly solved named-model fit (default 300; 0: "
                        "uncapped, 10-20 minutes)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the sub-command."""
    from ..apps.bench import run as bench_run  # deferred: apps.bench, 8.9 s, bench only

    res = bench_run(args.out, quick=args.quick, naive=not args.no_naive,
                    naive_max_steps=args.naive_max_steps,
                    named_max_steps=args.named_max_steps or None)
    print(f"wrote {args.out}/performance.json and {args.out}/work_precision.png "
          f"(commit {res.get('commit') or 'unknown'})")
    for line in summary_lines(res):
        print(line)
    return 0


def _num(x: float | None) -> str:
    return "?" if x is None else f"{x:.1f}"


def summary_lines(res: dict) -> list[str]:
    """The figures of a bench run, one per line (each measured in that run)."""
    lines = []
    head = res.get("headline", {})
    nf = head.get("named_fit")
    if nf:
        cap = (f"capped at {nf['direct_max_steps']} steps: a lower bound"
               if nf.get("direct_is_lower_bound") else "uncapped")
        tb, fw = nf.get("table_build", {}), nf.get("fit_with_table", {})
        lines.append(f"named-model fit (sonine2, 12 epochs): {nf['accelerated_s']:.1f} s "
                     f"({nf['accelerated_cpu_s']:.1f} s CPU) through its table, build included "
                     f"(build {tb.get('wall_s', 0):.1f} s / {tb.get('cpu_s', 0):.1f} s CPU, fit "
                     f"{fw.get('wall_s', 0):.1f} s / {fw.get('cpu_s', 0):.1f} s CPU; load "
                     f"average {_num(nf.get('load_average'))}); {nf['direct_s']:.1f} s "
                     f"({nf['direct_cpu_s']:.1f} s CPU) solved directly ({cap})")
    rows = head.get("one_curve", [])
    if rows:
        ratios = [r["ratio"] for r in rows]
        err = max(r["max_abs_a2_error"] for r in rows)
        eu = max(r["max_rel_u_error"] for r in rows)
        lines.append(f"one curve, table vs one sonine2 solve (rtol 1e-10), {len(rows)} deltas in "
                     f"[1e-4, 0.3]: min {min(ratios):.0f}x, median "
                     f"{sorted(ratios)[len(ratios) // 2]:.0f}x; true error |da2| <= {err:.1e}, "
                     f"|du/u| <= {eu:.1e}")
    te = head.get("table_error")
    if te:
        lines.append(f"table[{te['base']}] stated |da2| <= {te['stated_a2']:.1e}, |du/u| <= "
                     f"{te['stated_u']:.1e}; true on a fresh random sample "
                     f"{te['true_a2_random']:.1e}, {te['true_u_random']:.1e}")
    cv = head.get("cli_vs_api")
    if cv:
        lines.append(f"demo fit: CLI {cv['cli_s']:.1f} s, API {cv['api_s']:.1f} s (CLI/API "
                     f"{cv['ratio']:.1f}x wall, {cv.get('cpu_ratio', float('nan')):.1f}x CPU; "
                     f"load average {_num(cv.get('load_average'))})")
        if "cli_help" in cv:
            parts = [("API fit, second in this process", cv["api"]),
                     ("first in this process", cv.get("api_first", cv["api"])),
                     ("API fit in a fresh process", cv["api_process"]),
                     ("CLI start-up (fit --help)", cv["cli_help"]),
                     ("CLI fit --no-figures", cv["cli_no_figures"]),
                     ("CLI fit", cv["cli"])]
            lines.append("  CLI vs API, wall / CPU: " + "; ".join(
                f"{name} {t['wall_s']:.1f} / {t['cpu_s']:.1f} s" for name, t in parts))
        figs = cv.get("figures", {})
        before = ", matplotlib imported before" if figs.get("pyplot_imported_before") else ""
        line = (f"figures (plots.write_all, {figs.get('n_figures', 6)} PNGs, first call in the "
                f"process{before}): {cv['figures_s']:.2f} s "
                f"({cv.get('figures_cpu_s', float('nan')):.2f} s CPU)")
        if "cli_no_figures" in cv:
            line += (f"; in the CLI (fit minus fit --no-figures, matplotlib's import included): "
                     f"{cv['cli']['wall_s'] - cv['cli_no_figures']['wall_s']:.2f} s "
                     f"({cv['cli']['cpu_s'] - cv['cli_no_figures']['cpu_s']:.2f} s CPU)")
        lines.append(line)
    for row in res.get("model_level", []):
        lines.append(f"table vs one sonine2 solve (model level), delta={row['delta']:g}: "
                     f"{row['speedup_one_curve']:.0f}x (one curve), {row['speedup_batch']:.0f}x "
                     f"(per curve of {row['batch']})")
    fits = res.get("fits", {})
    if "speedup_table_vs_naive" in fits:
        lines.append(f"time to posterior, table vs naive ODE fit: "
                     f"{fits['speedup_table_vs_naive']:.0f}x faster")
    for name, v in fits.items():
        if isinstance(v, dict) and "seconds" in v:
            lines.append(f"demo fit {name}: {v['seconds']:.1f} s")
    return lines
