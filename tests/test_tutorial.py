"""``examples/tutorial.ipynb`` runs from top to bottom (quick sampler, a temporary directory).

What it must show is checked on what it wrote: the observations it made, the scene file it
fitted and the posterior it saved, read back independently of the notebook.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

NOTEBOOK = Path(__file__).resolve().parent.parent / "examples" / "tutorial.ipynb"


def test_tutorial_notebook_runs(tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    out = tmp_path / "tutorial-out"
    monkeypatch.setenv("GRANULAR_DATING_TUTORIAL_OUT", str(out))
    monkeypatch.setenv("GRANULAR_DATING_QUICK", "1")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), \
        "commit the notebook without outputs"
    nbclient.NotebookClient(nb, timeout=120, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    # every cell ran without an error, and the last one shows the arviz summary table
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type == "error"]
    assert not errors, errors
    # a clean progress display (widgets with ipywidgets, none without): no TqdmWarning and
    # no text bar redrawn as dozens of stream outputs
    streams = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
               if o.output_type == "stream"]
    text = "".join(o.get("text", "") for o in streams)
    assert "TqdmWarning" not in text and "IProgress" not in text, text[:500]
    bars = [o for o in streams if "%|" in o.get("text", "") or "it/s]" in o.get("text", "")]
    assert not bars and len(streams) <= 6, [o.get("text", "")[:80] for o in streams]
    last = nb.cells[-1].outputs[-1]["data"]["text/plain"]
    for name in ("impact_time", "delta", "tau_c0", "initial_temperature"):
        assert name in last
    # what it wrote: a scene that the package reads, and the saved posterior
    from granular_dating.outputs.results import Result
    from granular_dating.scenefile import load_scene

    scene = load_scene(out / "scene.toml")
    assert scene.observations.time.size == 16
    res = Result.load(out / "results")
    s = res.summary()
    assert s["scene"] == "Tutorial: dirty-ice debris cloud" and s["seed"] == 1
    # the figures were drawn inline (PNG outputs of the two figure cells)
    pngs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
            if "image/png" in o.get("data", {})]
    assert len(pngs) == 2
    # the injected impact (-4 d) is inside the prior and the posterior is finite
    assert np.isfinite(res.draws("impact_time")).all()
    assert json.loads(res.data.attrs["summary_json"])["n_epochs"] == 16
