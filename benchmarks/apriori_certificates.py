"""Mode-dependent (a-priori) certificates: how tight, how often, how fast.

Run ``python -m benchmarks.apriori_certificates families [--count 200]``,
``... robustness [--count 500]`` or ``... tree [--followers 1000000]``.

``families``
    The instances of ``benchmarks/specs/families.toml`` (the 200-instance
    families sweep). For each: method ``certified`` (default options), the
    lower bound, gamma / lower bound, gamma / J, the a-priori certificate
    of the ``riccati`` gains (reduction and automatic form) and the time.
    Every certified gamma is checked against python-control's full error
    system (``h2_cost(..., method="full")``); a gamma within 1e-6 of J is
    arbitrated in 40-digit arithmetic (``h2lmi.evaluate.reference.mp_cost``).
``robustness``
    The 500-instance suite of ``benchmarks.lmi_robustness`` (badly scaled,
    unstable agents, n up to 6, M up to 30) with method ``certified``:
    how many instances get a re-verified certificate, how many from the
    mode-dependent certificate and how many from the common-P fallback, and
    wrong numbers (gamma < J, J disagreeing with python-control).
``tree``
    ``h2lmi certify``'s path on a random recursive tree of ``--followers``
    followers with three leaders attached to 30 % of them (100,000 links
    each at 10^6 followers): the graph quantities (l_1, l_M, tr(L1^k),
    k <= 4; sparse, no dense M x M array) and the certificate of gains
    designed on the paper's 6-follower example, rescaled to the tree's
    spectrum by the Riccati recipe (``h2lmi.methods.riccati`` with the tree's
    ``l_1``, ``l_M``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from h2lmi import HomogeneousProblem, design, h2_cost, lower_bound
from h2lmi.errors import H2LMIError
from h2lmi.evaluate.apriori import Spectrum, a_priori_certificate
from h2lmi.evaluate.reference import mp_cost
from h2lmi.model.generate import random_graph

from .record import Recorder

SPEC = Path(__file__).parent / "specs" / "families.toml"
#: The checked-in sweep of the same spec (six methods): its lowest J per
#: instance says how close any design came to the lower bound.
SWEEP = Path(__file__).parent / "results" / "sweep_families.parquet"


def _percentile(xs, q):
    return float(np.percentile(np.asarray(xs, float), q)) if xs else float("nan")


def _not_below_J(problem, gamma, F, G):
    """(ok, J_full, J_mp): gamma >= J by python-control, 40 digits near ties."""
    full = h2_cost(problem, F, G, method="full").J
    ref = None
    if gamma < full * (1 + 1e-6):
        ref = mp_cost(problem, F, G, dps=40)
        return gamma >= ref, full, ref
    return True, full, ref


def _sweep_best_J(path=SWEEP):
    """Per instance, the lowest exact J of any method of the checked-in
    families sweep (``{}`` without pyarrow or the file)."""
    try:
        import pyarrow.parquet as pq
        d = pq.read_table(path, columns=["instance", "J"]).to_pydict()
    except (ImportError, OSError):
        return {}
    best = {}
    for i, J in zip(d["instance"], d["J"]):
        if J is not None and np.isfinite(J):
            best[i] = min(best.get(i, np.inf), J)
    return best


def families(count=200, out=print, progress=None):
    """Certified gamma against the lower bound on the families spec."""
    from h2lmi.batch.spec import load_spec
    spec = load_spec(SPEC)
    rows, wrong = [], []
    out("# method certified on benchmarks/specs/families.toml")
    out(f"{'inst':>4} {'n':>2} {'M':>3} {'family':<12} {'LB':>11} {'J/LB':>8} "
        f"{'gamma/LB':>9} {'gamma/J':>9} {'source':<9} {'deg':>3} {'s':>6} "
        f"{'riccati apri/J':>14}")
    for k in range(min(count, spec.instances)):
        if progress:
            progress(k, count)
        inst = spec.instance_at(k)
        p = inst.problem
        lb = lower_bound(p)
        t0 = time.perf_counter()
        try:
            r = design(p, "certified")
        except H2LMIError as exc:
            rows.append({"instance": k, "error": f"{type(exc).__name__}: {exc}"})
            out(f"{k:>4} error {type(exc).__name__}: {str(exc)[:60]}")
            continue
        sec = time.perf_counter() - t0
        ok, full, ref = _not_below_J(p, r.gamma, r.F, r.G)
        if not ok:
            wrong.append({"instance": k, "gamma": r.gamma, "J_full": full,
                          "J_mp40": ref})
        try:
            ric = design(p, "riccati")
            apri = a_priori_certificate(p, ric.F, ric.G)
        except H2LMIError:      # the recipe can fail its own re-verification
            ric = apri = None
        d = r.design.data
        row = {"instance": k, "n": p.agent.n, "M": p.graph.n_followers,
               "family": dict(inst.params).get("family"),
               "lower_bound": lb, "J": r.J, "gamma": r.gamma,
               "J_full": full, "J_mp40": ref, "seconds": sec,
               "source": d.get("source", "?"),
               "degree": d.get("a_priori", {}).get("degree"),
               "riccati_J": ric.J if ric else None,
               "riccati_a_priori": apri.gamma if apri and apri.certified else None}
        rows.append(row)
        ra = f"{apri.gamma / ric.J:.4f}" if apri and apri.certified else "-"
        out(f"{k:>4} {row['n']:>2} {row['M']:>3} {str(row['family']):<12} "
            f"{lb:>11.5g} {r.J / lb:>8.4f} {r.gamma / lb:>9.4f} "
            f"{r.gamma / r.J:>9.5f} {row['source']:<9} {str(row['degree']):>3} "
            f"{sec:>6.1f} {ra:>14}")
    good = [r for r in rows if "error" not in r]
    g_lb = [r["gamma"] / r["lower_bound"] for r in good]
    g_j = [r["gamma"] / r["J"] for r in good]
    j_lb = [r["J"] / r["lower_bound"] for r in good]
    secs = [r["seconds"] for r in good]
    best = _sweep_best_J()
    with_best = [r for r in good if r["instance"] in best]
    b_lb = [min(best[r["instance"]], r["J"]) / r["lower_bound"] for r in with_best]
    summary = {
        "instances": len(rows), "certified": len(good),
        "errors": len(rows) - len(good), "wrong_numbers": wrong,
        "gamma_over_lb_median": _percentile(g_lb, 50),
        "gamma_over_lb_p95": _percentile(g_lb, 95),
        "gamma_over_lb_max": max(g_lb) if g_lb else None,
        "J_over_lb_median": _percentile(j_lb, 50),
        "J_over_lb_p95": _percentile(j_lb, 95),
        "gamma_over_J_median": _percentile(g_j, 50),
        "gamma_over_J_p95": _percentile(g_j, 95),
        # the lowest J of the sweep's six methods and of this run
        "best_J_over_lb_p95": _percentile(b_lb, 95),
        "best_J_above_1_5_lb": sum(x > 1.5 for x in b_lb),
        "gamma_over_best_J_median": _percentile(
            [r["gamma"] / min(best[r["instance"]], r["J"]) for r in with_best], 50),
        "fallbacks": sum(r["source"] == "common-P" for r in good),
        "sources": {s: sum(r["source"] == s for r in good)
                    for s in sorted({r["source"] for r in good})},
        "seconds_median": _percentile(secs, 50),
        "seconds_max": max(secs) if secs else None,
        "riccati_a_priori_over_J_median": _percentile(
            [r["riccati_a_priori"] / r["riccati_J"] for r in good
             if r["riccati_a_priori"] is not None], 50)}
    out(f"# {len(good)} of {len(rows)} certified; gamma/LB median "
        f"{summary['gamma_over_lb_median']:.4f}, p95 {summary['gamma_over_lb_p95']:.4f}"
        f", max {summary['gamma_over_lb_max']:.4g}; J/LB median "
        f"{summary['J_over_lb_median']:.4f}, p95 {summary['J_over_lb_p95']:.4f}; "
        f"gamma/J median {summary['gamma_over_J_median']:.5f}, p95 "
        f"{summary['gamma_over_J_p95']:.4f}; common-P fallbacks "
        f"{summary['fallbacks']}; gamma below J: {len(wrong)}; "
        f"median {summary['seconds_median']:.1f} s, max {summary['seconds_max']:.1f} s")
    if with_best:
        out(f"# lowest J of any method (the checked-in sweep and this run) / LB: "
            f"p95 {summary['best_J_over_lb_p95']:.4f}, above 1.5 on "
            f"{summary['best_J_above_1_5_lb']} of {len(with_best)}; gamma / that J "
            f"median {summary['gamma_over_best_J_median']:.5f}")
    return {"rows": rows, "summary": summary}


def robustness(count=500, seed=0, out=print, progress=None):
    """Method ``certified`` on the LMI robustness suite (instances ``seed``
    to ``seed + count - 1``)."""
    from .lmi_robustness import run
    s = run(count, seed, methods=("certified",), out=out, progress=progress)
    return {"summary": s}


def tree(followers=1_000_000, leaders=3, share=0.3, degree=3, seed=0, exact=False,
         agent=None, out=print):
    """``certify``'s path on a huge sparse tree; returns timings."""
    from h2lmi.model.io import builtin_problem
    links = max(1, int(round(share * followers / leaders)))
    t0 = time.perf_counter()
    g = random_graph(seed, followers=followers, leaders=leaders, family="tree",
                     extra_edges=0.0, leader_links=(links, links))
    t_build = time.perf_counter() - t0
    ag = agent or builtin_problem("paper-homogeneous").agent
    t0 = time.perf_counter()
    spec = Spectrum.of(g, eigenvalues=False)
    t_graph = time.perf_counter() - t0
    p = HomogeneousProblem(ag, g)
    # gains: the Riccati recipe at this graph's l_1, l_M (Theorem 8)
    from h2lmi.linalg.are import solve_care, solve_fare
    from h2lmi.methods.riccati import cp_star, theorem8_gains
    l1, lM = spec.lambda_min, spec.lambda_max
    c = cp_star(l1, lM)
    r_p = 2 * c * l1 - c**2 * l1**4
    I = np.eye(ag.n)
    P = solve_care(ag.A, ag.B, lM**4 * ag.C2.T @ ag.C2 + 1e-3 * I, ag.R2 / r_p).X
    Q = solve_fare(ag.A, ag.C1, ag.E @ ag.E.T / l1**2 + 1e-3 * I, ag.R1).X
    F, G = theorem8_gains(ag, P, Q, c)
    t0 = time.perf_counter()
    cert = a_priori_certificate(p, F, G, degree=degree, graphs=[spec])
    t_cert = time.perf_counter() - t0
    J = None
    if exact:
        J = h2_cost(p, F, G).J
    res = {"J": J, "followers": followers, "leaders": leaders,
           "links_per_leader": links,
           "nnz_L1": int(g.L1.nnz), "build_s": t_build, "graph_s": t_graph,
           "certificate_s": t_cert, "total_s": t_graph + t_cert,
           "lambda_min": l1, "lambda_max": lM, "status": cert.status,
           "degree": cert.degree, "a_priori_gamma": cert.gamma,
           "moments": list(spec.moments), "enclosure": spec.enclosure}
    out(f"# certify on a random tree, {followers} followers, {leaders} leaders x "
        f"{links} links; nnz(L1) = {res['nnz_L1']}")
    out(f"build {t_build:.1f} s; l_1, l_M, moments {t_graph:.1f} s; certificate "
        f"{t_cert:.1f} s; total (without building) {res['total_s']:.1f} s")
    out(f"l_1 >= {l1:.6g}, l_M <= {lM:.6g} ({spec.enclosure}); status "
        f"{cert.status}, degree {cert.degree}, a-priori gamma {cert.gamma:.6g}")
    if J is not None:
        out(f"exact J (all eigenvalues) {J:.6g}; gamma / J = {cert.gamma / J:.6g}")
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    f = sub.add_parser("families")
    f.add_argument("--count", type=int, default=200)
    r = sub.add_parser("robustness")
    r.add_argument("--count", type=int, default=500)
    r.add_argument("--seed", type=int, default=0, help="first instance")
    t = sub.add_parser("tree")
    t.add_argument("--followers", type=int, default=1_000_000)
    t.add_argument("--exact", action="store_true",
                   help="also the exact J (all eigenvalues: M <= 10^4)")
    for s in (f, r, t):
        s.add_argument("--save", help="write STEM.txt and STEM.json")
    args = ap.parse_args(argv)
    rec = Recorder(args.save) if args.save else None
    out = rec if rec else print

    def progress(i, n):
        if sys.stderr.isatty():
            print(f"\r{i}/{n}", end="", file=sys.stderr, flush=True)
    if args.what == "families":
        res = families(args.count, out=out, progress=progress)
    elif args.what == "robustness":
        res = robustness(args.count, args.seed, out=out, progress=progress)
    else:
        res = tree(args.followers, exact=args.exact, out=out)
    if rec:
        rec.save(**res) if "rows" in res else rec.save(result=res)
    return res


if __name__ == "__main__":
    main()
