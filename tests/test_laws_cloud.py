"""Measured restitution laws on the material presets, in Cloud(law=) and in scene files."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
from astropy import units as u

from granular_dating.base.validation import InputError
from granular_dating.cloud.materials import get
from granular_dating.cloud.scene import Cloud, ValidityWarning, cloud_from_table
from granular_dating.kinetics import evolve
from granular_dating.physics import laws as L
from granular_dating.scenefile import load_scene

pytestmark = pytest.mark.filterwarnings("ignore::granular_dating.cloud.scene.ValidityWarning")


# ----------------------------------------------------------------------------- presets
def test_presets_carry_their_measured_laws():
    ice = get("water_ice").law
    assert ice == L.bridges1984_frost()
    assert (ice.kind, ice.exponent, ice.v_c.to_value("cm/s")) == ("power", 0.234, 0.0077)
    assert "Bridges" in ice.source and ice.speed_range[1] == 2.0 * u.cm / u.s
    basalt = get("basalt").law
    assert basalt.kind == "constant" and basalt.value == 0.83 and "Durda" in basalt.source
    assert get("glass").law.value == 0.97
    assert get("forsterite").law is None and get("fused_quartz").law is None
    # the calibrated A stays next to the law, unchanged
    assert get("water_ice").dissipative_constant.to_value("s") == 1.4362085477e-4


def test_viscoelastic_stand_in_misses_the_bridges_law_as_documented():
    """docs/materials.md: the calibrated A misses the measured law by rms 0.05 in eps."""
    mat = get("water_ice")
    vis = L.Viscoelastic.from_material(mat, 2.5 * u.cm)
    # the calibration's target is a flat (R_eff = R, m_eff = m); identical spheres differ,
    # so compare on the calibration's own alpha
    a25 = (mat.dissipative_constant * mat.alpha(2.5 * u.cm, math.inf * u.m) ** 0.4)
    flat = L.Viscoelastic(a25)
    v = np.geomspace(5e-4, 2e-2, 9) * u.m / u.s
    rms = float(np.sqrt(np.mean((flat.eps(v) - mat.law.eps(v)) ** 2)))
    assert 0.04 < rms < 0.06
    assert vis.kind == "viscoelastic"


# ----------------------------------------------------------------------------- Cloud
def _ice_cloud(**kw):
    return Cloud("water_ice", 1 * u.cm, 1e3 / u.m**3, (0.3 * u.mm / u.s) ** 2, **kw)


def test_cloud_without_law_is_the_viscoelastic_cloud_bit_for_bit():
    c = Cloud("glass", 1 * u.mm, 1e6 / u.m**3, (1 * u.m / u.s) ** 2)
    old_delta = float((c.material.A_alpha25(c.grain_radius)
                       * c.initial_temperature**0.1).decompose().value)
    assert c.delta == old_delta and c.given_law is None
    t = np.geomspace(1, 1e4, 9) * c.tau_c0
    a2, T = c.predict(t)
    ev = evolve((t / c.tau_c0).to_value(u.one), old_delta, model="boltzmann")
    np.testing.assert_array_equal(a2.value, ev.a2)
    np.testing.assert_array_equal(T.value, (ev.u * c.initial_temperature).value)
    assert "law" not in c.summary()
    # Cloud.law is the viscoelastic law of the material, with the same delta
    assert c.law.kind == "viscoelastic"
    assert c.law.delta(c.initial_temperature) == pytest.approx(old_delta, rel=1e-14)
    assert c.theta0 == pytest.approx(math.sqrt(2) * old_delta**5, rel=1e-12)


def test_cloud_with_the_measured_law():
    c = _ice_cloud(law="measured")
    assert c.law == L.bridges1984_frost()
    assert c.theta0 == pytest.approx(math.sqrt(2) * 3e-4 / 7.7e-5, rel=1e-14)
    t = np.geomspace(1e-1, 1e4, 12) * c.tau_c0
    a2, T = c.predict(t)
    ev = evolve((t / c.tau_c0).to_value(u.one), law=c.law,
                initial_temperature=c.initial_temperature, model="closure3")
    np.testing.assert_array_equal(a2.value, ev.a2)
    np.testing.assert_array_equal(T.value, (ev.u * c.initial_temperature).value)
    s = c.summary()
    assert s["law"]["kind"] == "power" and s["theta0"] == c.theta0
    json.dumps(s["law"])
    # the viscoelastic delta rule is not applied to a measured law
    assert not any("delta =" in m for m in c.validity_messages())


def test_constant_law_cloud_is_haff():
    c = Cloud("basalt", 10 * u.cm, 1e2 / u.m**3, (1 * u.cm / u.s) ** 2, law="measured")
    assert math.isnan(c.theta0) and math.isnan(c.delta)
    t = np.geomspace(1, 1e4, 6) * c.tau_c0
    a2, T = c.predict(t)
    ev = evolve((t / c.tau_c0).to_value(u.one), None, model="haff", epsilon=0.83)
    np.testing.assert_array_equal(a2.value, ev.a2)


def test_cloud_law_refusals_and_a_material_without_A():
    with pytest.raises(InputError, match="has no measured restitution law"):
        Cloud("forsterite", 1 * u.cm, 1e3 / u.m**3, 1e-6 * u.m**2 / u.s**2, law="measured")
    with pytest.raises(InputError, match="law must be None"):
        _ice_cloud(law="bridges")
    with pytest.raises(InputError, match="law must be None"):
        _ice_cloud(law=0.8)
    # forsterite has no A: with a measured law it needs none
    c = Cloud("forsterite", 1 * u.cm, 1e3 / u.m**3, 1e-6 * u.m**2 / u.s**2,
              law=L.PowerLaw(0.3, "0.1 mm/s"))
    assert c.theta0 == pytest.approx(math.sqrt(2e-6) / 1e-4, rel=1e-12)
    with pytest.raises(InputError, match="no dissipative constant"):
        Cloud("forsterite", 1 * u.cm, 1e3 / u.m**3, 1e-6 * u.m**2 / u.s**2)


def test_measured_speed_range_is_warned():
    with pytest.warns(ValidityWarning, match="below the lowest speed .* power law was measured"):
        Cloud("water_ice", 1 * u.m, 1e-3 / u.m**3, (0.05 * u.mm / u.s) ** 2, law="measured")


def test_theta0_scaling_between_clouds():
    """Same theta0, different T0, v_c, grain size and density: the same a2(t / tau_c(0)) and
    T/T0(t / tau_c(0))."""
    a = Cloud("forsterite", 1 * u.cm, 1e3 / u.m**3, (0.3 * u.mm / u.s) ** 2,
              law=L.PowerLaw(0.234, "0.0077 cm/s"))
    b = Cloud("forsterite", 3 * u.cm, 10 / u.m**3, (30 * u.mm / u.s) ** 2,
              law=L.PowerLaw(0.234, "0.77 cm/s"))
    assert a.theta0 == pytest.approx(b.theta0, rel=1e-13)
    x = np.geomspace(1e-2, 1e4, 15)
    a2a, Ta = a.predict(x * a.tau_c0)
    a2b, Tb = b.predict(x * b.tau_c0)
    np.testing.assert_allclose(a2a.value, a2b.value, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose((Ta / a.initial_temperature).value,
                               (Tb / b.initial_temperature).value, rtol=1e-7)


# ----------------------------------------------------------------------------- scene files
CSV = "time,a2,a2_err,temperature,temperature_err\n1.0,-0.010,0.002,5.0,0.1\n2.0,-0.012,0.002,,\n"


def _scene(tmp_path, material: str) -> object:
    (tmp_path / "obs.csv").write_text(CSV)
    text = f"""name = "laws"
