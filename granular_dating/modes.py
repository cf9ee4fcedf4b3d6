"""Mode finding of a dating fit: multi-start optimisation, clustering by impact time, evidence.

Data from a short window can fit two impact times (``docs/dating.md``); this module finds
every mode before any sampling: prior draws -> bounded L-BFGS-B from the best ones -> optima
merged into impact-time modes unless the profile posterior between them has a valley ->
each mode's Laplace evidence; after sampling, :func:`mode_log_evidence` weighs the modes by
importance sampling.  Used by :mod:`granular_dating.sampling`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .convergence import json_float as _json_float
from .likelihood import LogPosterior
from .validation import InputError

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
            "impact_range": [_json_float(x) for x in self.impact_range],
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
            impact_range=tuple(float(x) for x in d["impact_range"]),
            sampled=bool(d["sampled"]),
        )


class _Objective:
    """``-log posterior`` in standardised variables ``z = (theta - centre) / scale``.

    Non-finite values become a large finite penalty so that line searches stay well defined.
    Gradients by central differences, all ``2 d`` points evaluated in one vectorised call.
    """

    PENALTY = 1e12

    def __init__(self, logpost: LogPosterior, centre: np.ndarray, scale: np.ndarray,
                 fixed: dict[int, float] | None = None) -> None:
        self.logpost = logpost
        self.centre = centre
        self.scale = scale
        self.fixed = dict(fixed or {})
        d = centre.size
        self.free = np.array([j for j in range(d) if j not in self.fixed], dtype=int)
        self.nfev = 0

    def theta(self, z: np.ndarray) -> np.ndarray:
        z = np.atleast_2d(z)
        th = np.empty((z.shape[0], self.centre.size))
        th[:, self.free] = self.centre[self.free] + z * self.scale[self.free]
        for j, v in self.fixed.items():
            th[:, j] = v
        return th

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

    def hessian(self, z: np.ndarray, step: float = 1e-3) -> np.ndarray:
        """Central-difference Hessian (one vectorised evaluation of all points)."""
        k = z.size
        e = np.eye(k) * step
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
                hess[i, j] = hess[j, i] = (fpp - fpm - fmp + fmm) / (4 * step * step)
        return hess


def _optimise(obj: _Objective, z0: np.ndarray, bounds: list[tuple[float, float]],
              maxiter: int = 300) -> tuple[np.ndarray, float]:
    from scipy.optimize import minimize

    res = minimize(obj.fun_and_grad, z0, jac=True, method="L-BFGS-B", bounds=bounds,
                   options={"maxiter": maxiter})
    return np.asarray(res.x, dtype=float), float(res.fun)


@dataclass
class _Frame:
    """Standardisation of the sampling variables and the optimiser's bounds."""

    centre: np.ndarray
    scale: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    def zbounds(self, free: np.ndarray) -> list[tuple[float | None, float | None]]:
        out = []
        for j in free:
            lo = (self.lower[j] - self.centre[j]) / self.scale[j]
            hi = (self.upper[j] - self.centre[j]) / self.scale[j]
            out.append((lo if np.isfinite(lo) else None, hi if np.isfinite(hi) else None))
        return out


