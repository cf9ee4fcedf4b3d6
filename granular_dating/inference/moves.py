"""Ensemble moves of the sampler (emcee ``Move`` classes).

Each class is one idea, on emcee's ``RedBlueMove`` (the ensemble split in sets, each moved
with the others as the complement):

* :class:`VectorisedAcceptance` - emcee's accept/reject step with one vector of uniforms
  instead of a Python loop over the walkers (same rule; ~0.15 ms less per step of 32
  walkers, which is a fifth of a whole step of a fit with the table model);
* :class:`DEMove`, :class:`StretchMove` - emcee's moves with that acceptance step;
* :class:`SnookerMove` - the snooker update, written here (below);
* :class:`RidgeJumpMove` - an independence jump along one coordinate of a ridge posterior;
* :class:`CoolingJumpMove` - the same jump along the log of the cooling before the first
  epoch, a function of two columns of the ridge variables.

The fit mixes emcee's differential-evolution and stretch moves with the *snooker* update of
ter Braak & Vrugt (2008, Statistics and Computing 18, 435).  emcee 3.1.6 (the
newest release) ships that move as ``emcee.moves.DESnookerMove`` with two errors: the
direction ``x - z`` is divided by the square root of its norm instead of the norm, and the
Metropolis correction uses ``(d - 1)/2`` instead of ``d - 1`` (fixed upstream in
dfm/emcee pull request 531, not yet released).  On its own it samples a 4-D standard normal
with variances of 0.73 instead of 1; in the fit's mix (10 % of the moves) the posterior came
out ~1 % narrower in standard deviation.  :class:`SnookerMove` is the published move,
vectorised over the walkers (emcee's loops over them in Python).
"""

from __future__ import annotations

import emcee
import numpy as np
from emcee.moves.red_blue import RedBlueMove
from emcee.state import State


class VectorisedAcceptance(RedBlueMove):
    """``RedBlueMove.propose`` with the Metropolis step vectorised over the walkers.

    Accepts a proposal when ``factor + ln p(q) - ln p(x) > ln U`` with ``U ~ U(0, 1)``, the
    rule of emcee 3.1.6 (a NaN difference rejects), for all walkers of a set at once.
    """

    def propose(self, model, state):
        """Move every set of the ensemble in turn; return ``(state, accepted)`` (emcee API)."""
        nwalkers, ndim = state.coords.shape
        if nwalkers < 2 * ndim and not self.live_dangerously:
            raise RuntimeError("It is unadvisable to use a red-blue move with fewer walkers "
                               "than twice the number of dimensions.")
        self.setup(state.coords)
        accepted = np.zeros(nwalkers, dtype=bool)
        inds = np.arange(nwalkers) % self.nsplits
        if self.randomize_split:
            model.random.shuffle(inds)
        for split in range(self.nsplits):
            members = inds == split
            sets = [state.coords[inds == j] for j in range(self.nsplits)]
            q, factors = self.get_proposal(sets[split], sets[:split] + sets[split + 1:],
                                           model.random)
            new_log_probs, new_blobs = model.compute_log_prob_fn(q)
            diff = factors + new_log_probs - state.log_prob[members]
            accepted[members] = diff > np.log(model.random.rand(q.shape[0]))
            state = self.update(state, State(q, log_prob=new_log_probs, blobs=new_blobs),
                                accepted, members)
        return state, accepted


class DEMove(VectorisedAcceptance, emcee.moves.DEMove):
    """emcee's differential-evolution move (ter Braak 2006; Nelson et al. 2014)."""


class StretchMove(VectorisedAcceptance, emcee.moves.StretchMove):
    """emcee's affine-invariant stretch move (Goodman & Weare 2010)."""


