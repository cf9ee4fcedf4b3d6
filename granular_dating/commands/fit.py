"""``granular-dating fit``: date the impact of a scene file; write the posterior and figures."""

from __future__ import annotations

import argparse
import json
import sys
import textwrap
import time
import traceback
from pathlib import Path
from typing import Any

from ..base.diskio import POSTERIOR_FILE, SUMMARY_FILE
from ..base.validation import InputError
from . import error_line

#: Files of a results directory (an existing one is not overwritten without --force).
OUTPUTS: tuple[str, ...] = (POSTERIOR_FILE, SUMMARY_FILE)
CHECKPOINT: str = "checkpoint.h5"


def outputs_text() -> str:
    """What a fit writes into its directory, for ``--help`` (the figures: plots.FIGURES)."""
    from ..outputs.plots import FIGURES  # deferred: outputs.plots, 0.2 s, not to parse arguments

    figures = ", ".join(f for f in FIGURES if f != "temperature_fit.png")
    return textwrap.fill(
        f"outputs in DIR: {OUTPUTS[0]} (arviz DataTree), {OUTPUTS[1]}, the figures {figures} "
        f"(and temperature_fit.png when temperatures are fitted), {CHECKPOINT} (the "
        f"sampler's state; --resume) and, while a fit writes it, {CHECKPOINT}.lock (removed "
        "when the fit ends; one left by a killed fit is stale and taken over).",
        width=90)


EXAMPLE = """examples:
  granular-dating fit scene.toml --out results/            # fit, write results/
  granular-dating fit scene.toml --out results/ --seed 7   # another seed
  granular-dating fit scene.toml --out results/ --resume   # continue an interrupted fit
  granular-dating fit scene.toml --out results/ --force    # start again, overwrite
  granular-dating fit scene.toml --out quick/ --quick      # tiny sampler: a pipeline check
  granular-dating fit a.toml b.toml c.toml --out batch/ --workers 2   # batch/a/, batch/b/, ...
  granular-dating fit scenes/*.toml --out batch/ --scheduler tcp://head:8786  # dask cluster
"""

#: What ``--quick`` sets (the demo's reduced settings: not converged, a pipeline check).
QUICK_NOTE = "tiny sampler, relaxed convergence criteria: a pipeline check, not a result"


def check_results_dir(out: Path, *, overwrite: bool) -> None:
    """Refuse an ``--out`` that is not a directory, or that already holds results
    (:data:`OUTPUTS`) unless ``overwrite`` (``--force``, or ``--resume`` of a fit)."""
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a directory")
    existing = [n for n in OUTPUTS if (out / n).exists()]
    if existing and not overwrite:
        raise InputError(f"{out} already holds results ({', '.join(existing)}); use --force to "
                         "overwrite or another --out")


#: Rows of the results table, in order.
TABLE_ROWS: tuple[str, ...] = ("impact_time", "age", "delta", "tau_c0", "initial_temperature",
                               "A_alpha25", "law_scale", "grain_diameter", "expansion_time",
                               "size_index")

#: Rows of a polydisperse fit's table (its grain sizes are the observed classes': the
#: number density is derived instead, docs/mixtures.md).
POLYDISPERSE_ROWS: tuple[str, ...] = ("impact_time", "age", "delta", "tau_c0",
                                      "initial_temperature", "A_alpha25", "size_index",
                                      "number_density")


