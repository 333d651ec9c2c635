"""Runtime of the ``descent`` method on the paper's homogeneous example.

Run ``python -m benchmarks.descent_time [--repeat 3]``. Reports, side by
side in the same run:

- the median wall time of a whole ``design(problem, "descent")`` (its
  starting designs, the BFGS runs and the a-posteriori certificate), with
  the default schedule (every start to the end) and with the probe schedule
  (``probe=60, keep=3``: every start 60 iterations, the best three
  continued), and the J / lower bound of each;
- the ``certified`` start: its Kalman-route gains alone
  (:func:`h2lmi.methods.certified.kalman_gains`, what descent uses now)
  against the whole ``certified`` design without refinement (what it used
  before), and whether the gains are the same;
- one exact cost-and-gradient evaluation: the observability and
  controllability equations in one batched LU (now) against two
  :func:`h2lmi.linalg.lyap.solve_lyapunov_batched` calls (before).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from h2lmi import builtin_problem, design
from h2lmi.linalg.lyap import solve_lyapunov_batched, solve_lyapunov_pair_batched
from h2lmi.methods.certified import kalman_gains
from h2lmi.methods.descent import cost_and_gradient
from h2lmi.methods.registry import METHODS
from h2lmi.protocols.paper import mode_systems


def _median_time(f, repeat):
    walls, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), out


def run(repeat=3, out=print):
    p = builtin_problem("paper-homogeneous")
    design(p, "lmi-free", max_alternations=1)  # warm-up (imports)
    row = {}
    for label, kw in (("default", {}), ("probe", {"probe": 60, "keep": 3})):
        s, r = _median_time(lambda kw=kw: design(p, "descent", **kw), repeat)
        d = r.design.data
        row[label] = {"design_s": s, "J": r.J, "ratio": r.ratio_to_lower_bound,
                      "iterations": sum(x["iterations"] for x in d["starts"]),
                      "starts": len(d["starts"]), "best_start": d["best_start"]}
    r = design(p, "descent")
    row.update(J=r.J, lower_bound=r.design.data["lower_bound"],
               ratio=r.ratio_to_lower_bound)
    ks, (F, G) = _median_time(lambda: kalman_gains(p), repeat)
    cs, c = _median_time(lambda: METHODS["certified"].homogeneous(p, refine=False),
                         repeat)
    row["start"] = {"kalman_s": ks, "certified_s": cs,
                    "same_gains": bool(np.array_equal(F, c.F)
                                       and np.array_equal(G, c.G))}
    A, E, C = mode_systems(p, r.F, r.G)
    W, Q = E @ np.swapaxes(E, -1, -2), C.T @ C
    k = 300
    pair, _ = _median_time(lambda: [solve_lyapunov_pair_batched(A, W, Q)
                                    for _ in range(k)], 3)
    two, _ = _median_time(lambda: [(solve_lyapunov_batched(A, W),
                                    solve_lyapunov_batched(np.swapaxes(A, 1, 2), Q))
                                   for _ in range(k)], 3)
    grad, _ = _median_time(lambda: [cost_and_gradient(p, r.F, r.G)
                                    for _ in range(k)], 3)
    row.update(grad_s=grad / k, pair_s=pair / k, two_s=two / k)
    for label in ("default", "probe"):
        x = row[label]
        out(f"descent ({label} schedule): {x['design_s']:.2f} s per design "
            f"(median of {repeat}), J = {x['J']:.9g}, J / LB = {x['ratio']:.6f}, "
            f"{x['starts']} starts, {x['iterations']} BFGS iterations, best "
            f"from {x['best_start']}")
    st = row["start"]
    out(f"certified start: Kalman gains {st['kalman_s']:.3f} s vs the certified "
        f"design {st['certified_s']:.3f} s (same gains: {st['same_gains']})")
    out(f"J + gradient {1e3 * row['grad_s']:.3f} ms; its Lyapunov pair "
        f"{1e3 * row['pair_s']:.3f} ms in one batched LU vs "
        f"{1e3 * row['two_s']:.3f} ms as two solves")
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    run(ap.parse_args(argv).repeat)


if __name__ == "__main__":
    main()