class SnookerMove(VectorisedAcceptance):
    """The DE snooker update of ter Braak & Vrugt (2008), vectorised.

    For a walker ``x`` of one quarter of the ensemble, walkers ``z``, ``z1`` and ``z2`` are
    drawn from the other three quarters (which quarter serves as which is random).  With the
    unit vector ``e = (x - z) / |x - z|`` the proposal is

        ``x' = x + gamma * (e . (z1 - z2)) e``,

    a move along the line through ``x`` and ``z``, accepted with probability
    ``min(1, p(x') / p(x) * (|x' - z| / |x - z|)^(d - 1))``.

    Parameters
    ----------
    gammas : float
        Step scale (1.7, the mean of the paper's uniform draw from [1.2, 2.2]).
    """

    def __init__(self, gammas: float = 1.7, **kwargs) -> None:
        self.gammas = float(gammas)
        kwargs["nsplits"] = 4
        super().__init__(**kwargs)

    def get_proposal(self, s: np.ndarray, c: list[np.ndarray], random: np.random.RandomState
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Proposals for the walkers ``s`` (n, d) from the complementary sets ``c``."""
        n, ndim = s.shape
        picks = np.stack([c[j][random.randint(len(c[j]), size=n)] for j in range(3)], axis=1)
        roles = np.argsort(random.rand(n, 3), axis=1)  # a random permutation per walker
        picks = np.take_along_axis(picks, roles[:, :, None], axis=1)
        z, z1, z2 = picks[:, 0], picks[:, 1], picks[:, 2]
        delta = s - z
        norm = np.sqrt(np.einsum("ij,ij->i", delta, delta))
        line = norm > 0  # x = z has no line: x stays (a valid, always accepted proposal)
        safe = np.where(line, norm, 1.0)
        e = delta / safe[:, None]
        step = np.where(line, self.gammas * np.einsum("ij,ij->i", e, z1 - z2), 0.0)
        q = s + step[:, None] * e
        dq = q - z
        with np.errstate(divide="ignore"):  # x' = z: log 0 = -inf, rejected
            log_ratio = 0.5 * np.log(np.einsum("ij,ij->i", dq, dq)) - np.log(safe)
        return q, np.where(line, (ndim - 1.0) * log_ratio, 0.0)


class RidgeJumpMove(VectorisedAcceptance):
    """Jumps along a ridge coordinate drawn from the other walkers' values of it.

    For a posterior that is a sharp peak on a long plateau along one coordinate (the ridge
    coordinate: ``ln T0`` of the ridge variables, :mod:`granular_dating.inference.ridge`),
    differential-evolution steps scale with the differences between walkers, which are
    tiny inside the peak: a walker on the plateau comes back to the peak, and one in the peak
    leaves it, only by luck (autocorrelation times of hundreds of steps).  This move proposes
    the ridge coordinate afresh, independently of the walker's own value, from a Gaussian
    kernel density ``q`` of the complementary walkers' values of it (the red-blue split keeps
    ``q`` fixed while a set moves), and carries the other coordinates along the ridge by a
    shear fitted to the complement (the least-squares slopes ``b`` of each coordinate on the
    ridge coordinate):

        ``y ~ q``,   ``x' = x + (y - x_c) b``   (``b_c = 1``),

    accepted with probability ``min(1, p(x') q(x_c) / (p(x) q(y)))``: the shear has unit
    Jacobian and its reverse, from ``x'`` with ``y' = x_c``, returns ``x``, so the move
    satisfies detailed balance for any fixed complement (a Metropolis-Hastings independence
    proposal in the ridge coordinate).  The kernel's bandwidth is Silverman's robust rule
    ``0.9 min(sd, IQR / 1.34) m^(-1/5)`` over the ``m`` complementary walkers, so it resolves
    a peak that holds most walkers.

    Parameters
    ----------
    column : int
        The ridge coordinate's column.
    """

    def __init__(self, column: int, neighbours: int = 2, **kwargs) -> None:
        self.column = int(column)
        self.neighbours = int(neighbours)
        kwargs.setdefault("nsplits", 2)
        super().__init__(**kwargs)

    def get_proposal(self, s: np.ndarray, c: list[np.ndarray], random: np.random.RandomState
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Proposals for the walkers ``s`` (n, d) from the complementary sets ``c``."""
        comp = np.concatenate(c, axis=0)
        n = s.shape[0]
        v, ys = self._coordinate(comp), self._coordinate(s)
        h = None if v is None or ys is None else kernel_widths(v, self.neighbours)
        if h is None:  # no coordinate, or all at one value: no move
            return s.copy(), np.zeros(n)
        b = self._shear(shear(comp, v))
        k = random.randint(v.size, size=n)
        y = v[k] + h[k] * random.randn(n)
        q = self._place(s + (y - ys)[:, None] * b[None, :], s, y)
        return q, log_kde(ys, v, h) - log_kde(y, v, h) + self._log_jacobian(ys, y)

    # the coordinate of the jump: here a column (subclasses: a function of the columns)
    def _coordinate(self, x: np.ndarray) -> np.ndarray | None:
        return x[:, self.column]

    def _shear(self, b: np.ndarray) -> np.ndarray:
        b[self.column] = 1.0
        return b

    def _place(self, q: np.ndarray, s: np.ndarray, y: np.ndarray) -> np.ndarray:
        return q

    def _log_jacobian(self, ys: np.ndarray, y: np.ndarray) -> np.ndarray | float:
        return 0.0


class CoolingJumpMove(RidgeJumpMove):
    """Jumps along the log of the cooling before the first epoch, ``ln rho``.

    In the ridge variables (:mod:`granular_dating.inference.ridge`) the impact column holds
    ``ln T_1`` and the ``T0`` column ``ln T0``, so ``rho = ln T0 - ln T_1`` is a difference
    of two columns.  A late window whose data allow both a young, hardly cooled cloud
    (``rho`` ~ 0.05, ``ln T0`` fixed to 0.01 by ``ln T_1``) at large ``delta`` and an older
    one (``rho`` ~ 0.4 with a wide ``ln T0``) has a posterior made of two such branches; in
    ``ln T0`` the young branch is a hundred times thinner than the old one, in ``ln rho``
    they are alike.  This move is :class:`RidgeJumpMove` in the coordinate ``y = ln rho``:
    ``y`` is proposed from a kernel density of the complementary walkers' values, ``ln T_1``
    stays, ``ln T0 = ln T_1 + exp(y)``, and the other columns follow by the shear fitted to
    the complement.  In ``(others, y)`` the move is the ridge jump; the change of variables
    from ``ln T0`` to ``y`` adds ``y' - y`` (``ln rho' - ln rho``) to the Hastings factor.

    Parameters
    ----------
    temperature_column, initial_column : int
        The columns of ``ln T_1`` (the ridge variables' impact column) and of ``ln T0``.
    neighbours : int
        As for :class:`RidgeJumpMove`.
    """

    def __init__(self, temperature_column: int, initial_column: int, neighbours: int = 2,
                 **kwargs) -> None:
        self.a = int(temperature_column)
        super().__init__(initial_column, neighbours, **kwargs)

    def _coordinate(self, x: np.ndarray) -> np.ndarray | None:
        rho = x[:, self.column] - x[:, self.a]
        return np.log(rho) if np.all(rho > 0) else None  # no log of the cooling: no move

    def _shear(self, b: np.ndarray) -> np.ndarray:
        b[self.a] = b[self.column] = 0.0
        return b

    def _place(self, q: np.ndarray, s: np.ndarray, y: np.ndarray) -> np.ndarray:
        q[:, self.column] = s[:, self.a] + np.exp(y)  # ln T0 = ln T_1 + rho
        return q

    def _log_jacobian(self, ys: np.ndarray, y: np.ndarray) -> np.ndarray:
        return y - ys


def kernel_widths(v: np.ndarray, neighbours: int) -> np.ndarray | None:
    """Per-kernel widths of a Gaussian kernel density of the values ``v`` (m,): Silverman's
    robust rule ``0.9 min(sd, IQR / 1.34) m^(-1/5)``, each at least the distance to its
    ``neighbours``-th nearest value; ``None`` when the values do not spread."""
    m = v.size
    sd = float(np.std(v))
    q25, q75 = np.percentile(v, [25.0, 75.0])
    spread = min(sd, float(q75 - q25) / 1.34) or sd
    if not (np.isfinite(spread) and spread > 0):
        return None
    gap = np.sort(np.abs(v[:, None] - v[None, :]), axis=1)[:, min(neighbours, m - 1)]
    return np.maximum(0.9 * spread * m ** -0.2, gap)


def shear(comp: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Least-squares slopes (d,) of each column of ``comp`` (m, d) on the coordinate ``v``."""
    centred = comp - comp.mean(axis=0)
    vc = v - v.mean()
    return centred.T @ vc / float(vc @ vc)


def log_kde(z: np.ndarray, v: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Log density (up to a constant) at ``z`` (n,) of the kernels ``N(v_k, h_k^2)``."""
    r = (z[:, None] - v[None, :]) / h[None, :]
    e = -0.5 * r**2 - np.log(h)[None, :]
    top = np.max(e, axis=1)
    return top + np.log(np.sum(np.exp(e - top[:, None]), axis=1))


__all__ = ["CoolingJumpMove", "DEMove", "RidgeJumpMove", "SnookerMove", "StretchMove",
           "VectorisedAcceptance"]