def summary_lines(result: Any, *, truth: dict[str, Any] | None = None,
                  elapsed: float | None = None) -> list[str]:
    """The results table that ``fit`` and ``demo`` print, one layout for both.

    A header line (model with its options, seed, convergence, time), one row per quantity
    (median, 90 % interval, the injected value when ``truth`` is given, unit, flags), a row
    saying why a quantity is not available, the goodness of fit, the modes of a multimodal
    fit, the dating verdict on a line beginning ``dating:``, and every warning of
    ``summary.json["warnings"]`` on its own line beginning
    ``warning:``.
    """
    from ..inference.fitcheck import format_p  # deferred: inference.fitcheck, 6.6 s; not for --help

    s = result.summary()
    opts = json.loads(result.data.attrs.get("model_options", "{}") or "{}")
    opts = {k: v for k, v in opts.items() if k not in ("law", "restitution")}  # law: below
    model = s["model"] + ("[" + ", ".join(f"{k}={v}" for k, v in opts.items()) + "]"
                          if opts else "")
    head = f"model {model}, seed {s['seed']}, converged {s['convergence']['converged']}"
    if elapsed is not None:
        head += f", {elapsed:.0f} s"
    truth_col = f"  {'truth':>10s}" if truth is not None else ""
    lines = [head]
    law = s.get("law")
    if law:  # the restitution law: its record (without the citation) and its scale
        rec = {k: v for k, v in law["record"].items() if k not in ("kind", "source")}
        lines.append(f"  law {law['record']['kind']} ("
                     + ", ".join(f"{k} = {v}" for k, v in rec.items())
                     + f"), scale {law['scale']}")
    lines.append(f"  {'':20s} {'median':>10s}  {'90 % interval':>24s}{truth_col}  unit")
    rows = POLYDISPERSE_ROWS if "polydisperse" in (s.get("model_info") or {}) else TABLE_ROWS
    for name in rows:
        e = s["parameters"].get(name)
        if not e:
            continue
        if e.get("median") is None:
            lines.append(f"  {name:20s} {e.get('note') or 'not available'}")
            continue
        flags = [f for f, on in (("prior-dominated", e.get("prior_dominated")),
                                 (f"at the {e.get('prior_edge')} prior bound",
                                  e.get("prior_edge"))) if on]
        flag = f" ({', '.join(flags)})" if flags else ""
        tv = (truth or {}).get(name)
        tv_s = (f"  {tv:10.4g}" if isinstance(tv, float) else f"  {'':10s}") if truth_col else ""
        lines.append(f"  {name:20s} {e['median']:10.4g}  [{e['q05']:10.4g}, {e['q95']:10.4g}]"
                     f"{tv_s}  {e['unit']}{flag}")
    gof = s.get("goodness_of_fit") or {}
    if gof.get("chi2") is not None:
        p = gof.get("p_value")
        lines.append(f"  goodness of fit: chi2 = {gof['chi2']:.4g} for {gof['dof']} degrees of "
                     f"freedom, {format_p(p)}" if p is not None else
                     f"  goodness of fit: chi2 = {gof['chi2']:.4g} ({gof['dof']} degrees of "
                     "freedom: no p-value)")
    if s.get("multimodal"):
        lines.append("  the impact time is multimodal:")
        for m in s["modes"]:
            if m.get("probability"):
                lines.append(f"    p = {m['probability']:.3f}: impact "
                             f"{m['impact_time_median']:.4g} [{m['impact_time_q05']:.4g}, "
                             f"{m['impact_time_q95']:.4g}] {s['time_unit']}")
    dating = s.get("dating")
    if dating:
        lines.append(f"dating: {dating['statement']}")
    warnings = s.get("warnings", s["convergence"]["warnings"])
    lines += [f"warning: {w}" for w in warnings]
    return lines


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the sub-command."""
    p = sub.add_parser(
        "fit",
        help="date the impact of a scene (posterior, summary, figures); many scenes at once",
        description=textwrap.fill(
            "Fit a scene file: posterior of the impact time, delta, tau_c(0), T0, "
            "A alpha^(2/5), the grain diameter and the age, with diagnostics. Several scene "
            "files are fitted in parallel (local processes, or a dask.distributed cluster), "
            "each into its own subdirectory DIR/NAME/ (NAME: the file name without .toml); a "
            "scene that fails is reported and the others go on (exit status 1 if any "
            "failed).", width=90),
        epilog=EXAMPLE + "\n" + outputs_text(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scene", nargs="+", metavar="SCENE",
                   help="scene file (TOML, see docs/formats.md); several: a batch")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="results directory (several scenes: one subdirectory each)")
    p.add_argument("--seed", type=int, help="random seed (default: the scene's [sampler] seed)")
    p.add_argument("--resume", action="store_true",
                   help="continue from DIR/checkpoint.h5 of an interrupted fit (several scenes: "
                   "those without a checkpoint start afresh)")
    p.add_argument("--force", action="store_true",
                   help="overwrite an existing results directory (and its checkpoint)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-figures", action="store_true",
                   help="write no figures (draw them later with: granular-dating plot DIR)")
    s = p.add_argument_group("sampler", "override the scene's [sampler] settings (recorded "
                             "in summary.json as sampler_overrides)")
    s.add_argument("--quick", action="store_true", help=QUICK_NOTE)
    s.add_argument("--max-steps", type=_positive_int, metavar="N",
                   help="step cap per ensemble ([sampler] max_steps)")
    s.add_argument("--walkers", type=_positive_int, metavar="N",
                   help="walkers per ensemble ([sampler] nwalkers)")
    b = p.add_argument_group("several scenes").add_mutually_exclusive_group()
    b.add_argument("--workers", type=_positive_int, metavar="N",
                   help="local processes (default: one per scene, at most one per CPU)")
    b.add_argument("--scheduler", metavar="ADDRESS",
                   help="a dask.distributed scheduler, e.g. tcp://head:8786 (needs the "
                   "'distributed' extra; the scenes are read here, the workers write "
                   "DIR/NAME/ and the checkpoints: DIR must be on a file system they share)")
    p.set_defaults(run=run, interrupt_hint=interrupt_hint)


def interrupt_hint(args: argparse.Namespace) -> str:
    """What Ctrl-C (or SIGTERM) tells the user (the checkpoint is written on the way out)."""
    where = Path(args.out) / CHECKPOINT if len(args.scene) == 1 else \
        Path(args.out) / "*" / CHECKPOINT
    same = [f"--seed {args.seed}"] if args.seed is not None else []
    same += [sampler_overrides(args)[1]] if sampler_overrides(args)[1] else []
    return (f"the checkpoint {where} is saved; continue with: "
            f"granular-dating fit {' '.join([*args.scene, '--out', args.out, *same])} --resume")


def sampler_overrides(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    """The ``[sampler]`` settings the options set, and the options as typed."""
    settings: dict[str, Any] = {}
    typed: list[str] = []
    if args.quick:
        from ..apps.demo import QUICK_SAMPLER  # deferred: apps.demo, 8.6 s

        settings.update({k: v for k, v in QUICK_SAMPLER.items() if k != "seed"})
        typed.append("--quick")
    if args.max_steps is not None:
        settings["max_steps"] = args.max_steps
        typed.append(f"--max-steps {args.max_steps}")
    if args.walkers is not None:
        settings["nwalkers"] = args.walkers
        typed.append(f"--walkers {args.walkers}")
    return settings, " ".join(typed)


def prepare(scene: str, out: Path, args: argparse.Namespace, *, batch: bool
            ) -> dict[str, Any]:
    """Check one scene and its results directory; the task of
    :func:`granular_dating.fitting.run_task`."""
    from ..inference.sampling import (
        SamplerSettings,  # deferred: inference.sampling, 5.8 s
    )
    from ..scenefile import load_scene  # deferred: scenefile, 4.5 s

    config = load_scene(scene)
    resume = args.resume
    check_results_dir(out, overwrite=args.force or resume)
    checkpoint = out / CHECKPOINT
    if resume and not checkpoint.exists():
        if not batch:
            raise InputError(f"--resume: no checkpoint {checkpoint} (run without --resume "
                             "first)")
        resume = False  # a scene of the batch that had not started yet
    if checkpoint.exists() and not (resume or args.force):
        raise InputError(f"{checkpoint} exists (an interrupted fit?): use --resume to continue "
                         "it or --force to start again")
    task: dict[str, Any] = {"observations": config, "seed": args.seed,
                            "checkpoint": checkpoint.resolve(), "resume": resume,
                            "out": out.resolve(), "figures": not args.no_figures}
    overrides, typed = sampler_overrides(args)
    if overrides:
        raw = {**dict(config.sampler or {}), **overrides}
        task["sampler"] = SamplerSettings.from_dict(raw, where=f"{scene}: [sampler] with {typed}")
        task["summary"] = {"sampler_overrides": {"options": typed, "settings": overrides}}
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(f".{CHECKPOINT}.*.tmp"):  # of an atomic write that was killed
        stale.unlink()
    return task


def result_lines(result: Any, out: Path, *, figures: bool = True,
                 elapsed: float | None = None) -> list[str]:
    """The lines ``fit`` prints about one result: :func:`summary_lines` (with the wall time
    ``elapsed`` in s, when given), the sampler overrides, where the results are."""
    lines = summary_lines(result, elapsed=elapsed)
    overrides = result.summary().get("sampler_overrides")
    if overrides:
        lines.append(f"  sampler settings overridden by {overrides['options']}")
    lines.append(f"results in {out}/ (summary.json, posterior.nc{', figures' if figures else ''})")
    return lines


def batch_dirs(scenes: list[str], out: Path) -> list[Path]:
    """``out/NAME`` of each scene (NAME: its file name without ``.toml``); names must differ."""
    dirs: dict[str, str] = {}
    for scene in scenes:
        name = Path(scene).stem
        if name in dirs:
            raise InputError(f"scenes {dirs[name]} and {scene} would both write {out / name}; "
                             "rename one (the subdirectory is the file name without .toml)")
        dirs[name] = scene
    return [out / name for name in dirs]


def run(args: argparse.Namespace) -> int:
    """Run the sub-command."""
    from ..fitting import run_task  # deferred: fitting (the sampler), 8.5 s

    if args.resume and args.force:
        raise InputError("--resume and --force exclude each other")
    out = Path(args.out)
    start = time.perf_counter()
    if len(args.scene) == 1 and args.workers is None and args.scheduler is None:
        task = prepare(args.scene[0], out, args, batch=False)
        result = run_task({**task, "progress": False if args.no_progress else None})
        print("\n".join(result_lines(result, out, figures=not args.no_figures,
                                     elapsed=time.perf_counter() - start)))
        return 0
    return run_batch(args, out, start)


def run_batch(args: argparse.Namespace, out: Path, start: float | None = None) -> int:
    """Several scenes (or one on --workers/--scheduler): DIR/NAME each, failures reported;
    the wall time since ``start`` (``time.perf_counter``) at the end."""

    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a directory")
    scenes = list(args.scene)
    dirs = batch_dirs(scenes, out) if len(scenes) > 1 else [out]
    failed: dict[str, str] = {}
    tasks, names, shown = [], [], []
    for scene, d in zip(scenes, dirs, strict=True):
        try:
            tasks.append(prepare(scene, d, args, batch=True))
            names.append(scene)
            shown.append(d)
        except (ValueError, OSError, KeyError) as exc:
            failed[scene] = error_line(exc)
            print(f"granular-dating fit: {scene}: error: {failed[scene]}", file=sys.stderr)
    done = 0
    if tasks:
        done = _run_tasks(tasks, names, shown, failed, args, out)
    took = "" if start is None else f"; wall time {time.perf_counter() - start:.0f} s"
    print(f"fitted {done} of {len(scenes)} scenes into {out}/"
          + (f"; failed: {', '.join(s for s in scenes if s in failed)}" if failed else "")
          + took)
    return 1 if failed else 0


def _run_tasks(tasks: list[dict[str, Any]], names: list[str], shown: list[Path],
               failed: dict[str, str], args: argparse.Namespace, out: Path) -> int:
    """Fit the prepared scenes on local processes or a dask cluster, printing each result as
    it ends (failures into ``failed``); the number of scenes fitted."""
    from ..fitting import iter_fits  # deferred: fitting (the sampler), 8.5 s
    from ..inference.batch import default_workers  # deferred: inference.batch, 0.3 s, batches only

    executor, client, workers = None, None, None
    if args.scheduler is not None:
        try:
            from dask.distributed import Client  # deferred: dask.distributed, 2.5 s, optional
        except ImportError:
            raise InputError("--scheduler needs dask.distributed: pip install "
                             "'granular_dating[distributed]'") from None
        client = Client(args.scheduler, timeout=30)
        executor = client.get_executor(pure=False)
        where = f"the dask scheduler {args.scheduler}"
    else:
        workers = args.workers or default_workers(len(tasks))
        where = f"{workers} local process{'es' if workers > 1 else ''}"
    print(f"granular-dating fit: {len(tasks)} scene{'s' if len(tasks) != 1 else ''} on "
          f"{where}, writing {out}/", flush=True)
    done = 0
    try:
        for i, res in iter_fits(tasks, executor=executor, max_workers=workers):
            scene = names[i]
            if isinstance(res, BaseException):
                failed[scene] = error_line(res)
                print(f"granular-dating fit: {scene}: error: {failed[scene]}", file=sys.stderr,
                      flush=True)
                if args.debug:
                    traceback.print_exception(res)
                continue
            done += 1
            print(f"[{done + len(failed)}/{len(args.scene)}] {scene}: " + "\n".join(
                result_lines(res, shown[i], figures=not args.no_figures)), flush=True)
    finally:
        if client is not None:
            client.close()
    return done
