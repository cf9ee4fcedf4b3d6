"""Convergence diagnostics against emcee's own estimator and analytic autocorrelation times."""

import json
import math

import emcee
import numpy as np
import pytest

from granular_dating.inference.convergence import Diagnostics, autocorr_time


def _ar1(rho, steps, walkers, ndim, seed):
    rng = np.random.default_rng(seed)
    x = np.zeros((steps, walkers, ndim))
    e = rng.standard_normal((steps, walkers, ndim))
    for i in range(1, steps):
        x[i] = rho * x[i - 1] + np.sqrt(1 - rho * rho) * e[i]
    return x


@pytest.mark.parametrize(("steps", "rho"), [(300, 0.5), (1000, 0.9), (777, 0.95)])
def test_equals_emcee_integrated_time(steps, rho):
    chain = _ar1(rho, steps, 16, 3, seed=steps)
    ours = autocorr_time(chain)
    ref = emcee.autocorr.integrated_time(chain, tol=0, quiet=True)
    np.testing.assert_allclose(ours, ref, rtol=1e-10)


def test_ar1_autocorrelation_time():
    """AR(1): tau = (1 + rho) / (1 - rho)."""
    rho = 0.8
    tau = autocorr_time(_ar1(rho, 20000, 32, 2, seed=1))
    np.testing.assert_allclose(tau, (1 + rho) / (1 - rho), rtol=0.08)


def test_average_ranks_equal_scipy_with_ties():
    from scipy.stats import rankdata

    from granular_dating.inference.convergence import _average_ranks

    x = np.round(np.random.default_rng(0).standard_normal(5000), 1)  # many ties
    np.testing.assert_array_equal(_average_ranks(x), rankdata(x, method="average"))


@pytest.mark.parametrize("draws", [401, 400])
def test_bulk_rhat_equals_arviz(draws):
    """Rank-normalised split R-hat of the bulk (Vehtari et al. 2021) as arviz's z_scale."""
    import arviz_stats

    from granular_dating.inference.convergence import rhat_bulk

    post = np.swapaxes(_ar1(0.9, draws, 12, 3, seed=4), 0, 1)  # (W, draws, d)
    post[:, :, 1] = np.round(post[:, :, 1], 1)  # ties, as rejected MCMC steps make
    post[:3, :, 2] += 2.0  # chains that disagree: R-hat well above 1
    ref = arviz_stats.rhat(post, chain_axis=0, draw_axis=1, method="z_scale")
    np.testing.assert_allclose(rhat_bulk(post), np.asarray(ref), rtol=1e-12)
    assert rhat_bulk(post)[2] > 1.05


def test_diagnose_with_the_previous_check_equals_a_recomputation():
    """Reusing the previous check's tau changes nothing, and a failing bulk R-hat decides
    the check as the full rank R-hat (max of bulk and tail) would."""
    from granular_dating.inference.convergence import diagnose
    from granular_dating.inference.sampling import SamplerSettings

    s = SamplerSettings(n_tau=5, check_every=100, ess_min=10, tau_rtol=0.5)
    chain = _ar1(0.5, 600, 8, 2, seed=5)
    chain[:, :2, 0] += 1.0  # two walkers offset: R-hat fails
    prev = diagnose(chain[:500], s, full=False)
    a = diagnose(chain, s, full=False, previous=prev)
    b = diagnose(chain, s, full=False)
    full = diagnose(chain, s, full=True)
    assert a.tau_change == b.tau_change and np.array_equal(a.tau, b.tau)
    assert not a.converged and not full.converged
    assert any("R-hat" in r for r in a.reasons)
    assert np.max(a.rhat) <= np.max(full.rhat) + 1e-12
    good = _ar1(0.5, 600, 8, 2, seed=6)
    assert diagnose(good, s, full=False).converged == diagnose(good, s, full=True).converged


@pytest.mark.parametrize(("value", "written"), [(math.nan, None), (math.inf, "inf"),
                                                 (-math.inf, "-inf"), (0.25, 0.25)])
def test_a_diagnostic_writes_nan_as_null_and_keeps_the_sign_of_an_infinity(value, written):
    d = Diagnostics(steps=10, tau=np.ones(2), tau_change=value, discard=0, rhat=np.ones(2),
                    ess_bulk=np.ones(2), ess_tau=np.ones(2), converged=False,
                    lp_gap=np.array([value]), n_below=np.zeros(1, dtype=int),
                    median_z=np.array([[value, 0.0]]))
    assert d.to_json()["tau_change"] == written
    chain = d.to_dict()["chains"][0]
    assert chain["lp_gap"] == written and d.to_dict()["lp_gap_max"] == written
    assert chain["median_z"] == [written if written == 0.25 else None, 0.0]
    text = json.dumps(d.to_dict(), allow_nan=False)  # strict JSON
    back = json.loads(text)["chains"][0]["lp_gap"]
    assert (back is None) if math.isnan(value) else float(back) == value
