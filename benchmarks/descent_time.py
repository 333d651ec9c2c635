"""Runtime of the ``descent`` method on the paper's homogeneous example.

Run ``python -m benchmarks.descent_time [--repeat 3]``. Reports the median
wall time of a whole ``design(problem, "descent")`` (its starting designs,
the BFGS runs and the a-posteriori certificate), the time of one exact
cost-and-gradient evaluation, and the result against the lower bound.
"""

from __future__ import annotations

import argparse
import statistics
import time

from h2lmi import builtin_problem, design
from h2lmi.methods.descent import cost_and_gradient


def run(repeat=3, out=print):
    p = builtin_problem("paper-homogeneous")
    design(p, "lmi-free", max_alternations=1)  # warm-up (imports)
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = design(p, "descent")
        walls.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    k = 200
    for _ in range(k):
        cost_and_gradient(p, r.F, r.G)
    grad = (time.perf_counter() - t0) / k
    d = r.design.data
    row = {"design_s": statistics.median(walls), "grad_s": grad, "J": r.J,
           "lower_bound": d["lower_bound"], "ratio": r.ratio_to_lower_bound,
           "iterations": d["iterations"], "starts": len(d["starts"]),
           "best_start": d["best_start"]}
    out(f"descent on paper-homogeneous: {row['design_s']:.2f} s per design "
        f"(median of {repeat}), {1e3 * grad:.2f} ms per J + gradient, "
        f"J = {r.J:.6g}, lower bound {row['lower_bound']:.6g}, "
        f"J / LB = {row['ratio']:.6f}, {row['starts']} starts, best from "
        f"{row['best_start']} ({row['iterations']} BFGS iterations)")
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    run(ap.parse_args(argv).repeat)


if __name__ == "__main__":
    main()
