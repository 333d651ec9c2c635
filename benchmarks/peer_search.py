"""Search the peers' natural parameter choices for the paper's printed norms.

The paper prints ||T|| = 32.9022 for the protocol of Li & Duan (homogeneous
example) and 15.1388 for Qin et al. (heterogeneous example) without stating
the gains used. Run ``python -m benchmarks.peer_search`` for the closest
values over a grid of natural choices: LQR / Riccati weights in
{I, C2^T C2 + 1e-6 I, 10 I, 0.1 I} (observer: {I, E E^T + 1e-6 I, 10 I,
0.1 I}) and, for Li & Duan, the coupling c in {1/(2 l_1), 1/l_1, 2/l_1, 1,
1/l_M, 5/l_1}.
"""

from __future__ import annotations

import argparse

import numpy as np

from h2lmi import builtin_problem, design
from h2lmi.errors import H2LMIError

TARGETS = {"li2017": 32.9022, "qin2018": 15.1388}


def _weights(which):
    if which == "control":
        return {"I": None, "C2'C2": lambda a: a.C2.T @ a.C2 + 1e-6 * np.eye(a.n),
                "10 I": 10.0, "0.1 I": 0.1}
    return {"I": None, "EE'": lambda a: a.E @ a.E.T + 1e-6 * np.eye(a.n),
            "10 I": 10.0, "0.1 I": 0.1}


def _search(problem, method, grid):
    rows = []
    for label, kw in grid:
        try:
            rows.append((design(problem, method, **kw).h2_norm, label))
        except H2LMIError as exc:
            rows.append((np.inf, f"{label}: {exc}"))
    return rows


def search_li2017():
    p = builtin_problem("paper-homogeneous")
    l1, lM = p.graph.lambda_min, p.graph.lambda_max
    cs = {"1/(2 l1)": 0.5 / l1, "1/l1": 1 / l1, "2/l1": 2 / l1, "1": 1.0,
          "1/lM": 1 / lM, "5/l1": 5 / l1}
    grid = [(f"Q_K = {kq}, Q_L = {lq}, c = {cn}", {"c": c, "Q_K": QK, "Q_L": QL})
            for kq, QK in _weights("control").items()
            for lq, QL in _weights("observer").items() for cn, c in cs.items()]
    return _search(p, "li2017", grid)


def search_qin2018():
    p = builtin_problem("paper-heterogeneous")
    grid = [(f"Q = {kq}, W = {lq}", {"Q": Q, "W": W})
            for kq, Q in _weights("control").items()
            for lq, W in _weights("observer").items()]
    return _search(p, "qin2018", grid)


def run(top=5, out=print):
    """Print the closest choices; returns {peer: [(norm, choice), ...]}."""
    res = {}
    for peer, fn in (("li2017", search_li2017), ("qin2018", search_qin2018)):
        rows = sorted(fn(), key=lambda r: abs(r[0] - TARGETS[peer]))
        res[peer] = rows
        defaults = [r for r in rows if r[1].startswith(("Q_K = I, Q_L = I, c = 1/l1",
                                                        "Q = I, W = I"))]
        out(f"{peer}: printed {TARGETS[peer]}; defaults give {defaults[0][0]:.4f}; "
            f"closest of {len(rows)} choices:")
        for norm, choice in rows[:top]:
            out(f"  {norm:10.4f}  ({choice})")
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--top", type=int, default=5)
    run(ap.parse_args(argv).top)


if __name__ == "__main__":
    main()
