"""Observations: the CSV reader, the container's checks, raw velocity samples."""

from __future__ import annotations

import logging
import math

import astropy.units as u
import numpy as np
import pytest

from granular_dating.base.validation import InputError
from granular_dating.observations import (
    Observations,
    from_samples,
    read_csv,
    write_csv,
)

GOOD = """# a comment
time,a2,a2_err,temperature,temperature_err

1.5,-0.010,0.002,5.0,0.1
  # indented comment
3.0,,,4.0,0.1
2.0,-0.012,0.002,,
"""


def _write(tmp_path, text, name="obs.csv", encoding="utf-8"):
    p = tmp_path / name
    p.write_bytes(text.encode(encoding) if isinstance(text, str) else text)
    return p


def test_read_good_file_sorts_and_keeps_gaps(tmp_path, caplog):
    p = _write(tmp_path, GOOD)
    with caplog.at_level(logging.INFO, logger="granular_dating.observations"):
        obs = read_csv(p, time_unit="yr")
    assert "sorted" in caplog.text
    np.testing.assert_array_equal(obs.time, [1.5, 2.0, 3.0])
    np.testing.assert_array_equal(obs.a2[:2], [-0.010, -0.012])
    assert math.isnan(obs.a2[2]) and math.isnan(obs.a2_err[2])
    assert math.isnan(obs.temperature[1]) and obs.temperature[2] == 4.0
    ma, mt = obs.masks()
    np.testing.assert_array_equal(ma, [True, True, False])
    np.testing.assert_array_equal(mt, [True, False, True])
    assert obs.has_a2 and obs.has_temperature
    assert obs.time_unit == u.yr and obs.temperature_unit == u.m**2 / u.s**2
    assert obs.source == str(p)
    assert not obs.time.flags.writeable


def test_only_a2_columns_and_bom(tmp_path):
    p = _write(tmp_path, "\ufefftime,a2,a2_err\n0,-0.01,0.001\n1,-0.02,0.001\n")
    obs = read_csv(p, time_unit="d", temperature_unit="km2 / s2")
    assert obs.has_a2 and not obs.has_temperature
    assert obs.temperature_unit == u.km**2 / u.s**2
    assert np.all(np.isnan(obs.temperature))


def test_csv_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(-5, 5, 7))
    a2 = rng.normal(0, 0.01, 7)
    a2[[1, 4]] = np.nan
    T = rng.uniform(1, 2, 7)
    T[[0, 4, 6]] = np.nan
    obs = Observations(t, a2, np.where(np.isnan(a2), np.nan, 1e-3), T,
                       np.where(np.isnan(T), np.nan, 0.05), u.yr, u.m**2 / u.s**2)
    back = read_csv(write_csv(obs, tmp_path / "rt.csv", comment="synthetic\ntwo lines"),
                    time_unit="yr")
    for name in ("time", "a2", "a2_err", "temperature", "temperature_err"):
        np.testing.assert_array_equal(getattr(back, name), getattr(obs, name))


BAD = [
    # (file text, substrings the message must contain)
    ("a2,a2_err\n-0.01,0.001\n", ["line 1", "missing column 'time'"]),
    ("time,a2,a2_err\n1,abc,0.1\n", ["line 2", "column 'a2'", "not a number"]),
    ("time,a2,a2_err\n1,0.1,1_0\n", ["line 2", "column 'a2_err'", "not a number"]),
    ("time,a2,a2_err\n1,nan,0.1\n", ["line 2", "column 'a2'", "NaN"]),
    ("time,a2,a2_err\n1,0.1,inf\n", ["line 2", "column 'a2_err'", "infinity"]),
    ("time,a2,a2_err\n1,-0.01,\n", ["line 2", "column 'a2_err'", "no error"]),
    ("time,a2,a2_err\n1,,0.01\n", ["line 2", "column 'a2_err'", "without its value"]),
    ("time,a2,a2_err\n1,-0.01,0\n", ["line 2", "column 'a2_err'", "> 0"]),
    ("time,temperature,temperature_err\n1,3,-1\n",
     ["line 2", "column 'temperature_err'", "> 0"]),
    ("time,temperature,temperature_err\n1,-3,1\n", ["line 2", "column 'temperature'", "> 0"]),
    ("# c\ntime,a2,a2_err\n1,-0.01,0.1\n2,-0.01,0.1\n1,-0.02,0.1\n",
     ["line 5", "column 'time'", "duplicate", "line 3"]),
    ("time,a2,a2_err\n,-0.01,0.1\n", ["line 2", "column 'time'", "empty"]),
    ("time,a2,a2_err\n1,-0.01\n", ["line 2", "2 cells", "3 columns"]),
    ("time,a2\n1,-0.01\n", ["line 1", "'a2' needs column 'a2_err'"]),
    ("time,a2,a2_err,colour\n1,-0.01,0.1,red\n", ["line 1", "unknown column 'colour'"]),
    ("time;a2;a2_err\n1;-0.01;0.1\n", ["line 1", "comma"]),
    ("time,a2,a2_err,a2\n1,1,1,1\n", ["line 1", "twice"]),
    ("time\n1\n2\n", ["line 1", "no data columns"]),
    ("time,a2,a2_err,temperature,temperature_err\n1,,,,\n", ["no usable data"]),
    ("# only comments\n\n", ["no header"]),
    ("time,a2,a2_err\n", ["no data rows"]),
]


