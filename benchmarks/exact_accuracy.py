"""Exact means exact: the structured J against 40 digits, its error
estimate, and its time, side by side with the previous evaluation.

Run ``python -m benchmarks.exact_accuracy [--count 200] [--against 63b56f1]
[--save STEM]``.

* ``high-gain``: the cases of the issue "Exact means exact" (descent's F x
  10^k on the paper's example, edge weights x 10^k, paper-directed, the
  heterogeneous example): J now and before against 40-digit arithmetic
  (:func:`h2lmi.evaluate.reference.mp_full_cost`, or the 40-digit modes of
  :func:`~h2lmi.evaluate.reference.mp_cost` where the full system's
  refinement stalls), the estimate ``rel_error``, and how many loops went
  to double-double.
* ``random``: ``--count`` random problems (n 1..4, M 1..4, every graph
  family) with LQG gains of random weights, F x 10^U(0, 6), G x 10^U(0, 2),
  edge weights x 10^U(0, 6): the largest ratio of true error to estimate
  (below 1 means the estimate is safe; :data:`h2lmi.evaluate.loops.ESTIMATE_FACTOR`
  is the margin), how many were refused, and the largest ``|d log J_i / d
  log l|`` of a mode (central differences in double-double), which
  :data:`h2lmi.evaluate.h2.EIGEN_SENSITIVITY` bounds.
* ``designs``: the J of riccati's and descent's designs on the first
  ``--families`` instances of the families spec, now and before: how far
  the correction moves them.
* ``time``: the whole ``h2_cost`` now and at ``--against REV`` (a
  temporary git worktree; alternating child processes, the best of three
  rounds) on the paper's example, the stable families instances among the
  first ``--families`` and the paper's design at M = 10^3, 10^4 (the
  eigenvalues of ``L1`` cached, as a problem does); without ``--against``,
  against :func:`previous_homogeneous_cost` (the mode solves only).
* ``--dd-speed``: a batched double-double matrix product
  (:func:`h2lmi.linalg.doubledouble.matmul`) against ``numpy.longdouble``,
  double, and the ``xprec`` extension when it is installed.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from h2lmi import Graph, builtin_problem, design, h2_cost
from h2lmi.errors import H2LMIError, NumericalError
from h2lmi.evaluate import loops
from h2lmi.evaluate.h2 import _mode_loops
from h2lmi.evaluate.reference import mp_cost, mp_full_cost
from h2lmi.linalg.doubledouble import DD
from h2lmi.linalg.lyap import solve_lyapunov_batched, solve_sylvester_batched
from h2lmi.methods.descent_starts import random_lqg_starts
from h2lmi.model.generate import GRAPH_FAMILIES, random_homogeneous

from .record import Recorder

SPEC = "benchmarks/specs/families.toml"


def reference(problem, F, G):
    """J in 40 digits: the full system, else the 40-digit modes."""
    try:
        return mp_full_cost(problem, F, G, dps=40), "full"
    except (ArithmeticError, ValueError):      # stalled, or too many states
        return mp_cost(problem, F, G, dps=40), "modes"


def previous_homogeneous_cost(problem, F, G):
    """The structured J as computed before (the code at 63b56f1): mode loops
    in the coordinates ``(l x, l x - w)``, one refinement step in
    ``numpy.longdouble`` of data formed in double, no error estimate."""
    ag = problem.agent
    lam = np.asarray(problem.graph.eigenvalues)
    A, B, E, C1, D1, C2, D2 = ag.A, ag.B, ag.E, ag.C1, ag.D1, ag.C2, ag.D2
    BF = B @ F
    ld = np.longdouble
    T = lambda X: np.swapaxes(X, -1, -2)  # noqa: E731
    L = lam[:, None, None]
    Ac, K, Ae, E1, E2, Cx, Ce = (np.asarray(x, dtype=ld) for x in (
        A[None] + L * BF[None], -L * BF[None], (A + G @ C1)[None], E[None],
        (E + G @ D1)[None], C2[None] / L + (D2 @ F)[None], -(D2 @ F)[None]))
    Xee = solve_lyapunov_batched(Ae, E2 @ T(E2), refine=1)
    Xxe = solve_sylvester_batched(Ac, T(Ae), K @ Xee + E1 @ T(E2), refine=1)
    KXt = K @ T(Xxe)
    Xxx = solve_lyapunov_batched(Ac, KXt + T(KXt) + E1 @ T(E1), refine=1)
    tr = lambda X: np.einsum("...ii->...", X)  # noqa: E731
    J = tr(Cx @ Xxx @ T(Cx)) + 2 * tr(Cx @ Xxe @ T(Ce)) + tr(Ce @ Xee @ T(Ce))
    return float((lam**4 * np.array(J, dtype=float)).sum())


def _scaled(problem, s):
    g = problem.graph
    return dataclasses.replace(problem, graph=Graph.from_blocks(g.L1 * s, g.L2 * s))


def _spy_refined():
    """Count the loops evaluated in double-double (wraps the tier)."""
    count = [0]
    real = loops._triangular

    def spy(mats, dd, method):
        J, err = real(mats, dd, method)
        if dd:
            count[0] += np.size(J)
        return J, err
    loops._triangular = spy
    return count, lambda: setattr(loops, "_triangular", real)


def _case(label, problem, F, G, out, previous=None):
    count, undo = _spy_refined()
    try:
        t0 = time.perf_counter()
        c = h2_cost(problem, F, G)
        t = time.perf_counter() - t0
        J, est, raised = c.J, c.rel_error, ""
    except NumericalError as exc:
        J, est, t, raised = np.nan, np.nan, np.nan, str(exc)[:60]
    finally:
        undo()
    ref, how = reference(problem, F, G)
    err = abs(J - ref) / ref
    before = previous(problem, F, G) if previous is not None else np.nan
    row = {"case": label, "J": J, "reference": ref, "reference_via": how,
           "error": err, "estimate": est, "refined_loops": count[0],
           "seconds": t, "before_error": abs(before - ref) / ref, "raised": raised}
    out(f"{label:<34} {J:>16.10g} {ref:>16.10g} {err:>8.1e} {est:>8.1e} "
        f"{row['before_error']:>9.1e} {count[0]:>4d} {1e3 * t:>7.1f}"
        + (f"  raised: {raised}" if raised else ""))
    return row


def run_high_gain(out=print):
    """The issue's table, now and before."""
    out(f"{'case':<34} {'J':>16} {'40 digits':>16} {'error':>8} {'estimate':>8} "
        f"{'before':>9} {'dd':>4} {'ms':>7}")
    p = builtin_problem("paper-homogeneous")
    r = design(p, "descent")
    rows = []
    for k in range(0, 8):
        rows.append(_case(f"paper F x 1e{k}", p, 10.0**k * r.F, r.G, out,
                          previous_homogeneous_cost))
    for k in (2, 4, 6):
        rows.append(_case(f"paper weights x 1e{k}", _scaled(p, 10.0**k), r.F, r.G,
                          out, previous_homogeneous_cost))
    d = builtin_problem("paper-directed")
    rd = design(d, "descent")
    for k in (0, 2, 3, 4):
        rows.append(_case(f"paper-directed F x 1e{k}", d, 10.0**k * rd.F, rd.G, out))
    h = builtin_problem("paper-heterogeneous")
    rh = design(h, "riccati")
    for k in (0, 4, 6):
        rows.append(_case(f"paper-heterogeneous F_i x 1e{k}", h,
                          [10.0**k * f for f in rh.F], rh.G, out))
    return rows


