"""Property-based tests of the :class:`~granular_dating.cloud.scene.Cloud` conversions.

Over the whole declared domain (any preset material with a dissipative constant, grain
radius, number density and temperature giving a packing fraction below 0.49) the derived
parameters are finite and equal the hand formulas of docs/theory.md / [BP01] written out in
``tests/test_scene.py`` (``hand_formulas``), independently of the package; the inverse map
(delta, tau_c0, T0, n) -> (A alpha^(2/5), sigma) recovers the inputs; everything else raises
:class:`InputError` naming the parameter.

``scripts/fuzz.py`` multiplies ``max_examples`` by ``GD_FUZZ_SCALE``.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pytest
from astropy import units as u
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from granular_dating.base.validation import InputError
from granular_dating.cloud import materials as M
from granular_dating.cloud import scene as S

from .test_scene import hand_formulas

SCALE = int(os.environ.get("GD_FUZZ_SCALE", "1"))

WITH_A = [name for name in M.PRESETS if M.get(name).dissipative_constant is not None]

log_uniform = lambda lo, hi: st.floats(min_value=math.log10(lo), max_value=math.log10(hi)).map(  # noqa: E731
    lambda e: 10.0**e)

radii = log_uniform(1e-7, 1e2)  # m
temps = log_uniform(1e-12, 1e6)  # m2/s2
etas = log_uniform(1e-15, 0.489)  # packing fraction

pytestmark = pytest.mark.filterwarnings("ignore::granular_dating.cloud.scene.ValidityWarning")


@settings(max_examples=40 * SCALE, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(WITH_A), R=radii, eta=etas, T0=temps)
def test_cloud_matches_hand_formulas(name, R, eta, T0):
    n = 6 * eta / (math.pi * (2 * R) ** 3)
    assume(1e-300 < n < 1e300)
    mat = M.get(name)
    cloud = S.Cloud(name, R * u.m, n * u.m**-3, T0 * u.m**2 / u.s**2)
    h = hand_formulas(mat, R, n, T0)
    assert cloud.delta == pytest.approx(h["delta"], rel=1e-10)
    assert cloud.A_alpha25.to_value((u.s / u.m) ** 0.2) == pytest.approx(h["A25"],
                                                                           rel=1e-10)
    assert cloud.packing_fraction.value == pytest.approx(h["eta"], rel=1e-10)
    assert cloud.tau_c0.to_value(u.s) == pytest.approx(h["tau_c0"], rel=1e-10)
    for value in (cloud.delta, cloud.tau_c0.value, cloud.tau_0.value, cloud.g2,
                  cloud.mean_free_path.value):
        assert math.isfinite(value) and value > 0


@settings(max_examples=40 * SCALE, deadline=None)
@given(name=st.sampled_from(WITH_A), R=radii, eta=etas, T0=temps)
def test_inverse_map_recovers_the_cloud(name, R, eta, T0):
    n = 6 * eta / (math.pi * (2 * R) ** 3)
    assume(1e-300 < n < 1e300)
    h = hand_formulas(M.get(name), R, n, T0)
    a25, sigma = S.invert(h["delta"], h["tau_c0"] * u.s, T0 * u.m**2 / u.s**2, n * u.m**-3)
    assert float(a25.to_value((u.s / u.m) ** 0.2)) == pytest.approx(h["A25"], rel=1e-10)
    assert float(sigma.to_value(u.m)) == pytest.approx(h["sigma"], rel=1e-9)


@settings(max_examples=60 * SCALE, deadline=None)
@given(sigma=log_uniform(1e-9, 1e3), eta=etas, T0=temps)
def test_grain_diameter_round_trip_vectorised(sigma, eta, T0):
    n = 6 * eta / (math.pi * sigma**3)
    assume(1e-300 < n < 1e300)
    tau = S.tau_c0_from_grain(sigma, T0, n)
    assume(np.isfinite(tau) and tau > 0)
    got = S.grain_diameter_from_tau(np.array([tau, tau]), T0, n)
    np.testing.assert_allclose(got, sigma, rtol=1e-9)


@settings(max_examples=40 * SCALE, deadline=None)
@given(k_over=st.floats(min_value=1.0 + 1e-9, max_value=1e6), n=log_uniform(1e-20, 1e20),
       T0=temps)
def test_no_gas_solution_is_refused_or_nan(k_over, n, T0):
    # tau chosen so that k = (pi n/6)^(2/3)/(4 sqrt(pi) n sqrt(T0) tau) = k_over * K_MAX
    k = k_over * S.K_MAX
    tau = (math.pi * n / 6) ** (2 / 3) / (4 * math.sqrt(math.pi) * n * math.sqrt(T0) * k)
    assume(0 < tau < math.inf)
    with pytest.raises(InputError, match="packing fraction"):
        S.grain_diameter_from_tau(tau, T0, n)
    assert math.isnan(S.grain_diameter_from_tau(tau, T0, n, invalid="nan"))


@settings(max_examples=30 * SCALE, deadline=None)
@given(R=radii, eta=st.floats(min_value=S.ETA_MAX * (1 + 1e-9), max_value=0.7))
def test_dense_cloud_is_refused(R, eta):
    n = 6 * eta / (math.pi * (2 * R) ** 3)
    assume(1e-300 < n < 1e300)
    with pytest.raises(InputError, match="packing fraction"):
        S.Cloud("water_ice", R * u.m, n * u.m**-3, 1e-4 * u.m**2 / u.s**2)


scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-5, max_value=5),
    st.none(),
    st.text(max_size=6),
    st.sampled_from(["1 m", "-1 m", "nan m", "inf m", "1e400 m", "1 kg", "0 m", "3 m/s",
                     "1 m2 / s2", "1e-3 m-3", "", "m", "1 1 m"]),
)


def _maybe_unit(value, unit):
    if isinstance(value, float | int) and not isinstance(value, bool) and value is not None:
        return value * unit
    return value


@settings(max_examples=120 * SCALE, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(material=st.one_of(st.sampled_from(list(M.PRESETS)), st.text(max_size=5), st.none(),
                          st.integers()),
       R=scalars, n=scalars, T=scalars, with_units=st.booleans())
def test_any_cloud_input_gives_cloud_or_named_error(material, R, n, T, with_units):
    if with_units:
        R, n, T = _maybe_unit(R, u.m), _maybe_unit(n, u.m**-3), _maybe_unit(T, u.m**2 / u.s**2)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        warnings.simplefilter("ignore", S.ValidityWarning)
        try:
            cloud = S.Cloud(material, R, n, T)
        except InputError as err:
            msg = str(err)
            assert any(k in msg for k in ("material", "grain_radius", "number_density",
                                          "initial_temperature", "packing fraction",
                                          "dissipative constant")), msg
            return
    for value in (cloud.delta, cloud.tau_c0.value, cloud.g2):
        assert math.isfinite(value) and value > 0
