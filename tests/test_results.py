"""The Result: DataTree groups and units, summary.json, save/load
(granular_dating.outputs.results)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from granular_dating.base.validation import InputError
from granular_dating.cloud.scene import grain_diameter_from_tau
from granular_dating.fitting import fit
from granular_dating.outputs.results import Result

from ._dating_cases import FAST, small_delta_case


@pytest.fixture(scope="module")
def result():
    import astropy.units as u

    obs, priors, _ = small_delta_case()
    st = dict(FAST, max_steps=200, check_every=100, n_prior_draws=100, n_starts=3)
    return fit(obs, priors, model="linear", seed=1, sampler=st,
               number_density=100 * u.m**-3, number_density_err=10 * u.m**-3, scene="t")


def test_summary_has_design_fields_and_units(result):
    s = result.summary()
    assert s["scene"] == "t" and s["model_info"]["model"] == "linear"
    for name in ("impact_time", "delta", "tau_c0", "initial_temperature", "A_alpha25",
                 "grain_diameter", "age"):
        p = s["parameters"][name]
        assert {"unit", "median", "q05", "q95", "r_hat", "ess_bulk", "prior_dominated"} <= set(p)
        assert p["q05"] <= p["median"] <= p["q95"]
    assert s["parameters"]["impact_time"]["unit"] == "d"
    assert s["parameters"]["A_alpha25"]["unit"] == "s(1/5) / m(1/5)"
    # the number density is not constrained by the data: its posterior is its prior
    assert s["parameters"]["number_density"]["prior_dominated"] is True
    assert s["parameters"]["impact_time"]["prior_dominated"] is False
    assert s["modes"][0]["probability"] == 1.0
    json.dumps(s)  # serialisable


def test_posterior_groups_units_and_derived_quantities(result):
    dt = result.data
    for g in ("posterior", "sample_stats", "observed_data", "posterior_predictive"):
        assert g in dt.children, g
    post = dt["posterior"]
    for v in post.data_vars:
        assert "unit" in post[v].attrs, v
    # derived quantities recomputed independently from the sampled ones
    d, t0 = post["delta"].values, post["initial_temperature"].values
    np.testing.assert_allclose(post["A_alpha25"].values, d / t0**0.1, rtol=1e-12)
    np.testing.assert_allclose(post["age"].values, 3.0 - post["impact_time"].values, rtol=1e-12)
    tau_s = post["tau_c0"].values * 86400.0
    sig = post["grain_diameter"].values
    n = post["number_density"].values
    # dilute limit: tau_c0 = 1 / (4 sqrt(pi) g2 sigma^2 n sqrt(T0)) with g2 -> 1
    np.testing.assert_allclose(sig, 1 / np.sqrt(4 * np.sqrt(np.pi) * n * np.sqrt(t0) * tau_s),
                               rtol=1e-6)


def test_grain_diameter_inverts_the_collision_time_with_carnahan_starling():
    sigma, n, t0 = 0.01, 1e5, 2.0
    eta = np.pi * n * sigma**3 / 6
    g2 = (2 - eta) / (2 * (1 - eta) ** 3)
    tau = 1 / (4 * np.sqrt(np.pi) * g2 * sigma**2 * n * np.sqrt(t0))
    assert grain_diameter_from_tau(tau, t0, n) == pytest.approx(sigma, rel=1e-10)
    # a denser cloud than a gas allows: NaN on request (prior draws), else a named error
    assert np.isnan(grain_diameter_from_tau(np.array([1e-12]), t0, n, invalid="nan"))[0]
    with pytest.raises(InputError, match="tau_c0"):
        grain_diameter_from_tau(-1.0, t0, n)


def test_save_load_round_trip_and_no_silent_overwrite(result, tmp_path):
    out = result.save(tmp_path / "r")
    for name in ("posterior.nc", "summary.json", "a2_fit.png", "corner.png"):
        assert (out / name).is_file()
    back = Result.load(out)
    assert back.summary() == result.summary()
    np.testing.assert_array_equal(back.draws("delta"), result.draws("delta"))
    assert back.data["posterior"]["impact_time"].attrs["unit"] == "d"
    with pytest.raises(InputError, match="exists"):
        result.save(out)


def test_fixed_number_density_without_error_gives_grain_diameters():
    """A number density with no error is a fixed input: no prior width to divide by, and the
    grain diameter is still derived (NaN only where no gas grain fits)."""
    import astropy.units as u

    from granular_dating import fit
    from granular_dating.cloud.scene import grain_diameter_from_tau

    from ._dating_cases import FAST, small_delta_case

    obs, priors, truth = small_delta_case()
    n = 1e-4
    res = fit(obs, priors, model="linear", seed=3, sampler=FAST, number_density=n / u.m**3)
    s = res.summary()
    assert s["parameters"]["number_density"]["width_ratio"] is None
    d = res.draws("grain_diameter")
    assert np.isfinite(np.median(d))
    # an independent evaluation of the inverse map at the posterior median inputs
    tau_s = np.median(res.draws("tau_c0")) * 86400.0
    t0 = np.median(res.draws("initial_temperature"))
    ref = grain_diameter_from_tau(tau_s, t0, n)
    assert np.median(d) == pytest.approx(float(ref), rel=0.2)
