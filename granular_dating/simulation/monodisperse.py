"""Direct simulation Monte Carlo of the homogeneous Boltzmann equation for smooth spheres.

The gas is spatially homogeneous: only velocities are simulated.  Identical smooth 3-D
spheres collide with the hard-sphere rate (proportional to the relative speed ``|g|``) and
lose normal relative velocity according to any restitution law ``eps(x)`` of
:mod:`granular_dating.physics.restitution` (or a constant ``eps``), with the impact parameter

    x = delta * g_n^(1/5),        g_n = abs(g . e) in units of sqrt(T0),

which equals ``delta' * (g_n / v0)^(1/5)`` with ``delta' = delta (2 u)^(1/10)`` and
``v0 = sqrt(2 T)`` (docs/theory.md, "Objects and normalisation"; :func:`impact_parameter`
states both forms).

Units: velocities in ``sqrt(T0)`` (``T0`` the initial temperature per unit mass, so that the
initial Maxwellian has unit variance per component), time in the initial mean collision time
``tau_c(0) = 1 / (4 sqrt(pi) g2 sigma^2 n sqrt(T0))``.

Scheme
------
A stochastic simulation of the N-particle Kac master equation by *thinning of a majorant*
(Bird's no-time-counter with a true majorant, equivalently Nanbu-Babovsky with a majorant
kernel, run event by event):

* a pair ``(i, j)`` collides at the rate ``C |g_ij| / (N - 1)`` with ``C = sqrt(pi)/4``, so a
  particle of the initial Maxwellian collides once per ``tau_c(0)`` on average
  (``<|g|> = 4/sqrt(pi)`` at ``T0 = 1``);
* candidates are drawn uniformly among pairs at the majorant rate
  ``Lambda = N C g_max / 2`` with ``g_max = 2 max_i |v_i| >= |v_i - v_j|`` (a strict bound,
  raised at once when a collision makes a particle faster and recomputed exactly every
  ``N`` collisions so that it follows the cooling); a candidate is accepted with probability
  ``|g| / g_max``;
* the unit vector ``e`` of an accepted pair has the hard-sphere density ``prop. to (g.e)``
  on the hemisphere ``g.e > 0``: ``e = (g/|g| + w)/|g/|g| + w|`` with ``w`` uniform on the
  sphere has exactly that law (the half-angle construction); then
  ``v_i -= (1 + eps)/2 (g.e) e``, ``v_j += (1 + eps)/2 (g.e) e``.
* The clock advances by the mean waiting time ``1/Lambda`` per candidate (Bird's time
  counter) instead of an exponential variate.

Bias: because the majorant is a true bound, acceptance-rejection introduces no bias and there
is no time step.  The deterministic time counter changes only the fluctuations of the number
of events in a time interval (relative ``O((Lambda t)^(-1/2))``), not their mean.  What
remains is the finite-N bias of the Kac process with respect to the Boltzmann equation
(molecular chaos holds to ``O(1/N)``), and an ``O(1/N)`` bias of the ratio estimators of
``a2``, ``a3``: both are far below the statistical error for ``N >= 1e4``.  Momentum is
conserved by every collision; the initial sample (:func:`maxwellian_sample`) has exactly
zero momentum, ``T = T0`` and ``a2 = 0`` (``u(0) = 1``, ``a2(0) = 0`` as in the models), and
moments are taken about the current mean velocity.

Expansion
---------
A homologously expanding cloud (``expansion_time=t_e``, ``docs/theory.md`` eqs. (E1)-(E9)) has
pair rates multiplied by ``D(t) = (t_e/(t + t_e))^3`` and a drag ``dw/dt = -w/(t + t_e)`` on
every peculiar velocity.  Both are exact here, with no operator splitting: the drag is a
common factor ``lambda(t) = t_e/(t + t_e)`` of all velocities, ``w = lambda w^``, and the
collision rule is linear in the velocities, so the scaled ``w^`` change only in collisions;
their pair rate ``C |g| D / (N - 1) = C lambda^4 |g^| / (N - 1)`` is the fixed-volume one in
the *collisional clock* ``theta = int lambda^4 dt = (t_e/3)(1 - lambda^3)``.  The simulation
runs the fixed-volume scheme in ``theta`` (which ends at ``t_e/3``: the finite number of
collisions of E12) and looks up the restitution at the physical normal speed
``lambda(theta) g^_n``, ``lambda^3 = 1 - 3 theta/t_e``; moments are rescaled by ``lambda`` at
the record times.  The splitting error is therefore zero; the bias is the fixed-volume one
(above), and ``a2``, ``a3`` and the collision count are unchanged by the rescaling.

Restitution laws other than a constant are tabulated once per call in bins of ``g_n^2``
indexed by the bits of the double (1024 log-spaced bins per octave; no power function in the
loop) and interpolated linearly inside a bin; the table error is below 1e-8 for smooth laws
(tested against the law itself).

Restitution-law objects
-----------------------
``simulate(..., law=, initial_temperature=T0)`` runs the gas of any law object of
:mod:`granular_dating.physics.laws` (``docs/theory.md``, "Restitution laws").  A one-scale law
``eps = f(v_n / v_c)`` enters only through ``delta_eff = (sqrt(T0) / v_c)^(1/5)`` and
``x -> f(x^5)`` (``law.delta(T0)``, ``law.restitution()``): with velocities in ``sqrt(T0)``
the normal speed ``g_n`` has ``z = v_n / v_c = delta_eff^5 g_n``, and the kernel, the table and
the expansion are the ones above, with ``delta_eff`` any positive number (``theta0 =
sqrt(2 T0) / v_c = sqrt(2) delta_eff^5``).  The table starts at the last node below which
the law is exactly constant (a power law is exactly 1 below its kink ``z = 1``; below the
table the kernel uses its first value), else at ``x = X_FLOOR``, and refuses a law that still
varies beneath ``X_FLOOR``.  A kink inside a bin is interpolated across: the error there is
at most ``J h / 8`` in ``eps``, ``J`` the jump of ``d eps / d ln z`` and ``h = 2^-10`` the
bin's relative width in ``g_n^2`` (``2.9e-5`` for the power law of exponent 0.234, in one bin
of 1024 per octave); elsewhere a power law ``z^-p`` is within ``h^2 p (p + 2) / 32``
(1.6e-8).  A constant law runs the ``epsilon=`` path (bit for bit the same numbers).

Performance: the kernel is compiled with numba (one collision is a scattered update of two
random particles chosen by rejection; vectorised numpy cannot batch that without write
conflicts between pairs sharing a particle).  Measured 1.0-1.5e7 collisions per second on one
core for 2e4-1e5 particles (``benchmarks/bench_dsmc.py``; ~4.5 candidates per collision).
A law object runs the same kernel (measured 1.2-1.6e7 for the Bridges power law,
``benchmarks/bench_dsmc.py`` mode ``power``).
Memory is O(N) (the velocities, and a restitution table of ~2.5 MB).  The random numbers
come from a xoshiro256** generator whose state is an explicit array, so runs
are deterministic for a seed and there is no global random state.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit

from granular_dating.base.progress import progress_bar as tqdm
from granular_dating.base.validation import InputError, as_temperature, check_array, check_scalar
from granular_dating.kinetics.expansion import check_expansion_time
from granular_dating.physics import restitution as _rest

logger = logging.getLogger(__name__)

#: Pair-rate constant in units T0 = 1, time tau_c(0): per-pair rate ``C |g| / (N - 1)``.
RATE_CONSTANT: float = math.sqrt(math.pi) / 4.0

#: log2 of the number of restitution-table bins per octave of g_n^2.
TABLE_BITS: int = 10

#: Smallest tabulated x = delta g_n^(1/5); below it eps = 1 to 2e-11.
X_FLOOR: float = 1e-11

#: Largest ``delta_eff`` accepted with ``law=`` (``theta0 = sqrt(2) delta_eff^5 <= 1.4e15``).
DELTA_EFF_MAX: float = 1e3

#: Largest number of candidates per kernel call (keeps the progress bar responsive).
_CHUNK: int = 20_000_000

_MODE_CONSTANT = 0
_MODE_TABLE = 1


# --------------------------------------------------------------------------- random numbers
@njit(cache=True, inline="always")
def _rotl(x: np.uint64, k: int) -> np.uint64:
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@njit(cache=True, inline="always")
def _next(s: np.ndarray) -> np.uint64:
    """xoshiro256** (Blackman & Vigna 2018): next 64-bit output; updates the state ``s``."""
    result = _rotl(s[1] * np.uint64(5), 7) * np.uint64(9)
    t = s[1] << np.uint64(17)
    s[2] ^= s[0]
    s[3] ^= s[1]
    s[1] ^= s[2]
    s[0] ^= s[3]
    s[2] ^= t
    s[3] = _rotl(s[3], 45)
    return result


@njit(cache=True, inline="always")
def _uniform(s: np.ndarray) -> float:
    """Uniform double in [0, 1) with 53 random bits."""
    return float(np.int64(_next(s) >> np.uint64(11))) * (1.0 / 9007199254740992.0)


# --------------------------------------------------------------------------- kernel
@njit(cache=True)
def _max_speed2(v: np.ndarray) -> float:
    m = 0.0
    for k in range(v.shape[0]):
        s = v[k, 0] * v[k, 0] + v[k, 1] * v[k, 1] + v[k, 2] * v[k, 2]
        if s > m:
            m = s
    return m


@njit(cache=True)
def _advance(
    v: np.ndarray,
    t: float,
    t_end: float,
    max_candidates: int,
    rng: np.ndarray,
    mode: int,
    eps_const: float,
    table: np.ndarray,
    i_lo: int,
    shift: int,
    s_e: float,
) -> tuple[float, int, int, int]:
    """Run candidate collisions while the clock stays <= ``t_end``.

    ``s_e > 0``: an expanding cloud; the clock is the collisional clock ``theta`` and the
    velocities are the scaled ones ``w / lambda`` (module docstring), so the restitution is
    looked up at the physical ``g_n lambda(theta)``, ``lambda^3 = 1 - 3 theta / s_e``.
    ``s_e = 0``: fixed volume.

    Returns ``(t, accepted, candidates, clamped)``; ``clamped`` counts table look-ups beyond
    the table (eps held at its last value; the caller sizes the table so this is 0).
    """
    n = v.shape[0]
    rate_c = 0.44311346272637900682  # sqrt(pi)/4
    vmax2 = _max_speed2(v)
    gmax = 2.0 * math.sqrt(vmax2)
    gmax2 = gmax * gmax
    dt = 2.0 / (n * rate_c * gmax)
    accepted = 0
    cand = 0
    clamped = 0
    since_rescan = 0
    last = table.shape[0] - 1
    sh = np.int64(shift)
    fmask = (np.int64(1) << sh) - np.int64(1)
    fscale = 1.0 / float(np.int64(1) << sh)
    n_u = np.uint64(n)
    nm1_u = np.uint64(n - 1)
    mask32 = np.uint64(0xFFFFFFFF)
    sh32 = np.uint64(32)
    while cand < max_candidates:
        tn = t + dt
        if tn > t_end:
            break
        t = tn
        cand += 1
        # two 32-bit indices from one draw (Lemire's multiply-shift; bias < N / 2^32)
        z = _next(rng)
        i = np.int64(((z >> sh32) * n_u) >> sh32)
        j = np.int64(((z & mask32) * nm1_u) >> sh32)
        if j >= i:
            j += np.int64(1)
        gx = v[i, 0] - v[j, 0]
        gy = v[i, 1] - v[j, 1]
        gz = v[i, 2] - v[j, 2]
        g2 = gx * gx + gy * gy + gz * gz
        r = _uniform(rng)
        if r * r * gmax2 >= g2:
            continue
        ig = 1.0 / math.sqrt(g2)
        # w uniform on the unit sphere (Marsaglia 1972)
        while True:
            a = 2.0 * _uniform(rng) - 1.0
            b = 2.0 * _uniform(rng) - 1.0
            s = a * a + b * b
            if s < 1.0:
                break
        f = 2.0 * math.sqrt(1.0 - s)
        ex = gx * ig + a * f
        ey = gy * ig + b * f
        ez = gz * ig + (1.0 - 2.0 * s)
        en2 = ex * ex + ey * ey + ez * ez
        if en2 < 1e-24:
            continue
        inv = 1.0 / math.sqrt(en2)
        ex *= inv
        ey *= inv
        ez *= inv
        gn = gx * ex + gy * ey + gz * ez
        if gn <= 0.0:
            continue
        if mode == _MODE_CONSTANT:
            eps = eps_const
        else:
            # table indexed by the bits of g_n^2 (log-spaced bins, linear inside a bin)
            gl = gn
            if s_e > 0.0:
                gl = gn * max(1.0 - 3.0 * t / s_e, 0.0) ** (1.0 / 3.0)
            bits = np.float64(gl * gl).view(np.int64)
            kk = (bits >> sh) - i_lo
            if kk < 0:
                eps = table[0]
            elif kk >= last:
                eps = table[last]
                clamped += 1
            else:
                fr = float(bits & fmask) * fscale
                eps = table[kk] + fr * (table[kk + 1] - table[kk])
        fac = 0.5 * (1.0 + eps) * gn
        v[i, 0] -= fac * ex
        v[i, 1] -= fac * ey
        v[i, 2] -= fac * ez
        v[j, 0] += fac * ex
        v[j, 1] += fac * ey
        v[j, 2] += fac * ez
        accepted += 1
        si = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
        sj = v[j, 0] * v[j, 0] + v[j, 1] * v[j, 1] + v[j, 2] * v[j, 2]
        grow = False
        if si > vmax2:
            vmax2 = si
            grow = True
        if sj > vmax2:
            vmax2 = sj
            grow = True
        since_rescan += 1
        if since_rescan >= n:
            vmax2 = _max_speed2(v)
            since_rescan = 0
            grow = True
        if grow:
            gmax = 2.0 * math.sqrt(vmax2)
            gmax2 = gmax * gmax
            dt = 2.0 / (n * rate_c * gmax)
    return t, accepted, cand, clamped


@njit(cache=True)
def _power_sums(v: np.ndarray) -> np.ndarray:
    """Mean of w^(2k), k = 1..6, with w = v - <v> (the speed about the mean velocity)."""
    n = v.shape[0]
    mx = 0.0
    my = 0.0
    mz = 0.0
    for k in range(n):
        mx += v[k, 0]
        my += v[k, 1]
        mz += v[k, 2]
    mx /= n
    my /= n
    mz /= n
    out = np.zeros(6)
    for k in range(n):
        wx = v[k, 0] - mx
        wy = v[k, 1] - my
        wz = v[k, 2] - mz
        w2 = wx * wx + wy * wy + wz * wz
        p = w2
        for m in range(6):
            out[m] += p
            p *= w2
    return out / n


# --------------------------------------------------------------------------- moments
def moments_from_power_sums(p: np.ndarray, n: int) -> tuple[float, float, float, float, float]:
    """``(u, a2, a3, u_err, a2_err)`` from the mean powers ``<w^2>, ..., <w^12>``.

    ``u = <w^2>/3`` (T/T0 with velocities in sqrt(T0)); with ``c = w/v0``, ``v0^2 = 2T``:
    ``a2 = (4/15) <c^4> - 1 = (3/5) <w^4>/<w^2>^2 - 1`` and, from
    ``<c^6> = (105/8)(1 + 3 a2 - a3)`` (Sonine S3 = L_3^(1/2), docs/moments.md),
    ``a3 = 1 + 3 a2 - (8/105) <c^6> = 1 + 3 a2 - (9/35) <w^6>/<w^2>^3``.
    The errors are single-sample standard errors by the delta method (particles treated as
    independent, which the Kac process satisfies to O(1/N)).
    """
    m2, m4, m6, m8, m10, m12 = (float(x) for x in p)
    u = m2 / 3.0
    a2 = 0.6 * m4 / m2**2 - 1.0
    a3 = 1.0 + 3.0 * a2 - (9.0 / 35.0) * m6 / m2**3
    u_err = math.sqrt(max(m4 - m2 * m2, 0.0) / n) / 3.0
    # a2 = 0.6 m4 / m2^2 - 1: gradient (d/dm2, d/dm4)
    g2 = -1.2 * m4 / m2**3
    g4 = 0.6 / m2**2
    var = (
        g2 * g2 * (m4 - m2 * m2)
        + 2.0 * g2 * g4 * (m6 - m2 * m4)
        + g4 * g4 * (m8 - m4 * m4)
    )
    a2_err = math.sqrt(max(var, 0.0) / n)
    return u, a2, a3, u_err, a2_err


# --------------------------------------------------------------------------- helpers
def maxwellian_sample(n: int, gen: np.random.Generator, iterations: int = 3) -> np.ndarray:
    """``n`` velocities of a Maxwellian at ``T0 = 1`` with exact low moments.

    Drawn from the normal distribution, then the mean velocity is removed and the speeds
    are mapped ``s -> A s^p`` (a monotone map with ``p = 1 + O(n^(-1/2))``) so that the
    sample has exactly ``<v> = 0``, ``<v^2> = 3`` and ``<v^4> = 15``, i.e. ``u(0) = 1`` and
    ``a2(0) = 0`` like the models' initial state (a control of the initial sampling noise,
    which would otherwise offset the early ``a2(t)`` of a run by ~0.8/sqrt(n)).  The
    correction leaves the sample Maxwellian to within its own sampling error.
    """
    v = gen.standard_normal((n, 3))
    target = math.log(15.0 / 9.0)
    for _ in range(iterations):
        v -= v.mean(axis=0)
        ls = 0.5 * np.log(np.maximum(np.einsum("ij,ij->i", v, v), 1e-300))  # ln |v|
        p = 1.0
        for _ in range(8):  # Newton on ln<s^4p> - 2 ln<s^2p> = ln(5/3)
            e2 = np.exp(2.0 * p * ls)
            e4 = e2 * e2
            m2, m4 = e2.mean(), e4.mean()
            f = math.log(m4) - 2.0 * math.log(m2) - target
            df = 4.0 * np.mean(e4 * ls) / m4 - 4.0 * np.mean(e2 * ls) / m2
            step = f / df
            p -= step
            if abs(step) < 1e-13:
                break
        v *= np.exp((p - 1.0) * ls)[:, None]
        v *= math.sqrt(3.0 * n / np.sum(v * v))
    return v


def impact_parameter(
    delta: float, g_n: Any, u: float | None = None, *, reduced: bool = False
) -> np.ndarray:
    """Argument ``x`` of ``eps(x)`` for a collision with normal relative speed ``g_n``.

    Parameters
    ----------
    delta : float
        ``A alpha^(2/5) T0^(1/10)``, dimensionless.
    g_n : array_like
        Normal relative speed: in units of ``sqrt(T0)`` (``reduced=False``), or reduced,
        ``|c12 . e|`` with ``c = v / v0(t)``, ``v0 = sqrt(2 T)`` (``reduced=True``).
    u : float, optional
        ``T/T0`` at the collision (needed when ``reduced=True``).
    reduced : bool
        Which form ``g_n`` is given in.

    Returns
    -------
    ndarray
        ``x = delta g_n^(1/5)`` (physical form) or ``x = delta' g_n^(1/5)`` with
        ``delta' = delta (2 u)^(1/10)`` (reduced form); the two agree.
    """
    g = np.asarray(g_n, dtype=float)
    if not reduced:
        return delta * g**0.2
    if u is None:
        raise InputError("u must be given (in (0, 1]) when reduced=True")
    return delta * (2.0 * u) ** 0.1 * g**0.2


def _eps_table(
    law: Callable[[np.ndarray], np.ndarray],
    delta: float,
    g_top: float,
    *,
    trim: bool = False,
) -> tuple[np.ndarray, int, int]:
    """Tabulate ``eps`` for the kernel, indexed by the bits of ``g_n^2`` (no power in the loop).

    Bins are the doubles ``g_n^2`` sharing their top ``TABLE_BITS`` mantissa bits
    (2^TABLE_BITS log-spaced bins per octave); inside a bin ``eps`` is interpolated linearly
    in ``g_n^2``.  The table spans ``x = delta g_n^(1/5)`` from ``X_FLOOR`` (below it
    ``1 - eps < 2e-11`` for the viscoelastic laws, and the first value is used) up to
    ``g_n = g_top``.  With ``trim`` (law objects) it starts instead at the last node below
    which ``eps`` is exactly constant, and a law that still varies beneath ``X_FLOOR`` (by
    more than 1e-10 at ``x = 1e-30``) is refused.

    Returns ``(table, i_lo, shift)``: node ``k`` is the double with bits
    ``(i_lo + k) << shift``.
    """
    shift = 52 - TABLE_BITS
    g2_lo = (X_FLOOR / delta) ** 10
    g2_hi = float(g_top) ** 2
    i_lo = int(np.float64(g2_lo).view(np.int64)) >> shift
    i_hi = max((int(np.float64(g2_hi).view(np.int64)) >> shift) + 2, i_lo + 1)
    idx = np.arange(i_lo, i_hi + 1, dtype=np.int64)
    g2 = (idx << shift).view(np.float64)
    table = np.asarray(law(delta * g2**0.1), dtype=float)
    if table.shape != g2.shape or not np.all(np.isfinite(table)):
        raise InputError("restitution must map an array of x >= 0 to finite eps of same shape")
    if trim:
        if np.any(table < 0.0) or np.any(table > 1.0):  # 0: a law's underflow at high z
            raise InputError("law: eps must be in [0, 1] at every speed, got "
                             f"{table.min():.3g} ... {table.max():.3g}")
        deep = float(np.asarray(law(np.array([1e-30])), dtype=float)[0])
        if abs(deep - table[0]) > 1e-10:
            raise InputError(f"law: eps still varies below x = {X_FLOOR:g} (eps = {deep:.12g} "
                             f"at x = 1e-30, {table[0]:.12g} at x = {X_FLOOR:g}); the DSMC "
                             "table cannot hold it")
        varies = np.flatnonzero(table != table[0])
        start = int(varies[0]) - 1 if varies.size else table.size - 2
        if start > 0:
            table = table[start:]
            i_lo += start
    return np.ascontiguousarray(table), i_lo, shift


def eps_interpolated(table: np.ndarray, i_lo: int, shift: int, delta: float, x: Any):
    """The kernel's look-up of a table from :func:`_eps_table` at ``x`` (for tests)."""
    g2 = (np.asarray(x, dtype=float) / delta) ** 10
    bits = g2.view(np.int64)
    k = np.clip((bits >> shift) - i_lo, 0, table.shape[0] - 2)
    fr = (bits & ((1 << shift) - 1)) / float(1 << shift)
    fr = np.where((bits >> shift) < i_lo, 0.0, fr)
    return table[k] + fr * (table[k + 1] - table[k])


