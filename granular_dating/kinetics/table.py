"""Fast forward model ("table"): a precomputed model interpolated over (ln delta, ln(1+t)).

The shape of ``a2`` against ``t/tau_c(0)`` depends on ``delta`` alone, so one table serves
every fit.  The base model (``"sonine2"`` by default, any ODE model of :mod:`kinetics`) is
solved once at ``N_DELTA`` values of ``y = ln delta`` on ``N_T`` nodes of ``x = ln(1 + t)``,
and two smooth, O(1) quantities are interpolated:

* ``w = a2 / delta`` and
* ``r = ln u + (5/3) ln(1 + t/tau_0)`` (the Haff-like leading decay removed),

with bicubic Hermite interpolation (values, ``d/dx``, ``d/dy`` and ``d2/dxdy`` at the nodes,
from a tensor cubic spline through the node values), which is C1 and O(h^4) accurate.
The build certifies the error against the base model solved at a tighter tolerance at every
delta-cell midpoint and across the end cells, and bisects the cells where it exceeds the
target (:func:`build`); the stated error (``TableInfo.max_abs_a2_error``,
``max_rel_u_error``) is a bound of the true one.

The table covers ``delta`` in ``[DELTA_MIN, DELTA_MAX]`` and ``t`` in ``[0, T_MAX_TABLE]``;
outside it the base model is solved directly (never extrapolated).  Tables are built on
first use (a few seconds) and cached as ``.npz`` in the user's cache directory
(``$GRANULAR_DATING_CACHE``, else ``$XDG_CACHE_HOME/granular_dating``, else
``~/.cache/granular_dating``) through :mod:`granular_dating.base.cache`: each file carries its
provenance and a checksum, and one that is damaged, altered or of another grid is rebuilt;
an unwritable cache only costs the rebuild.

A restitution law with a speed scale (:mod:`granular_dating.kinetics.lawshape`; docs/theory.md,
"Restitution laws") has a table of its own: the base model solved with the law's
``restitution`` callable, over the law's effective dissipation parameter
``delta = (sqrt(T0) / v_c)^(1/5)`` on the law's domain, certified the same way and cached under
the law's shape (its record at unit scale: the scale itself is the table's axis).  Every
function below takes ``law=`` (``None``: the viscoelastic tables).
"""

from __future__ import annotations

import hashlib
import importlib
import logging
import math
from dataclasses import dataclass, field, replace
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np
from numba import njit
from scipy.interpolate import RectBivariateSpline

from .. import __version__
from ..base.cache import cache_dir, cached_arrays
from ..base.validation import InputError
from ..physics.timescales import tau_0
from . import MODELS, TABLE_BASES, get_solver, lawshape

log = logging.getLogger(__name__)

DELTA_MIN: float = 1e-5
DELTA_MAX: float = 0.5
T_MAX_TABLE: float = 1e12
N_T: int = 641
#: Nodes of the initial (uniform) grid in ln delta; cells are bisected where needed.
N_DELTA: int = 161
#: Tolerance of the solves at the nodes (``rtol`` of the base model).
BASE_RTOL: float = 1e-11
#: Tolerance of the reference solves that certify the table (tighter than the nodes').
CHECK_RTOL: float = 1e-12
#: Largest error (absolute in a2, relative in u) a table may state; cells are refined until it
#: holds.
TARGET_ERROR: float = 1e-6
#: Stated error = SAFETY x the largest error measured on the certification sample.
SAFETY: float = 2.0
#: Rounds of bisection at most.
MAX_LEVELS: int = 8
FORMAT: int = 2
#: Models a table can be built from (the models ``evolve`` accelerates).
BASES: tuple[str, ...] = TABLE_BASES


