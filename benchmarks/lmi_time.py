"""Design time of the LMI methods, and side by side with a previous revision.

Run ``python -m benchmarks.lmi_time [--repeat 5] [--dims 6 8 10 12]
[--against REV] [--save STEM]``.

Each (instance, method) is designed ``repeat`` times in one warm process
(a warm-up design and cvxpy's import first, so imports are not counted:
the designs themselves no longer import cvxpy, but the retry ladder's SCS
rung does); reported are the
median wall time of a whole design, the number of conic solves in it and
the median time of one solve. Instances: the paper's two examples and, for
each ``n`` of ``--dims``, the first random instance of
``benchmarks/lmi_scaling.py``'s table at that ``n`` (M = 8).

``--against REV`` runs the same designs with the code of git revision
``REV`` (a temporary ``git worktree``; ``h2lmi`` imported from it in a
subprocess), alternating the two processes per repeat so that both see
the same machine load, and adds the previous time, the ratio and the
relative difference of the two gammas (benchmarks/README.md: the LMI steps
as assembled conic programs against ``627fafd``, their cvxpy models).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from .record import Recorder

HOMOGENEOUS = ("lmi", "lmi-free")
HETEROGENEOUS = ("lmi", "lmi-free", "certified")

#: Run in a process whose ``h2lmi`` may be another revision's: only APIs
#: that revision has too (``design``, ``builtin_problem``,
#: ``random_homogeneous``). Reads ``[cases, repeat]`` as JSON on stdin,
#: prints one JSON row per case.
CHILD = r"""
import json, statistics, sys, time
from h2lmi import builtin_problem, design
from h2lmi.errors import H2LMIError
from h2lmi.model.generate import random_homogeneous

def problem(spec):
    if spec[0] == "builtin":
        return builtin_problem(spec[1])
    if spec[0] == "robustness":
        from benchmarks.lmi_robustness import instance
        return instance(spec[1])
    n, seed = spec[1], spec[2]
    return random_homogeneous(seed, n=n, m=1, r=1, followers=8, leaders=2,
                              extra_edges=0.3)

cases, repeat = json.loads(sys.stdin.read())
design(builtin_problem("paper-homogeneous"), "lmi-free", max_alternations=1)
# the SCS rung goes through cvxpy: its import (0.5-1 s, once per process)
# is not a design's time, in either revision
import cvxpy  # noqa: E402,F401
for spec, method in cases:
    p = problem(spec)
    walls, solves, per = [], [], []
    gamma = steps = error = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        try:
            if method == "common-P":
                from h2lmi.methods.lmi_designs import certified_common_P_design
                d = certified_common_P_design(p)
                r = type("R", (), {"design": d, "gamma": d.gamma})
            else:
                r = design(p, method)
        except H2LMIError as exc:
            error = type(exc).__name__
            break
        walls.append(time.perf_counter() - t0)
        st = r.design.data.get("solve_seconds")
        if st is not None:
            solves.append(len(st))
            per += list(st)
        gamma, steps = r.gamma, r.design.data.get("lmi_steps")
    print(json.dumps({"wall": statistics.median(walls) if walls else None,
                      "solves": statistics.median(solves) if solves else None,
                      "solve": statistics.median(per) if per else None,
                      "gamma": gamma, "lmi_steps": steps, "error": error}),
          flush=True)
