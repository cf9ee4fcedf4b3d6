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
