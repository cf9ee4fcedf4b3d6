"""Scene files: the docs/formats.md example, relative paths, raw samples, bad-input messages."""

from __future__ import annotations

import logging
import os

import astropy.units as u
import numpy as np
import pytest

from granular_dating.base.validation import InputError
from granular_dating.inference.priors import LogUniform, TruncatedNormal, Uniform
from granular_dating.observations import from_samples, sample_velocities
from granular_dating.scenefile import load_scene, read_samples_npz, write_samples_npz

CSV = """time,a2,a2_err,temperature,temperature_err
1.0,-0.010,0.002,5.0,0.1
2.0,-0.012,0.002,4.0,0.1
3.0,-0.013,0.002,,
"""

# The scene of docs/formats.md, verbatim except the impact_time prior (ends at the first epoch).
SCENE = """name = "Icy debris cloud"
[material]
preset = "water_ice"            # or explicit values with units, e.g. young_modulus = "9 GPa"
[cloud]
number_density = "100 m-3"      # optional; needed for the grain size
number_density_err = "10 m-3"   # optional
[observations]
file = "observations.csv"       # relative to the scene file
time_unit = "yr"
temperature_unit = "m2 / s2"
[priors]                        # each optional; defaults are documented
impact_time = { dist = "uniform", low = "-100 yr", high = "1 yr" }
delta = { dist = "loguniform", low = 1e-4, high = 0.3 }
tau_c0 = { dist = "loguniform", low = "1e-3 yr", high = "10 yr" }
initial_temperature = { dist = "loguniform", low = "1e-6 m2 / s2", high = "1e2 m2 / s2" }
[model]
name = "auto"                   # or any model of evolve(); "auto" = the most accurate one needed
[sampler]
seed = 1
"""


def _scene(tmp_path, text=SCENE, csv=CSV, sub="data"):
    d = tmp_path / sub
    d.mkdir(exist_ok=True)
    (d / "observations.csv").write_text(csv)
    p = d / "scene.toml"
    p.write_text(text)
    return p


def test_design_example(tmp_path, monkeypatch):
    p = _scene(tmp_path)
    monkeypatch.chdir(tmp_path)  # the CSV is found relative to the scene, not the cwd
    s = load_scene(os.path.relpath(p, tmp_path))
    assert s.name == "Icy debris cloud"
    assert s.material == {"preset": "water_ice"}
    assert s.number_density == 100 * u.m**-3 and s.number_density_err == 10 * u.m**-3
    assert s.model == "auto" and s.model_options == {} and s.sampler == {"seed": 1}
    obs = s.observations
    np.testing.assert_array_equal(obs.time, [1, 2, 3])
    assert obs.time_unit == u.yr and obs.temperature_unit == u.m**2 / u.s**2
    pr = s.priors
    assert pr.names == ("impact_time", "delta", "tau_c0", "initial_temperature",
                        "number_density")
    assert pr["impact_time"] == Uniform(-100.0, 1.0, unit="yr", name="impact_time")
    assert pr["delta"] == LogUniform(1e-4, 0.3, name="delta")
    assert pr["tau_c0"] == LogUniform(1e-3, 10.0, unit="yr", name="tau_c0")
    assert pr["initial_temperature"].low == pytest.approx(1e-6)
    # number density: the default, a normal truncated at 0 from [cloud]
    assert pr["number_density"] == TruncatedNormal(100.0, 10.0, low=0.0, unit="m-3",
                                                   name="number_density")


