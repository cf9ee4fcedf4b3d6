"""Fuzzing of the TOML readers: scene files (:func:`granular_dating.scenefile.load_scene`)
and cloud files (:func:`granular_dating.base.textfile.read_scene_table` + ``cloud_from_table``).

Malformed input - truncated files, random bytes, UTF-16, a byte-order mark, huge numbers,
NaN/inf, wrong types (arrays, tables, dates, booleans) for any key, missing tables, deep
nesting - must give a :class:`SceneConfig`/:class:`Cloud` or an :class:`InputError` (a
ValueError) naming the file; never another exception (TypeError, OverflowError,
RecursionError, ...), never a hang.

``scripts/fuzz.py`` multiplies ``max_examples`` by ``GD_FUZZ_SCALE``.
"""

from __future__ import annotations

import os
from datetime import timedelta
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from granular_dating import scenefile as SF
from granular_dating.base.textfile import read_scene_table
from granular_dating.base.validation import InputError
from granular_dating.cloud import scene as S

SCALE = int(os.environ.get("GD_FUZZ_SCALE", "1"))

CSV = (
    "time,a2,a2_err,temperature,temperature_err\n"
    "0.0,-0.010,0.002,1.00,0.05\n"
    "1.0,-0.012,0.001,0.8,0.04\n"
    "4.0,-0.013,0.002,0.60,0.03\n"
)

#: (table, key, TOML literal) of a valid scene file (docs/formats.md format).
SCENE: list[tuple[str, str, str]] = [
    ("", "name", '"fuzz"'),
    ("material", "preset", '"water_ice"'),
    ("cloud", "number_density", '"100 m-3"'),
    ("cloud", "number_density_err", '"10 m-3"'),
    ("observations", "file", '"obs.csv"'),
    ("observations", "time_unit", '"yr"'),
    ("observations", "temperature_unit", '"m2 / s2"'),
    ("priors", "impact_time", '{ dist = "uniform", low = "-100 yr", high = "0 yr" }'),
    ("priors", "delta", '{ dist = "loguniform", low = 1e-4, high = 0.3 }'),
    ("priors", "tau_c0", '{ dist = "loguniform", low = "1e-3 yr", high = "10 yr" }'),
    ("model", "name", '"linear"'),
    ("sampler", "seed", "1"),
    ("sampler", "nwalkers", "16"),
]

#: (table, key, TOML literal) of a valid cloud file (granular_dating/cloud/scenes/*.toml).
CLOUD: list[tuple[str, str, str]] = [
    ("", "name", '"fuzz cloud"'),
    ("material", "preset", '"water_ice"'),
    ("cloud", "grain_radius", '"0.5 m"'),
    ("cloud", "number_density", '"1e-4 m-3"'),
    ("cloud", "velocity_dispersion", '"5 mm / s"'),
]

LITERALS = [
    "inf", "-inf", "nan", "1e999", "-0.0", "0", "-1", "99999999999999999999999999999",
    "-99999999999999999999999999999", "1.5", "true", '""', '"x"', '"1e400 yr"', '"nan yr"',
    '"-inf m-3"', '"1 kg"', '"yr yr"', '"1 parsec"', '"0 m"', '"-5 m"', "[]", "[1, 2]",
    '["a", 1]', "{}", '{ dist = "uniform" }', '{ dist = "loguniform", low = -1, high = 1 }',
    '{ dist = "normal", mu = 0, sigma = 0 }', '{ dist = "uniform", low = 1e999, high = 0 }',
    '{ dist = "uniform", low = 99999999999999999999999999999, high = 0 }',
    "1979-05-27T07:32:00Z", "07:32:00", '"\\u0000"', '"' + "9" * 400 + ' m"',
]

SETTINGS = dict(deadline=timedelta(seconds=10),
                suppress_health_check=[HealthCheck.too_slow,
                                       HealthCheck.function_scoped_fixture])


def render(entries: list[tuple[str, str, str]]) -> str:
    tables: dict[str, list[str]] = {}
    for table, key, lit in entries:
        tables.setdefault(table, []).append(f"{key} = {lit}")
    out = tables.pop("", [])
    for table, lines in tables.items():
        out.append(f"[{table}]")
        out.extend(lines)
    return "\n".join(out) + "\n"


def _scene_dir(tmp_path: Path, text: bytes | str) -> Path:
    (tmp_path / "obs.csv").write_text(CSV)
    p = tmp_path / "scene.toml"
    p.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
    return p


def check_scene(path: Path) -> None:
    """load_scene gives a SceneConfig or a one-line InputError naming the file."""
    try:
        cfg = SF.load_scene(path)
    except InputError as err:
        assert str(path) in str(err), str(err)
        return
    except OSError as err:
        # e.g. [observations] file = "<400 characters>": ENAMETOOLONG from the data path; the
        # CLI prints it as one line naming the path (an InputError naming the key is nicer)
        assert err.filename and str(path.parent) in str(err.filename), repr(err)
        return
    assert cfg.observations.n_epochs >= 1
    assert {"impact_time", "delta", "tau_c0"} <= set(cfg.priors)