@pytest.mark.parametrize(("text", "needles"), BAD)
def test_bad_csv_names_file_and_place(tmp_path, text, needles):
    p = _write(tmp_path, text)
    with pytest.raises(InputError) as err:
        read_csv(p, time_unit="yr")
    msg = str(err.value)
    assert "\n" not in msg
    assert str(p) in msg
    for needle in needles:
        assert needle in msg, (needle, msg)


def test_wrong_encodings(tmp_path):
    p = _write(tmp_path, "time,a2,a2_err\n1,-0.01,0.1 \u00b5\n", encoding="latin-1")
    with pytest.raises(InputError, match=r"line 2: not UTF-8") as err:
        read_csv(p, time_unit="yr")
    assert str(p) in str(err.value)
    p = _write(tmp_path, "time,a2,a2_err\n1,-0.01,0.1\n", name="u16.csv", encoding="utf-16")
    with pytest.raises(InputError, match=r"u16\.csv.*(UTF-8|UTF-16)"):
        read_csv(p, time_unit="yr")


@pytest.mark.parametrize(("kw", "needle"), [
    ({"time_unit": "kg"}, "time_unit"),
    ({"time_unit": "yrr"}, "time_unit"),
    ({"time_unit": "yr", "temperature_unit": "K"}, "temperature_unit"),
])
def test_bad_units(tmp_path, kw, needle):
    p = _write(tmp_path, GOOD)
    with pytest.raises(InputError, match=needle) as err:
        read_csv(p, **kw)
    assert str(p) in str(err.value)


def test_missing_file_is_oserror(tmp_path):
    with pytest.raises(OSError):
        read_csv(tmp_path / "nope.csv", time_unit="yr")


def _obs(**kw):
    base = dict(time=[0.0, 1.0], a2=[0.0, 0.1], a2_err=[0.1, 0.1],
                temperature=[np.nan, np.nan], temperature_err=[np.nan, np.nan],
                time_unit="yr", temperature_unit="m2/s2")
    base.update(kw)
    return Observations(**base)


@pytest.mark.parametrize(("kw", "needle"), [
    ({"time": [1.0, 1.0]}, "strictly increasing"),
    ({"time": [1.0, 0.0]}, "strictly increasing"),
    ({"time": [0.0, np.inf]}, "finite"),
    ({"a2": [0.0]}, "2 values"),
    ({"a2_err": [0.1, np.nan]}, "together"),
    ({"a2_err": [0.1, -1.0]}, "> 0"),
    ({"a2": [np.nan, np.nan], "a2_err": [np.nan, np.nan]}, "no usable data"),
    ({"temperature": [-1.0, np.nan], "temperature_err": [1.0, np.nan]}, "temperature"),
    ({"time_unit": "m"}, "time_unit"),
    ({"cov": np.zeros((3, 2, 2))}, "cov"),
    ({"n_samples": [100, 100]}, "together"),
])
def test_container_checks(kw, needle):
    with pytest.raises(InputError, match=needle):
        _obs(**kw)


def test_container_properties():
    o = _obs()
    assert len(o) == 2 and o.n_epochs == 2 and o.window == 1.0
    assert o.has_a2 and not o.has_temperature
    assert "2 epochs" in repr(o)


# ----- raw samples ---------------------------------------------------------------------


