"""``descent`` inside a sweep: its own starting designs against the designs
the sweep already computed for the instance, side by side.

Run ``python -m benchmarks.descent_in_sweeps [--count 20]``. For the first
``count`` instances of ``benchmarks/specs/families.toml`` the other methods
of that sweep are designed once (as the sweep does); then ``descent`` runs
twice: as before (``initial=None``: it designs ``certified``'s Kalman
gains, ``lmi-free``, ``riccati`` and ``lmi`` itself) and as sweeps run it
now (``initial=`` the instance's designs of the paper's protocol, with the
Kalman-route gains ``certified``'s design records). Also, from the same
designs, ``descent`` computing those Kalman-route gains again (as before
``CertifiedDetails.kalman_gains``): it must end at the same gains to the
bit. Reported: the descent time of each and the ratio of their exact J.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from h2lmi import design
from h2lmi.batch.spec import load_spec
from h2lmi.errors import H2LMIError
from h2lmi.methods.registry import METHODS

from .record import Recorder

SPEC = Path(__file__).parent / "specs" / "families.toml"


def run(count=20, out=print):
    spec = load_spec(SPEC)
    others = [m for m in spec.methods if m != "descent"]
    rows = []
    for i in range(count):
        problem = spec.instance_at(i).problem
        if problem is None:
            continue
        done = []
        for m in others:
            try:
                done.append(design(problem, m, **dict(spec.options.get(m, {}))))
            except H2LMIError:
                pass
        opts = dict(spec.options.get("descent", {}))
        t0 = time.perf_counter()
        own = design(problem, "descent", **opts)
        t1 = time.perf_counter()
        starts = METHODS["descent"].starts_from(done)
        shared = design(problem, "descent", initial=starts, **opts)
        t2 = time.perf_counter()
        again = design(problem, "descent", initial=[
            s for s in starts if s[0] != "kalman"], **opts)
        t3 = time.perf_counter()
        same = bool(np.array_equal(again.F, shared.F)
                    and np.array_equal(again.G, shared.G))
        rows.append({"instance": i, "own_s": t1 - t0, "shared_s": t2 - t1,
                     "recomputed_s": t3 - t2, "same": same,
                     "J_ratio": shared.J / own.J})
        out(f"{i:3d}  own starts {t1 - t0:6.2f} s  sweep's designs {t2 - t1:6.2f} s"
            f" (Kalman gains computed again {t3 - t2:6.2f} s, same design: {same})"
            f"  J ratio {shared.J / own.J:.7f}")
    own = sum(r["own_s"] for r in rows)
    shared = sum(r["shared_s"] for r in rows)
    again = sum(r["recomputed_s"] for r in rows)
    ratios = [r["J_ratio"] for r in rows]
    out(f"{len(rows)} instances: descent {own:.1f} s with its own starts, "
        f"{shared:.1f} s from the sweep's designs ({own / shared:.2f}x); J ratio "
        f"median {statistics.median(ratios):.7f}, max {max(ratios):.7f}, "
        f"min {min(ratios):.7f}; within 1e-4: "
        f"{sum(r <= 1 + 1e-4 for r in ratios)} of {len(ratios)}")
    out(f"from the sweep's designs with certified's recorded Kalman-route gains "
        f"{shared:.1f} s, computing them again {again:.1f} s "
        f"({again / shared:.2f}x); the same design on "
        f"{sum(r['same'] for r in rows)} of {len(rows)}")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog="example: python -m benchmarks.descent_in_sweeps --count 40 "
               "--save benchmarks/results/descent_in_sweeps")
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--save", metavar="STEM", help="write STEM.txt and STEM.json")
    args = ap.parse_args(argv)
    rec = Recorder(args.save)
    rows = run(args.count, out=rec)
    rec.save(rows=rows)


if __name__ == "__main__":
    main()
