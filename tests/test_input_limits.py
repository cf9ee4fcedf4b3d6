"""Input limits and malformed input of observations, scene files and sampler settings
(docs/limits.md): every refusal is an InputError naming the parameter and the valid range.
"""

from __future__ import annotations

import re
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from granular_dating import observations as O
from granular_dating import scenefile as SF
from granular_dating.base import textfile
from granular_dating.base.validation import InputError
from granular_dating.observations.data import _NUMBER

#: The number syntax of docs/formats.md as the original (backtracking) pattern wrote it: the
#: reference the linear-time pattern must agree with.
_REFERENCE = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


@settings(max_examples=400, deadline=None)
@given(st.text(alphabet="0123456789+-.eE x", max_size=12))
def test_number_pattern_agrees_with_the_reference(s):
    assert bool(_NUMBER.fullmatch(s)) == bool(_REFERENCE.match(s) and not s.endswith("\n"))
    if _NUMBER.fullmatch(s):
        float(s)  # and everything it accepts is a Python float literal


@pytest.mark.parametrize("cell", ["1" * 130000 + "x", "." + "1" * 130000 + "e",
                                  "1" * 65000 + "e+" + "1" * 65000 + "x"])
def test_longest_non_numbers_are_refused_in_linear_time(cell):
    start = time.perf_counter()
    assert _NUMBER.fullmatch(cell) is None
    assert time.perf_counter() - start < 0.05


def test_npz_limits_are_checked_before_loading(tmp_path, monkeypatch):
    v = [O.sample_velocities(20, 0.0, rng=i) for i in range(3)]
    p = SF.write_samples_npz(tmp_path / "s.npz", [1.0, 2.0, 3.0], v)
    assert SF.read_samples_npz(p, time_unit="yr", velocity_unit="m/s").n_epochs == 3

    def no_loading(self, key):
        raise AssertionError("array loaded before its size was checked")

    monkeypatch.setattr(np.lib.npyio.NpzFile, "__getitem__", no_loading)
    monkeypatch.setattr(SF, "MAX_NPZ_GRAINS", 59)
    with pytest.raises(InputError, match=r"'velocity' has shape \(60, 3\); at most 59 grains"):
        SF.read_samples_npz(p, time_unit="yr", velocity_unit="m/s")
    monkeypatch.setattr(SF, "MAX_NPZ_GRAINS", 10**8)
    monkeypatch.setattr(O.data, "MAX_EPOCHS", 2)
    with pytest.raises(InputError, match=r"3 epochs; the number of epochs must be in \[1, 2\]"):
        SF.read_samples_npz(p, time_unit="yr", velocity_unit="m/s")


def test_a_single_npy_array_is_not_an_npz(tmp_path):
    p = tmp_path / "x.npz"
    with p.open("wb") as fh:
        np.save(fh, np.zeros(3))
    with pytest.raises(InputError, match="not an .npz archive"):
        SF.read_samples_npz(p, time_unit="yr", velocity_unit="m/s")


def test_from_samples_refuses_too_many_epochs_first(monkeypatch):
    monkeypatch.setattr(O.data, "MAX_EPOCHS", 3)
    v = [O.sample_velocities(20, 0.0, rng=i) for i in range(4)]
    with pytest.raises(InputError, match=r"4 epochs; the number of epochs must be in \[1, 3\]"):
        O.from_samples([1.0, 2.0, 3.0, 4.0], v, time_unit="yr", velocity_unit="m/s")


def _scene(tmp_path, file_value: str):
    (tmp_path / "obs.csv").write_text("time,a2,a2_err\n0,-0.01,0.002\n1,-0.012,0.002\n")
    p = tmp_path / "scene.toml"
    p.write_text(f'[observations]\nfile = "{file_value}"\ntime_unit = "yr"\n')
    return p


def test_a_too_long_file_name_names_the_key(tmp_path):
    p = _scene(tmp_path, "x" * 400 + ".csv")
    with pytest.raises(InputError, match=r"scene.toml: \[observations\] file: cannot use .*"
                                         r"File name too long"):
        SF.load_scene(p)


def test_a_huge_bare_number_names_the_key(tmp_path):
    p = _scene(tmp_path, "obs.csv")
    p.write_text(p.read_text() + "[cloud]\nnumber_density = " + "9" * 400 + "\n")
    with pytest.raises(InputError, match=r"\[cloud\] number_density: 9{20}\.\.\. is too large"):
        SF.load_scene(p)


def test_scene_file_size_limit_is_exact(tmp_path, monkeypatch):
    p = _scene(tmp_path, "obs.csv")
    monkeypatch.setattr(textfile, "MAX_TOML_BYTES", p.stat().st_size)
    assert SF.load_scene(p).observations.n_epochs == 2
    monkeypatch.setattr(textfile, "MAX_TOML_BYTES", p.stat().st_size - 1)
    with pytest.raises(InputError, match="larger than"):
        SF.load_scene(p)


@pytest.mark.parametrize("key", ["nwalkers", "max_steps", "max_draws", "n_prior_draws",
                                 "evidence_draws", "n_starts", "check_every"])
def test_sampler_upper_limits_are_inclusive(key):
    from granular_dating.inference import sampling as S

    top = {"nwalkers": S.MAX_WALKERS, "max_steps": S.MAX_STEPS, "check_every": S.MAX_STEPS,
           "n_starts": S.MAX_STARTS}.get(key, S.MAX_DRAWS)
    extra = {"nwalkers": {"max_steps": 10}, "max_steps": {"nwalkers": 4}}.get(key, {})
    assert getattr(S.SamplerSettings.from_dict({key: top, **extra}), key) == top
    with pytest.raises(InputError, match=rf"{key} must be an integer in \[\d+, {top}\]"):
        S.SamplerSettings.from_dict({key: top + 1, **extra})


def test_sampler_chain_limit():
    from granular_dating.inference import sampling as S

    assert S.MAX_CHAIN == 10**8
    S.SamplerSettings.from_dict({"nwalkers": 10**4, "max_steps": 10**4})
    with pytest.raises(InputError, match=r"nwalkers \* max_steps must be <= 100000000"):
        S.SamplerSettings.from_dict({"nwalkers": 10**4, "max_steps": 10**4 + 1})
