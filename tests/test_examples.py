"""The examples, their page and the one script that joins them (scripts/docs_figures.py).

Each example is a script (scene -> data -> fit -> plots) that writes only into its own output
directory, including ``numbers.json``: every number it prints for the page, as printed.
``scripts/docs_figures.py`` copies the figures and those numbers into ``docs/figures/``, and
``docs/examples.md`` quotes the numbers through MyST substitutions.  Here:

* the page quotes exactly the numbers the examples report, and shows exactly the figures
  ``docs/figures/`` holds for them;
* the claims the page's prose makes about those numbers hold for the quoted values;
* the examples run in their quick mode through the script (into a temporary directory, with
  ``docs/figures/`` untouched), report the same keys and figures as the page quotes, and
  print every text they report;
* quick runs agree with the quoted full runs where a quick run can: example 3's WAIC within
  5 units (see :func:`test_quick_example_3_agrees_with_the_quoted_full_run`);
* (slow) ``docs_figures.py --check`` reruns the full examples and reproduces every quoted
  number exactly (the runs are seeded).
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
SCRIPT = ROOT / "scripts" / "docs_figures.py"
PAGE = ROOT / "docs" / "examples.md"
FIGURES = ROOT / "docs" / "figures"
QUOTED = json.loads((FIGURES / "examples.json").read_text())


def quoted_keys() -> set[str]:
    return set(re.findall(r"\{\{\s*(\w+)\s*\}\}", PAGE.read_text()))


def docs_figures(*args: str, timeout: float = 900) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True,
                          text=True, env=env, timeout=timeout, cwd=ROOT)


def test_every_example_is_listed_in_the_docs():
    scripts = sorted(p.name for p in EXAMPLES.glob("[0-9][0-9]_*.py"))
    assert len(scripts) >= 3
    text = PAGE.read_text()
    for s in scripts:
        assert s in text, s


def test_the_page_quotes_exactly_the_reported_numbers_and_shows_the_published_figures():
    keys = quoted_keys()
    assert len(keys) > 50
    # MyST does not substitute inside code spans: such a quote would print its braces
    spans = re.findall(r"`([^`]*)`", PAGE.read_text().replace("```", ""))
    assert spans and not [c for c in spans if "{{" in c]
    assert keys - set(QUOTED) == set(), "quoted on the page but not reported"
    assert set(QUOTED) - keys == set(), "reported but not quoted (stale numbers)"
    shown = set(re.findall(r"figures/(example_\w+\.png)", PAGE.read_text()))
    published = {p.name for p in FIGURES.glob("example_*.png")}
    assert shown == published


def value(key: str) -> float | str | bool:
    return QUOTED[key]["value"]


def test_the_prose_claims_hold_for_the_quoted_numbers():
    # example 2: a2 alone gives two ages, the late one dominating; the temperature (B) and
    # a longer window (C) partly; the paper's model dates too early
    assert value("ex2_A_p_early") < 0.1
    assert value("ex2_A_median") < -30.0
    assert value("ex2_B_p_early") > 0.99
    assert value("ex2_B_q05") <= value("ex2_impact_truth") <= value("ex2_B_q95")
    assert value("ex2_A_p_early") < value("ex2_C_p_early") < 0.99  # C breaks it partly
    assert value("ex2_D_offset") > 0 and value("ex2_D_offset_sd") > 3
    # the errors of a2 and T are those of one grain sample (4.5e5 grains: 1e-3 and 0.12 %)
    assert abs(value("ex2_a2_err") - 1e-3) < 1e-4
    assert 0.1 < value("ex2_T_err_percent") < 0.15
    # example 3: WAIC prefers each cloud's own law; the viscoelastic cloud is dated to ~1 d
    assert value("ex3_V_preferred") == "viscoelastic"
    assert value("ex3_C_preferred") == "constant-eps"
    assert value("ex3_V_visco_q05") <= -5.0 <= value("ex3_V_visco_q95")
    assert value("ex3_V_visco_q95") - value("ex3_V_visco_q05") < 4.0
    assert value("ex3_C_origin_median") < value("ex3_C_haff_median")
    # example 1: the impact time and the grain diameter contain their truths
    for name in ("impact_time", "grain_diameter"):
        assert value(f"ex1_{name}_q05") <= value(f"ex1_{name}_truth") <= value(f"ex1_{name}_q95")


def test_quick_mode_never_writes_the_page():
    spec = importlib.util.spec_from_file_location("docs_figures", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    with pytest.raises(SystemExit) as exc:
        mod.main(["--quick"])
    assert exc.value.code == 2


@pytest.fixture(scope="module")
def quick_runs(tmp_path_factory):
    """Examples 1 and 3 in quick mode through the script, into a temporary directory."""
    tmp = tmp_path_factory.mktemp("docs-figures")
    before = {p.name: p.stat().st_mtime_ns for p in FIGURES.iterdir()}
    proc = docs_figures("--quick", "--only", "1", "3", "--docs", str(tmp / "docs"),
                        "--out", str(tmp / "out"))
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert {p.name: p.stat().st_mtime_ns for p in FIGURES.iterdir()} == before
    return tmp


@pytest.mark.parametrize("example", ["01_young_icy_cloud", "03_constant_vs_viscoelastic"])
def test_quick_run_reports_what_the_page_quotes_and_prints_it(quick_runs, example):
    n = int(example[:2])
    report = json.loads((quick_runs / "out" / example / "numbers.json").read_text())
    stdout = (quick_runs / "out" / example / "stdout.txt").read_text()
    prefix = f"ex{n}_"
    assert set(report["numbers"]) == {k for k in QUOTED if k.startswith(prefix)}
    for key, entry in report["numbers"].items():
        assert entry["text"] in stdout, key
    figures = {p.name for p in (quick_runs / "docs").glob(f"example_{n}_*.png")}
    assert figures == {p.name for p in FIGURES.glob(f"example_{n}_*.png")}
    for name in figures:
        data = (quick_runs / "docs" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, name


def test_quick_example_3_agrees_with_the_quoted_full_run(quick_runs):
    """WAIC of a quick run within 5 units of the full run's, and the same verdicts.

    Why 5: WAIC = -2 (lppd - p_waic) is set by the likelihood near the best fit of the 52
    data, which the multi-start optimiser reaches before any sampling, and by p_waic (about
    the number of parameters, 4); a 200-step ensemble moves it by about one unit (quick
    against full, measured: 0.1 to 1.5), while the differences the page draws conclusions
    from are 17 and 159.  The impact time of the viscoelastic fit of cloud V, well
    identified, lies within the quoted 90 % interval.
    """
    quick = json.loads((quick_runs / "out" / "03_constant_vs_viscoelastic" /
                        "numbers.json").read_text())["numbers"]
    for cloud in ("V", "C"):
        for model in ("visco", "haff"):
            key = f"ex3_{cloud}_{model}_waic"
            assert abs(quick[key]["value"] - value(key)) < 5.0, key
        assert quick[f"ex3_{cloud}_preferred"]["value"] == value(f"ex3_{cloud}_preferred")
    assert value("ex3_V_visco_q05") <= quick["ex3_V_visco_median"]["value"] \
        <= value("ex3_V_visco_q95")


def quick_report(tmp_path: Path, n: int, name: str) -> tuple[dict, str]:
    """Example ``n`` (``name``) in quick mode through the script: its ``numbers.json`` and
    stdout, once checked that it reports the keys the page quotes, prints every text it
    reports and makes the figures the page shows."""
    proc = docs_figures("--quick", "--only", str(n), "--docs", str(tmp_path / "docs"),
                        "--out", str(tmp_path / "out"))
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads((tmp_path / "out" / name / "numbers.json").read_text())
    stdout = (tmp_path / "out" / name / "stdout.txt").read_text()
    assert set(report["numbers"]) == {k for k in QUOTED if k.startswith(f"ex{n}_")}
    for key, entry in report["numbers"].items():
        assert entry["text"] in stdout, key
    assert {p.name for p in (tmp_path / "docs").glob(f"example_{n}_*.png")} == \
        {p.name for p in FIGURES.glob(f"example_{n}_*.png")}
    return report, stdout


@pytest.mark.slow
def test_quick_example_2_reports_what_the_page_quotes(tmp_path):
    quick_report(tmp_path, 2, "02_silicate_two_ages")


@pytest.mark.slow
def test_full_runs_reproduce_every_quoted_number():
    """The seeded full runs print exactly what the page quotes (about 15 min on 2 cores)."""
    proc = docs_figures("--check", timeout=7200)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]


@pytest.mark.parametrize("name", sorted(p.name for p in EXAMPLES.glob("[0-9][0-9]_*.py")))
def test_examples_are_about_100_lines_and_documented(name):
    text = (EXAMPLES / name).read_text()
    n = len(text.splitlines())
    assert 60 <= n <= 160, n
    assert text.startswith('"""') and "Scene -> data -> fit -> plots" in text
    assert "docs/figures" not in text  # an example writes only into its output directory


