"""The benchmark runs and reports what docs/performance.md quotes (a smoke test, not a timing)."""

import json

from granular_dating.cli import main


def test_bench_quick_writes_work_precision_and_likelihood_costs(tmp_path, capsys):
    assert main(["bench", "--quick", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert "{}" not in printed and any(line.startswith("one curve") for line in printed)
    res = json.loads((tmp_path / "performance.json").read_text())
    # one curve through evolve(): the table's fast path, within the table's stated bound
    stated = res["headline"]["table_error"]
    for row in res["headline"]["one_curve"]:
        assert row["method"] == "table" and row["max_abs_a2_error"] <= stated["stated_a2"]
        assert row["max_rel_u_error"] <= stated["stated_u"]
    assert (tmp_path / "work_precision.png").stat().st_size > 0
    rows = {r["label"]: r for r in res["work_precision"]}
    # the table reproduces its base within its stated bound, and is the cheapest model
    assert rows["table[base=sonine2]"]["max_abs_a2_error"] <= 1e-6
    cheapest = min(rows.values(), key=lambda r: r["seconds_per_call"])
    assert cheapest["model"] == "table"
    (level,) = res["model_level"]  # the model-level comparison the 1000x target is about
    assert level["max_abs_a2_error"] <= 1e-6 and level["max_rel_u_error"] <= 1e-6
    assert level["table_per_curve_in_batch_s"] < level["sonine2_solve_s"]
    costs = {r["model"]: r["seconds_per_walker_step"] for r in res["likelihood"]}
    assert costs["table[base=sonine2]"] < costs["sonine2"]


def test_figure_times_cover_every_written_figure(tmp_path):
    """The bench's figure time: write_all's own per-figure clocks, one per file written, and
    the parts inside the whole (both measured by the same clocks)."""
    from granular_dating.apps.bench import figure_times

    from .test_plots import unimodal_result

    ft = figure_times(unimodal_result(), tmp_path / "figs")
    written = sorted(p.name for p in (tmp_path / "figs").glob("*.png"))
    assert ft["n_figures"] == len(written) == 6
    each = ft["each"]
    assert sorted(k for k in each if k.endswith(".png")) == written
    total = ft["write_all_first"]
    for key in ("wall_s", "cpu_s"):
        parts = sum(t[key] for t in each.values())
        assert 0 < parts <= total[key] + 1e-6, key


def test_process_clock_counts_the_child(tmp_path):
    """A subprocess's CPU time comes from the operating system's accounting of the child."""
    from granular_dating.apps.bench import _process

    out = _process(["-c", "import sys; sys.exit(3)"])
    assert out["returncode"] == 3 and out["wall_s"] > 0 and out["cpu_s"] > 0