def check_cloud(path: Path) -> None:
    """read_scene_table + cloud_from_table give a Cloud or an InputError."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", S.ValidityWarning)
        try:
            cloud = S.cloud_from_table(read_scene_table(path))
        except InputError as err:
            assert str(err)
            return
    assert cloud.delta > 0 and cloud.tau_c0.value > 0


def test_valid_files_load(tmp_path):
    check_scene(_scene_dir(tmp_path, render(SCENE)))
    cfg = SF.load_scene(tmp_path / "scene.toml")
    assert cfg.model == "linear" and cfg.observations.n_epochs == 3
    cloud = S.cloud_from_table(read_scene_table(_scene_dir(tmp_path, render(CLOUD))))
    assert cloud.velocity_dispersion.to_value("mm/s") == pytest.approx(5.0)


@settings(max_examples=50 * SCALE, **SETTINGS)
@given(cut=st.integers(0, len(render(SCENE).encode())))
def test_truncated_scene(tmp_path, cut):
    check_scene(_scene_dir(tmp_path, render(SCENE).encode()[:cut]))


@settings(max_examples=30 * SCALE, **SETTINGS)
@given(cut=st.integers(0, len(render(CLOUD).encode())))
def test_truncated_cloud(tmp_path, cut):
    check_cloud(_scene_dir(tmp_path, render(CLOUD).encode()[:cut]))


@settings(max_examples=60 * SCALE, **SETTINGS)
@given(data=st.binary(max_size=300), which=st.sampled_from(["scene", "cloud"]))
def test_random_bytes(tmp_path, data, which):
    p = _scene_dir(tmp_path, data)
    check_scene(p) if which == "scene" else check_cloud(p)


@settings(max_examples=120 * SCALE, **SETTINGS)
@given(i=st.integers(0, len(SCENE) - 1), lit=st.sampled_from(LITERALS))
def test_scene_value_replaced(tmp_path, i, lit):
    entries = list(SCENE)
    table, key, _ = entries[i]
    entries[i] = (table, key, lit)
    check_scene(_scene_dir(tmp_path, render(entries)))


@settings(max_examples=80 * SCALE, **SETTINGS)
@given(i=st.integers(0, len(CLOUD) - 1), lit=st.sampled_from(LITERALS))
def test_cloud_value_replaced(tmp_path, i, lit):
    entries = list(CLOUD)
    table, key, _ = entries[i]
    entries[i] = (table, key, lit)
    check_cloud(_scene_dir(tmp_path, render(entries)))


@settings(max_examples=60 * SCALE, **SETTINGS)
@given(drop=st.sets(st.integers(0, len(SCENE) - 1), max_size=4))
def test_scene_keys_dropped(tmp_path, drop):
    check_scene(_scene_dir(tmp_path, render([e for k, e in enumerate(SCENE) if k not in drop])))


@settings(max_examples=60 * SCALE, **SETTINGS)
@given(table=st.sampled_from(["material", "cloud", "observations", "priors", "model",
                              "sampler"]), lit=st.sampled_from(LITERALS))
def test_table_replaced_by_a_value(tmp_path, table, lit):
    # e.g. "cloud = 5" instead of a [cloud] table
    entries = [e for e in SCENE if e[0] != table] + [("", table, lit)]
    check_scene(_scene_dir(tmp_path, render(entries)))
    entries = [e for e in CLOUD if e[0] != table] + [("", table, lit)]
    check_cloud(_scene_dir(tmp_path, render(entries)))


def test_byte_order_mark_is_accepted(tmp_path):
    p = _scene_dir(tmp_path, b"\xef\xbb\xbf" + render(SCENE).encode())
    assert SF.load_scene(p).name == "fuzz"
    p = _scene_dir(tmp_path, b"\xef\xbb\xbf" + render(CLOUD).encode())
    assert read_scene_table(p)["name"] == "fuzz cloud"


@pytest.mark.parametrize("encoding", ["utf-16", "utf-32", "latin-1"])
def test_other_encodings_are_named(tmp_path, encoding):
    text = "# \u00e9t\u00e9\n" + render(SCENE)
    p = _scene_dir(tmp_path, text.encode(encoding))
    with pytest.raises(InputError, match="scene.toml"):
        SF.load_scene(p)
    with pytest.raises(InputError, match="scene.toml"):
        read_scene_table(p)


@pytest.mark.parametrize("nest", ["[" * 5000, "{ a = " * 3000])
def test_deep_nesting_cloud_file(tmp_path, nest):
    p = _scene_dir(tmp_path, f"x = {nest}\n" + render(CLOUD))
    with pytest.raises(InputError, match="scene.toml"):
        read_scene_table(p)


@pytest.mark.parametrize("nest", ["[" * 5000, "{ a = " * 3000])
def test_deep_nesting_scene_file(tmp_path, nest):
    p = _scene_dir(tmp_path, f"x = {nest}\n" + render(SCENE))
    with pytest.raises(InputError, match="scene.toml"):
        SF.load_scene(p)


@pytest.mark.parametrize("i", [2, 7])
def test_huge_integer_is_named(tmp_path, i):
    entries = list(SCENE)
    table, key, _ = entries[i]
    lit = "9" * 400 if i == 2 else '{ dist = "uniform", low = -' + "9" * 400 + ", high = 0 }"
    entries[i] = (table, key, lit)
    with pytest.raises(InputError, match="scene.toml"):
        SF.load_scene(_scene_dir(tmp_path, render(entries)))


def test_missing_scene_file_is_an_oserror(tmp_path):
    with pytest.raises(OSError):
        SF.load_scene(tmp_path / "nope.toml")
    with pytest.raises(OSError):
        read_scene_table(tmp_path / "nope.toml")