def _frame(logpost: LogPosterior) -> _Frame:
    space = logpost.space
    q = space.prior_quantiles(np.array([0.05, 0.5, 0.95]))
    centre = q[1].copy()
    scale = np.abs(q[2] - q[0])
    scale[~np.isfinite(scale) | (scale <= 0)] = 1.0
    b = np.array(space.bounds(), dtype=float)
    lower, upper = b[:, 0].copy(), b[:, 1].copy()
    j = space.index("impact_time")
    lo, hi = logpost.impact_range
    upper[j] = min(upper[j], logpost.data.time[0], hi)
    lower[j] = max(lower[j], lo)
    k = space.index("delta")
    dlo, dhi = logpost.delta_range
    with np.errstate(divide="ignore"):
        lower[k] = max(lower[k], np.log(dlo) if dlo > 0 else -np.inf)
        upper[k] = min(upper[k], np.log(dhi))
    # keep strictly inside open bounds
    width = upper - lower
    pad = np.where(np.isfinite(width), 1e-9 * width, 0.0)
    return _Frame(centre, scale, lower + pad, upper - pad)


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
    t1 = float(logpost.data.time[0])
    lo_ti = fr.lower[ji] if np.isfinite(fr.lower[ji]) else t1 - 1e3 * max(
        float(np.ptp(logpost.data.time)), 1.0)
    span = t1 - lo_ti
    window = float(np.ptp(logpost.data.time)) or span
    half = settings.n_prior_draws // 2
    ages = np.exp(rng.uniform(np.log(min(1e-3 * window, 1e-3 * span)), np.log(span), half))
    draws[:half, ji] = t1 - ages
    draws = np.clip(draws, fr.lower, fr.upper)
    lp = logpost.log_prob(draws)
    finite = np.isfinite(lp)
    if not np.any(finite):
        raise InputError("no prior draw has a finite posterior density: check the priors "
                         "against the data (impact time before the first epoch, delta range)")
    draws, lp = draws[finite], lp[finite]
    starts = _choose_starts(draws, lp, ji, logpost.data.time[0], settings.n_starts)
    obj = _Objective(logpost, fr.centre, fr.scale)
    zb = fr.zbounds(obj.free)
    optima = []
    for th in starts:
        z0 = (th - fr.centre) / fr.scale
        z, f = _optimise(obj, z0, zb)
        if f < _Objective.PENALTY:
            optima.append((fr.centre + z * fr.scale, -f))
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


def _laplace(obj: _Objective, theta: np.ndarray, log_post: float, fr: _Frame
             ) -> tuple[np.ndarray, float]:
    """Laplace covariance (sampling variables) and log evidence at an optimum.

    The Hessian is taken at the optimum moved inside the optimiser's bounds by two
    difference steps (an optimum on a prior bound has no two-sided curvature there).  Where
    the Hessian is not positive definite the width in each direction falls back to the
    curvature of that coordinate alone, or to a hundredth of the prior width.
    """
    step = 1e-4
    z = (theta - fr.centre) / fr.scale
    lo = (fr.lower - fr.centre) / fr.scale
    hi = (fr.upper - fr.centre) / fr.scale
    zc = np.clip(z, np.where(np.isfinite(lo), lo + 2 * step, -np.inf),
                 np.where(np.isfinite(hi), hi - 2 * step, np.inf))
    d = theta.size
    hz = obj.hessian(zc, step=step)
    ok = np.all(np.isfinite(hz)) and np.max(np.abs(hz)) < 0.1 * _Objective.PENALTY
    if ok:
        w, v = np.linalg.eigh(0.5 * (hz + hz.T))
        ok = bool(w.min() > 0)
    if ok:
        cov_z = (v / w) @ v.T
        logdet_z = -float(np.sum(np.log(w)))
    else:
        diag = np.diag(hz) if np.all(np.isfinite(hz)) else np.full(d, np.nan)
        good = np.isfinite(diag) & (diag > 0) & (diag < 0.1 * _Objective.PENALTY)
        w = np.where(good, diag, 1e4)  # width 1e-2 of the prior's 90 % range
        cov_z = np.diag(1.0 / w)
        logdet_z = -float(np.sum(np.log(w)))
    cov = cov_z * np.outer(fr.scale, fr.scale)
    logdet = logdet_z + 2 * float(np.sum(np.log(fr.scale)))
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
        obj = _Objective(logpost, fr.centre, fr.scale, fixed={ji: th[ji]})
        z0 = ((th - fr.centre) / fr.scale)[obj.free]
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
                          float(np.logaddexp(a.log_laplace, b.log_laplace)))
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
    from scipy.special import gammaln, logsumexp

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
