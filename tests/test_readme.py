"""The README's Python snippet runs as printed (with the demo's quick sampler settings)."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_python_snippet_runs(tmp_path, monkeypatch):
    from granular_dating.apps import demo
    from granular_dating.outputs import results

    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) == 1
    monkeypatch.chdir(tmp_path)
    # the snippet's fit takes about a minute with the demo's settings: the quick ones here,
    # and no figures (drawn and tested elsewhere)
    monkeypatch.setattr(demo, "SAMPLER", demo.QUICK_SAMPLER)
    monkeypatch.setattr(results, "write_figures", lambda *a, **k: None)
    namespace: dict = {}
    exec(compile(blocks[0], str(README), "exec"), namespace)
    assert (tmp_path / "my-scene" / "scene.toml").is_file()
    assert (tmp_path / "results" / "summary.json").is_file()
    assert namespace["result"].summary()["seed"] == 1
    assert namespace["cloud"].delta > 0
