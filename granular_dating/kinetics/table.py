"""Fast forward model ("table"): a precomputed model interpolated over (ln delta, ln(1+t)).

The shape of ``a2`` against ``t/tau_c(0)`` depends on ``delta`` alone, so one table serves
every fit.  The base model (``"sonine2"`` by default, any ODE model of :mod:`kinetics`) is
solved once at ``N_DELTA`` values of ``y = ln delta`` on ``N_T`` nodes of ``x = ln(1 + t)``,
and two smooth, O(1) quantities are interpolated:

* ``w = a2 / delta`` and
* ``r = ln u + (5/3) ln(1 + t/tau_0)`` (the Haff-like leading decay removed),

with bicubic Hermite interpolation (values, ``d/dx``, ``d/dy`` and ``d2/dxdy`` at the nodes,
from a tensor cubic spline through the node values), which is C1 and O(h^4) accurate.
The build measures the error against fresh solves of the base model at points off the
grid and stores it with the table (``TableInfo.max_abs_a2_error``, ``max_rel_u_error``).

The table covers ``delta`` in ``[DELTA_MIN, DELTA_MAX]`` and ``t`` in ``[0, T_MAX_TABLE]``;
outside it the base model is solved directly (never extrapolated).  Tables are built on
first use (a few seconds) and cached as ``.npz`` in the user's cache directory
(``$GRANULAR_DATING_CACHE``, else ``$XDG_CACHE_HOME/granular_dating``, else
``~/.cache/granular_dating``) through :mod:`granular_dating.cache`: each file carries its
provenance and a checksum, and one that is damaged, altered or of another grid is rebuilt;
an unwritable cache only costs the rebuild.
"""

from __future__ import annotations

import hashlib
import logging
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from numba import njit
from scipy.interpolate import RectBivariateSpline

from .. import __version__
from ..cache import cache_dir, cached_arrays
from ..timescales import tau_0
from ..validation import InputError
from . import TABLE_BASES

log = logging.getLogger(__name__)

DELTA_MIN: float = 1e-5
DELTA_MAX: float = 0.5
T_MAX_TABLE: float = 1e12
N_T: int = 641
N_DELTA: int = 161
BASE_RTOL: float = 1e-11
FORMAT: int = 1
#: Models a table can be built from.
BASES: tuple[str, ...] = TABLE_BASES


@dataclass(frozen=True)
class TableInfo:
    """Provenance and measured accuracy of a table."""

    base: str
    n_t: int
    n_delta: int
    delta_range: tuple[float, float]
    t_max: float
    max_abs_a2_error: float
    max_rel_u_error: float
    path: str


@dataclass(frozen=True)
class _Table:
    x0: float
    hx: float
    y0: float
    hy: float
    w: np.ndarray  # (4, N_T, N_DELTA): value, d/dx, d/dy, d2/dxdy
    r: np.ndarray
    info: TableInfo


def delta_max(base: str) -> float:
    """Upper end of the table's delta grid: DELTA_MAX or the base model's own limit."""
    from . import MODELS

    return min(DELTA_MAX, MODELS[base].delta_range[1])


def _provenance(base: str) -> dict:
    """What a cached table of ``base`` holds (checked on every read of the cache)."""
    return {"kind": "table", "format": FORMAT, "version": __version__, "base": base,
            "options": {"rtol": BASE_RTOL}, "data": _base_fingerprint(base),
            "grid": {"n_t": N_T, "n_delta": N_DELTA, "delta": [DELTA_MIN, delta_max(base)],
                     "t_max": T_MAX_TABLE}}


def _base_fingerprint(base: str) -> str:
    """Hash of the data files a base model reads, so that a new calibration rebuilds."""
    from importlib import resources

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
    "boltzmann": ("boltzmann_correction.json", "moments_coefficients.npz"),
    "closure": ("moments_coefficients.npz",),
    "closure3": ("moments_coefficients.npz",),
}


_TAU0_COEF: float = tau_0(1.0, 1.0)


def _tau0(delta):
    return tau_0(1.0, delta)


def _base_solve(base: str, t: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray]:
    from . import MODELS, get_solver

    solver = get_solver(base)
    opts = {"rtol": BASE_RTOL} if "rtol" in MODELS[base].options else {}
    return solver(t, float(delta), **opts)