def test_from_samples_units_order_and_cov():
    from granular_dating.observations import sample_velocities

    rng = np.random.default_rng(5)
    T_true = 4.0  # (km/s)^2
    samples = [sample_velocities(3000, a2, T_true, "3d", rng) for a2 in (0.05, 0.0, 0.1)]
    times = u.Quantity([2.0, 1.0, 3.0], u.yr)  # unsorted on purpose
    obs = from_samples(times, samples, kind="3d", time_unit="d", velocity_unit="km/s",
                       temperature_unit="m2/s2")
    np.testing.assert_allclose(obs.time, np.array([1.0, 2.0, 3.0]) * 365.25)
    assert obs.temperature_unit == u.m**2 / u.s**2
    # T in m2/s2 = 1e6 * (km/s)^2, within 5 sigma
    assert np.all(np.abs(obs.temperature - 4e6) < 5 * obs.temperature_err)
    assert np.all(np.abs(obs.a2 - np.array([0.0, 0.05, 0.1])) < 5 * obs.a2_err)
    np.testing.assert_allclose(obs.cov[:, 0, 0], obs.a2_err**2)
    np.testing.assert_allclose(obs.cov[:, 1, 1], obs.temperature_err**2)
    np.testing.assert_array_equal(obs.n_samples, [3000, 3000, 3000])
    assert obs.sample_kind == "3d"
    # temperature unit defaults to velocity_unit**2
    obs2 = from_samples([1, 2, 3], samples, kind="3d", time_unit="yr", velocity_unit="km/s")
    assert obs2.temperature_unit == u.km**2 / u.s**2
    np.testing.assert_allclose(obs2.temperature[[1, 0, 2]] * 1e6, obs.temperature)


def test_from_samples_quantity_velocities():
    from granular_dating.observations import sample_velocities

    v = sample_velocities(500, 0.0, 1.0, "los", 1)
    a = from_samples([0.0], [v * u.km / u.s], kind="los", time_unit="yr", velocity_unit="m/s")
    b = from_samples([0.0], [v * 1000.0], kind="los", time_unit="yr", velocity_unit="m/s")
    np.testing.assert_allclose(a.temperature, b.temperature)
    np.testing.assert_allclose(a.a2, b.a2)


@pytest.mark.parametrize(("args", "kw", "needle"), [
    (([0, 1], [np.zeros((50, 3))]), {}, "one array per epoch"),
    (([0, 0], [np.ones((50, 3)), np.ones((50, 3))]), {}, "duplicate"),
    (([0], [np.ones((50, 2))]), {}, r"shape \(n, 3\)"),
    (([0], [np.ones((5, 3))]), {}, "at least 10"),
    (([0], [np.ones((50, 3))]), {"kind": "4d"}, "kind"),
    (([0], [np.ones((50, 3))]), {"velocity_unit": "s"}, "velocity_unit"),
    (([0], [np.full((50, 3), np.nan)]), {}, "finite"),
    (([0], [np.ones((50, 3))]), {}, "all velocities are equal"),
])
def test_from_samples_errors(args, kw, needle):
    opts = {"kind": "3d", "time_unit": "yr", "velocity_unit": "m/s", "source": "f.npz"}
    opts.update(kw)
    with pytest.raises(InputError, match=needle) as err:
        from_samples(*args, **opts)
    assert "f.npz" in str(err.value) or needle == "kind"


def test_crlf_quotes_and_header_case(tmp_path):
    p = _write(tmp_path, 'Time , A2,a2_err\r\n"1.0",-0.01,0.001\r\n2,-0.02,0.001\r\n')
    obs = read_csv(p, time_unit="yr")
    np.testing.assert_array_equal(obs.time, [1.0, 2.0])
    np.testing.assert_array_equal(obs.a2, [-0.01, -0.02])


def test_quantities_are_converted_and_pickle():
    import pickle

    o = Observations(u.Quantity([1.0, 2.0], u.d), [0.0, 0.1], [0.1, 0.1],
                     u.Quantity([1.0, 2.0], u.km**2 / u.s**2), [0.1, 0.1] * u.km**2 / u.s**2,
                     time_unit="yr", temperature_unit="m2/s2")
    np.testing.assert_allclose(o.time, [1 / 365.25, 2 / 365.25])
    np.testing.assert_allclose(o.temperature, [1e6, 2e6])
    np.testing.assert_allclose(o.temperature_err, [1e5, 1e5])
    with pytest.raises(InputError, match="time: unit kg"):
        _obs(time=[1.0, 2.0] * u.kg)
    back = pickle.loads(pickle.dumps(o))
    np.testing.assert_array_equal(back.temperature, o.temperature)
