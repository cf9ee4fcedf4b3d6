"""The examples run end to end in their quick mode (tiny sampler settings).

Each example is a script (scene -> data -> fit -> plots); here it runs as a subprocess with
``--quick --out TMP`` so that nothing is written into the repository.  The full runs (no
``--quick``) make the figures of docs/examples.md.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run_example(name: str, out: Path) -> str:
    env = dict(os.environ, MPLBACKEND="Agg", GRANULAR_DATING_QUICK="1")
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), "--quick", "--out", str(out)],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def test_every_example_is_listed_in_the_docs():
    scripts = sorted(p.name for p in EXAMPLES.glob("[0-9][0-9]_*.py"))
    assert len(scripts) >= 3
    text = (EXAMPLES.parent / "docs" / "examples.md").read_text()
    for s in scripts:
        assert s in text, s


def test_example_1_young_icy_cloud(tmp_path):
    out = run_example("01_young_icy_cloud.py", tmp_path)
    for name in ("a2_fit.png", "temperature_fit.png", "corner.png", "summary.json"):
        assert (tmp_path / name).is_file(), name
    assert "grain_diameter" in out and "impact_time" in out


@pytest.mark.slow
def test_example_2_two_ages(tmp_path):
    out = run_example("02_silicate_two_ages.py", tmp_path)
    assert (tmp_path / "ages.png").is_file() and (tmp_path / "A" / "a2_fit.png").is_file()
    for campaign in ("A: a2, 0.7 d", "B: a2 + T, 0.7 d", "C: a2, 8 d", "D: as B"):
        assert campaign in out, campaign
    assert "the paper's model dates the impact at" in out


def test_example_3_constant_vs_viscoelastic(tmp_path):
    out = run_example("03_constant_vs_viscoelastic.py", tmp_path)
    assert (tmp_path / "impact.png").is_file()
    # WAIC tells the two materials apart, each cloud preferring its own law
    assert re.search(r"cloud V \(viscoelastic\): the viscoelastic model is preferred", out), out
    assert re.search(r"cloud C \(constant eps\): the constant eps = 0\.\d+ model is preferred",
                     out), out


@pytest.mark.parametrize("name", sorted(p.name for p in EXAMPLES.glob("[0-9][0-9]_*.py")))
def test_examples_are_about_100_lines_and_documented(name):
    text = (EXAMPLES / name).read_text()
    n = len(text.splitlines())
    assert 60 <= n <= 160, n
    assert text.startswith('"""') and "Scene -> data -> fit -> plots" in text


@pytest.mark.slow  # its fit runs the expanding model (one banded ODE per step): ~30 CPU-s
def test_example_4_dart_ejecta(tmp_path):
    out = run_example("04_dart_ejecta.py", tmp_path)
    assert (tmp_path / "freeze_out.png").is_file()
    # the numbers quoted in docs/examples.md
    assert "t_e/tau_c(0) = 112" in out and "collisions per grain still to come: 37.2" in out
    assert "freeze-out 48.1 s after the impact" in out and "before 33.4 s" in out
    assert "0.00638 collisions per grain left after the first epoch" in out
    # and the fit says that the cloud cannot be dated
    assert re.search(r"warning: the scene's cloud expands .* cannot date the impact", out), out
