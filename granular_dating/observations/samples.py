"""Observations from raw velocity samples of individual grains per epoch.

:func:`from_samples` makes an :class:`~granular_dating.observations.data.Observations` from
full 3-D vectors, line-of-sight components or sky-plane (2-D) components; ``T`` and ``a2``
are estimated with their covariance by :func:`estimate_moments`.
Moment relations (docs/theory.md, "Objects and normalisation"; ``c = v / sqrt(2 T)``,
``<c^2> = 3/2``): for
``f = phi (1 + a2 S2)`` in 3-D, ``<c^4> = (15/4)(1 + a2)``, so
``a2 = (3/5) <v^4> / <v^2>^2 - 1``.  A single Cartesian component has ``<c_x^2> = 1/2`` and,
by isotropy (``<c^4> = 5 <c_x^4>``), ``<c_x^4> = (3/4)(1 + a2)``: its kurtosis is
``3 (1 + a2)``, i.e. ``a2`` is a third of the excess kurtosis.  Two components (the sky plane)
give ``<c_perp^4> / <c_perp^2>^2 = 2 (1 + a2)``.  All three are ``a2 = d/(d+2) m4/m2^2 - 1``
with ``d`` the number of components and ``m_k`` the central moments of ``|v|``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import astropy.units as u
import numpy as np

from ..base.validation import InputError, as_unit, check_choice, to_plain
from . import data as _data
from .data import (
    Observations,
)
from .velocities import (  # the synthetic samples and the estimator's exact error, re-exported
    SAMPLE_KINDS,
    _sonine_cov_exact,
    clipped_a2,
    clipped_x_moments,
    sample_velocities,
    sonine_covariance,
    speed_cdf,
)

log = logging.getLogger(__name__)


def _components(samples: Any, kind: str, where: str = "samples") -> np.ndarray:
    """``samples`` as a float array of shape ``(n, d)`` for ``kind``."""
    d = SAMPLE_KINDS[kind]
    shape = getattr(samples, "shape", None)
    if shape:  # an array already: refuse before copying it
        _check_grains(int(shape[0]), where)
    try:
        v = np.array(samples, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{where} must be an array of velocities (numbers)") from None
    if v.ndim:
        _check_grains(int(v.shape[0]), where)
    if d == 1 and v.ndim == 2 and v.shape[1] == 1:
        v = v[:, 0]
    if d == 1:
        if v.ndim != 1:
            raise InputError(f"{where}: line-of-sight samples must have shape (n,), got "
                             f"{v.shape}")
        v = v[:, None]
    elif v.ndim != 2 or v.shape[1] != d:
        raise InputError(f"{where}: kind={kind!r} samples must have shape (n, {d}), got "
                         f"{v.shape}")
    if not np.all(np.isfinite(v)):
        raise InputError(f"{where} must be finite numbers (found NaN or infinity)")
    if v.shape[0] < _data.MIN_SAMPLES:
        raise InputError(f"{where}: need at least {_data.MIN_SAMPLES} grains per epoch, got "
                         f"{v.shape[0]}")
    return v


def _check_grains(n: int, where: str) -> None:
    """Refuse an epoch of ``n`` grains outside ``[MIN_SAMPLES, MAX_SAMPLES_PER_EPOCH]``."""
    if n > _data.MAX_SAMPLES_PER_EPOCH:
        raise InputError(f"{where}: {n} grains; the number of grains per epoch must be in "
                         f"[{_data.MIN_SAMPLES}, {_data.MAX_SAMPLES_PER_EPOCH}] "
                         "(MAX_SAMPLES_PER_EPOCH, "
                         "docs/limits.md)")


def _moment_estimates(m2: np.ndarray, m4: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    """(a2, T) from the central moments ``m2 = <|w|^2>``, ``m4 = <|w|^4>`` of d components."""
    return d / (d + 2.0) * m4 / m2**2 - 1.0, m2 / d


class MomentEstimate(NamedTuple):
    """What :func:`estimate_moments` returns: the values in the order of their covariance.

    Attributes
    ----------
    a2 : float
        Sonine coefficient (dimensionless).
    temperature : float
        Granular temperature per unit mass, in (velocity unit)^2.
    cov : numpy.ndarray
        2x2 covariance of ``(a2, temperature)``, in that order (the order of
        :attr:`Observations.cov` and :func:`sonine_covariance`).
    """

    a2: float
    temperature: float
    cov: np.ndarray


def _error_variances(velocity_errors: Any, n: int, d: int, where: str) -> np.ndarray:
    """The velocity errors as the variances ``s^2`` of shape ``(n, d)``: one number for every
    grain and component, one per grain ``(n,)``, or one per grain and component ``(n, d)``."""
    try:
        s = np.array(velocity_errors, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{where}velocity_errors must be numbers (one-sigma errors per "
                         "velocity component)") from None
    if d == 1 and s.shape == (n, 1):
        s = s[:, 0]
    if s.ndim == 0:
        s = np.full((n, d), float(s))
    elif s.shape == (n,):
        s = np.repeat(s[:, None], d, axis=1)
    elif s.shape != (n, d):
        want = "(n,)" if d == 1 else f"(n,) or (n, {d})"
        raise InputError(f"{where}velocity_errors: need one number, or one per grain {want} "
                         f"with n = {n}, got shape {s.shape}")
    if not np.all(np.isfinite(s)) or np.any(s < 0):
        raise InputError(f"{where}velocity_errors must be finite and >= 0")
    return s * s


def _deconvolved_powers(w: np.ndarray, s2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per grain, the unbiased estimates of ``|v|^2`` and ``|v|^4`` from a measured ``w = v +
    e`` with Gaussian errors ``e`` of variances ``s2`` (shape ``(n, d)``, per component),
    independent of ``v``.

    With ``S = sum_k s_k^2``: ``E[|w|^2 | v] = |v|^2 + S`` and ``E[|w|^4 | v] = |v|^4 +
    2 S |v|^2 + 4 sum_k s_k^2 v_k^2 + S^2 + 2 sum_k s_k^4`` (``E[e_k^2] = s_k^2``,
    ``E[e_k^4] = 3 s_k^4``, odd moments 0), hence ``|w|^2 - S`` and ``|w|^4 - 2 S |w|^2 -
    4 sum_k s_k^2 w_k^2 + S^2 + 2 sum_k s_k^4``.
    """
    S = s2.sum(axis=1)
    r2 = np.sum(w * w, axis=1)
    q4 = r2 * r2 - 2.0 * S * r2 - 4.0 * np.sum(s2 * w * w, axis=1) + S * S \
        + 2.0 * np.sum(s2 * s2, axis=1)
    return r2 - S, q4


