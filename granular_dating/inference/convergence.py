"""Convergence of an emcee ensemble: autocorrelation time, burn-in, R-hat, ESS, stuck walkers.

The stopping rule of a fit (``docs/dating.md``): more than ``n_tau`` autocorrelation times,
the estimate stable to ``tau_rtol``, rank-normalised split R-hat below ``rhat_max`` and bulk
ESS at least ``ess_min`` for every sampled parameter, no kept draw more than
:data:`LP_GAP_MAX` nats below the best kept draw, and no walker whose kept median lies
outside the pooled distribution (:data:`CHAIN_MEDIAN_Z`).  During the run, walkers whose
log probability stays far below the ensemble's are re-seeded (:func:`stuck_walkers`) and
everything before the last re-seeding is discarded.  Used by
:mod:`granular_dating.inference.sampling`. """

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.fft
from scipy.special import ndtri

from ..base.cache import json_float

if TYPE_CHECKING:
    from .settings import SamplerSettings

#: A kept draw more than this many nats below the best kept draw fails the verdict.  For a
#: posterior of d <= 5 sampled dimensions, ``ln p_max - ln p`` is about ``chi2_d / 2``: 40
#: nats is ``chi2_5 = 80``, reached with probability 1e-15 - never by a draw of the posterior.
LP_GAP_MAX: float = 40.0

#: A walker's kept median whose normal score in the pooled kept draws (``Phi^-1`` of the
#: fraction of pooled draws below it) exceeds this in magnitude fails the verdict: the median
#: lies outside the pooled central 99 % interval.  A converged walker has at least
#: ``n_tau / 2`` (25) effective draws after the burn-in, so its median's normal score has a
#: standard deviation of about ``sqrt(pi / 2) / sqrt(25) = 0.25``: 2.576 is 10 of them.
CHAIN_MEDIAN_Z: float = 2.576

#: Tail probability that defines a stuck walker (:func:`stuck_threshold`).
STUCK_TAIL: float = 1e-9

#: A mode whose probability is below this does not decide the fit's verdict (its own
#: diagnostics are still reported): it moves any reported quantile by less than this
#: probability.
VERDICT_WEIGHT: float = 0.01


def fit_converged(diagnostics: list[Diagnostics], weights: Any = None) -> bool:
    """The fit's verdict: every sampled mode of probability >= :data:`VERDICT_WEIGHT` converged
    (every mode, without ``weights``)."""
    if weights is None:
        weights = np.ones(len(diagnostics))
    return all(d.converged for d, w in zip(diagnostics, weights, strict=True)
               if not float(w) < VERDICT_WEIGHT)


# --------------------------------------------------------------------------------------
# Convergence
# --------------------------------------------------------------------------------------


