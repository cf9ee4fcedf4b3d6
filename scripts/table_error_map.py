"""Map of a table's true error over (delta, t): the figure of docs/performance.md.

The table of a base model (``granular_dating.kinetics.table``) is compared with the base
solved at ``table.CHECK_RTOL`` (tighter than the table's nodes) on a dense grid that is
independent of the table's own certification sample: ``--n-delta`` deltas log-uniform over
the table's range, shifted off the cell midpoints, plus a fine sweep across the two end
cells at each end, and ``--n-t`` times log-uniform in ``1 + t`` up to ``T_MAX_TABLE``
(every decade included).  The figure shows log10 |da2| and log10 |du/u| with the table's
stated bound; a JSON file records the maxima.

Usage::

    python scripts/table_error_map.py                       # -> table-error-map-out/
    python scripts/table_error_map.py --out DIR --base boltzmann
    python scripts/table_error_map.py --docs                # -> docs/figures/ (the docs figure)
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

DOCS_FIGURES = Path(__file__).resolve().parent.parent / "docs" / "figures"


def error_map(base: str, n_delta: int, n_t: int) -> dict:
    """True errors of the table of ``base`` on the dense grid (see the module docstring)."""
    from granular_dating.kinetics import table

    tab = table.load(base)
    lo, hi = tab.info.delta_range
    y = np.linspace(np.log(lo), np.log(hi), n_delta)
    y[1:-1] += 0.37 * (y[1] - y[0])  # off the table's cell midpoints and nodes
    cells = tab.y
    ends = np.concatenate([np.linspace(cells[0], cells[2], 16), np.linspace(cells[-3],
                                                                           cells[-1], 16)])
    deltas = np.exp(np.unique(np.concatenate([y, ends])))
    x = np.linspace(0.0, np.log1p(table.T_MAX_TABLE), n_t)
    decades = np.log1p(10.0 ** np.arange(-2, int(np.log10(table.T_MAX_TABLE)) + 1))
    x = np.unique(np.concatenate([x, decades]))
    x = x[np.concatenate([[True], np.diff(x) > 1e-9])]
    t = np.expm1(x)
    t[0] = 0.0
    u_ref, a2_ref = table.reference(base, t, deltas, rtol=table.CHECK_RTOL)
    u, a2 = table._evaluate(tab, np.ascontiguousarray(np.broadcast_to(t, (deltas.size, t.size))),
                            deltas)
    return {"base": base, "delta": deltas, "t": t, "da2": np.abs(a2 - a2_ref.T),
            "du": np.abs(u / u_ref.T - 1), "stated_a2": tab.info.max_abs_a2_error,
            "stated_u": tab.info.max_rel_u_error, "n_delta_nodes": tab.info.n_delta}


def plot(m: dict, path: Path) -> None:
    """Two panels, log10 |da2| and log10 |du/u| over (delta, 1 + t)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True, constrained_layout=True)
    for ax, key, stated, title in ((axes[0], "da2", m["stated_a2"], "|a2 - a2_base|"),
                                   (axes[1], "du", m["stated_u"], "|u/u_base - 1|")):
        z = np.log10(np.maximum(m[key], 1e-16))
        mesh = ax.pcolormesh(1 + m["t"], m["delta"], z, shading="nearest", vmin=-14, vmax=-5,
                             cmap="viridis", rasterized=True)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("1 + t / tau_c(0)")
        ax.set_title(f"{title}: max {np.max(m[key]):.1e}, stated {stated:.1e}", fontsize=9)
        fig.colorbar(mesh, ax=ax, label="log10 error")
    axes[0].set_ylabel("delta")
    fig.suptitle(f"table[{m['base']}]: true error against {m['base']} at tighter tolerance "
                 f"({m['n_delta_nodes']} delta nodes)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="sonine2", help="base model of the table (sonine2)")
    ap.add_argument("--out", type=Path, default=Path("table-error-map-out"),
                    help="output directory (default: table-error-map-out)")
    ap.add_argument("--docs", action="store_true",
                    help="write the documentation figure into docs/figures/ instead")
    ap.add_argument("--n-delta", type=int, default=200, help="deltas of the dense grid")
    ap.add_argument("--n-t", type=int, default=300, help="times of the dense grid")
    args = ap.parse_args(argv)
    out = DOCS_FIGURES if args.docs else args.out
    out.mkdir(parents=True, exist_ok=True)
    m = error_map(args.base, args.n_delta, args.n_t)
    name = f"table_error_map_{args.base}"
    plot(m, out / f"{name}.png")
    record = {"base": m["base"], "n_delta": int(m["delta"].size), "n_t": int(m["t"].size),
              "max_abs_a2_error": float(np.max(m["da2"])),
              "max_rel_u_error": float(np.max(m["du"])), "stated_a2": m["stated_a2"],
              "stated_u": m["stated_u"], "n_delta_nodes": m["n_delta_nodes"]}
    (out / f"{name}.json").write_text(json.dumps(record, indent=1) + "\n")
    print(json.dumps(record))
    return 0 if (record["max_abs_a2_error"] <= m["stated_a2"]
                 and record["max_rel_u_error"] <= m["stated_u"]) else 1


if __name__ == "__main__":
    raise SystemExit(main())
