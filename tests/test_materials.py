"""Tests of granular_dating.cloud.materials: sources, calibrations of A, thresholds, units."""

from __future__ import annotations

import math

import numpy as np
import pytest
from astropy import units as u

from granular_dating.base.validation import InputError
from granular_dating.cloud import materials as M
from granular_dating.physics import restitution as r


def test_every_preset_value_has_a_source():
    for name in M.PRESETS:
        m = M.get(name)
        assert m.name == name
        for field in ("young_modulus", "poisson_ratio", "density", "dissipative_constant"):
            assert m.sources.get(field), (name, field)
        for field in ("yield_speed", "surface_energy"):
            if getattr(m, field) is not None:
                assert m.sources.get(field), (name, field)


def test_preset_values_hand_checked():
    ice = M.get("water_ice")
    assert ice.young_modulus.to_value(u.GPa) == pytest.approx(9.33)  # Gammon et al. 1983
    assert ice.density.to_value(u.g / u.cm**3) == pytest.approx(0.917)
    fo = M.get("forsterite")  # Isaak et al. 1989: K = 128.6, G = 81.6 GPa
    K, G = 128.6, 81.6
    assert fo.young_modulus.to_value(u.GPa) == pytest.approx(9 * K * G / (3 * K + G), rel=1e-12)
    assert fo.poisson_ratio == pytest.approx((3 * K - 2 * G) / (2 * (3 * K + G)), rel=1e-12)
    ba = M.get("basalt")  # Benz & Asphaug 1999: K = 26.7, G = 22.7 GPa
    assert ba.young_modulus.to_value(u.GPa) == pytest.approx(53.0624, rel=1e-5)
    assert M.get("fused_quartz").dissipative_constant is None


@pytest.mark.parametrize("name", sorted(M.CALIBRATIONS))
def test_stored_A_reproduced_by_its_calibration(name):
    law, speeds, radius, radius2, _ = M.CALIBRATIONS[name]
    m = M.get(name)
    a_fit, rms = M.calibrate_dissipative_constant(
        law,
        np.array(speeds) * u.m / u.s,
        m.young_modulus,
        m.poisson_ratio,
        m.density,
        radius * u.m,
        None if radius2 is None else radius2 * u.m,
    )
    assert a_fit.to_value(u.s) == pytest.approx(m.dissipative_constant.to_value(u.s), rel=1e-6)
    # the calibrated exact law reproduces the measured values at the calibration speeds
    # (to its stated rms: 0.05 for the frosty-ice power law, 0.02 basalt, 0.005 glass)
    assert rms < {"water_ice": 0.06, "basalt": 0.02, "glass": 0.005}[name]


def test_bridges_law_values():
    # Bridges et al. 1984: eps = (v/vc)^-0.234, vc = 0.0077 cm/s; eps(1 cm/s) = 0.32
    assert M.bridges1984_ice(0.01) == pytest.approx(0.32, abs=0.002)
    assert M.bridges1984_ice(0.0077e-2) == pytest.approx(1.0)
    assert M.bridges1984_ice(1e-6) == 1.0


def test_calibration_recovers_injected_A():
    a_true = 3.0e-6
    Y, nu, rho, R = 50 * u.GPa, 0.25, 3000 * u.kg / u.m**3, 2 * u.mm
    mat = M.Material("x", Y, nu, rho)
    a25 = mat.alpha(R).to_value(u.m**-0.5 / u.s**2) ** 0.4

    def law(v):
        return r.exact(a_true * a25 * np.asarray(v) ** 0.2)

    a_fit, rms = M.calibrate_dissipative_constant(law, [0.1, 1.0, 5.0] * u.m / u.s, Y, nu, rho, R)
    assert a_fit.to_value(u.s) == pytest.approx(a_true, rel=1e-7)
    assert rms < 1e-9


