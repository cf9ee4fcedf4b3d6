"""Convergence diagnostics against emcee's own estimator and analytic autocorrelation times."""

import emcee
import numpy as np
import pytest

from granular_dating.convergence import autocorr_time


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