def _from_law(
    law: Any, initial_temperature: Any, delta: Any, epsilon: Any, restitution: Any
) -> tuple[float | None, float | None, Any, float | None, dict]:
    """``(epsilon, delta_eff, restitution, theta0, record)`` of a law object for the kernel."""
    if delta is not None or epsilon is not None:
        raise InputError("give law= (with initial_temperature=) or one of delta= and "
                         "epsilon=, not both")
    if not (isinstance(restitution, str) and restitution == "exact"):
        raise InputError("restitution= is for delta=; a law= brings its own eps(v)")
    needed = ("kind", "shape", "restitution", "delta", "theta0", "record")
    if isinstance(law, type) or not all(hasattr(law, a) for a in needed):
        raise InputError("law must be a restitution-law object of granular_dating.physics.laws "
                         f"(Viscoelastic, Constant, PowerLaw, Exponential, Tabulated), got "
                         f"{law!r}")
    record = law.record()
    t0 = None
    if initial_temperature is not None:
        t0 = as_temperature("initial_temperature", initial_temperature)
        if t0.ndim:
            raise InputError(f"initial_temperature: must be a single quantity, got {t0}")
        if not t0.value > 0:
            raise InputError(f"initial_temperature: must be > 0 m2 / s2, got {t0}")
    if law.kind == "constant":
        return float(np.asarray(law.shape(np.ones(1)), dtype=float)[0]), None, "exact", None, \
            record
    if t0 is None:
        raise InputError(f"initial_temperature must be given with a {law.kind} law (a "
                         "Quantity in m2 / s2, or a speed dispersion in m / s): its scale v_c "
                         "and T0 set delta_eff = (sqrt(T0)/v_c)^(1/5)")
    delta_eff = float(law.delta(t0))
    if not (math.isfinite(delta_eff) and 0.0 < delta_eff <= DELTA_EFF_MAX):
        raise InputError(f"initial_temperature: delta_eff = (sqrt(T0)/v_c)^(1/5) must be in "
                         f"(0, {DELTA_EFF_MAX:g}] for the DSMC, got {delta_eff:g} (T0 = {t0})")
    return None, delta_eff, law.restitution(), float(law.theta0(t0)), record