@dataclass
class Diagnostics:
    """Convergence of one ensemble after ``steps`` steps.

    Attributes
    ----------
    steps : int
        Chain length.
    tau : ndarray (d,)
        Integrated autocorrelation time per sampled parameter (steps).
    tau_change : float
        Largest relative change of ``tau`` since the previous check (inf on the first).
    discard : int
        Burn-in discarded.
    rhat, ess_bulk : ndarray (d,)
        Rank-normalised split R-hat and bulk ESS (walkers as chains) after the burn-in.
    ess_tau : ndarray (d,)
        ``nwalkers * (steps - discard) / tau``, the ensemble ESS.
    converged : bool
        Every criterion met.
    reasons : list of str
        The criteria not met.
    """

    steps: int
    tau: np.ndarray
    tau_change: float
    discard: int
    rhat: np.ndarray
    ess_bulk: np.ndarray
    ess_tau: np.ndarray
    converged: bool
    reasons: list[str] = field(default_factory=list)
    start: int = 0
    repaired: int = 0
    lp_gap: np.ndarray = field(default_factory=lambda: np.zeros(0))
    n_below: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    median_z: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    note: str = ""

    def to_json(self) -> dict[str, Any]:
        """JSON-friendly dict."""
        return {
            "steps": self.steps,
            "tau": self.tau.tolist(),
            "tau_change": json_float(self.tau_change, infinities=True),
            "discard": self.discard,
            "r_hat": self.rhat.tolist(),
            "ess_bulk": self.ess_bulk.tolist(),
            "ess_tau": self.ess_tau.tolist(),
            "converged": self.converged,
            "unmet": list(self.reasons),
            "repaired_walkers": int(self.repaired),
            "last_repair_step": int(self.start),
            **({"note": self.note} if self.note else {}),
        }

    def to_dict(self) -> dict[str, Any]:
        """The per-chain verdict for ``summary.json["convergence"]`` (walkers are chains).

        ``lp_gap_max``: largest ``ln p`` of the best kept draw minus that of a kept draw;
        ``n_draws_below``: kept draws more than :data:`LP_GAP_MAX` nats below the best;
        ``chains``: per walker, its largest gap, its draws below, and the normal score of its
        kept median in the pooled draws, per sampled parameter (NaN where not computed).
        """
        z = self.median_z
        chains = []
        for w in range(self.lp_gap.size):
            chains.append({
                "chain": w,
                "lp_gap": json_float(self.lp_gap[w], infinities=True),
                "n_draws_below": int(self.n_below[w]),
                "median_z": [json_float(v) for v in z[w]]
                if z.shape[0] > w else [],
            })
        finite_z = z[np.isfinite(z)] if z.size else z
        return {
            "converged": bool(self.converged),
            "steps": int(self.steps),
            "discard": int(self.discard),
            "repaired_walkers": int(self.repaired),
            "last_repair_step": int(self.start),
            "lp_gap_max": (json_float(np.max(self.lp_gap), infinities=True)
                           if self.lp_gap.size else None),
            "n_draws_below": int(np.sum(self.n_below)),
            "max_abs_median_z": float(np.max(np.abs(finite_z))) if finite_z.size else None,
            "unmet": list(self.reasons),
            **({"note": self.note} if self.note else {}),
            "chains": chains,
        }


