"""Graph quantities of the bounds on huge sparse graphs: l_1, l_M, tr(L1^2),
tr(L1^4), with no dense M x M matrix.

Run ``python -m benchmarks.graph_bounds [--sizes 10000 100000 1000000]
[--families tree erdos-renyi grid ring]``. l_1 and l_M come from
:func:`h2lmi.linalg.spectrum.extreme_eigenvalue` (unrestarted Lanczos, shift-invert
for l_1 on narrow-band graphs), the traces from sparse products. Up to
``--check`` followers the eigenvalues are compared with a dense solve.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from h2lmi.model.generate import random_graph

from .record import Recorder


def _graph(family, M, seed):
    opts = {"tree": {"extra_edges": 1.0 / M}}.get(family, {})
    return random_graph(seed, followers=M, leaders=3, family=family, **opts)


def run(sizes=(10_000, 100_000, 1_000_000), families=("tree", "erdos-renyi",
        "grid", "ring"), check=5000, seed=0, out=print):
    """One row per (family, M) with the time of every quantity."""
    rows = []
    out(f"# bounds' graph quantities, sparse; {platform.machine()}, numpy "
        f"{np.__version__}")
    out(f"{'family':<12} {'M':>8} {'nnz(L1)':>9} {'build s':>8} {'l_1 s':>7} "
        f"{'l_M s':>7} {'traces s':>8} {'total s':>8} {'l_1':>11} {'l_M':>9} "
        f"{'vs dense':>8}")
    for family in families:
        for M in sizes:
            t0 = time.perf_counter()
            g = _graph(family, M, seed)
            t1 = time.perf_counter()
            l1 = g.lambda_min
            t2 = time.perf_counter()
            lM = g.lambda_max
            t3 = time.perf_counter()
            tr2, tr4 = g.trace_L1_squared, g.trace_L1_fourth
            t4 = time.perf_counter()
            row = {"family": family, "M": M, "nnz": int(g.L1.nnz),
                   "build_s": t1 - t0, "l1_s": t2 - t1, "lM_s": t3 - t2,
                   "traces_s": t4 - t3, "total_s": t4 - t1, "l1": l1, "lM": lM,
                   "tr2": tr2, "tr4": tr4}
            if M <= check:
                lam = np.linalg.eigvalsh(g.L1.toarray())
                L = g.L1.toarray()
                row["rel_err"] = max(abs(l1 - lam[0]) / lam[0],
                                     abs(lM - lam[-1]) / lam[-1],
                                     abs(tr2 - np.trace(L @ L)) / tr2,
                                     abs(tr4 - np.sum(lam**4)) / tr4)
            rows.append(row)
            err = f"{row['rel_err']:.1e}" if "rel_err" in row else "-"
            out(f"{family:<12} {M:>8} {row['nnz']:>9} {row['build_s']:>8.2f} "
                f"{row['l1_s']:>7.2f} {row['lM_s']:>7.2f} {row['traces_s']:>8.2f} "
                f"{row['total_s']:>8.2f} {l1:>11.4e} {lM:>9.4f} {err:>8}")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+",
                    default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--families", nargs="+",
                    default=["tree", "erdos-renyi", "grid", "ring"])
    ap.add_argument("--save", metavar="STEM", help="write STEM.txt and STEM.json")
    args = ap.parse_args(argv)
    rec = Recorder(args.save)
    rec.save(rows=run(args.sizes, args.families, out=rec))


if __name__ == "__main__":
    main()
