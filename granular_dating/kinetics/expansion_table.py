"""Fast forward model of an expanding cloud: a certified table over (delta, s_e, time).

An expanding ``closure3`` or ``boltzmann`` cloud depends on two numbers, ``delta`` and
``s_e = t_e/tau_c(0)`` (``docs/theory.md``, eqs. (E6)-(E9)), so one table per model serves
every fit whose expansion time is sampled: the likelihood's forward model
(:func:`granular_dating.inference.likelihood.forward_batch` with the model option
``expansion_table``) reads it instead of solving one ODE system per step.

**Variables.**  The time axis is

    xi = ln(1 + M) / ln(1 + 5 s_e)  in [0, 1],   M = 5 s_e (1 - nu),   nu = D(s)^(1/15),

so that the whole future of the cloud, ``s`` in ``[0, inf)``, maps onto ``[0, 1]``.  While
``s << s_e``, ``M = s``: the early relaxation keeps the resolution of ``ln(1 + s)``, as in a
fixed volume.  Late, the solution is analytic in ``nu``: the restitution sees
``delta' = delta (2 u_c)^(1/10) nu`` (E9 with ``u = D^(2/3) u_c``) and the collision rate per
``d nu`` is ``s_e nu^14`` times a smooth function (E6-E8 with ``s = s_e (nu^-5 - 1)``), so the
approach to the frozen state is smooth in ``xi`` (in the collision count ``N`` it would go
as ``(1 - N/N_max)^(16/15)``, which no polynomial interpolates well).  The end ``xi = 1`` is
the frozen state (solved at ``s = 1e15``, where ``D^(4/3)`` is ``1e-28`` for the largest
``s_e``).  The other axes are ``ln delta`` and ``ln s_e``.  Two O(1) smooth quantities are
tabulated:

* ``w = a2 / delta`` and
* ``r = ln u_c + (5/3) ln(1 + N_el/tau_0)``, with ``u_c = u / D^(2/3)`` the collisional part of
  the temperature (the drag ``D^(2/3)`` is exact and restored on evaluation) and the
  Haff-like decay in the elastic collision count ``N_el = (s_e/3)(1 - D)`` (E12) removed.

**Interpolation** is tensor-product cubic Lagrange (four nodes per axis, one-sided at the
ends) on uniform grids, compiled (numba): 64 nodes per quantity and point, C0, O(h^4).

**Certification.**  The nodes are solved by the batched solver (one ODE system per delta
row, :func:`granular_dating.kinetics.expansion.solve_batch`, ``rtol = 1e-9``).  The stated
error is :data:`SAFETY` times the largest error measured on the certification sample: the
centre of every ``(ln delta, ln s_e)`` cell and the midpoints of the box's edges, where the
tensor-cubic error peaks, each at every ``xi`` cell midpoint (batched solves,
:func:`cell_errors`), and random points inside the box and on its faces
and corners at random times (single solves,
:func:`~granular_dating.kinetics.expansion.solve_closure`).  :func:`measure_error` checks the
bound on an independent random sample.  Outside the box (``delta`` or ``s_e`` beyond the
grid) the ODE is solved directly; nothing is extrapolated.

Tables are built on first use (two to five minutes on the shared 2-core machine,
``docs/performance.md``) and cached through
:mod:`granular_dating.base.cache` like the fixed-volume ones
(:mod:`granular_dating.kinetics.table`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numba import njit

from .. import __version__
from ..base.cache import cached_arrays
from ..base.validation import InputError
from ..physics.timescales import tau_0
from . import MODELS, evolve
from .auto import _candidate
from .boltzmann import correct, correction
from .expansion import forward_expanding
from .expansion import solve_batch as ode_batch
from .table import _base_fingerprint

log = logging.getLogger(__name__)

#: Models with an expanding table (the fit models of an expanding cloud).
TABLE_MODELS: tuple[str, ...] = ("closure3", "boltzmann")

#: Range of ``delta`` of the table (``boltzmann``: up to its own limit 0.3).
DELTA_MIN: float = 1e-4
DELTA_MAX: float = 0.5
#: Range of ``s_e = t_e / tau_c(0)``: from clouds born frozen (``3e-7`` collisions per grain
#: at most: the walkers of a frozen cloud's fit stay inside) to clouds that keep colliding
#: for ``1e8 tau_c(0)``.
SE_MIN: float = 1e-6
SE_MAX: float = 1e8
#: Nodes per axis: ``xi`` (time), ``ln delta`` (step about 0.25), ``ln s_e`` (0.25).
N_XI: int = 257
N_DELTA: int = 35
N_SE: int = 130
#: Time of the last node (the frozen state), units of tau_c(0).
S_END: float = 1e15
#: Tolerance of the node solves (batched) and of the reference solves (single).
BASE_RTOL: float = 1e-9
CHECK_RTOL: float = 1e-10
#: Stated error = SAFETY x the largest error measured on the certification sample.
SAFETY: float = 2.0
#: Random (delta, s_e) points of the certification sample inside the box, and per face
#: (single solves, besides every cell centre: :func:`cell_errors`).
N_CHECK_INSIDE: int = 16
N_CHECK_FACE: int = 2
FORMAT: int = 6


@dataclass(frozen=True)
class ExpansionTableInfo:
    """Provenance and stated accuracy of an expanding table.

    Attributes
    ----------
    model : str
        ``"closure3"`` or ``"boltzmann"``.
    delta_range, se_range : (float, float)
        The box covered (``s_e`` in units of tau_c(0)).
    max_abs_a2_error, max_rel_u_error : float
        Stated bounds: :data:`SAFETY` times the largest errors measured on the
        certification sample (absolute in ``a2``, relative in ``u = T/T0``).
    measured_a2_error, measured_u_error : float
        Those largest measured errors.
    n_checked : int
        Points ``(delta, s_e, t)`` of the certification sample.
    path : str
        Cache file ('' when not cached).
    """

    model: str
    delta_range: tuple[float, float]
    se_range: tuple[float, float]
    max_abs_a2_error: float
    max_rel_u_error: float
    measured_a2_error: float
    measured_u_error: float
    n_checked: int
    path: str = ""


@dataclass(frozen=True)
class _ExpTable:
    y0: float  # ln delta of the first node
    hy: float
    z0: float  # ln s_e of the first node
    hz: float
    grid: np.ndarray  # (n_delta, n_se, n_xi, 2): w, r
    info: ExpansionTableInfo


def delta_max(model: str) -> float:
    """Upper end of the table's delta grid: :data:`DELTA_MAX` or the model's own limit."""
    return min(DELTA_MAX, MODELS[model].delta_range[1])


def _axes(model: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    y = np.linspace(math.log(DELTA_MIN), math.log(delta_max(model)), N_DELTA)
    z = np.linspace(math.log(SE_MIN), math.log(SE_MAX), N_SE)
    return y, z, np.linspace(0.0, 1.0, N_XI)


# --------------------------------------------------------------------------- variables
def elastic_count(s: Any, s_e: Any) -> np.ndarray:
    """``N_el = (s_e/3)(1 - D(s))`` (E12), accurate for ``s << s_e`` and ``s >> s_e``."""
    s = np.asarray(s, dtype=float)
    s_e = np.asarray(s_e, dtype=float)
    return (s_e / 3.0) * -np.expm1(-3.0 * np.log1p(s / s_e))


def time_variable(s: Any, s_e: Any) -> np.ndarray:
    """``xi`` of the times ``s`` (units of tau_c(0)) at ``s_e`` (module docstring)."""
    s = np.asarray(s, dtype=float)
    s_e = np.asarray(s_e, dtype=float)
    m = 5.0 * s_e * -np.expm1(-np.log1p(s / s_e) / 5.0)
    return np.log1p(m) / np.log1p(5.0 * s_e)


def times_of(xi: np.ndarray, s_e: float) -> np.ndarray:
    """The times ``s`` (units of tau_c(0)) of the ``xi`` nodes at ``s_e`` (``xi = 1``:
    :data:`S_END`)."""
    xi = np.asarray(xi, dtype=float)
    m = np.expm1(xi * math.log1p(5.0 * s_e))
    with np.errstate(divide="ignore", invalid="ignore"):
        ln_nu = np.log1p(-np.minimum(m / (5.0 * s_e), 1.0))  # ln nu, accurate for m << s_e
        s = s_e * np.expm1(-5.0 * ln_nu)
    s = np.where(xi >= 1.0, S_END, np.minimum(s, S_END))
    s[xi <= 0.0] = 0.0
    return s


def _wr(model_delta: float, s_e: float, s: np.ndarray, u: np.ndarray, a2: np.ndarray
        ) -> tuple[np.ndarray, np.ndarray]:
    """``w = a2/delta`` and ``r`` (module docstring) of a solution."""
    n = elastic_count(s, s_e)
    d23 = np.exp((2.0 / 3.0) * -3.0 * np.log1p(s / s_e))  # D^(2/3)
    return a2 / model_delta, np.log(u / d23) + (5.0 / 3.0) * np.log1p(n / tau_0(1.0, model_delta))


# --------------------------------------------------------------------------- solves
def _solve_rows(model: str, s: np.ndarray, delta: np.ndarray, s_e: np.ndarray,
                rtol: float = BASE_RTOL) -> tuple[np.ndarray, np.ndarray]:
    """``(u, a2)`` of the expanding model, rows ``(delta[i], s_e[i])`` at times ``s[i]``,
    by the batched solver (:func:`~granular_dating.kinetics.expansion.solve_batch`)."""
    if model == "boltzmann":
        corr = correction()
        out = ode_batch(s, delta, s_e, rtol=rtol, restitution=corr.restitution)
        return correct(out["collisions"], out["u"], out["a2"], delta[:, None], corr)
    out = ode_batch(s, delta, s_e, rtol=rtol)
    return out["u"], out["a2"]


def reference(model: str, s: np.ndarray, delta: float, s_e: float, rtol: float = CHECK_RTOL
              ) -> tuple[np.ndarray, np.ndarray]:
    """``(u, a2)`` of one expanding cloud at sorted distinct times ``s``, solved alone
    (:func:`granular_dating.kinetics.evolve` with ``expansion_time=s_e``) at ``rtol``."""
    evo = evolve(np.asarray(s, dtype=float), float(delta), model=model,
                 expansion_time=float(s_e), rtol=rtol, accelerate=False)
    return np.asarray(evo.u), np.asarray(evo.a2)


def _nodes(model: str, progress: bool) -> np.ndarray:
    y, z, xi = _axes(model)
    grid = np.empty((y.size, z.size, xi.size, 2))
    s_e = np.exp(z)
    s = np.stack([times_of(xi, se) for se in s_e])
    for i, d in enumerate(np.exp(y)):
        u, a2 = _solve_rows(model, s, np.full(z.size, d), s_e)
        for k, se in enumerate(s_e):
            grid[i, k, :, 0], grid[i, k, :, 1] = _wr(d, se, s[k], u[k], a2[k])
        if progress:
            log.info("expanding table[%s]: delta row %d/%d", model, i + 1, y.size)
    return grid


# --------------------------------------------------------------------------- evaluation
@njit(cache=True, inline="always")
def _stencil(f, n):  # pragma: no cover - compiled
    """First node ``i0`` of the 4-node stencil at fractional index ``f`` and the weights."""
    i = int(math.floor(f))
    i0 = min(max(i - 1, 0), n - 4)
    p = f - i0  # in [0, 3] inside (one-sided stencils at the ends)
    w0 = -(p - 1.0) * (p - 2.0) * (p - 3.0) / 6.0
    w1 = p * (p - 2.0) * (p - 3.0) / 2.0
    w2 = -p * (p - 1.0) * (p - 3.0) / 2.0
    w3 = p * (p - 1.0) * (p - 2.0) / 6.0
    return i0, w0, w1, w2, w3


@njit(cache=True)
def _kernel(s, delta, s_e, y0, hy, z0, hz, grid, tau0_coef, u, a2):  # pragma: no cover
    ny, nz, nx = grid.shape[0], grid.shape[1], grid.shape[2]
    wy = np.empty(4)
    wz = np.empty(4)
    wx = np.empty(4)
    for m in range(s.shape[0]):
        d = delta[m]
        se = s_e[m]
        iy, wy[0], wy[1], wy[2], wy[3] = _stencil((math.log(d) - y0) / hy, ny)
        iz, wz[0], wz[1], wz[2], wz[3] = _stencil((math.log(se) - z0) / hz, nz)
        big_l = math.log1p(5.0 * se)
        inv_tau0 = d / tau0_coef
        for k in range(s.shape[1]):
            sk = s[m, k]
            q = math.log1p(sk / se)
            n_el = (se / 3.0) * -math.expm1(-3.0 * q)
            xi = math.log1p(5.0 * se * -math.expm1(-q / 5.0)) / big_l
            ix, wx[0], wx[1], wx[2], wx[3] = _stencil(xi * (nx - 1), nx)
            w = 0.0
            r = 0.0
            for a in range(4):
                for b in range(4):
                    wab = wy[a] * wz[b]
                    for c in range(4):
                        g = grid[iy + a, iz + b, ix + c]
                        f = wab * wx[c]
                        w += f * g[0]
                        r += f * g[1]
            a2[m, k] = w * d
            u[m, k] = math.exp(r - (5.0 / 3.0) * math.log1p(n_el * inv_tau0) - 2.0 * q)


_TAU0_COEF: float = float(tau_0(1.0, 1.0))


def _evaluate(table: _ExpTable, s: np.ndarray, delta: np.ndarray, s_e: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    s = np.ascontiguousarray(s, dtype=float)
    u = np.empty_like(s)
    a2 = np.empty_like(s)
    _kernel(s, np.ascontiguousarray(delta, dtype=float), np.ascontiguousarray(s_e, dtype=float),
            table.y0, table.hy, table.z0, table.hz, table.grid, _TAU0_COEF, u, a2)
    return u, a2


def inside(table: _ExpTable, delta: np.ndarray, s_e: np.ndarray) -> np.ndarray:
    """Rows ``(delta, s_e)`` inside the table's box (NaN: outside)."""
    lo, hi = table.info.delta_range
    se_lo, se_hi = table.info.se_range
    return (delta >= lo) & (delta <= hi) & (s_e >= se_lo) & (s_e <= se_hi)