def _base_grid(base: str, t: np.ndarray, deltas: np.ndarray):
    """``(u, a2)`` of shape (len(t), len(deltas)) from the base's ``solve_grid``, if it has one.

    A model module may provide ``solve_grid(t, deltas) -> (u, a2, ...)`` that integrates all
    deltas as one system (much faster than a loop for the closures); otherwise ``None``.
    """
    import importlib

    from . import MODELS

    module = importlib.import_module(MODELS[base].target.split(":")[0])
    grid = getattr(module, "solve_grid", None)
    if grid is None:
        return None
    out = grid(t, deltas)
    return np.asarray(out[0]), np.asarray(out[1])


def _hermite_data(x: np.ndarray, y: np.ndarray, f: np.ndarray) -> np.ndarray:
    spline = RectBivariateSpline(x, y, f, kx=3, ky=3, s=0)
    out = np.empty((4,) + f.shape)
    out[0] = f
    out[1] = spline(x, y, dx=1)
    out[2] = spline(x, y, dy=1)
    out[3] = spline(x, y, dx=1, dy=1)
    return out


def build(base: str = "sonine2", *, progress: bool = False) -> _Table:
    """Solve the base model on the grid and return the table (does not cache).

    Parameters
    ----------
    base : str
        Name of the model to tabulate.
    progress : bool
        Show a progress bar.
    """
    from tqdm.auto import tqdm

    x = np.linspace(0.0, np.log1p(T_MAX_TABLE), N_T)
    y = np.linspace(np.log(DELTA_MIN), np.log(delta_max(base)), N_DELTA)
    t = np.expm1(x)
    t[0] = 0.0
    deltas = np.exp(y)
    grid = _base_grid(base, t, deltas)
    if grid is not None:
        u, a2 = grid
        w = a2 / deltas
        r = np.log(u) + (5 / 3) * np.log1p(t[:, None] / _tau0(deltas))
    else:
        w = np.empty((N_T, N_DELTA))
        r = np.empty((N_T, N_DELTA))
        for j in tqdm(range(N_DELTA), desc=f"table[{base}]", disable=not progress):
            d = float(deltas[j])
            u, a2 = _base_solve(base, t, d)
            w[:, j] = a2 / d
            r[:, j] = np.log(u) + (5 / 3) * np.log1p(t / _tau0(d))
    table = _Table(x0=x[0], hx=x[1] - x[0], y0=y[0], hy=y[1] - y[0],
                   w=_hermite_data(x, y, w), r=_hermite_data(x, y, r),
                   info=TableInfo(base, N_T, N_DELTA, (DELTA_MIN, delta_max(base)), T_MAX_TABLE,
                                  np.nan, np.nan, ""))
    ea2, eu = measure_error(table, base, n_delta=24, seed=0)
    info = TableInfo(base, N_T, N_DELTA, (DELTA_MIN, delta_max(base)), T_MAX_TABLE, ea2, eu, "")
    return _Table(table.x0, table.hx, table.y0, table.hy, table.w, table.r, info)


def measure_error(table: _Table, base: str, *, n_delta: int = 24, seed: int = 0):
    """Max ``|a2 error|`` and max ``|u/u_base - 1|`` at random off-grid (delta, t) points."""
    rng = np.random.default_rng(seed)
    deltas = np.exp(rng.uniform(np.log(DELTA_MIN), np.log(delta_max(base)), n_delta))
    ea2 = eu = 0.0
    for d in deltas:
        t = np.sort(np.expm1(rng.uniform(0, np.log1p(T_MAX_TABLE), 300)))
        u_ref, a2_ref = _base_solve(base, t, d)
        u, a2 = _evaluate(table, t[None, :], np.array([d]))
        ea2 = max(ea2, float(np.max(np.abs(a2[0] - a2_ref))))
        eu = max(eu, float(np.max(np.abs(u[0] / u_ref - 1))))
    return ea2, eu


def _arrays(table: _Table) -> dict[str, np.ndarray]:
    info = table.info
    return {"w": table.w, "r": table.r, "grid": np.array([table.x0, table.hx, table.y0, table.hy]),
            "errors": np.array([info.max_abs_a2_error, info.max_rel_u_error])}


def _from_arrays(a: dict[str, np.ndarray], base: str, path: Path | None) -> _Table:
    x0, hx, y0, hy = (float(v) for v in a["grid"])
    ea2, eu = (float(v) for v in a["errors"])
    info = TableInfo(base, N_T, N_DELTA, (DELTA_MIN, delta_max(base)), T_MAX_TABLE, ea2, eu,
                     str(path) if path is not None else "")
    return _Table(x0, hx, y0, hy, a["w"], a["r"], info)


