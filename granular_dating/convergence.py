"""Convergence of an emcee ensemble: autocorrelation time, burn-in, R-hat and bulk ESS.

The stopping rule of a fit (``docs/dating.md``): more than ``n_tau`` autocorrelation times,
the estimate stable to ``tau_rtol``, rank-normalised split R-hat below ``rhat_max`` and bulk
ESS at least ``ess_min`` for every sampled parameter.  Used by :mod:`granular_dating.sampling`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.fft
from scipy.special import ndtri

if TYPE_CHECKING:
    from .settings import SamplerSettings


# --------------------------------------------------------------------------------------
# Convergence
# --------------------------------------------------------------------------------------


def json_float(x: float) -> float | str:
    """A float for JSON: infinities as the strings ``"inf"``/``"-inf"``."""
    x = float(x)
    return x if math.isfinite(x) else ("inf" if x > 0 else "-inf")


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

    def to_json(self) -> dict[str, Any]:
        """JSON-friendly dict."""
        return {
            "steps": self.steps,
            "tau": self.tau.tolist(),
            "tau_change": json_float(self.tau_change),
            "discard": self.discard,
            "r_hat": self.rhat.tolist(),
            "ess_bulk": self.ess_bulk.tolist(),
            "ess_tau": self.ess_tau.tolist(),
            "converged": self.converged,
            "unmet": list(self.reasons),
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


def diagnose(chain: np.ndarray, settings: SamplerSettings, check_every: int | None = None,
             *, full: bool = True, previous: Diagnostics | None = None) -> Diagnostics:
    """Convergence diagnostics of an ensemble chain ``(steps, W, d)``.

    The stability of ``tau`` is measured against the estimate from the chain truncated
    ``check_every`` steps earlier: recomputed, or taken from ``previous`` (the diagnostics of
    that truncated chain, whose ``tau`` is the same function of the same draws).
    With ``full=False`` the rank-normalised R-hat and bulk ESS (the expensive part) are only
    computed once the autocorrelation criteria hold, and only the bulk R-hat
    (:func:`rhat_bulk`) while it fails; the others are then reported as NaN.
    """
    import arviz_stats

    steps = chain.shape[0]
    check_every = settings.check_every if check_every is None else check_every
    tau = autocorr_time(chain)
    prev_len = steps - check_every
    long_enough = bool(np.all(np.isfinite(tau)) and steps > settings.n_tau * np.max(tau))
    if prev_len >= 4 and np.all(np.isfinite(tau)) and (full or long_enough):
        if previous is not None and previous.steps == prev_len:
            tau_prev = previous.tau
        else:
            tau_prev = autocorr_time(chain[:prev_len])
        change = float(np.max(np.abs(tau - tau_prev) / tau))
    else:
        change = math.inf
    discard = burn_in(steps, tau)
    post = np.swapaxes(chain[discard:], 0, 1)  # (W, draws, d)
    tau_ok = bool(np.all(np.isfinite(tau)) and steps > settings.n_tau * np.max(tau)
                  and change < settings.tau_rtol)
    bulk_fails = False
    if not full and tau_ok and post.shape[1] >= 4:
        bulk = rhat_bulk(post)
        bulk_fails = not bool(np.all(bulk < settings.rhat_max))
    if not full and not tau_ok:
        rhat = np.full(chain.shape[2], np.nan)
        ess = np.full(chain.shape[2], np.nan)
    elif bulk_fails:  # the rank R-hat (>= the bulk one) fails: tail and ESS are not needed
        rhat = bulk
        ess = np.full(chain.shape[2], np.nan)
    elif post.shape[1] >= 4:
        rhat = np.asarray(arviz_stats.rhat(post, chain_axis=0, draw_axis=1), dtype=float)
        ess = np.asarray(arviz_stats.ess(post, chain_axis=0, draw_axis=1), dtype=float)
    else:
        rhat = np.full(chain.shape[2], np.inf)
        ess = np.zeros(chain.shape[2])
    with np.errstate(divide="ignore"):
        ess_tau = chain.shape[1] * (steps - discard) / tau
    reasons = []
    if not (np.all(np.isfinite(tau)) and steps > settings.n_tau * np.max(tau)):
        reasons.append(f"chain shorter than {settings.n_tau:g} autocorrelation times "
                       f"(steps {steps}, tau_max {np.max(tau):.3g})")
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
    return Diagnostics(steps, tau, change, discard, rhat, ess, ess_tau, not reasons, reasons)


__all__ = ["Diagnostics", "autocorr_time", "burn_in", "diagnose", "json_float", "rhat_bulk"]
