"""The sampler's ensemble moves sample known targets (granular_dating.inference.moves)."""

from __future__ import annotations

import emcee
import numpy as np
import pytest

from granular_dating.inference.moves import DEMove, SnookerMove, StretchMove
from granular_dating.inference.sampling import default_moves

COV = np.array([[1.0, 0.6, 0.0, 0.0],
                [0.6, 1.0, 0.0, 0.0],
                [0.0, 0.0, 4.0, -1.0],
                [0.0, 0.0, -1.0, 0.5]])
PREC = np.linalg.inv(COV)


def _log_gauss(x: np.ndarray) -> np.ndarray:
    return -0.5 * np.einsum("ij,jk,ik->i", x, PREC, x)


def _run(moves, steps: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    sampler = emcee.EnsembleSampler(32, 4, _log_gauss, vectorize=True, moves=moves)
    state = emcee.State(rng.standard_normal((32, 4)), random_state=np.random.RandomState(seed)
                        .get_state())
    sampler.run_mcmc(state, steps)
    return sampler.get_chain(discard=steps // 5).reshape(-1, 4)


def test_snooker_move_alone_samples_a_correlated_gaussian():
    """ter Braak & Vrugt (2008) snooker: covariance to within MC error (a few %).

    emcee 3.1.6's DESnookerMove gives variances ~27 % too small on this test."""
    draws = _run([(SnookerMove(), 1.0)], 4000, seed=1)
    white = draws @ np.linalg.inv(np.linalg.cholesky(COV)).T  # identity covariance if right
    np.testing.assert_allclose(white.mean(axis=0), 0.0, atol=0.1)
    np.testing.assert_allclose(np.cov(white.T), np.eye(4), atol=0.1)


def test_the_fit_mix_samples_a_correlated_gaussian():
    draws = _run(default_moves(), 3000, seed=2)
    white = draws @ np.linalg.inv(np.linalg.cholesky(COV)).T
    np.testing.assert_allclose(np.cov(white.T), np.eye(4), atol=0.08)
    # the chi2 of a 4-D Gaussian has mean 4: a 1 % bias in the widths would show as 0.08
    chi2 = np.einsum("ij,jk,ik->i", draws, PREC, draws)
    assert abs(chi2.mean() - 4.0) < 0.06


def test_the_mix_does_not_use_emcees_snooker():
    assert not any(isinstance(m, emcee.moves.DESnookerMove) for m, _ in default_moves())
    assert abs(sum(w for _, w in default_moves()) - 1.0) < 1e-12


@pytest.mark.parametrize(("ours", "theirs"), [(DEMove, emcee.moves.DEMove),
                                              (StretchMove, emcee.moves.StretchMove)])
def test_vectorised_acceptance_equals_emcees_loop(ours, theirs):
    """Same seed, same chain: the vectorised Metropolis step draws the same uniforms in the
    same order as emcee's per-walker loop (MT19937 rand(n) = n calls of rand())."""
    a = _run([(ours(), 1.0)], 200, seed=3)
    b = _run([(theirs(), 1.0)], 200, seed=3)
    np.testing.assert_array_equal(a, b)


def test_snooker_on_coincident_walkers_stays_finite():
    move = SnookerMove()
    s = np.zeros((4, 3))
    c = [np.zeros((4, 3)), np.ones((4, 3)), -np.ones((4, 3))]
    q, f = move.get_proposal(s, c, np.random.RandomState(0))
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(f))


def test_our_sampler_gives_emcees_chain():
    """granular_dating.inference.ensemble.EnsembleSampler only changes how the values are
    collected."""
    from granular_dating.inference.ensemble import EnsembleSampler

    chains = []
    for cls in (EnsembleSampler, emcee.EnsembleSampler):
        s = cls(16, 4, _log_gauss, vectorize=True, moves=default_moves())
        s.run_mcmc(emcee.State(np.random.default_rng(0).standard_normal((16, 4)),
                               random_state=np.random.RandomState(5).get_state()), 100)
        chains.append((s.get_chain(), s.get_log_prob()))
    np.testing.assert_array_equal(chains[0][0], chains[1][0])
    np.testing.assert_array_equal(chains[0][1], chains[1][1])


def test_our_sampler_refuses_nan_and_blobs_like_emcee():
    from granular_dating.inference.ensemble import EnsembleSampler

    p0 = np.random.default_rng(0).standard_normal((8, 2))
    with pytest.raises(ValueError, match="returned NaN"):
        EnsembleSampler(8, 2, lambda x: np.full(len(x), np.nan), vectorize=True
                        ).compute_log_prob(p0)
    with pytest.raises(ValueError, match="one float per walker"):
        EnsembleSampler(8, 2, lambda x: np.zeros((len(x), 2)), vectorize=True
                        ).compute_log_prob(p0)
    with pytest.raises(ValueError, match="NaN"):
        EnsembleSampler(8, 2, _log_gauss, vectorize=True).compute_log_prob(p0 * np.nan)
