"""Clarabel on one thread against its default (every core), side by side.

Run ``python -m benchmarks.solver_threads [--families 10] [--dims]``.

- Certificate programs: the conic programs of the side certificates
  (:func:`h2lmi.studies.certificates.side_certificates`) of the ``riccati`` and
  ``lmi-free`` designs of the first ``--families`` instances of
  ``benchmarks/specs/families.toml`` (reduction and full form, every Gram
  floor tried) and those ``certified`` solves on them, each solved by
  Clarabel directly with ``max_threads`` 0 (Clarabel's choice: every core)
  and 1, alternately. Reported: total seconds each way and on how many
  programs the two solutions (primal point and cone point) are not
  identical to the bit, with the largest relative difference of the
  objective.
- ``--dims``: ``lmi`` and ``lmi-free`` (through cvxpy) on the n = 6..12
  instances of benchmarks/lmi_scaling.py (M = 8, 3 per n) with
  ``solver_threads=0`` and ``1``: median design seconds and whether the
  bounds are identical.

Threads change how Clarabel's linear algebra is scheduled, and with it the
rounding of some factorisations: the bit comparison says how often that
changes a solution, the objective difference by how much (every solution is
re-verified either way); the time is what ``SolverSettings.solver_threads =
1`` (the default) is for.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from h2lmi import design
from h2lmi.linalg import conic
from h2lmi.linalg.sdp import SolverSettings

from .record import Recorder

SPEC = Path(__file__).parent / "specs" / "families.toml"


def certificate_programs(count=10):
    """``[(ConicProblem, SolverSettings)]`` of the side certificates of the
    ``riccati`` and ``lmi-free`` designs of the first ``count`` families
    instances and of ``certified``'s own certificates (recorded as they are
    solved)."""
    from h2lmi.batch.spec import load_spec
    from h2lmi.studies.certificates import side_certificates

    spec = load_spec(SPEC)
    seen, original = [], conic._clarabel

    def record(prob, settings, what):
        seen.append((prob, settings))
        return original(prob, settings, what)

    conic._clarabel = record
    try:
        for i in range(count):
            problem = spec.instance_at(i).problem
            if problem is None:
                continue
            for method in ("riccati", "lmi-free"):
                side_certificates(problem, design(problem, method))
            design(problem, "certified")
    finally:
        conic._clarabel = original
    return seen


def _solve(prob, settings, threads):
    st = replace(settings, solver_threads=threads)
    t0 = time.perf_counter()
    sol = conic._clarabel(prob, st, "solver_threads benchmark")
    return time.perf_counter() - t0, sol.x, sol.s


def run_programs(count=10, out=print):
    """Time every recorded program both ways; returns the summary row."""
    progs = certificate_programs(count)
    secs = {0: 0.0, 1: 0.0}
    differ, worst = 0, 0.0
    for prob, settings in progs:
        t0, x0, s0 = _solve(prob, settings, 0)
        t1, x1, s1 = _solve(prob, settings, 1)
        secs[0] += t0
        secs[1] += t1
        if not (np.array_equal(x0, x1) and np.array_equal(s0, s1)):
            differ += 1
            f0, f1 = prob.q @ x0, prob.q @ x1
            worst = max(worst, abs(f1 - f0) / max(abs(f0), 1e-300))
    row = {"programs": len(progs), "default_s": secs[0], "one_thread_s": secs[1],
           "ratio": secs[1] / secs[0], "not_identical": differ,
           "max_objective_difference": worst}
    out(f"{len(progs)} certificate programs (first {count} families instances: "
        f"side certificates of the riccati and lmi-free gains, certified's own): "
        f"Clarabel default {secs[0]:.2f} s, one thread {secs[1]:.2f} s "
        f"({row['ratio']:.2f} x); solutions not bit-identical: {differ} (objective "
        f"differing by at most {worst:.2g} relative)")
    return row


def run_dims(dims=(6, 8, 10, 12), instances=3, out=print):
    """Median ``lmi`` / ``lmi-free`` design seconds with 0 and 1 threads."""
    from .lmi_scaling import _instances

    probs = {n: _instances(n, 8, instances, 0) for n in dims}
    design(probs[dims[0]][0], "lmi-free", max_alternations=1)   # imports
    rows, same, total = [], 0, 0
    out(f"LMI design seconds (median of {instances} instances, M = 8)")
    out(f"{'n':>3} {'method':<9} {'default':>9} {'1 thread':>9}")
    for n in dims:
        for m in ("lmi", "lmi-free"):
            med = {}
            gammas = {}
            for threads in (0, 1):
                st = SolverSettings(solver_threads=threads)
                walls = []
                for k, p in enumerate(probs[n]):
                    t0 = time.perf_counter()
                    r = design(p, m, settings=st)
                    walls.append(time.perf_counter() - t0)
                    gammas[threads, k] = r.gamma
                med[threads] = statistics.median(walls)
            equal = sum(gammas[0, k] == gammas[1, k] for k in range(len(probs[n])))
            same += equal
            total += len(probs[n])
            rows.append({"n": n, "method": m, "default_s": med[0],
                         "one_thread_s": med[1], "identical": equal,
                         "designs": len(probs[n])})
            out(f"{n:>3} {m:<9} {med[0]:>9.3f} {med[1]:>9.3f}")
    out(f"identical bounds on {same} of {total} designs")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", type=int, default=10, metavar="N")
    ap.add_argument("--dims", action="store_true",
                    help="also lmi / lmi-free at n = 6..12 through cvxpy")
    args = ap.parse_args(argv)
    rec = Recorder(Path(__file__).parent / "results" / "solver_threads")
    tables = {"programs": run_programs(args.families, out=rec)}
    if args.dims:
        tables["dims"] = run_dims(out=rec)
    rec.save(**tables)


if __name__ == "__main__":
    main()