def _log_sensitivity(problem, F, G):
    """``max_i |d log J_i / d log l|`` over the modes, by central
    differences (relative step 1e-6) in double-double."""
    lam = np.asarray(problem.graph.eigenvalues)
    out = []
    for s in (1 + 1e-6, 1 - 1e-6):
        build = _mode_loops(problem, F, G, lam * s)
        J, _ = loops._triangular(build(DD.of, None), True, "auto")
        out.append((lam * s) ** 4 * J)
    J0 = 0.5 * (out[0] + out[1])
    d = (out[0] - out[1]) / (2e-6)
    return float(np.max(np.abs(d / np.where(J0 > 0, J0, np.inf))))


def run_random(count=200, seed=0, out=print):
    """Random high-gain problems: error / estimate, refusals, eigenvalue
    sensitivity."""
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(count):
        p = random_homogeneous(int(rng.integers(2**31)), n=int(rng.integers(1, 5)),
                               m=int(rng.integers(1, 3)), r=int(rng.integers(1, 3)),
                               followers=int(rng.integers(1, 5)),
                               leaders=int(rng.integers(1, 4)),
                               family=GRAPH_FAMILIES[i % len(GRAPH_FAMILIES)])
        f, g, w = rng.uniform(0, 6), rng.uniform(0, 2), rng.uniform(0, 6)
        p = _scaled(p, 10.0**w)
        starts = random_lqg_starts(p, 1, seed=int(rng.integers(2**31)))
        if not starts:
            continue
        F, G = 10.0**f * starts[0][1], 10.0**g * starts[0][2]
        try:
            c = h2_cost(p, F, G)
        except NumericalError as exc:
            rows.append({"i": i, "raised": str(exc)[:80]})
            continue
        if not c.stable:
            continue
        ref, how = reference(p, F, G)
        err = abs(c.J - ref) / ref
        rows.append({"i": i, "error": err, "estimate": c.rel_error,
                     "ratio": err / c.rel_error, "reference_via": how,
                     "log_sensitivity": _log_sensitivity(p, F, G),
                     "scales": (f, g, w)})
    ok = [r for r in rows if "ratio" in r]
    out(f"random: {len(ok)} evaluated, {len(rows) - len(ok)} refused "
        f"(NumericalError), of {count} drawn")
    out(f"  true error / estimate: max {max(r['ratio'] for r in ok):.2e}, "
        f"median {np.median([r['ratio'] for r in ok]):.2e}; largest true error "
        f"{max(r['error'] for r in ok):.1e}, largest estimate "
        f"{max(r['estimate'] for r in ok):.1e}")
    out(f"  max |d log J_i / d log l| over the modes: "
        f"{max(r['log_sensitivity'] for r in ok):.3g} (EIGEN_SENSITIVITY = "
        f"{__import__('h2lmi.evaluate.h2', fromlist=['x']).EIGEN_SENSITIVITY:g})")
    return rows