def _resolve_law(restitution: str | Callable) -> Callable[[np.ndarray], np.ndarray]:
    if callable(restitution):
        return restitution

    return _rest.get(restitution)


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class DSMCResult:
    """Moments of a DSMC run (or the mean of several independent runs).

    Attributes
    ----------
    t : ndarray
        Times in units of ``tau_c(0)`` (as requested, sorted).
    u : ndarray
        ``T/T0``, mean over runs.
    a2, a3 : ndarray
        Sonine coefficients (``a2 = (4/15)<c^4> - 1``, ``a3 = 1 + 3 a2 - (8/105)<c^6>``).
    collisions : ndarray
        Cumulative number of collisions in the system up to ``t`` (mean over runs);
        ``2 * collisions / n_particles`` is the number per particle.
    u_err, a2_err, a3_err : ndarray
        Standard errors of the means: from the scatter of independent runs when
        ``n_runs > 1``; for one run the delta-method sampling error of one snapshot
        (``a3_err`` NaN).
    runs_u, runs_a2, runs_a3 : ndarray
        Per-run values, shape ``(n_runs, len(t))``.
    n_particles, n_runs : int
    delta, epsilon : float or None
        The dissipation parameter (``delta_eff`` of a law object), or the constant
        restitution coefficient.
    restitution : str
        Name of the restitution law (``"constant"`` for constant eps; the law's ``kind``
        for a law object).
    seed : int or None
    snapshots : ndarray or None
        Velocities in units of ``sqrt(T0)`` (mean velocity removed), shape
        ``(n_runs, len(snapshot_times), n_particles, 3)``, when requested.
    snapshot_times : ndarray or None
    candidates : int
        Total candidate pairs tested (all runs), for diagnostics.
    law : dict or None
        ``law.record()`` of the law object simulated (``law=``), else None.
    theta0 : float or None
        ``sqrt(2 T0) / v_c`` of a one-scale law object, else None.
    """

    t: np.ndarray
    u: np.ndarray
    a2: np.ndarray
    a3: np.ndarray
    collisions: np.ndarray
    u_err: np.ndarray
    a2_err: np.ndarray
    a3_err: np.ndarray
    runs_u: np.ndarray
    runs_a2: np.ndarray
    runs_a3: np.ndarray
    n_particles: int
    n_runs: int
    delta: float | None
    epsilon: float | None
    restitution: str
    seed: int | None
    snapshots: np.ndarray | None = None
    snapshot_times: np.ndarray | None = None
    candidates: int = 0
    runs_collisions: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    law: dict | None = None
    theta0: float | None = None

    @property
    def collisions_per_particle(self) -> np.ndarray:
        """Mean number of collisions suffered by one particle up to ``t``."""
        return 2.0 * self.collisions / self.n_particles


