"""Floating-point re-verification of the inequalities behind every bound.

Each function rebuilds an *original* (non-Schur) matrix inequality from the
returned numbers and checks it with :func:`strictness_margin`, so a bound is
only reported as verified when the matrices a method returned satisfy the
theorem's hypotheses in floating point -- whatever a solver said about them.

Bound formulas (docs/theory.md sections 2-4) live here too, so every method
recomputes its ``gamma`` from its returned ``P`` and ``Q`` the same way.
"""

from __future__ import annotations

import numpy as np

from ..errors import CertificateError
from ..linalg.checks import (
    Certificate,
    check_hurwitz,
    check_negative_definite,
    check_positive_definite,
)
from ..model.graph import DENSE_EIG_LIMIT

__all__ = [
    "MARGIN_FACTOR", "strictness_margin", "inequality_check",
    "mode_eigenvalues", "check_filter", "check_theorem8_P", "check_modes",
    "theorem8_checks", "common_P_checks",
    "check_lemma1", "trace_bound", "lemma1_weights", "paper_weights",
    "valid_weights", "lemma1_trace", "paper_bound", "valid_bound", "require",
]

#: Strict inequalities are verified as ``lambda_max < -margin`` with
#: ``margin = MARGIN_FACTOR * n * eps * scale`` and ``scale`` the sum of the
#: 2-norms of the terms of the inequality: a hundred times the rounding error
#: of forming the sum and of the symmetric eigensolver (about ``n eps scale``).
MARGIN_FACTOR = 100.0


def strictness_margin(terms):
    """The margin used to verify ``sum(terms) < 0`` (see :data:`MARGIN_FACTOR`)."""
    n = terms[0].shape[0]
    scale = sum(np.linalg.norm(t, 2) for t in terms)
    return MARGIN_FACTOR * n * np.finfo(float).eps * scale


def inequality_check(name, terms):
    """Check ``sum(terms) < 0`` with the margin of :func:`strictness_margin`."""
    return check_negative_definite(name, sum(terms),
                                   margin=strictness_margin(terms))


def mode_eigenvalues(graph):
    """The ``l_i`` at which mode inequalities are checked.

    All eigenvalues of ``L1`` for graphs up to ``DENSE_EIG_LIMIT`` followers;
    for larger graphs only ``l_1`` and ``l_M``, which suffices because every
    mode inequality used here is matrix-convex in ``l`` (docs/theory.md section 5).
    """
    if graph.n_followers <= DENSE_EIG_LIMIT:
        return np.asarray(graph.eigenvalues)
    return np.array([graph.lambda_min, graph.lambda_max])


def _R1inv(agent):
    return np.linalg.inv(agent.R1)


def check_filter(agent, Q, *, E_scale=1.0, name="filter inequality"):
    """``A Q + Q A^T - Q C1^T R1^{-1} C1 Q + E_scale^2 E E^T < 0`` and ``Q > 0``."""
    A, C1, E = agent.A, agent.C1, agent.E
    return [check_positive_definite(f"{name}: Q > 0", Q),
            inequality_check(name, [A @ Q, Q @ A.T,
                                    -Q @ C1.T @ np.linalg.solve(agent.R1, C1 @ Q),
                                    E_scale**2 * E @ E.T])]


def check_theorem8_P(agent, P, c_p, l1, lM, *, name="(thm8_p)"):
    """Theorem 8's inequality in ``P`` at the worse endpoint:
    ``A^T P + P A + max_l (c^2 l^4 - 2 c l) P B R2^{-1} B^T P + l_M^4 C2^T C2 < 0``."""
    A, B, C2 = agent.A, agent.B, agent.C2
    coef = max(c_p**2 * ell**4 - 2 * c_p * ell for ell in (l1, lM))
    PBRBP = P @ B @ np.linalg.solve(agent.R2, B.T @ P)
    return [check_positive_definite("P > 0", P),
            inequality_check(name, [A.T @ P, P @ A, coef * PBRBP,
                                    lM**4 * C2.T @ C2])]


def check_modes(agent, P, F, lams, *, reduction, name=None):
    """The mode inequalities with a common ``P``, worst over ``lams``.

    ``reduction="paper"`` (Lemma 9):
    ``(A + l B F)^T P + P (A + l B F) + l^4 (C2 + D2 F)^T (C2 + D2 F) < 0``;
    ``reduction="valid"`` (docs/theory.md section 2):
    ``(A + l B F)^T P + P (A + l B F) + (C2 / l + D2 F)^T (C2 / l + D2 F) < 0``.
    Also checks ``A + l B F`` Hurwitz for every ``l``.
    """
    A, B, C2, D2 = agent.A, agent.B, agent.C2, agent.D2
    label = name or ("(Lemma9_P)" if reduction == "paper" else "(valid mode)")
    worst = None
    for ell in lams:
        Acl = A + ell * B @ F
        Cz = (ell**2 * (C2 + D2 @ F) if reduction == "paper"
              else C2 / ell + D2 @ F)
        chk = inequality_check(f"{label}, all modes", [Acl.T @ P, P @ Acl,
                                                       Cz.T @ Cz])
        if worst is None or chk.value - chk.threshold > worst.value - worst.threshold:
            worst = chk
    hur = check_hurwitz("A + l_i B F Hurwitz, all modes",
                        A[None] + np.asarray(lams)[:, None, None] * (B @ F)[None])
    return [worst, hur]


