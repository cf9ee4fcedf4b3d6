"""Derive the pair collision moments of a mixture of Sonine-corrected Maxwellian classes.

Development tool (pure Python, exact rationals; a few CPU minutes).  Writes
``granular_dating/data/mixture_moments_coefficients.npz``::

    python scripts/derive_mixture_moments.py granular_dating/data/mixture_moments_coefficients.npz

Reduction (``docs/mixtures.md``).  Classes ``i``, ``j`` have velocity variances ``s_i``, ``s_j``
per component and ``f_k = Maxwellian_k (1 + a_k S2(c_k^2) + b_k S3(c_k^2))`` (``a = a2``,
``b = a3``), ``c_k^2 = v_k^2 / (2 s_k)``.  With
``S = s_i + s_j``, ``p = sqrt(s_i/S)``, ``q = sqrt(s_j/S)`` (``p^2 + q^2 = 1``), two independent
standard normal vectors ``G`` (centre of mass) and ``h`` (relative velocity) give

    v_i / sqrt(S) = p (q G + p h),   v_j / sqrt(S) = q (p G - q h),
    c_i = (q G + p h) / sqrt(2),     c_j = (p G - q h) / sqrt(2),   g = v_i - v_j = sqrt(S) h.

With ``e = z`` and ``h = (hx, hy, -s)`` (an approaching pair, ``s > 0``) the collision maps
``v_i -> v_i + mu (2 - w) sqrt(S) s z``, ``mu = m_j / (m_i + m_j)``, ``w = 1 - eps``.
Per grain of class ``i`` the rate of change of ``<psi>`` by collisions with class ``j`` is
``nu_ij M[psi]`` with ``nu_ij = n_j sigma_ij^2 sqrt(8 pi S)`` (the Maxwellian collision
frequency) and

    M[psi] = Int_0^inf ds s exp(-s^2/2) < F_i F_j Delta psi >_{G, hx, hy},

for ``psi = 1`` (``Delta psi -> 1``: the collision-rate factor) and ``|v_i|^P / S^(P/2)``,
``P = 2, 4, 6``.  The Gaussian averages are exact; what is left is

    M_P = sum c a_i^na a_j^nb b_i^ma b_j^mb p^ip q^iq mu^im Int_0^inf s^k exp(-s^2/2) w^j ds.
"""

import sys
from fractions import Fraction

# variables: Gx Gy Gz hx hy s w p q mu ai aj bi bj  (a = a2, b = a3 of classes i, j)
NV = 14
GX, GY, GZ, HX, HY, S, W, P, Q, MU, AI, AJ, BI, BJ = range(NV)


def var(i, c=1):
    e = [0] * NV
    e[i] = 1
    return {tuple(e): Fraction(c)}


def const(c):
    return {(0,) * NV: Fraction(c)}


def add(*polys):
    out = {}
    for poly in polys:
        for m, c in poly.items():
            out[m] = out.get(m, 0) + c
    return {m: c for m, c in out.items() if c}


def scale(a, c):
    return {m: v * c for m, v in a.items()}


def mul(a, b):
    out = {}
    for ma, ca in a.items():
        for mb, cb in b.items():
            m = tuple(x + y for x, y in zip(ma, mb, strict=True))
            out[m] = out.get(m, 0) + ca * cb
    return {m: c for m, c in out.items() if c}


def dfact(n):
    r = 1
    for i in range(n - 1, 0, -2):
        r *= i
    return r


def gauss_avg(poly):
    """Average over Gx, Gy, Gz, hx, hy ~ N(0, 1)."""
    out = {}
    for m, c in poly.items():
        if any(m[i] % 2 for i in range(5)):
            continue
        wgt = 1
        for i in range(5):
            wgt *= dfact(m[i])
        key = m[5:]
        out[key] = out.get(key, 0) + c * wgt
    return {m: c for m, c in out.items() if c}