def _error_sums(w: np.ndarray, s2: np.ndarray, D: np.ndarray, dd: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """What :func:`_deconvolved_powers` subtracts, summed over the grains ``j != i`` with
    their values centred by the delete-one mean (``w_j - D_i``), for every ``i``: the
    delete-one counterpart of the estimator's power sums (exact, O(n))."""
    S = s2.sum(axis=1)
    K = S * S + 2.0 * np.sum(s2 * s2, axis=1)
    r2 = np.sum(w * w, axis=1)
    Q, SW, S_tot = float(S @ r2), S @ w, float(S.sum())
    A, B, C = np.sum(s2 * w * w, axis=0), np.sum(s2 * w, axis=0), s2.sum(axis=0)
    # sum_{j != i} S_j |w_j - D_i|^2 and sum_{j != i} sum_k s_jk^2 (w_jk - D_ik)^2
    t2 = (Q - S * r2) - 2.0 * (D @ SW - S * np.sum(D * w, axis=1)) + (S_tot - S) * dd
    t3 = np.sum((A - s2 * w * w) - 2.0 * D * (B - s2 * w) + D * D * (C - s2), axis=1)
    return S_tot - S, 2.0 * t2 + 4.0 * t3 - (float(K.sum()) - K)


def estimate_moments(
    samples: Any, kind: str = "3d", *, errors: str = "jackknife", velocity_errors: Any = None
) -> MomentEstimate:
    """Estimate ``a2`` and ``T`` of one epoch from raw grain velocities, with covariance.

    The bulk velocity (sample mean of each component) is removed first; with ``w`` the
    velocities relative to it and ``d`` components per grain,
    ``T = <|w|^2> / d`` and ``a2 = d/(d+2) <|w|^4> / <|w|^2>^2 - 1``
    (3-D: ``(3/5) <v^4>/<v^2>^2 - 1``; line of sight: a third of the excess kurtosis).
    The plug-in estimates are bias-corrected to O(1/n) by the delete-one jackknife,
    evaluated exactly in O(n) from power sums (no resampling); the corrected ``T`` equals
    the unbiased variance ``sum |w|^2 / (d (n - 1))``.

    With ``velocity_errors`` (one-sigma Gaussian errors of the measured components,
    independent of the velocities) the moments are deconvolved grain by grain before the
    jackknife: ``|w|^2 - S`` and ``|w|^4 - 2 S |w|^2 - 4 sum_k s_k^2 w_k^2 + S^2 +
    2 sum_k s_k^4`` (``S = sum_k s_k^2``; for equal errors ``s`` in all components:
    ``|w|^2 - d s^2`` and ``|w|^4 - 2(d+2) s^2 |w|^2 + d(d+2) s^4``, in 1-D
    ``w^4 - 6 s^2 w^2 + 3 s^4``) are unbiased for ``|v|^2`` and ``|v|^4`` whatever the
    errors of the other grains (docs/formats.md).  The jackknife covariance then includes
    the errors' own scatter.

    Parameters
    ----------
    samples : array_like
        Velocities of the grains of one epoch in any one unit: shape ``(n, 3)`` for
        ``kind="3d"``, ``(n, 2)`` for ``"2d"`` (two sky-plane components), ``(n,)`` for
        ``"los"`` (line-of-sight components).  ``n >= 10``.
    kind : {"3d", "2d", "los"}
        What the samples are.
    errors : {"jackknife", "sonine"}
        How the covariance is estimated.  ``"jackknife"`` (default): the delete-one
        jackknife covariance, free of assumptions about the distribution's shape.  It is
        driven by the sample's 8th moment, so the error bar of ``a2`` is correlated with
        ``a2`` itself (a low ``a2`` tends to come with a smaller error): pulls computed with
        it have a mean of about -0.1 (3-D) to -0.2 (line of sight) for 1000-4000 grains,
        decaying slowly with ``n`` (measured; ``docs/formats.md``).  ``"sonine"``: the
        delta-method covariance for grains drawn by :func:`sample_velocities` at the
        estimated ``a2`` and ``T``
        (:func:`sonine_covariance`); exact for that family but it fixes the 6th and 8th
        moments by assumption (for ``a2 < 0`` a variance of ``a2`` 1.8 times smaller than a
        Maxwellian's at ``a2 = -0.05``, 3 times at -0.1), so use it only when the shape is
        known; not with ``velocity_errors``.
    velocity_errors : float or array_like, optional
        One-sigma errors of the velocity components, in the unit of ``samples``, ``>= 0``:
        one number for every grain, one per grain (shape ``(n,)``, the same in each
        component) or one per grain and component (the shape of ``samples``).

    Returns
    -------
    MomentEstimate
        ``(a2, temperature, cov)``: ``a2`` (dimensionless), ``T`` per unit mass in
        (velocity unit)^2, and the 2x2 covariance in the order ``[a2, T]`` (the order of
        :attr:`Observations.cov`).

    Raises
    ------
    InputError
        Bad samples or errors; errors whose variance leaves no dispersion (``T <= 0``).

    Notes
    -----
    The estimator's bias and error bars are tested on samples from :func:`sample_velocities`
    (pulls over repeated draws; with injected heteroscedastic errors for the deconvolution).
    Below ~200 grains per epoch the distribution of the kurtosis estimate is visibly skewed,
    so a Gaussian likelihood built from ``cov`` is rough.
    """
    kind = check_choice("kind", kind, tuple(SAMPLE_KINDS))
    errors = check_choice("errors", errors, ("jackknife", "sonine"))
    v = _components(samples, kind)
    n, d = v.shape
    s2 = None if velocity_errors is None else _error_variances(velocity_errors, n, d, "")
    if s2 is not None and errors == "sonine":
        raise InputError("errors='sonine' does not model velocity errors; use "
                         "errors='jackknife' with velocity_errors")
    if n < _data.FEW_SAMPLES:
        log.info("only %d grains in an epoch: the Gaussian error model of a2 is rough", n)
    # centre and scale (the estimates are scale-covariant; scaling keeps power sums O(1))
    w = v - v.mean(axis=0)
    scale = math.sqrt(float(np.mean(np.sum(w * w, axis=1))))
    if not scale > 0:
        raise InputError("samples: all velocities are equal; T and a2 are undefined")
    w = w / scale
    r2 = np.sum(w * w, axis=1)
    P2, P4 = r2.sum(), (r2 * r2).sum()
    M = w.T @ w                    # sum w w^T
    V = (r2[:, None] * w).sum(0)   # sum |w|^2 w
    # delete-one sums, exactly: the mean without grain i moves by D_i = -w_i / (n - 1), and
    # sum_{j != i} |w_j - D_i|^k expands into the power sums above minus grain i's terms
    N = n - 1
    D = -w / N
    dd = np.sum(D * D, axis=1)
    wD = np.sum(w * D, axis=1)
    s2_i = (P2 - r2) + 2 * wD + N * dd
    DMD = np.einsum("ij,jk,ik->i", D, M, D) - wD**2
    s4_i = (
        (P4 - r2 * r2)
        + N * dd * dd
        + 4 * DMD
        + 2 * dd * (P2 - r2)
        - 4 * (D @ V - r2 * wD)
        + 4 * dd * wD
    )
    if s2 is not None:  # the errors' share of every sum (deconvolution)
        s2 = s2 / scale**2
        q2, q4 = _deconvolved_powers(w, s2)
        e2_i, e4_i = _error_sums(w, s2, D, dd)
        measured = P2 / n * scale**2
        P2, P4, s2_i, s4_i = q2.sum(), q4.sum(), s2_i - e2_i, s4_i - e4_i
        if not (P2 > 0 and np.all(s2_i > 0)):
            noise = measured - P2 / n * scale**2
            raise InputError(f"velocity_errors: their variance (on average {noise:.4g} per "
                             f"grain, summed over the components) leaves no dispersion of "
                             f"the velocities <|w|^2> = {measured:.4g}: T and a2 are undefined")
    a2_full, T_full = _moment_estimates(np.array(P2 / n), np.array(P4 / n), d)
    a2_i, T_i = _moment_estimates(s2_i / N, s4_i / N, d)
    theta_i = np.stack([a2_i, T_i], axis=1)
    mean_i = theta_i.mean(axis=0)
    theta = n * np.array([a2_full, T_full]) - N * mean_i
    if errors == "jackknife":
        dev = theta_i - mean_i
        cov = (N / n) * (dev.T @ dev)
    else:
        cov = _sonine_cov_exact(float(theta[0]), float(theta[1]), n, kind)
    theta[1] *= scale**2
    cov[1, :] *= scale**2
    cov[:, 1] *= scale**2
    return MomentEstimate(float(theta[0]), float(theta[1]), cov)


def from_samples(
    times: Any,
    samples: Sequence[Any],
    *,
    kind: str = "3d",
    time_unit: str | u.UnitBase,
    velocity_unit: str | u.UnitBase,
    temperature_unit: str | u.UnitBase | None = None,
    source: str = "",
    errors: str = "jackknife",
    velocity_errors: Any = None,
) -> Observations:
    """Observations from raw velocity samples of individual grains, one array per epoch.

    Parameters
    ----------
    times : array_like or astropy.units.Quantity
        Epochs on the observer's clock (plain numbers are in ``time_unit``); any order,
        no duplicates.
    samples : sequence of array_like
        One array per epoch (same order as ``times``), shape ``(n_i, 3)``, ``(n_i, 2)`` or
        ``(n_i,)`` according to ``kind``, in ``velocity_unit`` (or Quantities).
    kind : {"3d", "2d", "los"}
        Full velocity vectors, two sky-plane components, or line-of-sight components.
    time_unit : str or astropy.units.UnitBase
        Unit of the epochs.
    velocity_unit : str or astropy.units.UnitBase
        Unit of plain-number velocities.
    temperature_unit : str or astropy.units.UnitBase, optional
        Unit of the resulting temperatures; default ``velocity_unit**2``.
    source : str
        Label for messages (e.g. the file the samples came from).
    errors : {"jackknife", "sonine"}
        Error model of :func:`estimate_moments`.
    velocity_errors : array_like or Quantity, optional
        One-sigma Gaussian errors of the measured velocity components (in
        ``velocity_unit`` or Quantities), deconvolved from the moments
        (:func:`estimate_moments`): one number per epoch (an array of shape ``(E,)``), or a
        sequence with one entry per epoch (same order as ``times``), each one number for
        the epoch's grains or an array per grain, shape ``(n_i,)`` (the same in every
        component) or the shape of the epoch's samples (per grain and component).

    Returns
    -------
    Observations
        ``a2``, ``temperature`` and errors at every epoch, with ``cov`` (order ``[a2, T]``)
        from :func:`estimate_moments`; ``n_samples`` and ``sample_kind`` are set without
        ``velocity_errors`` only (:func:`sonine_covariance` does not describe deconvolved
        estimates).
    """
    where = f"{source}: " if source else ""
    kind = check_choice("kind", kind, tuple(SAMPLE_KINDS))
    tu = as_unit(f"{where}time_unit", time_unit, u.s)
    vu = as_unit(f"{where}velocity_unit", velocity_unit, u.m / u.s)
    Tu = as_unit(f"{where}temperature_unit",
                 vu**2 if temperature_unit is None else temperature_unit, u.m**2 / u.s**2)
    t = to_plain(f"{where}times", times, tu)
    if t.ndim != 1 or t.size == 0:
        raise InputError(f"{where}times must be a non-empty 1-D array")
    if t.size > _data.MAX_EPOCHS:
        raise InputError(f"{where}times: {t.size} epochs; the number of epochs must be in "
                         f"[1, {_data.MAX_EPOCHS}] (MAX_EPOCHS, docs/limits.md)")
    if not np.all(np.isfinite(t)):
        raise InputError(f"{where}times must be finite")
    if isinstance(samples, np.ndarray) and samples.dtype != object:
        raise InputError(f"{where}samples must be a list with one array per epoch")
    if len(samples) != t.size:
        raise InputError(f"{where}samples must have one array per epoch: {t.size} times but "
                         f"{len(samples)} arrays")
    order = np.argsort(t, kind="stable")
    if np.any(np.diff(t[order]) == 0):
        k = int(np.flatnonzero(np.diff(t[order]) == 0)[0])
        raise InputError(f"{where}times: duplicate epoch {t[order][k]:g}")
    n = t.size
    epoch_errors = _epoch_errors(velocity_errors, n, vu, where)
    a2 = np.empty(n)
    T = np.empty(n)
    cov = np.empty((n, 2, 2))
    counts = np.empty(n, dtype=np.int64)
    factor = (vu**2).to(Tu)
    for k, i in enumerate(order):
        vi = to_plain(f"{where}samples[{i}]", samples[i], vu)
        try:
            a2_k, T_k, c = estimate_moments(vi, kind, errors=errors,
                                            velocity_errors=epoch_errors[i])
        except InputError as err:
            raise InputError(f"{where}epoch {i} (time {t[i]:g}): {err}") from None
        a2[k], T[k] = a2_k, T_k * factor
        counts[k] = len(vi)
        c = c.copy()
        c[1, :] *= factor
        c[:, 1] *= factor
        cov[k] = c
    return Observations(
        time=t[order],
        a2=a2,
        a2_err=np.sqrt(cov[:, 0, 0]),
        temperature=T,
        temperature_err=np.sqrt(cov[:, 1, 1]),
        time_unit=tu,
        temperature_unit=Tu,
        source=source,
        cov=cov,
        n_samples=counts if velocity_errors is None else None,
        sample_kind=kind if velocity_errors is None else None,
    )


def _epoch_errors(velocity_errors: Any, n_epochs: int, vu: u.UnitBase, where: str
                  ) -> list[Any]:
    """``velocity_errors`` of :func:`from_samples` as one entry per epoch (plain numbers in
    ``vu``; ``None`` each without errors)."""
    if velocity_errors is None:
        return [None] * n_epochs
    if isinstance(velocity_errors, u.Quantity | np.ndarray) and np.ndim(velocity_errors) == 1:
        entries = list(velocity_errors)  # one number per epoch
    elif isinstance(velocity_errors, list | tuple):
        entries = list(velocity_errors)
    else:
        raise InputError(f"{where}velocity_errors must be one number per epoch (shape "
                         f"({n_epochs},)) or a list with one entry per epoch")
    if len(entries) != n_epochs:
        raise InputError(f"{where}velocity_errors must have one entry per epoch: {n_epochs} "
                         f"times but {len(entries)} entries")
    return [to_plain(f"{where}velocity_errors[{i}]", e, vu) for i, e in enumerate(entries)]


__all__ = [
    "from_samples",
    "estimate_moments",
    "MomentEstimate",
    "SAMPLE_KINDS",
    "sample_velocities",
    "sonine_covariance",
    "speed_cdf",
    "clipped_a2",
    "clipped_x_moments",
]