def combine(results: Sequence[DSMCResult]) -> DSMCResult:
    """Merge results of independent runs with the same times and parameters.

    Errors come from the scatter of all runs (needs at least two runs in all).
    """
    if not results:
        raise InputError("results must be a non-empty sequence of DSMCResult")
    n_runs = sum(r.n_runs for r in results)
    if n_runs < 2:
        raise InputError(f"results must hold at least 2 runs in all to combine, got {n_runs} "
                         "(one run carries its own sampling errors)")
    first = results[0]
    for r in results[1:]:
        if r.t.shape != first.t.shape or not np.allclose(r.t, first.t):
            raise InputError("results must share the same times t")
        if r.n_particles != first.n_particles:
            raise InputError("results must share n_particles")
    ru = np.concatenate([r.runs_u for r in results])
    ra2 = np.concatenate([r.runs_a2 for r in results])
    ra3 = np.concatenate([r.runs_a3 for r in results])
    rc = np.concatenate([r.runs_collisions for r in results])
    return _assemble(first.t, ru, ra2, ra3, rc, first, sum(r.candidates for r in results), None)


def _assemble(t, ru, ra2, ra3, rc, proto, candidates, snaps, snap_times=None):
    """The result of ``n_runs`` runs: errors from their scatter, or for one run ``proto``'s."""
    n_runs = ru.shape[0]
    if n_runs > 1:
        k = math.sqrt(n_runs)
        u_err = ru.std(axis=0, ddof=1) / k
        a2_err = ra2.std(axis=0, ddof=1) / k
        a3_err = ra3.std(axis=0, ddof=1) / k
    else:
        u_err, a2_err, a3_err = proto.u_err, proto.a2_err, proto.a3_err
    return DSMCResult(
        t=t,
        u=ru.mean(axis=0),
        a2=ra2.mean(axis=0),
        a3=ra3.mean(axis=0),
        collisions=rc.mean(axis=0),
        u_err=u_err,
        a2_err=a2_err,
        a3_err=a3_err,
        runs_u=ru,
        runs_a2=ra2,
        runs_a3=ra3,
        n_particles=proto.n_particles,
        n_runs=n_runs,
        delta=proto.delta,
        epsilon=proto.epsilon,
        restitution=proto.restitution,
        seed=proto.seed,
        snapshots=snaps,
        snapshot_times=snap_times,
        candidates=candidates,
        runs_collisions=rc,
        law=proto.law,
        theta0=proto.theta0,
    )


