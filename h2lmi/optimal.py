"""Single-agent H2-optimal controllers and the protocol lower bound.

math.md section 2: for each mode the best output-feedback controller has
cost ``l_i^2 J0*`` with ``J0* = tr(C2 Q0 C2^T) + tr(C1 Q0 P0 Q0 C1^T R1^{-1})``
(``P0``, ``Q0`` the stabilizing solutions of the control and filter Riccati
equations of one agent), so every protocol of the paper's form -- indeed
every LTI controller using the same relative measurements -- has
``J >= tr(L1^2) J0*``. For heterogeneous problems (math.md section 4) the
per-follower H2-optimal gains are globally optimal and the minimum is
``sum_i (L1^2)_ii J_i*``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .are import control_are, filter_are

__all__ = ["AgentOptimum", "agent_optimum", "lower_bound"]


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
    """

    J: float
    F: np.ndarray
    G: np.ndarray
    P: np.ndarray
    Q: np.ndarray


def agent_optimum(agent, *, name="agent"):
    """H2-optimal controller of a single agent (no regularisation).

    Raises
    ------
    RiccatiError
        When a Riccati equation has no stabilizing solution, e.g. a mode on
        the imaginary axis that ``C2`` does not see or ``E`` does not excite
        (the optimum is then an infimum that no controller attains).
    """
    A, B, E, C1, C2 = agent.A, agent.B, agent.E, agent.C1, agent.C2
    R1, R2 = agent.R1, agent.R2
    P = control_are(A, B, C2.T @ C2, R2, name=f"{name}: P0")
    Q = filter_are(A, C1, E @ E.T, R1, name=f"{name}: Q0")
    R1inv = np.linalg.inv(R1)
    J = float(np.trace(C2 @ Q @ C2.T) + np.trace(C1 @ Q @ P @ Q @ C1.T @ R1inv))
    return AgentOptimum(J, -np.linalg.solve(R2, B.T @ P), -Q @ C1.T @ R1inv, P, Q)


def lower_bound(problem):
    """The cost no protocol can beat.

    Returns
    -------
    float
        ``tr(L1^2) J0*`` (homogeneous) or ``sum_i (L1^2)_ii J_i*``
        (heterogeneous, attained by the per-follower optimal gains).
    """
    g = problem.graph
    if problem.kind == "homogeneous":
        return g.trace_L1_squared * agent_optimum(problem.agent).J
    w = g.diag_L1_squared
    return float(sum(w[i] * agent_optimum(a, name=a.name).J
                     for i, a in enumerate(problem.followers)))
