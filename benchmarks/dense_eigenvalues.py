"""All eigenvalues of a dense L1: scipy's ``evr`` against LAPACK's two-stage
``dsyevd_2stage`` (h2lmi.linalg.spectrum.dense_eigenvalues), side by side,
and the exact H2 cost at M = 10^4 end to end.

Run ``python -m benchmarks.dense_eigenvalues [--sizes 1000 2000 3000 6000
10000] [--exact 10000]``. Random trees with 30 % extra edges (the bandwidth
after reordering is too large for the banded solver, so the dense driver is
what runs); times are one run each, in one process, with the default BLAS
threads; the difference is the largest eigenvalue difference relative to
``l_M``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from h2lmi import Graph, HomogeneousProblem, design, h2_cost
from h2lmi.linalg.spectrum import bandwidth_ordering, dense_eigenvalues
from h2lmi.model.generate import random_graph, random_homogeneous

from .record import Recorder


def run(sizes=(1000, 2000, 3000, 6000, 10_000), out=print):
    rows = []
    out(f"{'M':>6} {'evr s':>8} {'2stage s':>9} {'ratio':>6} {'max diff / l_M':>15}")
    for M in sizes:
        L = random_graph(0, followers=M, leaders=3, family="tree",
                         extra_edges=0.3).L1_dense()
        t0 = time.perf_counter()
        w1 = dense_eigenvalues(L.copy(order="F"), driver="evr")
        t1 = time.perf_counter() - t0
        t0 = time.perf_counter()
        w2 = dense_eigenvalues(L.copy(order="F"), driver="2stage")
        t2 = time.perf_counter() - t0
        diff = float(np.abs(w1 - w2).max() / w1[-1])
        rows.append({"M": M, "evr_s": t1, "two_stage_s": t2, "rel_diff": diff})
        out(f"{M:>6} {t1:>8.2f} {t2:>9.2f} {t2 / t1:>6.2f} {diff:>15.2e}")
    return rows


def _dense_instance(M):
    """A random homogeneous instance (n = 3) on a random tree with 30 % extra
    edges, whose reordered bandwidth is too large for the banded solver, and
    Li & Duan's design (stabilizing on every graph; the paper's recipe fails
    Theorem 8's check on most graphs this large)."""
    p = random_homogeneous(0, n=3, followers=M, leaders=3, family="tree",
                           extra_edges=0.3)
    return p, design(p, "li2017")


def run_exact(M=10_000, out=print):
    """Exact J of Li & Duan's design with M followers on a graph that needs
    the dense driver, timed on a fresh copy of the problem (no cached
    spectrum): all eigenvalues of L1 (``auto``: the two-stage driver when
    available) plus the structured per-mode evaluation."""
    p, r = _dense_instance(M)
    _, b = bandwidth_ordering(p.graph.L1)
    fresh = HomogeneousProblem(p.agent, Graph(p.graph.L1, p.graph.L2))
    t0 = time.perf_counter()
    c = h2_cost(fresh, r.F, r.G, protocol=r.design.protocol)
    t = time.perf_counter() - t0
    out(f"exact J at M = {M} (n = 3, random tree + 30 % edges, reordered "
        f"bandwidth {b}): {t:.1f} s including all eigenvalues of L1, "
        f"J = {c.J:.6g} (the design's own evaluation: {r.J:.6g})")
    return {"M": M, "seconds": t, "J": c.J, "bandwidth": b}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*",
                    default=[1000, 2000, 3000, 6000, 10_000])
    ap.add_argument("--exact", type=int, nargs="*", default=[10_000])
    args = ap.parse_args(argv)
    rec = Recorder(Path(__file__).parent / "results" / "dense_eigenvalues")
    rows = run(args.sizes, out=rec)
    exact = [run_exact(M, out=rec) for M in args.exact]
    rec.save(drivers=rows, exact=exact)


if __name__ == "__main__":
    main()