def solve_batch(s: np.ndarray, delta: np.ndarray, s_e: np.ndarray, model: str = "boltzmann"
                ) -> tuple[np.ndarray, np.ndarray]:
    """``(u, a2)`` of expanding clouds, rows ``(delta[i], s_e[i])`` at times ``s[i] >= 0``
    (units of tau_c(0)): the table inside its box, the batched ODE outside it.

    Parameters
    ----------
    s : ndarray, shape (W, N)
    delta, s_e : ndarray, shape (W,)
    model : str
        One of :data:`TABLE_MODELS`.
    """
    if model not in TABLE_MODELS:
        raise InputError(f"an expanding table exists for {TABLE_MODELS}, not {model!r}")
    s = np.atleast_2d(np.asarray(s, dtype=float))
    delta = np.asarray(delta, dtype=float).reshape(-1)
    s_e = np.asarray(s_e, dtype=float).reshape(-1)
    table = load(model)
    rows = inside(table, delta, s_e)
    if np.all(rows):
        return _evaluate(table, s, delta, s_e)
    u = np.empty_like(s)
    a2 = np.empty_like(s)
    if np.any(rows):
        u[rows], a2[rows] = _evaluate(table, s[rows], delta[rows], s_e[rows])
    out = ~rows
    u[out], a2[out] = forward_expanding(s[out], delta[out], s_e[out], model)
    return u, a2


