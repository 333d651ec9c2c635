"""Whether a refactor changed any design: descent, certified and directed
descent on the paper's examples and the first families instances.

Run ``python -m benchmarks.same_designs --save OUT.json`` with the code
before a change and again with the code after it (the same machine: other
CPUs round differently), then ``python -m benchmarks.same_designs --compare
BEFORE.json AFTER.json``: every J and gamma must agree to ``--rtol``
(default 1e-12 relative). A script, not a test, because the designs of
nonconvex searches are the same only for the same arithmetic.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

SPEC = Path(__file__).resolve().parent / "specs" / "families.toml"


def designs(count=20, out=print):
    """``{label: {"J": ..., "gamma": ..., "status": ...}}`` for descent and
    certified on paper-homogeneous and the first ``count`` families
    instances, and descent on paper-directed."""
    import h2lmi
    from h2lmi.batch.spec import load_spec

    spec = load_spec(SPEC)
    cases = [("paper-homogeneous", h2lmi.builtin_problem("paper-homogeneous"),
              ("descent", "certified")),
             ("paper-directed", h2lmi.builtin_problem("paper-directed"),
              ("descent",))]
    cases += [(f"families {i}", spec.instance_at(i).problem, ("descent", "certified"))
              for i in range(count)]
    rows = {}
    for label, problem, methods in cases:
        if problem is None:
            continue
        for method in methods:
            t0 = time.perf_counter()
            try:
                r = h2lmi.design(problem, method)
                rows[f"{label} / {method}"] = {"J": r.J, "gamma": r.gamma,
                                               "status": r.status}
            except h2lmi.errors.H2LMIError as exc:
                rows[f"{label} / {method}"] = {"error": type(exc).__name__}
            out(f"{label:<20} {method:<10} {time.perf_counter() - t0:6.2f} s")
    return rows


def compare(before, after, rtol=1e-12, out=print):
    """Rows whose J or gamma differ by more than ``rtol`` (or whose status or
    error differs); prints them and returns their count."""
    bad = 0
    for key in sorted(set(before) | set(after)):
        a, b = before.get(key), after.get(key)
        same = a is not None and b is not None and a.keys() == b.keys() and all(
            (abs(a[k] - b[k]) <= rtol * abs(a[k])) if isinstance(a[k], float)
            else a[k] == b[k] for k in a)
        if not same:
            bad += 1
            out(f"differs: {key}: {a} -> {b}")
    out(f"{len(set(before) | set(after))} designs, {bad} differ by more than {rtol:g}")
    return bad


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=20, help="families instances")
    ap.add_argument("--save", metavar="OUT.json", help="write the designs here")
    ap.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"))
    ap.add_argument("--rtol", type=float, default=1e-12)
    args = ap.parse_args(argv)
    if args.compare:
        before, after = (json.loads(Path(p).read_text()) for p in args.compare)
        return 1 if compare(before, after, args.rtol) else 0
    rows = designs(args.count)
    if args.save:
        Path(args.save).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