# --------------------------------------------------------------------------- driver
def simulate(
    n_particles: int,
    times: Any,
    *,
    delta: float | None = None,
    epsilon: float | None = None,
    restitution: str | Callable = "exact",
    law: Any = None,
    initial_temperature: Any = None,
    seed: int | None = None,
    n_runs: int = 1,
    snapshot_times: Any = None,
    progress: bool | None = None,
    expansion_time: float | None = None,
) -> DSMCResult:
    """Simulate the homogeneous cooling of a granular gas by DSMC (see the module docstring).

    Parameters
    ----------
    n_particles : int
        Number of simulated particles per run, >= 2 (>= 1e4 for meaningful moments).
    times : array_like
        Times in units of ``tau_c(0)`` at which moments are recorded, >= 0 (any order,
        duplicates removed; returned sorted).
    delta : float, optional
        Dissipation parameter ``A alpha^(2/5) T0^(1/10)`` in (0, 1] for a velocity-dependent
        restitution law.  Exactly one of ``delta``, ``epsilon`` and ``law`` must be given.
    epsilon : float, optional
        Constant restitution coefficient in (0, 1] (the Haff reference case).
    restitution : str or callable
        Law ``x -> eps(x)`` for ``delta``: a name of :func:`granular_dating.physics.restitution.get`
        (``"exact"``, ``"fast"``, ``"series1"``, ``"series2"``) or a vectorised callable.
    law : law object, optional
        A restitution law of :mod:`granular_dating.physics.laws` (``Viscoelastic``,
        ``PowerLaw``, ``Exponential``, ``Tabulated``, ``Constant``).  A one-scale law runs at
        ``delta_eff = law.delta(initial_temperature)`` with ``law.restitution()`` (module
        docstring, *Restitution-law objects*); a ``Constant`` law is the ``epsilon=`` path.
    initial_temperature : Quantity, optional
        ``T0`` per unit mass (m2 / s2), or the 1-D speed dispersion ``sqrt(T0)`` (m / s);
        required with a law that has a scale, refused without ``law``.  Velocities and times
        stay in units of ``sqrt(T0)`` and ``tau_c(0)``.
    seed : int, optional
        Seed; runs are deterministic for a seed (``None``: fresh entropy).
    n_runs : int
        Number of independent runs (independent seeds spawned from ``seed``); their mean is
        returned with standard errors from their scatter.
    snapshot_times : array_like, optional
        Times (units of ``tau_c(0)``) at which to keep all velocities (units of
        ``sqrt(T0)``), e.g. as synthetic observations.  Memory ``O(n_particles)`` each.
    progress : bool, optional
        Show a progress bar; ``None`` (default) shows one only if the run lasts over 2 s.
    expansion_time : float, optional
        Expansion time ``t_e`` of a homologously expanding cloud, in units of ``tau_c(0)``
        (> 0, a plain number; ``docs/theory.md`` eqs. (E1)-(E9)); ``None`` (default): fixed
        volume.  Collision rates are multiplied by ``n(t)/n0 = (t_e/(t + t_e))^3`` and the
        peculiar velocities feel the drag ``dw/dt = -w/(t + t_e)`` (see *Expansion* in the
        module docstring: exact, no splitting error).

    Returns
    -------
    DSMCResult
        With arrays ``t``, ``u``, ``a2``, ``a3``, ``collisions``, ``u_err``, ``a2_err``, ...
    """
    n, n_runs = _check_counts(n_particles, n_runs)
    t_req = np.unique(check_array("times", times, low=0.0, high=1e15).ravel())
    if t_req.size == 0:
        raise InputError("times must contain at least one time >= 0")
    rule = _collision_rule(delta, epsilon, restitution, law, initial_temperature, n)
    if snapshot_times is not None:
        t_snap = np.unique(check_array("snapshot_times", snapshot_times, low=0.0, high=1e15))
    else:
        t_snap = np.zeros(0)
    clock = _Clock.of(np.union1d(t_req, t_snap), check_expansion_time(expansion_time))
    nt = t_req.size
    ru = np.empty((n_runs, nt))
    ra2 = np.empty((n_runs, nt))
    ra3 = np.empty((n_runs, nt))
    rc = np.empty((n_runs, nt))
    ue = np.empty(nt)
    a2e = np.empty(nt)
    snaps = np.empty((n_runs, t_snap.size, n, 3)) if t_snap.size else None
    total_cand = 0
    bar = tqdm(
        total=n_runs * clock.schedule.size,
        desc="dsmc",
        unit="record",
        disable=progress is False,
        delay=2.0 if progress is None else 0.0,
        leave=False,
    )
    try:
        for run, child in enumerate(np.random.SeedSequence(seed).spawn(n_runs)):
            out = (ru[run], ra2[run], ra3[run], rc[run])
            errors = (ue, a2e) if run == 0 else None
            total_cand += _one_run(n, child, rule, clock, t_req, t_snap, out, errors,
                                   None if snaps is None else snaps[run], bar, run)
    finally:
        bar.close()
    proto = DSMCResult(
        t=t_req, u=ru[0], a2=ra2[0], a3=ra3[0], collisions=rc[0], u_err=ue, a2_err=a2e,
        a3_err=np.full_like(ue, np.nan), runs_u=ru, runs_a2=ra2, runs_a3=ra3, n_particles=n,
        n_runs=n_runs,
        delta=rule.delta, epsilon=rule.epsilon, restitution=rule.name,
        seed=seed, law=rule.law_record, theta0=rule.theta0,
    )
    return _assemble(
        t_req, ru, ra2, ra3, rc, proto, total_cand, snaps, t_snap if t_snap.size else None,
    )