# --------------------------------------------------------------------------- build
def _sample_points(model: str, rng: np.random.Generator, n_inside: int, n_face: int
                   ) -> np.ndarray:
    """``(delta, s_e)`` of a certification sample: random inside the box, random on each of
    its four faces, and its four corners."""
    y, z, _ = _axes(model)
    ylo, yhi, zlo, zhi = y[0], y[-1], z[0], z[-1]
    pts = [np.column_stack([rng.uniform(ylo, yhi, n_inside), rng.uniform(zlo, zhi, n_inside)])]
    for fixed_y in (ylo, yhi):
        pts.append(np.column_stack([np.full(n_face, fixed_y), rng.uniform(zlo, zhi, n_face)]))
    for fixed_z in (zlo, zhi):
        pts.append(np.column_stack([rng.uniform(ylo, yhi, n_face), np.full(n_face, fixed_z)]))
    pts.append(np.array([[ylo, zlo], [ylo, zhi], [yhi, zlo], [yhi, zhi]]))
    return np.exp(np.concatenate(pts))


def _check_times(s_e: float, rng: np.random.Generator, n_random: int = 40) -> np.ndarray:
    """Every ``xi`` cell midpoint, both ends and ``n_random`` random ``xi``, as times."""
    _, _, xi = _axes("closure3")
    xs = np.concatenate([(xi[:-1] + xi[1:]) / 2, [0.0, 1.0], rng.uniform(0, 1, n_random)])
    s = np.unique(times_of(np.sort(xs), s_e))
    return s[np.concatenate([[True], np.diff(np.log1p(s)) > 1e-12])]


