"""The warnings of a fit reach Python users: ``granular_dating.FitWarning``, emitted once per
warning of ``summary()["warnings"]`` when the fit ends, filtered the usual way; the command
line prints them once (with its results), not a second time as Python warnings; ``repr``
of a Result says the verdicts and how many warnings there are.

The fit is the small-delta linear case with a step cap far below what its convergence
criteria need (``n_tau = 1000``), so it ends with a convergence warning (and whatever else
its summary lists), which is the truth the emitted warnings are compared with.
"""

from __future__ import annotations

import json
import warnings
from concurrent.futures import Executor, Future

import pytest

import granular_dating as gd
from granular_dating.cli import main
from granular_dating.outputs.results import Result

from ._dating_cases import FAST, small_delta_case
from .test_fit_cli import _scene

#: Not converged by construction (n_tau = 1000 against a 200-step cap).
CAPPED = dict(FAST, nwalkers=12, max_steps=100, check_every=50, n_prior_draws=60,
              n_starts=2, n_tau=1000.0, evidence_draws=200)


def _fit(**kwargs):
    obs, priors, _ = small_delta_case()
    return gd.fit(obs, priors, model="linear", seed=1, sampler=CAPPED, **kwargs)


def _fit_warnings(records) -> list[str]:
    return [str(r.message) for r in records if issubclass(r.category, gd.FitWarning)]


@pytest.fixture(scope="module")
def warned():
    """A fit and the warnings it emitted (every warning recorded, none filtered)."""
    with warnings.catch_warnings(record=True) as records:
        warnings.simplefilter("always")
        res = _fit()
    return res, _fit_warnings(records), records


def test_fit_warning_is_a_user_warning_exported_at_the_top_level():
    assert issubclass(gd.FitWarning, UserWarning)
    assert "FitWarning" in gd.__all__ and "FitWarning" in dir(gd)
    from granular_dating.base.validation import FitWarning

    assert gd.FitWarning is FitWarning


def test_each_summary_warning_is_emitted_once_when_the_fit_ends(warned):
    res, emitted, records = warned
    summary = res.summary()["warnings"]
    assert any("not converged" in w for w in summary)  # the case's construction
    assert emitted == summary  # each once, in the summary's order
    # attributed to the caller of fit (this file), not to the library's internals
    assert {r.filename for r in records if issubclass(r.category, gd.FitWarning)} == {__file__}


def test_pytest_warns_sees_the_fit_warning():
    with pytest.warns(gd.FitWarning) as records:
        _fit()
    assert any("not converged" in str(r.message) for r in records)


def test_simplefilter_ignore_silences_them():
    with warnings.catch_warnings(record=True) as records:
        warnings.simplefilter("always")
        warnings.simplefilter("ignore", gd.FitWarning)
        res = _fit()
    assert _fit_warnings(records) == [] and res.summary()["warnings"]


def test_repr_shows_the_verdicts_and_the_number_of_warnings(warned):
    res = warned[0]
    s = res.summary()
    text = repr(res)
    assert "converged=False" in text and f"warnings={len(s['warnings'])})" in text
    assert f"dating='{s['dating']['verdict']}'" in text  # the fit's dating verdict
    # without a dating block (an older summary) the repr leaves it out
    old = Result(res.data, {k: v for k, v in s.items() if k != "dating"} | {"warnings": []})
    assert "dating=" not in repr(old) and repr(old).endswith("warnings=0)")
    dated = Result(res.data, {**s, "dating": {"verdict": "bounded"}, "warnings": []})
    assert "dating='bounded'" in repr(dated) and repr(dated).endswith("warnings=0)")


def test_the_command_line_prints_each_warning_once(tmp_path, capsys):
    scene = _scene(tmp_path, max_steps=200)
    out = tmp_path / "res"
    with warnings.catch_warnings(record=True) as records:
        warnings.simplefilter("always")
        assert main(["fit", str(scene), "--out", str(out), "--no-progress",
                     "--no-figures"]) == 0
    assert _fit_warnings(records) == []  # not as Python warnings ...
    printed = capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())["warnings"]
    lines = [ln[len("warning: "):] for ln in printed.out.splitlines()
             if ln.startswith("warning: ")]
    assert lines == summary and summary  # ... but with the results, once each
    assert "FitWarning" not in printed.err
    with warnings.catch_warnings(record=True) as after:  # the filter is not left behind
        warnings.simplefilter("always")
        warnings.warn("x", gd.FitWarning, stacklevel=1)
    assert len(after) == 1


class _InlineExecutor(Executor):
    """Runs each task at once in this process (the tasks' warnings filters are this
    process's)."""

    def submit(self, fn, /, *args, **kwargs):
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - handed to the future
            future.set_exception(exc)
        return future


def test_fit_many_emits_the_warnings_of_each_task_once_named_by_task():
    obs, priors, _ = small_delta_case()
    task = {"observations": obs, "priors": priors, "model": "linear", "sampler": CAPPED}
    with warnings.catch_warnings(record=True) as records:
        warnings.simplefilter("always")
        results = gd.fit_many([dict(task, seed=1), dict(task, seed=2)],
                              executor=_InlineExecutor())
    expected = [f"task {i}: {w}" for i, r in enumerate(results)
                for w in r.summary()["warnings"]]
    assert _fit_warnings(records) == expected and expected