@dataclass(frozen=True)
class TableInfo:
    """Provenance and certified accuracy of a table.

    Attributes
    ----------
    base : str
        The tabulated model.
    n_t, n_delta : int
        Nodes in ``ln(1 + t)`` and in ``ln delta`` (after refinement).
    delta_range : (float, float)
        Range of delta the table covers.
    t_max : float
        Largest tabulated time, units of tau_c(0).
    max_abs_a2_error, max_rel_u_error : float
        Stated error bounds of ``a2`` (absolute) and ``u = T/T0`` (relative) against the
        base model over the whole table: :data:`SAFETY` times the largest error measured on
        the certification sample (module docstring).
    path : str
        Cache file ('' when not cached).
    measured_a2_error, measured_u_error : float
        The largest errors measured on the certification sample.
    n_checked : int
        Number of (delta, t) points of the certification sample.
    """

    base: str
    n_t: int
    n_delta: int
    delta_range: tuple[float, float]
    t_max: float
    max_abs_a2_error: float
    max_rel_u_error: float
    path: str
    measured_a2_error: float = math.nan
    measured_u_error: float = math.nan
    n_checked: int = 0

    @property
    def certified(self) -> bool:
        """Whether both stated errors are within :data:`TARGET_ERROR`."""
        return max(self.max_abs_a2_error, self.max_rel_u_error) <= TARGET_ERROR


@dataclass(frozen=True)
class _Table:
    x0: float
    hx: float
    y: np.ndarray  # nodes in ln delta, increasing (not uniform after refinement)
    jmap: np.ndarray  # cell of each bin of width 1/inv_hb starting at y[0] (O(1) look-up)
    inv_hb: float
    w: np.ndarray  # (4, N_T, n_delta): value, d/dx, d/dy, d2/dxdy
    r: np.ndarray
    info: TableInfo
    #: ``w`` and ``r`` interleaved per node, shape (N_T, n_delta, 8): the 8 numbers of a node
    #: share one cache line (the one-curve fast path reads 4 lines per point instead of 16).
    wr: np.ndarray = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.wr is None:
            object.__setattr__(self, "wr", np.ascontiguousarray(
                np.concatenate([self.w, self.r]).transpose(1, 2, 0)))


def _cell_map(y: np.ndarray) -> tuple[np.ndarray, float]:
    """Bins narrower than the smallest cell, each with the cell of its left edge."""
    hb = float(np.min(np.diff(y))) / 2
    nb = int(math.ceil((y[-1] - y[0]) / hb)) + 1
    edges = y[0] + hb * np.arange(nb)
    jmap = np.clip(np.searchsorted(y, edges, side="right") - 1, 0, y.size - 2)
    return jmap.astype(np.int64), 1.0 / hb


def _make(x: np.ndarray, y: np.ndarray, w: np.ndarray, r: np.ndarray, info: TableInfo
          ) -> _Table:
    jmap, inv_hb = _cell_map(y)
    return _Table(x0=float(x[0]), hx=float(x[1] - x[0]), y=np.ascontiguousarray(y),
                  jmap=jmap, inv_hb=inv_hb, w=_hermite_data(x, y, w),
                  r=_hermite_data(x, y, r), info=info)


def delta_max(base: str) -> float:
    """Upper end of the table's delta grid: DELTA_MAX or the base model's own limit."""
    return min(DELTA_MAX, MODELS[base].delta_range[1])


def delta_range(base: str, law: object = None) -> tuple[float, float]:
    """The delta grid of a table: ``[DELTA_MIN, delta_max(base)]``, or for a law with a scale
    its domain in the effective delta (:func:`.lawshape.law_delta_range`)."""
    if law is None:
        return (DELTA_MIN, delta_max(base))
    return lawshape.law_delta_range(law, base)


def _provenance(base: str, law: object = None) -> dict:
    """What a cached table of ``base`` holds (checked on every read of the cache)."""
    out = {"kind": "table", "format": FORMAT, "version": __version__, "base": base,
           "options": {"rtol": BASE_RTOL, "check_rtol": CHECK_RTOL},
           "data": _base_fingerprint(base),
           "grid": {"n_t": N_T, "n_delta": N_DELTA, "delta": list(delta_range(base, law)),
                    "t_max": T_MAX_TABLE},
           "certification": {"target": TARGET_ERROR, "safety": SAFETY,
                             "max_levels": MAX_LEVELS}}
    if law is not None:
        out["law"] = lawshape.shape_record(law)
    return out


def _base_fingerprint(base: str) -> str:
    """Hash of the data files a base model reads, so that a new calibration rebuilds."""
    h = hashlib.sha256()
    data = resources.files("granular_dating").joinpath("data")
    for name in sorted(_DATA_FILES.get(base, ())):
        try:
            h.update(data.joinpath(name).read_bytes())
        except (FileNotFoundError, OSError):
            h.update(b"missing")
    return h.hexdigest()[:12]