def errors_at(table: _ExpTable, model: str, points: np.ndarray, rng: np.random.Generator
              ) -> tuple[float, float, int]:
    """Largest ``|da2|`` and ``|du/u|`` of the table against :func:`reference` at the
    ``(delta, s_e)`` ``points``, each at the times of :func:`_check_times`."""
    e_a2 = e_u = 0.0
    n = 0
    for d, se in points:
        s = _check_times(float(se), rng)
        u_ref, a2_ref = reference(model, s, d, se)
        u, a2 = _evaluate(table, s[None, :], np.array([d]), np.array([se]))
        e_a2 = max(e_a2, float(np.max(np.abs(a2[0] - a2_ref))))
        e_u = max(e_u, float(np.max(np.abs(u[0] / u_ref - 1.0))))
        n += s.size
    return e_a2, e_u, n


def cell_errors(table: _ExpTable, model: str, progress: bool = False
                ) -> tuple[float, float, int]:
    """Largest ``|da2|`` and ``|du/u|`` of the table at the centre of every ``(ln delta,
    ln s_e)`` cell and at the midpoints of the box's edges (``delta`` and ``s_e`` at their
    ends), each at every ``xi`` cell midpoint and both ends (where the tensor-cubic error
    peaks; corners are nodes), against batched solves at the nodes' tolerance, whose own
    error (``1e-11`` in ``a2``, ``1e-9`` relative in ``u`` against single solves at
    ``rtol = 1e-11``) is far below the interpolation's."""
    y, z, xi = _axes(model)
    ym = np.concatenate([(y[:-1] + y[1:]) / 2, [y[0], y[-1]]])
    zm = np.concatenate([(z[:-1] + z[1:]) / 2, [z[0], z[-1]]])
    xs = np.concatenate([[0.0], (xi[:-1] + xi[1:]) / 2, [1.0]])
    e_a2 = e_u = 0.0
    n = 0
    for i, yv in enumerate(ym):
        zs = zm if i < ym.size - 2 else zm[:-2]  # on the delta ends: the s_e cell centres
        s_e = np.exp(zs)
        d = np.full(zs.size, math.exp(yv))
        s = np.stack([times_of(xs, se) for se in s_e])
        u_ref, a2_ref = _solve_rows(model, s, d, s_e)
        u, a2 = _evaluate(table, s, d, s_e)
        e_a2 = max(e_a2, float(np.max(np.abs(a2 - a2_ref))))
        e_u = max(e_u, float(np.max(np.abs(u / u_ref - 1.0))))
        n += s.size
        if progress and (i + 1) % 10 == 0:
            log.info("expanding table[%s]: certified %d/%d delta rows", model, i + 1, ym.size)
    return e_a2, e_u, n


