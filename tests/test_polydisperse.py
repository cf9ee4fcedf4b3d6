"""Polydisperse clouds: size classes, the binning rule, the mixture's time scales, predict.

Truths: quadrature of the power law over each bin, the hand-written pair sum of
``tau_c(0)``, the monodisperse Cloud for one class, and the mixture DSMC's temperature ratios
quoted in docs/mixtures.md (R = 1, 2, equal numbers, delta_00 = 0.1).
"""

from __future__ import annotations

import math
import warnings

import astropy.units as u
import numpy as np
import pytest
from scipy.integrate import quad

from granular_dating.base.validation import InputError
from granular_dating.cloud.materials import get as get_material
from granular_dating.cloud.scene import (
    Cloud,
    mixture_tau_c0,
    number_density_from_tau,
    tau_c0_from_grain,
)
from granular_dating.cloud.sizes import power_law_classes, power_law_fractions

ICE = get_material("water_ice")


def _bins_by_quadrature(edges, q):
    w = np.array([quad(lambda r: r**-q, a, b, epsabs=0, epsrel=1e-12)[0]
                  for a, b in zip(edges[:-1], edges[1:], strict=True)])
    return w / w.sum()


@pytest.mark.parametrize("q", [1.0, 2.5, 3.5, 4.5, 0.0])
def test_power_law_classes_are_the_integrals_over_log_bins(q):
    sc = power_law_classes(q, "1 cm", "20 cm", 5)
    edges = np.geomspace(0.01, 0.2, 6)
    np.testing.assert_allclose(sc.fraction, _bins_by_quadrature(edges, q), rtol=1e-9)
    np.testing.assert_allclose(sc.radius_m, np.sqrt(edges[:-1] * edges[1:]), rtol=1e-12)
    # log-spaced classes: x_k ~ R_k^(1 - q), and the rule for given radii agrees
    x = sc.radius_m ** (1 - q)
    np.testing.assert_allclose(sc.fraction, x / x.sum(), rtol=1e-9)
    np.testing.assert_allclose(power_law_fractions(sc.radius_m, q), sc.fraction, rtol=1e-9)


def test_power_law_fractions_of_uneven_radii_use_geometric_midpoints():
    r = np.array([1.0, 1.5, 4.0, 5.0])
    q = 3.0
    mid = np.sqrt(r[1:] * r[:-1])
    edges = np.concatenate([[r[0] ** 2 / mid[0]], mid, [r[-1] ** 2 / mid[-1]]])
    np.testing.assert_allclose(power_law_fractions(r, q), _bins_by_quadrature(edges, q),
                               rtol=1e-9)


def test_bad_size_input_is_one_line():
    for kwargs, text in [
        ({"size_classes": {"grain_radius": ["1 m", "2 m"], "number_fraction": [0.5]}},
         "same length"),
        ({"size_classes": {"grain_radius": ["1 m", "2 m"], "number_fraction": [0.5, 0.6]}},
         "sum to 1"),
        ({"size_classes": {"grain_radius": ["1 m", "1 m"], "number_fraction": [0.5, 0.5]}},
         "same radius"),
        ({"size_distribution": {"kind": "power", "q": 3.5, "r_min": "2 m", "r_max": "1 m",
                                "classes": 3}}, "r_min < r_max"),
        ({"size_distribution": {"kind": "lognormal", "q": 3.5, "r_min": "1 m",
                                "r_max": "2 m", "classes": 3}}, "kind"),
        ({"size_distribution": {"kind": "power", "q": 3.5, "r_min": "1 m", "r_max": "2 m",
                                "classes": 30}}, "classes"),
        ({"size_classes": {"grain_radius": ["1 m"], "number_fraction": [1.0]},
          "grain_radius": "1 m"}, "not both"),
    ]:
        with pytest.raises(InputError, match=text) as err:
            Cloud(ICE, number_density="1e-3 m-3", initial_temperature="1e-4 m2/s2", **kwargs)
        assert "\n" not in str(err.value)


def test_mixture_tau_c0_is_the_pair_sum_and_its_inverse():
    r = np.array([0.5, 1.0, 3.0])
    x = np.array([0.7, 0.2, 0.1])
    n, t0 = 1e-3, 2e-4
    s = t0 * (r[0] / r) ** 3
    rate = sum(x[i] * x[j] * n * math.pi * (r[i] + r[j]) ** 2
               * math.sqrt(8 * (s[i] + s[j]) / math.pi) for i in range(3) for j in range(3))
    eta = n * sum(x * 4 / 3 * math.pi * r**3)
    g2 = (2 - eta) / (2 * (1 - eta) ** 3)
    assert mixture_tau_c0(r, x, n, t0) == pytest.approx(1 / (g2 * rate), rel=1e-13)
    # one class: the monodisperse tau_c(0), dense too (g2 of the packing fraction)
    for n1 in (1e-3, 0.05):
        assert mixture_tau_c0(np.array([0.5]), np.ones(1), n1, t0) == pytest.approx(
            tau_c0_from_grain(1.0, t0, n1), rel=1e-13)
    # the inverse, dilute and dense; NaN where no gas fits
    for n1 in (1e-6, 1e-3, 0.02):  # eta up to 0.25
        tau = mixture_tau_c0(r, x, n1, t0)
        assert number_density_from_tau(r, x, tau, t0) == pytest.approx(n1, rel=1e-10)
    assert math.isnan(number_density_from_tau(r, x, 1e-9 * tau, t0))