def _check_counts(n_particles: Any, n_runs: Any) -> tuple[int, int]:
    """``(n_particles, n_runs)`` as integers, or :class:`InputError` naming the range."""
    if isinstance(n_particles, bool) or not isinstance(n_particles, (int, np.integer)):
        raise InputError(f"n_particles must be an integer in [2, 1e8], got {n_particles!r}")
    n = int(check_scalar("n_particles", n_particles, low=2, high=1e8))
    if isinstance(n_runs, bool) or not isinstance(n_runs, (int, np.integer)):
        raise InputError(f"n_runs must be an integer in [1, 10000], got {n_runs!r}")
    return n, int(check_scalar("n_runs", n_runs, low=1, high=10000))


@dataclass(frozen=True)
class _Rule:
    """The collision rule of a run: constant ``eps_c`` or the tabulated law of ``delta``."""

    mode: int
    eps_c: float
    delta: float | None
    epsilon: float | None
    name: str
    table: np.ndarray
    i_lo: int
    shift: int
    theta0: float | None = None
    law_record: dict | None = None


def law_inputs(delta: Any, epsilon: Any, restitution: Any, law: Any,
               initial_temperature: Any) -> tuple[Any, Any, Any, float | None, dict | None,
                                                  bool]:
    """The restitution inputs of a simulation, checked: exactly one of ``delta``,
    ``epsilon`` and ``law`` (a law resolved to the other two by its shape); returns
    ``(epsilon, delta, restitution, theta0, law_record, trim)``."""
    law_record, theta0, trim = None, None, False
    if law is not None:
        epsilon, delta, restitution, theta0, law_record = _from_law(
            law, initial_temperature, delta, epsilon, restitution
        )
        trim = delta is not None
    elif initial_temperature is not None:
        raise InputError("initial_temperature is only used with law= (a restitution-law "
                         "object); delta= and epsilon= are dimensionless")
    if (delta is None) == (epsilon is None):
        raise InputError("give exactly one of delta= (in (0, 1]), epsilon= (in (0, 1]) and "
                         "law= (with initial_temperature=)")
    return epsilon, delta, restitution, theta0, law_record, trim