@lru_cache(maxsize=4)
def load(base: str = "sonine2") -> _Table:
    """The table of ``base``: from the cache (verified), else built and cached when possible."""
    shape = (4, N_T, N_DELTA)
    arrays, path = cached_arrays(
        f"table-{base}", _provenance(base), lambda: _arrays(build(base, progress=True)),
        shapes={"w": shape, "r": shape, "grid": (4,), "errors": (2,)},
        what=f"the {base} table ({N_DELTA} x {N_T} solves)")
    return _from_arrays(arrays, base, path)


def info(base: str = "sonine2") -> TableInfo:
    """Provenance and measured error of the table of ``base``."""
    return load(base).info


@njit(cache=True)
def _hermite(F, i, j, p, q, hx, hy):  # pragma: no cover - compiled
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
    return (
        hp0 * (hq0 * F[0, i, j] + hq1 * F[0, i, j + 1] + dq0 * F[2, i, j] + dq1 * F[2, i, j + 1])
        + hp1 * (hq0 * F[0, i + 1, j] + hq1 * F[0, i + 1, j + 1]
                 + dq0 * F[2, i + 1, j] + dq1 * F[2, i + 1, j + 1])
        + dp0 * (hq0 * F[1, i, j] + hq1 * F[1, i, j + 1] + dq0 * F[3, i, j] + dq1 * F[3, i, j + 1])
        + dp1 * (hq0 * F[1, i + 1, j] + hq1 * F[1, i + 1, j + 1]
                 + dq0 * F[3, i + 1, j] + dq1 * F[3, i + 1, j + 1])
    )


@njit(cache=True)
def _evaluate_kernel(t, delta, x0, hx, y0, hy, W, R, tau0_coef, u, a2):  # pragma: no cover
    nx = W.shape[1]
    ny = W.shape[2]
    for m in range(t.shape[0]):
        d = delta[m]
        fy = (np.log(d) - y0) / hy
        j = min(max(int(fy), 0), ny - 2)
        q = fy - j
        inv_tau0 = d / tau0_coef
        for k in range(t.shape[1]):
            fx = (np.log1p(t[m, k]) - x0) / hx
            i = min(max(int(fx), 0), nx - 2)
            p = fx - i
            w = _hermite(W, i, j, p, q, hx, hy)
            r = _hermite(R, i, j, p, q, hx, hy)
            u[m, k] = np.exp(r - (5.0 / 3.0) * np.log1p(t[m, k] * inv_tau0))
            a2[m, k] = w * d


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
    _evaluate_kernel(t, delta, table.x0, table.hx, table.y0, table.hy, table.w, table.r,
                     _TAU0_COEF, u, a2)
    return u, a2


def solve_batch(t: np.ndarray, delta: np.ndarray, base: str = "sonine2"):
    """Vectorised over walkers: ``t`` (W, N) in tau_c(0) (>= 0), ``delta`` (W,).

    Points outside the table (t > T_MAX_TABLE or delta outside [DELTA_MIN, DELTA_MAX]) are
    solved with the base model itself.
    """
    if base not in BASES:
        raise InputError(f"base must be one of {', '.join(map(repr, BASES))}; got {base!r}")
    t = np.asarray(t, dtype=float)
    delta = np.asarray(delta, dtype=float)
    if t.ndim != 2 or delta.shape != (t.shape[0],):
        raise InputError(f"t must have shape (W, N) and delta shape (W,), got {t.shape} and "
                         f"{delta.shape}")
    table = load(base)
    d_lo, d_hi = table.info.delta_range
    code = _coverage(t, delta, d_lo, d_hi, T_MAX_TABLE)  # one compiled pass over the inputs
    if code == 2:
        raise InputError(f"delta must be at most {d_hi:g} for the table of {base!r} (the "
                         f"base model's range), got {np.nanmax(delta):g}")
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
        ui, ai = _base_solve(base, uniq, delta[i])
        u[i], a2[i] = ui[inv], ai[inv]
    return u, a2


def solve(t: np.ndarray, delta: float, base: str = "sonine2"):
    """The table model at sorted times ``t`` (units of tau_c(0)); returns ``(u, a2)``."""
    u, a2 = solve_batch(np.asarray(t, dtype=float)[None, :], np.array([delta]), base=base)
    return u[0], a2[0]


__all__ = ["solve", "solve_batch", "load", "build", "info", "cache_dir", "TableInfo",
           "measure_error", "DELTA_MIN", "DELTA_MAX", "T_MAX_TABLE"]