def theorem8_checks(problem, P, Q, F, G, c_p):
    """Every hypothesis of Theorem 8 / Lemma 9 for gains ``F``, ``G``:
    the ``P`` inequality at the worse endpoint, the filter inequality with
    ``E / l_1``, the mode inequalities with ``P_i = P`` and Hurwitz tests."""
    ag, gr = problem.agent, problem.graph
    l1, lM = gr.lambda_min, gr.lambda_max
    return [*check_theorem8_P(ag, P, c_p, l1, lM),
            *check_filter(ag, Q, E_scale=1 / l1, name="(thm8_c1_q)"),
            *check_modes(ag, P, F, mode_eigenvalues(gr), reduction="paper"),
            check_hurwitz("A + G C1 Hurwitz", ag.A + G @ ag.C1)]


def common_P_checks(problem, P, Q, F, G, *, reduction):
    """The hypotheses of a common-``P`` design with a free gain: ``P > 0``,
    the filter inequality (``E / l_1`` for the paper's reduction, ``E`` for
    the valid one), the mode inequalities and Hurwitz tests."""
    ag, gr = problem.agent, problem.graph
    paper = reduction == "paper"
    return [check_positive_definite("P > 0", P),
            *check_filter(ag, Q, E_scale=1 / gr.lambda_min if paper else 1.0,
                          name="(thm8_c1_q)" if paper else "(filter, E)"),
            *check_modes(ag, P, F, mode_eigenvalues(gr), reduction=reduction),
            check_hurwitz("A + G C1 Hurwitz", ag.A + G @ ag.C1)]


def check_lemma1(agent, P, Q, F, G, *, name="follower"):
    """Lemma 1's hypotheses for one observer loop with gains ``F``, ``G``."""
    A, B, C1, C2, D2 = agent.A, agent.B, agent.C1, agent.C2, agent.D2
    Acl = A + B @ F
    Cz = C2 + D2 @ F
    return [check_positive_definite(f"{name}: P > 0", P),
            *check_filter(agent, Q, name=f"{name}: (are_Q)"),
            inequality_check(f"{name}: (are_P)", [Acl.T @ P, P @ Acl, Cz.T @ Cz]),
            check_hurwitz(f"{name}: A + B F Hurwitz", Acl),
            check_hurwitz(f"{name}: A + G C1 Hurwitz", A + G @ C1)]


def trace_bound(agent, P, Q, wP, wQ):
    """``wP tr(C1 Q P Q C1^T R1^{-1}) + wQ tr(C2 Q C2^T)``: the shape of every
    bound here (the weights below), recomputed from ``P`` and ``Q``."""
    C1, C2 = agent.C1, agent.C2
    return float(wP * np.trace(C1 @ Q @ P @ Q @ C1.T @ _R1inv(agent))
                 + wQ * np.trace(C2 @ Q @ C2.T))


def lemma1_weights():
    """Lemma 1: ``S = tr(C1 Q P Q C1^T R1^{-1}) + tr(C2 Q C2^T)``."""
    return 1.0, 1.0


def paper_weights(graph):
    """Theorem 8: ``M (tr(C1 Q P Q C1^T R1^{-1}) + l_M^4 tr(C2 Q C2^T))``."""
    return float(graph.n_followers), graph.n_followers * graph.lambda_max**4


def valid_weights(graph):
    """docs/theory.md section 2 with ``P_i = P``:
    ``tr(L1^4) tr(C1 Q P Q C1^T R1^{-1}) + tr(L1^2) tr(C2 Q C2^T)``."""
    return graph.trace_L1_fourth, graph.trace_L1_squared


def lemma1_trace(agent, P, Q):
    """Lemma 1's bound ``S`` (see :func:`lemma1_weights`)."""
    return trace_bound(agent, P, Q, *lemma1_weights())


def paper_bound(problem, P, Q):
    """Theorem 8's bound (see :func:`paper_weights`)."""
    return trace_bound(problem.agent, P, Q, *paper_weights(problem.graph))


def valid_bound(problem, P, Q):
    """The valid homogeneous bound (see :func:`valid_weights`)."""
    return trace_bound(problem.agent, P, Q, *valid_weights(problem.graph))


def require(method, what, checks):
    """A :class:`Certificate` of ``checks``; raise when any failed.

    Raises
    ------
    CertificateError
        Naming each failed check with its value and threshold.
    """

    cert = Certificate(tuple(checks))
    if not cert.passed:
        failed = ", ".join(f"{c.name} ({c.value:.3g} !< {c.threshold:.3g})"
                           for c in cert.failed())
        raise CertificateError(f"{method}: {what} fails re-verification: {failed}")
    return cert