#: The package data files each base model reads (part of the cache key).
_DATA_FILES: dict[str, tuple[str, ...]] = {
    "boltzmann": ("boltzmann_correction.json", "boltzmann_u_correction.json",
                  "moments_coefficients.npz"),
    "closure": ("moments_coefficients.npz",),
    "closure3": ("moments_coefficients.npz",),
}


_TAU0_COEF: float = tau_0(1.0, 1.0)


def _law_options(base: str, law: object) -> dict:
    """The base model's options that make it solve ``law`` (none for the viscoelastic
    tables)."""
    if law is None:
        return {}
    if "restitution" not in MODELS[base].options:
        raise InputError(f"base must take a restitution law for a law's table (one of "
                         f"{', '.join(lawshape.LAW_BASES)}), got {base!r}")
    return {"restitution": lawshape.restitution_of(law)}


def _base_solve(base: str, t: np.ndarray, delta: float, rtol: float = BASE_RTOL,
                law: object = None) -> tuple[np.ndarray, np.ndarray]:
    solver = get_solver(base)
    opts = {"rtol": rtol} if "rtol" in MODELS[base].options else {}
    return solver(t, float(delta), **opts, **_law_options(base, law))


def reference(base: str, t: np.ndarray, deltas: np.ndarray, rtol: float = BASE_RTOL,
              law: object = None) -> tuple[np.ndarray, np.ndarray]:
    """``(u, a2)`` of the base model, shape ``(len(t), len(deltas))``, at tolerance ``rtol``.

    ``t``: sorted distinct times >= 0 (units of tau_c(0)), distinct also in ``ln(1 + t)``;
    ``law``: a restitution law (its ``restitution`` callable is passed to the base).

    Uses the base's ``solve_grid(t, deltas, rtol=)`` (all deltas as one ODE system, much
    faster than a loop) when the model module has one, else one solve per delta.
    """
    t = np.asarray(t, dtype=float)
    deltas = np.asarray(deltas, dtype=float).reshape(-1)
    module = importlib.import_module(MODELS[base].target.split(":")[0])
    grid = getattr(module, "solve_grid", None)
    if grid is not None:
        out = grid(t, deltas, rtol=rtol, **_law_options(base, law))
        return np.asarray(out[0]), np.asarray(out[1])
    u = np.empty((t.size, deltas.size))
    a2 = np.empty_like(u)
    for j, d in enumerate(deltas):
        u[:, j], a2[:, j] = _base_solve(base, t, float(d), rtol, law)
    return u, a2


def _hermite_data(x: np.ndarray, y: np.ndarray, f: np.ndarray) -> np.ndarray:
    spline = RectBivariateSpline(x, y, f, kx=3, ky=3, s=0)
    out = np.empty((4,) + f.shape)
    out[0] = f
    out[1] = spline(x, y, dx=1)
    out[2] = spline(x, y, dy=1)
    out[3] = spline(x, y, dx=1, dy=1)
    return out


def _wr(t: np.ndarray, deltas: np.ndarray, u: np.ndarray, a2: np.ndarray):
    """The interpolated quantities ``w = a2/delta`` and ``r`` from ``(u, a2)`` on a grid."""
    return a2 / deltas, np.log(u) + (5 / 3) * np.log1p(t[:, None] / tau_0(1.0, deltas))


