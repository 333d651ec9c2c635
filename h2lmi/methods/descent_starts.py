"""Starting gains of ``descent``: Riccati gains and their coupling scalings,
and LQG gains of random weights (docs/theory.md section 2: each stabilizes
the modes with large enough eigenvalues)."""

from __future__ import annotations

import numpy as np

from .._validation import positive_int
from ..errors import H2LMIError
from ..evaluate.optimal import agent_optimum
from ..linalg.are import control_gain, observer_gain, solve_care, solve_fare

__all__ = ["riccati_starts", "random_lqg_starts"]


def riccati_starts(problem, count=4, span=(1.0, 1.0)):
    """The Riccati-based starting gains ``F = -R2^{-1} B^T P0 / l``,
    ``G = -Q0 C1^T R1^{-1}`` (``count`` values of ``l`` geometrically from
    ``span[0] l_1`` to ``span[1] l_M``, and ``sqrt(mean l_i^2)``) as
    ``(name, F, G)``; none when the single-agent Riccati equations have no
    stabilizing solution."""
    gr = problem.graph
    try:
        opt = agent_optimum(problem.agent)
    except H2LMIError:
        return []
    lam = np.asarray(gr.eigenvalues)
    ells = sorted(set(np.geomspace(span[0] * gr.lambda_min, span[1] * gr.lambda_max,
                                   count).tolist()
                      + [float(np.sqrt(np.mean(lam**2)))]))
    return [(f"are/l={ell:.4g}", opt.F / ell, opt.G) for ell in ells]


def random_lqg_starts(problem, count, seed=0):
    """``count`` starting gain pairs that depend on no design: LQG gains of
    random weights, for a wider search than the designs' neighbourhoods.

    Draw ``k``: ``F = -(s_r R2)^{-1} B^T P / l`` with ``P`` the stabilizing
    solution of the control Riccati equation with state weight ``C2^T C2 +
    s_w W W^T`` and input weight ``s_r R2``, and ``G = -Q C1^T (s_q R1)^{-1}``
    with ``Q`` that of the filter Riccati equation with ``E E^T + s_v V V^T``
    and ``s_q R1``; ``W``, ``V`` standard normal ``n x n``, the four scales
    log-uniform in ``[1e-2, 1e2]``, ``l`` log-uniform in ``[l_1, l_M]``. Draws
    whose Riccati equations have no stabilizing solution are left out, so
    fewer than ``count`` pairs may come back. On the families instances
    whose best design is far from the lower bound, most such starts end at
    the best minimum known and a few at lower ones than the designs' starts
    reach (benchmarks/README.md, "Many starts on the hard families
    instances").

    Parameters
    ----------
    problem : HomogeneousProblem
    count : int
        Number of draws (>= 0).
    seed : int
        Seed of the draws (>= 0): the same seed, the same starts.

    Returns
    -------
    list of (str, ndarray, ndarray)
        ``("random k", F, G)``.
    """
    count = positive_int("random_starts", count, minimum=0)
    seed = positive_int("seed", seed, minimum=0)
    ag = problem.agent
    rng = np.random.default_rng(seed)
    lam = np.asarray(problem.graph.eigenvalues, dtype=float)
    lo, hi = np.log(lam.min()), np.log(lam.max())
    out = []
    for k in range(count):
        W = rng.standard_normal((ag.n, ag.n))
        V = rng.standard_normal((ag.n, ag.n))
        sw, sv, sr, sq = 10.0 ** rng.uniform(-2, 2, 4)
        ell = float(np.exp(rng.uniform(lo, hi)))
        try:
            P = solve_care(ag.A, ag.B, ag.C2.T @ ag.C2 + sw * W @ W.T, sr * ag.R2,
                           name="random start: P").X
            Q = solve_fare(ag.A, ag.C1, ag.E @ ag.E.T + sv * V @ V.T, sq * ag.R1,
                           name="random start: Q").X
        except H2LMIError:
            continue
        out.append((f"random {k}", control_gain(ag.B, sr * ag.R2, P) / ell,
                    observer_gain(ag.C1, sq * ag.R1, Q)))
    return out