def run_designs(count=30, methods=("riccati", "descent"), out=print):
    """How much the new evaluation moves the J of h2lmi's own designs: the
    first ``count`` homogeneous undirected families instances, J of each
    method's gains now and before, and 40 digits for the largest change."""
    from h2lmi.batch.spec import load_spec
    spec = load_spec(SPEC)
    rows = []
    for i in range(count):
        q = spec.instance_at(i).problem
        if q is None or q.kind != "homogeneous" or q.graph.directed:
            continue
        for m in methods:
            try:
                r = design(q, m)
            except H2LMIError:
                continue
            before = previous_homogeneous_cost(q, r.F, r.G)
            rows.append({"instance": i, "method": m, "J": r.J, "before": before,
                         "change": abs(r.J - before) / r.J, "problem": q,
                         "F": r.F, "G": r.G})
    worst = max(rows, key=lambda r: r["change"])
    ref, _ = reference(worst["problem"], worst["F"], worst["G"])
    out(f"designs: {len(rows)} (instances 0..{count - 1}, {', '.join(methods)}): "
        f"J now vs before, median change {np.median([r['change'] for r in rows]):.1e}, "
        f"largest {worst['change']:.1e} (instance {worst['instance']}, "
        f"{worst['method']}: now {abs(worst['J'] - ref) / ref:.1e} from 40 digits, "
        f"before {abs(worst['before'] - ref) / ref:.1e})")
    return [{k: v for k, v in r.items() if k not in ("problem", "F", "G")}
            for r in rows]


