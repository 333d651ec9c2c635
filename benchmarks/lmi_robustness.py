"""Robustness of the LMI methods on badly scaled, unstable random instances.

Run ``python -m benchmarks.lmi_robustness [--count 500] [--seed 0]``
(the robustness suite): random homogeneous instances with n from 2 to 6, m and r
from 1 to 3, entries of A, B, C1, C2, E uniform in [-s, s] with s drawn
from [1, 5] (A usually unstable), general D1 D1^T and D2^T D2, and random
graphs with M from 2 to 30 followers. Each of ``lmi``, ``lmi-free`` and
``certified`` must either return a re-verified design or raise a clean
h2lmi error; every reported J is checked against python-control's full
error system (1e-6 relative; a disagreement is arbitrated in 40-digit
arithmetic, and counts as a wrong number only when our J is the one that
is off) and every certified gamma against J. "start
only" counts designs where no LMI step could be verified and the verified
starting point (Riccati recipe / constructive certificate) was returned.
Writes a JSON summary with ``--out``.
"""

from __future__ import annotations

import argparse
import collections
import json
import statistics
import sys
import time

import numpy as np

from h2lmi import design, h2_cost
from h2lmi.errors import H2LMIError, InputError
from h2lmi.evaluate.reference import mp_cost
from h2lmi.model.generate import random_homogeneous

METHODS = ("lmi", "lmi-free", "certified")


def instance(seed):
    """Instance ``seed`` of the suite (same on every machine)."""
    rng = np.random.default_rng([7, seed])
    n = int(rng.integers(2, 7))
    m = int(rng.integers(1, 4))
    r = int(rng.integers(1, 4))
    M = int(rng.integers(2, 31))
    return random_homogeneous(rng, n=n, m=m, r=r, p_state=int(rng.integers(1, 3)),
                              followers=M, leaders=int(rng.integers(1, 4)),
                              scale=float(rng.uniform(1, 5)),
                              extra_edges=float(rng.uniform(0, 3 / M)))


def run(count=500, seed=0, methods=METHODS, check_full=True, out=print,
        progress=None, options=None):
    """Run the suite; returns the summary dict (``options``: keyword options
    per method)."""
    options = options or {}
    stats = {m: collections.Counter() for m in methods}
    ratios = {m: [] for m in methods}
    errors = {m: collections.Counter() for m in methods}
    wrong, reference_errors = [], []
    t0 = time.perf_counter()
    for k in range(seed, seed + count):
        if progress:
            progress(k - seed, count)
        try:
            p = instance(k)
        except InputError as exc:  # the generator gave up: not a method failure
            wrong.append({"instance": k, "error": f"generator: {exc}"})
            continue
        for m in methods:
            try:
                r = design(p, m, **options.get(m, {}))
            except H2LMIError as exc:
                stats[m]["error"] += 1
                errors[m][type(exc).__name__ + ": " + str(exc)[:70]] += 1
                continue
            stats[m]["ok"] += 1
            if r.design.data.get("lmi_steps") == 0:
                stats[m]["start_only"] += 1
            if not (r.stable and np.isfinite(r.J)):
                wrong.append({"instance": k, "method": m, "what": "unstable design"})
                continue
            if r.design.bound == "certified":
                ratios[m].append(r.gamma / r.J)
                if not r.J <= r.gamma:
                    wrong.append({"instance": k, "method": m, "what": "gamma < J"})
            if check_full:
                full = h2_cost(p, r.F, r.G, method="full")
                if not abs(full.J - r.J) <= 1e-6 * abs(full.J):
                    # arbitrate with 40-digit arithmetic
                    ref = mp_cost(p, r.F, r.G, protocol=r.design.protocol)
                    rec = {"instance": k, "method": m, "J": r.J, "full": full.J,
                           "mp40": ref, "J_rel_err": abs(r.J - ref) / ref,
                           "full_rel_err": abs(full.J - ref) / ref}
                    if rec["J_rel_err"] <= 1e-8:
                        reference_errors.append(rec)
                    else:
                        wrong.append({**rec, "what": "J mismatch"})
    summary = {"count": count, "seed": seed, "seconds": time.perf_counter() - t0,
               "wrong_numbers": wrong, "reference_inaccurate": reference_errors,
               "methods": {}}
    out(f"{'method':<10} {'ok':>5} {'errors':>7} {'success':>8} {'start only':>11} "
        f"{'median gamma/J':>15} {'worst gamma/J':>14}")
    for m in methods:
        ok, err = stats[m]["ok"], stats[m]["error"]
        rr = ratios[m]
        summary["methods"][m] = {
            "ok": ok, "errors": err, "success_rate": ok / max(ok + err, 1),
            "start_only": stats[m]["start_only"],
            "median_gamma_over_J": statistics.median(rr) if rr else None,
            "worst_gamma_over_J": max(rr) if rr else None,
            "error_kinds": dict(errors[m].most_common(10))}
        med = f"{statistics.median(rr):.3g}" if rr else "-"
        worst = f"{max(rr):.3g}" if rr else "-"
        out(f"{m:<10} {ok:>5} {err:>7} {ok / max(ok + err, 1):>8.1%} "
            f"{stats[m]['start_only']:>11} {med:>15} {worst:>14}")
    out(f"wrong numbers: {len(wrong)}; python-control reference off by more than "
        f"1e-6 (J confirmed by 40-digit arithmetic): {len(reference_errors)}; "
        f"{summary['seconds']:.0f} s")
    return summary


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-full", action="store_true",
                    help="skip the python-control cross-check of J")
    ap.add_argument("--out", help="write the JSON summary here")
    args = ap.parse_args(argv)

    def progress(i, n):
        if sys.stderr.isatty():
            print(f"\r{i}/{n}", end="", file=sys.stderr, flush=True)
    s = run(args.count, args.seed, check_full=not args.no_full, progress=progress)
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(s, fh, indent=1)


if __name__ == "__main__":
    main()