def test_minimal_scene_uses_defaults_and_converts_units(tmp_path, caplog):
    text = """[observations]
file = "observations.csv"
time_unit = "d"
temperature_unit = "km2 / s2"
[priors]
impact_time = { dist = "uniform", low = "-1 yr", high = "0.5 d" }
"""
    with caplog.at_level(logging.WARNING, logger="granular_dating.scenefile"):
        s = load_scene(_scene(tmp_path, text))
    assert s.name == "scene" and s.material is None and s.number_density is None
    assert s.model == "auto"
    assert "number_density" not in s.priors
    assert s.priors["impact_time"].low == pytest.approx(-365.25)
    assert s.priors["impact_time"].unit == u.d
    assert s.priors["tau_c0"].high == pytest.approx(1e2 * 2.0)  # window = 2 d
    assert s.priors["initial_temperature"].unit == u.km**2 / u.s**2
    assert caplog.text == ""  # the impact prior ends before the first epoch (1 d)


def test_prior_round_trip_through_toml(tmp_path):
    s = load_scene(_scene(tmp_path))

    def inline(d):
        items = []
        for k, v in d.items():
            items.append(f"{k} = {v!r}" if isinstance(v, float) else f'{k} = "{v}"')
        return "{ " + ", ".join(items) + " }"

    table = "\n".join(f"{k} = {inline(v)}" for k, v in s.priors.to_dict().items())
    text = SCENE.split("[priors]")[0] + "[priors]\n" + table + "\n"
    s2 = load_scene(_scene(tmp_path, text, sub="rt"))
    assert s2.priors == s.priors


def test_model_table_options(tmp_path):
    text = SCENE.replace('name = "auto"                   #', 'name = "sonine2"\nrtol = 1e-9 #')
    s = load_scene(_scene(tmp_path, text))
    assert s.model == "sonine2" and s.model_options == {"rtol": 1e-9}


def test_samples_npz(tmp_path):
    rng = np.random.default_rng(4)
    times = [0.0, 1.0, 2.5]
    samples = [sample_velocities(500, a2, 2.0, "los", rng) for a2 in (0.0, -0.02, -0.03)]
    write_samples_npz(tmp_path / "v.npz", times, samples)
    text = """[observations]
samples = "v.npz"
kind = "los"
time_unit = "yr"
velocity_unit = "km / s"
temperature_unit = "m2 / s2"
"""
    (tmp_path / "s.toml").write_text(text)
    s = load_scene(tmp_path / "s.toml")
    ref = from_samples(times, samples, kind="los", time_unit="yr", velocity_unit="km/s",
                       temperature_unit="m2/s2")
    for name in ("time", "a2", "a2_err", "temperature", "temperature_err", "cov"):
        np.testing.assert_allclose(getattr(s.observations, name), getattr(ref, name))
    assert s.observations.sample_kind == "los"


@pytest.mark.parametrize(("arrays", "needle"), [
    ({"time": [0.0], "velocity": np.ones((20, 3))}, "missing array 'epoch'"),
    ({"time": [0.0], "velocity": np.ones((20, 3)), "epoch": np.zeros(20, int),
      "junk": [1]}, "unknown array 'junk'"),
    ({"time": [0.0], "velocity": np.ones((20, 3)), "epoch": np.ones(20, int)}, "indices"),
    ({"time": [0.0], "velocity": np.ones((20, 3)), "epoch": np.zeros(20)}, "integer"),
    ({"time": [0.0], "velocity": np.ones((19, 3)), "epoch": np.zeros(20, int)}, "one row"),
])
def test_bad_npz(tmp_path, arrays, needle):
    p = tmp_path / "bad.npz"
    np.savez(p, **arrays)
    with pytest.raises(InputError, match=needle) as err:
        read_samples_npz(p, time_unit="yr", velocity_unit="m/s")
    assert str(p) in str(err.value)
    (tmp_path / "x.npz").write_text("not a zip")
    with pytest.raises(InputError, match="npz"):
        read_samples_npz(tmp_path / "x.npz", time_unit="yr", velocity_unit="m/s")


def _replace(old, new):
    assert old in SCENE, old
    return SCENE.replace(old, new)


