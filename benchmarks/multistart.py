"""Is the families sweep's J near the best common gains can do? Many starts.

Run ``python -m benchmarks.multistart [--threshold 1.5] [--perturbed 20]
[--random 0] [--table apriori|sweep] [--save STEM]``.

On the instances of ``benchmarks/specs/families.toml`` whose certified gamma
is above ``threshold`` times the lower bound in
``results/apriori_families.json`` (``--table sweep``: in the checked-in
``results/sweep_families.parquet``), ``descent`` is run again from many more
starts than it uses: its own design, ``perturbed`` random multiplicative
perturbations of it (each entry times ``1 + 0.5 N(0, 1)``, seeded by the
instance), 10 Riccati scalings ``F0 / l`` with ``l`` from ``0.3 l_1`` to
``3 l_M`` (:func:`h2lmi.methods.descent_starts.riccati_starts`) and ``random`` starts
independent of every design: LQG gains of random weights
(:func:`h2lmi.methods.descent_starts.random_lqg_starts`, seeded by the instance;
what ``descent``'s ``random_starts`` option adds). Reported per instance:
descent's J / lower bound, the best J / lower bound of any start, the best
of the checked-in sweep (``results/sweep_families.parquet``, every method),
how many starts ended within 1e-4 of the best, and (with ``random``) how
many of the random starts descent could run (stable at the start; each run
to the end, no probe stage) and how many of those ended within 1e-4 of the
best. When many different starts end at the same J, that J is likely the
best common ``(F, G)`` can do, and the gap to the lower bound (the best
mode-by-mode gains, docs/theory.md section 2) is the lower bound's, not the
design's.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from h2lmi import design
from h2lmi.batch.results import read_rows
from h2lmi.batch.spec import load_spec
from h2lmi.evaluate.optimal import lower_bound
from h2lmi.methods.descent import descent_homogeneous
from h2lmi.methods.descent_starts import random_lqg_starts, riccati_starts

from .record import Recorder

HERE = Path(__file__).parent
SPEC = HERE / "specs" / "families.toml"


def _starts(problem, F, G, perturbed, seed):
    rng = np.random.default_rng([11, seed])
    out = [("descent", F, G)]
    for k in range(perturbed):
        out.append((f"perturbed {k}", F * (1 + 0.5 * rng.standard_normal(F.shape)),
                    G * (1 + 0.5 * rng.standard_normal(G.shape))))
    return out + riccati_starts(problem, count=10, span=(0.3, 3.0))


def _hard_instances(threshold, table):
    """The instances whose certified gamma is above ``threshold`` times the
    lower bound in ``table`` ("apriori": results/apriori_families.json;
    "sweep": the checked-in families sweep)."""
    if table == "apriori":
        doc = json.loads((HERE / "results" / "apriori_families.json").read_text())
        return [r["instance"] for r in doc["rows"]
                if r.get("gamma") and r["gamma"] > threshold * r["lower_bound"]]
    return sorted(r["instance"] for r in read_rows(HERE / "results" /
                                                     "sweep_families.parquet")
                  if r["method"] == "certified" and np.isfinite(r["gamma"])
                  and r["gamma"] > threshold * r["lower_bound"])


def run(threshold=1.5, perturbed=20, instances=None, out=print, random=0,
        table="apriori"):
    """Rows ``{instance, descent, best, sweep_best, within_1e-4, starts}``
    (J / lower bound), ``random_run``, ``random_within_1e-4`` and
    ``random_best`` (J / lower bound; inf without random starts)."""
    spec = load_spec(SPEC)
    if instances is None:
        instances = _hard_instances(threshold, table)
    sweep = {}
    for r in read_rows(HERE / "results" / "sweep_families.parquet"):
        if np.isfinite(r["J"]):
            sweep[r["instance"]] = min(sweep.get(r["instance"], np.inf), r["J"])
    out(f"{'inst':>4} {'descent':>9} {'best':>9} {'sweep':>9} {'near best':>9} "
        f"{'starts':>6}" + (f" {'random near/run':>15}" if random else "")
        + f" {'s':>6}")
    rows = []
    for i in instances:
        p = spec.instance_at(i).problem
        lb = lower_bound(p)
        t0 = time.perf_counter()
        d = design(p, "descent")
        F, G = np.asarray(d.F), np.asarray(d.G)
        r = descent_homogeneous(p, _starts(p, F, G, perturbed, i))
        Js = np.array([s["J"] for s in r.data["starts"]])
        # the random starts each run to the end (no probe stage)
        rand = random_lqg_starts(p, random, seed=i)
        Jr = np.array([s["J"] for s in descent_homogeneous(
            p, rand, probe=None).data["starts"]]) if rand else np.zeros(0)
        best = min(Js.min(), d.J, Jr.min(initial=np.inf))
        row = {"instance": i, "descent": d.J / lb, "best": best / lb,
               "sweep_best": sweep.get(i, np.nan) / lb,
               "within_1e-4": int(np.sum(Js <= best * (1 + 1e-4))),
               "starts": len(Js), "random_run": len(Jr),
               "random_within_1e-4": int(np.sum(Jr <= best * (1 + 1e-4))),
               "random_best": Jr.min(initial=np.inf) / lb,
               "seconds": time.perf_counter() - t0}
        rows.append(row)
        out(f"{i:>4} {row['descent']:>9.4f} {row['best']:>9.4f} "
            f"{row['sweep_best']:>9.4f} {row['within_1e-4']:>9d} {row['starts']:>6d}"
            + (f" {row['random_within_1e-4']:>7d} / {row['random_run']:>5d}"
               if random else "") + f" {row['seconds']:>6.1f}")
    below = sum(1 for r in rows if r["best"] <= threshold)
    out(f"{len(rows)} instances above {threshold} x the lower bound in certified "
        f"gamma: the best J of all starts is below {threshold} x the lower bound "
        f"on {below}; lower than descent's by more than 1e-4 on "
        f"{sum(1 for r in rows if r['best'] < r['descent'] * (1 - 1e-4))}")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threshold", type=float, default=1.5)
    ap.add_argument("--perturbed", type=int, default=20)
    ap.add_argument("--random", type=int, default=0, metavar="N",
                    help="N more starts from LQG gains of random weights")
    ap.add_argument("--table", choices=("apriori", "sweep"), default="apriori",
                    help="which table picks the instances (default apriori)")
    ap.add_argument("--save", metavar="STEM", default=str(HERE / "results" /
                                                         "multistart"))
    args = ap.parse_args(argv)
    rec = Recorder(Path(args.save))
    rec.save(rows=run(args.threshold, args.perturbed, out=rec, random=args.random,
                      table=args.table))


if __name__ == "__main__":
    main()