def mul_avg(a, b):
    """``gauss_avg(mul(a, b))`` without forming the product: only pairs of monomials whose
    Gaussian exponents add up to even powers contribute (grouped by parity)."""
    def groups(poly):
        out = {}
        for m, c in poly.items():
            out.setdefault(tuple(e % 2 for e in m[:5]), []).append((m, c))
        return out

    gb = groups(b)
    out = {}
    for parity, terms_a in groups(a).items():
        for mb, cb in gb.get(parity, ()):
            for ma, ca in terms_a:
                m = tuple(x + y for x, y in zip(ma, mb, strict=True))
                wgt = 1
                for i in range(5):
                    wgt *= dfact(m[i])
                key = m[5:]
                out[key] = out.get(key, 0) + ca * cb * wgt
    return {m: c for m, c in out.items() if c}


def main(argv: list[str] | None = None):
    import argparse

    ap = argparse.ArgumentParser(description="Derive the pair collision moments of a mixture "
                                 "of Sonine-corrected Maxwellian classes (exact rationals).")
    ap.add_argument("out", nargs="?", help="the .npz file to write (default: print the "
                    "term counts only)")
    out = ap.parse_args(argv).out
    q, p, s, w, mu = var(Q), var(P), var(S), var(W), var(MU)
    h = [var(HX), var(HY), scale(s, -1)]
    G = [var(GX), var(GY), var(GZ)]
    Li = [add(mul(q, G[k]), mul(p, h[k])) for k in range(3)]
    Lj = [add(mul(p, G[k]), scale(mul(q, h[k]), -1)) for k in range(3)]
    ci2 = scale(add(*[mul(x, x) for x in Li]), Fraction(1, 2))
    cj2 = scale(add(*[mul(x, x) for x in Lj]), Fraction(1, 2))

    def S2(x):
        return add(scale(mul(x, x), Fraction(1, 2)), scale(x, Fraction(-5, 2)),
                   const(Fraction(15, 8)))

    def S3(x):
        x2 = mul(x, x)
        return add(scale(mul(x2, x), Fraction(-1, 6)), scale(x2, Fraction(7, 4)),
                   scale(x, Fraction(-35, 8)), const(Fraction(35, 16)))

    Fi = add(const(1), mul(var(AI), S2(ci2)), mul(var(BI), S3(ci2)))
    Fj = add(const(1), mul(var(AJ), S2(cj2)), mul(var(BJ), S3(cj2)))
    FF = mul(Fi, Fj)
    vi = [mul(p, x) for x in Li]
    vi2 = add(*[mul(x, x) for x in vi])
    kick = mul(mul(mu, add(const(2), scale(w, -1))), s)  # mu (1 + eps) s
    vz_new = add(vi[2], kick)
    vi2_new = add(mul(vi[0], vi[0]), mul(vi[1], vi[1]), mul(vz_new, vz_new))
    deltas = {
        0: const(1),
        2: add(vi2_new, scale(vi2, -1)),
        4: add(mul(vi2_new, vi2_new), scale(mul(vi2, vi2), -1)),
        6: add(mul(mul(vi2_new, vi2_new), vi2_new), scale(mul(mul(vi2, vi2), vi2), -1)),
    }
    rows = []
    for P_, d in deltas.items():
        avg = mul_avg(FF, d)
        for (sp, wp, pp, qp, mp, na, nb, ma, mb), c in sorted(avg.items()):
            rows.append((P_, na, nb, ma, mb, pp, qp, mp, wp, sp + 1, c.numerator,
                         c.denominator))
        print(f"# P={P_}: {sum(1 for r in rows if r[0] == P_)} terms", file=sys.stderr)
    if out is not None:
        import numpy as np

        arr = np.array(rows, dtype=np.int64)
        assert all(int(a) == b for a, b in zip(arr[:, -2], (r[-2] for r in rows), strict=True))
        names = ("order", "na", "nb", "ma", "mb", "ip", "iq", "imu", "j", "k", "numerator",
                 "denominator")
        np.savez_compressed(out, **{n: arr[:, i] for i, n in enumerate(names)})
        print(f"# wrote {len(rows)} terms to {out}", file=sys.stderr)


if __name__ == "__main__":
    main()
