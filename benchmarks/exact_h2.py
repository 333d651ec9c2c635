"""Exact H2 cost: structured (per mode) against the full error system.

Run ``python -m benchmarks.exact_h2 [--sizes 10 50 100 200] [--repeat 3]``.
Designs with the paper's recipe on random homogeneous instances (n = 3) on
random graphs, evaluates J both ways and prints a table with the speed-up
and the relative difference. ``--structured-only`` sizes skip the
python-control reference (it needs a dense 2Mn Lyapunov solve). The
structured column excludes the symmetric eigendecomposition of L1, which a
problem computes once and caches; its time is the ``eig(L1)`` column.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from h2lmi import design, h2_cost
from h2lmi.errors import NumericalError
from h2lmi.generate import random_homogeneous


def _best(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _instance(seed, M):
    """A sparse random instance (mean degree about 4) and the paper's design;
    draws the next seed when the recipe cannot be certified."""
    for s in range(seed, seed + 50):
        p = random_homogeneous(s, n=3, followers=M, leaders=3,
                               extra_edges=min(0.3, 2.0 / M))
        try:
            return p, design(p, "riccati")
        except NumericalError:
            continue
    raise RuntimeError("no certifiable instance found")


def run(sizes=(10, 50, 100), structured_only=(), repeat=3, seed=0, out=print):
    """Time both evaluations; returns a list of row dicts."""
    import control  # noqa: F401  (import once, outside the timings)

    rows = []
    machine = platform.processor() or platform.machine()
    out(f"# exact H2, homogeneous, n = 3; {machine}, numpy {np.__version__}")
    out(f"{'M':>7} {'eig(L1) s':>10} {'structured s':>13} {'full s':>10} "
        f"{'ratio':>8} {'rel diff':>9}")
    for M in list(sizes) + list(structured_only):
        p, r = _instance(seed, M)
        te, _ = _best(lambda p=p: np.linalg.eigvalsh(p.graph.L1_dense()), repeat)
        _ = p.graph.eigenvalues  # the problem caches its spectrum
        ts, a = _best(lambda p=p, r=r: h2_cost(p, r.F, r.G), repeat)
        row = {"M": M, "eig_s": te, "structured_s": ts, "J": a.J}
        if M in sizes:
            tf, b = _best(lambda p=p, r=r: h2_cost(p, r.F, r.G, method="full"), 1)
            row.update(full_s=tf, ratio=tf / ts, rel_diff=abs(a.J - b.J) / b.J)
            out(f"{M:>7} {te:>10.5f} {ts:>13.5f} {tf:>10.4f} {tf / ts:>8.0f} "
                f"{row['rel_diff']:>9.1e}")
        else:
            out(f"{M:>7} {te:>10.5f} {ts:>13.5f} {'-':>10} {'-':>8} {'-':>9}")
        rows.append(row)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 50, 100, 200])
    ap.add_argument("--structured-only", type=int, nargs="*", default=[1000])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    run(args.sizes, args.structured_only, args.repeat)


if __name__ == "__main__":
    main()
