"""Wall time of ``h2lmi paper --figures`` (all twenty figure files).

Run ``python -m benchmarks.paper_figures_time [--samples 100]
[--workers 1 2]``: one full :func:`h2lmi.studies.figures.paper_figures`
run per worker count, side by side, into a temporary directory. The Monte
Carlo samples are the part that scales with ``--samples``; the bound
ladders (a comparison of every method on each example) are the fixed part.
"""

from __future__ import annotations

import argparse
import tempfile
import time

from h2lmi.studies.figures import paper_figures


def run(samples=100, workers=(1, 2), out=print):
    rows = []
    for w in workers:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            paths = paper_figures(tmp, samples=samples, workers=w)
            rows.append({"workers": w, "samples": samples, "files": len(paths),
                         "seconds": time.perf_counter() - t0})
        out(f"paper --figures, {samples} samples, {w} worker(s): "
            f"{rows[-1]['seconds']:.1f} s ({len(paths)} files)")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args(argv)
    run(args.samples, tuple(args.workers))


if __name__ == "__main__":
    main()
