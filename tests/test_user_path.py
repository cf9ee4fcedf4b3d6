"""What a new user meets first: unit spellings, a CSV given where a scene is expected, the
checkpoint's lock file after a fit, the fit's wall time, progress bars in a notebook, and
how to run the tutorial notebook."""

from __future__ import annotations

import os
import re
import shutil
import sys
import warnings
from pathlib import Path

import astropy.units as u
import pytest

import granular_dating as gd
from granular_dating.base.validation import UNIT_SPELLINGS, InputError, as_quantity, as_unit
from granular_dating.cli import main
from granular_dating.inference.checkpoint import CheckpointError, WriterLock
from granular_dating.scenefile import load_scene

from .test_fit_cli import _scene

ROOT = Path(__file__).resolve().parent.parent


# ---------------------------------------------------------------- unit spellings
@pytest.mark.parametrize("spelling, unit", [("days", "d"), ("hrs", "h"), ("hours", "h"),
                                            ("secs", "s"), ("yrs", "yr"), ("years", "yr")])
def test_a_common_spelling_of_a_time_unit_gets_the_unit_suggested(tmp_path, spelling, unit):
    with pytest.raises(InputError, match=rf"'{spelling}' is not a unit astropy understands "
                                         rf"\(did you mean '{unit}'\?\)"):
        as_unit("time_unit", spelling, "s")
    with pytest.raises(InputError, match=rf"'-3 {spelling}' is not a quantity .*\(did you "
                                         rf"mean '-3 {unit}'\?\)"):
        as_quantity("low", f"-3 {spelling}", "s", positive=False)
    # in a scene file, where the user typed it
    path = _scene(tmp_path)
    path.write_text(path.read_text().replace('time_unit = "d"', f'time_unit = "{spelling}"'))
    with pytest.raises(InputError, match=rf"time_unit: '{spelling}' .*did you mean '{unit}'"):
        load_scene(path)


def test_every_suggested_unit_is_one_astropy_understands():
    for spelling, unit in UNIT_SPELLINGS.items():
        assert u.Unit(unit).is_equivalent(u.s), (spelling, unit)
        with pytest.raises(ValueError):
            u.Unit(spelling)  # else the suggestion would never be needed
    with pytest.raises(InputError) as exc:  # no suggestion for what is not a known spelling
        as_unit("time_unit", "fortnights", "s")
    assert "did you mean" not in str(exc.value)


# ---------------------------------------------------------------- a CSV given as a scene
def test_fitting_a_csv_says_how_to_read_it(tmp_path):
    csv = tmp_path / "good.csv"
    csv.write_text("# observations\ntime,a2,a2_err\n1,0.01,0.001\n2,0.012,0.001\n")
    txt = tmp_path / "good.txt"  # not named .csv, but its header is the observations'
    txt.write_text(csv.read_text())
    for path in (csv, txt):
        with pytest.raises(InputError, match=r"not a valid TOML file but a CSV file of "
                                             r"observations: read it with granular_dating\."
                                             r"observations\.read_csv\(") as exc:
            gd.fit(path)
        assert "\n" not in str(exc.value)
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(InputError, match="not a valid TOML file") as exc:  # a broken scene
        gd.fit(bad)
    assert "CSV" not in str(exc.value)


# ---------------------------------------------------------------- the checkpoint's lock file
def test_the_lock_file_is_removed_when_its_writer_releases_it(tmp_path):
    ck = tmp_path / "ck.h5"
    lock = WriterLock(ck)
    lock.acquire()
    assert lock.lock_path.is_file()
    with pytest.raises(CheckpointError, match="being written by another fit"):
        WriterLock(ck).acquire()
    lock.release()
    assert not lock.lock_path.exists()
    lock.release()  # idempotent
    # a stale lock file (its writer killed: no flock on it) is taken over, then removed
    lock.lock_path.write_text("12345\n")
    again = WriterLock(ck)
    again.acquire()
    assert again.held and lock.lock_path.read_text().strip() == str(os.getpid())
    again.release()
    assert not lock.lock_path.exists()


def test_a_lock_taken_on_a_file_removed_meanwhile_is_taken_again(tmp_path, monkeypatch):
    """Writer B opens the lock file, writer A releases (removes) it, B's flock succeeds on
    the removed file: B must notice and lock the current file, so that a third writer is
    still refused."""
    ck = tmp_path / "ck.h5"
    real = WriterLock._acquire_once
    raced: list[int] = []

    def racing(self):
        real(self)
        if not raced and self.held:  # the file replaced between B's open and its check
            raced.append(1)
            os.unlink(self.lock_path)
            self.lock_path.write_text("")

    monkeypatch.setattr(WriterLock, "_acquire_once", racing)
    b = WriterLock(ck)
    b.acquire()
    assert raced and b.held and os.fstat(b._fd).st_ino == os.stat(b.lock_path).st_ino
    with pytest.raises(CheckpointError, match="being written"):
        WriterLock(ck).acquire()
    b.release()


def test_a_cli_fit_leaves_no_lock_file_and_prints_its_wall_time(tmp_path, capsys):
    scene = _scene(tmp_path, max_steps=100)
    out = tmp_path / "res"
    out.mkdir()
    (out / "checkpoint.h5.lock").write_text("999999\n")  # stale, from a killed fit
    assert main(["fit", str(scene), "--out", str(out), "--no-progress", "--no-figures"]) == 0
    assert (out / "checkpoint.h5").is_file() and not (out / "checkpoint.h5.lock").exists()
    head = capsys.readouterr().out.splitlines()[0]
    assert re.fullmatch(r"model \S+, seed 4, converged (True|False), \d+ s", head), head


# ---------------------------------------------------------------- progress bars
def test_progress_bars_in_a_terminal_and_in_a_notebook(monkeypatch):
    from tqdm.std import tqdm as text_bar

    from granular_dating.base import progress

    assert not progress.in_jupyter_kernel()  # pytest is no kernel
    with progress.progress_bar(total=3, disable=True) as bar:
        assert type(bar) is text_bar
    # a kernel without ipywidgets: no bar at all, and no TqdmWarning (tqdm.auto's)
    monkeypatch.setattr(progress, "in_jupyter_kernel", lambda: True)
    real_find_spec = progress.importlib.util.find_spec
    monkeypatch.setattr(progress.importlib.util, "find_spec",
                        lambda name, *a: None if name == "ipywidgets" else
                        real_find_spec(name, *a))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with progress.progress_bar(total=3, desc="sampling") as bar:
            bar.update(3)
            assert bar.disable


def test_the_readme_says_how_to_run_the_notebook():
    text = (ROOT / "README.md").read_text()
    assert "jupyter execute examples/tutorial.ipynb" in text
    pytest.importorskip("nbclient")
    # the command comes with nbclient (the notebook extra, in the test extra)
    assert shutil.which("jupyter-execute", path=str(Path(sys.executable).parent))