def build(model: str = "boltzmann", *, progress: bool = False, seed: int = 20261215
          ) -> _ExpTable:
    """Solve the nodes and certify the table of ``model`` (uncached); see the module notes."""
    if model not in TABLE_MODELS:
        raise InputError(f"an expanding table exists for {TABLE_MODELS}, not {model!r}")
    y, z, _ = _axes(model)
    grid = _nodes(model, progress)
    info = ExpansionTableInfo(model, (DELTA_MIN, delta_max(model)), (SE_MIN, SE_MAX),
                              math.nan, math.nan, math.nan, math.nan, 0)
    table = _ExpTable(float(y[0]), float(y[1] - y[0]), float(z[0]), float(z[1] - z[0]),
                      grid, info)
    rng = np.random.default_rng(seed)
    c_a2, c_u, n_c = cell_errors(table, model, progress)
    r_a2, r_u, n_r = errors_at(table, model, _sample_points(model, rng, N_CHECK_INSIDE,
                                                            N_CHECK_FACE), rng)
    m_a2, m_u, n = max(c_a2, r_a2), max(c_u, r_u), n_c + n_r
    info = ExpansionTableInfo(model, info.delta_range, info.se_range, SAFETY * m_a2,
                              SAFETY * m_u, m_a2, m_u, n)
    log.info("expanding table[%s]: measured |da2| <= %.2e, |du/u| <= %.2e on %d points",
             model, m_a2, m_u, n)
    return _ExpTable(table.y0, table.hy, table.z0, table.hz, grid, info)