def test_alpha_and_A_alpha25_by_hand():
    ice = M.get("water_ice")
    R = 0.5
    m = 4 / 3 * math.pi * R**3 * 917.0
    alpha = 1.5**1.5 * 9.33e9 * math.sqrt(R / 2) / (m / 2 * (1 - 0.325**2))
    assert ice.alpha(R * u.m).to_value(u.m**-0.5 / u.s**2) == pytest.approx(alpha, rel=1e-12)
    a25 = ice.dissipative_constant.to_value(u.s) * alpha**0.4
    assert ice.A_alpha25(50 * u.cm).to_value((u.s / u.m) ** 0.2) == pytest.approx(a25, rel=1e-12)
    # a massive flat target: R_eff = R, m_eff = m
    flat = 1.5**1.5 * 9.33e9 * math.sqrt(R) / (m * (1 - 0.325**2))
    got = ice.alpha(R * u.m, np.inf * u.m).to_value(u.m**-0.5 / u.s**2)
    assert got == pytest.approx(flat, rel=1e-12)


def test_sticking_speed_by_hand():
    # Chokshi et al. 1993: v = 3.86 gamma^(5/6) / (E*^(1/3) R^(5/6) rho^(1/2)), R reduced
    ice = M.get("water_ice")
    e_star = 9.33e9 / (2 * (1 - 0.325**2))
    v = 3.86 * 0.37 ** (5 / 6) / (e_star ** (1 / 3) * (1e-6 / 2) ** (5 / 6) * 917**0.5)
    assert ice.sticking_speed(1 * u.um).to_value(u.m / u.s) == pytest.approx(v, rel=1e-12)


def test_bad_input():
    with pytest.raises(InputError, match="water_ice"):
        M.get("ice")
    with pytest.raises(InputError, match="young_modulus.*Pa"):
        M.Material("x", 9 * u.m, 0.3, 900 * u.kg / u.m**3)
    with pytest.raises(InputError, match="density.*kg / m3"):
        M.Material("x", 9 * u.GPa, 0.3, 900 * u.kg)
    with pytest.raises(InputError, match="poisson_ratio"):
        M.Material("x", 9 * u.GPa, 0.7, 900 * u.kg / u.m**3)
    with pytest.raises(InputError, match="young_modulus"):
        M.Material("x", 9.0, 0.3, 900 * u.kg / u.m**3)
    with pytest.raises(InputError, match="dissipative constant"):
        M.get("forsterite").A_alpha25(1 * u.mm)
    # strings with units are accepted
    m = M.Material("x", "9 GPa", 0.3, "0.9 g / cm3", "1e-4 s")
    assert m.density.to_value(u.kg / u.m**3) == pytest.approx(900)


@pytest.mark.parametrize("name", sorted(M.CALIBRATIONS))
def test_a_err_is_rederived_from_the_calibration(name):
    """Each calibrated preset's A_err is A times the rerun error of its calibration (the
    stated measurement error propagated, in quadrature with the pointwise scatter)."""
    total, measured, scatter = M.dissipative_constant_error(name)
    m = M.get(name)
    a = m.dissipative_constant.to_value(u.s)
    assert m.A_err.to_value(u.s) == pytest.approx(a * total, rel=1e-5)
    assert total == pytest.approx(np.hypot(measured, scatter))
    assert (measured > 0) == (M.CALIBRATION_ERRORS[name][0] > 0)
    assert f"{total:.3g}" in m.sources["dissipative_constant_err"]


def test_a_err_of_basalt_propagates_durda_error():
    """eps = 0.83 +- 0.06 propagated by hand: A from the inverted exact eps at 0.77 and 0.89."""
    from granular_dating.physics.restitution import invert_exact

    _, measured, _ = M.dissipative_constant_error("basalt")
    x_hi, x_lo = invert_exact(np.array([0.77, 0.89]))  # A is proportional to x at each speed
    assert measured == pytest.approx(0.5 * np.log(x_hi / x_lo), rel=0.05)


def test_materials_without_a_have_no_a_err():
    assert M.get("forsterite").A_err is None
    with pytest.raises(InputError, match="dissipative_constant_err"):
        M.Material("x", 1 * u.GPa, 0.3, 1000 * u.kg / u.m**3, 1e-4 * u.s,
                   dissipative_constant_err=-1e-5 * u.s)
