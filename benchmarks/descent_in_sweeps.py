"""``descent`` inside a sweep: its own starting designs against the designs
the sweep already computed for the instance, side by side.

Run ``python -m benchmarks.descent_in_sweeps [--count 20]``. For the first
``count`` instances of ``benchmarks/specs/families.toml`` the other methods
of that sweep are designed once (as the sweep does); then ``descent`` runs
twice: as before (``initial=None``: it designs ``certified``'s Kalman
gains, ``lmi-free``, ``riccati`` and ``lmi`` itself) and as sweeps run it
now (``initial=`` the instance's designs of the paper's protocol). Reported:
the descent time of each and the ratio of their exact J.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from h2lmi import design
from h2lmi.batch.spec import load_spec
from h2lmi.errors import H2LMIError
from h2lmi.methods.registry import METHODS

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
        rows.append({"instance": i, "own_s": t1 - t0, "shared_s": t2 - t1,
                     "J_ratio": shared.J / own.J})
        out(f"{i:3d}  own starts {t1 - t0:6.2f} s  sweep's designs {t2 - t1:6.2f} s"
            f"  J ratio {shared.J / own.J:.7f}")
    own = sum(r["own_s"] for r in rows)
    shared = sum(r["shared_s"] for r in rows)
    ratios = [r["J_ratio"] for r in rows]
    out(f"{len(rows)} instances: descent {own:.1f} s with its own starts, "
        f"{shared:.1f} s from the sweep's designs ({own / shared:.2f}x); J ratio "
        f"median {statistics.median(ratios):.7f}, max {max(ratios):.7f}, "
        f"min {min(ratios):.7f}; within 1e-4: "
        f"{sum(r <= 1 + 1e-4 for r in ratios)} of {len(ratios)}")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=20)
    run(ap.parse_args(argv).count)


if __name__ == "__main__":
    main()