def measure_error(model: str = "boltzmann", *, seed: int = 0, n_inside: int = 12,
                  n_face: int = 1) -> tuple[float, float]:
    """Largest ``|da2|`` and ``|du/u|`` of the cached table on a fresh random sample
    (``seed``), faces and corners included: an independent check of the stated bound."""
    rng = np.random.default_rng(seed)
    e_a2, e_u, _ = errors_at(load(model), model, _sample_points(model, rng, n_inside, n_face),
                             rng)
    return e_a2, e_u


def _provenance(model: str) -> dict:
    return {"kind": "expansion-table", "format": FORMAT, "version": __version__,
            "model": model, "data": _base_fingerprint(model),
            "grid": {"n_xi": N_XI, "n_delta": N_DELTA, "n_se": N_SE,
                     "delta": [DELTA_MIN, delta_max(model)], "s_e": [SE_MIN, SE_MAX],
                     "s_end": S_END},
            "options": {"rtol": BASE_RTOL, "check_rtol": CHECK_RTOL},
            "certification": {"safety": SAFETY, "inside": N_CHECK_INSIDE,
                              "face": N_CHECK_FACE}}


def _arrays(table: _ExpTable) -> dict[str, np.ndarray]:
    i = table.info
    return {"grid": table.grid, "axes": np.array([table.y0, table.hy, table.z0, table.hz]),
            "errors": np.array([i.max_abs_a2_error, i.max_rel_u_error, i.measured_a2_error,
                                i.measured_u_error, i.n_checked])}