"""


def cases(dims=(), seed=0, robustness=0, only=None):
    """``(instance spec, method)`` pairs: the paper's examples, then one
    random instance per ``n`` in ``dims`` (the first seed of
    benchmarks/lmi_scaling.py's table whose Riccati design exists), then the
    first ``robustness`` instances of benchmarks/lmi_robustness.py (``lmi``,
    ``lmi-free`` and the common-``P`` design, ``certified``'s fallback).
    ``only``: instead, these registered methods on the paper's homogeneous
    example (e.g. ``descent``, whose starts include ``lmi-free``)."""
    if only:
        return [(("builtin", "paper-homogeneous"), m) for m in only]
    from h2lmi import design
    from h2lmi.errors import H2LMIError
    from h2lmi.model.generate import random_homogeneous

    out = [(("builtin", "paper-homogeneous"), m) for m in HOMOGENEOUS]
    out += [(("builtin", "paper-heterogeneous"), m) for m in HETEROGENEOUS]
    for n in dims:
        for s in range(seed + 1000 * n, seed + 1000 * n + 50):
            try:
                design(random_homogeneous(s, n=n, m=1, r=1, followers=8, leaders=2,
                                          extra_edges=0.3), "riccati")
            except H2LMIError:
                continue
            out += [(("random", n, s), m) for m in HOMOGENEOUS]
            break
    out += [(("robustness", i), m) for i in range(robustness)
            for m in (*HOMOGENEOUS, "common-P")]
    return out


def _child(path, todo, repeat):
    env = dict(os.environ, PYTHONPATH=str(path))
    proc = subprocess.run([sys.executable, "-c", CHILD],
                          input=json.dumps([todo, repeat]), capture_output=True,
                          text=True, env=env, cwd=path, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"benchmark child in {path} failed:\n{proc.stderr[-2000:]}")
    return [json.loads(line) for line in proc.stdout.splitlines() if line.strip()]


def _worktree(rev):
    """A temporary worktree of ``rev`` (removed by the caller)."""
    root = Path(__file__).resolve().parents[1]
    path = Path(tempfile.mkdtemp(prefix="h2lmi-rev-"))
    subprocess.run(["git", "-C", str(root), "worktree", "add", "--detach", "-f",
                    str(path), rev], check=True, capture_output=True)
    return root, path


def _label(spec):
    if spec[0] == "builtin":
        return spec[1]
    if spec[0] == "robustness":
        return f"robustness {spec[1]}"
    return f"n={spec[1]} seed={spec[2]}"


def run(repeat=5, dims=(), against=None, out=print, todo=None, robustness=0,
        only=None):
    """Returns one dict per (instance, method): ``now`` (and ``before`` with
    ``against``) each with the median ``wall``, ``solves``, ``solve``,
    ``gamma``, ``lmi_steps``."""
    root = Path(__file__).resolve().parents[1]
    todo = cases(dims, robustness=robustness, only=only) if todo is None else todo
    now = [[] for _ in todo]
    before = [[] for _ in todo]
    tree = None
    try:
        if against is not None:
            _, tree = _worktree(against)
        for _ in range(repeat):          # one repeat each, alternating
            for i, row in enumerate(_child(root, todo, 1)):
                now[i].append(row)
            if tree is not None:
                for i, row in enumerate(_child(tree, todo, 1)):
                    before[i].append(row)
    finally:
        if tree is not None:
            subprocess.run(["git", "-C", str(root), "worktree", "remove", "--force",
                            str(tree)], check=False, capture_output=True)
    rows = []
    head = (f"{'instance':<22} {'method':<10} {'design s':>9} {'solves':>7} "
            f"{'solve s':>8}")
    if against is not None:
        head += f" {'before s':>9} {'ratio':>6} {'gamma rel diff':>15}"
    out(head + f" {'gamma':>12}")
    for (spec, method), a, b in zip(todo, now, before):
        row = {"instance": _label(spec), "method": method, "now": _median(a)}
        line = (f"{row['instance']:<22} {method:<10} {_f(row['now']['wall'], 9)} "
                f"{_f(row['now']['solves'], 7, '.0f')} {_f(row['now']['solve'], 8)}")
        if against is not None:
            row["before"] = _median(b)
            wa, wb = row["now"]["wall"], row["before"]["wall"]
            ga, gb = row["now"]["gamma"], row["before"]["gamma"]
            row["ratio"] = wb / wa if wa and wb else None
            row["gamma_rel_diff"] = (ga - gb) / gb if ga and gb else None
            line += (f" {_f(wb, 9)} {_f(row['ratio'], 6, '.2f')} "
                     f"{_f(row['gamma_rel_diff'], 15, '.1e')}")
        out(line + f" {_f(row['now']['gamma'], 12, '.6g')}")
        rows.append(row)
    return rows


def _median(rows):
    def med(key):
        vals = [r[key] for r in rows if r[key] is not None]
        return statistics.median(vals) if vals else None
    last = rows[-1]
    return {"wall": med("wall"), "solves": med("solves"), "solve": med("solve"),
            "gamma": last["gamma"], "lmi_steps": last["lmi_steps"],
            "error": last["error"]}


def _f(v, width, fmt=".4f"):
    return f"{'-':>{width}}" if v is None else f"{v:>{width}{fmt}}"


def main(argv=None):
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog="examples: python -m benchmarks.lmi_time --repeat 5 --dims 6 8 10 12 "
               "--against HEAD~3 --save benchmarks/results/lmi_time; "
               "python -m benchmarks.lmi_time --methods descent,certified --repeat 7 "
               "--against HEAD~3")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--dims", type=int, nargs="*", default=[])
    ap.add_argument("--robustness", type=int, default=0, metavar="N",
                    help="also the first N instances of the robustness suite")
    ap.add_argument("--methods", metavar="M1,M2",
                    help="instead: these methods on the paper's homogeneous example")
    ap.add_argument("--against", metavar="REV",
                    help="also time git revision REV, alternating with this code")
    ap.add_argument("--save", metavar="STEM", help="write STEM.txt and STEM.json")
    args = ap.parse_args(argv)
    rec = Recorder(args.save)
    rows = run(args.repeat, args.dims, args.against, out=rec,
               robustness=args.robustness,
               only=args.methods.split(",") if args.methods else None)
    rec.save(rows=rows)


if __name__ == "__main__":
    main()