def _best(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _lqg(problem):
    s = random_lqg_starts(problem, 1, seed=1)
    return s[0][1], s[0][2]


_CHILD = """
import json, pickle, sys, time
import numpy as np
from h2lmi import builtin_problem, h2_cost
from h2lmi.batch.spec import load_spec
from h2lmi.model.generate import random_homogeneous
cases = pickle.load(open(sys.argv[1], "rb"))
out = []
for (what, *args), F, G, repeat in cases:
    if what == "builtin":
        q = builtin_problem(args[0])
    elif what == "families":
        q = load_spec(args[0]).instance_at(args[1]).problem
    else:
        q = random_homogeneous(args[0], n=3, followers=args[1], leaders=3,
                               extra_edges=args[2])
    _ = q.graph.eigenvalues
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        h2_cost(q, F, G)
        best = min(best, time.perf_counter() - t0)
    out.append(best)
import h2lmi
print(json.dumps({"times": out, "module": h2lmi.__file__}))
"""


def _time_cases(families, sizes, repeat):
    """``(label, descriptor, F, G, repeat)``: problems both code versions can
    rebuild (a built-in name, a families index, a generator seed) and gains
    whose closed loop is stable (so the cost, not the refusal, is timed)."""
    from h2lmi.batch.spec import load_spec
    cases = []
    p = builtin_problem("paper-homogeneous")
    for m in ("riccati", "descent"):
        r = design(p, m)
        cases.append((f"paper, {m}", ("builtin", "paper-homogeneous"), r.F, r.G,
                      repeat))
    spec = load_spec(SPEC)
    for i in range(families):
        q = spec.instance_at(i).problem
        if q is None or q.kind != "homogeneous" or q.graph.directed:
            continue
        try:
            r = design(q, "riccati")
            F, G = r.F, r.G
        except H2LMIError:                    # no recipe design: LQG gains
            F, G = _lqg(q)
        if h2_cost(q, F, G).stable:
            cases.append((f"families {i}", ("families", SPEC, i), F, G, repeat))
    for M in sizes:
        for s in range(50):                   # as exact_h2._instance
            q = random_homogeneous(s, n=3, followers=M, leaders=3,
                                   extra_edges=min(0.3, 2.0 / M))
            try:
                r = design(q, "riccati")
            except NumericalError:
                continue
            cases.append((f"M = {M}", ("random", s, M, min(0.3, 2.0 / M)),
                          r.F, r.G, 3))
            break
    return cases


def _child_times(tree, path):
    import json
    import os
    import subprocess
    import sys
    env = dict(os.environ, PYTHONPATH=str(tree))
    # run from the tree: "python -c" puts the working directory first on
    # sys.path, ahead of PYTHONPATH
    done = subprocess.run([sys.executable, "-c", _CHILD, str(path)], env=env,
                          cwd=str(tree), check=True, capture_output=True, text=True)
    got = json.loads(done.stdout.strip().splitlines()[-1])
    if not got["module"].startswith(str(tree)):
        raise RuntimeError(f"the child imported {got['module']}, not {tree}")
    return got["times"]


def run_time(repeat=20, families=30, sizes=(1000, 10_000), against=None,
             rounds=3, out=print):
    """The whole ``h2_cost``, this code against the code of git revision
    ``against`` (a temporary worktree), in alternating child processes
    (``rounds`` of each, the best kept: this machine's timings vary by 1.5x
    from run to run); without ``against``, against
    :func:`previous_homogeneous_cost` (the mode solves only) in-process."""
    import pickle
    import tempfile
    from pathlib import Path

    from .lmi_time import _worktree
    cases = _time_cases(families, sizes, repeat)
    if against is None:
        now, before = [], []
        for _, desc, F, G, rep in cases:
            q = _rebuild(desc)
            now.append(_best(lambda q=q, F=F, G=G: h2_cost(q, F, G), rep))
            before.append(_best(lambda q=q, F=F, G=G:
                                previous_homogeneous_cost(q, F, G), rep))
    else:
        root = Path(__file__).resolve().parents[1]
        _, tree = _worktree(against)
        try:
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp) / "cases.pkl"
                path.write_bytes(pickle.dumps([c[1:] for c in cases]))
                now = before = None
                for _ in range(rounds):
                    a, b = _child_times(root, path), _child_times(tree, path)
                    now = a if now is None else np.minimum(now, a)
                    before = b if before is None else np.minimum(before, b)
        finally:
            import subprocess
            subprocess.run(["git", "-C", str(root), "worktree", "remove", "--force",
                            str(tree)], check=False, capture_output=True)
    rows = []
    what = f"h2_cost at {against}" if against else "mode solves before"
    out(f"{'case':<18} {'now ms':>9} {what + ' ms':>26} {'ratio':>6}")
    fam_now = fam_before = 0.0
    for (label, *_), t_now, t_before in zip(cases, now, before):
        rows.append({"case": label, "now_s": float(t_now), "before_s": float(t_before)})
        if label.startswith("families"):
            fam_now, fam_before = fam_now + t_now, fam_before + t_before
            continue
        out(f"{label:<18} {1e3 * t_now:>9.2f} {1e3 * t_before:>26.2f} "
            f"{t_now / t_before:>6.2f}")
    if fam_before:
        nfam = sum(r["case"].startswith("families") for r in rows)
        out(f"{f'families ({nfam}, sum)':<18} {1e3 * fam_now:>9.2f} "
            f"{1e3 * fam_before:>26.2f} {fam_now / fam_before:>6.2f}")
    return rows


