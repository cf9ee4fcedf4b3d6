"""Fuzzing of the observations CSV reader (:func:`granular_dating.observations.read_csv`).

Malformed input - truncated files, random bytes, other encodings, a byte-order mark, huge
numbers, NaN/inf strings, stray delimiters and quotes, missing headers - must give either
valid :class:`Observations` or an :class:`InputError` whose one-line message names the file;
never another exception, never a hang (hypothesis deadline).  A byte-order mark is accepted
and changes nothing.

``scripts/fuzz.py`` multiplies ``max_examples`` by ``GD_FUZZ_SCALE``.
"""

from __future__ import annotations

import math
import os
import time
from datetime import timedelta
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from granular_dating.base.validation import InputError
from granular_dating.observations import read_csv

SCALE = int(os.environ.get("GD_FUZZ_SCALE", "1"))

VALID = (
    "# a cooling cloud\n"
    "time,a2,a2_err,temperature,temperature_err\n"
    "0.0,-0.010,0.002,1.00,0.05\n"
    "1.0,-0.012,0.001,,\n"
    "2.5,,,0.70,0.04\n"
    "4.0,-0.013,0.002,0.60,0.03\n"
)

TOKENS = [
    "nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e999", "-1e999", "1" * 400,
    "9" * 5000, "1e-400", "0x10", "1_000", "1,5", " ", "", "\u2212" "1", "1e", "e5", "+", ".",
    "--1", "1.2.3", "true", "None", "'1'", '"1"', '"', ";", "\t", "1;2", "\x00", "\ufeff",
    "0", "-0", "-1", "1e308", "4.9e-324", "١", "\u00a0" "1",
]

SETTINGS = dict(deadline=timedelta(seconds=5), suppress_health_check=[HealthCheck.too_slow,
                HealthCheck.function_scoped_fixture])


def _check_outcome(path: Path) -> None:
    """read_csv gives valid Observations or a one-line InputError naming the file."""
    try:
        obs = read_csv(path, time_unit="yr")
    except InputError as err:
        msg = str(err)
        assert msg.startswith(str(path)), msg
        assert "\n" not in msg, msg
        return
    t = obs.time
    assert t.ndim == 1 and t.size >= 1 and np.all(np.isfinite(t))
    assert np.all(np.diff(t) > 0)
    for value, err in (("a2", "a2_err"), ("temperature", "temperature_err")):
        v, e = getattr(obs, value), getattr(obs, err)
        assert np.array_equal(np.isnan(v), np.isnan(e))
        assert not np.any(np.isinf(v)) and not np.any(np.isinf(e))
        assert np.all(e[~np.isnan(e)] > 0)
    assert obs.has_a2 or obs.has_temperature


def _write(tmp_path: Path, data: bytes) -> Path:
    p = tmp_path / "obs.csv"
    p.write_bytes(data)
    return p


@settings(max_examples=60 * SCALE, **SETTINGS)
@given(cut=st.integers(min_value=0, max_value=len(VALID.encode())))
def test_truncated_file(tmp_path, cut):
    _check_outcome(_write(tmp_path, VALID.encode()[:cut]))


@settings(max_examples=80 * SCALE, **SETTINGS)
@given(data=st.binary(max_size=400))
def test_random_bytes(tmp_path, data):
    _check_outcome(_write(tmp_path, data))


@settings(max_examples=80 * SCALE, **SETTINGS)
@given(text=st.text(alphabet=st.characters(codec="utf-8"), max_size=300),
       with_header=st.booleans())
def test_random_text_after_header(tmp_path, text, with_header):
    head = "time,a2,a2_err\n" if with_header else ""
    _check_outcome(_write(tmp_path, (head + text).encode("utf-8", "surrogatepass")))


@settings(max_examples=150 * SCALE, **SETTINGS)
@given(row=st.integers(1, 4), col=st.integers(0, 4), token=st.sampled_from(TOKENS))
def test_bad_cell_values(tmp_path, row, col, token):
    lines = VALID.splitlines()
    cells = lines[1 + row].split(",")
    cells[col] = token
    lines[1 + row] = ",".join(cells)
    _check_outcome(_write(tmp_path, ("\n".join(lines) + "\n").encode("utf-8", "replace")))


