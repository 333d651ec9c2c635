"""Figures of the saved benchmark runs in ``benchmarks/results``.

Run ``python -m benchmarks.plots [--results benchmarks/results]`` after the
benchmarks were run with ``--save benchmarks/results/NAME``; writes
``NAME.png`` next to each ``NAME.json`` it knows.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from matplotlib.figure import Figure


def _load(results, name):
    p = Path(results) / f"{name}.json"
    return json.loads(p.read_text()) if p.exists() else None


def _loglog(ax, x, y, label, **kw):
    pts = [(a, b) for a, b in zip(x, y) if a is not None and b is not None]
    if pts:
        ax.loglog(*zip(*pts), marker="o", label=label, **kw)


def exact_h2(doc, path):
    fig = Figure(figsize=(10, 4), layout="constrained")
    a1, a2 = fig.subplots(1, 2)
    ho = doc["homogeneous"]
    M = [r["M"] for r in ho]
    _loglog(a1, M, [r["structured_s"] for r in ho], "structured (modes)")
    _loglog(a1, M, [r["eig_s"] for r in ho], "eigenvalues of L1")
    _loglog(a1, M, [r.get("full_s") for r in ho], "python-control full system")
    a1.set(xlabel="followers M", ylabel="seconds",
           title="exact H2, homogeneous (n = 3)")
    a1.legend(fontsize=8)
    he = doc.get("heterogeneous") or []
    if he:
        M = [r["M"] for r in he]
        _loglog(a2, M, [r["structured_s"] for r in he], "per follower")
        _loglog(a2, M, [r.get("full_s") for r in he], "python-control full system")
        _loglog(a2, M, [r["build_s"] for r in he], "problem construction")
        a2.set(xlabel="followers M", ylabel="seconds",
               title="exact H2, heterogeneous (sparse L1)")
        a2.legend(fontsize=8)
    fig.savefig(path, dpi=120)


def graph_bounds(doc, path):
    fig = Figure(figsize=(6, 4.2), layout="constrained")
    ax = fig.subplots()
    rows = doc["rows"]
    for fam in dict.fromkeys(r["family"] for r in rows):
        rs = [r for r in rows if r["family"] == fam]
        _loglog(ax, [r["M"] for r in rs], [r["total_s"] for r in rs], fam)
    ax.axhline(30, color="k", ls="--", lw=0.8, label="target 30 s")
    ax.set(xlabel="followers M", ylabel="seconds (l_1, l_M, tr L1^2, tr L1^4)",
           title="bound quantities on sparse graphs")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)


def lmi_scaling(doc, path):
    fig = Figure(figsize=(10, 4), layout="constrained")
    a1, a2 = fig.subplots(1, 2)
    dims = doc["dims"]
    methods = [k for k in dims[0] if k not in ("n", "solves")
               and not k.endswith(("_designs", "_steps"))]
    for m in methods:
        a1.semilogy([r["n"] for r in dims], [r[m] for r in dims], marker="o", label=m)
    a1.axhline(0.1, color="k", ls="--", lw=0.8, label="target 0.1 s")
    a1.set(xlabel="state dimension n", ylabel="design seconds (median)",
           title="LMI design time vs n (M = 8)")
    a1.legend(fontsize=8)
    sizes = doc["sizes"]
    for m in methods:
        _loglog(a2, [r["M"] for r in sizes], [r.get(m + "_per_solve") for r in sizes],
                f"{m}: one solve")
    a2.set(xlabel="followers M", ylabel="seconds", title="per conic solve vs M (n = 3)")
    a2.legend(fontsize=8)
    fig.savefig(path, dpi=120)


PLOTS = {"exact_h2": exact_h2, "graph_bounds": graph_bounds,
         "lmi_scaling": lmi_scaling}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default=str(Path(__file__).parent / "results"))
    args = ap.parse_args(argv)
    for name, fn in PLOTS.items():
        doc = _load(args.results, name)
        if doc is not None:
            out = Path(args.results) / f"{name}.png"
            fn(doc, out)
            print(f"wrote {out}")


if __name__ == "__main__":
    main()