def law_name(restitution: Any, law: Any) -> str:
    """The name a result records for its restitution: the law's kind, else the named or
    callable restitution's name."""
    if law is not None:
        return str(law.kind)
    return restitution if isinstance(restitution, str) else getattr(
        restitution, "__name__", "callable")


def _collision_rule(delta: Any, epsilon: Any, restitution: Any, law: Any,
                    initial_temperature: Any, n: int) -> _Rule:
    """The checked restitution of :func:`simulate` (exactly one of ``delta``, ``epsilon``,
    ``law``), with its restitution table for ``n`` particles."""
    epsilon, delta, restitution, theta0, law_record, trim = law_inputs(
        delta, epsilon, restitution, law, initial_temperature)
    if epsilon is not None:
        eps_c = check_scalar("epsilon", epsilon, low=0.0, high=1.0, low_inclusive=False)
        return _Rule(_MODE_CONSTANT, eps_c, None, eps_c, "constant", np.ones(2), 0,
                     52 - TABLE_BITS, theta0, law_record)
    delta_f = check_scalar("delta", delta, low=0.0, high=DELTA_EFF_MAX if trim else 1.0,
                           low_inclusive=False)
    name = law_name(restitution, law)
    # energy only decreases from 3N/2 (T0 = 1 exactly), so |v_i| <= sqrt(3N) and
    # g_n <= 2 sqrt(3N) at all times: the table always covers every collision
    table, i_lo, shift = _eps_table(
        _resolve_law(restitution), delta_f, 2.0 * math.sqrt(3.0 * n) * (1 + 1e-9), trim=trim
    )
    return _Rule(_MODE_TABLE, 1.0, delta_f, None, name, table, i_lo, shift, theta0,
                 law_record)


