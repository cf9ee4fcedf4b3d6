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


# A sharp peak on a long plateau along one coordinate, the shape of a ridge posterior whose
# far end the prior's volume keeps open (docs/dating.md, "Ridge variables"): x is the ridge
# coordinate, 80 % in N(0, 0.02^2) and 20 % uniform on [0.5, 10.5]; y follows it along the
# ridge (y = 0.1 x + N(0, 0.02^2)); z is independent, N(0, 0.05^2).
PEAK_SD, PLATEAU, PLATEAU_MASS = 0.02, (0.5, 10.5), 0.2


def _log_peak_plateau(th: np.ndarray) -> np.ndarray:
    x, y, z = th[:, 0], th[:, 1], th[:, 2]
    peak = (1 - PLATEAU_MASS) * np.exp(-0.5 * (x / PEAK_SD) ** 2) / (PEAK_SD * np.sqrt(2 * np.pi))
    inside = (x >= PLATEAU[0]) & (x <= PLATEAU[1])
    flat = np.where(inside, PLATEAU_MASS / (PLATEAU[1] - PLATEAU[0]), 0.0)
    with np.errstate(divide="ignore"):
        return (np.log(peak + flat) - 0.5 * ((y - 0.1 * x) / 0.02) ** 2
                - 0.5 * (z / 0.05) ** 2)


def _run_peak_plateau(moves, steps: int, seed: int) -> np.ndarray:
    from granular_dating.inference.ensemble import EnsembleSampler

    rng = np.random.default_rng(seed)
    x = PEAK_SD * rng.standard_normal(32)
    x[:4] = rng.uniform(*PLATEAU, 4)  # a few walkers on the plateau (a jump needs them)
    p0 = np.column_stack([x, 0.1 * x + 0.02 * rng.standard_normal(32),
                          0.05 * rng.standard_normal(32)])
    s = EnsembleSampler(32, 3, _log_peak_plateau, vectorize=True, moves=moves)
    s.run_mcmc(emcee.State(p0, random_state=np.random.RandomState(seed).get_state()), steps)
    return s.get_chain()


def _ridge_mix(weight: float = 0.2):
    from granular_dating.inference.moves import RidgeJumpMove

    return [(DEMove(), 0.7 - weight), (SnookerMove(), 0.1), (StretchMove(), 0.2),
            (RidgeJumpMove(0), weight)]


def test_the_ridge_jump_samples_a_peak_on_a_plateau():
    """With the ridge jump in the mix, the ensemble moves between the peak and the plateau
    in tens of steps and puts the plateau's 20 % there (binomial-like error ~1 % for ~1000
    effective draws); without it, over the same steps, some walkers never leave the peak and
    others stay on the plateau (500 peak widths long)."""
    chain = _run_peak_plateau(_ridge_mix(), 2500, seed=4)[500:]
    on_plateau = chain[:, :, 0] > 0.25
    assert abs(on_plateau.mean() - PLATEAU_MASS) < 0.04
    # each walker visits both parts: mixing, not one walker parked on the plateau
    share = on_plateau.mean(axis=0)
    assert np.all((share > 0.03) & (share < 0.6))
    # the shear carries y along the ridge: its conditional spread stays the target's
    resid = chain[:, :, 1] - 0.1 * chain[:, :, 0]
    assert np.std(resid) == pytest.approx(0.02, rel=0.1)
    assert np.std(chain[:, :, 2]) == pytest.approx(0.05, rel=0.1)
    tau = emcee.autocorr.integrated_time(on_plateau[:, :, None].astype(float), quiet=True)
    assert tau[0] < 60
    plain = _run_peak_plateau(default_moves(), 2500, seed=4)[500:]
    share_plain = (plain[:, :, 0] > 0.25).mean(axis=0)
    assert share_plain.min() < 0.01 and share_plain.max() > 0.7  # walkers parked in a part


def test_the_ridge_jump_keeps_a_gaussian():
    """The Hastings factor of the jump is exact: on a correlated Gaussian, the mix's
    covariance and mean chi2 are those of the target."""
    from granular_dating.inference.moves import RidgeJumpMove

    mix = [(DEMove(), 0.4), (SnookerMove(), 0.1), (StretchMove(), 0.2), (RidgeJumpMove(2), 0.3)]
    draws = _run(mix, 3000, seed=6)
    white = draws @ np.linalg.inv(np.linalg.cholesky(COV)).T
    np.testing.assert_allclose(np.cov(white.T), np.eye(4), atol=0.08)
    chi2 = np.einsum("ij,jk,ik->i", draws, PREC, draws)
    assert abs(chi2.mean() - 4.0) < 0.08


