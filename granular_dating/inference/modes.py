"""Mode finding of a dating fit: multi-start optimisation, clustering by impact time, evidence.

Data from a short window can fit two impact times (``docs/dating.md``); this module finds
every mode before any sampling: prior draws -> bounded L-BFGS-B from the best ones -> optima
merged into impact-time modes unless the profile posterior between them has a valley ->
each mode's Laplace evidence; after sampling, :func:`mode_log_evidence` weighs the modes by
importance sampling.  Used by :mod:`granular_dating.inference.sampling`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.optimize import minimize
from scipy.special import gammaln, logsumexp

from ..base.cache import json_float
from ..base.validation import InputError
from .likelihood import LogPosterior

if TYPE_CHECKING:
    from .settings import SamplerSettings

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------------------
# Modes
# --------------------------------------------------------------------------------------


@dataclass
class Mode:
    """A mode of the posterior in impact time, as found by the multi-start.

    Attributes
    ----------
    theta : ndarray (d,)
        Best point found (sampling variables).
    log_post : float
        Log posterior there.
    cov : ndarray (d, d)
        Laplace covariance (inverse Hessian of -log posterior), sampling variables.
    log_laplace : float
        Laplace approximation of the log evidence of the mode.
    impact_range : (float, float)
        The impact-time interval assigned to the mode.
    sampled : bool
        Whether an ensemble is run for it (False: negligible Laplace weight).
    """

    theta: np.ndarray
    log_post: float
    cov: np.ndarray
    log_laplace: float
    impact_range: tuple[float, float] = (-np.inf, np.inf)
    sampled: bool = True

    def to_json(self) -> dict[str, Any]:
        """A JSON-serialisable dict (for the checkpoint)."""
        return {
            "theta": self.theta.tolist(),
            "log_post": self.log_post,
            "cov": self.cov.tolist(),
            "log_laplace": self.log_laplace,
            "impact_range": [json_float(x, infinities=True) for x in self.impact_range],
            "sampled": self.sampled,
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Mode:
        """Inverse of :meth:`to_json`."""
        return cls(
            theta=np.asarray(d["theta"], dtype=float),
            log_post=float(d["log_post"]),
            cov=np.asarray(d["cov"], dtype=float),
            log_laplace=float(d["log_laplace"]),
            impact_range=tuple(math.nan if x is None else float(x) for x in d["impact_range"]),
            sampled=bool(d["sampled"]),
        )


class _Objective:
    """``-log posterior`` in standardised frame coordinates ``z = (u - centre) / scale``.

    ``u`` are the sampling variables except the impact time, which is ``ln(t_1 - t_i)`` (the
    log age at the first epoch, :class:`_Frame`).  Non-finite values become a large finite
    penalty so that line searches stay well defined.  Gradients by central differences, all
    ``2 d`` points evaluated in one vectorised call.
    """

    PENALTY = 1e12

    def __init__(self, logpost: LogPosterior, frame: _Frame,
                 fixed: dict[int, float] | None = None) -> None:
        self.logpost = logpost
        self.frame = frame
        self.centre = frame.centre
        self.scale = frame.scale
        self.fixed = dict(fixed or {})  # column -> value of u
        d = self.centre.size
        self.free = np.array([j for j in range(d) if j not in self.fixed], dtype=int)
        self.nfev = 0

    def theta(self, z: np.ndarray) -> np.ndarray:
        z = np.atleast_2d(z)
        uu = np.empty((z.shape[0], self.centre.size))
        uu[:, self.free] = self.centre[self.free] + z * self.scale[self.free]
        for j, v in self.fixed.items():
            uu[:, j] = v
        return self.frame.to_theta(uu)

    def values(self, z: np.ndarray) -> np.ndarray:
        lp = self.logpost.log_prob(self.theta(z))
        self.nfev += lp.size
        f = -lp
        f[~np.isfinite(f)] = self.PENALTY
        return f

    def fun_and_grad(self, z: np.ndarray, step: float = 1e-6) -> tuple[float, np.ndarray]:
        k = z.size
        pts = np.repeat(z[None, :], 2 * k + 1, axis=0)
        for j in range(k):
            pts[1 + 2 * j, j] += step
            pts[2 + 2 * j, j] -= step
        f = self.values(pts)
        grad = (f[1::2] - f[2::2]) / (2 * step)
        if f[0] >= self.PENALTY or not np.all(np.isfinite(grad)) or np.any(
            f[1:] >= self.PENALTY
        ):
            grad = np.where(np.isfinite(grad) & (np.abs(grad) < 1e8), grad, 0.0)
        return float(f[0]), grad

    def hessian(self, z: np.ndarray, step: float | np.ndarray = 1e-3) -> np.ndarray:
        """Central-difference Hessian (one vectorised evaluation of all points).

        ``step``: one difference step, or one per coordinate.
        """
        k = z.size
        step = np.broadcast_to(np.asarray(step, dtype=float), (k,))
        e = np.diag(step)
        pts = [z]
        for i in range(k):
            for j in range(i, k):
                for si, sj in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
                    pts.append(z + si * e[i] + sj * e[j])
        f = self.values(np.array(pts))
        hess = np.empty((k, k))
        n = 1
        for i in range(k):
            for j in range(i, k):
                fpp, fpm, fmp, fmm = f[n: n + 4]
                n += 4
                hess[i, j] = hess[j, i] = (fpp - fpm - fmp + fmm) / (4 * step[i] * step[j])
        return hess


def _optimise(obj: _Objective, z0: np.ndarray, bounds: list[tuple[float, float]],
              maxiter: int = 300) -> tuple[np.ndarray, float]:
    res = minimize(obj.fun_and_grad, z0, jac=True, method="L-BFGS-B", bounds=bounds,
                   options={"maxiter": maxiter})
    return np.asarray(res.x, dtype=float), float(res.fun)


@dataclass
class _Frame:
    """Coordinates of the optimiser: standardisation and bounds.

    The optimiser works in ``u``: the sampling variables with the impact time replaced by
    the log age at the first epoch, ``ln(t_1 - t_i)``.  Default priors span ~1000 observed
    windows in impact time while the posterior's width is a fraction of one; in ``t_i`` the
    problem's condition number is ~1e6 and L-BFGS-B stops short, in the log age it is ~1e3,
    and a clock whose zero is not the first epoch gives the same coordinates.
    """

    centre: np.ndarray
    scale: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    t_first: float
    age_col: int

    def to_theta(self, uu: np.ndarray) -> np.ndarray:
        """Frame coordinates ``(..., d)`` -> sampling variables."""
        th = np.array(uu, dtype=float, copy=True)
        with np.errstate(over="ignore"):
            th[..., self.age_col] = self.t_first - np.exp(th[..., self.age_col])
        return th

    def to_u(self, theta: np.ndarray) -> np.ndarray:
        """Sampling variables -> frame coordinates."""
        uu = np.array(theta, dtype=float, copy=True)
        age = self.t_first - uu[..., self.age_col]
        with np.errstate(divide="ignore", invalid="ignore"):
            uu[..., self.age_col] = np.where(age > 0, np.log(np.where(age > 0, age, 1.0)),
                                             -np.inf)
        return uu

    def z_of(self, theta: np.ndarray) -> np.ndarray:
        """Standardised coordinates of sampling-variable points, clipped to the bounds."""
        uu = np.clip(self.to_u(theta), self.lower, self.upper)
        return (uu - self.centre) / self.scale

    def theta_of(self, z: np.ndarray) -> np.ndarray:
        """Sampling variables of standardised coordinates."""
        return self.to_theta(self.centre + z * self.scale)

    def zbounds(self, free: np.ndarray) -> list[tuple[float | None, float | None]]:
        out = []
        for j in free:
            lo = (self.lower[j] - self.centre[j]) / self.scale[j]
            hi = (self.upper[j] - self.centre[j]) / self.scale[j]
            out.append((lo if np.isfinite(lo) else None, hi if np.isfinite(hi) else None))
        return out


def _frame(logpost: LogPosterior) -> _Frame:
    space = logpost.space
    j = space.index("impact_time")
    t1 = float(logpost.data.time[0])
    window = float(np.ptp(logpost.data.time))
    b = np.array(space.bounds(), dtype=float)
    lower, upper = b[:, 0].copy(), b[:, 1].copy()
    lo, hi = logpost.impact_range
    ti_hi = min(upper[j], t1, hi)
    ti_lo = max(lower[j], lo)
    k = space.index("delta")
    dlo, dhi = logpost.delta_range
    with np.errstate(divide="ignore"):
        lower[k] = max(lower[k], np.log(dlo) if dlo > 0 else -np.inf)
        upper[k] = min(upper[k], np.log(dhi))
    # log age: from ln(t1 - ti_hi) (-inf when the impact may be at the first epoch) to
    # ln(t1 - ti_lo); floored at a millionth of the window (or of the span)
    span = t1 - ti_lo
    tiny = 1e-6 * (window if window > 0 else (span if np.isfinite(span) else 1.0))
    lower[j] = math.log(max(t1 - ti_hi, tiny))
    upper[j] = math.log(span) if np.isfinite(span) else np.inf
    q = space.prior_quantiles(np.array([0.05, 0.5, 0.95]))
    fr0 = _Frame(np.zeros(b.shape[0]), np.ones(b.shape[0]), lower, upper, t1, j)
    qu = fr0.to_u(q)
    centre = qu[1].copy()
    scale = np.abs(qu[2] - qu[0])
    if not np.isfinite(centre[j]):
        centre[j] = math.log(window) if window > 0 else 0.0
    scale[j] = max(scale[j], 1.0) if np.isfinite(scale[j]) else 1.0
    scale[~np.isfinite(scale) | (scale <= 0)] = 1.0
    centre = np.where(np.isfinite(centre), centre, 0.0)
    # keep strictly inside open bounds
    width = upper - lower
    pad = np.where(np.isfinite(width), 1e-9 * width, 0.0)
    return _Frame(centre, scale, lower + pad, upper - pad, t1, j)


def find_modes(logpost: LogPosterior, settings: SamplerSettings, rng: np.random.Generator
               ) -> list[Mode]:
    """Multi-start optimisation and clustering of the optima into impact-time modes.

    Parameters
    ----------
    logpost : LogPosterior
        The (unrestricted) posterior.
    settings : SamplerSettings
        ``n_prior_draws``, ``n_starts``, ``valley_depth``, ``min_mode_weight`` are used.
    rng : numpy.random.Generator
        Source of the prior draws.

    Returns
    -------
    list of Mode
        Sorted by impact time, with disjoint ``impact_range`` covering the support.
    """
    space = logpost.space
    ji = space.index("impact_time")
    fr = _frame(logpost)
    draws = space.sample_prior(rng, settings.n_prior_draws)
    # half of them with the impact time spread evenly in ln(first epoch - impact time), from a
    # thousandth of the window (or of the prior range) to the whole prior range: short ages
    # are rare under a prior that is uniform over a long span
    t1 = fr.t_first
    span = math.exp(fr.upper[ji]) if np.isfinite(fr.upper[ji]) else 1e3 * max(
        float(np.ptp(logpost.data.time)), 1.0)
    window = float(np.ptp(logpost.data.time)) or span
    half = settings.n_prior_draws // 2
    ages = np.exp(rng.uniform(np.log(min(1e-3 * window, 1e-3 * span)), np.log(span), half))
    draws[:half, ji] = t1 - ages
    draws = fr.theta_of(fr.z_of(draws))  # inside the optimiser's bounds
    lp = logpost.log_prob(draws)
    finite = np.isfinite(lp)
    if not np.any(finite):
        raise InputError("no prior draw has a finite posterior density: check the priors "
                         "against the data (impact time before the first epoch, delta range)")
    draws, lp = draws[finite], lp[finite]
    starts = _choose_starts(draws, lp, ji, t1, settings.n_starts)
    obj = _Objective(logpost, fr)
    zb = fr.zbounds(obj.free)
    optima = []
    for th in starts:
        z, f = _optimise(obj, fr.z_of(th), zb)
        if f < _Objective.PENALTY:
            optima.append((fr.theta_of(z), -f))
    if not optima:
        raise InputError("the multi-start optimisation found no point of finite posterior "
                         "density")
    optima.sort(key=lambda o: -o[1])
    best = optima[0][1]
    # Laplace covariance of every candidate
    cands = []
    for th, val in optima:
        if val < best - 50:  # weight < e^-50 relative to the best: irrelevant
            continue
        cov, log_lap = _laplace(obj, th, val, fr)
        cands.append(Mode(th, val, cov, log_lap))
    modes = _cluster(cands, logpost, fr, settings)
    log.info("multi-start: %d optima -> %d impact-time mode(s), %d likelihood evaluations",
             len(optima), len(modes), obj.nfev)
    # sample every mode whose peak density or Laplace weight is not negligible (the Laplace
    # weight alone is unreliable for modes on a prior bound or far from Gaussian)
    top_lap = max(m.log_laplace for m in modes)
    top_lp = max(m.log_post for m in modes)
    cut = math.log(max(settings.min_mode_weight, 1e-300))
    for m in modes:
        m.sampled = bool(m.log_laplace - top_lap >= cut or m.log_post - top_lp >= cut)
    return modes


def _choose_starts(draws: np.ndarray, lp: np.ndarray, ji: int, t_first: float, n: int
                   ) -> np.ndarray:
    """The best draw in each of ``n - n//4`` bins of ln(t_first - t_i), plus the best overall."""
    before = np.maximum(t_first - draws[:, ji], 1e-300)
    key = np.log(before)
    nbins = max(1, n - n // 4)
    edges = np.linspace(key.min(), key.max() + 1e-12, nbins + 1)
    chosen: list[int] = []
    which = np.clip(np.searchsorted(edges, key, side="right") - 1, 0, nbins - 1)
    for b in range(nbins):
        idx = np.flatnonzero(which == b)
        if idx.size:
            chosen.append(int(idx[np.argmax(lp[idx])]))
    for i in np.argsort(-lp):
        if len(chosen) >= n:
            break
        if int(i) not in chosen:
            chosen.append(int(i))
    return draws[chosen]


def _adaptive_steps(obj: _Objective, z: np.ndarray, room: np.ndarray, f0: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Per-coordinate difference steps whose second difference is 0.05-5 nats.

    A fixed step in the standardised variables fails on long prior spans: the 90 % range of
    a default impact-time prior is ~900 windows, and a step of 1e-4 of it can be wider than
    the posterior.  Starting at ``1e-4`` (at most ``room``, the distance to the nearest
    bound), each step is divided by 4 while its second difference exceeds 5 nats (or leaves
    the support) and multiplied by 4 while it is below 0.05 nats (flat), at most 24 rounds,
    all coordinates in one vectorised call per round.  Returns the steps and the second
    differences ``f(z + h) + f(z - h) - 2 f(z)`` (NaN where no step gave a finite one).
    """
    k = z.size
    h = np.minimum(1e-4, room)
    curv = np.full(k, np.nan)
    done = np.zeros(k, dtype=bool)
    for _ in range(24):
        pts = np.repeat(z[None, :], 2 * k, axis=0)
        idx = np.arange(k)
        pts[2 * idx, idx] += h
        pts[2 * idx + 1, idx] -= h
        f = obj.values(pts)
        d2 = f[0::2] + f[1::2] - 2.0 * f0
        bad = (f[0::2] >= _Objective.PENALTY) | (f[1::2] >= _Objective.PENALTY)
        for j in range(k):
            if done[j]:
                continue
            if bad[j] or d2[j] > 5.0:
                h[j] *= 0.25
            elif d2[j] < 0.05 and h[j] * 4 <= room[j]:
                curv[j] = d2[j]
                h[j] *= 4.0
            else:
                curv[j] = d2[j]
                done[j] = True
        if done.all():
            break
    return h, curv


def _laplace(obj: _Objective, theta: np.ndarray, log_post: float, fr: _Frame
             ) -> tuple[np.ndarray, float]:
    """Laplace covariance (sampling variables) and log evidence at an optimum.

    The difference steps adapt to the posterior's width in each coordinate
    (:func:`_adaptive_steps`), so that widths many orders of magnitude below the prior's are
    resolved.  The Hessian is taken at the optimum moved inside the optimiser's bounds (an
    optimum on a prior bound has no two-sided curvature there).  A direction of non-positive
    curvature (an optimum on a bound, a flat direction) takes the curvature of the
    coordinates it is made of, each alone (its own second difference, or a width of a
    hundredth of the prior's 90 % range where even that is flat).
    """
    z = fr.z_of(theta)
    lo = (fr.lower - fr.centre) / fr.scale
    hi = (fr.upper - fr.centre) / fr.scale
    margin = np.minimum(1e-6, 0.25 * (hi - lo))
    zc = np.clip(z, np.where(np.isfinite(lo), lo + margin, -np.inf),
                 np.where(np.isfinite(hi), hi - margin, np.inf))
    room = np.minimum(np.where(np.isfinite(hi), hi - zc, np.inf),
                      np.where(np.isfinite(lo), zc - lo, np.inf))
    room = np.minimum(0.999 * room, 1.0)
    d = theta.size
    f0 = float(obj.values(zc[None, :])[0])
    h, curv = _adaptive_steps(obj, zc, room, f0)
    diag_curv = np.where(np.isfinite(curv) & (curv > 0), curv / h**2, np.nan)
    hz = obj.hessian(zc, step=0.5 * h)
    ok = bool(np.all(np.isfinite(hz)) and np.max(np.abs(hz)) < 0.1 * _Objective.PENALTY)
    # a bounded coordinate is never wider than its box: the curvature of a Gaussian with the
    # variance of a uniform distribution over it, (hi - lo)^2 / 12, is added (it matters
    # only in directions the data leave flat within the prior)
    with np.errstate(divide="ignore", invalid="ignore"):
        box = np.where(np.isfinite(hi - lo) & (hi > lo), 12.0 / (hi - lo) ** 2, 0.0)
    # fallback curvature of each coordinate alone: its own second difference, or a width
    # of a hundredth of the prior's 90 % range where even that is flat
    own = np.where(np.isfinite(diag_curv), diag_curv, 1e4) + box
    if ok:
        hz = hz + np.diag(box)
    if ok:
        w, v = np.linalg.eigh(0.5 * (hz + hz.T))
        # a direction of non-positive curvature: the curvature of the coordinate it is
        # mostly made of, alone
        floor = (v**2).T @ own
        w = np.where(w > 0, w, floor)
        cov_z = (v / w) @ v.T
        logdet_z = -float(np.sum(np.log(w)))
    else:
        cov_z = np.diag(1.0 / own)
        logdet_z = -float(np.sum(np.log(own)))
    # to the sampling variables: u = centre + scale z, and t_i = t_1 - exp(u) in the age
    # column (the Jacobian's determinant enters the evidence)
    jac = fr.scale.copy()
    jac[fr.age_col] *= fr.t_first - float(fr.theta_of(zc)[fr.age_col])
    cov = cov_z * np.outer(jac, jac)
    logdet = logdet_z + 2 * float(np.sum(np.log(jac)))
    log_lap = log_post + 0.5 * d * math.log(2 * math.pi) + 0.5 * logdet
    return cov, log_lap


def _profile(logpost: LogPosterior, fr: _Frame, a: np.ndarray, b: np.ndarray, n: int = 9
             ) -> tuple[np.ndarray, np.ndarray]:
    """Profile log posterior over the impact time on ``n`` points strictly between a and b."""
    ji = logpost.space.index("impact_time")
    fracs = np.linspace(0, 1, n + 2)[1:-1]
    vals, tis = [], []
    for s in fracs:
        th = a + s * (b - a)
        u = fr.to_u(th)
        obj = _Objective(logpost, fr, fixed={ji: float(u[ji])})
        z0 = fr.z_of(th)[obj.free]
        z, f = _optimise(obj, z0, fr.zbounds(obj.free), maxiter=200)
        vals.append(-f)
        tis.append(th[ji])
    return np.array(tis), np.array(vals)


def _cluster(cands: list[Mode], logpost: LogPosterior, fr: _Frame,
             settings: SamplerSettings) -> list[Mode]:
    """Merge optima into impact-time modes; assign each mode an impact-time interval."""
    ji = logpost.space.index("impact_time")
    modes: list[Mode] = []
    for c in cands:  # best first
        same = False
        for m in modes:
            # the same optimum found twice: within 3 sd of the NARROWER of the two (with the
            # sum, a broad mode would swallow a narrow one beside it unchecked; whether two
            # distinct optima are one mode is the valley test's job, below)
            dt = abs(c.theta[ji] - m.theta[ji])
            sd = min(math.sqrt(max(m.cov[ji, ji], 0.0)), math.sqrt(max(c.cov[ji, ji], 0.0)))
            if dt <= 3 * sd:
                same = True
                break
        if not same:
            modes.append(c)
    modes.sort(key=lambda m: m.theta[ji])
    # valleys between neighbours in impact time
    k = 0
    while k < len(modes) - 1:
        a, b = modes[k], modes[k + 1]
        tis, vals = _profile(logpost, fr, a.theta, b.theta)
        i = int(np.argmin(vals))
        if vals[i] > min(a.log_post, b.log_post) - settings.valley_depth:
            keep = a if a.log_post >= b.log_post else b
            merged = Mode(keep.theta, keep.log_post, keep.cov,
                          float(np.logaddexp(a.log_laplace, b.log_laplace)),
                          (a.impact_range[0], b.impact_range[1]))
            modes[k: k + 2] = [merged]
            continue
        a.impact_range = (a.impact_range[0], float(tis[i]))
        b.impact_range = (float(tis[i]), b.impact_range[1])
        k += 1
    modes[0].impact_range = (-np.inf, modes[0].impact_range[1])
    modes[-1].impact_range = (modes[-1].impact_range[0], np.inf)
    return modes


# --------------------------------------------------------------------------------------
# Evidence of each mode
# --------------------------------------------------------------------------------------


def mode_log_evidence(logpost: LogPosterior, samples: np.ndarray, n: int,
                      rng: np.random.Generator, df: float = 4.0) -> tuple[float, float]:
    """Importance-sampling estimate of ``ln Z`` of a (restricted) posterior.

    The proposal is a multivariate Student-t (``df`` degrees of freedom) with the mean and
    1.5^2 times the covariance of ``samples`` (heavier tails and wider than the posterior, so
    the weights stay bounded); ``ln Z = ln mean(p/q)``.

    Returns
    -------
    log_z, log_z_err : float
        The estimate and its standard error (delta method, ``sd(w) / (sqrt(n) mean(w))``).
    """
    samples = np.asarray(samples, dtype=float)
    d = samples.shape[1]
    mean = samples.mean(axis=0)
    # scale each coordinate first: widths can differ by many orders of magnitude (a tightly
    # constrained delta next to a broad impact time), which defeats generic PSD tolerances
    sd = samples.std(axis=0)
    sd[~(sd > 0)] = 1.0
    corr = np.atleast_2d(np.cov(samples / sd, rowvar=False)) * 1.5**2
    corr += np.eye(d) * 1e-10
    shape = corr * (df - 2) / df
    chol = np.linalg.cholesky(shape)
    logdet = 2 * float(np.sum(np.log(np.diag(chol)))) + 2 * float(np.sum(np.log(sd)))
    g = rng.standard_normal((n, d)) @ chol.T
    w_chi = rng.chisquare(df, size=n) / df
    x = mean + (g / np.sqrt(w_chi)[:, None]) * sd
    y = np.linalg.solve(chol, ((x - mean) / sd).T).T
    maha = np.sum(y * y, axis=1)
    logq = (gammaln((df + d) / 2) - gammaln(df / 2) - 0.5 * d * math.log(df * math.pi)
            - 0.5 * logdet - 0.5 * (df + d) * np.log1p(maha / df))
    logw = logpost.log_prob(x) - logq
    logw = np.where(np.isfinite(logw), logw, -np.inf)
    log_z = float(logsumexp(logw) - math.log(n))
    w = np.exp(logw - np.max(logw))
    rel = float(np.std(w) / (math.sqrt(n) * np.mean(w))) if np.mean(w) > 0 else math.inf
    return log_z, rel


__all__ = ["Mode", "find_modes", "mode_log_evidence"]
