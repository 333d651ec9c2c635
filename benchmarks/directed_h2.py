"""Exact H2 cost on directed follower graphs: structured against python-control.

Run ``python -m benchmarks.directed_h2 [--sizes 50 100 200 400 1000]
[--full 50 100 200 400] [--save STEM]``.

The paper's homogeneous agent (n = 3) on random directed trees grown from
three leaders with about 0.3 extra arcs per follower
(:func:`h2lmi.model.generate.random_directed_graph`), the directed Riccati
recipe's gains (coupling ``c = 1 / (2 min Re lambda)``). "structured" is
:func:`h2lmi.evaluate.directed.directed_cost` (complex Schur form of ``L1``,
two block triangular Sylvester solves); "full" is python-control's
``system_norm(..., method="scipy")`` on the ``2 M n``-state error system, in
the same run, for the sizes in ``--full``. One run each, 2 BLAS threads.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from h2lmi import builtin_problem
from h2lmi.evaluate.directed import directed_cost
from h2lmi.evaluate.fullsystem import full_cost
from h2lmi.methods.riccati import directed_homogeneous_design, directed_riccati_gains
from h2lmi.model.generate import random_directed_graph

from .record import Recorder


def run(sizes=(50, 100, 200, 400, 1000), full=(50, 100, 200, 400), out=print,
        seed=2026):
    base = builtin_problem("paper-homogeneous")
    rows = []
    out(f"{'M':>6} {'structured s':>13} {'full s':>9} {'ratio':>7} {'rel diff':>9}")
    for M in sizes:
        g = random_directed_graph(seed + M, followers=M, leaders=3)
        p = dataclasses.replace(base, graph=g)
        F, G = directed_riccati_gains(p)[:2]
        t0 = time.perf_counter()
        J = directed_cost(p, F, G).J
        ts = time.perf_counter() - t0
        row = {"M": M, "structured_s": ts, "J": J}
        if M in full:
            t0 = time.perf_counter()
            Jf = full_cost(p, F, G).J
            row.update(full_s=time.perf_counter() - t0, J_full=Jf,
                       rel_diff=abs(J - Jf) / Jf)
        rows.append(row)
        if "full_s" in row:
            out(f"{M:6d} {ts:13.3f} {row['full_s']:9.2f} "
                f"{row['full_s'] / ts:7.0f} {row['rel_diff']:9.1e}")
        else:
            out(f"{M:6d} {ts:13.3f} {'-':>9} {'-':>7} {'-':>9}")
    return rows


def run_gradient(sizes=(50, 200), out=print, seed=2026):
    """J and its gradient: the structured Schur-form solves against the
    dense full-system Gramians (what ``descent`` uses above and below
    ``DENSE_STATES``), same gains, same run."""
    import numpy as np

    from h2lmi.evaluate.directed import directed_cost_and_gradient
    from h2lmi.evaluate.gradient import full_cost_and_gradient
    base = builtin_problem("paper-homogeneous")
    rows = []
    out(f"{'M':>6} {'structured s':>13} {'dense s':>9} {'ratio':>7} {'grad diff':>10}")
    for M in sizes:
        p = dataclasses.replace(base, graph=random_directed_graph(seed + M,
                                                                  followers=M,
                                                                  leaders=3))
        F, G = directed_riccati_gains(p)[:2]
        t0 = time.perf_counter()
        a = directed_cost_and_gradient(p, F, G)
        t1 = time.perf_counter()
        b = full_cost_and_gradient(p, F, G)
        t2 = time.perf_counter()
        ga, gb = (np.concatenate([x[1].ravel(), x[2].ravel()]) for x in (a, b))
        diff = float(np.linalg.norm(ga - gb) / np.linalg.norm(gb))
        rows.append({"M": M, "structured_s": t1 - t0, "dense_s": t2 - t1,
                     "grad_rel_diff": diff})
        out(f"{M:6d} {t1 - t0:13.3f} {t2 - t1:9.3f} {(t2 - t1) / (t1 - t0):7.1f} "
            f"{diff:10.1e}")
    return rows


def design_small(M=6, out=print):
    """The directed recipe end to end (its full-system certificate) on a
    small directed ring."""
    base = builtin_problem("paper-homogeneous")
    g = random_directed_graph(7, followers=M, leaders=2, family="ring")
    des = directed_homogeneous_design(dataclasses.replace(base, graph=g))
    out(f"directed ring M = {M}: riccati gamma {des.gamma:.6g} (certified), "
        f"c = {des.data.c:.4g}")
    return des


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 100, 200, 400, 1000])
    ap.add_argument("--full", type=int, nargs="+", default=[50, 100, 200, 400])
    ap.add_argument("--save", metavar="STEM", help="write STEM.txt and STEM.json")
    args = ap.parse_args(argv)
    rec = Recorder(args.save)
    rows = run(tuple(args.sizes), tuple(args.full), out=rec)
    rec("J and gradient (descent's evaluation), structured against dense:")
    grads = run_gradient(out=rec)
    rec.save(directed=rows, gradient=grads)


if __name__ == "__main__":
    main()
