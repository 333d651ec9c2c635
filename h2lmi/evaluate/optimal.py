"""Single-agent H2-optimal controllers and the protocol lower bound.

For each mode of the homogeneous error system the best output-feedback
controller has cost ``l_i^2 J0*`` with
``J0* = tr(C2 Q0 C2^T) + tr(C1 Q0 P0 Q0 C1^T R1^{-1})`` (``P0``, ``Q0`` the
stabilizing solutions of the control and filter Riccati equations of one
agent), so every protocol of the paper's form -- indeed every LTI
controller using the same relative measurements -- has
``J >= tr(L1^2) J0*`` (docs/theory.md, "Lower bound"). For heterogeneous
problems the per-follower H2-optimal gains are globally optimal and the
minimum is ``sum_i (L1^2)_ii J_i*``.

A lower bound must never be above the truth, so it is computed from
Newton-refined Riccati solutions (:func:`h2lmi.linalg.are.solve_care`) and their
forward error bounds are propagated to ``J0*`` and subtracted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import NumericalError, ParameterError
from ..linalg.are import control_gain, observer_gain, solve_care, solve_fare

__all__ = ["AgentOptimum", "agent_optimum", "lower_bound"]

_EPS = np.finfo(float).eps


@dataclass(frozen=True, eq=False)
class AgentOptimum:
    """The H2-optimal observer-based controller of one agent.

    Attributes
    ----------
    J : float
        Optimal cost ``tr(C2 Q0 C2^T) + tr(C1 Q0 P0 Q0 C1^T R1^{-1})``.
    F, G : ndarray
        ``F = -R2^{-1} B^T P0`` and ``G = -Q0 C1^T R1^{-1}``.
    P, Q : ndarray
        Stabilizing solutions of
        ``A^T P + P A - P B R2^{-1} B^T P + C2^T C2 = 0`` and
        ``A Q + Q A^T - Q C1^T R1^{-1} C1 Q + E E^T = 0``.
    J_error : float
        Bound on ``|J - J0*|`` from the Riccati solutions' forward error
        bounds and the rounding of the traces.
    """

    J: float
    F: np.ndarray
    G: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    J_error: float = 0.0

    @property
    def J_lower(self):
        """``J - J_error``: never above the true optimum."""
        return self.J - self.J_error


def agent_optimum(agent, *, name="agent"):
    """H2-optimal controller of a single agent (no regularisation).

    Raises
    ------
    RiccatiError
        When a Riccati equation has no stabilizing solution to working
        accuracy, e.g. a mode on the imaginary axis that ``C2`` does not see
        or ``E`` does not excite (the optimum is then an infimum that no
        controller attains).
    """
    A, B, E, C1, C2 = agent.A, agent.B, agent.E, agent.C1, agent.C2
    R1, R2 = agent.R1, agent.R2
    Ps = solve_care(A, B, C2.T @ C2, R2, name=f"{name}: P0")
    Qs = solve_fare(A, C1, E @ E.T, R1, name=f"{name}: Q0")
    P, Q = Ps.X, Qs.X
    R1inv = np.linalg.inv(R1)
    N = C1.T @ R1inv @ C1
    N = (N + N.T) / 2
    W = Q @ N @ Q
    t1 = float(np.trace(C2 @ Q @ C2.T))
    t2 = float(np.trace(P @ W))
    J = t1 + t2
    err = _J_error(P, Q, N, C2, Ps.error_matrix, Qs.error_matrix) \
        + 8 * (A.shape[0] + 2) ** 2 * _EPS * (abs(t1) + abs(t2))
    return AgentOptimum(J, control_gain(B, R2, P), observer_gain(C1, R1, Q), P, Q,
                        float(err))


def _J_error(P, Q, N, C2, YP, YQ):
    """Bound on ``|J(P*, Q*) - J(P, Q)|`` given ``-YP <= P* - P <= YP`` and
    ``-YQ <= Q* - Q <= YQ`` (Loewner order), for
    ``J(P, Q) = tr(C2 Q C2^T) + tr(P Q N Q)``.

    With ``dQ = YQ^(1/2) K YQ^(1/2)``, ``-I <= K <= I``:
    ``|tr(dQ H)| <= ||YQ^(1/2) H YQ^(1/2)||_*`` for symmetric ``H``; the
    first-order terms use that, the second-order ones norm bounds.
    """
    if not (np.all(np.isfinite(YP)) and np.all(np.isfinite(YQ))):
        return np.inf

    def root(Y):
        lam, V = np.linalg.eigh((Y + Y.T) / 2)
        return (V * np.sqrt(np.maximum(lam, 0.0))) @ V.T

    def nuc(X):
        return float(np.linalg.svd(X, compute_uv=False).sum())

    W = Q @ N @ Q
    RQ = root(YQ)
    H = N @ Q @ P
    H = H + H.T                                   # d tr(P Q N Q) / dQ
    nYP, nYQ = np.linalg.norm(YP, 2), np.linalg.norm(YQ, 2)
    first = (float(np.trace(C2 @ YQ @ C2.T))       # tr(C2 dQ C2^T)
             + float(np.trace(YP @ W))             # tr(dP W), W >= 0
             + nuc(RQ @ H @ RQ))                   # tr(P dW), first order
    second = (np.linalg.norm(P, 2) * nYQ**2 * float(np.trace(N))
              + nYP * (2 * nYQ * nuc(Q @ N) + nYQ**2 * float(np.trace(N))))
    return float(first + second)


def _checked(opt, name):
    if not opt.J_lower > 0 and opt.J > 0:
        raise NumericalError(f"{name}: the single-agent optimum J0* = "
                             f"{opt.J:.6g} is known only to +-{opt.J_error:.1e}; "
                             f"no lower bound can be guaranteed")
    return max(opt.J_lower, 0.0)


def lower_bound(problem):
    """The cost no protocol can beat, never above the truth.

    Parameters
    ----------
    problem : HomogeneousProblem or HeterogeneousProblem
        On an undirected follower graph (docs/theory.md section 2).

    Returns
    -------
    float
        ``tr(L1^2) J0*`` (homogeneous) or ``sum_i (L1^2)_ii J_i*``
        (heterogeneous, attained by the per-follower optimal gains), each
        ``J*`` reduced by its error bound and the sum by the rounding of
        the graph traces.

    Raises
    ------
    RiccatiError
        A single-agent Riccati equation has no stabilizing solution to
        working accuracy.
    NumericalError
        The error bound of ``J0*`` is as large as ``J0*`` itself.
    ParameterError
        Not a problem, or a directed follower graph (no bound is known).

    Examples
    --------
    >>> import h2lmi
    >>> round(h2lmi.lower_bound(h2lmi.builtin_problem("paper-homogeneous")), 4)
    2.9427
    """

    kind = getattr(problem, "kind", None)
    if kind not in ("homogeneous", "heterogeneous"):
        raise ParameterError(f"lower_bound needs a HomogeneousProblem or "
                             f"HeterogeneousProblem, got {type(problem).__name__}")
    g = problem.graph
    if g.directed:
        raise ParameterError("no lower bound is known for a directed follower "
                             "graph (the per-mode argument of docs/theory.md "
                             "section 2 needs a symmetric L1)")
    safety = 1.0 - 4 * (g.L1.nnz + g.n_followers + 2) * _EPS
    if kind == "homogeneous":
        return float(safety * g.trace_L1_squared
                     * _checked(agent_optimum(problem.agent), "agent"))
    w = g.diag_L1_squared
    cache = {}
    total = 0.0
    for i, a in enumerate(problem.followers):
        if id(a) not in cache:
            cache[id(a)] = _checked(agent_optimum(a, name=a.name), a.name)
        total += w[i] * cache[id(a)]
    return safety * float(total)