def _errors(table: _Table, t: np.ndarray, deltas: np.ndarray, u_ref: np.ndarray,
            a2_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Max ``|da2|`` and ``|du/u|`` over ``t`` at each delta (reference shape (len(t), M))."""
    tt = np.ascontiguousarray(np.broadcast_to(t, (deltas.size, t.size)))
    u, a2 = _evaluate(table, tt, np.ascontiguousarray(deltas))
    return (np.max(np.abs(a2 - a2_ref.T), axis=1), np.max(np.abs(u / u_ref.T - 1), axis=1))


def check_times() -> np.ndarray:
    """Times of the certification sample: every node and cell midpoint in ``ln(1 + t)``
    and every decade from 1e-2 to ``T_MAX_TABLE`` (units of tau_c(0))."""
    x = np.linspace(0.0, np.log1p(T_MAX_TABLE), N_T)
    xs = np.concatenate([x, (x[:-1] + x[1:]) / 2])
    decades = 10.0 ** np.arange(-2, int(np.log10(T_MAX_TABLE)) + 1)
    xs = np.unique(np.concatenate([xs, np.log1p(decades[decades <= T_MAX_TABLE])]))
    xs = xs[np.concatenate([[True], np.diff(xs) > 1e-9])]  # distinct in ln(1 + t) too
    t = np.expm1(xs)
    t[0] = 0.0
    return t


def _edge_sweep(y: np.ndarray, n: int = 12) -> np.ndarray:
    """``n`` deltas across each of the two end cells of each end, ends included."""
    lo = np.linspace(y[0], y[2], n)
    hi = np.linspace(y[-3], y[-1], n)
    return np.exp(np.concatenate([lo, hi]))


def build(base: str = "sonine2", *, progress: bool = False, law: object = None) -> _Table:
    """Solve the base model on the grid, refine and certify it; return the table (uncached).

    The nodes are solved at ``BASE_RTOL``.  The certification sample is every cell midpoint
    in ``ln delta`` plus a fine sweep across the two end cells at each end of the delta
    range (:func:`_edge_sweep`), each at every time of :func:`check_times` (nodes, cell
    midpoints and decades of ``ln(1 + t)``), against the base solved at ``CHECK_RTOL``.  A
    delta cell whose error exceeds ``TARGET_ERROR / (2 SAFETY)`` is bisected (the reference at
    its midpoint becomes the new node) and the sample is measured again, for at most
    ``MAX_LEVELS`` rounds.  The stated errors are ``SAFETY`` times the largest measured
    ones; where they exceed ``TARGET_ERROR`` the table says so (``TableInfo.certified``) and
    a log warning is issued.

    Parameters
    ----------
    base : str
        Name of the model to tabulate.
    progress : bool
        Log each refinement round at INFO level.
    law : restitution law, optional
        Tabulate the base model with this law (over its effective delta, :func:`delta_range`).
    """
    x = np.linspace(0.0, np.log1p(T_MAX_TABLE), N_T)
    d_range = delta_range(base, law)
    y = np.linspace(np.log(d_range[0]), np.log(d_range[1]), N_DELTA)
    t = np.expm1(x)
    t[0] = 0.0
    tc = check_times()
    at_nodes = np.searchsorted(tc, t)
    if not np.allclose(tc[at_nodes], t, rtol=1e-15, atol=0):  # pragma: no cover - by design
        raise RuntimeError("the certification times must include the nodes")
    u, a2 = reference(base, t, np.exp(y), law=law)
    w, r = _wr(t, np.exp(y), u, a2)
    refs: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def reference_at(ys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        new = np.array([v for v in ys if float(v) not in refs])
        if new.size:
            ur, ar = reference(base, tc, np.exp(new), rtol=CHECK_RTOL, law=law)
            for k, v in enumerate(new):
                refs[float(v)] = (ur[:, k], ar[:, k])
        return (np.stack([refs[float(v)][0] for v in ys], axis=1),
                np.stack([refs[float(v)][1] for v in ys], axis=1))

    label = _label(base, law)
    info = TableInfo(label, N_T, y.size, d_range, T_MAX_TABLE, math.nan, math.nan, "")
    edge_y = np.log(_edge_sweep(y))
    threshold = TARGET_ERROR / (2 * SAFETY)  # the stated bound then has a margin of 2
    for level in range(MAX_LEVELS + 1):
        table = _make(x, y, w, r, info)
        mid = (y[:-1] + y[1:]) / 2
        sample = np.concatenate([mid, edge_y])
        u_ref, a2_ref = reference_at(sample)
        ea2, eu = _errors(table, tc, np.exp(sample), u_ref, a2_ref)
        cell = np.concatenate([np.arange(mid.size),
                               np.clip(np.searchsorted(y, edge_y, "right") - 1, 0, mid.size - 1)])
        bad = np.unique(cell[(ea2 > threshold) | (eu > threshold)])
        if progress or bad.size:
            log.info("table[%s] round %d: %d delta nodes, max |da2| %.2e, max |du/u| %.2e, "
                     "%d cells to refine", label, level, y.size, ea2.max(), eu.max(), bad.size)
        if bad.size == 0 or level == MAX_LEVELS:
            break
        y_new = mid[bad]
        un, an = reference_at(y_new)
        wn, rn = _wr(t, np.exp(y_new), un[at_nodes], an[at_nodes])
        order = np.argsort(np.concatenate([y, y_new]), kind="stable")
        y = np.concatenate([y, y_new])[order]
        w = np.concatenate([w, wn], axis=1)[:, order]
        r = np.concatenate([r, rn], axis=1)[:, order]
    m_a2, m_u = float(ea2.max()), float(eu.max())
    info = TableInfo(label, N_T, y.size, d_range, T_MAX_TABLE,
                     SAFETY * m_a2, SAFETY * m_u, "", m_a2, m_u, int(sample.size * tc.size))
    if not info.certified:
        log.warning("table[%s]: stated error |da2| <= %.2e, |du/u| <= %.2e exceeds %.0e "
                    "after %d rounds of refinement", label, info.max_abs_a2_error,
                    info.max_rel_u_error, TARGET_ERROR, MAX_LEVELS)
    return replace(table, info=info)


def measure_error(table: _Table, base: str, *, n_delta: int = 24, seed: int = 0,
                  n_t: int = 300, rtol: float = CHECK_RTOL, law: object = None
                  ) -> tuple[float, float]:
    """Max ``|a2 error|`` and max ``|u/u_base - 1|`` at random (delta, t) points.

    ``n_delta`` deltas log-uniform over the table's range and ``n_t`` times log-uniform in
    ``1 + t`` over ``[0, T_MAX_TABLE]`` (the same times at every delta), against the base
    solved at ``rtol``: an independent check of the stated bound.
    """
    rng = np.random.default_rng(seed)
    lo, hi = table.info.delta_range
    deltas = np.exp(rng.uniform(np.log(lo), np.log(hi), n_delta))
    t = np.sort(np.expm1(rng.uniform(0, np.log1p(T_MAX_TABLE), n_t)))
    u_ref, a2_ref = reference(base, t, deltas, rtol=rtol, law=law)
    ea2, eu = _errors(table, t, deltas, u_ref, a2_ref)
    return float(ea2.max()), float(eu.max())


def _arrays(table: _Table) -> dict[str, np.ndarray]:
    info = table.info
    return {"w": table.w, "r": table.r, "grid": np.array([table.x0, table.hx]), "y": table.y,
            "errors": np.array([info.max_abs_a2_error, info.max_rel_u_error,
                                info.measured_a2_error, info.measured_u_error,
                                info.n_checked])}


def _from_arrays(a: dict[str, np.ndarray], base: str, path: Path | None, law: object = None
                 ) -> _Table:
    x0, hx = (float(v) for v in a["grid"])
    ea2, eu, ma2, mu, n_checked = (float(v) for v in a["errors"])
    y, w, r = a["y"], a["w"], a["r"]
    if y.ndim != 1 or w.shape != (4, N_T, y.size) or r.shape != w.shape:
        raise InputError(f"table cache {path}: inconsistent shapes; delete the file")
    info = TableInfo(_label(base, law), N_T, y.size, delta_range(base, law), T_MAX_TABLE, ea2,
                     eu, str(path) if path is not None else "", ma2, mu, int(n_checked))
    jmap, inv_hb = _cell_map(y)
    return _Table(x0, hx, y, jmap, inv_hb, w, r, info)


def _label(base: str, law: object) -> str:
    """``TableInfo.base``: the base model, with the law's kind for a law's table."""
    return base if law is None else f"{base}|{lawshape.shape_label(law)}"


def load(base: str = "sonine2", law: object = None) -> _Table:
    """The table of ``base`` (with ``law``, that law's table): from the cache (verified),
    else built and cached when possible."""
    if law is None:
        return _load(base)
    key = (base, lawshape.shape_key(law))
    table = _LAW_TABLES.get(key)
    if table is None:
        if len(_LAW_TABLES) >= 8:
            _LAW_TABLES.pop(next(iter(_LAW_TABLES)))
        table = _LAW_TABLES[key] = _cached(base, law)
    return table


#: Law tables in memory, keyed by (base, law shape): at most 8, the oldest dropped first.
_LAW_TABLES: dict[tuple[str, str], _Table] = {}


@lru_cache(maxsize=4)
def _load(base: str) -> _Table:
    return _cached(base, None)


def _cached(base: str, law: object) -> _Table:
    label = _label(base, law)
    name = f"table-{base}" if law is None else f"lawtable-{base}-{law.kind}"
    arrays, path = cached_arrays(
        name, _provenance(base, law),
        lambda: _arrays(build(base, progress=True, law=law)),
        shapes={"w": (4, N_T, None), "r": (4, N_T, None), "y": (None,), "grid": (2,),
                "errors": (5,)},
        what=f"the {label} table ({N_DELTA} x {N_T} nodes before refinement)")
    return _from_arrays(arrays, base, path, law)


def _clear() -> None:
    """Forget the tables in memory (the cache files stay)."""
    _load.cache_clear()
    _LAW_TABLES.clear()


load.cache_clear = _clear  # type: ignore[attr-defined]  # as for an lru_cache


def info(base: str = "sonine2", law: object = None) -> TableInfo:
    """Provenance and measured error of the table of ``base`` (with ``law``: its table)."""
    return load(base, law).info


@njit(cache=True, inline="always")
def _basis(p, q, hx, hy):  # pragma: no cover - compiled
    """Cubic Hermite basis at ``p`` (x) and ``q`` (y) in [0, 1]: values and slopes."""
    p2 = p * p
    q2 = q * q
    hp0 = (2 * p - 3) * p2 + 1
    hp1 = (3 - 2 * p) * p2
    dp0 = (p2 - 2 * p + 1) * p * hx
    dp1 = (p2 - p) * p * hx
    hq0 = (2 * q - 3) * q2 + 1
    hq1 = (3 - 2 * q) * q2
    dq0 = (q2 - 2 * q + 1) * q * hy
    dq1 = (q2 - q) * q * hy
    return hp0, hp1, dp0, dp1, hq0, hq1, dq0, dq1


@njit(cache=True)
def _hermite(F, i, j, p, q, hx, hy):  # pragma: no cover - compiled
    hp0, hp1, dp0, dp1, hq0, hq1, dq0, dq1 = _basis(p, q, hx, hy)
    return (
        hp0 * (hq0 * F[0, i, j] + hq1 * F[0, i, j + 1] + dq0 * F[2, i, j] + dq1 * F[2, i, j + 1])
        + hp1 * (hq0 * F[0, i + 1, j] + hq1 * F[0, i + 1, j + 1]
                 + dq0 * F[2, i + 1, j] + dq1 * F[2, i + 1, j + 1])
        + dp0 * (hq0 * F[1, i, j] + hq1 * F[1, i, j + 1] + dq0 * F[3, i, j] + dq1 * F[3, i, j + 1])
        + dp1 * (hq0 * F[1, i + 1, j] + hq1 * F[1, i + 1, j + 1]
                 + dq0 * F[3, i + 1, j] + dq1 * F[3, i + 1, j + 1])
    )


@njit(cache=True, inline="always")
def _hermite2(WR, i, j, p, q, hx, hy):  # pragma: no cover - compiled
    """:func:`_hermite` of ``w`` and of ``r`` at one point from the interleaved ``WR``."""
    hp0, hp1, dp0, dp1, hq0, hq1, dq0, dq1 = _basis(p, q, hx, hy)
    i1 = i + 1
    j1 = j + 1
    # weights of (value, d/dx, d/dy, d2/dxdy) at the nodes (i, j), (i, j1), (i1, j), (i1, j1)
    a0, a1, a2, a3 = hp0 * hq0, dp0 * hq0, hp0 * dq0, dp0 * dq0
    b0, b1, b2, b3 = hp0 * hq1, dp0 * hq1, hp0 * dq1, dp0 * dq1
    c0, c1, c2, c3 = hp1 * hq0, dp1 * hq0, hp1 * dq0, dp1 * dq0
    e0, e1, e2, e3 = hp1 * hq1, dp1 * hq1, hp1 * dq1, dp1 * dq1
    w = (a0 * WR[i, j, 0] + a1 * WR[i, j, 1] + a2 * WR[i, j, 2] + a3 * WR[i, j, 3]
         + b0 * WR[i, j1, 0] + b1 * WR[i, j1, 1] + b2 * WR[i, j1, 2] + b3 * WR[i, j1, 3]
         + c0 * WR[i1, j, 0] + c1 * WR[i1, j, 1] + c2 * WR[i1, j, 2] + c3 * WR[i1, j, 3]
         + e0 * WR[i1, j1, 0] + e1 * WR[i1, j1, 1] + e2 * WR[i1, j1, 2] + e3 * WR[i1, j1, 3])
    r = (a0 * WR[i, j, 4] + a1 * WR[i, j, 5] + a2 * WR[i, j, 6] + a3 * WR[i, j, 7]
         + b0 * WR[i, j1, 4] + b1 * WR[i, j1, 5] + b2 * WR[i, j1, 6] + b3 * WR[i, j1, 7]
         + c0 * WR[i1, j, 4] + c1 * WR[i1, j, 5] + c2 * WR[i1, j, 6] + c3 * WR[i1, j, 7]
         + e0 * WR[i1, j1, 4] + e1 * WR[i1, j1, 5] + e2 * WR[i1, j1, 6] + e3 * WR[i1, j1, 7])
    return w, r


@njit(cache=True)
def _locate(ly, Y, J, inv_hb):  # pragma: no cover - compiled
    """Cell ``j`` of ``ln delta = ly`` (``Y[j] <= ly < Y[j+1]``, clamped), its ``q`` and width."""
    ny = Y.shape[0]
    b = int((ly - Y[0]) * inv_hb)
    b = min(max(b, 0), J.shape[0] - 1)
    j = J[b]
    while j < ny - 2 and ly >= Y[j + 1]:
        j += 1
    hy = Y[j + 1] - Y[j]
    return j, (ly - Y[j]) / hy, hy


@njit(cache=True)
def _curve(t, d, x0, hx, Y, J, inv_hb, WR, tau0_coef, u, a2):  # pragma: no cover
    """One delta at the times ``t`` (1-D, any order); False if a time is outside the table."""
    nx = WR.shape[0]
    j, q, hy = _locate(np.log(d), Y, J, inv_hb)
    inv_tau0 = d / tau0_coef
    t_max = np.expm1(x0 + hx * (nx - 1)) * (1.0 + 1e-12)
    for k in range(t.shape[0]):
        tk = t[k]
        if not (tk > 0.0 and tk <= t_max):
            if tk == 0.0:  # the initial state, exactly
                u[k] = 1.0
                a2[k] = 0.0
                continue
            return False
        fx = (np.log1p(tk) - x0) / hx
        i = min(max(int(fx), 0), nx - 2)
        p = fx - i
        w, r = _hermite2(WR, i, j, p, q, hx, hy)
        u[k] = np.exp(r - (5.0 / 3.0) * np.log1p(tk * inv_tau0))
        a2[k] = w * d
    return True


@njit(cache=True)
def _curve_into(t, d, x0, hx, Y, J, inv_hb, WR, tau0_coef, out):  # pragma: no cover
    """:func:`_curve` into the rows of ``out (2, len(t))``: one new array crosses the call
    (numba's dispatcher types each array argument, a fresh one or a view costing ~1 us)."""
    return _curve(t, d, x0, hx, Y, J, inv_hb, WR, tau0_coef, out[0], out[1])


@njit(cache=True)
def _evaluate_kernel(t, delta, x0, hx, Y, J, inv_hb, WR, tau0_coef, u, a2):  # pragma: no cover
    for m in range(t.shape[0]):
        _curve(t[m], delta[m], x0, hx, Y, J, inv_hb, WR, tau0_coef, u[m], a2[m])


@njit(cache=True)
def _coverage(t, delta, d_lo, d_hi, t_max):  # pragma: no cover - compiled
    """2 if some delta > d_hi; else 1 if some point is outside the table (or NaN); else 0."""
    code = 0
    for m in range(t.shape[0]):
        d = delta[m]
        if d > d_hi:
            return 2
        if not d >= d_lo:
            code = 1
        for k in range(t.shape[1]):
            if not t[m, k] <= t_max:
                code = 1
                break
    return code


def _evaluate(table: _Table, t: np.ndarray, delta: np.ndarray):
    """Interpolate at t (W, N) for delta (W,), all assumed inside the table."""
    if not t.flags.c_contiguous:
        t = np.ascontiguousarray(t)
    if not delta.flags.c_contiguous:
        delta = np.ascontiguousarray(delta)
    u = np.empty_like(t)
    a2 = np.empty_like(t)
    _evaluate_kernel(t, delta, table.x0, table.hx, table.y, table.jmap, table.inv_hb, table.wr,
                     _TAU0_COEF, u, a2)
    return u, a2


def solve_batch(t: np.ndarray, delta: np.ndarray, base: str = "sonine2", law: object = None):
    """Vectorised over walkers: ``t`` (W, N) in tau_c(0) (>= 0), ``delta`` (W,).

    Points outside the table (t > T_MAX_TABLE or delta outside [DELTA_MIN, DELTA_MAX], or
    below a law's domain) are solved with the base model itself (with ``law``).
    """
    if base not in BASES:
        raise InputError(f"base must be one of {', '.join(map(repr, BASES))}; got {base!r}")
    t = np.asarray(t, dtype=float)
    delta = np.asarray(delta, dtype=float)
    if t.ndim != 2 or delta.shape != (t.shape[0],):
        raise InputError(f"t must have shape (W, N) and delta shape (W,), got {t.shape} and "
                         f"{delta.shape}")
    table = load(base, law)
    d_lo, d_hi = table.info.delta_range
    code = _coverage(t, delta, d_lo, d_hi, T_MAX_TABLE)  # one compiled pass over the inputs
    if code == 2:
        raise InputError(f"delta must be at most {d_hi:g} for the table of "
                         f"{table.info.base!r} (the base model's range), got "
                         f"{np.nanmax(delta):g}")
    if code == 0:
        return _evaluate(table, t, delta)
    inside = (delta >= d_lo)[:, None] & (t <= T_MAX_TABLE)
    u = np.empty_like(t)
    a2 = np.empty_like(t)
    rows = np.all(inside, axis=1)
    if np.any(rows):
        u[rows], a2[rows] = _evaluate(table, t[rows], delta[rows])
    for i in np.flatnonzero(~rows):
        uniq, inv = np.unique(t[i], return_inverse=True)
        ui, ai = _base_solve(base, uniq, delta[i], law=law)
        u[i], a2[i] = ui[inv], ai[inv]
    return u, a2


def curve(t: np.ndarray, delta: float, base: str) -> tuple[np.ndarray, np.ndarray] | None:
    """The fast path of one curve: ``(u, a2)`` at ``t``, or ``None`` if a time is outside.

    ``t`` must be a C-contiguous 1-D float64 array and ``delta`` a float inside the table's
    delta range (the caller checks both: :func:`granular_dating.kinetics.evolve`); every
    time is checked (``0 <= t <= T_MAX_TABLE``, not NaN) in the compiled loop itself.  Only
    the two result arrays are allocated.
    """
    tab = load(base)
    out = np.empty((2, t.shape[0]))  # one allocation for both results
    if _curve_into(t, delta, tab.x0, tab.hx, tab.y, tab.jmap, tab.inv_hb, tab.wr, _TAU0_COEF,
                   out):
        return out[0], out[1]
    return None


def solve(t: np.ndarray, delta: float, base: str = "sonine2", law: object = None):
    """The table model at sorted times ``t`` (units of tau_c(0)); returns ``(u, a2)``."""
    u, a2 = solve_batch(np.asarray(t, dtype=float)[None, :], np.array([delta]), base=base,
                        law=law)
    return u[0], a2[0]


__all__ = ["solve", "solve_batch", "curve", "reference", "check_times", "load", "build", "info",
           "cache_dir", "TableInfo", "measure_error", "delta_range", "DELTA_MIN", "DELTA_MAX",
           "T_MAX_TABLE", "TARGET_ERROR"]
