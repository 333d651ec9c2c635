"""How the scaling of the a-priori certificate programs decides their bound.

Run ``python -m benchmarks.apriori_scaling [--first 0] [--count 40] [--save
STEM]``.

For each families instance (``benchmarks/specs/families.toml``) whose
``descent`` design keeps ``A + l B F`` stable on the whole interval, the
full-form control part of the certificate of its gains
(:func:`h2lmi.evaluate.apriori_program._control_part`) at degrees 3 and 4, under
each variant of :data:`VARIANTS`:

- ``balance``: ``"interval"`` (the current
  :func:`h2lmi.evaluate.apriori_program._balance`:
  Gramians of :data:`~h2lmi.evaluate.apriori_program.BALANCE_POINTS` modes of
  ``[l_1, l_M]``) or ``"l_M"`` (the previous one: the mode at ``l_M`` only);
- ``floor``: the first Gram floor relative to the program's scale (the
  current default is ``FIRST_FLOOR * rel_margin = 1e-10``; the previous one
  was ``1e-7``).

Reports gamma / J (median, 90th percentile, max), failed proofs and time
per variant. Every gamma is a verified certificate (the proof does not
depend on the variant), so lower is better.
"""

from __future__ import annotations

import argparse
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .record import Recorder

SPEC = Path(__file__).parent / "specs" / "families.toml"

#: (name, balance, first floor relative to the scale)
VARIANTS = (("previous (l_M, 1e-7)", "l_M", 1e-7),
            ("interval, 1e-7", "interval", 1e-7),
            ("interval, 1e-9", "interval", 1e-9),
            ("interval, 1e-10 (current)", "interval", 1e-10),
            ("interval, 1e-12", "interval", 1e-12))
DEGREES = (3, 4)


@contextmanager
def _variant(balance):
    """``_balance`` of the variant: the current one, or the mode at ``l_M``
    only (the previous one)."""
    import h2lmi.evaluate.apriori_program as ap
    real = ap._balance
    if balance == "l_M":
        ap._balance = lambda fam, l1, lM: real(fam, l1, lM, points=1)
    try:
        yield
    finally:
        ap._balance = real


def cases(first=0, count=40):
    """``(instance, fam, spectra, J)`` for descent's gains, interval-stable
    instances only."""
    from h2lmi import design, h2_cost
    from h2lmi.batch.spec import load_spec
    from h2lmi.evaluate.apriori import ModeFamily, spectra_of, stable_on_interval

    spec = load_spec(SPEC)
    out = []
    for k in range(first, min(first + count, spec.instances)):
        p = spec.instance_at(k).problem
        d = design(p, "descent")
        F, G = np.asarray(d.F), np.asarray(d.G)
        spectra = spectra_of(p, None)
        if not stable_on_interval(p.agent, F, spectra[0].lambda_min,
                                  spectra[0].lambda_max):
            continue
        out.append((k, ModeFamily.full(p.agent, F, G), spectra,
                    float(h2_cost(p, F, G).J)))
    return out


def run(first=0, count=40, variants=VARIANTS, degrees=DEGREES, out=print):
    """One summary row per (variant, degree)."""
    import h2lmi.evaluate.apriori_program as ap
    from h2lmi.errors import H2LMIError
    from h2lmi.linalg.sdp import SolverSettings

    cs = cases(first, count)
    out(f"# full-form certificates of descent's gains, families instances {first}"
        f"-{first + count - 1} ({len(cs)} stable on the interval)")
    out(f"{'variant':<28} {'deg':>3} {'median':>9} {'p90':>8} {'max':>9} "
        f"{'failed':>6} {'s':>7}")
    rows = []
    for name, balance, floor in variants:
        st = SolverSettings(rel_margin=floor / ap.FIRST_FLOOR)
        for d in degrees:
            ratios, failed, t0 = [], 0, time.perf_counter()
            with _variant(balance):
                for _, fam, spectra, J in cs:
                    try:
                        ratios.append(ap._control_part(fam, spectra, d, 0.0, st)[1] / J)
                    except H2LMIError:
                        failed += 1
            sec = time.perf_counter() - t0
            r = {"variant": name, "degree": d, "failed": failed, "seconds": sec,
                 "median": float(np.median(ratios)) if ratios else None,
                 "p90": float(np.percentile(ratios, 90)) if ratios else None,
                 "max": max(ratios) if ratios else None, "ratios": ratios}
            rows.append(r)
            out(f"{name:<28} {d:>3} {r['median'] or np.nan:>9.5f} "
                f"{r['p90'] or np.nan:>8.4f} {r['max'] or np.nan:>9.4g} {failed:>6} "
                f"{sec:>7.1f}")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--count", type=int, default=40)
    ap.add_argument("--save", metavar="STEM", help="write STEM.txt and STEM.json")
    args = ap.parse_args(argv)
    rec = Recorder(args.save)
    rows = run(args.first, args.count, out=rec)
    rec.save(rows=rows)


if __name__ == "__main__":
    main()