@dataclass(frozen=True)
class _Clock:
    """Record times ``schedule`` (tau_c(0)), the collisional clock of each and the velocity
    scale there (``1`` and the same times at a fixed volume; module docstring, *Expansion*)."""

    schedule: np.ndarray
    clock: np.ndarray
    scale: np.ndarray
    expansion: float

    @classmethod
    def of(cls, schedule: np.ndarray, s_e: float | None) -> _Clock:
        if s_e is None:
            return cls(schedule, schedule, np.ones(schedule.size), 0.0)
        clock = (s_e / 3.0) * -np.expm1(3.0 * np.log1p(-schedule / (schedule + s_e)))
        return cls(schedule, clock, s_e / (schedule + s_e), s_e)


def _one_run(n: int, child: np.random.SeedSequence, rule: _Rule, clock: _Clock,
             t_req: np.ndarray, t_snap: np.ndarray, out: tuple[np.ndarray, ...],
             errors: tuple[np.ndarray, np.ndarray] | None, snaps: np.ndarray | None,
             bar: Any, run: int) -> int:
    """One run of :func:`simulate` from its seed: fills ``out = (u, a2, a3, collisions)`` at
    ``t_req``, the error estimates ``errors = (u_err, a2_err)`` when given, the velocities at
    ``t_snap``; returns the number of candidate pairs tried."""
    ru, ra2, ra3, rc = out
    v = maxwellian_sample(n, np.random.Generator(np.random.PCG64(child)))
    rng = child.spawn(1)[0].generate_state(4, dtype=np.uint64)
    t_now = 0.0
    ncoll = total_cand = clamped = k_out = k_snap = 0
    nt = t_req.size
    for k_sched, t_target in enumerate(clock.schedule):
        while True:
            t_now, acc, cand, clp = _advance(
                v, t_now, float(clock.clock[k_sched]), _CHUNK, rng, rule.mode, rule.eps_c,
                rule.table, rule.i_lo, rule.shift, clock.expansion,
            )
            ncoll += acc
            total_cand += cand
            clamped += clp
            if cand < _CHUNK:
                break
        scale = clock.scale[k_sched]
        if k_out < nt and t_req[k_out] == t_target:
            u, a2, a3, u_err, a2_err = moments_from_power_sums(_power_sums(v), n)
            ru[k_out], ra2[k_out], ra3[k_out] = u * scale**2, a2, a3
            rc[k_out] = ncoll
            if errors is not None:
                errors[0][k_out], errors[1][k_out] = u_err * scale**2, a2_err
            k_out += 1
        if k_snap < t_snap.size and t_snap[k_snap] == t_target:
            snaps[k_snap] = (v - v.mean(axis=0)) * scale
            k_snap += 1
        bar.update(1)
    if clamped:
        logger.warning("dsmc: %d collisions beyond the restitution table", clamped)
    logger.debug("dsmc run %d: %d collisions", run, ncoll)
    return total_cand

__all__ = [
    "simulate",
    "combine",
    "DSMCResult",
    "impact_parameter",
    "maxwellian_sample",
    "moments_from_power_sums",
    "eps_interpolated",
    "RATE_CONSTANT",
]
