"""The compiled kernel of the mixture DSMC (:mod:`granular_dating.simulation.mixture`).

Majorant thinning per pair class of grains stored class by class, with the candidates drawn
a few ahead of their processing and their velocity rows prefetched (the kernel is bound by
the latency of its scattered reads).  The scheme, its exactness and its units are described
in the docstring of :mod:`granular_dating.simulation.mixture`; the random numbers are the
xoshiro256** generator of :mod:`granular_dating.simulation.monodisperse`.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from granular_dating.simulation.monodisperse import _next, _uniform


@njit(cache=True)
def _class_vmax2(v: np.ndarray, off: np.ndarray, out: np.ndarray) -> None:
    for a in range(off.shape[0] - 1):
        mx = 0.0
        for q in range(off[a], off[a + 1]):
            s = v[q, 0] * v[q, 0] + v[q, 1] * v[q, 1] + v[q, 2] * v[q, 2]
            if s > mx:
                mx = s
        out[a] = mx


@njit(cache=True)
def _majorant(vmax2, pa, pb, weight, rate, gmax, cum) -> float:
    """Per pair class: ``gmax`` and the cumulative majorant probabilities ``cum`` (the last
    is 1); return the total majorant rate ``Lambda``.

    The pair class of a candidate is the first ``p`` with ``U < cum[p]`` (``U`` uniform): a
    linear search, short because the pair classes are sorted by decreasing rate.
    """
    n_pairs = pa.shape[0]
    tot = 0.0
    for p in range(n_pairs):
        g = math.sqrt(vmax2[pa[p]]) + math.sqrt(vmax2[pb[p]])
        gmax[p] = g
        tot += weight[p] * rate[p] * g
        cum[p] = tot
    for p in range(n_pairs):
        cum[p] /= tot
    cum[n_pairs - 1] = 1.0
    return tot


@intrinsic
def _prefetch(typingctx, arr, row, col):
    """Hint the CPU to bring the cache line of ``arr[row, col]`` in (``llvm.prefetch``).

    No effect on any value: a pure performance hint for the scattered reads of the kernel.
    """
    if not isinstance(arr, types.Array) or arr.ndim != 2:
        return None
    sig = types.void(arr, row, col)

    def codegen(context, builder, signature, args):
        aryty, rowty, colty = signature.args
        ary = context.make_array(aryty)(context, builder, args[0])
        inds = [context.cast(builder, args[1], rowty, types.intp),
                context.cast(builder, args[2], colty, types.intp)]
        ptr = cgutils.get_item_pointer2(
            context, builder, data=ary.data, shape=cgutils.unpack_tuple(builder, ary.shape),
            strides=cgutils.unpack_tuple(builder, ary.strides), layout=aryty.layout,
            inds=inds, wraparound=False)
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [ptr.type, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
        # read access, high temporal locality, data cache
        builder.call(fn, [ptr, ir.Constant(i32, 0), ir.Constant(i32, 3), ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return sig, codegen


#: Candidates drawn ahead of their processing (their rows of ``v`` are prefetched).
_AHEAD = 8


@njit(cache=True, inline="always")
def _draw(rng, cum, pa, pb, off, v, ring, slot):
    """Draw a candidate ``(p, i, j)`` from the majorant into ``ring[slot]``; prefetch its rows."""
    n_pairs = pa.shape[0]
    p = 0
    if n_pairs > 1:
        x = _uniform(rng)
        while p < n_pairs - 1 and x >= cum[p]:
            p += 1
    a = pa[p]
    b = pb[p]
    na = np.uint64(off[a + 1] - off[a])
    z = _next(rng)
    i = off[a] + np.int64(((z >> np.uint64(32)) * na) >> np.uint64(32))
    if a == b:
        j = off[a] + np.int64(((z & np.uint64(0xFFFFFFFF)) * (na - np.uint64(1)))
                              >> np.uint64(32))
        if j >= i:
            j += np.int64(1)
    else:
        nb = np.uint64(off[b + 1] - off[b])
        j = off[b] + np.int64(((z & np.uint64(0xFFFFFFFF)) * nb) >> np.uint64(32))
    ring[slot, 0] = p
    ring[slot, 1] = i
    ring[slot, 2] = j
    _prefetch(v, i, 0)
    _prefetch(v, i, 2)
    _prefetch(v, j, 0)
    _prefetch(v, j, 2)


@njit(cache=True)
def _advance_mixture(
    v, off, pa, pb, weight, rate, cfac, eps_p, fi, fj, t, t_end, max_candidates, rng,
    mode, table, i_lo, shift, s_e, class_hits,
):
    """Run candidate collisions while the clock stays <= ``t_end`` (module docstring).

    Candidates are drawn ``_AHEAD`` at a time ahead of their processing (so that the
    scattered reads of their velocities overlap); whenever the majorant changes, the pending
    ones are discarded unseen and drawn again from the new majorant, so every candidate is a
    draw from the majorant in force when it is processed.  ``class_hits[a]`` is incremented
    once per grain of class ``a`` taking part in a collision.  Returns ``(t, accepted,
    candidates, clamped)`` as the monodisperse kernel.
    """
    n = v.shape[0]
    n_pairs = pa.shape[0]
    vmax2 = np.empty(off.shape[0] - 1)
    _class_vmax2(v, off, vmax2)
    gmax = np.empty(n_pairs)
    cum = np.empty(n_pairs)
    lam = _majorant(vmax2, pa, pb, weight, rate, gmax, cum)
    dt = 1.0 / lam
    ring = np.empty((_AHEAD, 3), dtype=np.int64)
    for q in range(_AHEAD):
        _draw(rng, cum, pa, pb, off, v, ring, q)
    head = 0
    accepted = 0
    cand = 0
    clamped = 0
    since_rescan = 0
    last = table.shape[0] - 1
    sh = np.int64(shift)
    fmask = (np.int64(1) << sh) - np.int64(1)
    fscale = 1.0 / float(np.int64(1) << sh)
    while cand < max_candidates:
        tn = t + dt
        if tn > t_end:
            break
        t = tn
        cand += 1
        p = ring[head, 0]
        i = ring[head, 1]
        j = ring[head, 2]
        _draw(rng, cum, pa, pb, off, v, ring, head)
        head = (head + 1) % _AHEAD
        gx = v[i, 0] - v[j, 0]
        gy = v[i, 1] - v[j, 1]
        gz = v[i, 2] - v[j, 2]
        g2 = gx * gx + gy * gy + gz * gz
        r = _uniform(rng) * gmax[p]
        if r * r >= g2:
            continue
        ig = 1.0 / math.sqrt(g2)
        while True:  # w uniform on the unit sphere (Marsaglia 1972)
            u1 = 2.0 * _uniform(rng) - 1.0
            u2 = 2.0 * _uniform(rng) - 1.0
            s = u1 * u1 + u2 * u2
            if s < 1.0:
                break
        f = 2.0 * math.sqrt(1.0 - s)
        ex = gx * ig + u1 * f
        ey = gy * ig + u2 * f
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
        if mode == 0:
            eps = eps_p[p]
        else:
            gl = gn * cfac[p]
            if s_e > 0.0:
                gl *= max(1.0 - 3.0 * t / s_e, 0.0) ** (1.0 / 3.0)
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
        q = (1.0 + eps) * gn
        qi = q * fi[p]
        qj = q * fj[p]
        v[i, 0] -= qi * ex
        v[i, 1] -= qi * ey
        v[i, 2] -= qi * ez
        v[j, 0] += qj * ex
        v[j, 1] += qj * ey
        v[j, 2] += qj * ez
        accepted += 1
        a = pa[p]
        b = pb[p]
        class_hits[a] += 1
        class_hits[b] += 1
        si = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
        sj = v[j, 0] * v[j, 0] + v[j, 1] * v[j, 1] + v[j, 2] * v[j, 2]
        grow = False
        if si > vmax2[a]:
            vmax2[a] = si
            grow = True
        if sj > vmax2[b]:
            vmax2[b] = sj
            grow = True
        since_rescan += 1
        if since_rescan >= n:
            _class_vmax2(v, off, vmax2)
            since_rescan = 0
            grow = True
        if grow:
            lam = _majorant(vmax2, pa, pb, weight, rate, gmax, cum)
            dt = 1.0 / lam
            for q in range(_AHEAD):  # the pending candidates were drawn from the old majorant
                _draw(rng, cum, pa, pb, off, v, ring, q)
            head = 0
    return t, accepted, cand, clamped


