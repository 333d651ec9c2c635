"""Sweep throughput (instances per second) of the local and Dask executors.

Run ``python -m benchmarks.sweep_throughput [--instances 40]``. A small
homogeneous spec (n = 3, 6 followers, methods riccati, lmi and certified)
runs from scratch with each executor at 1 and 2 workers; the wall time
includes starting the processes (and, for Dask, the LocalCluster).
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
from pathlib import Path

from h2lmi.batch.sweep import run_sweep

from .record import Recorder

SPEC = {"sweep": {"name": "throughput", "seed": 5, "instances": 40,
                  "kind": "homogeneous",
                  "methods": ["riccati", "lmi", "certified"]},
        "instance": {"n": 3, "followers": 6, "family": ["tree", "ring"]},
        # the throughput of the executors, not of descent inside certified
        "options": {"certified": {"refine": False}}}


def run(instances=40, workers=(1, 2), executors=("local", "dask"), out=print):
    """One row per (executor, workers)."""
    spec = {**SPEC, "sweep": {**SPEC["sweep"], "instances": instances}}
    rows = []
    out(f"# sweep throughput, {instances} instances x "
        f"{len(spec['sweep']['methods'])} methods; {os.cpu_count()} cores, "
        f"{platform.machine()}")
    out(f"{'executor':<8} {'workers':>7} {'wall s':>8} {'instances/s':>12} "
        f"{'errors':>6}")
    with tempfile.TemporaryDirectory() as tmp:
        for ex in executors:
            for w in workers:
                path = Path(tmp) / f"{ex}{w}.csv"
                r = run_sweep(spec, path, executor=ex, workers=w, progress=False)
                row = {"executor": ex, "workers": w, "seconds": r.seconds,
                       "rate": instances / r.seconds, "errors": len(r.errors)}
                rows.append(row)
                out(f"{ex:<8} {w:>7} {r.seconds:>8.2f} {row['rate']:>12.2f} "
                    f"{row['errors']:>6}")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instances", type=int, default=40)
    ap.add_argument("--save", metavar="STEM", help="write STEM.txt and STEM.json")
    args = ap.parse_args(argv)
    rec = Recorder(args.save)
    rec.save(rows=run(args.instances, out=rec))


if __name__ == "__main__":
    main()