def _rebuild(desc):
    """The problem of a case, rebuilt from its descriptor (as the child
    process of :data:`_CHILD` does with either code version)."""
    from h2lmi.batch.spec import load_spec
    what, *args = desc
    if what == "builtin":
        return builtin_problem(args[0])
    if what == "families":
        return load_spec(args[0]).instance_at(args[1]).problem
    q = random_homogeneous(args[0], n=3, followers=args[1], leaders=3,
                           extra_edges=args[2])
    _ = q.graph.eigenvalues
    return q


def run_dd_speed(out=print):
    """A stack of 10^4 6 x 6 products in each arithmetic."""
    rng = np.random.default_rng(0)
    A, B = rng.standard_normal((2, 10_000, 6, 6))
    t = {"double": _best(lambda: A @ B, 5)}
    Al, Bl = A.astype(np.longdouble), B.astype(np.longdouble)
    t["longdouble"] = _best(lambda: Al @ Bl, 5)
    Ad, Bd = DD.of(A), DD.of(B)
    t["double-double (h2lmi)"] = _best(lambda: Ad @ Bd, 5)
    try:
        import xprec
        Ax, Bx = A.astype(xprec.ddouble), B.astype(xprec.ddouble)
        t["double-double (xprec)"] = _best(lambda: Ax @ Bx, 3)
    except ImportError:
        pass
    for k, v in t.items():
        out(f"  {k:<24} {1e3 * v:>9.1f} ms")
    return [{"arithmetic": k, "seconds": v} for k, v in t.items()]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=200)
    ap.add_argument("--families", type=int, default=30)
    ap.add_argument("--dd-speed", action="store_true")
    ap.add_argument("--against", metavar="REV",
                    help="time the whole h2_cost against git revision REV "
                         "(e.g. 63b56f1), in alternating child processes")
    ap.add_argument("--save", metavar="STEM")
    a = ap.parse_args(argv)
    rec = Recorder(a.save)
    tables = {}
    if a.dd_speed:
        tables["dd_speed"] = run_dd_speed(out=rec)
    else:
        rec("## high-gain cases")
        tables["high_gain"] = run_high_gain(out=rec)
        rec("## random problems")
        tables["random"] = run_random(a.count, out=rec)
        rec("## h2lmi's own designs, now against before")
        tables["designs"] = run_designs(a.families, out=rec)
        rec("## time, now against before")
        tables["time"] = run_time(families=a.families, against=a.against,
                                  out=rec)
    rec.save(**tables)


if __name__ == "__main__":
    try:
        main()
    except H2LMIError as exc:
        raise SystemExit(f"exact_accuracy: {exc}") from None