def autocorr_time(chain: np.ndarray, c: float = 5.0) -> np.ndarray:
    """Integrated autocorrelation time per parameter of an ensemble chain (steps, W, d).

    The estimator of ``emcee.autocorr.integrated_time`` (Goodman & Weare 2010; the
    autocorrelation function averaged over walkers, Sokal's automatic window with ``c = 5``),
    computed with one FFT over all walkers and parameters instead of one per walker, and one
    inverse FFT per parameter (``tests/test_convergence.py`` checks it equals emcee's to
    rounding).
    """
    steps, walkers, ndim = chain.shape
    if steps < 4:
        return np.full(ndim, np.inf)
    x = np.moveaxis(np.asarray(chain, dtype=float), 0, -1)  # (W, d, steps)
    x = x - x.mean(axis=-1, keepdims=True)
    # zero padding to >= 2 steps - 1 (no circular wrap), a fast FFT length (2-3x cheaper than
    # the next power of two that emcee uses; the correlation at lags < steps is the same)
    n = scipy.fft.next_fast_len(2 * steps - 1, real=True)
    f = scipy.fft.rfft(x, n=n, axis=-1)
    # each walker's autocorrelation normalised by its lag-0 value (sum x^2), averaged over
    # walkers: by linearity one inverse FFT of the averaged normalised power per parameter
    lag0 = np.sum(x * x, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        power = np.mean((f.real**2 + f.imag**2) / lag0, axis=0)  # (d, n // 2 + 1)
    mean_acf = scipy.fft.irfft(power, n=n, axis=-1)[..., :steps]  # (d, steps)
    taus = 2.0 * np.cumsum(mean_acf, axis=-1) - 1.0
    out = np.empty(ndim)
    m = np.arange(steps)
    for k in range(ndim):
        ok = m >= c * taus[k]
        window = int(np.argmax(ok)) if ok.any() else steps - 1
        out[k] = taus[k, window]
    return out


def burn_in(steps: int, tau: np.ndarray) -> int:
    """Steps discarded as burn-in: ``max(2 tau_max, steps / 10)``, at most half the chain."""
    t = float(np.max(tau)) if np.all(np.isfinite(tau)) else steps / 2
    return int(min(steps // 2, max(math.ceil(2 * t), steps // 10)))


def _average_ranks(x: np.ndarray) -> np.ndarray:
    """Ranks 1..n of a 1-D array, ties given their average rank (as ``scipy.stats.rankdata``).

    One sort; the averages are half-integers, so the result equals scipy's exactly.
    """
    order = np.argsort(x)
    xs = x[order]
    start = np.flatnonzero(np.concatenate(([True], xs[1:] != xs[:-1])))
    end = np.append(start[1:], x.size)
    ranks = np.empty(x.size)
    ranks[order] = np.repeat(0.5 * (start + 1 + end), end - start)
    return ranks


def rhat_bulk(post: np.ndarray) -> np.ndarray:
    """Rank-normalised split R-hat of the bulk, per parameter, of ``post`` (W, draws, d).

    Vehtari et al. (2021, Bayesian Analysis 16, 667; the Blom offsets 3/8, 1/4), as
    ``arviz_stats.rhat(method="z_scale")`` (equal to rounding, ``tests/test_convergence.py``):
    each chain split in halves, the pooled draws replaced by ``Phi^-1((r - 3/8) / (S + 1/4))``
    of their ranks.  The full rank R-hat is ``max(bulk, tail)``, so a bulk value at or above
    the threshold already fails the rule; :func:`diagnose` uses this to skip the rest.
    """
    w, n, d = post.shape
    half = n // 2
    out = np.empty(d)
    for k in range(d):
        split = np.concatenate((post[:, :half, k], post[:, n - half:, k]), axis=0)
        z = ndtri((_average_ranks(split.ravel()) - 0.375) / (split.size + 0.25))
        z = z.reshape(split.shape)
        between = half * np.var(np.mean(z, axis=1), ddof=1)
        within = np.mean(np.var(z, axis=1, ddof=1))
        out[k] = np.sqrt((between / within + half - 1) / half)
    return out


def stuck_threshold(ndim: int) -> float:
    """Nats below the ensemble's median log probability that make a walker stuck.

    ``chi2_d.isf(STUCK_TAIL) / 2``: a draw of a d-dimensional Gaussian posterior is that far
    below the peak with probability 1e-9 (20.9 nats for d = 3, 22.7 for d = 4); a walker
    whose *best* value over a whole check interval stays that far below the ensemble's
    median is not exploring the posterior.
    """
    from scipy.stats import chi2  # deferred: scipy.stats, 3.4 s, needed only by a fit

    return 0.5 * float(chi2.isf(STUCK_TAIL, max(int(ndim), 1)))


def stuck_walkers(log_prob: np.ndarray, ndim: int) -> np.ndarray:
    """Indices of the walkers stuck over a window of log probabilities ``(steps, W)``.

    A walker is stuck when its largest log probability in the window is more than
    :func:`stuck_threshold` nats below the median of all the window's values.
    """
    lp = np.asarray(log_prob, dtype=float)
    if lp.size == 0:
        return np.zeros(0, dtype=int)
    finite = lp[np.isfinite(lp)]
    if finite.size == 0:
        return np.zeros(0, dtype=int)
    ref = float(np.median(finite))
    best = np.max(np.where(np.isfinite(lp), lp, -np.inf), axis=0)
    return np.flatnonzero(best < ref - stuck_threshold(ndim))


def median_scores(post: np.ndarray) -> np.ndarray:
    """Normal score of every chain's median in the pooled draws, ``post (W, n, d)`` -> (W, d).

    ``Phi^-1`` of the fraction of pooled draws below the chain's median (ties counted half),
    clipped to the pooled sample's range of scores: a robust z that a chain stuck away from
    the bulk cannot hide from (no variance is estimated).
    """
    w, n, d = post.shape
    out = np.empty((w, d))
    m = w * n
    for k in range(d):
        pooled = np.sort(post[:, :, k].ravel())
        med = np.median(post[:, :, k], axis=1)
        below = np.searchsorted(pooled, med, side="left")
        upto = np.searchsorted(pooled, med, side="right")
        frac = (0.5 * (below + upto) + 0.5) / (m + 1)
        out[:, k] = ndtri(frac)
    return out


def _lp_gaps(lp_kept: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per walker: largest gap below the best kept draw, and draws more than LP_GAP_MAX below."""
    if lp_kept.size == 0:
        nw = lp_kept.shape[1] if lp_kept.ndim == 2 else 0
        return np.zeros(nw), np.zeros(nw, dtype=int)
    best = float(np.max(lp_kept))
    gap = best - lp_kept  # (n, W)
    return np.max(gap, axis=0), np.sum(gap > LP_GAP_MAX, axis=0)


def diagnose(chain: np.ndarray, settings: SamplerSettings, check_every: int | None = None,
             *, full: bool = True, previous: Diagnostics | None = None, start: int = 0,
             log_prob: np.ndarray | None = None, repaired: int = 0) -> Diagnostics:
    """Convergence diagnostics of an ensemble chain ``(steps, W, d)``.

    Only the chain after step ``start`` (the last re-seeding of stuck walkers) is used; the
    burn-in ``discard`` counts from step 0 and is at least ``start``.  The stability of
    ``tau`` is measured against the estimate from the chain truncated ``check_every`` steps
    earlier: recomputed, or taken from ``previous`` (the diagnostics of that truncated chain
    with the same ``start``, whose ``tau`` is the same function of the same draws).
    With ``full=False`` the rank-normalised R-hat, bulk ESS and the chains' median scores (the
    expensive part) are only computed once the autocorrelation criteria hold, and only the
    bulk R-hat (:func:`rhat_bulk`) while it fails; the others are then reported as NaN.
    ``log_prob (steps, W)``, when given, decides the :data:`LP_GAP_MAX` rule.
    """
    import arviz_stats  # deferred: arviz_stats, 8.1 s, only when a chain is diagnosed

    total = chain.shape[0]
    start = int(min(max(start, 0), total))
    chain = chain[start:]
    steps = chain.shape[0]
    check_every = settings.check_every if check_every is None else check_every
    tau = autocorr_time(chain)
    prev_len = steps - check_every
    long_enough = bool(np.all(np.isfinite(tau)) and steps > settings.n_tau * np.max(tau))
    if prev_len >= 4 and np.all(np.isfinite(tau)) and (full or long_enough):
        if (previous is not None and previous.steps == total - check_every
                and previous.start == start):
            tau_prev = previous.tau
        else:
            tau_prev = autocorr_time(chain[:prev_len])
        change = float(np.max(np.abs(tau - tau_prev) / tau))
    else:
        change = math.inf
    discard = burn_in(steps, tau)
    post = np.swapaxes(chain[discard:], 0, 1)  # (W, draws, d)
    nw, nd = chain.shape[1], chain.shape[2]
    tau_ok = bool(np.all(np.isfinite(tau)) and steps > settings.n_tau * np.max(tau)
                  and change < settings.tau_rtol)
    bulk_fails = False
    if not full and tau_ok and post.shape[1] >= 4:
        bulk = rhat_bulk(post)
        bulk_fails = not bool(np.all(bulk < settings.rhat_max))
    median_z = np.full((nw, nd), np.nan)
    if not full and not tau_ok:
        rhat = np.full(nd, np.nan)
        ess = np.full(nd, np.nan)
    elif bulk_fails:  # the rank R-hat (>= the bulk one) fails: tail and ESS are not needed
        rhat = bulk
        ess = np.full(nd, np.nan)
    elif post.shape[1] >= 4:
        rhat = np.asarray(arviz_stats.rhat(post, chain_axis=0, draw_axis=1), dtype=float)
        ess = np.asarray(arviz_stats.ess(post, chain_axis=0, draw_axis=1), dtype=float)
        median_z = median_scores(post)
    else:
        rhat = np.full(nd, np.inf)
        ess = np.zeros(nd)
    with np.errstate(divide="ignore"):
        ess_tau = nw * (steps - discard) / tau
    if log_prob is not None:
        lp_gap, n_below = _lp_gaps(np.asarray(log_prob, dtype=float)[start + discard:])
    else:
        lp_gap, n_below = np.zeros(nw), np.zeros(nw, dtype=int)
    reasons = []
    if not (np.all(np.isfinite(tau)) and steps > settings.n_tau * np.max(tau)):
        reasons.append(f"chain shorter than {settings.n_tau:g} autocorrelation times "
                       f"(steps {steps} after the last re-seeding, tau_max {np.max(tau):.3g})")
    if not change < settings.tau_rtol:
        reasons.append(f"autocorrelation time not stable to {settings.tau_rtol:g} "
                       f"(change {change:.3g})")
    if np.all(np.isnan(rhat)) and not tau_ok:
        reasons.append("R-hat and ESS not computed before the autocorrelation criteria hold")
    else:
        if not np.all(rhat < settings.rhat_max):
            reasons.append(f"R-hat {np.max(rhat):.4f} >= {settings.rhat_max:g}"
                           + (" (bulk; ESS not computed)" if bulk_fails else ""))
        if not bulk_fails:
            ess_min = np.minimum(ess, ess_tau)
            if not np.all(ess_min >= settings.ess_min):
                reasons.append(f"bulk ESS {np.min(ess_min):.0f} < {settings.ess_min:g}")
    if np.any(n_below > 0):
        bad = np.flatnonzero(n_below > 0)
        reasons.append(f"{int(np.sum(n_below))} kept draws more than {LP_GAP_MAX:g} nats below "
                       f"the best kept draw (chains {', '.join(str(int(c)) for c in bad[:8])}"
                       f"{', ...' if bad.size > 8 else ''})")
    far = np.abs(median_z) > CHAIN_MEDIAN_Z
    if np.any(far):
        w, k = np.unravel_index(int(np.nanargmax(np.abs(median_z))), median_z.shape)
        reasons.append(f"{int(np.sum(np.any(far, axis=1)))} chain(s) with a kept median outside "
                       f"the pooled central 99 % (chain {int(w)}, parameter {int(k)}: normal "
                       f"score {median_z[w, k]:.2f})")
    return Diagnostics(total, tau, change, start + discard, rhat, ess, ess_tau, not reasons,
                       reasons, start=start, repaired=int(repaired), lp_gap=lp_gap,
                       n_below=n_below, median_z=median_z)


def summary_block(diagnostics: list[Diagnostics], settings: SamplerSettings,
                  warnings: list[str], weights: Any = None) -> dict[str, Any]:
    """``summary.json["convergence"]``: the verdict, its criteria and per-mode, per-chain numbers.

    Parameters
    ----------
    diagnostics : list of Diagnostics
        One per sampled mode.
    settings : SamplerSettings
        The thresholds.
    warnings : list of str
        Sampler warnings of the fit.
    weights : array, optional
        The modes' probabilities (modes below :data:`VERDICT_WEIGHT` do not decide).
    """
    return {
        "converged": fit_converged(diagnostics, weights),
        "warnings": list(warnings),
        "repaired_walkers": int(sum(d.repaired for d in diagnostics)),
        "criteria": {
            "n_tau": settings.n_tau, "tau_rtol": settings.tau_rtol,
            "rhat_max": settings.rhat_max, "ess_min": settings.ess_min,
            "max_steps": settings.max_steps, "lp_gap_max": LP_GAP_MAX,
            "chain_median_z": CHAIN_MEDIAN_Z, "verdict_weight": VERDICT_WEIGHT,
        },
        "modes": [d.to_dict() for d in diagnostics],
    }


__all__ = ["CHAIN_MEDIAN_Z", "LP_GAP_MAX", "VERDICT_WEIGHT", "Diagnostics", "autocorr_time",
           "burn_in", "diagnose", "fit_converged", "median_scores", "rhat_bulk",
           "stuck_threshold", "stuck_walkers", "summary_block"]
