"""The LMI retry ladder's SCS rung, side by side: always tried with 20 000
iterations ("before", the code before), tried only while a design has no
verified LMI step with 20 000 or with 2 000 iterations ("rescue-20000",
"rescue", the current rule), and never. With ``--levels``: the current
feasibility rung (its 1 % level first, the others only when its solution
verified; when the benchmark was first run: unless the solver found it
infeasible) against trying every level in order ("all-levels", the code
before; both with the "rescue" SCS rule). With ``--skip``: the
current ladder, which skips the retry rungs (tighter tolerances, margins
x10) when the solver failed outright on the first rung, and the
feasibility rung's demanding levels unless its 1 % probe verified, against
trying them ("no-skip", the code before). With ``--scs-size``: the SCS
rescue rung only for agents with at most ``SCS_RESCUE_MAX_N`` states (the
current rule) against trying it at every ``n`` ("scs-any-n", the code
before), and how the SCS rung fared by ``n`` under the previous rule.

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
import collections
import statistics
import time
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from unittest.mock import patch

from h2lmi import design
from h2lmi.errors import H2LMIError
from h2lmi.linalg import sdp
from h2lmi.methods import alternation
from h2lmi.methods.alternation import FEASIBILITY_LEVELS, Alternation

from .lmi_robustness import instance
from .record import Recorder

METHODS = ("lmi", "lmi-free")
RULES = ("before", "rescue-20000", "rescue", "never")
LEVEL_RULES = ("all-levels", "rescue")
SKIP_RULES = ("no-skip", "rescue")
SIZE_RULES = ("scs-any-n", "rescue")


def _all_levels(self, rung, st, step, build, factor, candidate, track, tries):
    """The feasibility rung before the 1 % probe: every level in order, the
    first that verifies wins."""
    for frac in FEASIBILITY_LEVELS:
        value = self._try(f"{rung} ({frac:.0%} lower)", st, step, build(factor, frac),
                          candidate, track, tries)[0]
        if value is not None:
            return value
    return None


def _infeasible_probe_only(kept, outcome):
    """The feasibility rung's skip before the skip rules: the demanding
    levels skipped only after an infeasible probe."""
    return outcome in ("infeasible", "infeasible_inaccurate")


@contextmanager
def _rule(rule):
    """The ladder with the SCS rung as ``rule`` says (a test double of
    SolverSettings.ladder, restored afterwards); ``"all-levels"``: the
    "rescue" rule with the previous feasibility rung; ``"no-skip"``: the
    "rescue" rule without the skip rules (the retry rungs plain
    minimisations, never skipped; the demanding levels skipped only after an
    infeasible probe); ``"scs-any-n"``: the "rescue" rule at every ``n``."""
    if rule == "scs-any-n":
        with patch.object(alternation, "SCS_RESCUE_MAX_N", 10**9):
            yield
        return
    if rule == "all-levels":
        with patch.object(Alternation, "_feasibility_rung", _all_levels):
            yield
        return
    current = sdp.SolverSettings.ladder

    def ladder(self):
        rungs = current(self)
        if rule == "never":
            return [r for r in rungs if r[0] != "scs"]
        if rule in ("before", "rescue-20000"):
            old = "min" if rule == "before" else "rescue"
            return [(a, replace(b, max_iter=200) if a == "scs" else b, c,
                     old if d == "rescue" else d) for a, b, c, d in rungs]
        if rule == "no-skip":
            return [(a, b, c, "min" if d == "retry" else d) for a, b, c, d in rungs]
        return rungs

    with patch.object(sdp.SolverSettings, "ladder", ladder):
        if rule == "no-skip":
            with patch.object(Alternation, "_skip_demanding_levels",
                              staticmethod(_infeasible_probe_only)):
                yield
        else:
            yield


def run(count=120, seed=0, rules=RULES, methods=METHODS, out=print):
    """Returns ``{rule: {method: summary}}``."""
    results = {rule: {m: [] for m in methods} for rule in rules}
    # instance by instance, every rule in turn: this shared machine's speed
    # drifts by tens of percent over minutes, which rule-by-rule blocks
    # would book to the rules
    for k in range(seed, seed + count):
        p = instance(k)
        for rule in rules:
            with _rule(rule):
                for m in methods:
                    t0 = time.perf_counter()
                    try:
                        r = design(p, m)
                        results[rule][m].append((time.perf_counter() - t0, r.gamma,
                                                 r.design.data["lmi_steps"]))
                    except H2LMIError:
                        results[rule][m].append((time.perf_counter() - t0, None,
                                                 None))
    base = results[rules[0]]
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
            summary[rule][m] = {
                "median_s": statistics.median(secs), "total_s": sum(secs),
                "start_only": sum(1 for r in rs if r[2] == 0),
                "errors": sum(1 for r in rs if r[1] is None),
                "same": same, "better": better, "worse": worse, "worst_loss": loss}
    table(summary, count, seed, out)
    return summary


def table(summary, count, seed, out=print):
    """Print a summary of :func:`run` (also from a saved JSON)."""
    rules = list(summary)
    out(f"{count} instances of the robustness suite from seed {seed}; SCS rung "
        f"'{rules[0]}' is the reference")
    out(f"{'rule':<13} {'method':<9} {'median s':>9} {'total s':>9} "
        f"{'start only':>11} {'same':>5} {'better':>7} {'worse':>6} "
        f"{'worst loss':>11}")
    for rule in rules:
        for m, s in summary[rule].items():
            out(f"{rule:<13} {m:<9} {s['median_s']:>9.3f} {s['total_s']:>9.1f} "
                f"{s['start_only']:>11d} {s['same']:>5d} {s['better']:>7d} "
                f"{s['worse']:>6d} {s['worst_loss']:>11.2e}")


def run_dims(dims=(6, 8, 10, 12), instances=3, rules=("before", "rescue"),
             methods=METHODS, out=print):
    """Median design seconds per (n, method) under each rule on the
    instances of benchmarks/lmi_scaling.py (M = 8), with start-only counts
    and bounds against the first rule."""
    from .lmi_scaling import _instances

    probs = {n: _instances(n, 8, instances, 0) for n in dims}
    runs = {rule: {} for rule in rules}
    for n in dims:                          # interleaved, as in run()
        for k, p in enumerate(probs[n]):
            for rule in rules:
                with _rule(rule):
                    for m in methods:
                        runs[rule][(n, k, m)] = _timed(p, m)
    out(f"LMI design seconds (median of {instances} instances, M = 8) per rule")
    out(f"{'n':>3} {'method':<9} " + " ".join(f"{r:>13}" for r in rules))
    rows = []
    for n in dims:
        for m in methods:
            med = [statistics.median(runs[r][(n, k, m)][0]
                                     for k in range(len(probs[n]))) for r in rules]
            rows.append({"n": n, "method": m, **dict(zip(rules, med))})
            out(f"{n:>3} {m:<9} " + " ".join(f"{v:>13.3f}" for v in med))
    base = runs[rules[0]]
    for r in rules[1:]:
        same = sum(runs[r][k][1] == base[k][1] for k in base)
        out(f"{r}: the same bound as {rules[0]} on {same} of {len(base)} designs; "
            f"start-only {sum(v[2] == 0 for v in base.values())} -> "
            f"{sum(v[2] == 0 for v in runs[r].values())}; total "
            f"{sum(v[0] for v in base.values()):.1f} s -> "
            f"{sum(v[0] for v in runs[r].values()):.1f} s")
    return rows


def _step_outcomes(entry):
    """``(first rung failed in the solver, verified rung or None, probe
    outcome or None, level that won over a verified probe or None)`` of one
    ladder log entry ("P 3: rung: outcome; rung: outcome; ...")."""
    tries = entry.split(": ", 1)[1].split("; ")
    first = tries[0].split(": ", 1)[1]
    failed = first.startswith(("CLARABEL failed", "CLARABEL panicked"))
    won = next((t.rsplit(": ", 1)[0] for t in tries if t.endswith(": verified")),
               None)
    levels = [t for t in tries if t.startswith("feasibility below the bound (")]
    probe = beaten = None
    if levels:
        head = levels[0].split(": ", 1)[1]
        probe = ("verified" if head == "verified" else
                 "failed" if head.startswith(("CLARABEL failed", "CLARABEL panicked"))
                 else "infeasible" if "status 'infeasible" in head else "unverified")
        beaten = next((t.split(": ", 1)[0] for t in levels[1:]
                       if t.endswith(": verified")), None)
    return failed, won, probe, beaten


def _ladder_entries(problems, methods, rule):
    """``(problem, ladder log entry)`` of every design of ``methods`` on
    ``problems`` (None ones and failing designs skipped) under ``rule``."""
    with _rule(rule):
        for p in problems:
            if p is None:
                continue
            for m in methods:
                try:
                    r = design(p, m)
                except H2LMIError:
                    continue
                for entry in r.design.data["ladder_log"]:
                    yield p, entry


def run_outcomes(count=120, seed=0, dims=(6, 8, 10, 12), methods=METHODS, out=print):
    """The ladder before the skip rules ("no-skip") on the robustness and
    n = 6..12 instances, and what its logs say about the skipped rungs:
    which rung verified the steps whose first rung failed in the solver,
    and whether a demanding feasibility level verified after the 1 % probe
    did not (the evidence for the current rules)."""
    from .lmi_scaling import _instances

    probs = [instance(k) for k in range(seed, seed + count)]
    probs += [p for n in dims for p in _instances(n, 8, 3, 0)]
    after_failure, after_probe = collections.Counter(), collections.Counter()
    steps = 0
    for _, entry in _ladder_entries(probs, methods, "no-skip"):
        steps += 1
        failed, won, probe, beaten = _step_outcomes(entry)
        if failed:
            after_failure[won or "none"] += 1
        if probe is not None:
            after_probe[(probe, beaten or "none")] += 1
    out(f"{steps} ladder steps of {len(probs)} instances x {len(methods)} methods "
        f"(the ladder before the skip rules)")
    won = ", ".join(f"{k} {v}" for k, v in after_failure.most_common())
    out(f"steps whose first rung failed in the solver: "
        f"{sum(after_failure.values())}; verified by: {won}")
    out("feasibility rungs by the 1 % probe's outcome, and the demanding level "
        "that verified after it:")
    for (probe, beaten), v in sorted(after_probe.items()):
        out(f"  probe {probe:<10} then {beaten:<40} {v}")
    return {"steps": steps, "after_failure": dict(after_failure),
            "after_probe": [[a, b, v] for (a, b), v in sorted(after_probe.items())]}


def run_scs_outcomes(count=120, families=200, dims=(6, 8, 10, 12), methods=METHODS,
                     out=print):
    """How the SCS rescue rung fared by ``n`` when tried at every ``n``
    (the previous rule): on the first ``families`` instances of
    benchmarks/specs/families.toml, ``count`` robustness-suite instances
    and 6 instances per ``n`` in ``dims`` (lmi_scaling's instances from
    seeds 0 and 1000 n). Returns ``{n: [tried, verified]}``."""
    from h2lmi.batch.spec import load_spec

    from .lmi_scaling import _instances

    spec = load_spec(Path(__file__).parent / "specs" / "families.toml")
    probs = [spec.instance_at(i).problem for i in range(families)]
    probs += [instance(k) for k in range(count)]
    probs += [p for n in dims for s in (0, 1000 * n) for p in _instances(n, 8, 3, s)]
    tally = collections.defaultdict(lambda: [0, 0])
    for p, entry in _ladder_entries(probs, methods, "scs-any-n"):
        for t in entry.split(": ", 1)[1].split("; "):
            if t.startswith("scs: "):
                tally[p.agent.n][0] += 1
                tally[p.agent.n][1] += t.endswith(": verified")
    out(f"the SCS rung tried at every n, on {families} families, {count} "
        f"robustness-suite and {6 * len(dims)} n = {dims[0]}..{dims[-1]} instances "
        f"({', '.join(methods)}):")
    for n in sorted(tally):
        tried, ok = tally[n]
        out(f"  n = {n:>2}: tried {tried:>4}, verified {ok:>3}")
    return {int(n): v for n, v in sorted(tally.items())}


def _timed(problem, method):
    t0 = time.perf_counter()
    r = design(problem, method)
    return time.perf_counter() - t0, r.gamma, r.design.data["lmi_steps"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=120)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dims", action="store_true", help="instead: the n = 6..12 "
                    "instances of lmi_scaling under 'before' and 'rescue'")
    ap.add_argument("--levels", action="store_true", help="compare the "
                    "feasibility rung's 1 %% probe with every level in order "
                    "(with --dims: on those instances)")
    ap.add_argument("--skip", action="store_true", help="compare skipping the "
                    "retry rungs after a solver failure on the first "
                    "rung and the demanding feasibility levels after an "
                    "unverified probe (the current rules) with trying them "
                    "(with --dims: on those instances)")
    ap.add_argument("--outcomes", action="store_true", help="instead: tally "
                    "the previous ladder's logs (the evidence for the skip "
                    "rules) on --count robustness and the n = 6..12 instances")
    ap.add_argument("--scs-size", action="store_true", help="compare the SCS "
                    "rescue rung only at small n (the current rule) with trying "
                    "it at every n, on --count robustness and the n = 6..12 "
                    "instances, and tally its outcomes by n")
    args = ap.parse_args(argv)
    if args.scs_size:
        rec = Recorder(Path(__file__).parent / "results" / "lmi_ladder_scs_size")
        summary = run(args.count, args.seed, rules=SIZE_RULES, out=rec)
        rows = run_dims(rules=SIZE_RULES, out=rec)
        rec.save(summary=summary, dims=rows,
                 outcomes=run_scs_outcomes(args.count, out=rec))
        return
    if args.outcomes:
        rec = Recorder(Path(__file__).parent / "results" / "lmi_ladder_outcomes")
        rec.save(summary=run_outcomes(args.count, args.seed, out=rec))
        return
    if args.levels and args.skip:
        ap.error("choose one of --levels and --skip")
    suffix = "_levels" if args.levels else "_skip" if args.skip else ""
    rules = LEVEL_RULES if args.levels else SKIP_RULES if args.skip else RULES
    if args.dims:
        rec = Recorder(Path(__file__).parent / "results" / f"lmi_ladder_dims{suffix}")
        rec.save(rows=run_dims(rules=rules if args.levels or args.skip
                               else ("before", "rescue"), out=rec))
        return
    rec = Recorder(Path(__file__).parent / "results" / f"lmi_ladder{suffix}")
    summary = run(args.count, args.seed, rules=rules, out=rec)
    rec.save(summary=summary)


if __name__ == "__main__":
    main()