def test_the_ridge_jump_on_coincident_walkers_stays_put():
    from granular_dating.inference.moves import RidgeJumpMove

    move = RidgeJumpMove(1)
    s = np.zeros((4, 3))
    q, f = move.get_proposal(s, [np.ones((4, 3))], np.random.RandomState(0))
    np.testing.assert_array_equal(q, s)
    np.testing.assert_array_equal(f, 0.0)


# Two branches of a late window in the ridge variables (docs/dating.md, "Ridge variables"):
# a = ln T_1 ~ N(0, 0.05^2); the cooling rho = c - a with ln rho ~ N(-1.5, 0.8^2); a third
# column follows ln rho (z = 0.5 ln rho + N(0, 0.1^2)).  In c = ln T0 the young end
# (rho ~ 0.05) is far thinner than the old one.
LN_RHO_MEAN, LN_RHO_SD = -1.5, 0.8


def _log_cooling(th: np.ndarray) -> np.ndarray:
    a, c, z = th[:, 0], th[:, 1], th[:, 2]
    rho = c - a
    with np.errstate(invalid="ignore", divide="ignore"):
        y = np.log(rho)
        lp = (-0.5 * (a / 0.05) ** 2 - 0.5 * ((y - LN_RHO_MEAN) / LN_RHO_SD) ** 2 - y
              - 0.5 * ((z - 0.5 * y) / 0.1) ** 2)
    return np.where(rho > 0, lp, -np.inf)


def _run_cooling(moves, steps: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    y = LN_RHO_MEAN + LN_RHO_SD * rng.standard_normal(32)
    a = 0.05 * rng.standard_normal(32)
    p0 = np.column_stack([a, a + np.exp(y), 0.5 * y + 0.1 * rng.standard_normal(32)])
    sampler = emcee.EnsembleSampler(32, 3, _log_cooling, vectorize=True, moves=moves)
    sampler.run_mcmc(emcee.State(p0, random_state=np.random.RandomState(seed).get_state()),
                     steps)
    return sampler.get_chain(discard=steps // 5).reshape(-1, 3)


def test_the_cooling_jump_samples_its_target():
    """The Hastings factor of the cooling jump (with the change of variables to ln rho) is
    exact: ln rho has its target mean and spread, and the sheared column its conditional
    mean.  Without the term ``ln rho' - ln rho`` the mean of ln rho is off by ~0.6."""
    from granular_dating.inference.moves import CoolingJumpMove

    mix = [(DEMove(), 0.3), (StretchMove(), 0.2), (CoolingJumpMove(0, 1), 0.5)]
    d = _run_cooling(mix, 4000, seed=8)
    y = np.log(d[:, 1] - d[:, 0])
    assert abs(y.mean() - LN_RHO_MEAN) < 0.06
    assert abs(y.std() - LN_RHO_SD) < 0.05
    assert abs(np.mean(d[:, 2] - 0.5 * y)) < 0.01
    assert abs(d[:, 0].std() - 0.05) < 0.005


def test_the_cooling_jump_mixes_the_young_and_the_old_end():
    """Along ln T0 a walker crosses between rho ~ 0.02 and rho ~ 1 slowly; the jump makes the
    autocorrelation of ln rho several times shorter."""
    from granular_dating.inference.convergence import autocorr_time
    from granular_dating.inference.moves import CoolingJumpMove

    def tau(moves):
        rng = np.random.default_rng(3)
        y = LN_RHO_MEAN + LN_RHO_SD * rng.standard_normal(32)
        a = 0.05 * rng.standard_normal(32)
        p0 = np.column_stack([a, a + np.exp(y), 0.5 * y + 0.1 * rng.standard_normal(32)])
        s = emcee.EnsembleSampler(32, 3, _log_cooling, vectorize=True, moves=moves)
        s.run_mcmc(emcee.State(p0, random_state=np.random.RandomState(3).get_state()), 3000)
        ch = s.get_chain(discard=500)
        return float(autocorr_time(np.log(ch[..., 1:2] - ch[..., 0:1]))[0])

    plain = tau(default_moves())
    jump = tau([(DEMove(), 0.4), (SnookerMove(), 0.1), (StretchMove(), 0.2),
                (CoolingJumpMove(0, 1), 0.3)])
    assert jump < plain / 3


def test_the_cooling_jump_without_a_positive_cooling_stays_put():
    from granular_dating.inference.moves import CoolingJumpMove

    s = np.array([[0.0, 1.0, 0.0], [0.0, 1.5, 0.1]])
    comp = np.array([[0.0, 1.0, 0.0], [1.0, 0.5, 0.0], [0.0, 2.0, 0.0]])  # one rho < 0
    q, f = CoolingJumpMove(0, 1).get_proposal(s, [comp], np.random.RandomState(0))
    np.testing.assert_array_equal(q, s)
    np.testing.assert_array_equal(f, 0.0)
