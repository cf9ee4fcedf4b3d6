"""Restitution-law objects (granular_dating.physics.laws): formulas, limits, mapping, refusals."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from astropy import units as u

from granular_dating.base.validation import InputError
from granular_dating.physics import laws as L
from granular_dating.physics import restitution

CM_S = u.cm / u.s


def all_laws():
    return [
        L.bridges1984_frost(),
        L.PowerLaw(1.3, "2 mm/s"),
        L.Exponential(0.9, "4.5 cm/s"),
        L.Constant(0.83),
        L.Tabulated([0.1, 0.5, 2.0, 5.0] * CM_S, [0.95, 0.8, 0.6, 0.5]),
        L.Viscoelastic(0.05 * (u.s / u.m) ** 0.2),
    ]


# ----------------------------------------------------------------------------- formulas
def test_power_law_is_the_bridges_formula_and_elastic_below_v_c():
    law = L.bridges1984_frost()
    v = np.array([1e-4, 0.0077, 0.01, 0.1, 1.0, 2.0])  # cm/s
    eps = law.eps(v * CM_S)
    want = np.minimum(1.0, (v / 0.0077) ** -0.234)
    np.testing.assert_allclose(eps, want, rtol=1e-14)
    assert np.all(eps[:2] == 1.0)
    # the equivalent printed form 0.32 (v / 1 cm/s)^-0.234 (two digits)
    assert abs(law.eps(1.0 * CM_S) - 0.32) < 0.005
    # the material module's calibration data is the same law
    from granular_dating.cloud.materials import bridges1984_ice

    np.testing.assert_allclose(eps, bridges1984_ice(v / 100.0), rtol=1e-14)


def test_exponential_limits():
    law = L.Exponential(0.9, "4.5 cm/s")
    assert law.eps(0.0 * CM_S) == pytest.approx(0.9, rel=0, abs=0)
    assert law.eps(4.5 * CM_S) == pytest.approx(0.9 / math.e, rel=1e-14)
    v = np.geomspace(1e-3, 100, 50) * CM_S
    assert np.all(np.diff(law.eps(v)) < 0)


def test_constant_and_viscoelastic_formulas():
    c = L.Constant(0.83)
    np.testing.assert_array_equal(c.eps([0.0, 1.0, 10.0] * u.m / u.s), 0.83)
    a25 = 0.05
    vis = L.Viscoelastic(a25 * (u.s / u.m) ** 0.2)
    v = np.geomspace(1e-6, 10, 30)
    np.testing.assert_allclose(vis.eps(v * u.m / u.s), restitution.exact(a25 * v**0.2),
                               rtol=1e-12, atol=1e-13)
    x = np.linspace(0, 3, 31)
    np.testing.assert_array_equal(vis.restitution()(x), restitution.exact(x))


def test_viscoelastic_from_material_is_the_material_delta():
    from granular_dating.cloud.materials import get

    mat = get("water_ice")
    radius = 1.0 * u.cm
    vis = L.Viscoelastic.from_material(mat, radius)
    a25 = mat.A_alpha25(radius).value
    T0 = 2.5e-5 * u.m**2 / u.s**2
    assert vis.delta(T0) == a25 * (2.5e-5) ** 0.1
    # the one-scale mapping gives the same delta (to rounding)
    assert (math.sqrt(2.5e-5) / vis.scale.value) ** 0.2 == pytest.approx(vis.delta(T0),
                                                                         rel=1e-13)


def test_tabulated_reproduces_nodes_is_monotone_and_refuses_extrapolation():
    v = np.array([0.1, 0.5, 2.0, 5.0])
    e = np.array([0.95, 0.8, 0.6, 0.5])
    law = L.Tabulated(v * CM_S, e)
    np.testing.assert_allclose(law.eps(v * CM_S), e, rtol=1e-14)
    dense = law.eps(np.geomspace(0.1, 5.0, 2001) * CM_S)
    assert np.all(np.diff(dense) <= 0)
    assert dense.min() >= 0.5 - 1e-15 and dense.max() <= 0.95 + 1e-15
    with pytest.raises(InputError, match=r"^v: a tabulated law is known only"):
        law.eps(6.0 * CM_S)
    # the hot path holds the end values (documented extrapolation)
    z = np.array([1e-9, 1e-3, 5e-2, 1.0, 1e3])  # v / (1 m/s)
    np.testing.assert_allclose(law.shape(z), [0.95, 0.95, 0.5, 0.5, 0.5], rtol=1e-14)
    assert law.scale == 1.0 * u.m / u.s and not law.free_scale


@pytest.mark.parametrize("law", all_laws(), ids=lambda law: law.kind)
def test_restitution_callable_is_shape_of_x_to_the_fifth(law):
    x = np.linspace(0.0, 3.0, 61)
    np.testing.assert_allclose(law.restitution()(x), law.shape(x**5), rtol=1e-12, atol=1e-15)
    eps = law.restitution()(x)
    assert np.all((eps > 0) & (eps <= 1))


@pytest.mark.parametrize("law", all_laws(), ids=lambda law: law.kind)
def test_pickle_hash_record_round_trip(law):
    back = pickle.loads(pickle.dumps(law))
    assert back == law and hash(back) == hash(law)
    shape = law.restitution()
    assert pickle.loads(pickle.dumps(shape)) == shape and hash(shape) == hash(shape)
    import json

    rec = json.loads(json.dumps(law.record()))
    assert rec["kind"] == law.kind and rec["source"] == law.source
    rebuilt = L.law_from_record(rec)
    np.testing.assert_allclose(rebuilt.shape(np.geomspace(1e-3, 1e3, 20)),
                               law.shape(np.geomspace(1e-3, 1e3, 20)), rtol=1e-14)
    if law.scale is not None:
        assert rebuilt.scale.value == pytest.approx(law.scale.value, rel=1e-14)


def test_delta_theta0_mapping():
    law = L.PowerLaw(0.234, "0.0077 cm/s")
    T0 = (3.0 * u.mm / u.s) ** 2
    d = law.delta(T0)
    assert d == pytest.approx((3e-3 / 7.7e-5) ** 0.2, rel=1e-14)
    assert law.theta0(T0) == pytest.approx(math.sqrt(2) * d**5, rel=1e-13)
    # a velocity dispersion is a temperature too, and plain floats are m2/s2
    assert law.delta(3.0 * u.mm / u.s) == pytest.approx(d, rel=1e-14)
    assert law.delta(9e-6) == pytest.approx(d, rel=1e-14)
    faster = law.with_scale(2 * law.scale)
    assert faster.theta0(T0) == pytest.approx(law.theta0(T0) / 2, rel=1e-14)
    assert faster.exponent == law.exponent


# ----------------------------------------------------------------------------- refusals
@pytest.mark.parametrize(
    "make, name",
    [
        (lambda: L.PowerLaw(0.0, "1 cm/s"), "exponent"),
        (lambda: L.PowerLaw(-0.2, "1 cm/s"), "exponent"),
        (lambda: L.PowerLaw(0.2, 1e-4), "v_c"),
        (lambda: L.PowerLaw(0.2, "0 cm/s"), "v_c"),
        (lambda: L.PowerLaw(0.2, "-1 cm/s"), "v_c"),
        (lambda: L.PowerLaw(0.2, "1 kg"), "v_c"),
        (lambda: L.Exponential(1.2, "1 cm/s"), "eps0"),
        (lambda: L.Exponential(0.0, "1 cm/s"), "eps0"),
        (lambda: L.Constant(1.01), "eps"),
        (lambda: L.Constant(0.0), "eps"),
        (lambda: L.Tabulated([1, 2, 3] * CM_S, [0.9, 0.95, 0.8]), "eps"),
        (lambda: L.Tabulated([1, 2, 3] * CM_S, [0.9, 1.1, 1.2]), "eps"),
        (lambda: L.Tabulated([1, 2, 3], [0.9, 0.8, 0.7]), "v"),
        (lambda: L.Tabulated([1, 3, 2] * CM_S, [0.9, 0.8, 0.7]), "v"),
        (lambda: L.Viscoelastic(0.05), "A_alpha25"),
        (lambda: L.Constant(0.8).delta(1.0), "delta"),
        (lambda: L.bridges1984_frost().eps(1.0), "v"),
    ],
)
def test_bad_laws_are_refused_in_one_line_naming_the_parameter(make, name):
    with pytest.raises(InputError) as err:
        make()
    msg = str(err.value)
    assert "\n" not in msg and name in msg


# ----------------------------------------------------------------------------- scene tables
def test_law_from_table_power_with_and_without_scale():
    got = L.law_from_table({"kind": "power", "exponent": 0.234, "v_c": "0.0077 cm/s"})
    assert got.scale_given and got.law == L.PowerLaw(0.234, 7.7e-5 * u.m / u.s)
    free = L.law_from_table({"kind": "power", "exponent": 0.234})
    assert not free.scale_given
    assert free.law.scale.value == L.PLACEHOLDER_SCALE_M_S
    assert free.record()["v_c"] == "sampled"


@pytest.mark.parametrize(
    "table, pattern",
    [
        ({"kind": "powr"}, r"kind must be one of viscoelastic, constant, power"),
        ({"kind": "power", "exponent": 0.2, "vc": "1 cm/s"}, r"unknown key\(s\) vc .*known: "),
        ({"kind": "power"}, r"needs exponent"),
        ({"kind": "power", "exponent": "a"}, r"exponent must be a number"),
        ({"kind": "power", "exponent": 0.2, "v_c": 3.0}, r"v_c: must be an astropy Quantity"),
        ({"kind": "tabulated", "v": ["1 cm/s", "2 cm/s"], "eps": [0.9]}, r"equal length"),
        ("power", r"must be a table"),
    ],
)
def test_law_from_table_refusals(table, pattern):
    with pytest.raises(InputError, match=r"^\[material\] law: .*" + pattern):
        L.law_from_table(table)


def test_law_from_table_tabulated_and_constant():
    got = L.law_from_table({"kind": "tabulated", "v": ["1 cm/s", "2 cm/s", "4 cm/s"],
                            "eps": [0.9, 0.8, 0.5], "source": "lab"})
    np.testing.assert_allclose(got.law.eps([1, 2, 4] * CM_S), [0.9, 0.8, 0.5], rtol=1e-14)
    assert got.law.source == "lab"
    const = L.law_from_table({"kind": "constant", "eps": 0.83,
                              "speed_range": ["0.3 m/s", "1.5 m/s"]})
    assert const.law.speed_range[1] == 1.5 * u.m / u.s