def test_the_prose_claims_of_example_4_hold_for_the_quoted_numbers():
    # the cloud freezes out within a minute or two and is frozen at the first epoch (3 min)
    assert value("ex4_freeze") < 60 and value("ex4_latest") < value("ex4_freeze")
    assert value("ex4_left") < 1 and value("ex4_left_max") < 1
    assert 10 < value("ex4_freeze_min") < value("ex4_freeze_max") < 180
    # delta is beyond the models: the count is the elastic total t_e/(3 tau_c0) (an upper bound)
    assert value("ex4_total") == pytest.approx(value("ex4_s_e") / 3, rel=1e-9)
    assert value("ex4_fit_frozen") == "yes"
    # t_e sampled over 3 - 30 s: frozen in (nearly) every draw, t_e inside its prior
    assert value("ex4_te_frozen") >= 0.9
    assert 3 <= value("ex4_te_q05") < value("ex4_te_median") < value("ex4_te_q95") <= 30


@pytest.mark.slow  # its fit runs the expanding model (one banded ODE per step): ~30 CPU-s
def test_quick_example_4_reports_what_the_page_quotes(tmp_path):
    proc = docs_figures("--quick", "--only", "4", "--docs", str(tmp_path / "docs"),
                        "--out", str(tmp_path / "out"))
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads((tmp_path / "out" / "04_dart_ejecta" / "numbers.json").read_text())
    stdout = (tmp_path / "out" / "04_dart_ejecta" / "stdout.txt").read_text()
    assert set(report["numbers"]) == {k for k in QUOTED if k.startswith("ex4_")}
    for key, entry in report["numbers"].items():
        assert entry["text"] in stdout, key
        if key != "ex4_fit_frozen":  # the cloud's numbers do not depend on the sampler
            assert entry["text"] == QUOTED[key]["text"], key
    assert re.search(r"warning: the scene's cloud expands .* cannot date the impact", stdout)


