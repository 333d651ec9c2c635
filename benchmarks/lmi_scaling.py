"""LMI design time against the state dimension n and the network size M,
and Clarabel against SCS on the same instances.

Run ``python -m benchmarks.lmi_scaling [--dims 2 4 6 8 10 12]
[--sizes 10 100 1000 10000] [--instances 3]``, or ``--dims 6 8 10 12
--methods lmi lmi-free --dims-only`` for the n table alone (the speed
target's median per design at n >= 6). Random homogeneous
instances (m = r = 1, M = 8 followers for the n table; n = 3 for the M
table). The design time excludes the exact evaluation of J (which needs all
eigenvalues of L1); the LMIs themselves see the graph only through l_1,
l_M, tr(L1^2) and tr(L1^4), so the time of one conic solve ("per solve")
should not grow with M; the number of alternations differs between graphs.
"""

from __future__ import annotations

import argparse
import platform
import statistics

import numpy as np

from h2lmi import design
from h2lmi.errors import H2LMIError
from h2lmi.model.generate import random_homogeneous

from .record import Recorder

METHODS = ("lmi", "lmi-free", "certified")
#: ``certified`` is timed without its descent refinement: this benchmark is
#: about the conic solves (the mode-dependent certificate's SDP), and the
#: refinement's time is descent's (benchmarks/descent_time).
OPTIONS = {"certified": {"refine": False}}


def _designs(problem, method, repeat, **opts):
    times, res = [], None
    opts = {**OPTIONS.get(method, {}), **opts}
    for _ in range(repeat):
        res = design(problem, method, **opts)
        times.append(res.seconds)
    return statistics.median(times), res


def _instances(n, M, count, seed):
    out, s = [], seed
    while len(out) < count and s < seed + 50 * count:
        try:
            p = random_homogeneous(s, n=n, m=1, r=1, followers=M, leaders=2,
                                   extra_edges=min(0.3, 3.0 / M))
            design(p, "riccati")
            out.append(p)
        except H2LMIError:
            pass
        s += 1
    return out


#: The state dimensions of the LMI speed target (median per design).
LARGE_N = 6


def run_dims(dims=(2, 3, 4, 6, 8, 10, 12), instances=3, repeat=3, seed=0,
             methods=METHODS, out=print):
    """Median design seconds per (n, method) over instances x repeats
    (each design's median over the repeats in ``row[method + "_designs"]``,
    its LMI steps in ``row[method + "_steps"]``), and a last line with the
    median per design over every ``n >= LARGE_N`` and the designs that are
    their verified start only (no LMI step verified)."""
    rows = []
    out(f"# LMI design time vs n (M = 8); {platform.machine()}, numpy "
        f"{np.__version__}")
    out(f"{'n':>3} " + " ".join(f"{m + ' s':>12}" for m in methods)
        + f" {'solves/design':>14}")
    design(random_homogeneous(0, n=2), "lmi-free", max_alternations=1)  # warm
    for n in dims:
        probs = _instances(n, 8, instances, seed + 1000 * n)
        row = {"n": n}
        solves = []
        for m in methods:
            ts, steps = [], []
            for p in probs:
                t, r = _designs(p, m, repeat)
                ts.append(t)
                steps.append(r.design.data.get("lmi_steps"))
                solves.append(len(r.design.data.get("solve_seconds", [])))
            row[m] = statistics.median(ts)
            row[m + "_designs"], row[m + "_steps"] = ts, steps
        row["solves"] = statistics.median(solves)
        rows.append(row)
        out(f"{n:>3} " + " ".join(f"{row[m]:>12.4f}" for m in methods)
            + f" {row['solves']:>14.0f}")
    large = [r for r in rows if r["n"] >= LARGE_N]
    if large:
        cells = []
        for m in methods:
            ts = [t for r in large for t in r[m + "_designs"]]
            start = sum(s == 0 for r in large for s in r[m + "_steps"])
            cells.append(f"{m} {statistics.median(ts):.3f} s ({len(ts)} designs, "
                         f"{start} start-only)")
        out(f"n >= {LARGE_N}, median per design: " + "; ".join(cells))
    return rows


def run_sizes(sizes=(10, 100, 1000, 10000), repeat=3, seed=0, methods=METHODS,
              out=print):
    """Design seconds at n = 3 for growing M (same agent, larger graphs)."""
    rows = []
    out("# LMI design time vs M (n = 3)")
    out(f"{'M':>6} " + " ".join(f"{m + ' s':>12} {'per solve':>9}"
                                for m in methods))
    for M in sizes:
        p = _instances(3, M, 1, seed)[0]
        row = {"M": M}
        cells = []
        for m in methods:
            t, r = _designs(p, m, repeat)
            st = r.design.data.get("solve_seconds") or [np.nan]
            row[m], row[m + "_per_solve"] = t, float(np.median(st))
            cells.append(f"{t:>12.4f} {row[m + '_per_solve']:>9.4f}")
        rows.append(row)
        out(f"{M:>6} " + " ".join(cells))
    return rows


def run_solvers(dims=(2, 4, 6), instances=5, seed=0, method="certified",
                out=print):
    """Clarabel against SCS: both re-verified; bound and time per instance."""
    rows = []
    out(f"# Clarabel vs SCS ({method}, M = 8)")
    out(f"{'n':>3} {'inst':>4} {'CLARABEL gamma':>15} {'s':>7} {'SCS gamma':>12} "
        f"{'s':>7} {'rel diff':>9}")
    for n in dims:
        for k, p in enumerate(_instances(n, 8, instances, seed + 1000 * n)):
            row = {"n": n, "instance": k}
            for solver in ("CLARABEL", "SCS"):
                try:
                    r = design(p, method, solver=solver, **OPTIONS.get(method, {}))
                    row[solver] = (r.gamma, r.seconds, r.status)
                except H2LMIError as exc:
                    row[solver] = (np.nan, np.nan, type(exc).__name__)
            (gc, tc, _), (gs, ts, _) = row["CLARABEL"], row["SCS"]
            row["rel_diff"] = abs(gs - gc) / gc
            rows.append(row)
            out(f"{n:>3} {k:>4} {gc:>15.6g} {tc:>7.3f} {gs:>12.6g} {ts:>7.3f} "
                f"{row['rel_diff']:>9.1e}")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dims", type=int, nargs="+", default=[2, 3, 4, 6, 8, 10, 12])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000, 10000])
    ap.add_argument("--instances", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--save", metavar="STEM", help="write STEM.txt and STEM.json")
    ap.add_argument("--dims-only", action="store_true",
                    help="only the n table (e.g. --dims 6 8 10 12 --methods "
                         "lmi lmi-free for the speed target)")
    ap.add_argument("--methods", nargs="+", default=list(METHODS),
                    choices=METHODS, help="methods of the n table")
    args = ap.parse_args(argv)
    rec = Recorder(args.save)
    dims = run_dims(args.dims, args.instances, args.repeat, methods=args.methods,
                    out=rec)
    if args.dims_only:
        rec.save(dims=dims)
        return
    sizes = run_sizes(args.sizes, args.repeat, out=rec)
    solvers = run_solvers(out=rec)
    rec.save(dims=dims, sizes=sizes, solvers=solvers)


if __name__ == "__main__":
    main()
