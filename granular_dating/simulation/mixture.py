"""Direct simulation Monte Carlo of a homogeneous mixture of smooth spheres of K sizes.

The gas is spatially homogeneous (only velocities are simulated) and made of one material:
class ``k`` has radius ``R_k`` (relative to class 0) and mass ``m_k = R_k^3`` (in units of
``m_0``).  It is the monodisperse scheme of :mod:`granular_dating.simulation.monodisperse`
(read its docstring first) with pair classes.

Units and conventions
---------------------
* Velocities in ``sqrt(T0 / m_0)``: a Maxwellian class ``k`` at ``T_k = T0`` has variance
  ``1 / m_k`` per component.  ``T0`` is the reference temperature (an energy; all classes
  start at ``T_k = T0`` unless ``initial_temperatures`` says otherwise).
* Partial temperatures ``T_k = m_k <|v - <v>_k|^2> / 3`` about the class's own mean velocity;
  reported as ``u_k = T_k / T0``.  Sonine coefficients per class,
  ``a2_k = (3/5) <w^4>_k / <w^2>_k^2 - 1`` (and ``a3_k``), ``w = v - <v>_k``.
  The mixture temperature ``T = sum_k x_k T_k`` is reported about the centre-of-mass
  velocity (``u_mix``; conserved exactly by elastic collisions).
* Collision of ``i`` (class ``a``) and ``j`` (class ``b``) along the unit vector ``e`` with
  ``g = v_i - v_j``, ``g_n = g . e > 0``::

      v_i' = v_i - (m_b / (m_a + m_b)) (1 + eps) g_n e,
      v_j' = v_j + (m_a / (m_a + m_b)) (1 + eps) g_n e.

* Pair rate: ``(i, j)`` collides at the rate ``C s_ab |g| / ((N - 1) S)`` with
  ``s_ab = ((R_a + R_b) / 2)^2`` (the hard-sphere cross-section relative to that of two grains
  of class 0), ``C = sqrt(pi)/4`` and ``S`` the normalisation that makes the time unit the
  mixture's mean collision time per grain at ``t = 0``::

      1 / tau_c(0) = sum_ab x_a x_b n pi sigma_ab^2 <|g_ab|>_0,
      <|g_ab|>_0 = sqrt(8 (T_a(0)/m_a + T_b(0)/m_b) / pi),   sigma_ab = R_a + R_b,

  i.e. the mean number of collisions per grain and per unit time at ``t = 0``, averaged over
  all grains (times the pair correlation at contact for a dense gas), equals 1.  For one class
  this is the ``tau_c(0) = 1 / (4 sqrt(pi) g2 sigma^2 n sqrt(T0/m))`` of the monodisperse code.
  In the simulation the number fractions are ``x_a -> N_a / N`` and
  ``x_a x_b -> N_a (N_b - [a == b]) / (N (N - 1))``, so that ``S`` gives exactly one
  collision per grain per unit time on average in the simulated initial state:
  ``S = sum_ab N_a (N_b - [a == b]) C s_ab <|g_ab|>_0 / (N (N - 1))`` (``S = 1`` for ``K = 1``).
* Restitution of a pair: ``eps_ab = eps(x)`` with ``x = A alpha_ab^(2/5) g_n^(1/5)``, where
  ``alpha_ab`` is proportional to ``sqrt(R_eff) / m_eff`` (``R_eff = R_a R_b / (R_a + R_b)``,
  ``m_eff = m_a m_b / (m_a + m_b)``; the viscoelastic constant of a pair of one material).
  ``delta`` is that of class 0 with itself at ``T0``: ``delta = delta_00 =
  A alpha_00^(2/5) (T0/m_0)^(1/10)``, so in the velocity units above
  ``x = delta (alpha_ab / alpha_00)^(2/5) g_n^(1/5)`` (:func:`pair_x_scale`).  The kernel
  looks the restitution up in one table of ``x = delta g^(1/5)`` at the scaled speed
  ``g = c_ab g_n`` with ``c_ab = (alpha_ab / alpha_00)^2``.
* A restitution-law object (``law=``, :mod:`granular_dating.physics.laws`) is a one-scale law
  ``eps = f(v_n / v_c)`` with ``v_c`` the scale of a pair of class-0 grains; a pair ``ab`` has
  ``v_c,ab = v_c (alpha_00 / alpha_ab)^2``, which is the viscoelastic scaling
  (``x_ab ~ alpha_ab^(2/5) v_n^(1/5)`` is ``(v_n / v_c,ab)^(1/5)`` with
  ``v_c,ab ~ alpha_ab^(-2)``).  ``initial_temperature`` is then ``T0 / m_0``, the velocity
  variance per component of class 0 at ``T0`` (m2/s2), and the gas runs at
  ``delta_eff = law.delta(T0 / m_0)`` with ``law.restitution()``, exactly as the monodisperse
  code (same table, scaled speed ``c_ab g_n``).  A constant law is the ``epsilon=`` path.
* ``epsilon`` (constant restitution) is one number for every pair or a symmetric ``(K, K)``
  matrix ``eps_ab`` (Garzó & Dufty's ``alpha_ij``); constant restitution has no pair scaling.

Scheme
------
The Kac master equation of the mixture by thinning of a majorant per pair class.  Grains are
stored class by class.  For every unordered class pair ``p = (a, b)`` (``K (K + 1) / 2`` of
them) the majorant rate is ``Lambda_p = W_p C s_ab g_max,p / ((N - 1) S)`` with ``W_p`` the
number of grain pairs (``N_a N_b``, or ``N_a (N_a - 1) / 2``) and
``g_max,p = vmax_a + vmax_b >= |v_i - v_j|`` (``vmax_a`` the largest speed in class ``a``: a
strict bound, raised at once when a collision makes a grain of the class faster and
recomputed exactly every ``N`` collisions).  A candidate picks ``p`` with probability
``Lambda_p / Lambda`` (``Lambda = sum_p Lambda_p``), a uniform grain pair inside ``p`` and is
accepted with probability ``|g| / g_max,p``; the clock advances by ``1 / Lambda`` per
candidate (Bird's time counter).  Each class pair thus has its own bound on ``|g|``: the small
fast grains do not lower the acceptance of the slow big ones, and the acceptance is the
monodisperse one (``~ 1/4.5``).  The unit vector ``e`` has the hard-sphere density (half-angle
construction) as in the monodisperse kernel.  Bias: none from the scheme (the majorant is a
true bound; no time step); the finite-N bias of the Kac process is ``O(1/N)``.  Momentum is
conserved by every collision; each class starts from an exact Maxwellian sample
(:func:`~granular_dating.simulation.monodisperse.maxwellian_sample`: zero momentum,
``T_k(0)`` and ``a2_k(0) = 0`` exactly).

Expansion
---------
A homologously expanding cloud (``expansion_time=t_e``) is run exactly as in the
monodisperse code: the drag ``dw/dt = -w / (t + t_e)`` acts on every grain alike, so the
collisional clock ``theta = int lambda^4 dt`` and the velocity scale ``lambda = t_e/(t + t_e)``
are the same, the restitution is looked up at the physical normal speed
``lambda(theta) c_ab g_n`` and temperatures are rescaled by ``lambda^2`` at the record times.

Performance: one kernel (numba, :mod:`granular_dating.simulation.mixture_kernel`) for every
law; the candidates are drawn eight ahead and their velocity rows prefetched, and pending ones
are redrawn whenever the majorant changes (so each is a draw from the majorant in force).
``benchmarks/bench_dsmc_mixture.py`` measures the collision rate against the monodisperse
kernel in one run: at ``N = 1e5`` 1.0-1.1 times the monodisperse rate for ``K = 1`` and
0.8-0.9 times for ``K = 2-5``; at ``N = 2e4`` (all velocities in cache) 0.74 and 0.55-0.6
(``docs/mixtures.md``).  Restitution tables are shared by runs of one law and ``delta`` (the
last four are cached).
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from granular_dating.base.validation import InputError, check_array, check_scalar
from granular_dating.kinetics.expansion import check_expansion_time
from granular_dating.simulation import monodisperse as _mono
from granular_dating.simulation.mixture_kernel import _advance_mixture
from granular_dating.simulation.monodisperse import _power_sums

logger = logging.getLogger(__name__)

#: Largest number of size classes.
K_MAX: int = 32

#: Fewest grains of a class (the exact-moment Maxwellian sample needs a few).
MIN_CLASS: int = 16

#: Tolerance on ``sum(fractions) == 1``.
FRACTION_SUM_TOL: float = 1e-9

_MODE_CONSTANT = 0  # the kernel's ``mode``: constant eps per pair class
_MODE_TABLE = 1  # ... or the restitution table
_CHUNK = 20_000_000


# --------------------------------------------------------------------------- pair geometry
def pair_x_scale(radii: Any) -> np.ndarray:
    """``(alpha_ab / alpha_00)^(2/5)``: the pair's ``x = delta * this * g_n^(1/5)``.

    ``alpha_ab`` is proportional to ``sqrt(R_eff) / m_eff`` with ``m ~ R^3`` (one material);
    ``radii`` are relative to class 0 (``radii[0]`` is the unit).  Shape ``(K, K)``.
    """
    r = np.asarray(radii, dtype=float)
    r = r / r[0]
    m = r**3
    r_eff = np.outer(r, r) / np.add.outer(r, r)
    m_eff = np.outer(m, m) / np.add.outer(m, m)
    alpha = np.sqrt(r_eff) / m_eff
    return (alpha / alpha[0, 0]) ** 0.4


def _pair_tables(radii, counts, temps, eps_matrix):
    """Per pair class ``p = (a, b)``, ``a <= b``: the arrays of the kernel, and ``S``."""
    k = radii.size
    m = radii**3
    n = int(counts.sum())
    c = _mono.RATE_CONSTANT
    pa, pb = np.triu_indices(k)
    s_ab = ((radii[pa] + radii[pb]) / 2.0) ** 2
    mean_g = 2.0 * math.sqrt(2.0 / math.pi) * np.sqrt(temps[pa] / m[pa] + temps[pb] / m[pb])
    same = pa == pb
    ordered = counts[pa] * (counts[pb] - same)  # ordered grain pairs (a, b) ...
    ordered = np.where(same, ordered, 2.0 * ordered)  # ... and (b, a)
    s_norm = float(np.sum(ordered * c * s_ab * mean_g) / (n * (n - 1)))
    weight = np.where(same, counts[pa] * (counts[pa] - 1) / 2.0, counts[pa] * counts[pb] * 1.0)
    rate = c * s_ab / ((n - 1) * s_norm)
    cfac = pair_x_scale(radii)[pa, pb] ** 5  # (alpha_ab / alpha_00)^2
    order = np.argsort(-(weight * rate * mean_g), kind="stable")  # most frequent first
    arrays = {
        "pa": pa[order].astype(np.int64), "pb": pb[order].astype(np.int64),
        "weight": np.ascontiguousarray(weight[order], dtype=float),
        "rate": np.ascontiguousarray(rate[order]), "cfac": np.ascontiguousarray(cfac[order]),
        "eps": np.ascontiguousarray(eps_matrix[pa, pb][order], dtype=float),
        "fi": np.ascontiguousarray((m[pb] / (m[pa] + m[pb]))[order]),
        "fj": np.ascontiguousarray((m[pa] / (m[pa] + m[pb]))[order]),
    }
    return arrays, s_norm


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class MixtureResult:
    """Per-class moments of a mixture DSMC run (or the mean of independent runs).

    Attributes
    ----------
    t : ndarray, shape (n,)
        Times in units of ``tau_c(0)``, the mixture's mean collision time per grain at
        ``t = 0`` (module docstring).
    u : ndarray, shape (K, n)
        ``T_k / T0`` (partial temperatures); also available as :attr:`T`.
    a2, a3 : ndarray, shape (K, n)
        Sonine coefficients of each class.
    ratio : ndarray, shape (K, n)
        ``T_k / T_0`` (temperature relative to class 0), mean over runs of the per-run ratio.
    u_mix : ndarray, shape (n,)
        Mixture temperature ``sum_k x_k T_k / T0`` about the centre-of-mass velocity.
    collisions : ndarray, shape (n,)
        Cumulative collisions per grain (mixture average) up to ``t``.
    class_collisions : ndarray, shape (K, n)
        Cumulative collisions suffered by one grain of class ``k`` up to ``t``.
    u_err, a2_err, a3_err, ratio_err, u_mix_err : ndarray
        Standard errors of the means: from the scatter of independent runs when
        ``n_runs > 1``; for one run the delta-method sampling errors of one snapshot
        (``a3_err`` NaN).
    runs_u, runs_a2, runs_a3 : ndarray, shape (n_runs, K, n)
    runs_u_mix, runs_collisions : ndarray, shape (n_runs, n)
    runs_class_collisions : ndarray, shape (n_runs, K, n)
    radii, fractions, masses : ndarray, shape (K,)
        Radii and masses relative to class 0, and the simulated number fractions
        ``counts / n_particles``.
    counts : ndarray of int, shape (K,)
    initial_temperatures : ndarray, shape (K,)
        ``T_k(0) / T0``.
    n_particles, n_runs : int
    delta : float or None
        ``delta_00`` (``delta_eff`` of class 0 for a law object).
    epsilon : ndarray or None
        Constant restitution, shape ``(K, K)``.
    restitution : str
    seed : int or None
    expansion_time : float or None
    rate_normalisation : float
        ``S`` of the module docstring.
    candidates : int
    law : dict or None
    theta0 : float or None
        ``sqrt(2 T0 / m_0) / v_c`` of a one-scale law object (class-0 pairs).
    snapshots : ndarray or None
        Velocities in ``sqrt(T0 / m_0)`` (centre-of-mass velocity removed), shape
        ``(n_runs, len(snapshot_times), n_particles, 3)``; grain ``q`` is of class
        ``classes[q]``.
    snapshot_times : ndarray or None
    classes : ndarray of int, shape (n_particles,)
    """

    t: np.ndarray
    u: np.ndarray
    a2: np.ndarray
    a3: np.ndarray
    ratio: np.ndarray
    u_mix: np.ndarray
    collisions: np.ndarray
    class_collisions: np.ndarray
    u_err: np.ndarray
    a2_err: np.ndarray
    a3_err: np.ndarray
    ratio_err: np.ndarray
    u_mix_err: np.ndarray
    runs_u: np.ndarray
    runs_a2: np.ndarray
    runs_a3: np.ndarray
    runs_u_mix: np.ndarray
    runs_collisions: np.ndarray
    runs_class_collisions: np.ndarray
    radii: np.ndarray
    fractions: np.ndarray
    masses: np.ndarray
    counts: np.ndarray
    initial_temperatures: np.ndarray
    n_particles: int
    n_runs: int
    delta: float | None
    epsilon: np.ndarray | None
    restitution: str
    seed: int | None
    expansion_time: float | None = None
    rate_normalisation: float = 1.0
    candidates: int = 0
    law: dict | None = None
    theta0: float | None = None
    snapshots: np.ndarray | None = None
    snapshot_times: np.ndarray | None = None
    classes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def T(self) -> np.ndarray:  # noqa: N802 - the physicist's name of the array
        """``T_k / T0``, shape ``(K, n)`` (the same array as :attr:`u`)."""
        return self.u

    @property
    def n_classes(self) -> int:
        """Number of size classes ``K``."""
        return int(self.radii.size)


def _errors(runs: np.ndarray) -> np.ndarray:
    return runs.std(axis=0, ddof=1) / math.sqrt(runs.shape[0])


def _assemble(runs: dict, single: dict | None, proto: dict) -> MixtureResult:
    ratio_runs = runs["u"] / runs["u"][:, :1, :]
    n_runs = runs["u"].shape[0]
    if n_runs > 1:
        err = {key: _errors(runs[key]) for key in ("u", "a2", "a3", "u_mix")}
        err["ratio"] = _errors(ratio_runs)
    else:
        err = dict(single)
    return MixtureResult(
        u=runs["u"].mean(axis=0), a2=runs["a2"].mean(axis=0), a3=runs["a3"].mean(axis=0),
        ratio=ratio_runs.mean(axis=0), u_mix=runs["u_mix"].mean(axis=0),
        collisions=runs["coll"].mean(axis=0), class_collisions=runs["class_coll"].mean(axis=0),
        u_err=err["u"], a2_err=err["a2"], a3_err=err["a3"], ratio_err=err["ratio"],
        u_mix_err=err["u_mix"], runs_u=runs["u"], runs_a2=runs["a2"], runs_a3=runs["a3"],
        runs_u_mix=runs["u_mix"], runs_collisions=runs["coll"],
        runs_class_collisions=runs["class_coll"], n_runs=n_runs, **proto,
    )


_RUN_FIELDS = {"u": "runs_u", "a2": "runs_a2", "a3": "runs_a3", "u_mix": "runs_u_mix",
               "coll": "runs_collisions", "class_coll": "runs_class_collisions"}
_PROTO_FIELDS = ("t", "radii", "fractions", "masses", "counts", "initial_temperatures",
                 "n_particles", "delta", "epsilon", "restitution", "seed", "expansion_time",
                 "rate_normalisation", "law", "theta0", "classes")


def combine_mixtures(results: Sequence[MixtureResult]) -> MixtureResult:
    """Merge mixture results of independent runs with the same times and parameters.

    Errors come from the scatter of all runs (needs at least two in total).
    """
    if not results:
        raise InputError("results must be a non-empty sequence of MixtureResult")
    first = results[0]
    for r in results[1:]:
        if r.t.shape != first.t.shape or not np.allclose(r.t, first.t):
            raise InputError("results must share the same times t")
        if not np.array_equal(r.counts, first.counts) or not np.allclose(r.radii, first.radii):
            raise InputError("results must share radii and class counts")
    runs = {k: np.concatenate([getattr(r, f) for r in results]) for k, f in _RUN_FIELDS.items()}
    if runs["u"].shape[0] < 2:
        raise InputError("combine_mixtures needs at least two runs in total")
    proto = {f: getattr(first, f) for f in _PROTO_FIELDS}
    proto["candidates"] = sum(r.candidates for r in results)
    return _assemble(runs, None, proto)


# --------------------------------------------------------------------------- input checks
def _check_classes(radii, fractions, initial_temperatures):
    r = check_array("radii", radii, low=0.0, high=1e6, low_inclusive=False)
    if r.ndim != 1 or not 1 <= r.size <= K_MAX:
        raise InputError(f"radii must be a 1-D sequence of 1 to {K_MAX} radii > 0 (relative "
                         f"to class 0), got shape {r.shape}")
    r = r / r[0]
    if r.max() / r.min() > 1e3:
        raise InputError(f"radii: the size ratio must be <= 1000, got {r.max() / r.min():g}")
    x = check_array("fractions", fractions, low=0.0, high=1.0, low_inclusive=False)
    if x.shape != r.shape:
        raise InputError(f"fractions must have one number fraction per radius ({r.size}), "
                         f"got shape {x.shape}")
    if abs(x.sum() - 1.0) > FRACTION_SUM_TOL:
        raise InputError(f"fractions must sum to 1 (within {FRACTION_SUM_TOL:g}), got "
                         f"{x.sum():.12g}")
    if initial_temperatures is None:
        th = np.ones(r.size)
    else:
        th = check_array("initial_temperatures", initial_temperatures, low=0.0, high=1e6,
                         low_inclusive=False)
        if th.shape != r.shape:
            raise InputError(f"initial_temperatures must have one T_k(0)/T0 per radius "
                             f"({r.size}), got shape {th.shape}")
    return r, x, th


def _class_counts(n: int, x: np.ndarray) -> np.ndarray:
    """Grains per class: largest-remainder rounding of ``n x`` (sums to ``n``), each
    >= :data:`MIN_CLASS`."""
    raw = n * x
    counts = np.floor(raw).astype(np.int64)
    rest = n - int(counts.sum())
    counts[np.argsort(-(raw - counts), kind="stable")[:rest]] += 1
    if counts.min() < MIN_CLASS:
        k = int(np.argmin(counts))
        raise InputError(f"n_particles: class {k} (fraction {x[k]:g}) gets {counts[k]} grains; "
                         f"every class needs >= {MIN_CLASS} (n_particles >= "
                         f"{math.ceil(MIN_CLASS / x[k])})")
    return counts


def _check_epsilon(epsilon, k: int) -> np.ndarray:
    e = check_array("epsilon", epsilon, low=0.0, high=1.0, low_inclusive=False)
    if e.ndim == 0 or e.size == 1:
        return np.full((k, k), float(e.reshape(-1)[0]))
    if e.shape != (k, k) or not np.array_equal(e, e.T):
        raise InputError(f"epsilon must be one number or a symmetric ({k}, {k}) matrix in "
                         f"(0, 1], got shape {e.shape}")
    return e


def _restitution_setup(delta, epsilon, law, initial_temperature, restitution, k):
    """``(mode, eps_matrix, delta, eps_fn, law_name, trim, theta0, record)``."""
    epsilon, delta, restitution, theta0, record, trim = _mono.law_inputs(
        delta, epsilon, restitution, law, initial_temperature)
    if epsilon is not None:
        return (_MODE_CONSTANT, _check_epsilon(epsilon, k), None, None, "constant", False,
                None, record)
    d = check_scalar("delta", delta, low=0.0, high=_mono.DELTA_EFF_MAX if trim else 1.0,
                     low_inclusive=False)
    name = _mono.law_name(restitution, law)
    return (_MODE_TABLE, np.ones((k, k)), d, _mono._resolve_law(restitution), name, trim,
            theta0, record)


# --------------------------------------------------------------------------- driver
@functools.lru_cache(maxsize=4)
def _cached_table(eps_fn, delta: float, g_top: float, trim: bool):
    return _mono._eps_table(eps_fn, delta, g_top, trim=trim)  # never written by the kernel


def _restitution_table(eps_fn, delta: float, g_top: float, trim: bool):
    """The monodisperse code's restitution table up to ``g_top`` (rounded up to a power of
    two, so that runs of one law and ``delta`` share it: the last few are cached)."""
    top = 2.0 ** math.ceil(math.log2(g_top * (1 + 1e-9)))
    try:
        hash(eps_fn)
    except TypeError:
        return _mono._eps_table(eps_fn, delta, top, trim=trim)
    return _cached_table(eps_fn, float(delta), top, bool(trim))


def _initial_state(counts, masses, temps, child):
    gen = np.random.Generator(np.random.PCG64(child))
    parts = [_mono.maxwellian_sample(int(c), gen) * math.sqrt(th / m)
             for c, m, th in zip(counts, masses, temps, strict=True)]
    return np.ascontiguousarray(np.concatenate(parts))


def _record(v, off, masses, grain_mass, scale2):
    """Per-class ``(u, a2, a3, u_err, a2_err)`` arrays and the mixture ``u`` about the c.o.m."""
    k = masses.size
    out = np.empty((5, k))
    for a in range(k):
        lo, hi = int(off[a]), int(off[a + 1])
        u, a2, a3, ue, a2e = _mono.moments_from_power_sums(_power_sums(v[lo:hi]), hi - lo)
        out[:, a] = (u * masses[a] * scale2, a2, a3, ue * masses[a] * scale2, a2e)
    vc = v - (grain_mass @ v) / grain_mass.sum()
    u_mix = float(grain_mass @ np.einsum("ij,ij->i", vc, vc)) / (3.0 * v.shape[0]) * scale2
    return out, u_mix


def simulate_mixture(
    n_particles: int,
    times: Any,
    *,
    radii: Any,
    fractions: Any,
    delta: float | None = None,
    epsilon: Any = None,
    restitution: str | Callable = "exact",
    law: Any = None,
    initial_temperature: Any = None,
    initial_temperatures: Any = None,
    seed: int | None = None,
    n_runs: int = 1,
    snapshot_times: Any = None,
    progress: bool | None = None,
    expansion_time: float | None = None,
) -> MixtureResult:
    """Simulate the cooling of a homogeneous mixture of grain sizes by DSMC (module docstring).

    Parameters
    ----------
    n_particles : int
        Number of simulated grains per run (all classes), in [2, 1e8]; every class gets
        ``round(n_particles * fractions[k]) >= 16`` grains (largest-remainder rounding).
    times : array_like
        Record times in units of ``tau_c(0)`` (the mixture's mean collision time per grain at
        ``t = 0``), >= 0; returned sorted without duplicates.
    radii : array_like, shape (K,)
        Grain radii, relative to class 0 (divided by ``radii[0]``), > 0, ``K <= 32``, size
        ratio <= 1000.  Masses are ``radii^3`` (one material).
    fractions : array_like, shape (K,)
        Number fractions in (0, 1], summing to 1.
    delta : float, optional
        ``delta_00 = A alpha_00^(2/5) (T0/m_0)^(1/10)`` of class 0 with itself at ``T0``, in
        (0, 1], for the restitution law ``restitution``.  Exactly one of ``delta``,
        ``epsilon``, ``law``.
    epsilon : float or array_like (K, K), optional
        Constant restitution in (0, 1] for every pair, or a symmetric matrix per class pair.
    restitution : str or callable
        Law ``x -> eps(x)`` for ``delta`` (as :func:`~granular_dating.simulation.simulate`).
    law : law object, optional
        A restitution law of :mod:`granular_dating.physics.laws`, its scale ``v_c`` that of
        class-0 pairs, scaled per pair as the viscoelastic law (module docstring).
    initial_temperature : Quantity, optional
        With ``law``: ``T0 / m_0`` (m2/s2), the velocity variance per component of class 0 at
        ``T0``, or its square root (m/s).
    initial_temperatures : array_like, shape (K,), optional
        ``T_k(0) / T0`` per class, > 0 (default: all 1, the impact's common temperature).
    seed : int, optional
        Seed; runs are deterministic for a seed.
    n_runs : int
        Independent runs (seeds spawned from ``seed``); errors from their scatter.
    snapshot_times : array_like, optional
        Times (``tau_c(0)``) at which to keep all velocities (``sqrt(T0/m_0)``).
    progress : bool, optional
        Progress bar; ``None``: only if the run lasts over 2 s.
    expansion_time : float, optional
        ``t_e`` of a homologously expanding cloud in units of ``tau_c(0)`` (> 0), as
        :func:`~granular_dating.simulation.simulate`; ``None``: fixed volume.

    Returns
    -------
    MixtureResult
        ``t``, ``u`` (= ``T``, shape (K, n)), ``a2``, ``ratio``, ``collisions``,
        ``class_collisions`` and their errors.
    """
    n, n_runs = _mono._check_counts(n_particles, n_runs)
    radii, x, temps = _check_classes(radii, fractions, initial_temperatures)
    k = radii.size
    counts = _class_counts(n, x)
    masses = radii**3
    t_req = np.unique(check_array("times", times, low=0.0, high=1e15).ravel())
    if t_req.size == 0:
        raise InputError("times must contain at least one time >= 0")
    mode, eps_m, delta_f, eps_fn, name, trim, theta0, record = _restitution_setup(
        delta, epsilon, law, initial_temperature, restitution, k)
    t_snap = (np.unique(check_array("snapshot_times", snapshot_times, low=0.0, high=1e15))
              if snapshot_times is not None else np.zeros(0))
    schedule = np.union1d(t_req, t_snap)
    s_e = check_expansion_time(expansion_time)
    if s_e is None:
        clock, scale, s_e_kernel = schedule, np.ones(schedule.size), 0.0
    else:  # collisional clock theta(s) and velocity scale lambda(s), as the monodisperse code
        clock = (s_e / 3.0) * -np.expm1(3.0 * np.log1p(-schedule / (schedule + s_e)))
        scale = s_e / (schedule + s_e)
        s_e_kernel = s_e
    pairs, s_norm = _pair_tables(radii, counts, temps, eps_m)
    off = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    classes = np.repeat(np.arange(k), counts)
    grain_mass = masses[classes]
    if mode == _MODE_TABLE:
        # kinetic energy only decreases: m_a |v|^2 <= E0 = sum m v^2, and the scaled speed
        # c_ab g_n <= c_ab (sqrt(E0/m_a) + sqrt(E0/m_b)) covers every look-up
        e0 = 3.0 * float(np.sum(counts * temps))
        vb = np.sqrt(e0 / masses)
        g_top = float(np.max(pairs["cfac"] * (vb[pairs["pa"]] + vb[pairs["pb"]])))
        table, i_lo, shift = _restitution_table(eps_fn, delta_f, g_top, trim)
    else:
        table, i_lo, shift = np.ones(2), 0, 52 - _mono.TABLE_BITS
    nt = t_req.size
    runs = {"u": np.empty((n_runs, k, nt)), "a2": np.empty((n_runs, k, nt)),
            "a3": np.empty((n_runs, k, nt)), "u_mix": np.empty((n_runs, nt)),
            "coll": np.empty((n_runs, nt)), "class_coll": np.empty((n_runs, k, nt))}
    single = {"u": np.empty((k, nt)), "a2": np.empty((k, nt)), "a3": np.full((k, nt), np.nan),
              "ratio": np.empty((k, nt)), "u_mix": np.empty(nt)}
    snaps = np.empty((n_runs, t_snap.size, n, 3)) if t_snap.size else None
    total_cand = 0
    kernel_args = (pairs["pa"], pairs["pb"], pairs["weight"], pairs["rate"], pairs["cfac"],
                   pairs["eps"], pairs["fi"], pairs["fj"])
    bar = tqdm(total=n_runs * schedule.size, desc="dsmc mixture", unit="record",
               disable=progress is False, delay=2.0 if progress is None else 0.0, leave=False)
    try:
        for run, child in enumerate(np.random.SeedSequence(seed).spawn(n_runs)):
            v = _initial_state(counts, masses, temps, child)
            rng = child.spawn(1)[0].generate_state(4, dtype=np.uint64)
            hits = np.zeros(k, dtype=np.int64)
            t_now, ncoll, clamped, k_out, k_snap = 0.0, 0, 0, 0, 0
            for k_sched, t_target in enumerate(schedule):
                while True:
                    t_now, acc, cand, clp = _advance_mixture(
                        v, off, *kernel_args, t_now, float(clock[k_sched]), _CHUNK, rng, mode,
                        table, i_lo, shift, s_e_kernel, hits)
                    ncoll += acc
                    total_cand += cand
                    clamped += clp
                    if cand < _CHUNK:
                        break
                if k_out < nt and t_req[k_out] == t_target:
                    mom, u_mix = _record(v, off, masses, grain_mass, scale[k_sched] ** 2)
                    runs["u"][run, :, k_out], runs["a2"][run, :, k_out] = mom[0], mom[1]
                    runs["a3"][run, :, k_out] = mom[2]
                    runs["u_mix"][run, k_out] = u_mix
                    runs["coll"][run, k_out] = 2.0 * ncoll / n
                    runs["class_coll"][run, :, k_out] = hits / counts
                    if run == 0:
                        single["u"][:, k_out], single["a2"][:, k_out] = mom[3], mom[4]
                        rel = np.hypot(mom[3] / mom[0], mom[3][0] / mom[0][0])
                        single["ratio"][:, k_out] = rel * mom[0] / mom[0][0]
                        single["ratio"][0, k_out] = 0.0
                        single["u_mix"][k_out] = float(np.sqrt(np.sum((x * mom[3]) ** 2)))
                    k_out += 1
                if k_snap < t_snap.size and t_snap[k_snap] == t_target:
                    vc = v - (grain_mass @ v) / grain_mass.sum()
                    snaps[run, k_snap] = vc * scale[k_sched]
                    k_snap += 1
                bar.update(1)
            if clamped:
                logger.warning("dsmc mixture: %d collisions beyond the restitution table",
                               clamped)
            logger.debug("dsmc mixture run %d: %d collisions", run, ncoll)
    finally:
        bar.close()
    proto = {"t": t_req, "radii": radii, "fractions": counts / n, "masses": masses,
             "counts": counts, "initial_temperatures": temps, "n_particles": n,
             "delta": delta_f, "epsilon": eps_m if mode == _MODE_CONSTANT else None,
             "restitution": name, "seed": seed,
             "expansion_time": s_e, "rate_normalisation": s_norm, "law": record,
             "theta0": theta0, "classes": classes, "candidates": total_cand,
             "snapshots": snaps, "snapshot_times": t_snap if t_snap.size else None}
    return _assemble(runs, single, proto)


__all__ = ["MixtureResult", "combine_mixtures", "pair_x_scale", "simulate_mixture"]
