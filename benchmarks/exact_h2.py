"""Exact H2 cost: structured (per mode) against the full error system.

Run ``python -m benchmarks.exact_h2 [--sizes 10 50 100 200 400]
[--structured-only 1000 3000 10000] [--heterogeneous 1000 10000 100000]``.
Designs with the paper's recipe on random homogeneous instances (n = 3) on
random graphs, evaluates J both ways and prints a table with the speed-up
and the relative difference. ``--structured-only`` sizes skip the
python-control reference (it needs a dense 2Mn Lyapunov solve). The
structured column excludes the symmetric eigendecomposition of L1, which a
problem computes once and caches; its time is the ``eig(L1)`` column.
The heterogeneous table evaluates the per-follower decomposition
``J = sum_i (L1^2)_ii J_i`` on sparse graphs up to 100,000 followers.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from h2lmi import HeterogeneousProblem, design, h2_cost
from h2lmi.errors import NumericalError
from h2lmi.evaluate.optimal import agent_optimum
from h2lmi.linalg.spectrum import all_eigenvalues
from h2lmi.model.generate import (
    random_follower,
    random_graph,
    random_homogeneous,
    random_leader,
)

from .record import Recorder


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


def _vs_full(full, ts, a):
    """Time the python-control reference once; its columns for a row."""
    tf, b = _best(full, 1)
    return {"full_s": tf, "ratio": tf / ts, "rel_diff": abs(a.J - b.J) / b.J}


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
        te, _ = _best(lambda p=p: all_eigenvalues(p.graph.L1),
                      1 if M > 3000 else repeat)
        _ = p.graph.eigenvalues  # the problem caches its spectrum
        ts, a = _best(lambda p=p, r=r: h2_cost(p, r.F, r.G), repeat)
        row = {"M": M, "eig_s": te, "structured_s": ts, "J": a.J}
        if M in sizes:
            row.update(_vs_full(lambda p=p, r=r: h2_cost(p, r.F, r.G, method="full"),
                                ts, a))
            out(f"{M:>7} {te:>10.5f} {ts:>13.5f} {row['full_s']:>10.4f} "
                f"{row['ratio']:>8.0f} {row['rel_diff']:>9.1e}")
        else:
            out(f"{M:>7} {te:>10.5f} {ts:>13.5f} {'-':>10} {'-':>8} {'-':>9}")
        rows.append(row)
    return rows


def _heterogeneous(M, models, seed):
    """``M`` followers cycling through ``models`` distinct random follower
    models (with their per-follower optimal gains), on a sparse random tree
    with about M / 2 extra edges."""
    rng = np.random.default_rng(seed)
    leader = random_leader(rng, dim=2, p=2)
    fol = [random_follower(rng, leader, n=3 + k % 2, name=f"model {k}")
           for k in range(models)]
    opt = [agent_optimum(f) for f in fol]
    graph = random_graph(rng, followers=M, leaders=3, extra_edges=0.5 / M)
    t0 = time.perf_counter()
    p = HeterogeneousProblem(leader, tuple(fol[i % models] for i in range(M)),
                             graph)
    build = time.perf_counter() - t0
    F = [opt[i % models].F for i in range(M)]
    G = [opt[i % models].G for i in range(M)]
    return p, F, G, build


def run_heterogeneous(sizes=(1000, 10_000, 100_000), full=(10, 50), models=8,
                      repeat=1, seed=0, out=print):
    """Per-follower exact cost of heterogeneous problems with a sparse L1
    (and the full error system for the ``full`` sizes)."""
    import control  # noqa: F401

    rows = []
    out(f"# exact H2, heterogeneous, per follower ({models} distinct models, "
        f"n_i in 3..4), sparse L1")
    out("# per-follower s: one gain array per follower; shared s: each model's "
        "gains one object (solved once per model)")
    out(f"{'M':>7} {'build s':>8} {'per-follower s':>15} {'shared s':>9} "
        f"{'full s':>9} {'ratio':>7} {'rel diff':>9}")
    for M in list(full) + list(sizes):
        p, F, G, build = _heterogeneous(M, models, seed)
        Fd, Gd = [f.copy() for f in F], [g.copy() for g in G]
        ts, a = _best(lambda p=p, F=Fd, G=Gd: h2_cost(p, F, G), repeat)
        tsh, b = _best(lambda p=p, F=F, G=G: h2_cost(p, F, G), repeat)
        if abs(b.J - a.J) > 1e-12 * abs(a.J):
            raise AssertionError(f"shared gains give J = {b.J!r}, distinct {a.J!r}")
        row = {"M": M, "build_s": build, "structured_s": ts, "shared_s": tsh,
               "J": a.J}
        if M in full:
            row.update(_vs_full(lambda p=p, F=F, G=G: h2_cost(p, F, G, method="full"),
                                ts, a))
            out(f"{M:>7} {build:>8.3f} {ts:>15.4f} {tsh:>9.4f} {row['full_s']:>9.3f} "
                f"{row['ratio']:>7.0f} {row['rel_diff']:>9.1e}")
        else:
            out(f"{M:>7} {build:>8.3f} {ts:>15.4f} {tsh:>9.4f} {'-':>9} {'-':>7} "
                f"{'-':>9}")
        rows.append(row)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 50, 100, 200])
    ap.add_argument("--structured-only", type=int, nargs="*",
                    default=[1000, 3000, 10_000])
    ap.add_argument("--heterogeneous", type=int, nargs="*",
                    default=[1000, 10_000, 100_000])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--save", metavar="STEM", help="write STEM.txt and STEM.json")
    args = ap.parse_args(argv)
    rec = Recorder(args.save)
    homogeneous = run(args.sizes, args.structured_only, args.repeat, out=rec)
    heterogeneous = (run_heterogeneous(args.heterogeneous, out=rec)
                     if args.heterogeneous else [])
    rec.save(homogeneous=homogeneous, heterogeneous=heterogeneous)


if __name__ == "__main__":
    main()