@settings(max_examples=150 * SCALE, **SETTINGS)
@given(pos=st.integers(0, len(VALID)), junk=st.sampled_from([",", ";", "\t", '"', "'", "|",
                                                            "\r", "\n", ",,", '"\n', "#",
                                                            "\x00", "\ufeff", "\\"]))
def test_stray_delimiters_and_quotes(tmp_path, pos, junk):
    _check_outcome(_write(tmp_path, (VALID[:pos] + junk + VALID[pos:]).encode()))


@settings(max_examples=30 * SCALE, **SETTINGS)
@given(k=st.integers(0, 5))
def test_lines_dropped(tmp_path, k):
    lines = VALID.splitlines()
    del lines[k]
    _check_outcome(_write(tmp_path, ("\n".join(lines) + "\n").encode()))


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-le", "utf-32", "latin-1", "cp1252"])
def test_other_encodings_are_named(tmp_path, encoding):
    # non-ASCII text in a comment: none of these byte strings is valid UTF-8 (or it has NULs)
    text = VALID.replace("# a cooling cloud", "# nuage refroidi \u00e9t\u00e9")
    p = _write(tmp_path, text.encode(encoding))
    with pytest.raises(InputError, match="UTF") as err:
        read_csv(p, time_unit="yr")
    assert str(err.value).startswith(str(p))
    assert "line " in str(err.value)


def test_byte_order_mark_is_accepted(tmp_path):
    plain = read_csv(_write(tmp_path, VALID.encode()), time_unit="yr")
    bom = read_csv(_write(tmp_path, b"\xef\xbb\xbf" + VALID.encode()), time_unit="yr")
    for name in ("time", "a2", "a2_err", "temperature", "temperature_err"):
        np.testing.assert_array_equal(getattr(plain, name), getattr(bom, name))


def test_values_match_the_file(tmp_path):
    # the reference parse the fuzz tests perturb: numbers exactly as written, NaN for blanks
    obs = read_csv(_write(tmp_path, VALID.encode()), time_unit="yr")
    np.testing.assert_array_equal(obs.time, [0.0, 1.0, 2.5, 4.0])
    np.testing.assert_array_equal(obs.a2[[0, 1, 3]], [-0.010, -0.012, -0.013])
    assert math.isnan(obs.a2[2]) and math.isnan(obs.temperature[1])


@pytest.mark.parametrize("token", ["nan", "inf", "-Infinity", "1e999"])
def test_nan_and_inf_strings_are_refused_by_name(tmp_path, token):
    p = _write(tmp_path, VALID.replace("0.70", token).encode())
    with pytest.raises(InputError, match=r"line 5, column 'temperature'"):
        read_csv(p, time_unit="yr")


def test_missing_header_is_named(tmp_path):
    p = _write(tmp_path, "\n".join(VALID.splitlines()[2:]).encode())
    with pytest.raises(InputError, match="header"):
        read_csv(p, time_unit="yr")


def test_empty_and_comment_only_files(tmp_path):
    for data in (b"", b"\n\n", b"# only a comment\n", b"\xef\xbb\xbf"):
        with pytest.raises(InputError, match="no header"):
            read_csv(_write(tmp_path, data), time_unit="yr")


def test_missing_file_is_an_oserror(tmp_path):
    with pytest.raises(OSError):
        read_csv(tmp_path / "nope.csv", time_unit="yr")


def test_long_non_number_cell_is_refused_quickly(tmp_path):
    # a correct tokenizer refuses this in microseconds; the quadratic regex needs ~n^2/2 steps
    p = _write(tmp_path, VALID.replace("0.70", "1" * 3000 + "x").encode())
    start = time.perf_counter()
    with pytest.raises(InputError, match="not a number"):
        read_csv(p, time_unit="yr")
    assert time.perf_counter() - start < 0.1