[material]
{material}
[cloud]
number_density = "1000 m-3"
[observations]
file = "obs.csv"
time_unit = "yr"
temperature_unit = "m2 / s2"
"""
    p = tmp_path / "scene.toml"
    p.write_text(text)
    return p


def test_scene_law_round_trip(tmp_path):
    p = _scene(tmp_path, 'preset = "water_ice"\n'
                         'law = { kind = "power", exponent = 0.234, v_c = "0.0077 cm/s" }')
    sc = load_scene(p)
    assert sc.law.scale_given and sc.law.law == L.PowerLaw(0.234, "0.0077 cm/s")
    rec = json.loads(json.dumps(sc.record()))
    assert rec["material"]["law"]["v_c"] == "7.7e-05 m / s"
    assert L.law_from_record(rec["material"]["law"]) == sc.law.law
    assert rec["material"]["measured_law"]["kind"] == "power"  # the preset's own law


def test_scene_law_without_scale_is_flagged(tmp_path):
    p = _scene(tmp_path, 'preset = "water_ice"\nlaw = { kind = "power", exponent = 0.234 }')
    sc = load_scene(p)
    assert not sc.law.scale_given
    assert sc.law.law.scale.to_value("m/s") == L.PLACEHOLDER_SCALE_M_S
    assert sc.record()["material"]["law"]["v_c"] == "sampled"


def test_scene_law_measured_and_without_law(tmp_path):
    sc = load_scene(_scene(tmp_path, 'preset = "basalt"\nlaw = "measured"'))
    assert sc.law.law == L.durda2011_granite()
    sc = load_scene(_scene(tmp_path, 'preset = "basalt"'))
    assert sc.law is None and "law" not in sc.record()["material"]


@pytest.mark.parametrize("material, pattern", [
    ('preset = "water_ice"\nlaw = { kind = "powr" }', r"\[material\] law: kind must be one of"),
    ('preset = "water_ice"\nlaw = { kind = "power", exponent = 0.2, vc = "1 cm/s" }',
     r"unknown key\(s\) vc for kind 'power'; known: kind, source, exponent, v_c"),
    ('preset = "water_ice"\nlaw = { kind = "power", exponent = -1, v_c = "1 cm/s" }',
     r"exponent must be in \(0, 50\]"),
    ('preset = "forsterite"\nlaw = "measured"', r"has no measured law"),
    ('preset = "water_ice"\nlaw = "bridges"', r'must be "measured" or a table'),
])
def test_scene_law_refusals(tmp_path, material, pattern):
    with pytest.raises(InputError, match=pattern) as err:
        load_scene(_scene(tmp_path, material))
    assert "\n" not in str(err.value) and "scene.toml" in str(err.value)


def test_cloud_from_table_with_a_law():
    scene = {"material": {"preset": "water_ice", "law": {"kind": "exponential", "eps0": 0.9,
                                                         "v_c": "4.5 cm/s"}},
             "cloud": {"grain_radius": "1 cm", "number_density": "1000 m-3",
                       "velocity_dispersion": "0.3 mm/s"}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c = cloud_from_table(scene)
    assert c.law == L.Exponential(0.9, "4.5 cm/s")
    scene["material"]["law"] = {"kind": "power", "exponent": 0.3}
    with pytest.raises(InputError, match="needs the law's scale"):
        cloud_from_table(scene)


def test_a_cloud_beyond_the_measured_domain_of_its_law_warns():
    """Cloud(law=) enforces the domain measured against direct simulation: inside it (theta0
    ~ 1 for the Bridges power law) no domain warning, far outside (theta0 ~ 90, the shipped
    limit is 10) a ValidityWarning naming theta0; both agree with check_law_domain."""
    import warnings

    import astropy.units as u

    from granular_dating.cloud.scene import Cloud
    from granular_dating.kinetics.law_validity import check_law_domain
    from granular_dating.physics.laws import PowerLaw

    law = PowerLaw(0.234, 0.0077 * u.cm / u.s)
    for speed, outside in ((0.05, False), (5.0, True)):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            cloud = Cloud("water_ice", grain_radius=0.05 * u.m, number_density=1e-2 / u.m**3,
                          initial_temperature=speed * u.mm / u.s, law=law)
        domain = [str(w.message) for w in caught if "outside the domain" in str(w.message)]
        assert bool(domain) == outside == (check_law_domain(law, cloud.theta0) is not None)
        if outside:
            assert len(domain) == 1 and f"theta0 = {cloud.theta0:.3g}" in domain[0]
