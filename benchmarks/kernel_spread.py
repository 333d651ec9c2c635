"""The families spec's designs under two OpenBLAS kernels, side by side.

Run ``python -m benchmarks.kernel_spread [--kernels native Prescott]
[--methods ...] [--limit N] [--reference TABLE] [--save STEM]``, or, for
chosen instances and method options, ``--instances 9 10 23 --methods
descent --options '{"descent": {"precise": true}}'``.

Issue "The same numbers on every machine": a nonconvex search or a route
chosen by a threshold can end somewhere else when the last bit of one
product changes, and other CPUs round differently. This script runs the
sweep of ``benchmarks/specs/families.toml`` (all its methods, or those named) once
per kernel, each in a child ``h2lmi sweep`` with ``OPENBLAS_CORETYPE`` set in
that child's environment alone (``native``: the variable as this process
has it), both at once with one worker each, so that their seconds are
measured under the same load. It then compares, per method, the number
that method is about (``J`` for descent, ``gamma`` for the certifying
methods): how many instances agree within 1e-4 and 1e-3 (relative), the
largest difference, the median of the ratio, and the medians of J / lower
bound and gamma / lower bound; and, with ``--reference``, each kernel
against a checked-in table. With ``--instances`` each child designs those
instances alone with each method (``h2lmi.design``, ``--options`` per
method; descent then starts from its own designs, not from the other
methods' rows of a sweep).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

from h2lmi.batch.results import read_rows, row_key

from .record import Recorder

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "benchmarks" / "specs" / "families.toml"
#: the number each method is about
FOCUS = {"descent": "J", "certified": "gamma", "lmi": "gamma",
         "lmi-free": "gamma", "riccati": "J", "li2017": "J"}
TOLERANCES = (1e-6, 1e-4, 1e-3, 1e-2)


def _env(kernel):
    env = dict(os.environ)
    if kernel != "native":
        env["OPENBLAS_CORETYPE"] = kernel
    return env


def _spec(methods, directory, spec=SPEC):
    doc = tomllib.loads(Path(spec).read_text())
    if methods is not None:
        doc["sweep"]["methods"] = list(methods)
        doc["sweep"]["name"] = doc["sweep"]["name"] + "-spread"
    path = Path(directory) / "spec.json"
    path.write_text(json.dumps(doc))
    return path


def _children(cmds, read, what):
    """Start ``cmds[kernel]`` for every kernel at once (each with its
    ``OPENBLAS_CORETYPE``), wait for all; ``{kernel: (read(kernel), wall
    seconds since the start)}``."""
    t0 = time.perf_counter()
    procs = {k: subprocess.Popen(cmd, env=_env(k), cwd=ROOT,
                                 stderr=subprocess.PIPE, text=True)
             for k, cmd in cmds.items()}
    result = {}
    for k, p in procs.items():
        _, err = p.communicate()
        if p.returncode != 0:
            raise RuntimeError(f"{what} with kernel {k} failed "
                               f"(exit {p.returncode}): {err.strip()}")
        result[k] = (read(k), time.perf_counter() - t0)
    return result


def run_sweeps(kernels, methods, limit=None, directory=None, spec=SPEC,
               out=print):
    """One child ``h2lmi sweep`` per kernel, all at once (one worker each).
    Returns ``{kernel: (rows, wall seconds)}``."""
    directory = Path(directory or tempfile.mkdtemp(prefix="kernel_spread_"))
    directory.mkdir(parents=True, exist_ok=True)
    path = _spec(methods, directory, spec)
    tables = {k: directory / f"{k}.csv" for k in kernels}
    cmds = {k: [sys.executable, "-m", "h2lmi", "sweep", str(path), "--out",
                str(tables[k]), "--workers", "1", "-q"]
            + ([] if limit is None else ["--limit", str(limit)]) for k in kernels}
    result = _children(cmds, lambda k: read_rows(tables[k]), "the sweep")
    out(f"# {len(kernels)} sweeps of {Path(spec).name} ({', '.join(methods)}), "
        f"one worker each, at once; tables in {directory}")
    return result


def design_rows(instances, methods, options, spec=SPEC):
    """Rows like a sweep's (``instance``, ``method``, ``J``, ``gamma``,
    ``lower_bound``, ``seconds``, ``error``) of ``methods`` on ``instances``
    of ``spec``, each designed alone (what a child of :func:`run_designs`
    computes)."""
    from h2lmi import design
    from h2lmi.batch.spec import load_spec
    from h2lmi.errors import H2LMIError

    sp = load_spec(spec)
    rows = []
    for i in instances:
        p = sp.instance_at(i).problem
        for m in methods:
            t0 = time.perf_counter()
            row = {"instance": i, "method": m, "J": math.nan, "gamma": math.nan,
                   "lower_bound": math.nan, "error": ""}
            try:
                r = design(p, m, **options.get(m, {}))
                row.update(J=float(r.J), gamma=float(r.gamma),
                           lower_bound=float(r.lower_bound or math.nan))
            except H2LMIError as exc:
                row["error"] = str(exc)
            row["seconds"] = time.perf_counter() - t0
            rows.append(row)
    return rows


def run_designs(kernels, methods, instances, options, spec=SPEC, out=print,
                directory=None):
    """One child per kernel, all at once, each running :func:`design_rows`
    (their rows in ``directory``, default a new temporary one). Returns
    ``{kernel: (rows, wall seconds)}``."""
    directory = Path(directory or tempfile.mkdtemp(prefix="kernel_spread_"))
    directory.mkdir(parents=True, exist_ok=True)
    paths = {k: directory / f"{k}.json" for k in kernels}
    cmds = {k: [sys.executable, "-m", "benchmarks.kernel_spread", "--child",
                str(paths[k]), "--methods", *methods,
                "--instances", *map(str, instances),
                "--options", json.dumps(options), "--spec", str(spec)]
            for k in kernels}
    result = _children(cmds, lambda k: json.loads(paths[k].read_text()),
                       "the child")
    out(f"# {len(instances)} instances of {Path(spec).name} designed alone "
        f"({', '.join(methods)}; options {json.dumps(options)}), one child per "
        f"kernel, at once")
    return result


def _rel(a, b):
    if not (math.isfinite(a) and math.isfinite(b)) or a == 0:
        return math.nan
    return b / a - 1


def spread(rows_a, rows_b, methods):
    """Per method: the focus number of table b relative to table a."""
    a = {row_key(r): r for r in rows_a}
    b = {row_key(r): r for r in rows_b}
    summary = {}
    for m in methods:
        col = FOCUS.get(m, "gamma")
        keys = sorted(k for k in a.keys() & b.keys() if k[1] == m)
        rel = [_rel(a[k][col], b[k][col]) for k in keys]
        finite = [x for x in rel if math.isfinite(x)]
        both_nan = sum(1 for k in keys
                       if math.isnan(a[k][col]) and math.isnan(b[k][col]))
        row = {"method": m, "column": col, "instances": len(keys),
               "compared": len(finite), "both_missing": both_nan,
               "identical": sum(1 for x in finite if x == 0)}
        for t in TOLERANCES:
            row[f"within_{t:g}"] = sum(1 for x in finite if abs(x) <= t)
        row["max_rise"] = max(finite, default=math.nan)
        row["max_fall"] = min(finite, default=math.nan)
        row["median_ratio"] = (statistics.median(1 + x for x in finite)
                               if finite else math.nan)
        worst = sorted(zip(keys, rel), key=lambda kx: -abs(kx[1])
                       if math.isfinite(kx[1]) else 0)[:5]
        row["worst"] = [[k[0], x] for k, x in worst if math.isfinite(x) and x]
        summary[m] = row
    return summary


def medians(rows, methods):
    """Per method: median J / lower bound, gamma / lower bound, and the
    method seconds summed."""
    res = {}
    for m in methods:
        mine = [r for r in rows if r["method"] == m]
        jl = [r["J"] / r["lower_bound"] for r in mine
              if math.isfinite(r["J"]) and r["lower_bound"] > 0]
        gl = [r["gamma"] / r["lower_bound"] for r in mine
              if math.isfinite(r["gamma"]) and r["lower_bound"] > 0]
        res[m] = {"J_over_lb": statistics.median(jl) if jl else math.nan,
                  "gamma_over_lb": statistics.median(gl) if gl else math.nan,
                  "seconds": sum(r["seconds"] for r in mine
                                 if math.isfinite(r["seconds"])),
                  "errors": sum(1 for r in mine if r["error"])}
    return res


def _report(name, s, out):
    n = s["compared"]
    cells = "  ".join(f"{s[f'within_{t:g}']:>4}/{n}" for t in TOLERANCES)
    out(f"{name:<34} {s['method']:<10} {s['column']:<6} {cells}  "
        f"{s['max_rise']:+.2e} {s['max_fall']:+.2e}  {s['median_ratio'] - 1:+.1e}"
        + (f"  (missing in both: {s['both_missing']})" if s["both_missing"] else ""))
    if s["worst"]:
        out(" " * 35 + "largest: " + ", ".join(
            f"{i} {x:+.2e}" for i, x in s["worst"]))


def run(kernels=("native", "Prescott"), methods=None, limit=None, reference=None,
        directory=None, spec=SPEC, out=print, instances=None, options=None):
    """Sweep per kernel, then compare (``methods``: default the spec's own,
    in its order, so that descent starts from the same designs as in the
    checked-in table). Returns the summary document."""
    if methods is None:
        methods = tomllib.loads(Path(spec).read_text())["sweep"]["methods"]
    if instances is None:
        tables = run_sweeps(kernels, methods, limit, directory, spec, out)
    else:
        tables = run_designs(kernels, methods, instances, options or {}, spec, out,
                             directory)
    head = "  ".join(f"{'<=' + format(t, 'g'):>{len(str(limit or 200)) * 2 + 1}}"
                     for t in TOLERANCES)
    out(f"{'pair':<34} {'method':<10} {'number':<6} {head}  "
        f"{'max rise':>9} {'max fall':>9}  median-1")
    pairs = []
    base = kernels[0]
    for k in kernels[1:]:
        s = spread(tables[base][0], tables[k][0], methods)
        for m in methods:
            _report(f"{k} vs {base}", s[m], out)
        pairs.append({"a": base, "b": k, "spread": s})
    if reference is not None:
        ref = read_rows(reference)
        n = {r["instance"] for r in tables[kernels[0]][0]}
        ref = [r for r in ref if r["instance"] in n]
        for k in kernels:
            s = spread(ref, tables[k][0], methods)
            for m in methods:
                _report(f"{k} vs {Path(reference).name}", s[m], out)
            pairs.append({"a": str(reference), "b": k, "spread": s})
    out("")
    out(f"{'table':<34} {'method':<10} {'median J/LB':>12} {'median g/LB':>12} "
        f"{'seconds':>9} {'errors':>6}")
    meds = {}
    named = [(k, tables[k][0]) for k in kernels]
    if reference is not None:
        named.append((Path(reference).name, ref))
    for name, rows in named:
        meds[name] = medians(rows, methods)
        for m in methods:
            d = meds[name][m]
            out(f"{name:<34} {m:<10} {d['J_over_lb']:>12.6f} "
                f"{d['gamma_over_lb']:>12.6f} {d['seconds']:>9.1f} {d['errors']:>6}")
    return {"pairs": pairs, "medians": meds,
            "wall": {k: tables[k][1] for k in kernels}}


def main(argv=None):
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="examples:\n  python -m benchmarks.kernel_spread --limit 30\n"
               "  python -m benchmarks.kernel_spread --instances 9 10 23 --methods "
               "descent --options '{\"descent\": {\"precise\": true}}'\n"
               "  python -m benchmarks.kernel_spread --reference "
               "benchmarks/results/sweep_families.parquet "
               "--save benchmarks/results/kernel_spread",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kernels", nargs="+", default=["native", "Prescott"],
                    help="OpenBLAS core types; the first is the base "
                         "(default: native Prescott)")
    ap.add_argument("--methods", nargs="+",
                    help="default: the spec's (descent starts from the designs "
                         "of the methods before it)")
    ap.add_argument("--limit", type=int, help="only the first N instances")
    ap.add_argument("--reference", help="a checked-in sweep table to compare with")
    ap.add_argument("--keep", metavar="DIR", help="write the sweep tables here")
    ap.add_argument("--spec", default=str(SPEC))
    ap.add_argument("--instances", nargs="+", type=int,
                    help="design these instances alone instead of sweeping")
    ap.add_argument("--options", default="{}",
                    help="with --instances: JSON {method: {option: value}}")
    ap.add_argument("--child", metavar="OUT", help=argparse.SUPPRESS)
    ap.add_argument("--save", metavar="STEM")
    a = ap.parse_args(argv)
    options = json.loads(a.options)
    if a.child:
        rows = design_rows(a.instances, a.methods, options, a.spec)
        Path(a.child).write_text(json.dumps(rows))
        return 0
    if a.instances is not None and not a.methods:
        ap.error("--instances needs --methods")
    rec = Recorder(a.save)
    doc = run(a.kernels, a.methods, a.limit, a.reference, a.keep, a.spec, out=rec,
              instances=a.instances, options=options)
    rec.save(**doc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