SCENE_ERRORS = [
    ('name = "x"\nfoo = = 1\n[cloud]\n', ["not a valid TOML file", "line 2"]),
    ("name = [1, \n", ["not a valid TOML file"]),
    ("time,a2,a2_err\n1,2,3\n", ["not a valid TOML file"]),
    ('name = "x"\nname = "y"\n', ["not a valid TOML file"]),
    (SCENE + "\n[fitting]\nx = 1\n", ["unknown top-level key 'fitting'"]),
    (_replace('time_unit = "yr"', 'time_unit = "kg"'), ["[observations] time_unit", "kg"]),
    (_replace('time_unit = "yr"', 'time_unit = "years!"'), ["[observations] time_unit"]),
    (_replace('temperature_unit = "m2 / s2"', 'temperature_unit = "K"'),
     ["[observations] temperature_unit", "does not convert"]),
    (_replace('file = "observations.csv"', 'file = "nope.csv"'),
     ["[observations] file", "nope.csv", "not found"]),
    (_replace('time_unit = "yr"\n', ''), ["missing key 'time_unit'"]),
    (_replace('file = "observations.csv"', 'file = "observations.csv"\nsamples = "v.npz"'),
     ["exactly one of 'file'"]),
    (_replace('file = "observations.csv"', 'file = "observations.csv"\ncolour = 1'),
     ["[observations] unknown key 'colour'"]),
    (_replace('delta = { dist = "loguniform"', 'delta = { dist = "lognormal"'),
     ["[priors] delta.dist", "unknown prior 'lognormal'"]),
    (_replace('low = "-100 yr", high = "1 yr"', 'low = "1 yr", high = "-100 yr"'),
     ["[priors] impact_time", "low must be < high"]),
    (_replace('low = "1e-3 yr"', 'low = "1e-3 kg"'), ["[priors] tau_c0.low", "does not convert"]),
    (_replace('low = 1e-4, high = 0.3', 'low = 0, high = 0.3'), ["[priors] delta", "low > 0"]),
    (_replace("[priors]", "[priors]\nage = { dist = \"uniform\", low = 0, high = 1 }"),
     ["[priors] unknown parameter 'age'"]),
    (_replace('number_density = "100 m-3"', 'number_density = "100 kg"'),
     ["[cloud] number_density", "does not convert"]),
    (_replace('number_density_err = "10 m-3"', 'number_density_err = "-10 m-3"'),
     ["[cloud] number_density_err", "> 0"]),
    (_replace('number_density = "100 m-3"', 'grain_size = "1 mm"'),
     ["[cloud] unknown key 'grain_size'"]),
    (_replace('number_density_err = "10 m-3"', 'number_density_err = "10 m-3"\n'
              'grain_radius = "1 kg"'), ["[cloud] grain_radius", "does not convert"]),
    (_replace('number_density = "100 m-3"      # optional; needed for the grain size\n', ''),
     ["number_density_err given without number_density"]),
    (_replace('name = "auto"', 'name = "magic"'), ["[model] name", "unknown model 'magic'"]),
    (_replace("seed = 1", "seed = -1"), ["[sampler] seed", "integer >= 0"]),
    (_replace("seed = 1", 'seed = "one"'), ["[sampler] seed"]),
    (_replace("[material]\n", "[material]\n").replace("[observations]", "[observationz]"),
     ["unknown top-level key 'observationz'"]),
]


@pytest.mark.parametrize(("text", "needles"), SCENE_ERRORS)
def test_scene_errors_name_file_and_key(tmp_path, text, needles):
    p = _scene(tmp_path, text)
    with pytest.raises(InputError) as err:
        load_scene(p)
    msg = str(err.value)
    assert str(p) in msg, msg
    for needle in needles:
        assert needle in msg, (needle, msg)


