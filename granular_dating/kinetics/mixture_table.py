"""A table of the mixture model for fits: ``ln u_k`` and ``a2_k`` over ``(ln delta, p, ln(1+t))``.

A fit evaluates the mixture model (:func:`granular_dating.kinetics.evolve_mixture`, model
``"closure3"``, 45 ms - 0.4 s per solve; compiled, ``mixture_forward``, 1-50 ms) at every
walker's ``delta`` and size distribution.
For fixed class radii the model depends on ``delta``, the number fractions and the time
``t`` (units of ``tau_c(0)``); the fractions of a fit are a one-parameter family
``x(p)`` (the power-law index ``q`` of :func:`granular_dating.cloud.sizes.power_law_fractions`,
or a single fixed vector).  This module tabulates the solution once per radii and family on
a uniform grid in ``ln delta`` and ``p`` and in ``x = ln(1 + t)``, cached on disk
(:func:`granular_dating.base.cache.cached_arrays`), and interpolates it with 4-point Lagrange
(cubic) weights along each axis, vectorised over walkers.  Its error against direct solves,
at points between the nodes, is stated in ``docs/mixtures.md`` (*The fit's table*) and checked
by ``tests/test_mixture_fit.py``.

:func:`granular_dating.kinetics.mixture.mixture_forward` (the compiled ``"closure3"``,
within 1e-4 in ``u_k`` and 1e-5 in ``a2_k`` of ``evolve_mixture``) is the solve each node
calls: ``(u, a2)`` of shape ``(K, n)`` for sorted times ``t``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numba import njit

from ..base.cache import cached_arrays, digest
from ..base.progress import progress_bar as tqdm
from ..base.validation import InputError
from ..physics.laws import is_law
from .lawshape import shape_key
from .mixture import mixture_forward  # the compiled closure3 (docs/mixtures.md)

log = logging.getLogger(__name__)

#: Version of the table's layout and rule (part of its cache key); 2: the nodes solved by
#: the compiled ``mixture_forward`` (1: by ``evolve_mixture``).
TABLE_VERSION: int = 2

#: Largest time of the table, in ``tau_c(0)`` (beyond: outside the fit's support).
S_MAX: float = 1e5

#: Nodes in ``x = ln(1 + t)`` on ``[0, ln(1 + S_MAX)]``.
N_X: int = 321

#: Default spacing of the ``ln delta`` nodes and of the ``p`` nodes.
H_LN_DELTA: float = 0.2
H_P: float = 0.25


def _grid(lo: float, hi: float, h: float) -> np.ndarray:
    """Uniform nodes covering ``[lo, hi]`` with spacing at most ``h``, one node of margin
    on each side (the 4-point stencil stays inside)."""
    n = max(2, math.ceil((hi - lo) / h))
    step = (hi - lo) / n
    return lo + step * np.arange(-1, n + 2)


@dataclass(frozen=True)
class MixtureTable:
    """The tabulated mixture model of one set of radii and one family of fractions.

    Attributes
    ----------
    ln_delta : ndarray (nd,)
        Uniform nodes in ``ln delta`` (with one node of margin on each side of the range).
    p : ndarray (np,)
        Uniform nodes of the family's parameter (``q``), or one node (fixed fractions).
    x_max : float
        ``ln(1 + S_MAX)``; the ``x`` nodes are ``linspace(0, x_max, N_X)``.
    ln_u, a2 : ndarray (nd, np, K, nx)
        ``ln(T_k/T0)`` and ``a2_k`` at the nodes.
    """

    ln_delta: np.ndarray
    p: np.ndarray
    x_max: float
    ln_u: np.ndarray
    a2: np.ndarray

    @property
    def K(self) -> int:
        """Number of classes."""
        return int(self.ln_u.shape[2])

    @property
    def delta_range(self) -> tuple[float, float]:
        """``delta`` range of the table (inside the margin nodes)."""
        return float(np.exp(self.ln_delta[1])), float(np.exp(self.ln_delta[-2]))

    @property
    def p_range(self) -> tuple[float, float]:
        """Range of the parameter ``p`` (a single value for fixed fractions)."""
        if self.p.size == 1:
            return float(self.p[0]), float(self.p[0])
        return float(self.p[1]), float(self.p[-2])

    def curves(self, delta: np.ndarray, p: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """``ln u`` and ``a2`` on the ``x`` nodes for walkers ``(W,)``: each ``(W, K, nx)``.

        ``delta`` and ``p`` must be inside the table's ranges (not checked here)."""
        wd, i0 = _weights(np.log(np.asarray(delta, dtype=float)), self.ln_delta)
        if self.p.size == 1:
            lu = np.einsum("wi,wikx->wkx", wd, self.ln_u[i0[:, None] + np.arange(4), 0])
            a2 = np.einsum("wi,wikx->wkx", wd, self.a2[i0[:, None] + np.arange(4), 0])
            return lu, a2
        wp, j0 = _weights(np.asarray(p, dtype=float), self.p)
        ii = i0[:, None, None] + np.arange(4)[None, :, None]
        jj = j0[:, None, None] + np.arange(4)[None, None, :]
        w = wd[:, :, None] * wp[:, None, :]
        lu = np.einsum("wij,wijkx->wkx", w, self.ln_u[ii, jj])
        a2 = np.einsum("wij,wijkx->wkx", w, self.a2[ii, jj])
        return lu, a2

    def evaluate(self, tau: np.ndarray, klass: np.ndarray, delta: np.ndarray,
                 p: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``u`` and ``a2`` of rows ``(W, R)``: times ``tau`` (``tau_c(0)``, in
        ``[0, S_MAX]``) of the classes ``klass (R,)`` for walkers ``delta (W,)``, ``p (W,)``
        (inside the table's ranges; not checked here).  Tensor-product 4-point Lagrange
        interpolation: 4 x 4 x 4 nodes per row (4 x 4 for fixed fractions)."""
        tau = np.ascontiguousarray(tau, dtype=float)
        W, R = tau.shape
        nx = self.ln_u.shape[-1]
        delta = np.ascontiguousarray(np.broadcast_to(np.asarray(delta, dtype=float), (W,)))
        pv = (np.zeros(W) if self.p.size == 1 else
              np.ascontiguousarray(np.broadcast_to(np.asarray(p, dtype=float), (W,))))
        lu, a2 = np.empty((W, R)), np.empty((W, R))
        _evaluate_kernel(tau, np.ascontiguousarray(klass, dtype=np.int64), np.log(delta), pv,
                         float(self.ln_delta[0]), float(self.ln_delta[1] - self.ln_delta[0]),
                         float(self.p[0]),
                         float(self.p[1] - self.p[0]) if self.p.size > 1 else 1.0,
                         self.x_max / (nx - 1), self._flat_u, self._flat_a2, lu, a2)
        return np.exp(lu), a2

    @cached_property
    def _flat_u(self) -> np.ndarray:
        return np.ascontiguousarray(self.ln_u, dtype=float)

    @cached_property
    def _flat_a2(self) -> np.ndarray:
        return np.ascontiguousarray(self.a2, dtype=float)

    def evaluate_numpy(self, tau: np.ndarray, klass: np.ndarray, delta: np.ndarray,
                       p: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`evaluate` in numpy (the reference of the compiled kernel's tests)."""
        tau = np.asarray(tau, dtype=float)
        W, R = tau.shape
        nx = self.ln_u.shape[-1]
        grid_x = np.linspace(0.0, self.x_max, nx)
        wx, k0 = _weights(np.log1p(tau).ravel(), grid_x)
        wx, k0 = wx.reshape(W, R, 4), k0.reshape(W, R)
        wd, i0 = _weights(np.log(np.asarray(delta, dtype=float)), self.ln_delta)
        four = np.arange(4)
        ii = (i0[:, None] + four)[:, None, :, None, None]           # (W, 1, 4, 1, 1)
        kk = (k0[:, :, None] + four)[:, :, None, None, :]           # (W, R, 1, 1, 4)
        cls = np.asarray(klass, dtype=np.int64)[None, :, None, None, None]
        if self.p.size == 1:
            jj = np.zeros((1, 1, 1, 1, 1), dtype=np.int64)
            w = wd[:, None, :, None, None] * wx[:, :, None, None, :]
        else:
            wp, j0 = _weights(np.asarray(p, dtype=float), self.p)
            jj = (j0[:, None] + four)[:, None, None, :, None]       # (W, 1, 1, 4, 1)
            w = (wd[:, None, :, None, None] * wp[:, None, None, :, None]
                 * wx[:, :, None, None, :])
        _, n_p, K, _ = self.ln_u.shape
        flat = (((ii * n_p + jj) * K + cls) * nx + kk).reshape(W, R, -1)  # one gather
        w = np.broadcast_to(w, flat.shape[:2] + w.shape[2:]).reshape(W, R, -1)
        lu = np.einsum("wrn,wrn->wr", w, self.ln_u.reshape(-1)[flat])
        a2 = np.einsum("wrn,wrn->wr", w, self.a2.reshape(-1)[flat])
        return np.exp(lu), a2


    def class_log_u(self, tau: np.ndarray, delta: np.ndarray, p: np.ndarray | None = None,
                    klass: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """``(ln u, d ln u / d tau)`` of one class at ``tau (W,)`` (``tau_c(0)``, in
        ``[0, S_MAX]``): the cubic of :meth:`evaluate` along ``x`` and its derivative
        (compiled)."""
        tau = np.ascontiguousarray(tau, dtype=float)
        val, slope = np.empty(tau.size), np.empty(tau.size)
        status = np.zeros(tau.size, dtype=np.int8)
        _class_kernel(0, tau, *self._class_args(delta, p, klass, tau.size), val, slope,
                      status)
        return val, slope

    def invert_class_log_u(self, target: np.ndarray, delta: np.ndarray,
                           p: np.ndarray | None = None, klass: int = 0
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(tau, slope, outside)``: the time at which ``ln u`` of one class equals
        ``target (W,)`` (<= 0), ``d ln u / d tau`` there, and the walkers the table does not
        cover (``target`` above ``ln u`` at the impact or below it at ``S_MAX``, or a curve
        that does not fall in the bracket; their values NaN).  The bracket is the node
        interval where the tabulated curve crosses ``target`` (bisection over the nodes); in
        it, Newton's method on the cubic of :meth:`class_log_u` (bisection where a step
        leaves the bracket), to ``1e-13`` in ``ln u`` (compiled)."""
        target = np.ascontiguousarray(target, dtype=float)
        tau, slope = np.empty(target.size), np.empty(target.size)
        status = np.zeros(target.size, dtype=np.int8)
        _class_kernel(1, target, *self._class_args(delta, p, klass, target.size), tau,
                      slope, status)
        return tau, slope, status.astype(bool)

    def _class_args(self, delta: np.ndarray, p: np.ndarray | None, klass: int, n: int
                    ) -> tuple:
        ln_d = np.ascontiguousarray(np.broadcast_to(np.log(np.asarray(delta, dtype=float)),
                                                    (n,)))
        pv = (np.zeros(n) if self.p.size == 1 else
              np.ascontiguousarray(np.broadcast_to(np.asarray(p, dtype=float), (n,))))
        nx = self.ln_u.shape[-1]
        return (ln_d, pv, int(klass), float(self.ln_delta[0]),
                float(self.ln_delta[1] - self.ln_delta[0]), float(self.p[0]),
                float(self.p[1] - self.p[0]) if self.p.size > 1 else 1.0,
                self.x_max / (nx - 1), self._flat_u)

@njit(cache=True)
def _stencil(z: float, n: int) -> tuple[int, float, float, float, float]:  # pragma: no cover
    """First node and 4-point Lagrange weights of the scaled coordinate ``z`` (as
    :func:`_weights`)."""
    i0 = min(max(int(math.floor(z)) - 1, 0), n - 4)
    s = z - i0
    return (i0, -(s - 1) * (s - 2) * (s - 3) / 6, s * (s - 2) * (s - 3) / 2,
            -s * (s - 1) * (s - 3) / 2, s * (s - 1) * (s - 2) / 6)


@njit(cache=True)
def _walker_stencil(ln_d, p, d0, hd, p0, hp, nd, n_p, wd, wp):  # pragma: no cover - compiled
    """One walker's stencils in ``ln delta`` and ``p``: their first nodes and the number of
    ``p`` nodes used (1 for fixed fractions), the weights written into ``wd`` and ``wp``."""
    i0, wd[0], wd[1], wd[2], wd[3] = _stencil((ln_d - d0) / hd, nd)
    if n_p == 1:
        wp[0], wp[1], wp[2], wp[3] = 1.0, 0.0, 0.0, 0.0
        return i0, 0, 1
    j0, wp[0], wp[1], wp[2], wp[3] = _stencil((p - p0) / hp, n_p)
    return i0, j0, 4


@njit(cache=True)
def _evaluate_kernel(tau, klass, ln_delta, p, d0, hd, p0, hp, hx, lu_tab, a2_tab, lu_out,
                     a2_out):  # pragma: no cover - compiled
    """The tensor-product 4-point Lagrange interpolation of :meth:`MixtureTable.evaluate`,
    row by row: ``ln u`` and ``a2`` of ``(W, R)`` rows."""
    nd, n_p, _, nx = lu_tab.shape
    W, R = tau.shape
    wd = np.empty(4)
    wp = np.empty(4)
    wx = np.empty(4)
    for w in range(W):
        i0, j0, nj = _walker_stencil(ln_delta[w], p[w], d0, hd, p0, hp, nd, n_p, wd, wp)
        for r in range(R):
            k0, wx[0], wx[1], wx[2], wx[3] = _stencil(math.log1p(tau[w, r]) / hx, nx)
            c = klass[r]
            su = 0.0
            sa = 0.0
            for i in range(4):
                for j in range(nj):
                    wij = wd[i] * wp[j]
                    for k in range(4):
                        wt = wij * wx[k]
                        su += wt * lu_tab[i0 + i, j0 + j, c, k0 + k]
                        sa += wt * a2_tab[i0 + i, j0 + j, c, k0 + k]
            lu_out[w, r] = su
            a2_out[w, r] = sa


@njit(cache=True)
def _cubic(y, s):  # pragma: no cover - compiled
    """Value and derivative (per unit of ``s``) at ``s`` of the 4-point Lagrange cubic
    through ``y[0..3]`` at the stencil's nodes 0..3 (the weights of :func:`_stencil`)."""
    v = (-(s - 1) * (s - 2) * (s - 3) / 6 * y[0] + s * (s - 2) * (s - 3) / 2 * y[1]
         - s * (s - 1) * (s - 3) / 2 * y[2] + s * (s - 1) * (s - 2) / 6 * y[3])
    dv = (-(3 * s * s - 12 * s + 11) / 6 * y[0] + (3 * s * s - 10 * s + 6) / 2 * y[1]
          - (3 * s * s - 8 * s + 3) / 2 * y[2] + (3 * s * s - 6 * s + 2) / 6 * y[3])
    return v, dv


@njit(cache=True)
def _node(lu_tab, c, k, i0, j0, nj, wd, wp):  # pragma: no cover - compiled
    """The class-``c`` curve at the ``x`` node ``k`` for one walker's stencil weights."""
    v = 0.0
    for i in range(4):
        for j in range(nj):
            v += wd[i] * wp[j] * lu_tab[i0 + i, j0 + j, c, k]
    return v


@njit(cache=True)
def _class_kernel(mode, values, ln_delta, p, c, d0, hd, p0, hp, hx, lu_tab, out_a, out_b,
                  status):  # pragma: no cover - compiled
    """Per walker: ``mode = 0``, ``values`` are times: ``(ln u, d ln u/d tau)``; ``mode =
    1``, ``values`` are targets of ``ln u``: ``(tau, d ln u/d tau)`` and ``status = 1``
    where the table does not cover the target."""
    nd, n_p, _, nx = lu_tab.shape
    wd = np.empty(4)
    wp = np.empty(4)
    y = np.empty(4)
    for w in range(values.size):
        i0, j0, nj = _walker_stencil(ln_delta[w], p[w], d0, hd, p0, hp, nd, n_p, wd, wp)
        if mode == 0:
            z = math.log1p(values[w]) / hx
            k0 = min(max(int(math.floor(z)) - 1, 0), nx - 4)
            s = z - k0
        else:
            target = values[w]
            top = _node(lu_tab, c, 0, i0, j0, nj, wd, wp)
            bottom = _node(lu_tab, c, nx - 1, i0, j0, nj, wd, wp)
            if not (target <= top and target > bottom):
                status[w] = 1
                out_a[w] = np.nan
                out_b[w] = np.nan
                continue
            a, b = 0, nx - 1  # curve(a) >= target > curve(b)
            while b - a > 1:
                mid = (a + b) // 2
                if _node(lu_tab, c, mid, i0, j0, nj, wd, wp) >= target:
                    a = mid
                else:
                    b = mid
            k0 = min(max(a - 1, 0), nx - 4)
        for k in range(4):
            y[k] = _node(lu_tab, c, k0 + k, i0, j0, nj, wd, wp)
        if mode == 1:
            lo = float(a - k0)
            hi = lo + 1.0
            ya, yb = y[a - k0], y[a - k0 + 1]
            s = lo + ((ya - target) / (ya - yb) if ya > yb else 0.5)
            for _ in range(60):
                v, dv = _cubic(y, s)
                f = v - target
                if abs(f) <= 1e-13:
                    break
                if f > 0:
                    lo = s
                else:
                    hi = s
                new = s - f / dv if dv < 0 else 0.5 * (lo + hi)
                if not (lo <= new <= hi):
                    new = 0.5 * (lo + hi)
                if new == s:
                    break
                s = new
        v, dv = _cubic(y, s)
        x = hx * (k0 + s)
        tau = math.expm1(x) if mode == 1 else values[w]
        slope = dv / hx / (1.0 + tau)
        if mode == 1:
            if not (dv < 0):
                status[w] = 1
                out_a[w] = np.nan
                out_b[w] = np.nan
                continue
            out_a[w] = tau
        else:
            out_a[w] = v
        out_b[w] = slope


def _weights(v: np.ndarray, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """4-point Lagrange weights ``(n, 4)`` and first stencil indices ``(n,)`` of values ``v``
    on uniform ``nodes`` (the stencil is the two nodes each side, clamped inside)."""
    h = nodes[1] - nodes[0]
    z = (np.asarray(v, dtype=float) - nodes[0]) / h
    i0 = np.clip(np.floor(z).astype(np.int64) - 1, 0, nodes.size - 4)
    s = z - i0  # in [1, 2] inside; the stencil nodes are at 0, 1, 2, 3
    w = np.stack([-(s - 1) * (s - 2) * (s - 3) / 6, s * (s - 2) * (s - 3) / 2,
                  -s * (s - 1) * (s - 3) / 2, s * (s - 1) * (s - 2) / 6], axis=-1)
    return w, i0


#: Spacing of the ``ln delta`` nodes for a one-scale law other than the viscoelastic one:
#: its ``eps`` depends on ``delta_eff^5`` (``z = v / v_c``), so the curves bend faster in
#: ``ln delta`` than the viscoelastic law's (``delta^1``); at the production spacing an
#: exponential law's table missed ``u`` by 3.6e-4 at ``delta = 0.39``, at half of it by 2e-5
#: (docs/mixtures.md, *Other restitution laws*).
H_LN_DELTA_LAW: float = 0.1


def law_spacing(law: Any) -> float:
    """The ``ln delta`` spacing of the table of ``law`` (:func:`table_law`'s result):
    :data:`H_LN_DELTA` for the viscoelastic and constant laws, :data:`H_LN_DELTA_LAW` for
    the others."""
    return H_LN_DELTA if law is None or law.kind == "constant" else H_LN_DELTA_LAW


#: Kinds of restitution law a mixture table takes (those of ``mixture_forward``; the laws
#: with a kink in ``eps`` are refused there).
TABLE_LAWS: tuple[str, ...] = ("viscoelastic", "constant", "exponential")


def table_law(law: Any) -> Any:
    """The law a table is built for: ``None`` for the viscoelastic law (given or not; the
    nodes do not depend on its scale), else the law itself.

    Raises
    ------
    InputError
        A law of a kind outside :data:`TABLE_LAWS`, or not a law.
    """
    if law is None:
        return None
    if not is_law(law):
        raise InputError(f"law must be a restitution law of granular_dating.physics.laws, "
                         f"got {type(law).__name__}")
    if law.kind not in TABLE_LAWS:
        raise InputError(f"law of kind {law.kind!r}: the mixture table takes the "
                         f"{', '.join(TABLE_LAWS)} laws only (the kink of its eps is too "
                         "rough for the compiled mixture model); solve it with evolve_mixture")
    return None if law.kind == "viscoelastic" else law


def _law_provenance(law: Any) -> dict[str, Any]:
    """The cache key's part of a law: its shape (a one-scale law's nodes are solved at
    ``delta_eff``, whatever its scale); nothing for the viscoelastic law (the key of the
    tables built before laws were taken)."""
    return {} if law is None else {"law": shape_key(law)}


def _solve_node(t: np.ndarray, delta: float, radii: np.ndarray, fractions: np.ndarray,
                law: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(ln u, a2)`` of one node, each ``(K, n)`` (``mixture_forward``, ``"closure3"``)."""
    u, a = mixture_forward(t, delta, radii, fractions, law)[:2]
    return np.log(u), a


def build_table(radii: Any, p_nodes: Any, fractions: Any, delta_range: tuple[float, float],
                *, h_ln_delta: float = H_LN_DELTA, progress: bool = False,
                law: Any = None) -> MixtureTable:
    """The table of radii ``radii (K,)`` (relative to class 0) and fractions
    ``fractions (np, K)`` at the uniform parameter nodes ``p_nodes (np,)``, for ``delta`` in
    ``delta_range``: built (one solve per node) or read from the cache.

    Parameters
    ----------
    radii : array_like (K,)
        Class radii, increasing, relative to class 0 (``radii[0] = 1``).
    p_nodes : array_like (np,)
        Uniform nodes of the family's parameter, with one node of margin each side (or a
        single node: fixed fractions).
    fractions : array_like (np, K)
        The number fractions at each node.
    delta_range : (float, float)
        ``delta`` of the fits (class 0 with itself; ``delta_eff`` of a one-scale law); the
        nodes cover it with a margin.
    h_ln_delta : float
        Spacing of the ``ln delta`` nodes.
    progress : bool
        Show a progress bar of the solves.
    law : restitution law, optional
        A law of :mod:`granular_dating.physics.laws` of a kind in :data:`TABLE_LAWS`
        (default: the viscoelastic law), with the pair scaling of
        :func:`granular_dating.kinetics.evolve_mixture`.  A constant law does not depend on
        ``delta``: one solve per ``p`` node, the same on every ``delta`` node (the
        interpolation in ``delta`` is then exact).

    Raises
    ------
    InputError
        Fractions of the wrong shape, an empty ``delta_range``, or a law the table does not
        take (:func:`table_law`).
    """
    law = table_law(law)
    constant = law is not None and law.kind == "constant"
    r = np.asarray(radii, dtype=float)
    pn = np.atleast_1d(np.asarray(p_nodes, dtype=float))
    fr = np.atleast_2d(np.asarray(fractions, dtype=float))
    if fr.shape != (pn.size, r.size):
        raise InputError(f"fractions must have shape ({pn.size}, {r.size}), got {fr.shape}")
    lo, hi = (float(v) for v in delta_range)
    if not (0 < lo < hi):
        raise InputError(f"delta_range must be 0 < lo < hi, got {delta_range}")
    ln_d = _grid(math.log(lo), math.log(hi), h_ln_delta)
    x_max = math.log1p(S_MAX)
    t = np.expm1(np.linspace(0.0, x_max, N_X))
    t[-1] = S_MAX
    provenance = {"version": TABLE_VERSION, "model": "closure3 (mixture_forward)",
                  "radii": r.tolist(),
                  "p": pn.tolist(), "fractions": digest({"f": fr}), "ln_delta": ln_d.tolist(),
                  "n_x": N_X, "s_max": S_MAX} | _law_provenance(law)

    def build() -> dict[str, np.ndarray]:
        K = r.size
        lu = np.empty((ln_d.size, pn.size, K, N_X))
        a2 = np.empty_like(lu)
        nodes = [(i, j) for i in range(1 if constant else ln_d.size) for j in range(pn.size)]
        log.info("mixture table: %d solves (K = %d)", len(nodes), K)
        for i, j in tqdm(nodes, desc="mixture table", disable=not progress):
            lu[i, j], a2[i, j] = _solve_node(t, math.exp(ln_d[i]), r, fr[j], law)
        if constant:  # eps does not depend on the speed: every delta node is the same
            lu[1:], a2[1:] = lu[0], a2[0]
        return {"ln_u": lu, "a2": a2}

    arrays, _ = cached_arrays("mixture-table", provenance, build,
                              shapes={"ln_u": (ln_d.size, pn.size, r.size, N_X),
                                      "a2": (ln_d.size, pn.size, r.size, N_X)},
                              what="mixture table")
    return MixtureTable(ln_d, pn, x_max, np.asarray(arrays["ln_u"]), np.asarray(arrays["a2"]))


__all__ = ["MixtureTable", "build_table", "mixture_forward", "table_law", "S_MAX", "N_X",
           "TABLE_LAWS", "TABLE_VERSION", "H_LN_DELTA_LAW", "law_spacing"]