@lru_cache(maxsize=2)
def load(model: str = "boltzmann") -> _ExpTable:
    """The expanding table of ``model``: from the cache (verified), else built and cached."""
    if model not in TABLE_MODELS:
        raise InputError(f"an expanding table exists for {TABLE_MODELS}, not {model!r}")
    arrays, path = cached_arrays(
        f"expansion-table-{model}", _provenance(model),
        lambda: _arrays(build(model, progress=True)),
        shapes={"grid": (N_DELTA, N_SE, N_XI, 2), "axes": (4,), "errors": (5,)},
        what=f"the expanding {model} table ({N_DELTA} x {N_SE} x {N_XI} nodes)")
    y0, hy, z0, hz = (float(v) for v in arrays["axes"])
    ea2, eu, ma2, mu, n = (float(v) for v in arrays["errors"])
    info = ExpansionTableInfo(model, (DELTA_MIN, delta_max(model)), (SE_MIN, SE_MAX), ea2, eu,
                              ma2, mu, int(n), str(path) if path is not None else "")
    return _ExpTable(y0, hy, z0, hz, np.ascontiguousarray(arrays["grid"]), info)


def info(model: str = "boltzmann") -> ExpansionTableInfo:
    """Provenance and stated error of the expanding table of ``model``."""
    return load(model).info




#: Cost per walker-step relative to the fixed-volume table (``kinetics.auto.COST``), measured
#: side by side (docs/performance.md): the expanding table and the ODE every step.
COST_TABLE: float = 4.0
COST_DIRECT: float = 2000.0


def fit_method(model: str, accelerate: bool, tolerance_a2: float | None,
               tolerance_u: float | None) -> tuple[bool, dict[str, Any]]:
    """Whether a fit of an expanding cloud with a sampled ``t_e`` reads the table, and the
    entries of its ``model_info`` that say so (``method``, ``label``, ``reason``, the
    numerical errors and the ``candidates``).

    The table serves when ``accelerate`` and its stated errors are within the fit's
    tolerances (``None``: no constraint); otherwise the ODE is solved at every step.
    """
    tol_a2 = math.inf if tolerance_a2 is None else float(tolerance_a2)
    tol_u = math.inf if tolerance_u is None else float(tolerance_u)
    direct = {"label": model, "method": "direct", "numerical_error_a2": 0.0,
              "numerical_error_u": 0.0, "numerical_error_within_tolerance": True}
    if not accelerate:
        return False, {**direct, "candidates": [_candidate(f"{model} (expanding)", "direct",
                                                           0.0, 0.0, COST_DIRECT, True)],
                       "reason": "accelerate = false: the expanding model is solved directly "
                                 "(one ODE system per step)"}
    tab = info(model)
    e_a2, e_u = tab.max_abs_a2_error, tab.max_rel_u_error
    ok = e_a2 <= tol_a2 and e_u <= tol_u
    candidates = [_candidate(f"expansion_table[{model}]", "table", e_a2, e_u, COST_TABLE, ok),
                  _candidate(f"{model} (expanding)", "direct", 0.0, 0.0, COST_DIRECT, not ok)]
    if not ok:
        return False, {**direct, "candidates": candidates, "reason": (
            f"the expanding table of {model} states |da2| <= {e_a2:.1e}, |du/u| <= {e_u:.1e}, "
            f"more than the fit's tolerance (|da2| <= {tol_a2:.2g}, |du/u| <= {tol_u:.2g}): "
            "the expanding model is solved directly")}
    return True, {"label": f"expansion_table[{model}]", "method": "table",
                  "numerical_error_a2": e_a2, "numerical_error_u": e_u,
                  "numerical_error_within_tolerance": True, "candidates": candidates,
                  "reason": (f"expanding {model} with t_e sampled, through its certified "
                             f"table over (delta, t_e/tau_c(0), t) (stated error |da2| <= "
                             f"{e_a2:.1e}, |du/u| <= {e_u:.1e}, within the fit's tolerance "
                             f"|da2| <= {tol_a2:.2g}); the ODE outside the table's box")}


__all__ = [
    "DELTA_MAX",
    "DELTA_MIN",
    "SE_MAX",
    "SE_MIN",
    "COST_DIRECT",
    "COST_TABLE",
    "TABLE_MODELS",
    "ExpansionTableInfo",
    "build",
    "elastic_count",
    "fit_method",
    "info",
    "inside",
    "load",
    "measure_error",
    "reference",
    "solve_batch",
    "time_variable",
    "times_of",
]