def test_the_prose_claims_of_example_5_hold_for_the_quoted_numbers():
    # the measured law dates its own cloud: the truth (-2 d, T0) inside its 90 % intervals
    assert value("ex5_law_impact_q05") <= -2.0 <= value("ex5_law_impact_q95")
    assert value("ex5_law_T0_q05") <= value("ex5_T0") <= value("ex5_law_T0_q95")
    assert value("ex5_law_p") > 0.01
    # the stand-in: dated too early, T0 too high, far outside its own intervals, misfit
    assert value("ex5_bias_days") < 0 and value("ex5_bias_sd") < -3
    assert value("ex5_visco_impact_q95") < -2.0
    assert value("ex5_T0_ratio") > 1 and value("ex5_visco_T0_q05") > value("ex5_T0")
    assert value("ex5_visco_p") < 1e-3
    # both gases inside their models' delta ranges
    assert value("ex5_delta_stand_in") < 0.3 and 1.0 < value("ex5_delta_eff") < 1.3


@pytest.mark.slow  # two fits, one of them building the law's table on a fresh cache (~20 s)
def test_quick_example_5_reports_what_the_page_quotes(tmp_path):
    report, _ = quick_report(tmp_path, 5, "05_ice_ring_laws")
    for key in ("tau_c0", "T0", "delta_eff", "delta_stand_in", "T_end", "a2_max"):
        # the cloud and its data do not depend on the sampler
        assert report["numbers"][f"ex5_{key}"]["text"] == QUOTED[f"ex5_{key}"]["text"], key


def test_the_prose_claims_of_example_6_hold_for_the_quoted_numbers():
    # the temperature ratios date the impact (truth -0.4 d) and q (truth 3.5); a2 alone
    # cannot (an interval of most of the 3 d prior); the monodisperse fit of class 0 misses
    assert value("ex6_both_covered") == "yes"
    assert value("ex6_both_width") < 0.2 < 2.0 < value("ex6_a2_width")
    assert value("ex6_q_q05") <= 3.5 <= value("ex6_q_q95")
    assert value("ex6_mono_covered") == "no" and value("ex6_mono_q95") < -0.4
    assert value("ex6_ratio_max") > value("ex6_ratio_first") > 1.0
    assert value("ex6_n_unconverged") == 0


@pytest.mark.slow
def test_quick_example_6_reports_what_the_page_quotes(tmp_path):
    quick_report(tmp_path, 6, "06_polydisperse")
