"""Design time of the LMI methods on the paper's examples.

Run ``python -m benchmarks.lmi_time [--repeat 5]``. Each method runs
``repeat`` times in one process (after a warm-up, so cvxpy's import is not
counted); reported are the median wall time of a whole design and the
median time of one conic solve inside it (the first solve of each design
includes cvxpy's compilation of the parametrised problem and is listed
separately).
"""

from __future__ import annotations

import argparse
import statistics
import time

from h2lmi import builtin_problem, design


def run(repeat=5, problems=("paper-homogeneous", "paper-heterogeneous"),
        methods=("lmi", "lmi-free", "certified"), out=print):
    """Returns one dict per (problem, method)."""
    rows = []
    design(builtin_problem("paper-homogeneous"), "lmi-free", max_alternations=1)
    out(f"{'problem':<20} {'method':<10} {'design s':>9} {'first solve s':>14} "
        f"{'solve s (median)':>17} {'solves':>7} {'gamma':>10}")
    for name in problems:
        p = builtin_problem(name)
        for m in methods:
            walls, firsts, solves = [], [], []
            for _ in range(repeat):
                t0 = time.perf_counter()
                r = design(p, m)
                walls.append(time.perf_counter() - t0)
                st = r.design.data.get("solve_seconds")
                if st is None:  # heterogeneous: per follower, not recorded
                    continue
                firsts.append(st[0])
                solves += list(st[1:])
            row = {"problem": name, "method": m, "design_s": statistics.median(walls),
                   "first_solve_s": statistics.median(firsts) if firsts else None,
                   "solve_s": statistics.median(solves) if solves else None,
                   "solves": len(solves) // max(repeat, 1), "gamma": r.gamma}
            rows.append(row)
            fmt = lambda v: "-" if v is None else f"{v:.4f}"  # noqa: E731
            out(f"{name:<20} {m:<10} {row['design_s']:>9.4f} "
                f"{fmt(row['first_solve_s']):>14} {fmt(row['solve_s']):>17} "
                f"{row['solves']:>7} {r.gamma:>10.6g}")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    run(args.repeat)


if __name__ == "__main__":
    main()
