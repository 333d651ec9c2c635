"""Li & Duan's observer-type containment protocol (homogeneous).

From *Cooperative Control of Multi-Agent Systems* (Li & Duan)::

    v_i' = (A + B K) v_i + c L sum_j a_ij [C1 (v_i - v_j) - (y_i - y_j)]
    u_i  = K v_i                      (leaders carry no observer state)

In the error coordinates ``xi_x = (L1 x) + (L2 x_l)`` the closed loop is::

    xi_x' = (I (x) A) xi_x + (L1 (x) B K) v + (L1 (x) E) d
    v'    = (I (x) (A + B K) + c L1 (x) L C1) v - c (I (x) L C1) xi_x
            - c (L1 (x) L D1) d
    eps   = (I (x) C2) xi_x + (L1 (x) D2 K) v,

which splits by the eigenvalues ``l_i`` of ``L1`` into ``M`` mode systems
``[[A, l B K], [-cL C1, A + B K + l cL C1]]`` with input
``[l E; -l cL D1]`` and output ``[C2, l D2 K]``. Only ``K`` and
``cL = c L`` enter, so a design stores ``F = K`` and ``G = c L``.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_matrix
from ..errors import ShapeError
from .base import LocalController, Protocol, observer_loop, require_leaders

__all__ = ["LI2017", "mode_systems", "error_system", "closed_loop", "controllers"]


def _gains(problem, K, cL):
    if problem.kind != "homogeneous":
        raise ShapeError("li2017 is a homogeneous protocol")
    ag = problem.agent
    K = np.asarray(K, float)
    cL = np.asarray(cL, float)
    if K.shape != (ag.m, ag.n) or cL.shape != (ag.n, ag.r):
        raise ShapeError(f"li2017 gains need K of shape {(ag.m, ag.n)} and c L "
                         f"of shape {(ag.n, ag.r)}, got {K.shape} and {cL.shape}")
    return K, cL


def mode_systems(problem, K, cL):
    """Mode systems of the error system (module docstring).

    Returns
    -------
    A : (M, 2n, 2n), E : (M, 2n, q), C : (M, p, 2n)
    """
    ag = problem.agent
    K, cL = _gains(problem, K, cL)
    lam = np.asarray(problem.graph.eigenvalues)[:, None, None]
    A, B, E, C1, D1, C2, D2 = ag.A, ag.B, ag.E, ag.C1, ag.D1, ag.C2, ag.D2
    n, M = ag.n, lam.shape[0]
    Am = np.empty((M, 2 * n, 2 * n))
    Am[:, :n, :n] = A
    Am[:, :n, n:] = lam * (B @ K)
    Am[:, n:, :n] = -(cL @ C1)
    Am[:, n:, n:] = A + B @ K + lam * (cL @ C1)
    Em = np.concatenate([lam * E, -lam * (cL @ D1)], axis=1)
    Cm = np.concatenate([np.broadcast_to(C2, (M,) + C2.shape), lam * (D2 @ K)],
                        axis=2)
    return Am, Em, Cm


def error_system(problem, K, cL):
    """``(A_o, E_o, C_o, keep)`` of the full ``2 M n``-state error system
    (module docstring); every state is reachable, ``keep = 2 M n``."""
    ag = problem.agent
    K, cL = _gains(problem, K, cL)
    L1 = problem.graph.L1_dense()
    I = np.eye(L1.shape[0])
    A, B, E, C1, D1, C2, D2 = ag.A, ag.B, ag.E, ag.C1, ag.D1, ag.C2, ag.D2
    Ao = np.block([[np.kron(I, A), np.kron(L1, B @ K)],
                   [-np.kron(I, cL @ C1),
                    np.kron(I, A + B @ K) + np.kron(L1, cL @ C1)]])
    Eo = np.vstack([np.kron(L1, E), -np.kron(L1, cL @ D1)])
    Co = np.hstack([np.kron(I, C2), np.kron(L1, D2 @ K)])
    return Ao, Eo, Co, Ao.shape[0]


def closed_loop(problem, K, cL, E=None):
    """States ``(x_f, v_f, x_l)`` (the observer block is named ``w_f`` as in
    the paper's protocol), outputs ``z_f``, ``z_l``, ``eps``."""
    require_leaders(problem)
    K, cL = _gains(problem, K, cL)
    a = problem.agent
    Ed = a.E if E is None else as_matrix("E", E, rows=a.n, cols=a.q)
    L1 = problem.graph.L1_dense()
    IM = np.eye(L1.shape[0])
    Av = np.kron(IM, a.A + a.B @ K) + np.kron(L1, cL @ a.C1)
    return observer_loop(problem, K, Av, cL, Ed)


def controllers(problem, K, cL):
    """Each follower's protocol as a :class:`~h2lmi.protocols.base.LocalController`.

    State ``v_i``, inputs ``zeta_i = sum_j a_ij (y_i - y_j)`` (relative
    measurements, leaders included) and ``psi_i = sum_{j in F} a_ij (v_i -
    v_j) + sum_{j in L} a_ij v_i`` (relative observer states)::

        v_i' = (A + B K) v_i - c L zeta_i + c L C1 psi_i,   u_i = K v_i.
    """
    K, cL = _gains(problem, K, cL)
    a = problem.agent
    Bc = np.hstack([-cL, cL @ a.C1])
    return tuple(LocalController(a.A + a.B @ K, Bc, K, np.zeros((a.m, a.r + a.n)),
                                 states=(("v", a.n),),
                                 inputs=(("zeta", a.r), ("psi", a.n)), follower=i + 1)
                 for i in range(problem.n_followers))


LI2017 = Protocol(
    "li2017", ("homogeneous",),
    "Li & Duan's observer-type containment protocol (F = K, G = c L)",
    mode_systems=mode_systems, error_system=error_system,
    closed_loop=closed_loop, controllers=controllers)
