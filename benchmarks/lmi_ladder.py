"""The LMI retry ladder's SCS rung, side by side: always tried (the code
before), tried only while a design has no verified LMI step ("rescue", the
current rule), and never.

Run ``python -m benchmarks.lmi_ladder [--count 120] [--seed 0]``: ``lmi`` and
``lmi-free`` on instances of the robustness suite
(benchmarks/lmi_robustness.py) under each rule, in one process. Reported per
rule and method: median and total design seconds, designs that returned
only their verified start ("start only": no LMI step verified), and the
bound against the "always" rule (same / better / worse, and the largest
relative loss).
"""

from __future__ import annotations

import argparse
import statistics
import time
from contextlib import contextmanager
from pathlib import Path

from h2lmi import design
from h2lmi.errors import H2LMIError
from h2lmi.linalg import sdp

from .lmi_robustness import instance
from .record import Recorder

METHODS = ("lmi", "lmi-free")
RULES = ("always", "rescue", "never")


@contextmanager
def _rule(rule):
    """The ladder with the SCS rung as ``rule`` says (a test double of
    SolverSettings.ladder, restored afterwards)."""
    current = sdp.SolverSettings.ladder

    def ladder(self):
        rungs = current(self)
        if rule == "never":
            return [r for r in rungs if r[0] != "scs"]
        if rule == "always":
            return [(a, b, c, "min" if d == "rescue" else d) for a, b, c, d in rungs]
        return rungs

    sdp.SolverSettings.ladder = ladder
    try:
        yield
    finally:
        sdp.SolverSettings.ladder = current


def run(count=120, seed=0, rules=RULES, methods=METHODS, out=print):
    """Returns ``{rule: {method: summary}}``."""
    results = {}
    for rule in rules:
        rows = {m: [] for m in methods}
        with _rule(rule):
            for k in range(seed, seed + count):
                p = instance(k)
                for m in methods:
                    t0 = time.perf_counter()
                    try:
                        r = design(p, m)
                        rows[m].append((time.perf_counter() - t0, r.gamma,
                                        r.design.data["lmi_steps"]))
                    except H2LMIError:
                        rows[m].append((time.perf_counter() - t0, None, None))
        results[rule] = rows
    base = results[rules[0]]
    out(f"{count} instances of the robustness suite from seed {seed}; SCS rung "
        f"'{rules[0]}' is the reference")
    out(f"{'rule':<8} {'method':<9} {'median s':>9} {'total s':>9} {'start only':>11} "
        f"{'same':>5} {'better':>7} {'worse':>6} {'worst loss':>11}")
    summary = {}
    for rule in rules:
        summary[rule] = {}
        for m in methods:
            rs, bs = results[rule][m], base[m]
            secs = [r[0] for r in rs]
            same = better = worse = 0
            loss = 0.0
            for r, b in zip(rs, bs):
                if r[1] is None or b[1] is None:
                    continue
                if r[1] == b[1]:
                    same += 1
                elif r[1] < b[1]:
                    better += 1
                else:
                    worse += 1
                    loss = max(loss, r[1] / b[1] - 1)
            s = {"median_s": statistics.median(secs), "total_s": sum(secs),
                 "start_only": sum(1 for r in rs if r[2] == 0),
                 "errors": sum(1 for r in rs if r[1] is None),
                 "same": same, "better": better, "worse": worse, "worst_loss": loss}
            summary[rule][m] = s
            out(f"{rule:<8} {m:<9} {s['median_s']:>9.3f} {s['total_s']:>9.1f} "
                f"{s['start_only']:>11d} {same:>5d} {better:>7d} {worse:>6d} "
                f"{loss:>11.2e}")
    return summary


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=120)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    rec = Recorder(Path(__file__).parent / "results" / "lmi_ladder")
    summary = run(args.count, args.seed, out=rec)
    rec.save(summary=summary)


if __name__ == "__main__":
    main()
