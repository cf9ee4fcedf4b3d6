"""Kinetic model of a mixture of grain sizes: per-class temperatures ``T_k(t)`` and ``a2_k(t)``.

``K`` classes of one material (masses ``m_k ~ R_k^3``), number fractions ``x_k``, all
Maxwellian at one temperature ``T0`` at ``t = 0`` (``T_k = m_k <|v - <v>_k|^2>/3``).  Each
class is a Sonine-corrected Maxwellian ``f_k = Maxwellian_k (1 + a2_k S2(c_k^2))`` (model
``"closure"``), with also ``a3_k S3`` (``"closure3"``), or a Maxwellian (``"maxwell"``,
``a2_k = 0``).  The moment equations
(``docs/mixtures.md``), with time in units of ``tau_c(0)``, the mean collision time per grain
of the mixture at ``t = 0``, are

    d ln T_i/dt = sum_j nu~_ij M2_ij / (3 theta_ij),
    d a2_i/dt   = sum_j nu~_ij M4_ij / (15 theta_ij^2) - 2 (1 + a2_i) d ln T_i/dt,
    dN_i/dt     = sum_j nu~_ij M0_ij,

with ``theta_ij = s_i/(s_i + s_j)``, ``s_k = T_k/m_k``, ``nu~_ij = x_j (R_i + R_j)^2
sqrt(s_i + s_j) / Z`` (``Z`` makes the mean rate 1 at ``t = 0``) and the exact pair moments
``M_P`` of :mod:`granular_dating.physics.mixture_moments` (exact in the Sonine coefficients
and in ``eps``).  The restitution of a pair is ``eps(delta'_ij s^(1/5))`` at the normal
relative speed ``sqrt(s_i + s_j) s`` with

    delta'_ij = delta (alpha_ij/alpha_00)^(2/5) ((s_i + s_j) m_0/T0)^(1/10),
    alpha_ij ~ sqrt(R_i R_j/(R_i + R_j)) / (m_i m_j/(m_i + m_j)),

the viscoelastic pair scaling (for any one-scale law: ``v_c`` of a pair scales as
``(alpha_00/alpha_ij)^2``).  For one class the models are the monodisperse ``"closure"`` and
``"closure3"``.

The speed integrals are tabulated once per law as piecewise Chebyshev series in
``sqrt(delta')`` (checked against direct quadrature at points between the nodes); the ODE is
solved in ``ln(1 + t)`` with LSODA.  Model ``"closure3"`` adds ``a3_k`` (``<v^6>_k =
105 s_k^3 (1 + 3 a2_k - a3_k)``) and is the one measured to agree with direct simulation
(``docs/mixtures.md``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.polynomial import chebyshev
from scipy.integrate import solve_ivp

from ..base.validation import InputError, check_array, check_choice, check_scalar
from ..physics import mixture_moments as mm
from ..physics.laws import Constant, Viscoelastic, is_law
from ..physics.moments import DELTA_PRIME_MAX, law_limits, resolve_restitution
from . import mixture_kernel as _kernel

logger = logging.getLogger(__name__)

#: Names accepted by ``evolve_mixture(model=...)`` and their Sonine level (0: Maxwellian
#: classes, 1: ``a2_k``, 2: ``a2_k`` and ``a3_k``).
MIXTURE_MODELS: dict[str, int] = {"closure": 1, "closure3": 2, "maxwell": 0}

#: Largest time (units of tau_c(0)).
T_MAX: float = 1e15

#: Default relative tolerance of the ODE solver.
DEFAULT_RTOL: float = 1e-7

#: Piecewise Chebyshev table of the speed integrals: degree per piece, initial pieces in
#: ``r = sqrt(delta')``, relative tolerance at the points between the nodes (absolute floor
#: ``TABLE_FLOOR`` times each integral's largest magnitude), narrowest piece.
TABLE_DEGREE: int = 20
TABLE_PIECES: int = 8
TABLE_RTOL: float = 1e-10
TABLE_FLOOR: float = 1e-12
TABLE_MIN_WIDTH: float = 1e-3


# ----------------------------------------------------------------------------- tables
@dataclass(frozen=True)
class SpeedTable:
    """The inelastic speed integrals ``I_jk(delta')`` (``j >= 1``) of one law.

    ``I_jk = scale(delta') * F_jk(sqrt(delta'))`` with ``scale = delta'`` for laws with
    ``eps(0) = 1`` (the integrals vanish like ``delta'``) and 1 otherwise; ``F`` piecewise
    Chebyshev on ``[edges[i], edges[i+1]]`` in ``r``; ``constant`` for constant ``eps``.
    """

    jk: np.ndarray
    cheb: np.ndarray | None
    edges: np.ndarray | None
    divide: bool
    delta_prime_max: float
    constant: np.ndarray | None = None

    def many(self, delta_prime: np.ndarray) -> np.ndarray:
        """``I_jk`` at ``M`` values of ``delta'``: shape ``(M, n_jk)``."""
        dp = np.asarray(delta_prime, dtype=float).reshape(-1)
        if self.constant is not None:
            return np.broadcast_to(self.constant, (dp.size, self.constant.size))
        dp = np.clip(dp, 0.0, self.delta_prime_max)
        r = np.sqrt(dp)
        i = np.clip(np.searchsorted(self.edges, r, side="right") - 1, 0, self.cheb.shape[0] - 1)
        a, b = self.edges[i], self.edges[i + 1]
        z = np.clip((2.0 * r - a - b) / (b - a), -1.0, 1.0)
        basis = np.cos(np.arange(self.cheb.shape[1])[None, :] * np.arccos(z)[:, None])
        vals = np.einsum("mk,mkc->mc", basis, self.cheb[i])
        return vals * dp[:, None] if self.divide else vals


def _build_table(eps: Any, dp_max: float) -> SpeedTable:
    """Adaptive piecewise Chebyshev table of the speed integrals (halving bad pieces)."""
    jk = mm.all_jk()
    if isinstance(eps, float):
        return SpeedTable(jk, None, None, False, math.inf,
                          constant=mm.speed_integrals(0.0, eps, jk))
    divide = abs(1.0 - float(np.asarray(eps(np.zeros(1)))[0])) < 1e-12
    deg, n = TABLE_DEGREE, TABLE_DEGREE + 1
    zn = np.cos(np.pi * (np.arange(n) + 0.5) / n)
    zm = np.cos(np.pi * np.arange(1, n) / n)

    def values(r: np.ndarray) -> np.ndarray:
        v = mm.speed_integrals(r**2, eps, jk)
        if divide:
            v = v / np.maximum(r**2, 1e-300)[:, None]
        return v

    r_max = math.sqrt(dp_max)
    grid = np.linspace(1e-4, r_max, 65)
    floor = TABLE_FLOOR * np.maximum(np.max(np.abs(values(grid)), axis=0), 1e-300)
    cuts = np.linspace(0.0, r_max, TABLE_PIECES + 1)
    todo = list(zip(cuts[:-1], cuts[1:], strict=True))
    done: list[tuple[float, float, np.ndarray]] = []
    while todo:
        a, b = todo.pop()
        half, mid = 0.5 * (b - a), 0.5 * (a + b)
        coef = chebyshev.chebfit(zn, values(mid + half * zn), deg)
        check = values(mid + half * zm)
        err = np.abs(chebyshev.chebval(zm, coef).T - check)
        if np.any(err > TABLE_RTOL * np.abs(check) + floor) and (b - a) > TABLE_MIN_WIDTH:
            todo += [(mid, b), (a, mid)]
            continue
        done.append((a, b, coef))
    done.sort(key=lambda item: item[0])
    edges = np.array([a for a, _, _ in done] + [done[-1][1]])
    cheb = np.stack([c for _, _, c in done])  # (pieces, n, n_jk)
    logger.debug("mixture speed table: %d pieces", len(done))
    return SpeedTable(jk, cheb, edges, divide, dp_max)


@lru_cache(maxsize=16)
def speed_table(restitution: Any) -> SpeedTable:
    """The cached :class:`SpeedTable` of a restitution law (``"exact"``, a float, a shape)."""
    eps = resolve_restitution(restitution)
    dp_max = math.inf if isinstance(eps, float) else law_limits(eps)[1]
    if not math.isfinite(dp_max):
        dp_max = DELTA_PRIME_MAX
    return _build_table(eps, dp_max)


# ----------------------------------------------------------------------------- set-up
@dataclass(frozen=True)
class MixtureSetup:
    """Everything about a mixture that does not change in time (plain floats).

    Attributes
    ----------
    radii, fractions, masses : ndarray, shape (K,)
        Radii and masses relative to class 0, number fractions (sum 1).
    delta : float
        ``delta`` of class 0 with itself at ``T0`` (``delta_eff`` of a one-scale law).
    restitution : str, float or callable
        The law ``eps(x)`` of the pair ``(0, 0)``.
    rate : ndarray, shape (K, K)
        ``x_j (R_i + R_j)^2 / Z``: times ``sqrt(s_i + s_j)`` (in ``T0/m_0``) the collision
        frequency of a grain ``i`` with class ``j`` in units of ``1/tau_c(0)``.
    dscale : ndarray, shape (K, K)
        ``delta (alpha_ij/alpha_00)^(2/5)``: times ``(s_i + s_j)^(1/10)`` it is ``delta'_ij``.
    mu : ndarray, shape (K, K)
        ``m_j/(m_i + m_j)``.
    """

    radii: np.ndarray
    fractions: np.ndarray
    masses: np.ndarray
    delta: float
    restitution: Any
    rate: np.ndarray
    dscale: np.ndarray
    mu: np.ndarray

    @property
    def K(self) -> int:
        return int(self.radii.size)

    def delta_prime(self, u: np.ndarray) -> np.ndarray:
        """``delta'_ij`` (K, K) at the reduced temperatures ``u_k = T_k/T0``."""
        s = np.asarray(u, dtype=float) / self.masses
        return self.dscale * (s[:, None] + s[None, :]) ** 0.1


def make_setup(delta: float, radii: Any, fractions: Any, restitution: Any) -> MixtureSetup:
    """Check the mixture's parameters and build its :class:`MixtureSetup`."""
    r = check_array("radii", radii, low=0.0)
    x = check_array("fractions", fractions, low=0.0)
    if r.ndim != 1 or r.size < 1:
        raise InputError("radii must be a 1-D sequence of at least one positive radius")
    if x.shape != r.shape:
        raise InputError(f"fractions must have one value per radius ({r.size}), got {x.size}")
    if np.any(r <= 0):
        raise InputError("radii must be > 0 (relative to class 0)")
    if not np.sum(x) > 0:
        raise InputError("fractions must be >= 0 with a positive sum")
    if abs(float(np.sum(x)) - 1.0) > 1e-6:
        raise InputError(f"fractions must sum to 1 (number fractions), got {np.sum(x):.8g}")
    r = r / r[0]
    x = x / np.sum(x)
    m = r**3
    sig = r[:, None] + r[None, :]
    s0 = 1.0 / m[:, None] + 1.0 / m[None, :]
    z = float(np.sum(x[:, None] * x[None, :] * sig**2 * np.sqrt(s0)))
    rate = x[None, :] * sig**2 / z
    r_eff = r[:, None] * r[None, :] / sig
    m_eff = m[:, None] * m[None, :] / (m[:, None] + m[None, :])
    alpha = np.sqrt(r_eff) / m_eff
    dscale = delta * (alpha / alpha[0, 0]) ** 0.4
    mu = m[None, :] / (m[:, None] + m[None, :])
    return MixtureSetup(r, x, m, delta, restitution, rate, dscale, mu)


# ----------------------------------------------------------------------------- right-hand side
@lru_cache(maxsize=4)
def _structure(level: int) -> tuple[np.ndarray, ...]:
    """The sparse reduction for one Sonine ``level``, with the powers of ``mu`` kept apart.

    Returns ``(order, exponents, ptr, cols, coef, elastic)``: monomial ``m`` (order index
    ``order[m]``, exponents of ``a2_i, a2_j, a3_i, a3_j, p, q``) has the entries
    ``ptr[m]:ptr[m+1]`` over the integral columns ``cols`` (the table's ``(j, k)``, then the
    elastic ones, values ``elastic``) with ``coef[e, im]`` multiplying ``mu^im``.
    """
    terms = mm.pair_terms()
    inel = [tuple(v) for v in mm.all_jk().tolist()]
    el = sorted({tuple(v) for t in terms.values() for v in t.jk.tolist() if v[0] == 0})
    combined = {jk: c for c, jk in enumerate(inel + el)}
    n_im = 1 + max(int(t.monomials[:, 6].max()) for t in terms.values())
    merged: dict[tuple[int, ...], dict[int, np.ndarray]] = {}
    for index, (order, t) in enumerate(sorted(terms.items())):
        if level < 2 and order == 6:
            continue
        col_of = [combined[tuple(v)] for v in t.jk.tolist()]
        for row, mono in zip(t.coef, t.monomials, strict=True):
            if (level == 0 and np.any(mono[:4])) or (level == 1 and np.any(mono[2:4])):
                continue
            entry = merged.setdefault((index, *mono[:6].tolist()), {})
            for c in np.nonzero(row)[0]:
                entry.setdefault(col_of[c], np.zeros(n_im))[mono[6]] += row[c]
    orders, exps, ptr, cols, coefs = [], [], [0], [], []
    for key, entry in merged.items():
        orders.append(key[0])
        exps.append(key[1:])
        for c, v in sorted(entry.items()):
            cols.append(c)
            coefs.append(v)
        ptr.append(len(cols))
    return (np.array(orders, dtype=np.int64), np.array(exps, dtype=np.int64),
            np.array(ptr, dtype=np.int64), np.array(cols, dtype=np.int64), np.array(coefs),
            np.array([mm.gaussian_moment(k) for _, k in el]))


class _Rhs:
    """The moment equations of one mixture, evaluated by :func:`.mixture_kernel.rates`."""

    def __init__(self, setup: MixtureSetup, level: int, table: SpeedTable) -> None:
        self.setup, self.level, self.table = setup, level, table
        order, exps, ptr, cols, coef, self.elastic = _structure(level)
        mu_pow = setup.mu.reshape(-1)[:, None] ** np.arange(coef.shape[1])[None, :]
        self.mono = (order, exps, ptr, cols, np.ascontiguousarray(mu_pow @ coef.T))
        if table.constant is not None:
            self.tab = (np.zeros((1, 1, table.jk.shape[0])), np.array([0.0, 1.0]), False,
                        math.inf, np.asarray(table.constant, dtype=float).reshape(-1))
        else:
            self.tab = (table.cheb, table.edges, table.divide, table.delta_prime_max,
                        np.zeros(0))
        self.moments = np.zeros((4, setup.K, setup.K))

    def rates(self, u: np.ndarray, a2: np.ndarray, a3: np.ndarray | None = None) -> np.ndarray:
        """``(d ln u_i/dt, d a2_i/dt, d a3_i/dt, dN_i/dt)`` stacked (4K), in units of
        ``1/tau_c(0)``; :attr:`moments` then holds ``M_0, M_2, M_4, M_6`` of every pair."""
        st = self.setup
        a3 = np.zeros(st.K) if a3 is None else a3
        return _kernel.rates(np.ascontiguousarray(u, dtype=float),
                             np.ascontiguousarray(a2, dtype=float),
                             np.ascontiguousarray(a3, dtype=float), self.level, st.masses,
                             st.rate, st.dscale, *self.tab, self.elastic, *self.mono,
                             self.moments)


# ----------------------------------------------------------------------------- solve
@dataclass(frozen=True)
class MixtureEvolution:
    """The solution of :func:`evolve_mixture`.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Times in units of ``tau_c(0)``.
    u : ndarray, shape (K, n)
        ``T_k/T0`` (partial temperatures, ``T_k = m_k <|v - <v>_k|^2>/3``).
    a2 : ndarray, shape (K, n)
        Sonine coefficients of the classes (zero for ``"maxwell"``).
    a3 : ndarray, shape (K, n)
        Third Sonine coefficients (``"closure3"``; zero otherwise).
    collisions : ndarray, shape (n,)
        Cumulative collisions per grain, averaged over the mixture (number weighted).
    collisions_by_class : ndarray, shape (K, n)
        Cumulative collisions per grain of each class.
    radii, fractions, masses : ndarray, shape (K,)
        Relative to class 0; number fractions.
    delta : float
        ``delta`` of class 0 with itself at ``T0`` (NaN for a constant law).
    model : str
    """

    t: np.ndarray
    u: np.ndarray
    a2: np.ndarray
    a3: np.ndarray
    collisions: np.ndarray
    collisions_by_class: np.ndarray
    radii: np.ndarray
    fractions: np.ndarray
    masses: np.ndarray
    delta: float
    model: str

    @property
    def ratio(self) -> np.ndarray:
        """``T_k/T_0`` (K, n): the temperatures relative to class 0."""
        return self.u / self.u[0]

    @property
    def dispersion(self) -> np.ndarray:
        """``T_k/(m_k T0)`` (K, n): the velocity variance per component in ``T0/m_0``."""
        return self.u / self.masses[:, None]


def solve(t: np.ndarray, setup: MixtureSetup, model: str = "closure3", *,
          rtol: float = DEFAULT_RTOL, initial_u: Any = None
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Integrate the mixture's moment equations.

    Parameters
    ----------
    t : ndarray
        Sorted distinct times ``>= 0`` (units of ``tau_c(0)``, the mean collision time of the
        mixture with every class at ``T0``).
    setup : MixtureSetup
    model : str
        One of :data:`MIXTURE_MODELS`.
    rtol : float
        Relative tolerance of LSODA.
    initial_u : array_like, optional
        ``T_k(0)/T0`` (default all 1; the time unit stays that of all classes at ``T0``).

    Returns
    -------
    u, a2, a3, collisions : ndarray, shape (K, n) each
    """
    K = setup.K
    level = MIXTURE_MODELS[check_choice("model", model, tuple(MIXTURE_MODELS))]
    rhs_obj = _Rhs(setup, level, speed_table(setup.restitution))
    u0 = np.ones(K) if initial_u is None else check_array("initial_u", initial_u, low=0.0)
    if u0.shape != (K,) or np.any(u0 <= 0):
        raise InputError(f"initial_u must hold {K} positive values")
    dp0 = float(np.max(setup.delta_prime(u0)))
    if dp0 > rhs_obj.table.delta_prime_max:
        raise InputError(f"delta must give delta'_ij <= {rhs_obj.table.delta_prime_max:g} for "
                         f"every pair at T0 (largest {dp0:.4g} here); lower delta")
    a2_scale = max(float(np.max(setup.dscale)), 1e-3)
    # state blocks: ln u, then a2 (level >= 1), a3 (level 2), then the collision counts
    blocks = [0] + ([1] if level >= 1 else []) + ([2] if level == 2 else []) + [3]
    keep = np.concatenate([np.arange(b * K, (b + 1) * K) for b in blocks])
    zeros = np.zeros(K)

    def rhs(tau: float, y: np.ndarray) -> np.ndarray:
        a2 = y[K:2 * K] if level >= 1 else zeros
        a3 = y[2 * K:3 * K] if level == 2 else zeros
        return rhs_obj.rates(np.exp(y[:K]), a2, a3)[keep] * math.exp(tau)

    tau = np.log1p(t)
    n_state = len(blocks) * K
    y0 = np.concatenate([np.log(u0), np.zeros(n_state - K)])
    out = np.tile(y0[:, None], (1, t.size))
    pos = tau > 0
    if np.any(pos):
        atol = np.full(n_state, rtol * 1e-3)
        atol[K:n_state - K] *= a2_scale
        sol = solve_ivp(rhs, (0.0, float(tau[-1])), y0, method="LSODA", t_eval=tau[pos],
                        rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"mixture ODE failed: {sol.message}")
        out[:, pos] = sol.y
    u = np.exp(out[:K])
    a2 = out[K:2 * K] if level >= 1 else np.zeros_like(u)
    a3 = out[2 * K:3 * K] if level == 2 else np.zeros_like(u)
    return u, a2, a3, out[-K:]


def _law_restitution(law: Any, delta: Any, initial_temperature: Any) -> tuple[float, Any]:
    """``(delta, restitution)`` of a law of :mod:`granular_dating.physics.laws`."""
    if not is_law(law):
        raise InputError(f"law must be a restitution law of granular_dating.physics.laws, "
                         f"got {type(law).__name__}")
    if isinstance(law, Constant):
        return float("nan"), law.value
    if initial_temperature is not None:
        if delta is not None:
            raise InputError("give either delta or initial_temperature= with law=, not both")
        delta = law.delta(initial_temperature)
    if delta is None:
        raise InputError(f"law= of kind {law.kind!r} needs delta (its delta_eff for class 0 "
                         "at T0) or initial_temperature= (m2/s2, class 0)")
    shape = "exact" if isinstance(law, Viscoelastic) else law.restitution()
    return check_scalar("delta", delta, low=0.0, low_inclusive=False), shape


def evolve_mixture(t: Any, delta: float | None, radii: Any, fractions: Any,
                   model: str = "closure3", law: Any = None, *,
                   initial_temperature: Any = None, rtol: float = DEFAULT_RTOL
                   ) -> MixtureEvolution:
    """Free cooling of a mixture of grain sizes: ``T_k(t)/T0`` and ``a2_k(t)`` per class.

    Parameters
    ----------
    t : array_like
        Times since the impact in units of ``tau_c(0)``, the mean collision time per grain of
        the mixture at ``t = 0`` (all classes Maxwellian at ``T0``); ``>= 0``, any order.
    delta : float
        ``delta = A alpha_00^(2/5) (T0/m_0)^(1/10)`` of class 0 with itself at ``T0``
        (dimensionless, > 0).  With a one-scale ``law``, its ``delta_eff`` for class 0
        (or give ``initial_temperature``); ignored (may be ``None``) for a constant law.
    radii : array_like, shape (K,)
        Grain radii; divided by ``radii[0]`` (only ratios matter).  Masses scale as ``R^3``.
    fractions : array_like, shape (K,)
        Number fractions (>= 0, sum 1).
    model : str
        ``"closure3"`` (default): Sonine-corrected Maxwellian classes with ``a2_k`` and
        ``a3_k``; ``"closure"``: ``a2_k`` only; ``"maxwell"``: Maxwellian classes
        (``a2_k = 0``).  Measured against the mixture DSMC in ``docs/mixtures.md``.
    law : restitution law, optional
        A law of :mod:`granular_dating.physics.laws` (default: the exact viscoelastic contact
        law), with the pair scaling of the viscoelastic law (``v_c`` of a pair scaled by
        ``(alpha_00/alpha_ij)^2``).
    initial_temperature : Quantity or float, optional
        ``T0/m_0`` of class 0 (m2/s2) for a one-scale ``law``: then ``delta = law.delta(T0)``.
    rtol : float
        Relative tolerance of the ODE solver.

    Returns
    -------
    MixtureEvolution
        ``.t``, ``.u`` (K, n), ``.a2`` (K, n), ``.collisions`` (n,).

    Raises
    ------
    InputError
        Bad input, naming the parameter and its range.
    """
    model = check_choice("model", model, tuple(MIXTURE_MODELS))
    if law is None:
        if initial_temperature is not None:
            raise InputError("initial_temperature= is used only with law=")
        d = check_scalar("delta", delta, low=0.0, low_inclusive=False)
        restitution: Any = "exact"
    else:
        d, restitution = _law_restitution(law, delta, initial_temperature)
    setup = make_setup(1.0 if math.isnan(d) else d, radii, fractions, restitution)
    rtol_f = check_scalar("rtol", rtol, low=1e-13, high=1e-2)
    t_arr = check_array("t", t, low=0.0, high=T_MAX)
    uniq, inverse = np.unique(t_arr.ravel(), return_inverse=True)
    u, a2, a3, n = solve(uniq, setup, model, rtol=rtol_f)
    shape = (setup.K,) + t_arr.shape
    u, a2, a3, n = (v[:, inverse].reshape(shape) for v in (u, a2, a3, n))
    mean_n = np.tensordot(setup.fractions, n, axes=1)
    return MixtureEvolution(t=t_arr, u=u, a2=a2, a3=a3, collisions=mean_n,
                            collisions_by_class=n,
                            radii=setup.radii, fractions=setup.fractions, masses=setup.masses,
                            delta=d, model=model)


# ----------------------------------------------------------------------------- fast path
#: The pair tables of :func:`mixture_forward`: every ordered pair's moments ``M_P`` (P = 0, 2,
#: 4, 6) split into the nine products of ``(1, a2_i, a3_i) x (1, a2_j, a3_j)`` (in which they
#: are exactly bilinear), each a tensor Chebyshev series in ``x = ln(u_i/u_j)`` (pieces of
#: width ``FAST_WX`` on ``[-FAST_XMAX, FAST_XMAX]``) and ``r = sqrt(delta'_ij)`` (pieces of
#: width ``FAST_WR``), of degrees ``FAST_NX - 1`` and ``FAST_NR - 1``.  Pieces are built when
#: an integration first needs them and kept (per radii and law).
FAST_NX: int = 6
FAST_NR: int = 6
FAST_WX: float = 0.25
FAST_WR: float = 0.1
FAST_XMAX: float = 20.0


def _cheb_inverse(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev points of the first kind ``z_k`` (n) and ``M`` with ``c = M f(z)``."""
    z = np.cos(np.pi * (np.arange(n) + 0.5) / n)
    m = (2.0 / n) * np.cos(np.outer(np.arange(n), np.arccos(z)))
    m[0] *= 0.5
    return z, m


@lru_cache(maxsize=8)
def _order_parts(restitution: Any) -> tuple[tuple[np.ndarray, ...], ...]:
    """Per order: ``(monomial exponents, combo index, coef (n_mono, n_jk), jk columns)``."""
    table = speed_table(restitution)
    col_of = {tuple(v): c for c, v in enumerate(table.jk.tolist())}
    parts = []
    for order in mm.ORDERS:
        t = mm.pair_terms()[order]
        combo = (3 * np.where(t.monomials[:, 0] > 0, 1, np.where(t.monomials[:, 2] > 0, 2, 0))
                 + np.where(t.monomials[:, 1] > 0, 1, np.where(t.monomials[:, 3] > 0, 2, 0)))
        # column in the table (>= 0) or elastic Gaussian moment (-1, value in 'elastic')
        cols = np.array([col_of.get(tuple(v), -1) for v in t.jk.tolist()])
        elastic = np.array([mm.gaussian_moment(int(k)) if j == 0 else 0.0
                            for j, k in t.jk.tolist()])
        parts.append((t.monomials, combo, t.coef, cols, elastic))
    return tuple(parts)


class PairTables:
    """The lazily built pair tables of one mixture's radii and law (see :data:`FAST_NX`)."""

    def __init__(self, radii: np.ndarray, restitution: Any) -> None:
        self.restitution = restitution
        self.table = speed_table(restitution)
        m = radii**3
        K = radii.size
        self.K = K
        self.lnm = np.log(m[:, None] / m[None, :]).reshape(-1)
        self.mu = (m[None, :] / (m[:, None] + m[None, :])).reshape(-1)
        self.r_max = (math.sqrt(self.table.delta_prime_max)
                      if math.isfinite(self.table.delta_prime_max) else FAST_WR)
        self.nx_pieces = int(round(2 * FAST_XMAX / FAST_WX))
        self.nr_pieces = max(1, int(math.ceil(self.r_max / FAST_WR - 1e-9)))
        r_eff = radii[:, None] * radii[None, :] / (radii[:, None] + radii[None, :])
        alpha = np.sqrt(r_eff) / (m[:, None] * m[None, :] / (m[:, None] + m[None, :]))
        #: ``(alpha_ij/alpha_00)^(2/5)``: times ``delta`` the ``dscale`` of :class:`MixtureSetup`
        self.alpha_ratio = (alpha / alpha[0, 0]) ** 0.4
        self.index = np.full((K * K, self.nx_pieces, self.nr_pieces), -1, dtype=np.int64)
        self.coef = np.zeros((16, FAST_NR + 1, 36 * FAST_NX))
        self.n_used = 0
        self._zx, self._mx = _cheb_inverse(FAST_NX)
        self._zr, self._mr = _cheb_inverse(FAST_NR)

    def _values(self, pair: int, x: np.ndarray, r: np.ndarray) -> np.ndarray:
        """The exact ``G[P, c]`` of one ordered pair on a grid, split as ``G = G_el(x) +
        d G_in(x, r)``: shape (2, 4, 9, len(x), len(r)), ``[0]`` the inelastic part ``G_in``
        (``d = delta'`` for laws with ``eps(0) = 1``, else 1), ``[1]`` the elastic ``G_el``."""
        theta = 1.0 / (1.0 + np.exp(-(x - self.lnm[pair])))
        p, q = np.sqrt(theta), np.sqrt(1.0 - theta)
        dp = r**2
        ints = self.table.many(dp)  # (n_r, n_jk)
        if self.table.divide:
            ints = ints / dp[:, None]
        out = np.zeros((2, 4, 9, x.size, r.size))
        for o, (mono, combo, coef, cols, elastic) in enumerate(_order_parts(self.restitution)):
            inel = np.where(cols[None, :] >= 0, ints[:, np.maximum(cols, 0)], 0.0)
            b_in = inel @ coef.T  # (n_r, n_mono)
            b_el = elastic @ coef.T  # (n_mono,)
            f = (p[:, None] ** mono[None, :, 4] * q[:, None] ** mono[None, :, 5]
                 * self.mu[pair] ** mono[None, :, 6])  # (n_x, n_mono)
            for c in range(9):
                sel = combo == c
                if np.any(sel):
                    out[0, o, c] = f[:, sel] @ b_in[:, sel].T
                    out[1, o, c] = (f[:, sel] @ b_el[sel])[:, None]
        return out

    def build(self, pair: int, ix: int, ir: int) -> None:
        """Build the piece ``(ix, ir)`` of ``pair`` (no-op if it exists or is off the grid)."""
        if not (0 <= ix < self.nx_pieces and 0 <= ir < self.nr_pieces):
            return
        if self.index[pair, ix, ir] >= 0:
            return
        x0 = -FAST_XMAX + ix * FAST_WX
        r0 = ir * FAST_WR
        x = x0 + 0.5 * FAST_WX * (1.0 + self._zx)
        r = r0 + 0.5 * FAST_WR * (1.0 + self._zr)
        vals = self._values(pair, x, r)
        coef = np.einsum("ak,eocki,bi->eboca", self._mx, vals, self._mr)
        if self.n_used == self.coef.shape[0]:
            self.coef = np.concatenate([self.coef, np.zeros_like(self.coef)])
        coef = coef.reshape(2, FAST_NR, 36 * FAST_NX)
        # rows 0..NR-1: the inelastic part per r degree; row NR: the elastic part (degree 0)
        self.coef[self.n_used, :FAST_NR] = coef[0]
        self.coef[self.n_used, FAST_NR] = coef[1, 0]
        self.index[pair, ix, ir] = self.n_used
        self.n_used += 1

    def build_around(self, pair: int, ix: int, ir: int) -> None:
        """Build the piece ``(ix, ir)`` of ``pair`` and its neighbours."""
        for dx in (0, -1, 1):
            for dr in (0, -1, 1):
                self.build(pair, ix + dx, ir + dr)


#: Tolerances of :func:`mixture_forward`'s integrator (relative, on ``ln u``, ``a2``, ``a3``
#: and the collision counts; absolute floor ``FAST_ATOL`` on ``a2`` and ``a3``), first step
#: and largest step in ``ln(1 + t)``.  Its stated error (``docs/mixtures.md``) is checked by
#: ``tests/test_mixture_fast.py``.
FAST_RTOL: float = 3e-6
FAST_ATOL: float = 3e-7
FAST_H0: float = 1e-2
FAST_HMAX: float = 1.0
FAST_MAX_STEPS: int = 20000
#: Laws :func:`mixture_forward` refuses: ``eps`` with a kink (``min(1, (v/v_c)^-p)``, PCHIP
#: nodes) makes the speed integrals too rough for its tables in ``sqrt(delta')`` (1.2 % in
#: ``u`` measured for the power law, ``tests/test_mixture_fast.py``).
FAST_REFUSED_LAWS: tuple[str, ...] = ("power", "tabulated")

_PAIR_TABLES: dict[tuple[Any, tuple[float, ...]], PairTables] = {}


def pair_tables(radii: np.ndarray, restitution: Any = "exact") -> PairTables:
    """The cached :class:`PairTables` of relative ``radii`` and a law (at most 32 kept)."""
    key = (restitution, tuple(float(r) for r in radii))
    tab = _PAIR_TABLES.get(key)
    if tab is None:
        if len(_PAIR_TABLES) >= 32:
            _PAIR_TABLES.pop(next(iter(_PAIR_TABLES)))
        tab = _PAIR_TABLES[key] = PairTables(np.asarray(radii, dtype=float), restitution)
    return tab


def _fast_inputs(t: Any, delta: Any, radii: Any, fractions: Any
                 ) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """Checked plain-float inputs of :func:`mixture_forward` (one-line :class:`InputError`)."""
    t_arr = np.asarray(t, dtype=float)
    r = np.asarray(radii, dtype=float)
    x = np.asarray(fractions, dtype=float)
    if t_arr.ndim != 1 or not np.all(np.isfinite(t_arr)) or (t_arr.size and (
            t_arr[0] < 0 or t_arr[-1] > T_MAX)):
        raise InputError(f"t must be a 1-D array of finite times in [0, {T_MAX:g}] tau_c(0)")
    if t_arr.size > 1 and np.any(t_arr[1:] < t_arr[:-1]):
        raise InputError("t must be sorted in increasing order")
    if r.ndim != 1 or r.size < 1 or not np.all(np.isfinite(r)) or np.any(r <= 0):
        raise InputError("radii must be a 1-D sequence of finite radii > 0 (relative to class 0)")
    if x.shape != r.shape or not np.all(np.isfinite(x)) or np.any(x < 0):
        raise InputError(f"fractions must be {r.size} finite number fractions >= 0 (one per "
                         "radius)")
    if abs(float(np.sum(x)) - 1.0) > 1e-6:
        raise InputError(f"fractions must sum to 1 (number fractions), got {np.sum(x):.8g}")
    return t_arr, delta, r / r[0], x / np.sum(x)


def mixture_forward(t: Any, delta: float | None, radii: Any, fractions: Any, law: Any = None,
                    *, initial_temperature: Any = None, collisions: bool = False
                    ) -> tuple[np.ndarray, ...]:
    """Hot-loop forward model of a fit: ``T_k/T0`` and ``a2_k`` of ``"closure3"``, fast.

    The model of :func:`evolve_mixture` (``model="closure3"``) integrated by a compiled
    L-stable Rosenbrock method (order 4, embedded order 3) in ``ln(1 + t)``, the pair moments
    read from per-pair tensor Chebyshev tables (:class:`PairTables`, built once per radii and
    law as the integrations need them).  Stated error against ``evolve_mixture(...,
    rtol=1e-10)``: ``docs/mixtures.md`` (checked by ``tests/test_mixture_fast.py``).

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sorted times ``>= 0`` since the impact, in units of ``tau_c(0)`` (as
        :func:`evolve_mixture`).
    delta : float
        ``delta`` of class 0 with itself at ``T0`` (dimensionless, > 0); with a one-scale
        ``law`` its ``delta_eff`` (or give ``initial_temperature``); ignored for a constant law.
    radii : array_like, shape (K,)
        Grain radii (divided by ``radii[0]``); masses scale as ``R^3``.
    fractions : array_like, shape (K,)
        Number fractions (>= 0, sum 1).
    law : restitution law, optional
        As :func:`evolve_mixture` (default: the exact viscoelastic law): a viscoelastic,
        constant or exponential law; the laws with a kink (:data:`FAST_REFUSED_LAWS`) are
        refused (use :func:`evolve_mixture`).
    initial_temperature : Quantity or float, optional
        ``T0/m_0`` of class 0 (m2/s2) for a one-scale ``law``.
    collisions : bool
        Also return the mean number of collisions per grain (number weighted), shape (n,).

    Returns
    -------
    u, a2 : ndarray, shape (K, n)
        ``T_k/T0`` and ``a2_k``; then ``collisions`` (n,) if asked.

    Raises
    ------
    InputError
        Bad input, naming the parameter and its range.
    """
    t_arr = np.asarray(t, dtype=float)
    r = np.asarray(radii, dtype=float)
    x = np.asarray(fractions, dtype=float)
    if t_arr.ndim != 1 or r.ndim != 1 or r.size < 1 or x.shape != r.shape or not r[0] > 0:
        _fast_inputs(t, delta, radii, fractions)  # raises the InputError that names it
    if law is None:
        if initial_temperature is not None:
            raise InputError("initial_temperature= is used only with law=")
        restitution: Any = "exact"
        try:
            d = float(delta)
        except (TypeError, ValueError):
            raise InputError(f"delta must be a real number > 0, got {delta!r}") from None
        if not (d > 0 and math.isfinite(d)):
            raise InputError(f"delta must be a finite number > 0, got {d!r}")
    else:
        if is_law(law) and law.kind in FAST_REFUSED_LAWS:
            raise InputError(f"law of kind {law.kind!r}: mixture_forward takes the "
                             f"viscoelastic, constant and exponential laws only (its tables "
                             f"would miss the kink of eps by ~1 %); use evolve_mixture")
        d, restitution = _law_restitution(law, delta, initial_temperature)
    key = (restitution, tuple((r / r[0]).tolist()))
    tab = _PAIR_TABLES.get(key)
    if tab is None:  # new radii: check everything once before building their tables
        _fast_inputs(t, delta, radii, fractions)
        tab = pair_tables(r / r[0], restitution)
    constant = tab.table.constant is not None
    while True:
        status, u, a2, n_coll, counts, need = _kernel.forward(
            t_arr, d, r, x, tab.alpha_ratio, constant, tab.table.delta_prime_max,
            tab.table.divide, tab.coef, tab.index, FAST_XMAX, FAST_WX, FAST_WR, FAST_RTOL,
            FAST_ATOL, FAST_H0, FAST_HMAX, FAST_MAX_STEPS, T_MAX, FAST_NX, FAST_NR,
            bool(collisions))
        if status != _kernel.MISSING_PIECE:
            break
        tab.build_around(int(need[0]), int(need[1]), int(need[2]))
    if status < 0:
        _fast_inputs(t, delta, radii, fractions)  # raises the InputError that names it
        raise InputError(f"delta must give delta'_ij <= {tab.table.delta_prime_max:g} for "
                         "every pair at T0 (the pairs of the smallest grains have the "
                         f"largest); lower delta (got {d:g})")
    if status != _kernel.OK:
        logger.warning("mixture_forward: the fast integration stopped (status %d: %s); "
                       "solving with evolve_mixture instead", status,
                       _FAST_STATUS.get(status, "?"))
        ev = evolve_mixture(t_arr, delta, r, x, "closure3", law,
                            initial_temperature=initial_temperature)
        return (ev.u, ev.a2, ev.collisions) if collisions else (ev.u, ev.a2)
    return (u, a2, n_coll) if collisions else (u, a2)


_FAST_STATUS = {_kernel.TOO_MANY_STEPS: "too many steps", _kernel.STEP_UNDERFLOW:
                "step size underflow", _kernel.OUT_OF_DOMAIN:
                "a temperature ratio outside the pair tables"}


__all__ = ["MIXTURE_MODELS", "MixtureEvolution", "MixtureSetup", "SpeedTable", "evolve_mixture",
           "make_setup", "mixture_forward", "solve", "speed_table"]
