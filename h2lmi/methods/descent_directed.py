"""Method ``descent`` on a directed follower graph (homogeneous problems).

A directed graph has no independent modes. BFGS (:func:`h2lmi.methods.bfgs.bfgs`)
runs on the exact ``J(F, G)`` and its Levine-Athans gradient, through the
structured Schur-form solves of
:func:`h2lmi.evaluate.directed.directed_cost_and_gradient` above
:data:`DENSE_STATES` states and below from the two dense Gramians of the
full error system (:func:`full_cost_and_gradient`; compact_containment_dynamic)

    A_o = [[I (x) A, I (x) B F], [-L1 (x) G C1, I (x) (A + G C1) + L1 (x) B F]]
    E_o = [L1 (x) E; -L1^2 (x) G D1],    C_o = [I (x) C2, I (x) D2 F],

``dJ = <2 Y X, dA_o> + <2 Y E_o, dE_o> + <2 C_o X, dC_o>``, which is also
the independent check of the structured gradient (tests/test_directed.py). Starts: the
directed Riccati recipe's gains and their coupling gain scaled by ``1/2, 2,
4`` (plus ``initial`` designs); ``gamma`` is the full-system a-posteriori
certificate, which bounds the size
(:data:`h2lmi.evaluate.posteriori.DIRECTED_STATES_LIMIT`), and the result
is never above the best start (the start itself is a candidate).
"""

from __future__ import annotations

import time

import numpy as np

from .._validation import positive_int, positive_scalar
from ..errors import CertificateError, NumericalError
from ..evaluate.directed import directed_schur
from ..evaluate.gradient import validated_cost_and_gradient
from ..evaluate.posteriori import DIRECTED_STATES_LIMIT, a_posteriori_certificate
from .bfgs import bfgs
from .details import DescentDetails
from .result import Design
from .riccati import directed_riccati_gains

__all__ = ["descent_directed"]


def _best_certified(problem, runs, unpack, rel_gap):
    """The lowest run whose full-system certificate verifies:
    ``(start, run, certificate, skipped runs)``."""
    skipped = []
    for name, res in sorted(runs, key=lambda nr: nr[1]["f"]):
        try:
            post = a_posteriori_certificate(problem, *unpack(res["x"]),
                                            rel_gap=rel_gap)
            return name, res, post, skipped
        except CertificateError as exc:
            skipped.append({"start": name, "J": res["f"], "error": str(exc)})
    raise CertificateError("descent: no run's a-posteriori certificate verifies "
                           "on this directed graph")


def _starts(problem):
    F, G, *_ = directed_riccati_gains(problem)
    return [("riccati", F, G)] + [(f"riccati/c x {s:g}", s * F, G)
                                  for s in (0.5, 2.0, 4.0)]


#: Default gain cap on directed graphs: on paper-directed the descent ends
#: lower with it than with 1e4, and the structured J of its designs needs
#: refinement less often (its parts cancel at high gains; tests/test_directed.py).
GAIN_CAP = 1e3
#: Full error systems up to this many states are evaluated densely, larger
#: ones by the structured solves, which are faster from about there on
#: (benchmarks/directed_h2.py, gradient rows).
DENSE_STATES = 120


def descent_directed(problem, *, initial=None, gain_cap=GAIN_CAP, maxiter=500,
                     rel_gap=1e-7):
    """Method ``descent`` for a directed follower graph (module docstring).

    Parameters
    ----------
    problem : HomogeneousProblem
        With a directed graph of at most ``DIRECTED_STATES_LIMIT / (2 n)``
        followers.
    initial : sequence of (name, F, G), optional
        More starting gains (a comparison's designs).
    gain_cap : float
        Bound on ``||F||_F`` and ``||G||_F`` (default :data:`GAIN_CAP`).
    maxiter : int
        BFGS iterations per start.
    rel_gap : float
        Target gap of the a-posteriori certificate.

    Returns
    -------
    Design
        As the undirected ``descent`` (``DescentDetails``; no lower bound).
    """
    gain_cap = positive_scalar("gain_cap", gain_cap)
    maxiter = positive_int("maxiter", maxiter, minimum=0)
    rel_gap = positive_scalar("rel_gap", rel_gap, upper=1.0)
    ag = problem.agent
    states = 2 * problem.graph.n_followers * ag.n
    if states > DIRECTED_STATES_LIMIT:
        raise NumericalError(f"descent on a directed graph is certified on the "
                             f"full error system, here {states} states (limit "
                             f"{DIRECTED_STATES_LIMIT})")
    t0 = time.perf_counter()
    split = ag.m * ag.n

    def unpack(x):
        return x[:split].reshape(ag.m, ag.n), x[split:].reshape(ag.n, ag.r)

    method = "full" if states <= DENSE_STATES else "directed"
    schur = None if method == "full" else directed_schur(problem.graph)

    def fg(x):
        J, dF, dG = validated_cost_and_gradient(problem, *unpack(x), method=method,
                                                schur=schur)
        if not np.isfinite(J):
            return np.inf, None
        return J, np.concatenate([dF.ravel(), dG.ravel()])

    def norms(x):
        F, G = unpack(x)
        return (np.linalg.norm(F), np.linalg.norm(G))

    runs = []
    for name, F0, G0 in _starts(problem) + list(initial or ()):
        F0, G0 = np.asarray(F0, float), np.asarray(G0, float)
        x0 = np.concatenate([F0.ravel(), G0.ravel()])
        if max(norms(x0)) > gain_cap or not np.isfinite(fg(x0)[0]):
            continue
        runs.append((name, bfgs(fg, x0, cap=gain_cap, norms=norms, maxiter=maxiter)))
    if not runs:
        raise NumericalError("descent: no stabilizing start on this directed graph")
    name, res, post, skipped = _best_certified(problem, runs, unpack, rel_gap)
    F, G = unpack(res["x"])
    summary = tuple({"start": n, "J_start": r["history"][0], "J": r["f"],
                     "iterations": r["iterations"], "stop_reason": r["stop_reason"]}
                    for n, r in runs)
    cap_active = bool(res["cap_hit"] or max(norms(res["x"])) >= 0.999 * gain_cap)
    return Design(
        "descent", "homogeneous", F, G, post.gamma, "certified", post.certificate,
        {"a_posteriori": post.gamma},
        DescentDetails(res["iterations"], tuple(res["history"]), res["stop_reason"],
                       name, summary, cap_active, gain_cap,
                       float(np.linalg.norm(res["g"])), None, post.rel_gap,
                       tuple(skipped), time.perf_counter() - t0))