def test_missing_observations_table(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('name = "x"\n')
    with pytest.raises(InputError, match=r"s\.toml: missing table \[observations\]"):
        load_scene(p)


def test_csv_error_inside_scene_names_the_csv(tmp_path):
    p = _scene(tmp_path, csv="time,a2,a2_err\n1,x,0.1\n")
    with pytest.raises(InputError, match=r"observations\.csv, line 2, column 'a2'"):
        load_scene(p)


def test_single_epoch_needs_explicit_priors(tmp_path):
    text = """[observations]
file = "observations.csv"
time_unit = "yr"
"""
    p = _scene(tmp_path, text, csv="time,a2,a2_err\n1,-0.01,0.001\n")
    with pytest.raises(InputError, match=r"scene\.toml: \[priors\].*single epoch.*impact_time"):
        load_scene(p)
    text += """[priors]
impact_time = { dist = "uniform", low = "-10 yr", high = "1 yr" }
tau_c0 = { dist = "loguniform", low = "0.01 yr", high = "10 yr" }
"""
    s = load_scene(_scene(tmp_path, text, csv="time,a2,a2_err\n1,-0.01,0.001\n", sub="b"))
    assert s.priors.names == ("impact_time", "delta", "tau_c0")


def test_not_utf8_and_missing_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_bytes(b'name = "caf\xe9"\n')
    with pytest.raises(InputError, match=r"s\.toml, line 1: not UTF-8 text .*, so not a TOML file"):
        load_scene(p)
    with pytest.raises(OSError):
        load_scene(tmp_path / "missing.toml")


def test_packaged_scene_with_observations_is_a_fit_scene(tmp_path):
    """The packaged cloud descriptions (grain_radius, velocity_dispersion in [cloud]) load as
    fit scenes once an observation file is named."""
    from importlib import resources

    text = resources.files("granular_dating.cloud").joinpath("scenes/icy_impact.toml").read_text()
    (tmp_path / "obs.csv").write_text("time,a2,a2_err\n0,-0.01,0.002\n1,-0.012,0.002\n")
    text += '\n[observations]\nfile = "obs.csv"\ntime_unit = "d"\n'
    (tmp_path / "scene.toml").write_text(text)
    sc = load_scene(tmp_path / "scene.toml")
    assert sc.model == "auto"
    assert sc.number_density is not None and sc.observations.time.size == 2


def test_grain_radius_and_a_err_are_read(tmp_path):
    text = SCENE.replace('number_density_err = "10 m-3"   # optional',
                         'number_density_err = "10 m-3"\ngrain_radius = "2 cm"\n'
                         'grain_radius_err = "1 mm"').replace(
        'preset = "water_ice"            # or explicit values with units, e.g. young_modulus '
        '= "9 GPa"', 'preset = "water_ice"\nA_err = "3e-5 s"')
    s = load_scene(_scene(tmp_path, text))
    assert s.cloud["grain_radius"].to_value(u.m) == pytest.approx(0.02)
    assert s.cloud["grain_radius_err"].to_value(u.m) == pytest.approx(1e-3)
    assert s.grain_material.A_err.to_value(u.s) == pytest.approx(3e-5)
    assert s.record()["material"]["dissipative_constant_err"] == "3e-05 s"
    assert "grain_radius_err" in s.record()["cloud"]


def test_grain_radius_err_needs_the_radius(tmp_path):
    text = SCENE.replace('number_density_err = "10 m-3"   # optional',
                         'grain_radius_err = "1 mm"')
    with pytest.raises(InputError, match="grain_radius_err given without grain_radius"):
        load_scene(_scene(tmp_path, text))


def test_a_given_without_its_error_drops_the_preset_error(tmp_path):
    text = SCENE.replace('preset = "water_ice"            # or explicit values with units, '
                         'e.g. young_modulus = "9 GPa"', 'preset = "water_ice"\nA = "2e-4 s"')
    s = load_scene(_scene(tmp_path, text))
    assert s.grain_material.dissipative_constant.to_value(u.s) == pytest.approx(2e-4)
    assert s.grain_material.A_err is None
    text = text.replace('A = "2e-4 s"', 'A = "2e-4 s"\ndissipative_constant = "2e-4 s"')
    with pytest.raises(InputError, match="give A or dissipative_constant, not both"):
        load_scene(_scene(tmp_path, text))
