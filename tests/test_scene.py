"""Tests of granular_dating.cloud.scene: hand calculations, round trips, validity rules, units."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from astropy import units as u

from granular_dating.base.validation import InputError
from granular_dating.cloud import materials as M
from granular_dating.cloud import scene as S
from granular_dating.physics.constants import q0

SCENES = {  # name: (material, R [m], n [m^-3], sigma_1D [m/s]) as in the TOML files
    "icy_impact": ("water_ice", 0.5, 1e-4, 5e-3),
    "asteroid_collision": ("basalt", 1.0, 1e-6, 0.3),
    "debris_disk": ("glass", 0.5e-3, 1.0, 0.3),
}


def hand_formulas(mat: M.Material, R: float, n: float, T0: float) -> dict[str, float]:
    """docs/theory.md / [BP01] written out in SI floats (identical grains of radius R, number
    density n, temperature T0 in m2/s2); also used by tests/test_properties_scene.py."""
    Y = mat.young_modulus.to_value(u.Pa)
    nu = mat.poisson_ratio
    rho = mat.density.to_value(u.kg / u.m**3)
    A = mat.dissipative_constant.to_value(u.s)
    m = 4 / 3 * math.pi * R**3 * rho
    alpha = 1.5**1.5 * Y * math.sqrt(R / 2) / (m / 2 * (1 - nu**2))
    delta = A * alpha**0.4 * T0**0.1
    sigma = 2 * R
    eta = math.pi * n * sigma**3 / 6
    g2 = (2 - eta) / (2 * (1 - eta) ** 3)
    tau_c = 1 / (4 * math.sqrt(math.pi) * g2 * sigma**2 * n * math.sqrt(T0))
    return dict(
        delta=delta,
        tau_c0=tau_c,
        tau_0=5 * tau_c / (16 * q0 * delta),
        eta=eta,
        g2=g2,
        mfp=1 / (math.sqrt(2) * math.pi * sigma**2 * n * g2),
        A25=A * alpha**0.4,
        alpha=alpha,
        sigma=sigma,
    )


def hand(material, R, n, s1d):
    """:func:`hand_formulas` of a preset material at the 1-D velocity dispersion ``s1d``."""
    return hand_formulas(M.get(material), R, n, s1d**2)


@pytest.mark.parametrize("name", S.PRESET_CLOUDS)
def test_preset_scene_hand_calculation(name):
    with warnings.catch_warnings():
        warnings.simplefilter("error", S.ValidityWarning)  # presets are inside validity
        c = S.preset_cloud(name)
    h = hand(*SCENES[name])
    assert c.delta == pytest.approx(h["delta"], rel=1e-12)
    assert c.tau_c0.to_value(u.s) == pytest.approx(h["tau_c0"], rel=1e-12)
    assert c.tau_0.to_value(u.s) == pytest.approx(h["tau_0"], rel=1e-12)
    assert c.packing_fraction.value == pytest.approx(h["eta"], rel=1e-12)
    assert c.g2 == pytest.approx(h["g2"], rel=1e-12)
    assert c.mean_free_path.to_value(u.m) == pytest.approx(h["mfp"], rel=1e-12)
    assert c.A_alpha25.to_value((u.s / u.m) ** 0.2) == pytest.approx(h["A25"], rel=1e-12)
    assert c.alpha.to_value(u.m**-0.5 / u.s**2) == pytest.approx(h["alpha"], rel=1e-12)
    # physically meaningful scenes: delta ~ 0.01-0.2, tau_c0 of days to years
    assert 0.01 < c.delta < 0.2
    assert 1 * u.d < c.tau_c0 < 3 * u.yr


def test_mean_free_path_is_mean_speed_times_tau():
    c = S.preset_cloud("icy_impact")
    mean_speed = np.sqrt(8 * c.initial_temperature / math.pi)
    assert (mean_speed * c.tau_c0).to_value(u.m) == pytest.approx(
        c.mean_free_path.to_value(u.m), rel=1e-12
    )


@pytest.mark.parametrize("eta", [1e-9, 1e-3, 0.2, 0.45])
def test_round_trip_physical_dimensionless_physical(eta):
    R = 2e-3
    n = eta * 6 / (math.pi * (2 * R) ** 3)
    c = S.Cloud("glass", R * u.m, n / u.m**3, 0.04 * u.m**2 / u.s**2)
    a25, sigma = S.invert(c.delta, c.tau_c0, c.initial_temperature, c.number_density)
    assert a25.to_value((u.s / u.m) ** 0.2) == pytest.approx(
        c.A_alpha25.to_value((u.s / u.m) ** 0.2), rel=1e-12
    )
    assert sigma.to_value(u.m) == pytest.approx(2 * R, rel=1e-12)


def test_grain_diameter_vectorised_and_unique_root():
    rng = np.random.default_rng(3)
    sigma = 10 ** rng.uniform(-4, 0, 1000)
    n = 10 ** rng.uniform(-3, 6, 1000)
    eta = np.pi * n * sigma**3 / 6
    keep = eta < 0.49
    sigma, n = sigma[keep], n[keep]
    T0 = 10 ** rng.uniform(-6, 2, sigma.size)
    tau = S.tau_c0_from_grain(sigma, T0, n)
    back = S.grain_diameter_from_tau(tau, T0, n)
    np.testing.assert_allclose(back, sigma, rtol=1e-12)
    # F(eta) = eta^(2/3) g2 is strictly increasing (uniqueness of the root)
    e = np.linspace(1e-9, 0.999, 100001)
    assert np.all(np.diff(e ** (2 / 3) * S.g2_carnahan_starling(e)) > 0)


def test_grain_diameter_no_gas_solution():
    # tau_c0 so short that the gas would need eta >= 0.49
    sigma, n, T0 = 1e-3, 0.49 * 6 / (math.pi * 1e-9), 1.0
    tau_lim = S.tau_c0_from_grain(sigma, T0, n)
    with pytest.raises(InputError, match="packing fraction"):
        S.grain_diameter_from_tau(0.9 * tau_lim, T0, n)
    out = S.grain_diameter_from_tau([0.9 * tau_lim, 2 * tau_lim], T0, n, invalid="nan")
    assert np.isnan(out[0]) and np.isfinite(out[1])
    with pytest.raises(InputError, match="tau_c0"):
        S.grain_diameter_from_tau(-1.0, T0, n)


def test_A_alpha25_from_delta():
    assert S.A_alpha25_from_delta(0.1, 1e-4) == pytest.approx(0.1 / 1e-4**0.1)


# ------------------------------------------------------------------ validity rules
def test_packing_fraction_rule():
    R = 1e-3
    n49 = 0.49 * 6 / (math.pi * (2 * R) ** 3)
    with pytest.raises(InputError, match="not a gas"):
        S.Cloud("glass", R * u.m, n49 / u.m**3, 0.09 * u.m**2 / u.s**2)
    c = S.Cloud("glass", R * u.m, 0.98 * n49 / u.m**3, 0.09 * u.m**2 / u.s**2)
    assert c.packing_fraction.value == pytest.approx(0.4802)
    assert c.g2 > 4


def _record(func, *args, **kw):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        out = func(*args, **kw)
    return out, [str(x.message) for x in w if issubclass(x.category, S.ValidityWarning)]


def test_delta_outside_model_range_warns():
    # 80-micron glass grains: delta = 0.38, outside the range where 'linear' was measured to
    # be within the direct simulation's error (delta <= 0.01, kinetics/validity)
    c, _ = _record(S.Cloud, "glass", 80 * u.um, 1e6 / u.m**3, 0.09 * u.m**2 / u.s**2)
    assert 0.3 < c.delta < 0.5
    _, msgs = _record(c.predict, [0.0, 1.0] * u.s, model="linear")
    assert any("'linear'" in m and "validated" in m for m in msgs)
    ok = S.preset_cloud("debris_disk")  # delta = 0.061: within the measured range of boltzmann
    _, msgs = _record(ok.predict, [0.0, 1.0] * u.d, model="boltzmann")
    assert not msgs
    _, msgs = _record(ok.predict, [0.0, 1.0] * u.d, model="linear")
    assert any("'linear'" in m and "within error up to delta = 0.01" in m for m in msgs)


def test_yield_speed_rule():
    # basalt threshold 1.5 m/s (Durda et al. 2011 range): sigma_1D = 1 m/s -> 99 % at 4.3 m/s
    _, msgs = _record(S.Cloud, "basalt", 1 * u.m, 1e-6 / u.m**3, 1 * u.m / u.s)
    assert any("1.5 m / s" in m and "Durda" in m for m in msgs)
    _, msgs = _record(S.Cloud, "basalt", 1 * u.m, 1e-6 / u.m**3, 0.3 * u.m / u.s)
    assert not msgs


def test_sticking_rule():
    # 1-micron ice grains stick below ~0.4 m/s (Chokshi et al. 1993)
    _, msgs = _record(S.Cloud, "water_ice", 1 * u.um, 1e9 / u.m**3, 1 * u.mm / u.s)
    assert any("sticking" in m and "Chokshi" in m for m in msgs)
    _, msgs = _record(S.Cloud, "water_ice", 0.5 * u.m, 1e-4 / u.m**3, 5 * u.mm / u.s)
    assert not msgs


def test_sticking_rule_at_late_times_in_predict():
    # the gas cools; once the median impact speed drops below the sticking speed, warn
    c, msgs = _record(S.Cloud, "glass", 1 * u.mm, 1.0 / u.m**3, 0.01 * u.m / u.s)
    assert not msgs
    _, msgs = _record(c.predict, [0.0, 1e2] * c.tau_c0, model="boltzmann")
    assert not msgs
    _, msgs = _record(c.predict, [0.0, 1e6] * c.tau_c0, model="boltzmann")
    assert any("sticking" in m for m in msgs)


def test_wrong_units_name_parameter_and_unit():
    with pytest.raises(InputError, match="grain_radius.*m"):
        S.Cloud("glass", 1 * u.s, 1 / u.m**3, 1 * u.m / u.s)
    with pytest.raises(InputError, match="number_density.*m-3|number_density.*1 / m3"):
        S.Cloud("glass", 1 * u.mm, 1 / u.m**2, 1 * u.m / u.s)
    with pytest.raises(InputError, match="initial_temperature.*m2 / s2"):
        S.Cloud("glass", 1 * u.mm, 1 / u.m**3, 1 * u.K)
    with pytest.raises(InputError, match="grain_radius.*Quantity"):
        S.Cloud("glass", 1e-3, 1 / u.m**3, 1 * u.m / u.s)
    c = S.preset_cloud("debris_disk")
    with pytest.raises(InputError, match="times_since_impact.*s"):
        c.predict([1.0, 2.0] * u.m)
    with pytest.raises(InputError, match="dissipative constant"):
        S.Cloud("forsterite", 1 * u.mm, 1 / u.m**3, 1 * u.m / u.s)


# ------------------------------------------------------------------ units and predict
def test_compatible_units_give_same_result():
    a = S.Cloud("water_ice", 0.5 * u.m, 1e-4 / u.m**3, 5e-3 * u.m / u.s)
    b = S.Cloud("water_ice", 500 * u.mm, 1e5 / u.km**3, 5e-6 * u.km / u.s)
    c = S.Cloud(M.get("water_ice"), 50 * u.cm, 1e-10 / u.cm**3, 2.5e-5 * u.m**2 / u.s**2)
    for other in (b, c):
        assert other.delta == pytest.approx(a.delta, rel=1e-12)
        assert other.tau_c0.to_value(u.s) == pytest.approx(a.tau_c0.to_value(u.s), rel=1e-12)
    t = np.array([0.0, 1e-6, 3e-6])
    a2_s, T_s = a.predict(t * 3.15576e13 * u.s, model="linear")
    a2_m, T_m = b.predict(t * u.Myr, model="linear")
    np.testing.assert_allclose(a2_m.value, a2_s.value, rtol=1e-12)
    np.testing.assert_allclose(
        T_m.to_value(u.m**2 / u.s**2), T_s.to_value(u.m**2 / u.s**2), rtol=1e-12
    )


def test_predict_matches_evolve_and_initial_state():
    from granular_dating.kinetics import evolve

    c = S.preset_cloud("asteroid_collision")
    t = [0.0, 1.0, 10.0, 100.0] * u.d
    a2, T = c.predict(t, model="sonine2")
    ev = evolve((t / c.tau_c0).decompose().value, c.delta, model="sonine2")
    np.testing.assert_allclose(a2.value, ev.a2, rtol=1e-12)
    np.testing.assert_allclose(T.to_value(u.m**2 / u.s**2), 0.09 * ev.u, rtol=1e-12)
    assert a2[0] == 0 and T[0].to_value(u.m**2 / u.s**2) == pytest.approx(0.09)
    assert T.unit.is_equivalent(u.m**2 / u.s**2) and a2.unit == u.one


def test_scene_table_overrides_and_errors():
    mat = S.material_from_table({"preset": "water_ice", "dissipative_constant": "2e-4 s"})
    assert mat.dissipative_constant.to_value(u.s) == 2e-4
    assert mat.sources["dissipative_constant"] == "given in the scene file"
    custom = S.material_from_table(
        {
            "young_modulus": "9 GPa",
            "poisson_ratio": 0.3,
            "density": "900 kg / m3",
            "dissipative_constant": "1e-4 s",
        }
    )
    assert custom.young_modulus.to_value(u.Pa) == 9e9
    with pytest.raises(InputError, match="unknown key"):
        S.material_from_table({"preset": "water_ice", "colour": "blue"})
    with pytest.raises(InputError, match="exactly one"):
        S.cloud_from_table(
            {
                "material": {"preset": "glass"},
                "cloud": {"grain_radius": "1 mm", "number_density": "1 m-3"},
            }
        )
    with pytest.raises(InputError, match="scene"):
        S.preset_cloud("moon")


@pytest.mark.parametrize("R, n, T, name", [
    (2.2e-311, 1.0, 1.0, "grain_radius"),      # mass underflows to 0 kg
    (9e307, 1.0, 1.0, "grain_radius"),         # 2R overflows
    (1.0, 2.2e-311, 1.0, "number_density"),    # tau_c(0) = inf
    (1.0, 0.0625, 9e307, "initial_temperature"),  # 2 T0 overflows
])
def test_inputs_beyond_the_float_range_are_refused_naming_them(R, n, T, name):
    with pytest.raises(InputError, match=name):
        S.Cloud("water_ice", R * u.m, n / u.m**3, T * u.m**2 / u.s**2)