def test_one_class_is_the_monodisperse_cloud():
    mono = Cloud(ICE, "1 m", "1e-3 m-3", "1e-4 m2/s2")
    poly = Cloud(ICE, number_density="1e-3 m-3", initial_temperature="1e-4 m2/s2",
                 size_classes={"grain_radius": ["100 cm"], "number_fraction": [1.0]})
    assert poly.polydisperse and not mono.polydisperse
    assert poly.tau_c0.to_value("s") == pytest.approx(mono.tau_c0.to_value("s"), rel=1e-13)
    assert poly.delta == pytest.approx(mono.delta, rel=1e-13)
    t = np.array([0.0, 3.0, 30.0, 300.0]) * mono.tau_c0
    a2m, tm = mono.predict(t, model="closure3")
    a2p, tp = poly.predict(t)
    assert tp.shape == (1, 4) and a2p.shape == (1, 4)
    np.testing.assert_allclose(tp[0].to_value("m2/s2"), tm.to_value("m2/s2"), rtol=2e-6)
    np.testing.assert_allclose(a2p[0].value, a2m.value, atol=1e-7)


def _ice_with_delta(delta, radius, t0):
    """Water ice with the A that gives class 0 of this radius ``delta`` at ``t0``."""
    a25 = ICE.A_alpha25(radius)
    target = delta / (t0 * u.m**2 / u.s**2) ** 0.1
    factor = float((target / a25).decompose().value) ** 1.0
    return ICE.with_values(dissipative_constant=ICE.dissipative_constant * factor)


def test_predict_gives_the_direct_simulation_temperature_ratios():
    """R = 1, 2, equal numbers, delta_00 = 0.1: T_2/T_1 of the mixture DSMC (docs/mixtures.md)
    at t = 1, 5, 16, 45 tau_c(0), within the stated 0.3 % + noise (0.5 % here)."""
    t0 = 1e-4
    mat = _ice_with_delta(0.1, 1 * u.m, t0)
    cloud = Cloud(mat, number_density="1e-3 m-3", initial_temperature=f"{t0} m2/s2",
                  size_classes={"grain_radius": ["2 m", "1 m"], "number_fraction": [0.5, 0.5]})
    assert cloud.delta == pytest.approx(0.1, rel=1e-12)
    assert cloud.sizes.radius_m.tolist() == [1.0, 2.0]  # sorted: class 0 the smallest
    times = np.array([0.0, 1.0, 5.0, 16.0, 45.0])
    a2, temp = cloud.predict(times * cloud.tau_c0)
    per_mass = temp.to_value("m2/s2")
    # at the impact: one T_k, so T_k/m_k = T0 (R_0/R_k)^3
    np.testing.assert_allclose(per_mass[:, 0], [t0, t0 / 8], rtol=1e-12)
    ratio = per_mass[1] * 8 / per_mass[0]
    np.testing.assert_allclose(ratio[1:], [1.058, 1.173, 1.223, 1.212], rtol=5e-3)
    np.testing.assert_allclose(a2[0, 1:].value, [-0.017, -0.037, -0.032, -0.031], atol=3e-3)


def test_polydisperse_cloud_refuses_what_it_cannot_model():
    sizes = {"grain_radius": ["1 m", "2 m"], "number_fraction": [0.5, 0.5]}
    with pytest.raises(InputError, match="fixed"):
        Cloud(ICE, number_density="1e-3 m-3", initial_temperature="1e-4 m2/s2",
              expansion_time="1 day", size_classes=sizes)
    with pytest.raises(InputError, match="not a gas"):
        Cloud(ICE, number_density="1 m-3", initial_temperature="1e-4 m2/s2",
              size_classes=sizes)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cloud = Cloud(ICE, number_density="1e-3 m-3", initial_temperature="1e-4 m2/s2",
                      size_classes=sizes)
    with pytest.raises(InputError, match="identical grains"):
        cloud.mean_free_path  # noqa: B018


def test_vectorised_fractions_and_number_density_are_the_scalar_ones():
    from granular_dating.cloud.sizes import power_law_fractions_many

    r = np.array([1.0, 2.0, 5.0])
    q = np.array([0.0, 1.0, 2.5, 3.5, 4.5, np.nan])
    many = power_law_fractions_many(r, q)
    for qi, row in zip(q[:-1], many[:-1], strict=True):
        np.testing.assert_allclose(row, power_law_fractions(r, qi), rtol=1e-13)
    assert np.all(np.isnan(many[-1]))
    tau = np.array([3e4, 1e5, 2e6, 5e6, 1e7])
    t0 = np.array([1e-4, 2e-4, 3e-4, 4e-4, 5e-4])
    rm = 0.01 * r
    n = number_density_from_tau(rm, many[:-1], tau, t0)
    for i in range(5):
        assert n[i] == pytest.approx(number_density_from_tau(rm, many[i], tau[i], t0[i]),
                                     rel=1e-12)
        assert mixture_tau_c0(rm, many[i], n[i], t0[i]) == pytest.approx(tau[i], rel=1e-10)
