"""Two sweep result tables, row by row: what a code change moved.

Run ``python -m benchmarks.sweep_compare OLD NEW [--save STEM]`` (CSV or
Parquet tables written by ``h2lmi sweep``). Rows are matched by
``(instance, method)``; for every number of a row (``gamma``, ``J``, the
a-priori and a-posteriori bounds) it reports how many rows are identical
(to the bit, NaN matching NaN), how many differ, per method, and the
largest relative rise and fall; statuses that changed; and the method
seconds summed per method (which depend on the machine's load as much as
on the code: compare them only within one run, or across runs with that
in mind).
"""

from __future__ import annotations

import argparse
import math
from collections import Counter, defaultdict
from pathlib import Path

from h2lmi.batch.results import read_rows, row_key

from .record import Recorder

NUMBERS = ("gamma", "J", "a_priori_gamma", "a_posteriori_gamma")


def _same(a, b):
    return a == b or (isinstance(a, float) and isinstance(b, float)
                      and math.isnan(a) and math.isnan(b))


def compare(old_rows, new_rows, out=print):
    """Returns ``{"rows", "only_old", "only_new", "numbers": {column:
    {"identical", "differ", "by_method", "max_rise", "max_fall"}},
    "status_changes", "seconds": {method: [old, new]}}``."""
    old = {row_key(r): r for r in old_rows}
    new = {row_key(r): r for r in new_rows}
    both = sorted(old.keys() & new.keys())
    summary = {"rows": len(both), "only_old": len(old.keys() - new.keys()),
               "only_new": len(new.keys() - old.keys()), "numbers": {},
               "status_changes": [], "seconds": {}}
    out(f"{len(both)} rows in both tables ({summary['only_old']} only in the "
        f"old one, {summary['only_new']} only in the new one)")
    for col in NUMBERS:
        by_method, rise, fall, same = Counter(), 0.0, 0.0, 0
        for k in both:
            a, b = old[k].get(col, math.nan), new[k].get(col, math.nan)
            if _same(a, b):
                same += 1
                continue
            by_method[k[1]] += 1
            if a and math.isfinite(a) and math.isfinite(b):
                rel = b / a - 1
                rise, fall = max(rise, rel), min(fall, rel)
        summary["numbers"][col] = {"identical": same, "differ": len(both) - same,
                                   "by_method": dict(by_method),
                                   "max_rise": rise, "max_fall": fall}
        methods = ", ".join(f"{m} {c}" for m, c in by_method.most_common())
        out(f"{col:<19} identical {same:>5}  differ {len(both) - same:>4}"
            + (f"  ({methods}; relative change from {fall:+.2e} to {rise:+.2e})"
               if by_method else ""))
    for k in both:
        if old[k]["status"] != new[k]["status"]:
            summary["status_changes"].append([*k, old[k]["status"], new[k]["status"]])
    out(f"status changed on {len(summary['status_changes'])} rows"
        + "".join(f"; {i} {m}: {a} -> {b}" for i, m, a, b in
                  summary["status_changes"][:10]))
    secs = defaultdict(lambda: [0.0, 0.0])
    for k in both:
        for j, table in enumerate((old, new)):
            s = table[k].get("seconds", math.nan)
            secs[k[1]][j] += s if math.isfinite(s) else 0.0
    summary["seconds"] = dict(secs)
    out("method seconds, old -> new: " + ", ".join(
        f"{m} {a:.1f} -> {b:.1f}" for m, (a, b) in secs.items()))
    return summary


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--save", metavar="STEM", help="also write STEM.txt and "
                    "STEM.json (benchmarks/record.py)")
    args = ap.parse_args(argv)
    rec = Recorder(Path(args.save)) if args.save else None
    summary = compare(read_rows(args.old), read_rows(args.new),
                      out=rec if rec else print)
    if rec:
        rec.save(summary=summary)


if __name__ == "__main__":
    main()
