"""Text output of the command line: matrices, results, JSON."""

from __future__ import annotations

import numpy as np

from .._environment import environment
from .._json import dumps
from ..model.io import BUILTIN_PROBLEMS

__all__ = ["fmt_matrix", "describe", "exactness", "print_result", "label",
           "print_json", "STATUS_TEXT"]


def fmt_matrix(X, indent):
    """Rows of ``X`` with 6 significant digits, decimal points aligned in
    each column."""
    X = np.atleast_2d(np.asarray(X, float))
    cells = [[f"{v:.6g}" for v in r] for r in X]
    split = [[c.partition(".") if "." in c else (c, "", "") for c in r]
             for r in cells]
    cols = range(X.shape[1])
    wl = [max(len(r[j][0]) for r in split) for j in cols]
    wr = [max(len(r[j][1] + r[j][2]) for r in split) for j in cols]
    rows = ["[" + "  ".join((a.rjust(wl[j]) + b + c).ljust(wl[j] + wr[j])
                            for j, (a, b, c) in enumerate(r)) + "]"
            for r in split]
    return ("\n" + " " * indent).join(rows)


def describe(problem, label):
    if problem.kind == "homogeneous":
        a = problem.agent
        return (f"{label} (homogeneous, M = {problem.n_followers} followers, "
                f"n = {a.n}, m = {a.m}, r = {a.r}, p = {a.p})")
    dims = sorted({f.n for f in problem.followers})
    n_i = (f"n_i = {dims[0]}" if len(dims) == 1 else
           f"n_i in {{{', '.join(map(str, dims))}}}")
    return (f"{label} (heterogeneous, M = {problem.n_followers} followers, "
            f"{n_i}, leader dimension {problem.leader.dim})")


STATUS_TEXT = {
    "certified": "certified: a valid theorem, re-verified in floating point",
    "claimed": "claimed: the paper's Theorem 7/8 reduction, not valid in "
               "general (docs/theory.md s. 3); holds here",
    "violated": "VIOLATED: the exact J exceeds the paper's claimed bound",
}


def exactness(cost):
    """How exact a J is, in words (``H2Cost.rel_error``)."""
    if cost.exact:
        return f"exact: estimated relative error {cost.rel_error:.0e}"
    return "python-control's full-system value; its accuracy is not estimated"


def print_result(res, label, out, lower_bound_note=""):
    p = lambda k, v: print(f"{k:<10}{v}", file=out)  # noqa: E731
    p("problem", label)
    p("method", res.method)
    p("gamma", f"{res.gamma:.6g}   ({STATUS_TEXT[res.status]})")
    for name, val in res.design.bounds.items():
        if val != res.gamma:
            p("", f"{name} bound: {val:.6g}")
    if res.stable:
        p("J", f"{res.J:.6g}   ({exactness(res.cost)}; ||T||_H2 = "
               f"{res.h2_norm:.6g})")
    else:
        p("J", f"inf   (closed loop not internally stable: {res.cost.detail})")
    if res.kind == "homogeneous":
        p("F", fmt_matrix(res.F, 10))
        p("G", fmt_matrix(res.G, 10))
    else:
        for i, (F, G) in enumerate(zip(res.F, res.G)):
            p(f"F_{i + 1}", fmt_matrix(F, 10))
            p(f"G_{i + 1}", fmt_matrix(G, 10))
    data = res.design.data
    if "lmi_steps" in data:
        p("lmi", f"{data['lmi_steps']} verified LMI steps in "
                 f"{data['iterations']} alternations; {data['stop_reason']}")
    if res.lower_bound is not None:
        p("", f"J / lower bound = {res.ratio_to_lower_bound:.6g}   (lower bound "
              f"{res.lower_bound:.6g}: no protocol of this form does better)")
    else:
        p("", f"J / lower bound: - ({lower_bound_note or 'not computed'})")
    ncheck = len(res.design.certificate.checks)
    p("checks", f"{ncheck} floating-point checks passed")
    p("seconds", f"{res.seconds:.4f} design + {res.eval_seconds:.4f} exact "
                 f"evaluation")


def label(source):
    return source if source in BUILTIN_PROBLEMS else str(source)


def print_json(doc, out):
    """A ``--json`` document with the numerical environment it was computed
    in."""
    print(dumps({**doc, "environment": environment()}), file=out)

